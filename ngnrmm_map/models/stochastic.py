"""Stochastic mobility: P(GO) and speed-made-good percentiles over Monte Carlo samples of the soil.

Per cell and sample s = 0..N-1, inside the chunk's compiled pass (inputs read once, never per
sample; scratch bounded by N x :data:`BLOCK` cells, never samples x chunk):

1. the soil state is drawn: moisture w ~ Normal(w, sd_w) truncated to [0.1 %, 1000 %], dry density
   rho ~ Normal(rho, sd_rho) truncated to the physical range and below 0.98 Gs of the cell's
   class (a soil has voids);
2. the soil kernel turns the drawn state into ST parameters (database interpolation at the drawn
   saturation), and with ``database`` the parameters are drawn from the row's standard
   deviations, interpolated in S like the means: n ~ Normal truncated to [0.05, 5]; k and K
   log-normal with the mean and standard deviation of the row (positive, skewed, as moduli
   scatter; k's at the gear's width from the row's kc and kphi sds,
   :func:`~ngnrmm_map.soil.kernel.soil_args`); c ~ Normal truncated at 0; tan(phi) ~ Normal
   truncated to [0, tan 60 deg] with the standard deviation sd_phi (1 + tan^2 phi) (phi's, by
   the delta method). Parameters
   are drawn independently (the database holds no covariances); a parameter whose standard
   deviation is blank in the row is not drawn, and the cell is counted in the manifest
   (``db_no_std``) instead of an invented spread;
3. the ST cell is evaluated (:func:`~ngnrmm_map.models.st_kernel.st_cells`, extension terms
   included) and the sample's GO and speed made good (0 km/h where NOGO) kept.

P(GO) is the fraction of samples GO; the percentiles are numpy's default (linear between order
statistics). Draws are counter-based (:mod:`ngnrmm_map.models.random`) and keyed by the
correlation unit: the cell (independent cells), the soil polygon or class (one draw per unit for
the whole theatre), or a square tile of ``length_m`` (a block-constant field), so outputs do
not depend on chunking or scheduler. With no spread at all (``database`` false, both sd 0) every
sample is the deterministic cell: P(GO) equals GO and every percentile the deterministic speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..physics._law import jit, jit_inline
from ..physics.vmath import vexp, vlog
from ..soil.kernel import SD_ROWS, SOIL_ROWS, soil_kernel
from .random import key_runs, normals, truncated_from
from .st_kernel import st_cells_with, st_scratch
from .terms import fill_covariates

#: stack rows a stochastic map adds, in order
ROWS = ("p_go", "speed_p10_kph", "speed_p50_kph", "speed_p90_kph", "db_no_std")
#: cells per block of the sample loop (the samples' speeds of a block are kept: N x BLOCK floats)
BLOCK = 256
#: the correlation units, by code
CORRELATION = {"cell": 0, "class": 1, "polygon": 2, "tile": 3}
_W_LO, _W_HI = 0.1, 1000.0
_TAN60 = math.tan(math.radians(60.0))
_RAD = math.pi / 180.0


@dataclass(frozen=True)
class Uncertainty:
    """A stochastic run's settings (``uncertainty:`` of a run configuration)."""

    samples: int
    seed: int = 0
    database: bool = True
    moisture_sd_pct: float | str = 4.0
    density_sd_g_cm3: float | str = 0.05
    correlation: str = "polygon"          # cell | class | polygon | tile
    length_m: float = 0.0                 # tile side for correlation "tile"

    def sources(self) -> list[str]:
        """The sources of uncertainty, as the manifest lists them."""
        out = []
        if self.database:
            out.append("database standard deviations (n, k, c, phi, K)")
        for name, v in (("moisture_sd_pct", self.moisture_sd_pct), ("density_sd_g_cm3", self.density_sd_g_cm3)):
            if isinstance(v, str) or v > 0:
                out.append(f"{name}: {v}")
        return out


@jit_inline
def _lognormal_exponent(mean, sd, z):
    """sigma z - sigma^2/2, sigma^2 = ln(1 + (sd/mean)^2): the exponent of a log-normal draw with
    that mean and sd, mean x exp(sigma z - sigma^2/2) (:func:`_lognormal`); branch-free, with the
    SIMD log, so a loop over it vectorises."""
    r = sd / mean
    s2 = vlog(1.0 + r * r)
    return math.sqrt(s2) * z - 0.5 * s2


@jit_inline
def _lognormal(mean, sd, e):
    """The log-normal draw mean x exp(e) from its exponent e (:func:`_lognormal_exponent`);
    ``mean`` itself where sd or mean is not positive."""
    v = mean * vexp(e)
    return v if ((sd > 0.0) & (mean > 0.0)) else mean


@jit_inline
def _first_draws(f, z, j):
    """(mean, sd, mean + sd z) of n, c and tan(phi) of column j (tan(phi)'s sd from phi's by the
    delta method: sd_phi (1 + tan^2 phi)): each truncated normal's first draw."""
    n, sn = f[1, j], f[10, j]
    c, sc = f[5, j], f[12, j]
    t, st = f[6, j], f[13, j]
    return n, sn, n + sn * z[0, j], c, sc, c + sc * z[2, j], t, st, t + (st * _RAD) * (1.0 + t * t) * z[3, j]


@jit
def _draw_parameters(f, m, draw, z, dr, seed, keys, s0, s, nostd):
    """Draw the ST parameters of the block's columns j < m of the soil rows ``f`` in place, where
    ``draw[j]``, from the first draws ``z`` (rows: variables n, k, c, phi, K;
    :func:`~ngnrmm_map.models.random.normals`); at sample 0, ``nostd[j]`` = 1 where a std is missing.

    Passes: the two log-normals' exponents (:func:`_lognormal_exponent`) into the scratch ``dr``
    (9 rows: n, k, one layer, -, c, tan(phi), K, -, the rejected draws); every column's values
    from its first draws into ``dr``, branch-free (SIMD lanes: the log-normals' exp, the
    truncated normals' first draw kept where it lies within the bounds); their copy into ``f``;
    at sample 0 the cells with a std missing; then, for the few cells where a truncated normal's
    first draw was rejected (bits 1 n, 2 c, 4 tan(phi)), :func:`truncated_from` (the later draws:
    the same value as drawing it whole). ``f`` is not read and written in one loop (LLVM could
    not show that the stores do not alias the loads, and the loop would stay scalar).
    """
    # the log-normals' exponents first, in a loop of their own: a loop of one long chain of
    # dependent operations (a division, a log, a square root, then an exp) is bound by its
    # latency, and two short loops keep more cells in flight than one long one (25 % less time)
    for j in range(m):
        dr[1, j] = _lognormal_exponent(f[0, j], f[11, j], z[1, j])
        dr[6, j] = _lognormal_exponent(f[7, j], f[14, j], z[4, j])
    for j in range(m):
        # (& and | rather than and/or: no short-circuit branches, so the loop vectorises)
        d = draw[j]
        n, sn, xn, c, sc, xc, t, st, xt = _first_draws(f, z, j)
        xk = _lognormal(f[0, j], f[11, j], dr[1, j])
        xK = _lognormal(f[7, j], f[14, j], dr[6, j])
        dr[0, j] = xn if (d & (sn > 0.0) & (0.05 <= xn) & (xn <= 5.0)) else n
        dr[1, j] = xk if d else f[0, j]
        dr[4, j] = xc if (d & (sc > 0.0) & (xc >= 0.0)) else c
        dr[5, j] = xt if (d & (st > 0.0) & (0.0 <= xt) & (xt <= _TAN60)) else t
        dr[6, j] = xK if d else f[7, j]
    # (apart from the loop above: with more stores in one loop LLVM needs more checks that they
    # do not alias the loads than it makes, and the loop stays scalar)
    for j in range(m):
        d = draw[j]
        n, sn, xn, c, sc, xc, t, st, xt = _first_draws(f, z, j)
        dr[2, j] = 1.0 if (d & (f[4, j] == math.inf)) else 0.0    # one layer: k2, n2 follow k, n
        dr[8, j] = (1.0 if (d & (sn > 0.0) & ((xn < 0.05) | (xn > 5.0) | (xn != xn))) else 0.0) + \
            (2.0 if (d & (sc > 0.0) & (not xc >= 0.0)) else 0.0) + \
            (4.0 if (d & (st > 0.0) & ((xt < 0.0) | (xt > _TAN60) | (xt != xt))) else 0.0)
    for j in range(m):
        one = dr[2, j] != 0.0
        f[1, j] = dr[0, j]
        f[0, j] = dr[1, j]
        f[5, j] = dr[4, j]
        f[6, j] = dr[5, j]
        f[7, j] = dr[6, j]
        if one:
            f[2, j] = dr[1, j]
            f[3, j] = dr[0, j]
    if s == 0:                                  # a std missing: counted at the first sample
        for j in range(m):
            d = draw[j]
            missing = d & ((f[10, j] != f[10, j]) | (f[11, j] != f[11, j]) | (f[12, j] != f[12, j]) |
                           (f[13, j] != f[13, j]) | (f[14, j] != f[14, j]))
            if missing:
                nostd[j] = 1.0
    for j in range(m):
        fix = int(dr[8, j])
        if fix == 0:
            continue
        key = keys[s0 + j]
        if fix & 1:                             # rejected first draws: f still holds the mean
            f[1, j] = truncated_from(f[1, j], f[10, j], 0.05, 5.0, z[0, j], seed, key, s, 2)
            if f[4, j] == math.inf:
                f[3, j] = f[1, j]
        if fix & 2:
            f[5, j] = truncated_from(f[5, j], f[12, j], 0.0, math.inf, z[2, j], seed, key, s, 4)
        if fix & 4:                             # tan(phi), its sd from phi's by the delta method
            t = f[6, j]
            f[6, j] = truncated_from(t, (f[13, j] * _RAD) * (1.0 + t * t), 0.0, _TAN60, z[3, j], seed, key, s, 5)


#: the percentiles a stochastic map reports
_QS = np.array([0.1, 0.5, 0.9])
#: up to this many samples a block's cells are sorted together by a sorting network (SIMD lanes
#: over the cells, :func:`_sort_columns`); beyond, each cell's samples by a sort
_NETWORK_MAX = 256


@jit
def _percentiles(v, m, ranks, res):
    """The percentiles :data:`_QS` (linear between order statistics) of v[:m] into ``res``, by a
    sort of v[:m] in place; ``ranks`` from :func:`_percentile_ranks`. One cell's samples: the
    sample pass uses it beyond :data:`_NETWORK_MAX` samples, the tests as the reference of
    :func:`_percentiles_columns`."""
    v[:m].sort()
    for q in range(_QS.size):
        h = (m - 1) * _QS[q]
        lo = int(math.floor(h))
        a, b = v[ranks[2 * q]], v[ranks[2 * q + 1]]
        res[q] = b if lo >= m - 1 else a + (h - lo) * (b - a)


@jit
def _sort_columns(x, P, m):
    """Sort columns 0..m-1 of x[:P] ascending (P a power of two), all columns at once: a bitonic
    network (Batcher), whose compare-exchanges are the same for every column, so each runs over
    the columns in SIMD lanes. (P/2) log2(P) (log2(P) + 1) / 2 compare-exchanges a column: 240
    at P = 32, 1792 at P = 128, against the m^2 compares of counting each value's rank."""
    k = 2
    while k <= P:
        h = k // 2
        while h > 0:
            for i in range(P):
                lo_i = i ^ h
                if lo_i <= i:
                    continue
                a_row, b_row = x[i], x[lo_i]
                if (i & k) == 0:                    # ascending half: the smaller to row i
                    for c in range(m):
                        a, b = a_row[c], b_row[c]
                        a_row[c] = a if a < b else b
                        b_row[c] = b if a < b else a
                else:
                    for c in range(m):
                        a, b = a_row[c], b_row[c]
                        a_row[c] = b if a < b else a
                        b_row[c] = a if a < b else b
            h //= 2
        k *= 2


@jit
def _percentiles_columns(x, N, P, m, ranks, res):
    """:func:`_percentiles` of each column j < m of x[:N] into res[:, j] (the same values), for
    N <= P, P a power of two: rows N..P-1 are set to +inf, the columns sorted together
    (:func:`_sort_columns`), and the order statistics read. x is reordered."""
    for r in range(N, P):
        for c in range(m):
            x[r, c] = math.inf
    _sort_columns(x, P, m)
    for q in range(_QS.size):
        h = (N - 1) * _QS[q]
        lo = int(math.floor(h))
        ra, rb = x[ranks[2 * q]], x[ranks[2 * q + 1]]
        for c in range(m):
            a, b = ra[c], rb[c]
            res[q, c] = b if lo >= N - 1 else a + (h - lo) * (b - a)


@jit
def _percentile_ranks(m):
    """The order statistics (0-based ranks) each percentile of :data:`_QS` over m values reads:
    floor(h) and the one above it (the last where h is m - 1), h = (m - 1) q."""
    ranks = np.empty(2 * _QS.size, np.int64)
    for q in range(_QS.size):
        lo = int(math.floor((m - 1) * _QS[q]))       # <= m - 1, as q < 1
        ranks[2 * q] = lo
        ranks[2 * q + 1] = min(lo + 1, m - 1)
    return ranks


@jit
def sample_pass(cls, w, rho, temp, depth, grade, w_sd, rho_sd, keys, sargs, gear, slip, has_power, pass_number,
                codes, params, ftab, gtab, seed, n_samples, database, rho_lo, rho_hi, out):
    """The stochastic rows (:data:`ROWS`) of a chunk's cells into ``out`` (5, n) float32.

    ``w_sd``, ``rho_sd`` hold the standard deviations (size 1: the same for every cell);
    ``keys`` the cells' correlation keys (uint64). The other arguments as
    :func:`ngnrmm_map.models.simple_terramechanics._map_pass`.
    """
    n = cls.size
    B = BLOCK
    N = n_samples
    nf = SOIL_ROWS + (SD_ROWS if database else 0)
    f = np.empty((nf, B))
    fb = np.empty((4, B), np.bool_)
    flags = np.empty((3, B), np.bool_)
    res = np.empty((14, B))
    lf = np.empty(B, np.uint8)
    gf = np.empty(B)
    ws = np.empty(B)
    rs = np.empty(B)
    by_columns = N <= _NETWORK_MAX
    P = 1 if by_columns else N             # the samples' rows, padded to a power of two for the network
    while P < N:
        P *= 2
    spd = np.empty((P, B))                 # a block's speeds, sample-major: a sample's cells side by side
    pcs = np.empty((_QS.size, B))
    one = np.empty(N if not by_columns else 0)
    pb = np.empty(B)
    zw = np.empty(B)
    zr = np.empty(B)
    zd = np.empty((5, B if database else 0))
    dr = np.empty((9, B if database else 0))
    draw_p = np.zeros(B, np.bool_)
    wsd_b = np.empty(B)
    rsd_b = np.empty(B)
    hi_b = np.empty(B)
    wdr = np.empty(B)                      # 1 where the cell's moisture / density is drawn
    rdr = np.empty(B)
    fix = np.empty(B)                      # the state's rejected first draws: 1 moisture, 2 density
    starts = np.empty(B + 1, np.int64)
    ranks = _percentile_ranks(N)
    pct = np.empty(_QS.size)
    ngo = np.zeros(B)
    ok0 = np.zeros(B, np.bool_)
    nostd = np.zeros(B)
    no_aspect = np.empty(0, np.float32)
    no_headings = np.empty((8, 0))
    with_terms = codes.size > 0
    cov = np.full((7, B if with_terms else 0), np.nan)
    scratch = st_scratch()
    slot_of_code, gs_cls = sargs[1], sargs[6]
    for s0 in range(0, n, B):
        m = min(B, n - s0)
        for j in range(m):                  # what the samples share: the sds and the density's bound
            i = s0 + j
            gf[j] = grade[i]
            ngo[j] = 0.0
            nostd[j] = 0.0
            wsd_b[j] = w_sd[0] if w_sd.size == 1 else w_sd[i]
            rsd_b[j] = rho_sd[0] if rho_sd.size == 1 else rho_sd[i]
            code = cls[i]
            slot = slot_of_code[code] if 0 <= code < 256 else -1
            hi = rho_hi if slot < 0 else min(rho_hi, 0.98 * gs_cls[slot])
            hi_b[j] = hi
            r, wi = rho[i], w[i]
            wdr[j] = 1.0 if (wi == wi and wsd_b[j] > 0.0) else 0.0
            rdr[j] = 1.0 if (r == r and r < hi and rsd_b[j] > 0.0) else 0.0
        runs = key_runs(keys, s0, m, starts)
        w_drawn, r_drawn = False, False             # no deviates where no cell of the block has a spread
        for j in range(m):
            w_drawn |= wdr[j] != 0.0
            r_drawn |= rdr[j] != 0.0
        if not w_drawn:
            zw[:m] = 0.0
        if not r_drawn:
            zr[:m] = 0.0
        for s in range(N):
            if w_drawn:
                normals(seed, keys, s0, m, s, 0, runs, starts, pb, zw)
            if r_drawn:
                normals(seed, keys, s0, m, s, 1, runs, starts, pb, zr)
            if database:
                for v in range(5):
                    normals(seed, keys, s0, m, s, 2 + v, runs, starts, pb, zd[v])
            for j in range(m):              # the first draws, branch-free (SIMD lanes), then the few rejected
                wi, ri = w[s0 + j], rho[s0 + j]
                x = wi + wsd_b[j] * zw[j]
                y = ri + rsd_b[j] * zr[j]
                dw, dr_ = wdr[j] != 0.0, rdr[j] != 0.0
                okw = (_W_LO <= x) & (x <= _W_HI)
                okr = (rho_lo <= y) & (y <= hi_b[j])
                ws[j] = x if (dw & okw) else wi
                rs[j] = y if (dr_ & okr) else ri
                fix[j] = (1.0 if (dw & (not okw)) else 0.0) + (2.0 if (dr_ & (not okr)) else 0.0)
            for j in range(m):
                if fix[j] == 0.0:
                    continue
                i = s0 + j
                if fix[j] != 2.0:
                    ws[j] = truncated_from(w[i], wsd_b[j], _W_LO, _W_HI, zw[j], seed, keys[i], s, 0)
                if fix[j] != 1.0:
                    rs[j] = truncated_from(rho[i], rsd_b[j], rho_lo, hi_b[j], zr[j], seed, keys[i], s, 1)
            soil_kernel(cls[s0:s0 + m], ws[:m], rs[:m], temp[s0:s0 + m], depth[s0:s0 + m], sargs, True, f[:, :m],
                        fb[:, :m])
            for j in range(m):
                flags[0, j] = fb[0, j]
                flags[1, j] = fb[1, j]
                flags[2, j] = fb[2, j] and math.isfinite(gf[j])
                draw_p[j] = database and flags[2, j] and not fb[0, j] and not fb[1, j] and f[0, j] == f[0, j]
            if database:
                _draw_parameters(f, m, draw_p, zd, dr, seed, keys, s0, s, nostd)
            if with_terms:
                fill_covariates(cov, m, slip[0], pass_number, f[9], ws, gf)
            gb = gear if gear.ndim == 1 else gear[:, s0:s0 + m]           # per-cell gear: the block's columns
            st_cells_with(scratch, f[:9], flags[:, :m], gf[:m], slip, gb, has_power, codes, params, cov[:, :m], ftab,
                          gtab, res[:, :m], lf[:m], no_aspect, no_headings)
            for j in range(m):
                if s == 0:
                    ok0[j] = flags[2, j]
                g = res[13, j]
                v = res[12, j]
                spd[s, j] = v if v == v else 0.0
                if g == 1.0:
                    ngo[j] += 1.0
        if by_columns:
            _percentiles_columns(spd, N, P, m, ranks, pcs)
        for j in range(m):
            c = s0 + j
            if not (ok0[j] and has_power):
                for k in range(4):
                    out[k, c] = np.nan
                out[4, c] = nostd[j] if ok0[j] else 0.0
                continue
            if by_columns:
                pct[0], pct[1], pct[2] = pcs[0, j], pcs[1, j], pcs[2, j]
            else:                           # beyond the network: the cell's samples, sorted alone
                one[:] = spd[:N, j]
                _percentiles(one, N, ranks, pct)
            out[0, c] = ngo[j] / N
            out[1, c] = pct[0]
            out[2, c] = pct[1]
            out[3, c] = pct[2]
            out[4, c] = nostd[j]


def correlation_keys(unc: Uncertainty, cls, rows, cols, width, res_m, polygons=None) -> np.ndarray:
    """The cells' correlation keys (uint64): global cell index, class code, polygon id or tile.

    ``rows``/``cols`` are the cells' global row and column indices, ``width`` the grid's width,
    ``res_m`` its cell size [m]; ``polygons`` the soil polygons' ids where the soil map has them
    (else the class stands for the polygon).
    """
    kind = unc.correlation
    if kind == "cell":
        k = rows.astype(np.uint64) * np.uint64(width) + cols.astype(np.uint64)
    elif kind == "tile":
        t = max(1, int(round(unc.length_m / res_m)))
        k = (rows // t).astype(np.uint64) * np.uint64(width // t + 1) + (cols // t).astype(np.uint64)
    elif kind == "polygon" and polygons is not None:
        k = np.asarray(polygons).astype(np.uint64) + np.uint64(1 << 32)
    else:                                                    # class (and polygon on a raster soil map)
        k = np.asarray(cls).astype(np.uint64) + np.uint64(1 << 33)
    return np.ascontiguousarray(k, dtype=np.uint64).reshape(-1)
