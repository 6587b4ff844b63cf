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
   scatter); c ~ Normal truncated at 0; tan(phi) ~ Normal truncated to [0, tan 60 deg] with the
   standard deviation sd_phi (1 + tan^2 phi) (phi's, by the delta method). Parameters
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

from ..physics._law import jit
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


@jit
def _lognormal(mean, sd, z):
    """mean x exp(sigma z - sigma^2/2), sigma^2 = ln(1 + (sd/mean)^2): log-normal with that mean and sd."""
    if not (sd > 0.0 and mean > 0.0):
        return mean
    s2 = math.log(1.0 + (sd / mean) ** 2)
    return mean * math.exp(math.sqrt(s2) * z - 0.5 * s2)


@jit
def _draw_parameters(f, j, z, seed, key, s):
    """Draw the ST parameters of column j of the soil rows ``f`` in place, from the first draws
    ``z`` (rows: variables n, k, c, phi, K; :func:`~ngnrmm_map.models.random.normals`); True if
    a std is missing."""
    missing = False
    one_layer = f[4, j] == math.inf
    sd = f[10, j]
    if sd > 0.0:
        f[1, j] = truncated_from(f[1, j], sd, 0.05, 5.0, z[0, j], seed, key, s, 2)
    elif sd != sd:
        missing = True
    sd = f[11, j]
    if sd > 0.0:
        f[0, j] = _lognormal(f[0, j], sd, z[1, j])
    elif sd != sd:
        missing = True
    if one_layer:
        f[2, j] = f[0, j]
        f[3, j] = f[1, j]
    sd = f[12, j]
    if sd > 0.0:
        f[5, j] = truncated_from(f[5, j], sd, 0.0, math.inf, z[2, j], seed, key, s, 4)
    elif sd != sd:
        missing = True
    sd = f[13, j]
    if sd > 0.0:                 # tan(phi), its sd from phi's by the delta method: sd_phi (1 + tan^2 phi)
        t = f[6, j]
        f[6, j] = truncated_from(t, math.radians(sd) * (1.0 + t * t), 0.0, _TAN60, z[3, j], seed, key, s, 5)
    elif sd != sd:
        missing = True
    sd = f[14, j]
    if sd > 0.0:
        f[7, j] = _lognormal(f[7, j], sd, z[4, j])
    elif sd != sd:
        missing = True
    return missing


#: the percentiles a stochastic map reports
_QS = np.array([0.1, 0.5, 0.9])
#: up to this many samples they are sorted by counting ranks (m^2 compares in SIMD lanes: 4.5 ns a
#: sample at 20 samples and 10.4 at 100, against numba's sort's ~18 and 24-27); beyond, by a sort
_RANK_MAX = 256


@jit
def _rank_sort(v, m, srt):
    """srt[:m] = v[:m] in ascending order: each value goes to its rank, the count of the values
    before it in (value, index) order (ties in index order, as a stable sort puts them)."""
    for i in range(m):
        x = v[i]
        c = 0
        for k in range(m):
            y = v[k]
            c += (y < x) | ((y == x) & (k < i))
        srt[c] = x


@jit
def _percentiles(v, m, ranks, srt, res):
    """numpy's default percentiles (linear between order statistics) :data:`_QS` of v[:m] into
    ``res``; ``ranks`` from :func:`_percentile_ranks`, ``srt`` scratch of at least m (v may be
    reordered)."""
    if m <= _RANK_MAX:
        _rank_sort(v, m, srt)
        o = srt
    else:
        v[:m].sort()
        o = v
    for q in range(_QS.size):
        h = (m - 1) * _QS[q]
        lo = int(math.floor(h))
        a, b = o[ranks[2 * q]], o[ranks[2 * q + 1]]
        res[q] = b if lo >= m - 1 else a + (h - lo) * (b - a)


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
    spd = np.empty((B, N))                 # a cell's samples side by side
    pb = np.empty(B)
    zw = np.empty(B)
    zr = np.empty(B)
    zd = np.empty((5, B if database else 0))
    wsd_b = np.empty(B)
    rsd_b = np.empty(B)
    hi_b = np.empty(B)
    draw_b = np.zeros(B, np.bool_)
    ranks = _percentile_ranks(N)
    srt = np.empty(N)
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
            r = rho[i]
            draw_b[j] = r == r and r < hi
        runs = key_runs(keys, s0, m)
        for s in range(N):
            normals(seed, keys, s0, m, s, 0, runs, pb, zw)
            normals(seed, keys, s0, m, s, 1, runs, pb, zr)
            if database:
                for v in range(5):
                    normals(seed, keys, s0, m, s, 2 + v, runs, pb, zd[v])
            for j in range(m):
                i = s0 + j
                key = keys[i]
                ws[j] = truncated_from(w[i], wsd_b[j], _W_LO, _W_HI, zw[j], seed, key, s, 0) if w[i] == w[i] else w[i]
                r = rho[i]
                rs[j] = truncated_from(r, rsd_b[j], rho_lo, hi_b[j], zr[j], seed, key, s, 1) if draw_b[j] else r
            soil_kernel(cls[s0:s0 + m], ws[:m], rs[:m], temp[s0:s0 + m], depth[s0:s0 + m], sargs, True, f[:, :m],
                        fb[:, :m])
            for j in range(m):
                flags[0, j] = fb[0, j]
                flags[1, j] = fb[1, j]
                flags[2, j] = fb[2, j] and math.isfinite(gf[j])
                if database and flags[2, j] and not fb[0, j] and not fb[1, j] and f[0, j] == f[0, j]:
                    if _draw_parameters(f, j, zd, seed, keys[s0 + j], s) and s == 0:
                        nostd[j] = 1.0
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
                spd[j, s] = v if v == v else 0.0
                if g == 1.0:
                    ngo[j] += 1.0
        for j in range(m):
            c = s0 + j
            if not (ok0[j] and has_power):
                for k in range(4):
                    out[k, c] = np.nan
                out[4, c] = nostd[j] if ok0[j] else 0.0
                continue
            _percentiles(spd[j], N, ranks, srt, pct)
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
