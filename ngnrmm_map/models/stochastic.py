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
from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from ..codes import HEADINGS_DEG
from ..layout import index_of
from ..physics._law import jit, jit_inline
from ..physics.vmath import vexp, vlog
from ..soil.kernel import FB, R, SD_ROWS, SOIL_ROWS, soil_kernel
from .random import VARIABLES, key_runs, normals, truncated_from
from .st_kernel import F as CF, FLAG_ROWS, O, OUTPUTS, SOIL_ROWS as CELL_SOIL_ROWS, Cells, CellTerms, Results, \
    block_gear, cell_flags, st_cells_with, st_scratch
from .terms import COVARIATES, fill_covariates

#: the per-heading rows of a stochastic map where the cells' upslope azimuth is given (bands k
#: = headings 0, 45, ..., 315 deg, as ``speed_by_heading_kph.tif``): the fraction of samples GO in
#: band k (``p_go_hKKK``), the fraction GO in band k and in band k + 1 (mod 8) both
#: (``p_go_pair_hKKK``: what a move whose heading lies between the two bands needs), the band's
#: mean speed over the samples [km/h] (a NOGO sample 0) and its 10th percentile
P_GO_ROWS = tuple(f"p_go_h{h:03d}" for h in HEADINGS_DEG)
P_PAIR_ROWS = tuple(f"p_go_pair_h{h:03d}" for h in HEADINGS_DEG)
MEAN_ROWS = tuple(f"speed_mean_h{h:03d}_kph" for h in HEADINGS_DEG)
P10_ROWS = tuple(f"speed_p10_h{h:03d}_kph" for h in HEADINGS_DEG)
HEADING_ROWS = P_GO_ROWS + P_PAIR_ROWS + MEAN_ROWS + P10_ROWS
#: stack rows a stochastic map adds, in order
ROWS = ("p_go", "speed_p10_kph", "speed_p50_kph", "speed_p90_kph", "db_no_std") + HEADING_ROWS
_ROW = index_of(ROWS, "StochasticRow", __name__)
#: the number of heading bands
NH = len(HEADINGS_DEG)
#: the first row (heading band 0) of each per-heading block of :data:`HEADING_ROWS`; band k is that row + k
_P_GO_H, _P_PAIR_H, _MEAN_H, _P10_H = (ROWS.index(r[0]) for r in (P_GO_ROWS, P_PAIR_ROWS, MEAN_ROWS, P10_ROWS))
_HEADING_BLOCKS = (_P_GO_H, _P_PAIR_H, _MEAN_H, _P10_H)
#: what the sample pass computes per heading (:class:`Headings` ``mode``): nothing, the GO
#: fractions and mean speeds, those and the 10th percentiles
HEADINGS_NONE, HEADINGS_GO, HEADINGS_P10 = 0, 1, 2
#: the per-heading work of a sample pass: ``mode`` (above; a pass with headings needs the cells'
#: aspect), and the cells whose samples are kept: ``idx`` (int64, ascending, into the pass's
#: cells) and ``out`` (samples, 8, len(idx)) float64: each sample's speed in each band [m/s] (0
#: NOGO in that heading, NaN invalid)
Headings = namedtuple("Headings", ("mode", "idx", "out"))
#: no per-heading work
NO_HEADINGS = Headings(HEADINGS_NONE, np.empty(0, np.int64), np.empty((0, NH, 0)))
#: the branch-free passes that compile to SIMD lanes (a test requires vector instructions in each)
SIMD_PASSES = ("_draw_parameters", "_draw_state", "_sort_columns")
#: cells per block of the sample loop (the samples' speeds of a block are kept: N x BLOCK floats)
BLOCK = 256
#: the correlation units, by code
CORRELATION = {"cell": 0, "class": 1, "polygon": 2, "tile": 3}
#: a stochastic pass's draws: the cells' correlation keys (uint64), the state's standard
#: deviations ``w_sd`` [%] and ``rho_sd`` [g/cm3] (size 1: every cell's), the seed, the number of
#: samples, whether the database's spread is drawn, the physical range of dry density, and each
#: sample's moisture deviation per cell (samples x cells, float32; :data:`NO_DEVIATIONS`: none)
Draws = namedtuple("Draws", ("keys", "w_sd", "rho_sd", "seed", "samples", "database", "rho_lo", "rho_hi", "w_dev"))
#: ``Draws.w_dev`` when the moisture is drawn from its sd (no sample's deviation given)
NO_DEVIATIONS = np.empty((0, 0), np.float32)
#: the variables' numbers in the counter (:data:`~ngnrmm_map.models.random.VARIABLES`)
V = index_of(VARIABLES, "Variable", __name__)
#: the database variables drawn per cell (rows of the deviates ``zd``)
DB_VARIABLES = VARIABLES[V.n:]
ZD = index_of(DB_VARIABLES, "DbVariable", __name__)
#: rows of :func:`_draw_parameters`' scratch: the drawn n, k, c, tan(phi), K, whether the cell
#: has one layer (k2, n2 follow k, n), and the bits of its rejected first draws
_DRAW_ROWS = ("n", "k", "c", "tan_phi", "K", "one_layer", "rejected")
DR = index_of(_DRAW_ROWS, "DrawRow", __name__)
#: the bits of a rejected first draw (:data:`DR` ``rejected``)
_REJ_N, _REJ_C, _REJ_PHI = 1, 2, 4
#: the bits of the soil state's rejected first draws
_REJ_W, _REJ_RHO = 1, 2
_N_LO, _N_HI = 0.05, 5.0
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
    moisture_draws: str | None = None     # each sample's moisture deviation (ngnrmm_map.moisture_draws)

    def sources(self) -> list[str]:
        """The sources of uncertainty, as the manifest lists them."""
        out = []
        if self.database:
            out.append("database standard deviations (n, k, c, phi, K)")
        for name, v in (("moisture_sd_pct", self.moisture_sd_pct), ("density_sd_g_cm3", self.density_sd_g_cm3)):
            if isinstance(v, str) or v > 0:
                out.append(f"{name}: {v}")
        if self.moisture_draws:
            out.append(f"moisture_draws: {self.moisture_draws} (each sample's moisture deviation, where it has one)")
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
def _tan_phi_sd(tan_phi, sd_phi_deg):
    """The standard deviation of tan(phi) from phi's [deg] by the delta method: sd_phi (1 + tan^2 phi)."""
    return (sd_phi_deg * _RAD) * (1.0 + tan_phi * tan_phi)


@jit
def _draw_parameters(f, m, draw, z, dr, seed, keys, s0, s, nostd):
    """Draw the ST parameters of the block's columns j < m of the soil rows ``f`` (the soil
    kernel's rows :data:`~ngnrmm_map.soil.kernel.R`, the standard deviations included) in place,
    where ``draw[j]``, from the first draws ``z`` (rows :data:`ZD`: n, k, c, phi, K;
    :func:`~ngnrmm_map.models.random.normals`); at sample 0, ``nostd[j]`` = 1 where a std is
    missing.

    Passes: the two log-normals' exponents (:func:`_lognormal_exponent`) into the scratch ``dr``
    (rows :data:`DR`); every column's values from its first draws into ``dr``, branch-free (SIMD
    lanes: the log-normals' exp, the truncated normals' first draw kept where it lies within the
    bounds); their copy into ``f``; at sample 0 the cells with a std missing; then, for the few
    cells where a truncated normal's first draw was rejected (bits 1 n, 2 c, 4 tan(phi)),
    :func:`truncated_from` (the later draws: the same value as drawing it whole). ``f`` is not
    read and written in one loop (LLVM could not show that the stores do not alias the loads,
    and the loop would stay scalar).
    """
    # the log-normals' exponents first, in a loop of their own: a loop of one long chain of
    # dependent operations (a division, a log, a square root, then an exp) is bound by its
    # latency, and two short loops keep more cells in flight than one long one
    for j in range(m):
        dr[DR.k, j] = _lognormal_exponent(f[R.k1, j], f[R.k1_sd, j], z[ZD.k, j])
        dr[DR.K, j] = _lognormal_exponent(f[R.K, j], f[R.K_sd, j], z[ZD.K, j])
    for j in range(m):
        # (& and | rather than and/or: no short-circuit branches, so the loop vectorises)
        d = draw[j]
        n, sn = f[R.n1, j], f[R.n_sd, j]
        c, sc = f[R.c, j], f[R.c_sd, j]
        t, st = f[R.tan_phi, j], f[R.phi_sd, j]
        xn, xc, xt = n + sn * z[ZD.n, j], c + sc * z[ZD.c, j], t + _tan_phi_sd(t, st) * z[ZD.phi, j]
        xk = _lognormal(f[R.k1, j], f[R.k1_sd, j], dr[DR.k, j])
        xK = _lognormal(f[R.K, j], f[R.K_sd, j], dr[DR.K, j])
        dr[DR.n, j] = xn if (d & (sn > 0.0) & (_N_LO <= xn) & (xn <= _N_HI)) else n
        dr[DR.k, j] = xk if d else f[R.k1, j]
        dr[DR.c, j] = xc if (d & (sc > 0.0) & (xc >= 0.0)) else c
        dr[DR.tan_phi, j] = xt if (d & (st > 0.0) & (0.0 <= xt) & (xt <= _TAN60)) else t
        dr[DR.K, j] = xK if d else f[R.K, j]
    # (apart from the loop above: with more stores in one loop LLVM needs more checks that they
    # do not alias the loads than it makes, and the loop stays scalar)
    for j in range(m):
        d = draw[j]
        n, sn = f[R.n1, j], f[R.n_sd, j]
        c, sc = f[R.c, j], f[R.c_sd, j]
        t, st = f[R.tan_phi, j], f[R.phi_sd, j]
        xn, xc, xt = n + sn * z[ZD.n, j], c + sc * z[ZD.c, j], t + _tan_phi_sd(t, st) * z[ZD.phi, j]
        dr[DR.one_layer, j] = 1.0 if (d & (f[R.layer_depth, j] == math.inf)) else 0.0
        dr[DR.rejected, j] = (_REJ_N if (d & (sn > 0.0) & ((xn < _N_LO) | (xn > _N_HI) | (xn != xn))) else 0.0) + \
            (_REJ_C if (d & (sc > 0.0) & (not xc >= 0.0)) else 0.0) + \
            (_REJ_PHI if (d & (st > 0.0) & ((xt < 0.0) | (xt > _TAN60) | (xt != xt))) else 0.0)
    for j in range(m):
        one = dr[DR.one_layer, j] != 0.0
        f[R.n1, j] = dr[DR.n, j]
        f[R.k1, j] = dr[DR.k, j]
        f[R.c, j] = dr[DR.c, j]
        f[R.tan_phi, j] = dr[DR.tan_phi, j]
        f[R.K, j] = dr[DR.K, j]
        if one:
            f[R.k2, j] = dr[DR.k, j]
            f[R.n2, j] = dr[DR.n, j]
    if s == 0:                                  # a std missing: counted at the first sample
        for j in range(m):
            d = draw[j]
            missing = False
            for r in range(SOIL_ROWS, SOIL_ROWS + SD_ROWS):
                missing |= f[r, j] != f[r, j]
            if d & missing:
                nostd[j] = 1.0
    for j in range(m):
        fix = int(dr[DR.rejected, j])
        if fix == 0:
            continue
        key = keys[s0 + j]
        if fix & _REJ_N:                        # rejected first draws: f still holds the mean
            f[R.n1, j] = truncated_from(f[R.n1, j], f[R.n_sd, j], _N_LO, _N_HI, z[ZD.n, j], seed, key, s, V.n)
            if f[R.layer_depth, j] == math.inf:
                f[R.n2, j] = f[R.n1, j]
        if fix & _REJ_C:
            f[R.c, j] = truncated_from(f[R.c, j], f[R.c_sd, j], 0.0, math.inf, z[ZD.c, j], seed, key, s, V.c)
        if fix & _REJ_PHI:                      # tan(phi), its sd from phi's by the delta method
            t = f[R.tan_phi, j]
            f[R.tan_phi, j] = truncated_from(t, _tan_phi_sd(t, f[R.phi_sd, j]), 0.0, _TAN60, z[ZD.phi, j], seed, key,
                                             s, V.phi)


#: the percentiles a stochastic map reports
_QS = np.array([0.1, 0.5, 0.9])
#: the 10th percentile's place in :data:`_QS` (the per-heading p10 rows)
_Q10 = int(np.flatnonzero(_QS == 0.1)[0])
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


#: the block's state draws (:func:`_draw_state`): the first draws' deviates ``zw``, ``zr``, the
#: cells' sds ``wsd``, ``rsd``, the density's upper bound ``hi``, whether the cell's moisture and
#: density are drawn (``wdr``, ``rdr``: 1 or 0), the drawn ``ws``, ``rs``, the rejected bits ``fix``
#: and the sample's given moisture deviations ``dev`` (NaN: none given)
_StateScratch = namedtuple("_StateScratch", ("zw", "zr", "wsd", "rsd", "hi", "wdr", "rdr", "ws", "rs", "fix", "dev"))


@jit
def _state_bounds(s0, m, inp, draws, slot_of_code, gs_cls, sc):
    """What the samples of a block share: the state's sds and the density's upper bound (the
    physical range, and 0.98 Gs of the cell's class: a soil has voids), and which cells draw."""
    w_sd, rho_sd, rho_hi = draws.w_sd, draws.rho_sd, draws.rho_hi
    given = draws.w_dev.shape[0] > 0
    cls, w, rho = inp.cls, inp.w, inp.rho
    wsd, rsd, hi_b, wdr, rdr = sc.wsd, sc.rsd, sc.hi, sc.wdr, sc.rdr
    for j in range(m):
        i = s0 + j
        wsd[j] = w_sd[0] if w_sd.size == 1 else w_sd[i]
        rsd[j] = rho_sd[0] if rho_sd.size == 1 else rho_sd[i]
        code = cls[i]
        slot = slot_of_code[code] if 0 <= code < slot_of_code.size else -1
        hi = rho_hi if slot < 0 else min(rho_hi, 0.98 * gs_cls[slot])
        hi_b[j] = hi
        r, wi = rho[i], w[i]
        wdr[j] = 1.0 if (wi == wi and (wsd[j] > 0.0 or given)) else 0.0
        rdr[j] = 1.0 if (r == r and r < hi and rsd[j] > 0.0) else 0.0


@jit
def _draw_state(s0, m, s, inp, draws, sc):
    """The soil state of sample s of the block's cells into ``sc.ws``, ``sc.rs``: the first draws
    branch-free (SIMD lanes), then the few rejected ones (:func:`truncated_from`). Where the run
    gives each sample's moisture deviation (``draws.w_dev``, samples x cells: a conditional
    simulation, ``assimilate``), the moisture is the cell's plus it, held in the moisture's range
    (a NaN deviation: the cell draws from its sd as without)."""
    w, rho, keys, seed, rho_lo = inp.w, inp.rho, draws.keys, draws.seed, draws.rho_lo
    dev = draws.w_dev
    given = dev.shape[0] > 0
    zw, zr, wsd, rsd, hi = sc.zw, sc.zr, sc.wsd, sc.rsd, sc.hi
    wdr, rdr, ws, rs, rejected, devs = sc.wdr, sc.rdr, sc.ws, sc.rs, sc.fix, sc.dev
    # the deviations copied first: a load under a condition keeps the loop below scalar where the
    # CPU has no masked loads (AVX2)
    if given:
        devs[:m] = dev[s, s0:s0 + m]
    else:
        devs[:m] = np.nan
    for j in range(m):
        wi, ri = w[s0 + j], rho[s0 + j]
        d = devs[j]
        x = wi + (d if d == d else wsd[j] * zw[j])
        y = ri + rsd[j] * zr[j]
        dw, dr_ = wdr[j] != 0.0, rdr[j] != 0.0
        okw = (_W_LO <= x) & (x <= _W_HI)
        okr = (rho_lo <= y) & (y <= hi[j])
        ws[j] = x if (dw & okw) else wi
        rs[j] = y if (dr_ & okr) else ri
        rejected[j] = (_REJ_W if (dw & (not okw)) else 0.0) + (_REJ_RHO if (dr_ & (not okr)) else 0.0)
    for j in range(m):
        fix = int(rejected[j])
        if fix == 0:
            continue
        i = s0 + j
        key = keys[i]
        if fix & _REJ_W:
            d = dev[s, i] if given else np.nan
            ws[j] = min(max(w[i] + d, _W_LO), _W_HI) if d == d else \
                truncated_from(w[i], wsd[j], _W_LO, _W_HI, zw[j], seed, key, s, V.moisture)
        if fix & _REJ_RHO:
            rs[j] = truncated_from(rho[i], rsd[j], rho_lo, hi[j], zr[j], seed, key, s, V.density)


@jit
def _summarise(s0, m, spd, ngo, ok0, nostd, has_power, draws, sort, out):
    """P(GO), the speed percentiles and the missing-std flag of the block's cells into ``out``
    (rows :data:`ROWS`) from the samples' speeds ``spd`` (sample-major) and GO counts ``ngo``;
    ``sort`` is (ranks, P, pcs, one, pct): the percentiles' ranks, the network's padded size, and
    the scratch of the two sorts."""
    N = draws.samples
    ranks, P, pcs, one, pct = sort
    by_columns = N <= _NETWORK_MAX
    if by_columns:
        _percentiles_columns(spd, N, P, m, ranks, pcs)
    for j in range(m):
        c = s0 + j
        if not (ok0[j] and has_power):
            for k in range(_ROW.db_no_std):
                out[k, c] = np.nan
            out[_ROW.db_no_std, c] = nostd[j] if ok0[j] else 0.0
            continue
        if by_columns:
            for q in range(_QS.size):
                pct[q] = pcs[q, j]
        else:                               # beyond the network: the cell's samples, sorted alone
            one[:] = spd[:N, j]
            _percentiles(one, N, ranks, pct)
        out[_ROW.p_go, c] = ngo[j] / N
        for q in range(_QS.size):                   # the percentile rows, in the order of _QS
            out[_ROW.speed_p10_kph + q, c] = pct[q]
        out[_ROW.db_no_std, c] = nostd[j]


@jit
def _heading_samples(s, m, hs, hgo, hpair, hsum, hspd, mode):
    """Count sample s of the block's per-heading speeds ``hs`` (8, m) [m/s]: GO per band and per
    pair of neighbouring bands, the speeds' sum [km/h] and, with :data:`HEADINGS_P10`, the speed
    itself into ``hspd[k, s]`` (a NOGO or invalid sample 0)."""
    for k in range(NH):
        k2 = (k + 1) % NH
        for j in range(m):
            v = hs[k, j]
            go = v > 0.0
            hgo[k, j] += 1.0 if go else 0.0
            hpair[k, j] += 1.0 if (go & (hs[k2, j] > 0.0)) else 0.0
            kph = v * 3.6 if go else 0.0
            hsum[k, j] += kph
    if mode == HEADINGS_P10:
        for k in range(NH):
            for j in range(m):
                v = hs[k, j]
                hspd[k, s, j] = v * 3.6 if v > 0.0 else 0.0


@jit
def _heading_summary(s0, m, ok0, has_power, N, counts, hspd, mode, sort, out):
    """The per-heading rows (:data:`HEADING_ROWS`) of the block's cells into ``out`` from the
    counts (GO per band, GO per pair of bands, the speeds' sum) and, with :data:`HEADINGS_P10`,
    the samples' speeds ``hspd`` (8, P, m): their 10th percentile as the map's percentiles are
    taken (:func:`_percentiles_columns`, or a sort per cell beyond the network). NaN where the
    cell is invalid or the gear has no powertrain; every heading row NaN without headings."""
    hgo, hpair, hsum = counts
    ranks, P, pcs, one, pct = sort
    by_columns = N <= _NETWORK_MAX
    if mode == HEADINGS_NONE:
        for r in range(_P_GO_H, _P_GO_H + len(HEADING_ROWS)):
            for j in range(m):
                out[r, s0 + j] = np.nan
        return
    for k in range(NH):
        if mode == HEADINGS_P10 and by_columns:
            _percentiles_columns(hspd[k], N, P, m, ranks, pcs)
        for j in range(m):
            c = s0 + j
            if not (ok0[j] and has_power):
                for r0 in _HEADING_BLOCKS:
                    out[r0 + k, c] = np.nan
                continue
            out[_P_GO_H + k, c] = hgo[k, j] / N
            out[_P_PAIR_H + k, c] = hpair[k, j] / N
            out[_MEAN_H + k, c] = hsum[k, j] / N
            if mode != HEADINGS_P10:
                out[_P10_H + k, c] = np.nan
            elif by_columns:
                out[_P10_H + k, c] = pcs[_Q10, j]
            else:
                one[:] = hspd[k, :N, j]
                _percentiles(one, N, ranks, pct)
                out[_P10_H + k, c] = pct[_Q10]


@jit
def sample_pass(inp, model, draws, out, heads):
    """The stochastic rows (:data:`ROWS`) of a chunk's cells into ``out`` (len(ROWS), n) float32.

    ``inp`` the cells (:class:`~ngnrmm_map.models.simple_terramechanics.MapInputs`; its aspect
    for the per-heading rows), ``model`` their
    :class:`~ngnrmm_map.models.simple_terramechanics.CellModel` (a gear column per cell),
    ``draws`` the :class:`Draws`, ``heads`` the :class:`Headings` (:data:`NO_HEADINGS`: none).
    Per block of :data:`BLOCK` cells and sample: the deviates
    (:func:`~ngnrmm_map.models.random.normals`), the soil state (:func:`_draw_state`), the soil
    kernel, the database's parameters (:func:`_draw_parameters`), the ST cell (with the speed in
    each heading band where ``heads.mode`` asks); then the block's summary (:func:`_summarise`,
    :func:`_heading_summary`). The samples of the cells ``heads.idx`` are kept in ``heads.out``.
    """
    n = inp.cls.size
    B = BLOCK
    N = draws.samples
    database = draws.database
    seed, keys = draws.seed, draws.keys
    nf = SOIL_ROWS + (SD_ROWS if database else 0)
    f = np.empty((nf, B))
    fb = np.empty((len(FB), B), np.bool_)
    flags = np.empty((len(FLAG_ROWS), B), np.bool_)
    res = np.empty((len(OUTPUTS), B))
    lf = np.empty(B, np.uint8)
    gf = np.empty(B)
    by_columns = N <= _NETWORK_MAX
    P = 1 if by_columns else N             # the samples' rows, padded to a power of two for the network
    while P < N:
        P *= 2
    spd = np.empty((P, B))                 # a block's speeds, sample-major: a sample's cells side by side
    sort = (_percentile_ranks(N), P, np.empty((_QS.size, B)), np.empty(N if not by_columns else 0),
            np.empty(_QS.size))
    pb = np.empty(B)
    sc = _StateScratch(np.empty(B), np.empty(B), np.empty(B), np.empty(B), np.empty(B), np.empty(B), np.empty(B),
                       np.empty(B), np.empty(B), np.empty(B), np.empty(B))
    zd = np.empty((len(DB_VARIABLES), B if database else 0))
    dr = np.empty((len(_DRAW_ROWS), B if database else 0))
    draw_p = np.zeros(B, np.bool_)
    starts = np.empty(B + 1, np.int64)
    ngo = np.zeros(B)
    ok0 = np.zeros(B, np.bool_)
    nostd = np.zeros(B)
    mode = heads.mode if inp.aspect.size > 0 else HEADINGS_NONE
    hb = B if mode != HEADINGS_NONE else 0
    af = np.empty(hb)
    hs = np.empty((NH, hb))
    counts = (np.zeros((NH, hb)), np.zeros((NH, hb)), np.zeros((NH, hb)))
    hspd = np.empty((NH, P if mode == HEADINGS_P10 else 0, hb if mode == HEADINGS_P10 else 0))
    keep, kept = heads.idx, heads.out
    nk = keep.size if mode != HEADINGS_NONE else 0
    q = 0                                  # the next kept cell
    with_terms = model.codes.size > 0
    cov = np.full((len(COVARIATES), B if with_terms else 0), np.nan)
    scratch = st_scratch()
    sargs = model.sargs
    grade, cls, temp, depth, aspect = inp.grade, inp.cls, inp.temp, inp.depth, inp.aspect
    zw, zr, wdr, rdr, ws, rs = sc.zw, sc.zr, sc.wdr, sc.rdr, sc.ws, sc.rs
    for s0 in range(0, n, B):
        m = min(B, n - s0)
        e = s0 + m
        for j in range(m):
            gf[j] = grade[s0 + j]
            ngo[j] = 0.0
            nostd[j] = 0.0
        if mode != HEADINGS_NONE:
            for j in range(m):
                af[j] = aspect[s0 + j]
            for c_ in counts:
                c_[:, :m] = 0.0
        q0 = q                              # the kept cells of this block: keep[q0:q]
        while q < nk and keep[q] < e:
            q += 1
        _state_bounds(s0, m, inp, draws, sargs.slot_of_code, sargs.gs, sc)
        runs = key_runs(keys, s0, m, starts)
        w_drawn, r_drawn = False, False             # no deviates where no cell of the block has a spread
        for j in range(m):
            w_drawn |= wdr[j] != 0.0
            r_drawn |= rdr[j] != 0.0
        if not w_drawn:
            zw[:m] = 0.0
        if not r_drawn:
            zr[:m] = 0.0
        gb = block_gear(model.gear, s0, e)
        for s in range(N):
            if w_drawn:
                normals(seed, keys, s0, m, s, V.moisture, runs, starts, pb, zw)
            if r_drawn:
                normals(seed, keys, s0, m, s, V.density, runs, starts, pb, zr)
            if database:
                for v in range(len(DB_VARIABLES)):
                    normals(seed, keys, s0, m, s, V.n + v, runs, starts, pb, zd[v])
            _draw_state(s0, m, s, inp, draws, sc)
            soil_kernel(cls[s0:e], ws[:m], rs[:m], temp[s0:e], depth[s0:e], sargs, True, f[:, :m], fb[:, :m])
            cell_flags(fb, gf, m, flags)
            for j in range(m):
                draw_p[j] = database and flags[CF.valid, j] and not fb[FB.firm, j] and not fb[FB.impassable, j] \
                    and f[R.k1, j] == f[R.k1, j]
            if database:
                _draw_parameters(f, m, draw_p, zd, dr, seed, keys, s0, s, nostd)
            if with_terms:
                fill_covariates(cov, m, model.slip[0], model.pass_number, f[R.saturation], ws, gf)
            st_cells_with(scratch, Cells(f[:len(CELL_SOIL_ROWS)], flags[:, :m], gf[:m], model.slip, gb,
                                         model.has_power, inp.vmax[s0:e]),
                          CellTerms(model.codes, model.params, cov[:, :m]), model.tables,
                          Results(res[:, :m], lf[:m], af[:m], hs[:, :m]))
            for j in range(m):
                if s == 0:
                    ok0[j] = flags[CF.valid, j]
                v = res[O.speed_kph, j]
                spd[s, j] = v if v == v else 0.0
                if res[O.go, j] == 1.0:
                    ngo[j] += 1.0
            if mode != HEADINGS_NONE:
                _heading_samples(s, m, hs, counts[0], counts[1], counts[2], hspd, mode)
                for t in range(q0, q):
                    for k in range(NH):
                        kept[s, k, t] = hs[k, keep[t] - s0]
        _summarise(s0, m, spd, ngo, ok0, nostd, model.has_power, draws, sort, out)
        _heading_summary(s0, m, ok0, model.has_power, N, counts, hspd, mode, sort, out)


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
