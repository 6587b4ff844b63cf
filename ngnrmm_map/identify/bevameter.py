"""Bevameter data reduction: plate pressure-sinkage (p-z) curves and shear-ring (tau-j) curves.

Pure functions of arrays (and, at the top, of plain Python lists of runs). No file I/O.

Units (kPa-based, as the soil database): pressure p and shear stress tau [kPa], sinkage z and
shear displacement j [m], plate dimension b [m]. Bernstein k [kPa/m^n] (= kN/m^(n+2)); Bekker
kc [kN/m^(n+1)], kphi [kN/m^(n+2)]; Reece k'c [kPa], k'phi [kN/m^3] (= kPa/m); Wong's
equivalent k_eq [kN/m^(n+2)]; cohesion c [kPa], friction angle phi [deg], shear modulus K [m].
Bekker's b is the smaller side of the loaded area: the radius of a circular plate, the width
(smaller side) of a rectangular one.

Methods
-------
- **Bernstein per run.** p = k (z - z0)^n, fitted by Wong's weighted least squares: minimise
  sum p^2 (ln p - ln k - n ln(z - z0))^2. The weights p^2 make the log-space fit approximate a
  least-squares fit of the pressures themselves, so the fit is not dominated by the many small
  pressures at the start of a curve [1, 2].
- **Fluff offset (regime A of the seed [4]).** A sinkage offset z0 >= 0 before the soil carries
  load is found by a one-dimensional search that minimises the pressure RMSE of the weighted fit;
  in ``fluff="auto"`` mode it is kept only if it lowers the RMSE by at least
  :data:`FLUFF_MIN_GAIN` (5 %) and :func:`fluff_offset_objection` finds it neither contradicted
  by loaded points below it, nor at the search bound, nor unobserved; otherwise z0 = 0 and the
  reason is recorded. Points at z <= z0 are predicted as p = 0.
- **Failure (regime C [4]; general and local shear failure [6]).** :func:`detect_failure` finds
  a load peak (a running maximum followed by a drop beyond the points' noise margins) or, without
  one, a load plateau. By default the law is fitted up to the failure point, whose pressure is
  the run's pmax.
- **Inflection (regimes B to C [4]).** The curve is binned in ln z and a continuous two-segment
  line (hinge) is fitted to ln p vs ln z. An inflection is reported when the local slope changes
  by at least :data:`INFLECTION_MIN_SLOPE_CHANGE` and the hinge removes at least
  :data:`INFLECTION_MIN_SSE_GAIN` of the single line's squared error. The main fit still spans the
  whole fitted pressure range; both branches are fitted and reported, and the caller may restrict
  the fit with ``pmax_kPa`` (fit only pressures up to the application's range, as the seed asks).
- **pmax.** The largest pressure in the fitted data: the law must not be used above it [4].
- **Bekker over plate sizes (Wong's method [1, 2]).** One common n by a joint weighted
  regression (one intercept ln k_j per plate size j, one slope n; weights p^2), then kc, kphi
  from k_j = kc/b_j + kphi (exact for two sizes, least squares for more). Reece [3]:
  k_j b_j^n = k'c + k'phi b_j. Wong's equivalent k: one width-independent k_eq with the common n,
  from the same weighted regression with a single intercept.
- **One plate size.** The common n and Wong's k_eq are identified; kc, kphi (and Reece's k'c,
  k'phi) are null, with the reason.
- **Size dependence of n.** Per-size n against the run-to-run spread of n, and the lack of fit
  of one n for all sizes (pressure RMSE of one law, one law per size, one law per run).
- **Confidence intervals.** (a) From the weighted fit covariance (delta method); these treat
  the points of a curve as independent and so understate the uncertainty of densely sampled,
  autocorrelated curves. (b) A seeded bootstrap over runs, resampling runs with replacement
  within each plate size: the spread of repeated experiments that the STANREC draft asks for
  (item 5). Moduli spreads are taken over z_ref-equivalents k z_ref^(n_b - n) (z_ref 0.05 m),
  as the database does (docs/st_database.md, R03).
- **Shear.** Per run a least-squares Janosi-Hanamoto fit tau = tau_max (1 - exp(-j/K)) [5];
  the run's peak is tau_max, or, where the curve rises to a peak and falls to a lower residual
  stress (a brittle soil, by :data:`HUMP_MIN_DROP`), the measured peak (largest 5-point moving
  mean) with K fitted up to it. Mohr-Coulomb envelope tau_peak = c + sigma tan(phi) by least
  squares over runs at two or more normal pressures; K = mean over runs.

References
----------
[1] Wong, J.Y. (1980). Data processing methodology in the characterization of the mechanical
    properties of terrain. Journal of Terramechanics 17(1), 13-41.
[2] Wong, J.Y. *Theory of Ground Vehicles* (4th ed., 2008), ch. 2; *Terramechanics and Off-Road
    Vehicle Engineering* (2nd ed., 2010), ch. 2 (weighted least squares; equivalent k).
[3] Reece, A.R. (1965). Principles of soil-vehicle mechanics. Proc. IMechE 180(2A).
[4] McCullough et al., Simple Terramechanics in NG-NRMM (seeds): p-z regimes A-D; "P-Z power
    law model parameters must be selected to represent the operational range of ground
    pressures"; CDT bevameter tables (Bekker-Wong and Wong Keq methods).
[5] Janosi, Z., Hanamoto, B. (1961). The analytical determination of drawbar pull as a function
    of slip for tracked vehicles in deformable soils. Proc. 1st ISTVS Conference, Turin.
[6] Vesic, A.S. (1973). Analysis of ultimate loads of shallow foundations. Journal of the Soil
    Mechanics and Foundations Division, ASCE 99(SM1), 45-73 (general, local and punching shear
    failure).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np
from scipy import optimize, stats

from ..errors import InputError

#: Reference sinkage for z_ref-equivalent moduli spreads [m] (same as the database).
Z_REF_M = 0.05
#: Fluff offset kept in ``auto`` mode only if it lowers the pressure RMSE by this fraction.
FLUFF_MIN_GAIN = 0.05
#: The fluff offset is searched between 0 and the sinkage where p first reaches this fraction of
#: the run's largest pressure.
FLUFF_SEARCH_FRACTION = 0.10
#: Inflection: least change of the local log-log slope, and least fraction of the single
#: line's squared error that the two-segment fit removes.
INFLECTION_MIN_SLOPE_CHANGE = 0.3
INFLECTION_MIN_SSE_GAIN = 0.5
#: Inflection detection uses points with p above this fraction of the run's largest pressure,
#: averaged in this many bins of ln z.
INFLECTION_P_FLOOR = 0.05
INFLECTION_BINS = 30
#: Fewest points a run must have (with p > 0) for a fit.
MIN_POINTS = 5
#: A fitted fluff offset is "at the search bound" when it lies in this upper share of the stretch
#: between the last unloaded point (p <= the floor below) and the upper end of the search range.
FLUFF_BOUND_SHARE = 0.5
#: A fitted fluff offset is "contradicted" by a point at sinkage z <= z0 (where the law predicts
#: p = 0) whose pressure exceeds this fraction of the run's largest pressure (half the fraction
#: FLUFF_SEARCH_FRACTION that ends the search range), and "unobserved" when the curve's first
#: point already exceeds it.
FLUFF_CONTRADICT_FRACTION = 0.05
#: Failure (bearing capacity) of a plate curve. Only points at or above FAILURE_P_FLOOR of the
#: run's largest pressure can be failure points.
FAILURE_P_FLOOR = 0.25
#: Load peak (general shear failure): a new running maximum of the pressure such that the points
#: after it at sinkages at least PEAK_MIN_SPAN (relative) beyond the peak's, before the pressure
#: regains it, are at least PEAK_MIN_POINTS and their median is PEAK_MIN_DROP or more below it.
PEAK_MIN_DROP = 0.025
PEAK_MIN_POINTS = 2
PEAK_MIN_SPAN = 0.10
#: Load plateau (local shear failure, no drop): the log slope d ln p / d ln z over PLATEAU_SPAN
#: (relative) more sinkage, plus twice its standard error, is below PLATEAU_MAX_SLOPE and at
#: least PLATEAU_MIN_SLOPE_FALL below the log slope of the curve before it.
PLATEAU_SPAN = 0.15
PLATEAU_MAX_SLOPE = 0.2
PLATEAU_MIN_SLOPE_FALL = 0.3
#: A shear curve is "humped" (brittle: a peak, then a lower residual stress) when its measured
#: peak exceeds the mean stress of the last 20 % of the displacement by this fraction (and by
#: three times the point-to-point scatter, std(diff(tau))/sqrt(2)).
HUMP_MIN_DROP = 0.05


class FitError(InputError):
    """Test data cannot be reduced to parameters (too few points, plate sizes or pressures ...).

    An :class:`~ngnrmm_map.errors.InputError`: the message names the file, the column and the
    problem.
    """

    def __init__(self, problem: str, *, path=None, column=None):
        self.column = column
        if column is not None:
            problem = f"column '{column}': {problem}"
        super().__init__(problem, path=path)

    @classmethod
    def from_input_error(cls, exc: InputError, what=None) -> "FitError":
        """The same file, column and problem as a FitError (``what``: the layer that is the
        table itself, not a column)."""
        return cls(exc.problem, path=exc.path, column=None if exc.layer == what else exc.layer)


# =========================================================================== weighted lines
def _wls_line(x, y, w):
    """Weighted least-squares line y = a + s x. Returns a, s, cov(a, s) (2x2), dof, sse_w."""
    W = w.sum()
    xm = (w * x).sum() / W
    ym = (w * y).sum() / W
    sxx = (w * (x - xm) ** 2).sum()
    if not sxx > 0:
        raise FitError("sinkage does not vary over the fitted points")
    s = (w * (x - xm) * (y - ym)).sum() / sxx
    a = ym - s * xm
    r = y - a - s * x
    dof = len(x) - 2
    sse = float((w * r * r).sum())
    s2 = sse / dof if dof > 0 else np.nan
    cov = s2 * np.array([[1.0 / W + xm * xm / sxx, -xm / sxx], [-xm / sxx, 1.0 / sxx]])
    return float(a), float(s), cov, dof, sse


def _pct(fraction) -> str:
    """A fraction as the documents write it: 0.05 -> '5 %'."""
    return f"{100 * fraction:.3g} %"


def _t95(dof):
    return float(stats.t.ppf(0.975, dof)) if dof and dof > 0 else np.nan


# =========================================================================== Bernstein per run
@dataclass(frozen=True)
class BernsteinFit:
    """p = k (z - z0)^n on one curve. k [kPa/m^n], z0 [m], pressures [kPa]."""

    k: float
    n: float
    z0_m: float
    rmse_kPa: float
    r_squared: float
    n_points: int            # points of the fitted range (all, incl. p <= 0 and z <= z0)
    n_log_points: int        # points used in the log fit (p > 0, z > z0)
    pmax_kPa: float          # largest pressure in the fitted data
    z_max_m: float
    cov_lnk_n: np.ndarray    # weighted-fit covariance of (ln k, n)
    dof: int
    fluff: dict = field(default_factory=dict)
    failure: dict = field(default_factory=dict)
    inflection: dict = field(default_factory=dict)
    range_mask: Optional[np.ndarray] = None   # the points of the input curve in the fitted range

    @property
    def n_se(self) -> float:
        return float(np.sqrt(self.cov_lnk_n[1, 1]))

    @property
    def lnk_se(self) -> float:
        return float(np.sqrt(self.cov_lnk_n[0, 0]))

    def ci95(self) -> dict:
        """95 % intervals from the fit covariance (t distribution; points treated as independent)."""
        t = _t95(self.dof)
        return {"n": [self.n - t * self.n_se, self.n + t * self.n_se],
                "k_kPa_m_n": [self.k * np.exp(-t * self.lnk_se), self.k * np.exp(t * self.lnk_se)]}

    def predict(self, z):
        """Pressure [kPa] at sinkage z [m]."""
        return self.k * np.maximum(np.asarray(z, dtype=float) - self.z0_m, 0.0) ** self.n


def pressure_range_mask(p, pmax_kPa=None):
    """Points of a loading curve up to (not including) the first pressure above ``pmax_kPa``.

    With ``pmax_kPa`` None every point is kept.
    """
    p = np.asarray(p, dtype=float)
    if pmax_kPa is None:
        return np.ones(p.shape, dtype=bool)
    above = np.flatnonzero(p > pmax_kPa)
    mask = np.ones(p.shape, dtype=bool)
    if above.size:
        mask[above[0]:] = False
    return mask


def _log_points(z, p, z0):
    ok = (p > 0) & (z > z0)
    x = np.log(z[ok] - z0)
    y = np.log(p[ok])
    return ok, x, y, p[ok] ** 2


def _fit_at_offset(z, p, z0):
    ok, x, y, w = _log_points(z, p, z0)
    if ok.sum() < MIN_POINTS:
        raise FitError(f"fewer than {MIN_POINTS} points with positive pressure beyond the offset")
    a, n, cov, dof, _ = _wls_line(x, y, w)
    k = float(np.exp(a))
    pred = k * np.maximum(z - z0, 0.0) ** n
    rmse = float(np.sqrt(np.mean((p - pred) ** 2)))
    return k, n, cov, dof, rmse, int(ok.sum()), pred


def find_fluff_offset(z, p, n_grid: int = 41):
    """Sinkage offset z0 [m] that minimises the pressure RMSE of the weighted Bernstein fit.

    Searched in [0, z_hi], z_hi the sinkage at which p first reaches FLUFF_SEARCH_FRACTION of the
    largest pressure (at most the 90 % quantile of z): a grid of ``n_grid`` offsets, then a
    bounded scalar minimisation around the best one. Returns (z0, rmse_kPa, z_hi).
    """
    z = np.asarray(z, dtype=float)
    p = np.asarray(p, dtype=float)
    reach = np.flatnonzero(p >= FLUFF_SEARCH_FRACTION * p.max())
    z_hi = float(z[reach[0]]) if reach.size else 0.0
    z_hi = min(z_hi, float(np.quantile(z, 0.9)))
    if not z_hi > 0:
        return 0.0, _fit_at_offset(z, p, 0.0)[4], 0.0

    def rmse(z0):
        try:
            return _fit_at_offset(z, p, z0)[4]
        except FitError:
            return np.inf

    grid = np.linspace(0.0, z_hi, n_grid)
    vals = np.array([rmse(g) for g in grid])
    i = int(np.argmin(vals))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, n_grid - 1)]
    if hi > lo:
        res = optimize.minimize_scalar(rmse, bounds=(lo, hi), method="bounded",
                                       options={"xatol": 1e-4 * z_hi})
        if res.fun < vals[i]:
            return float(res.x), float(res.fun), z_hi
    return float(grid[i]), float(vals[i]), z_hi


def fluff_offset_objection(z, p, z0, z_hi) -> Optional[str]:
    """Why a fitted fluff offset z0 [m] is not a regime-A dead zone, or None if nothing objects.

    The floor is FLUFF_CONTRADICT_FRACTION of the run's largest pressure [kPa]. In this order:

    - **Contradicted**: points at z <= z0, where the offset law predicts p = 0, carry more than
      the floor.
    - **At the search bound**: z0 lies in the upper FLUFF_BOUND_SHARE of the stretch from the
      last point before z_hi that carries no more than the floor (z = 0 if none) to the search's
      upper end z_hi [m], the first point with p >= FLUFF_SEARCH_FRACTION of the largest
      pressure. The fit has pushed the offset against the first loaded point instead of
      placing it where the unloaded points end: on a curve that starts steeply and then
      flattens, shifting z lets p = k (z - z0)^n mimic the bend. (Where the onset falls between
      two coarsely spaced points, a true offset in the upper half of the gap is rejected too:
      the data do not place it.)
    - **Unobserved**: the curve's first point already carries more than the floor, so no
      measured point shows the unloaded zone the offset stands for.

    Example: a curve p = 9000 z^0.5 carries load from its first point, so an offset of 2 mm is
    contradicted by the four points at z = 0.5, 1.0, 1.5 and 2.0 mm (the least of them
    9000 x 0.0005^0.5 = 201 kPa, against 5 % of 9000 x 0.03^0.5 = 77.9 kPa).

    >>> z = np.linspace(0.0005, 0.03, 60)
    >>> fluff_offset_objection(z, 9000 * z ** 0.5, 0.002, 0.01)
    'contradicted by 4 points with p > 77.9 kPa (5 % of the largest pressure) below it'
    """
    z = np.asarray(z, dtype=float)
    p = np.asarray(p, dtype=float)
    if not z0 > 0:
        return None
    floor = FLUFF_CONTRADICT_FRACTION * float(p.max())
    share = f"{_pct(FLUFF_CONTRADICT_FRACTION)} of the largest pressure"
    loaded = int(((z <= z0) & (p > floor)).sum())
    if loaded:
        return f"contradicted by {loaded} point{'s' if loaded > 1 else ''} with p > {floor:.3g} kPa ({share}) below it"
    unloaded = z[(z < z_hi) & (p <= floor)]
    z_a = float(unloaded.max()) if unloaded.size else 0.0
    if z0 > z_a + (1.0 - FLUFF_BOUND_SHARE) * (z_hi - z_a):
        return f"at search bound ({1e3 * z0:.3g} mm of a search range 0-{1e3 * z_hi:.3g} mm)"
    if p[0] > floor:
        return (f"unobserved: the curve's first point ({1e3 * z[0]:.3g} mm) already carries {p[0]:.3g} kPa, over "
                f"{share}, so no point shows an unloaded zone")
    return None


def point_scatter(z, p, floor=0.0) -> float:
    """Robust relative point scatter of a curve: sigma / p of one pressure reading.

    Each interior point with p >= ``floor`` [kPa] (and z, p > 0) is compared in log-log space
    with the straight line through its two neighbours: d_i = ln p_i - line_i. For independent
    relative scatter sigma/p and evenly spaced points var(d) = 1.5 (sigma/p)^2, so
    sigma/p = 1.4826 median|d| / sqrt(1.5). A power law is straight in log-log space, so only
    the curve's departures from one (bends, peaks) add to |d|; on coarsely sampled curves the
    estimate errs high, which makes the tests it feeds stricter. 0 with fewer than three points.

    >>> z = np.linspace(0.01, 0.05, 9)
    >>> point_scatter(z, 800 * z ** 0.7)
    0.0
    """
    z = np.asarray(z, dtype=float)
    p = np.asarray(p, dtype=float)
    ok = (z > 0) & (p > 0)
    x, y, p = np.log(z[ok]), np.log(p[ok]), p[ok]
    i = np.arange(1, len(p) - 1)
    i = i[(p[i] >= floor) & (x[i + 1] > x[i - 1])]
    if not i.size:
        return 0.0
    t = (x[i] - x[i - 1]) / (x[i + 1] - x[i - 1])
    d = np.abs(y[i] - (y[i - 1] + t * (y[i + 1] - y[i - 1])))
    return float(1.4826 * np.median(d) / np.sqrt(1.5))


def _log_slope(z, p, idx):
    """Unweighted least-squares slope of ln p on ln z over the points ``idx`` (z, p > 0), and
    the sum of squares of ln z about its mean (0: no slope)."""
    idx = idx[(z[idx] > 0) & (p[idx] > 0)]
    if len(idx) < 2:
        return np.nan, 0.0
    x, y = np.log(z[idx]), np.log(p[idx])
    sxx = float(((x - x.mean()) ** 2).sum())
    return (float(((x - x.mean()) * (y - y.mean())).sum() / sxx) if sxx > 0 else np.nan), sxx


def detect_failure(z, p, p_bound_kPa=None) -> dict:
    """Bearing-capacity failure of a plate curve: a load peak, else a load plateau.

    Parameters
    ----------
    z, p : sinkage [m] and pressure [kPa] of the loading branch, in test order.
    p_bound_kPa : optional reading bound of each pressure [kPa] (digitised curves).

    Noise: each point's margin u [kPa] is its reading bound where given, else 2 s p with s the
    curve's robust relative point scatter (:func:`point_scatter` over the points at or above the
    floor below); the relative scatter of the plateau test is the median of u/(2p) over those
    points. Candidates are points with p >= FAILURE_P_FLOOR of the largest pressure.

    - **Load peak** (general shear failure: the load rises to a peak, drops, then rises again
      as the plate punches deeper): a point whose pressure exceeds every earlier one, such that
      the points after it, at sinkages at least PEAK_MIN_SPAN beyond the peak's and before the
      pressure regains the peak (exceeds it by its margin), number at least PEAK_MIN_POINTS and
      have a median pressure at least PEAK_MIN_DROP below the peak and below it by more than
      the two points' combined margin sqrt(u_peak^2 + u_median^2). The median makes one misread
      point unable to make or unmake a drop, and with the margin in the regain it keeps an
      outlying high reading on a rising curve from counting; the sinkage span keeps a load
      relaxation at constant sinkage from counting. The first such peak is the failure point;
      ``drop_fraction`` is that of the lowest point before the regain.
    - **Load plateau** (local shear failure, no drop), when there is no peak: the first point
      from which the unweighted least-squares log slope d ln p / d ln z through the points up
      to the first one PLATEAU_SPAN further in sinkage, plus twice its standard error (from s),
      is below PLATEAU_MAX_SLOPE, and the least-squares log slope of the points from the first
      one with p >= FLUFF_SEARCH_FRACTION of the largest pressure to it exceeds that upper value
      by at least PLATEAU_MIN_SLOPE_FALL. Both use the upper value, so that scatter can hardly
      make a plateau.

    Returns a dict: ``detected``; when detected ``kind`` (``peak`` or ``plateau``), ``index``,
    ``z_m`` and ``p_kPa`` (the failure pressure), and for a peak ``trough_z_m``,
    ``trough_p_kPa``, ``drop_fraction``, for a plateau ``plateau_slope``,
    ``plateau_slope_se`` and ``slope_before``; otherwise ``reason``; and ``point_scatter`` (s).
    The seed's regime C (bearing failure) [4]; Vesic's general and local shear failure modes
    [6].

    Example: a curve that rises as 9000 z^0.5 to a peak at 20 mm, falls by 10 % and rises again
    has its failure at the peak.

    >>> z = np.linspace(0.001, 0.06, 60)
    >>> p = np.where(z <= 0.02, 9000 * z ** 0.5, 9000 * 0.02 ** 0.5 * (1 - 0.1 * np.sin(np.pi * (z - 0.02) / 0.04)))
    >>> f = detect_failure(z, p)
    >>> f["kind"], round(f["z_m"], 3), round(f["drop_fraction"], 3)
    ('peak', 0.02, 0.1)
    """
    z = np.asarray(z, dtype=float)
    p = np.asarray(p, dtype=float)
    pmax = float(p.max())
    if not pmax > 0:
        return {"detected": False, "reason": "no positive pressure"}
    floor = FAILURE_P_FLOOR * pmax
    u = 2.0 * point_scatter(z, p, floor) * np.abs(p)
    if p_bound_kPa is not None:
        bound = np.asarray(p_bound_kPa, dtype=float)
        u = np.where(np.isfinite(bound), bound, u)
    top = (p >= floor) & (p > 0)
    s = float(np.median(u[top] / p[top]) / 2.0)     # relative scatter (one sigma) of the points
    running = -np.inf
    for i in range(len(p) - 1):
        if not p[i] > running:
            continue
        running = p[i]
        if p[i] < floor:
            continue
        after = np.arange(i + 1, len(p))
        regain = np.flatnonzero(p[after] > p[i] + u[i])
        seg = after[:regain[0]] if regain.size else after
        if not seg.size:
            continue
        post = seg[z[seg] >= (1.0 + PEAK_MIN_SPAN) * z[i]]
        if len(post) < PEAK_MIN_POINTS:
            continue
        k = post[np.argsort(p[post])[(len(post) - 1) // 2]]       # the (lower) median point
        if p[k] <= (1.0 - PEAK_MIN_DROP) * p[i] and p[i] - p[k] > np.hypot(u[i], u[k]):
            trough = seg[int(np.argmin(p[seg]))]
            return {"detected": True, "kind": "peak", "index": int(i), "z_m": float(z[i]), "p_kPa": float(p[i]),
                    "trough_z_m": float(z[trough]), "trough_p_kPa": float(p[trough]),
                    "drop_fraction": float(1.0 - p[trough] / p[i]), "point_scatter": s}
    a = int(np.flatnonzero(p >= FLUFF_SEARCH_FRACTION * pmax)[0])
    flattest = None
    for i in np.flatnonzero((p >= floor) & (z > 0)):
        nxt = np.flatnonzero(z >= (1.0 + PLATEAU_SPAN) * z[i])
        if not nxt.size:
            break
        slope, sxx = _log_slope(z, p, np.arange(i, nxt[0] + 1))
        if not sxx > 0:
            continue
        se = s / np.sqrt(sxx)
        before = _log_slope(z, p, np.arange(a, i + 1))[0] if i > a else np.nan
        if flattest is None or slope < flattest[0]:
            flattest = (slope, before)
        upper = slope + 2.0 * se
        if upper < PLATEAU_MAX_SLOPE and before - upper >= PLATEAU_MIN_SLOPE_FALL:
            return {"detected": True, "kind": "plateau", "index": int(i), "z_m": float(z[i]), "p_kPa": float(p[i]),
                    "plateau_slope": slope, "plateau_slope_se": float(se), "slope_before": before,
                    "point_scatter": s}
    if flattest is None:
        return {"detected": False, "reason": "no load peak; too few points for the plateau test", "point_scatter": s}
    return {"detected": False, "point_scatter": s,
            "reason": f"no load peak and no plateau (flattest log slope {flattest[0]:.3g}, "
                      f"log slope before it {flattest[1]:.3g})"}


FAILURE_RULE = (
    f"load peak: a new running maximum of the pressure (>= {_pct(FAILURE_P_FLOOR)} of the run's largest) such "
    f"that the points after it at >= {_pct(PEAK_MIN_SPAN)} more sinkage, before the pressure regains it (by its "
    f"margin u), are >= {PEAK_MIN_POINTS} and their median lies >= {_pct(PEAK_MIN_DROP)} below it and by more "
    f"than the two points' combined margin (u = the reading bound, else 2 s p, s the curve's robust relative "
    f"point scatter); else a load plateau: the first point from which the log slope d ln p/d ln z over "
    f"{_pct(PLATEAU_SPAN)} more sinkage, plus twice its standard error, is below {PLATEAU_MAX_SLOPE} and >= "
    f"{PLATEAU_MIN_SLOPE_FALL} below the log slope before it")


def detect_inflection(z, p, z0=0.0):
    """Change of the local slope d ln p / d ln z along a curve (regimes B to C of the seed).

    Points with p above INFLECTION_P_FLOOR of the largest pressure are averaged in
    INFLECTION_BINS bins of ln(z - z0); a continuous two-segment line is fitted to the bins with
    the break at each interior bin (at least 4 bins a side). Returns a dict with ``detected``,
    the break ``z_m`` and ``p_kPa``, the slopes ``n_below`` and ``n_above``, and ``sse_gain``
    (fraction of the single line's squared error the two segments remove).
    """
    z = np.asarray(z, dtype=float)
    p = np.asarray(p, dtype=float)
    ok = (p > INFLECTION_P_FLOOR * p.max()) & (z > z0)
    out = {"detected": False}
    if ok.sum() < 3 * 4:
        out["reason"] = "too few points"
        return out
    x = np.log(z[ok] - z0)
    y = np.log(p[ok])
    edges = np.linspace(x.min(), x.max(), INFLECTION_BINS + 1)
    idx = np.clip(np.digitize(x, edges) - 1, 0, INFLECTION_BINS - 1)
    cnt = np.bincount(idx, minlength=INFLECTION_BINS)
    has = cnt > 0
    xb = (np.bincount(idx, x, INFLECTION_BINS)[has] / cnt[has])
    yb = (np.bincount(idx, y, INFLECTION_BINS)[has] / cnt[has])
    m = len(xb)
    if m < 8:
        out["reason"] = "too few sinkage bins"
        return out
    A1 = np.column_stack([np.ones(m), xb])
    sol1, *_ = np.linalg.lstsq(A1, yb, rcond=None)
    sse1 = float(((yb - A1 @ sol1) ** 2).sum())
    best = None
    for j in range(4, m - 4 + 1):
        c = xb[j]
        A = np.column_stack([np.ones(m), np.minimum(xb - c, 0.0), np.maximum(xb - c, 0.0)])
        sol, *_ = np.linalg.lstsq(A, yb, rcond=None)
        sse = float(((yb - A @ sol) ** 2).sum())
        if best is None or sse < best[0]:
            best = (sse, c, sol)
    if best is None:
        out["reason"] = "too few sinkage bins"
        return out
    sse2, c, sol = best
    gain = 1.0 - sse2 / sse1 if sse1 > 0 else 0.0
    n_below, n_above = float(sol[1]), float(sol[2])
    detected = (abs(n_above - n_below) >= INFLECTION_MIN_SLOPE_CHANGE) and gain >= INFLECTION_MIN_SSE_GAIN
    return {"detected": bool(detected), "z_m": float(np.exp(c) + z0), "p_kPa": float(np.exp(sol[0])),
            "n_below": n_below, "n_above": n_above, "sse_gain": float(gain),
            "direction": "softening (n falls)" if n_above < n_below else "stiffening (n rises)"}


FLUFF_MODES = ("auto", "fit", "none")
FAILURE_MODES = ("cut", "report")


def _fluff_decision(z, p, fluff):
    """The regime-A offset to use on a fitted range, and the record of the decision (JSON)."""
    rmse0 = _fit_at_offset(z, p, 0.0)[4]
    info = {"mode": fluff, "offset_m": None, "z0_m": 0.0, "rmse_without_kPa": rmse0, "rejected": None}
    if fluff == "none":
        info["action"] = "no offset (fluff='none')"
        return 0.0, info
    z0_fit, rmse_fit, z_hi = find_fluff_offset(z, p)
    gain = 1.0 - rmse_fit / rmse0 if rmse0 > 0 else 0.0
    objection = fluff_offset_objection(z, p, z0_fit, z_hi)
    info.update({"z0_fitted_m": z0_fit, "search_range_m": [0.0, z_hi], "rmse_with_kPa": rmse_fit,
                 "rmse_gain": gain})
    if fluff == "fit":
        use = z0_fit > 0
        info["flag"] = objection
        info["action"] = ("offset subtracted (fluff='fit')" + (f"; FLAG {objection}" if objection else "")
                          if use else "no offset: the fitted z0 is 0")
    elif not (gain >= FLUFF_MIN_GAIN and z0_fit > 0):
        use = False
        info["action"] = f"no offset: fitted z0 lowers the RMSE by less than {_pct(FLUFF_MIN_GAIN)}"
    elif objection:
        use = False
        info["rejected"] = objection
        info["action"] = (f"offset rejected, fitted without it: {objection}; it would lower the RMSE by "
                          f"{_pct(gain)} by absorbing the curve's shape, not a dead zone")
    else:
        use = True
        info["action"] = "offset subtracted: p = k (z - z0)^n, p = 0 for z <= z0"
    if use:
        info["offset_m"] = info["z0_m"] = z0_fit
    return info["z0_m"], info


def _branches(z, p, z0, infl):
    """Own k, n, RMSE and pressure range of the two branches of a detected inflection."""
    branches = {}
    for name, sel in (("below", z < infl["z_m"]), ("above", z >= infl["z_m"])):
        try:
            kb, nb, _, _, rb, mb, _ = _fit_at_offset(z[sel], p[sel], z0)
            branches[name] = {"k_kPa_m_n": kb, "n": nb, "rmse_kPa": rb, "n_points": mb,
                              "p_range_kPa": [float(p[sel].min()), float(p[sel].max())]}
        except FitError as exc:
            branches[name] = {"error": exc.problem}
    return branches


def fit_bernstein(z_m, p_kPa, *, fluff: str = "auto", pmax_kPa: Optional[float] = None, failure: str = "cut",
                  p_bound_kPa=None) -> BernsteinFit:
    """Fit Bernstein's p = k (z - z0)^n to one loading curve by Wong's weighted least squares.

    Parameters
    ----------
    z_m, p_kPa : sinkage [m] and pressure [kPa] of the loading branch, in test order.
    fluff : ``"auto"`` (fit an offset z0 and keep it if it lowers the RMSE by FLUFF_MIN_GAIN and
        :func:`fluff_offset_objection` finds nothing against it), ``"fit"`` (always use the
        fitted z0, flagged if objected to) or ``"none"`` (z0 = 0).
    pmax_kPa : fit only the points before the first pressure above this [kPa]; None: all.
    failure : ``"cut"``: a failure point (:func:`detect_failure`) ends the fitted range, so the
        law is fitted up to the failure pressure, which becomes the run's pmax; ``"report"``:
        it is detected and reported, and every point is fitted.
    p_bound_kPa : optional reading bound of each pressure [kPa], for :func:`detect_failure`.

    Returns
    -------
    BernsteinFit, with ``fluff`` (what was done about regime A), ``failure`` (the load peak or
    plateau) and ``inflection`` (regimes B to C: detection, and when detected the two branches'
    own k and n). Order: the ``pmax_kPa`` range, then the failure cut, then the offset and fit.

    Example: exact data p = 800 z^0.9 are fitted with k = 800, n = 0.9.

    >>> z = np.linspace(0.001, 0.05, 50)
    >>> f = fit_bernstein(z, 800 * z ** 0.9, fluff="none")
    >>> round(f.k, 6), round(f.n, 9)
    (800.0, 0.9)
    """
    z = np.asarray(z_m, dtype=float)
    p = np.asarray(p_kPa, dtype=float)
    bound = None if p_bound_kPa is None else np.asarray(p_bound_kPa, dtype=float)
    if z.shape != p.shape or z.ndim != 1 or (bound is not None and bound.shape != p.shape):
        raise FitError("sinkage and pressure must be 1-D arrays of the same length")
    if not np.all(np.isfinite(z)) or not np.all(np.isfinite(p)):
        raise FitError("sinkage and pressure must be finite numbers")
    if fluff not in FLUFF_MODES:
        raise ValueError(f"fluff must be one of {FLUFF_MODES}, not {fluff!r}")
    if failure not in FAILURE_MODES:
        raise ValueError(f"failure must be one of {FAILURE_MODES}, not {failure!r}")
    if not (p > 0).any():
        raise FitError("no positive pressures")
    keep = fitted_range(z, p, pmax_kPa, failure, bound)
    fail = keep.failure
    z, p = z[keep.mask], p[keep.mask]
    if (p > 0).sum() < MIN_POINTS:
        raise FitError(f"fewer than {MIN_POINTS} points with positive pressure"
                       + (f" below pmax {pmax_kPa} kPa" if pmax_kPa is not None else "")
                       + (f" up to the failure point ({fail['kind']} at {1e3 * fail['z_m']:.3g} mm)"
                          if fail.get("cut") else ""))
    z0, info = _fluff_decision(z, p, fluff)
    k, n, cov, dof, rmse, m, pred = _fit_at_offset(z, p, z0)
    ss_tot = float(((p - p.mean()) ** 2).sum())
    r2 = 1.0 - float(((p - pred) ** 2).sum()) / ss_tot if ss_tot > 0 else np.nan
    infl = detect_inflection(z, p, z0)
    if infl.get("detected"):
        infl["branches"] = _branches(z, p, z0, infl)
        infl["action"] = ("main fit spans both regimes; both branches fitted and reported; "
                          "restrict the fit with pmax to the application's pressure range")
    else:
        infl["action"] = "none needed"
    return BernsteinFit(k=k, n=n, z0_m=z0, rmse_kPa=rmse, r_squared=r2, n_points=int(len(p)),
                        n_log_points=m, pmax_kPa=float(p.max()), z_max_m=float(z.max()),
                        cov_lnk_n=cov, dof=dof, fluff=info, failure=fail, inflection=infl, range_mask=keep.mask)


@dataclass(frozen=True)
class FittedRange:
    """The points of a curve that a fit uses (``mask``) and the failure found (``failure``)."""

    mask: np.ndarray
    failure: dict


def fitted_range(z, p, pmax_kPa=None, failure: str = "cut", p_bound_kPa=None) -> FittedRange:
    """The fitted range of a loading curve: the points up to ``pmax_kPa``
    (:func:`pressure_range_mask`), then, with ``failure="cut"``, up to and including the failure
    point :func:`detect_failure` finds in them. ``failure`` (JSON) records the detection and
    whether it cut the range."""
    z = np.asarray(z, dtype=float)
    p = np.asarray(p, dtype=float)
    mask = pressure_range_mask(p, pmax_kPa)
    idx = np.flatnonzero(mask)
    bound = None if p_bound_kPa is None else np.asarray(p_bound_kPa, dtype=float)[idx]
    fail = detect_failure(z[idx], p[idx], bound)
    fail["mode"] = failure
    if fail["detected"]:
        fail["index"] = int(idx[fail["index"]])
        fail["cut"] = failure == "cut"
        if fail["cut"]:
            mask = mask.copy()
            mask[fail["index"] + 1:] = False
            fail["action"] = ("law fitted up to the failure point; its pressure is the run's pmax; the "
                              f"{int(len(p) - mask.sum())} points beyond it are not fitted")
        else:
            fail["action"] = "reported only (failure='report'): the law is fitted beyond the failure point"
    else:
        fail["cut"] = False
        fail["action"] = "none needed"
    return FittedRange(mask=mask, failure=fail)


# =========================================================================== Bekker over sizes
@dataclass(frozen=True)
class PlateRun:
    """One plate run prepared for the joint fit: plate dimension b [m] and its fitted curve."""

    run: str
    b_m: float
    z_m: np.ndarray          # fitted range only
    p_kPa: np.ndarray
    z0_m: float

    def log_sums(self):
        """Weighted sums (w, wx, wy, wxx, wxy) of x = ln(z - z0), y = ln p, w = p^2."""
        ok, x, y, w = _log_points(self.z_m, self.p_kPa, self.z0_m)
        return np.array([w.sum(), (w * x).sum(), (w * y).sum(), (w * x * x).sum(), (w * x * y).sum()])


def _bekker_from_sums(S_size, b):
    """Common n, ln k per size and ln k_eq from pooled weighted sums (arrays ... x J x 5)."""
    Sw, Sx, Sy, Sxx, Sxy = (S_size[..., i] for i in range(5))
    cxx = Sxx - Sx * Sx / Sw
    cxy = Sxy - Sx * Sy / Sw
    n = cxy.sum(-1) / cxx.sum(-1)
    lnk = (Sy - n[..., None] * Sx) / Sw
    lnkeq = (Sy.sum(-1) - n * Sx.sum(-1)) / Sw.sum(-1)
    return n, lnk, lnkeq


def _moduli_from_k(k, n, b):
    """(kc, kphi) from k_j = kc/b_j + kphi and (k'c, k'phi) from k_j b_j^n = k'c + k'phi b_j.

    ``k`` may carry leading (bootstrap) dimensions; b has shape (J,). Least squares for J > 2.
    """
    A = np.column_stack([1.0 / b, np.ones_like(b)])
    Ap = np.linalg.pinv(A)                                 # (2, J)
    kc_kphi = np.einsum("ij,...j->...i", Ap, k)
    B = np.column_stack([np.ones_like(b), b])
    Bp = np.linalg.pinv(B)
    kr = k * b ** np.asarray(n)[..., None]
    reece = np.einsum("ij,...j->...i", Bp, kr)
    return kc_kphi[..., 0], kc_kphi[..., 1], reece[..., 0], reece[..., 1], Ap, Bp


def _law_rmse(runs, k_run, n_run):
    """Pressure RMSE [kPa] of laws p = k_r (z - z0_r)^n_r: per run (list) and over all points."""
    out, sq, cnt = [], 0.0, 0
    for r, kk, nn in zip(runs, k_run, np.broadcast_to(np.asarray(n_run, dtype=float), (len(runs),))):
        e = r.p_kPa - kk * np.maximum(r.z_m - r.z0_m, 0.0) ** nn
        out.append(float(np.sqrt(np.mean(e * e))))
        sq += float((e * e).sum()); cnt += len(e)
    return out, float(np.sqrt(sq / cnt))


def _pooled_wls(runs):
    """Weighted line ln p = ln k + n ln(z - z0) through the points of ``runs`` (one intercept)."""
    pts = [_log_points(r.z_m, r.p_kPa, r.z0_m)[1:] for r in runs]
    return _wls_line(*(np.concatenate([q[i] for q in pts]) for i in range(3)))


def _size_dependence(runs, sizes, size_of, rmse_common_kPa, common_law):
    """Does Bernstein n depend on the plate size? Per-size n, its spread, and the lack of fit of
    one n for all sizes.

    Per run, n_r is the run's own weighted fit; per size, ``n_fit`` is the size's own common n
    (one weighted regression through its runs' points) with its fit-covariance interval, and
    ``n_mean`` / ``n_std`` / ``ci95_mean`` are over the size's runs. The spread of n between runs
    of one size is the pooled within-size std s_p of n_r (sizes with two or more runs, ddof 1).
    Two sizes' n differ by more than their spread when |mean_i - mean_j| > 2 s_p
    sqrt(1/m_i + 1/m_j) (m runs each): ``n_size_dependent``. ``lack_of_fit`` compares the pressure
    RMSE over all points of ``common_law`` (the law with one n: Bekker, or Wong's k_eq) with
    that of one law per size and one law per run.
    """
    run_fits = [_pooled_wls([r]) for r in runs]
    n_run = np.array([f[1] for f in run_fits])
    per, k_size, n_size = [], [], []
    for j, b in enumerate(sizes):
        members = np.flatnonzero(size_of == j)
        a, nj, cov, dof, _ = _pooled_wls([runs[i] for i in members])
        t = _t95(dof)
        se = float(np.sqrt(cov[1, 1]))
        k_size.append(np.exp(a)); n_size.append(nj)
        sp = _spread(n_run[members])
        per.append({"b_m": float(b), "runs": [runs[i].run for i in members],
                    "n_per_run": [float(v) for v in n_run[members]], "n_mean": sp["mean"], "n_std": sp["std"],
                    "ci95_mean": sp.get("ci95_mean"), "n_fit": float(nj), "ci95_fit": [nj - t * se, nj + t * se]})
    _, rm_run = _law_rmse(runs, [np.exp(f[0]) for f in run_fits], n_run)
    _, rm_size = _law_rmse(runs, np.array(k_size)[size_of], np.array(n_size)[size_of])
    lack = {"common_n_law": common_law, "rmse_common_n_kPa": rmse_common_kPa, "rmse_per_size_n_kPa": rm_size,
            "rmse_per_run_kPa": rm_run, "ratio_common_to_per_run": rmse_common_kPa / rm_run if rm_run > 0 else None}
    out = {"sizes": per, "lack_of_fit": lack, "n_size_dependent": None, "pairs": []}
    dev = [n_run[size_of == j] - n_run[size_of == j].mean() for j in range(len(sizes))]
    dof_p = sum(len(d) - 1 for d in dev)
    s_p = float(np.sqrt(sum((d * d).sum() for d in dev) / dof_p)) if dof_p > 0 else None
    out["within_size_std_n"] = s_p
    out["within_size_dof"] = int(dof_p)
    if len(sizes) < 2:
        out["reason"] = "one plate size: the size dependence of n is not testable"
        return out
    if s_p is None:
        out["reason"] = ("no plate size was repeated: the run-to-run spread of n is unknown, so a size "
                         "dependence cannot be told from scatter")
        return out
    m = [len(d) for d in dev]
    for a_ in range(len(sizes)):
        for b_ in range(a_ + 1, len(sizes)):
            diff = per[b_]["n_mean"] - per[a_]["n_mean"]
            lim = 2.0 * s_p * np.sqrt(1.0 / m[a_] + 1.0 / m[b_])
            out["pairs"].append({"b_m": [float(sizes[a_]), float(sizes[b_])], "n_difference": float(diff),
                                 "limit": float(lim), "exceeds_spread": bool(abs(diff) > lim)})
    out["n_size_dependent"] = any(q["exceeds_spread"] for q in out["pairs"])
    out["rule"] = ("per-size mean n differ by more than 2 s_p sqrt(1/m_i + 1/m_j), s_p the pooled "
                   f"within-size std of the runs' n ({dof_p} degree{'s' if dof_p != 1 else ''} of freedom)")
    if out["n_size_dependent"]:
        out["flag"] = ("n depends on the plate size (" + ", ".join(
            f"b {q['b_m']:.4g} m: n {q['n_mean']:.3f}" for q in per) + f"; run-to-run std {s_p:.3f}): one n "
            f"for all sizes fits with RMSE {rmse_common_kPa:.3g} kPa against {rm_run:.3g} kPa for the "
            "per-run laws")
    return out


def fit_bekker(runs: Sequence[PlateRun], *, n_boot: int = 2000, seed: int = 0) -> dict:
    """Bekker kc, kphi, Reece k'c, k'phi and Wong's k_eq with one common n, over plate sizes.

    Parameters
    ----------
    runs : the plate runs with their fitted ranges and fluff offsets (one or more).
    n_boot : bootstrap resamples over runs (within each plate size); 0 disables it.
    seed : seed of the bootstrap.

    Returns
    -------
    dict with ``sizes`` (b_m, k_kPa_m_n at the common n, runs), ``bekker``, ``reece``,
    ``wong_keq`` (values, pressure RMSE over all points and per run, fit-covariance 95 %
    intervals, bootstrap std and 95 % percentile intervals), ``size_dependence``
    (:func:`_size_dependence`), ``pmax_kPa``. With one plate size the common n and Wong's k_eq
    (the k of that size) are identified; Bekker's kc, kphi and Reece's k'c, k'phi are null, with
    the reason in ``not_identifiable``. The bootstrap is null, with its reason, when no plate size
    has two runs.

    Example (hand-solvable): exact curves p = k_j z for b = 0.05 and 0.10 m with k_j = 1200 and
    1000 kPa/m give kc = (1200 - 1000)/(1/0.05 - 1/0.10) = 20 and kphi = 1000 - 20/0.10 = 800.
    """
    if not len(runs):
        raise FitError("no fitted plate runs")
    b_all = np.array([r.b_m for r in runs], dtype=float)
    sizes = np.unique(b_all)
    J = len(sizes)
    names = [r.run for r in runs]
    size_of = np.searchsorted(sizes, b_all)
    S_run = np.array([r.log_sums() for r in runs])                     # (R, 5)
    onehot = (size_of[None, :] == np.arange(J)[:, None]).astype(float)  # (J, R)
    n, lnk, lnkeq = _bekker_from_sums(onehot @ S_run, sizes)
    k = np.exp(lnk)
    keq = float(np.exp(lnkeq))

    # ---- fit covariance of (ln k_j, n): weighted joint regression, delta method to moduli
    xs, ys, ws, cols = [], [], [], []
    for r, j in zip(runs, size_of):
        ok, x, y, w = _log_points(r.z_m, r.p_kPa, r.z0_m)
        xs.append(x); ys.append(y); ws.append(w); cols.append(np.full(len(x), j))
    x = np.concatenate(xs); y = np.concatenate(ys); w = np.concatenate(ws); col = np.concatenate(cols)
    X = np.zeros((len(x), J + 1))
    X[np.arange(len(x)), col] = 1.0
    X[:, J] = x
    resid = y - X @ np.concatenate([lnk, [n]])
    dof = len(x) - (J + 1)
    s2 = float((w * resid ** 2).sum() / dof) if dof > 0 else np.nan
    cov = s2 * np.linalg.inv(X.T @ (X * w[:, None]))                   # (J+1, J+1)
    t = _t95(dof)
    # keq: ln keq = weighted mean of (y - n x) over all points; its variance via n and intercepts
    Wtot = w.sum(); xm = (w * x).sum() / Wtot
    var_lnkeq = s2 / Wtot + xm * xm * cov[J, J]

    def ci_lin(v, var):
        se = float(np.sqrt(max(var, 0.0)))
        return [float(v - t * se), float(v + t * se)]

    rm_e, rm_e_all = _law_rmse(runs, np.full(len(runs), keq), n)
    result = {
        "sizes": [{"b_m": float(sizes[j]), "k_kPa_m_n": float(k[j]),
                   "runs": [r.run for r, s in zip(runs, size_of) if s == j]} for j in range(J)],
        "wong_keq": {"n": float(n), "keq_kN_m_n2": keq, "rmse_kPa": rm_e_all,
                     "rmse_per_run_kPa": dict(zip(names, rm_e)),
                     "ci95_fit": {"n": ci_lin(n, cov[J, J]),
                                  "keq_kN_m_n2": [keq * float(np.exp(-t * np.sqrt(var_lnkeq))),
                                                  keq * float(np.exp(t * np.sqrt(var_lnkeq)))]}},
        "pmax_kPa": float(max(r.p_kPa.max() for r in runs)),
        "pmax_common_kPa": float(min(r.p_kPa.max() for r in runs)),
        "fit_covariance_note": "fit-covariance intervals treat the points of a curve as independent; "
                               "for densely sampled curves they understate the uncertainty - use the "
                               "bootstrap over runs",
    }
    if J >= 2:
        kc, kphi, kcp, kphip, Ap, Bp = _moduli_from_k(k, n, sizes)
        # d(kc, kphi)/d(lnk_j) = Ap[:, j] k_j ; no dependence on n
        G_b = np.zeros((2, J + 1)); G_b[:, :J] = Ap * k
        cov_b = G_b @ cov @ G_b.T
        kb = k * sizes ** n
        G_r = np.zeros((2, J + 1)); G_r[:, :J] = Bp * kb; G_r[:, J] = Bp @ (kb * np.log(sizes))
        cov_r = G_r @ cov @ G_r.T
        rm_b, rm_b_all = _law_rmse(runs, kc / b_all + kphi, n)
        rm_r, rm_r_all = _law_rmse(runs, (kcp + b_all * kphip) / b_all ** n, n)
        result["bekker"] = {"n": float(n), "kc_kN_m_n1": float(kc), "kphi_kN_m_n2": float(kphi),
                            "rmse_kPa": rm_b_all, "rmse_per_run_kPa": dict(zip(names, rm_b)),
                            "ci95_fit": {"n": ci_lin(n, cov[J, J]), "kc_kN_m_n1": ci_lin(kc, cov_b[0, 0]),
                                         "kphi_kN_m_n2": ci_lin(kphi, cov_b[1, 1])}}
        result["reece"] = {"n": float(n), "kc_prime_kPa": float(kcp), "kphi_prime_kN_m3": float(kphip),
                           "rmse_kPa": rm_r_all, "rmse_per_run_kPa": dict(zip(names, rm_r)),
                           "ci95_fit": {"kc_prime_kPa": ci_lin(kcp, cov_r[0, 0]),
                                        "kphi_prime_kN_m3": ci_lin(kphip, cov_r[1, 1])}}
        common = ("bekker", rm_b_all)
    else:
        reason = (f"one plate size (b = {sizes[0]:.4g} m): kc and kphi (and Reece's k'c, k'phi) split the size "
                  "effect k_b = kc/b + kphi and need two or more plate sizes; the common n and Wong's "
                  "k_eq (the k of this size) are identified")
        nulls = {"rmse_kPa": None, "rmse_per_run_kPa": dict.fromkeys(names), "not_identifiable": reason}
        result["bekker"] = {"n": float(n), "kc_kN_m_n1": None, "kphi_kN_m_n2": None, **nulls}
        result["reece"] = {"n": float(n), "kc_prime_kPa": None, "kphi_prime_kN_m3": None, **nulls}
        common = ("wong_keq", rm_e_all)
    result["size_dependence"] = _size_dependence(runs, sizes, size_of, common[1], common[0])
    if n_boot and n_boot > 0:
        result["bootstrap"] = _bootstrap_over_runs(S_run, onehot, size_of, sizes, n, n_boot, seed)
        for key, (grp, name) in {"n": ("bekker", "n"), "kc_kN_m_n1": ("bekker", "kc_kN_m_n1"),
                                 "kphi_kN_m_n2": ("bekker", "kphi_kN_m_n2"),
                                 "kc_prime_kPa": ("reece", "kc_prime_kPa"),
                                 "kphi_prime_kN_m3": ("reece", "kphi_prime_kN_m3"),
                                 "keq_kN_m_n2": ("wong_keq", "keq_kN_m_n2")}.items():
            b = result["bootstrap"].get(key) or {}
            result[grp].setdefault("std_bootstrap", {})[name] = b.get("std")
            result[grp].setdefault("ci95_bootstrap", {})[name] = b.get("ci95")
        result["wong_keq"]["std_bootstrap"]["n"] = result["bekker"]["std_bootstrap"]["n"]
        result["wong_keq"]["ci95_bootstrap"]["n"] = result["bekker"]["ci95_bootstrap"]["n"]
    return result


def _bootstrap_over_runs(S_run, onehot, size_of, sizes, n, n_boot, seed):
    """Seeded bootstrap of the common n, the moduli and k_eq: runs resampled with replacement
    within each plate size. Moduli spreads are of z_ref-equivalents k z_ref^(n_b - n)
    (docs/st_database.md, R03). Null entries, with the reason, when no size has two runs."""
    J = len(sizes)
    counts = [int((size_of == j).sum()) for j in range(J)]
    out = {"n_boot": int(n_boot), "seed": int(seed), "runs_per_size": counts,
           "method": "runs resampled with replacement within each plate size; moduli spreads (std, "
                     "ci95) as z_ref-equivalents k z_ref^(n_b - n), z_ref = 0.05 m; std_raw: the "
                     "moduli themselves (n and k covary, so std_raw is larger)"}
    keys = ("n", "kc_kN_m_n1", "kphi_kN_m_n2", "kc_prime_kPa", "kphi_prime_kN_m3", "keq_kN_m_n2")
    if max(counts) < 2:
        out.update(dict.fromkeys(keys))
        out["not_identifiable"] = ("no plate size has two runs: resampling runs gives no run-to-run spread; "
                                   "repeat each size to measure the variance")
        return out
    rng = np.random.default_rng(seed)
    M = np.zeros((n_boot, len(size_of)))
    for j in range(J):
        members = np.flatnonzero(size_of == j)
        draws = rng.integers(0, len(members), size=(n_boot, len(members)))
        np.add.at(M, (np.repeat(np.arange(n_boot), len(members)), members[draws].ravel()), 1.0)
    S_boot = np.einsum("jr,br,rk->bjk", onehot, M, S_run)             # (B, J, 5)
    nb, lnkb, lnkeqb = _bekker_from_sums(S_boot, sizes)
    zfac = Z_REF_M ** (nb - n)    # z_ref-equivalent moduli (R03 of docs/st_database.md)

    def summ(v, raw=None):
        v = np.asarray(v, dtype=float)
        s = {"std": float(np.std(v, ddof=1)),
             "ci95": [float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5))]}
        if raw is not None:
            s["std_raw"] = float(np.std(raw, ddof=1))
        return s

    keqb = np.exp(lnkeqb)
    out.update({"n": summ(nb), "keq_kN_m_n2": summ(keqb * zfac, keqb)})
    if J >= 2:
        kcb, kphib, kcpb, kphipb, _, _ = _moduli_from_k(np.exp(lnkb), nb, sizes)
        out.update({"kc_kN_m_n1": summ(kcb * zfac, kcb), "kphi_kN_m_n2": summ(kphib * zfac, kphib),
                    "kc_prime_kPa": summ(kcpb), "kphi_prime_kN_m3": summ(kphipb)})
    else:
        out.update(dict.fromkeys(keys[1:5]))
    if min(counts) < 2:
        out["note"] = ("a plate size with one run contributes no run-to-run spread; "
                       "repeat each size to measure the variance")
    return out


# =========================================================================== shear ring
def janosi_hanamoto(j_m, c_kPa, sigma_kPa, phi_deg, K_m):
    """Janosi-Hanamoto tau = (c + sigma tan phi)(1 - exp(-j/K)) [kPa], j and K [m].

    >>> round(float(janosi_hanamoto(0.02, 2.0, 10.0, 45.0, 0.02)), 6)
    7.585447
    """
    j = np.asarray(j_m, dtype=float)
    return (c_kPa + sigma_kPa * np.tan(np.radians(phi_deg))) * (1.0 - np.exp(-np.maximum(j, 0.0) / K_m))


def shear_peak(tau_kPa, window: int = 5):
    """Peak shear stress [kPa]: the largest value of a ``window``-point moving mean, and its index."""
    tau = np.asarray(tau_kPa, dtype=float)
    if len(tau) >= window:
        mm = np.convolve(tau, np.ones(window) / window, mode="valid")
        i = int(np.argmax(mm))
        return float(mm[i]), i + window // 2
    i = int(np.argmax(tau))
    return float(tau[i]), i


def _search_log_k(sse, jmax):
    lo, hi = np.log(1e-5), np.log(10.0 * jmax)
    grid = np.linspace(lo, hi, 60)
    vals = [sse(g) for g in grid]
    i = int(np.argmin(vals))
    res = optimize.minimize_scalar(sse, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, 59)]), method="bounded")
    return float(np.exp(res.x)), float(res.fun)


def fit_shear_modulus(j_m, tau_kPa, tau_peak_kPa=None):
    """Janosi-Hanamoto fit of one run, tau = tau_max (1 - exp(-j/K)), by least squares.

    With ``tau_peak_kPa`` given, tau_max is fixed to it and only K is fitted; otherwise both
    (for each K the best tau_max is linear: sum(tau f)/sum(f^2), f = 1 - exp(-j/K)).
    K is searched on log K between 1e-5 m and 10 x the largest displacement.
    Returns (K [m], tau_max [kPa], rmse [kPa]).
    """
    j = np.maximum(np.asarray(j_m, dtype=float), 0.0)
    tau = np.asarray(tau_kPa, dtype=float)
    jmax = float(j.max())
    if not jmax > 0:
        raise FitError("shear displacement does not exceed 0", column="shear_displacement_m")

    def tmax_of(lk):
        if tau_peak_kPa is not None:
            return tau_peak_kPa
        f = 1.0 - np.exp(-j / np.exp(lk))
        return float((tau * f).sum() / max((f * f).sum(), 1e-300))

    def sse(lk):
        return float(((tau - tmax_of(lk) * (1.0 - np.exp(-j / np.exp(lk)))) ** 2).sum())

    K, fun = _search_log_k(sse, jmax)
    return K, float(tmax_of(np.log(K))), float(np.sqrt(fun / len(tau)))


def fit_shear(runs: Sequence[tuple]) -> dict:
    """Mohr-Coulomb c, phi (envelope of the peaks) and Janosi-Hanamoto K from shear-ring runs.

    Parameters
    ----------
    runs : sequence of (run, normal_pressure_kPa, shear_displacement_m array, shear_stress_kPa
        array); two or more distinct normal pressures.

    Returns
    -------
    dict: ``c_kPa``, ``phi_deg``, ``K_m`` (mean over runs), ``K_std_m``, 95 % intervals of c and
    phi from the regression (None with only two points), ``rmse_kPa`` of the Janosi-Hanamoto law
    with the envelope and the mean K over all points, and ``runs`` (peak, K, RMSE per run).

    Example (hand-solvable): peaks 2 + 10 tan 30 deg and 2 + 30 tan 30 deg give c = 2 kPa and
    phi = 30 deg.
    """
    sig = np.array([float(r[1]) for r in runs])
    if len(np.unique(np.round(sig, 9))) < 2:
        raise FitError("Mohr-Coulomb c and phi need runs at two or more normal pressures; "
                       f"the data have one ({sig[0] if len(sig) else 'none'} kPa)",
                       column="normal_pressure_kPa")
    per = []
    for run, s, j, tau in runs:
        j = np.asarray(j, dtype=float)
        tau = np.asarray(tau, dtype=float)
        K, tmax, rm = fit_shear_modulus(j, tau)
        smooth, ip = shear_peak(tau)
        tail = tau[j >= j.min() + 0.8 * (j.max() - j.min())]
        residual = float(tail.mean()) if tail.size else float(tau[-1])
        noise = float(np.std(np.diff(tau)) / np.sqrt(2.0)) if len(tau) > 2 else 0.0   # point-to-point scatter
        humped = (smooth - residual) > max(HUMP_MIN_DROP * smooth, 3.0 * noise)
        if humped:
            pre = j <= j[min(ip, len(j) - 1)]
            K, _, rm = fit_shear_modulus(j[pre], tau[pre], smooth)
            peak, how = smooth, "measured peak (curve falls to a residual stress; K fitted up to the peak)"
        else:
            peak, how = tmax, "Janosi-Hanamoto tau_max (no peak above the plateau)"
        per.append({"run": run, "normal_pressure_kPa": float(s), "peak_shear_kPa": float(peak),
                    "peak_from": how, "measured_peak_kPa": smooth, "residual_shear_kPa": residual,
                    "displacement_at_peak_m": float(j[min(ip, len(j) - 1)]), "K_m": K, "rmse_kPa": rm})
    peaks = np.array([r["peak_shear_kPa"] for r in per])
    A = np.column_stack([np.ones_like(sig), sig])
    sol, *_ = np.linalg.lstsq(A, peaks, rcond=None)
    c, tphi = float(sol[0]), float(sol[1])
    phi = float(np.degrees(np.arctan(tphi)))
    dof = len(sig) - 2
    ci = None
    if dof > 0:
        s2 = float(((peaks - A @ sol) ** 2).sum() / dof)
        cov = s2 * np.linalg.inv(A.T @ A)
        t = _t95(dof)
        se_c, se_t = np.sqrt(cov[0, 0]), np.sqrt(cov[1, 1])
        ci = {"c_kPa": [c - t * se_c, c + t * se_c],
              "phi_deg": [float(np.degrees(np.arctan(tphi - t * se_t))),
                          float(np.degrees(np.arctan(tphi + t * se_t)))]}
    Ks = np.array([r["K_m"] for r in per])
    K = float(Ks.mean())
    sq, cnt = 0.0, 0
    for run, s, j, tau in runs:
        e = np.asarray(tau, float) - janosi_hanamoto(j, c, s, phi, K)
        sq += float((e * e).sum()); cnt += len(e)
    return {"c_kPa": c, "phi_deg": phi, "K_m": K,
            "K_std_m": float(Ks.std(ddof=1)) if len(Ks) > 1 else None,
            "ci95": ci, "rmse_kPa": float(np.sqrt(sq / cnt)),
            "normal_pressures_kPa": sorted(set(float(s) for s in sig)),
            "method": "per run a least-squares Janosi-Hanamoto fit (tau_max, K); the run's peak is "
                      "tau_max, or the measured peak (largest 5-point moving mean) where the curve "
                      "falls from it to a residual stress (then K is fitted up to the peak); "
                      "Mohr-Coulomb least squares over the peaks; K = mean over runs",
            "runs": per}


# =========================================================================== tables
PLATE_COLUMNS = ("run", "sinkage_m", "pressure_kPa")
PLATE_SIZE_COLUMNS = ("plate_diameter_m", "plate_width_m")
PLATE_GROUP_COLUMNS = ("test_set", "group")
PLATE_BOUND_COLUMN = "pressure_bound_kPa"
SHEAR_COLUMNS = ("run", "normal_pressure_kPa", "shear_displacement_m", "shear_stress_kPa")


def _numeric(df, col, source, allow_empty=False):
    """A column of finite numbers; FitError naming the column and rows. Empty cells are an error,
    or NaN with ``allow_empty``."""
    from ..table import _at, numeric_column

    try:
        v = numeric_column(df, col, source, empty_hint="if not known" if allow_empty else None)
    except InputError as exc:
        raise FitError.from_input_error(exc) from None
    empty = np.isnan(v)
    if empty.any() and not allow_empty:
        raise FitError(f"empty cell at {_at(empty)}: every data row needs a number", path=source, column=col)
    return v


def _require(df, cols, source):
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise FitError(f"required column missing (the table has: {', '.join(map(str, df.columns))})",
                       path=source, column=missing[0])


def _spread(values):
    v = np.asarray(values, dtype=float)
    m = len(v)
    out = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if m > 1 else None, "runs": m}
    if m > 1:
        h = _t95(m - 1) * out["std"] / np.sqrt(m)
        out["ci95_mean"] = [out["mean"] - h, out["mean"] + h]
    return out


@dataclass(frozen=True)
class _RunData:
    """One run of a plate table: its group, plate size [m], b [m] and curve (z [m], p [kPa],
    optional reading bound of p [kPa])."""

    run: str
    group: Optional[str]
    size_m: float
    b_m: float
    z_m: np.ndarray
    p_kPa: np.ndarray
    p_bound_kPa: Optional[np.ndarray]


def _plate_runs(df, source, size_col):
    """The runs of a plate table, in file order (FitError naming the file and column)."""
    z = _numeric(df, "sinkage_m", source)
    p = _numeric(df, "pressure_kPa", source)
    size = _numeric(df, size_col, source)
    length = (_numeric(df, "plate_length_m", source)
              if size_col == "plate_width_m" and "plate_length_m" in df.columns else None)
    bound = _numeric(df, PLATE_BOUND_COLUMN, source, allow_empty=True) if PLATE_BOUND_COLUMN in df.columns else None
    if not (size > 0).all():
        raise FitError("plate size must be > 0 m", path=source, column=size_col)
    if not (p > 0).any():
        raise FitError("no positive pressures in the table", path=source, column="pressure_kPa")
    group_col = next((c for c in PLATE_GROUP_COLUMNS if c in df.columns), None)
    groups = df[group_col].astype(str).to_numpy() if group_col else None
    runs_col = df["run"].astype(str).to_numpy()
    out = []
    for run in dict.fromkeys(runs_col):
        sel = runs_col == run
        sz = np.unique(size[sel])
        if len(sz) != 1:
            raise FitError(f"run {run}: plate size changes within the run ({sz.tolist()})", path=source,
                           column=size_col)
        grp = None
        if groups is not None:
            g = list(dict.fromkeys(groups[sel]))
            if len(g) != 1:
                raise FitError(f"run {run} is in more than one group ({', '.join(g)})", path=source,
                               column=group_col)
            grp = g[0]
        if size_col == "plate_diameter_m":
            b = float(sz[0]) / 2.0
        else:
            b = float(sz[0]) if length is None else float(min(sz[0], np.unique(length[sel]).min()))
        out.append(_RunData(run, grp, float(sz[0]), b, z[sel], p[sel], None if bound is None else bound[sel]))
    return out, group_col


_RUN_VALUE_KEYS = ("bernstein_k_kPa_m_n", "bernstein_n", "rmse_kPa", "r_squared", "ci95_fit", "n_se", "z0_m",
                   "n_points", "pmax_kPa", "pmax_from", "z_max_m", "fluff", "failure", "inflection")


def _fit_run(rd, size_col, fluff, pmax_kPa, failure):
    """(JSON row, BernsteinFit or None, PlateRun or None) of one run; a run that cannot be fitted
    gets null values and its reason."""
    row = {"run": rd.run}
    if rd.group is not None:
        row["group"] = rd.group
    row.update({"plate_diameter_m": rd.size_m if size_col == "plate_diameter_m" else None,
                "plate_width_m": rd.size_m if size_col == "plate_width_m" else None, "b_m": rd.b_m})
    try:
        f = fit_bernstein(rd.z_m, rd.p_kPa, fluff=fluff, pmax_kPa=pmax_kPa, failure=failure,
                          p_bound_kPa=rd.p_bound_kPa)
    except FitError as exc:
        row.update({"fitted": False, "reason": exc.problem, **dict.fromkeys(_RUN_VALUE_KEYS)})
        return row, None, None
    cut = f.failure.get("cut")
    row.update({
        "fitted": True,
        "bernstein_k_kPa_m_n": f.k, "bernstein_n": f.n, "rmse_kPa": f.rmse_kPa, "r_squared": f.r_squared,
        "ci95_fit": f.ci95(), "n_se": f.n_se, "z0_m": f.z0_m, "n_points": f.n_points,
        "pmax_kPa": f.pmax_kPa,
        "pmax_from": (f"failure {f.failure['kind']} (the law is fitted up to it)" if cut else
                      "largest pressure of the fitted range"),
        "z_max_m": f.z_max_m, "fluff": f.fluff, "failure": f.failure, "inflection": f.inflection,
    })
    return row, f, PlateRun(run=rd.run, b_m=rd.b_m, z_m=rd.z_m[f.range_mask], p_kPa=rd.p_kPa[f.range_mask],
                            z0_m=f.z0_m)


def _run_summaries(rows, fits, fluff, failure, pmax_kPa):
    """File- or group-level records of the per-run decisions: fluff, failure, inflection."""
    done = [(r, f) for r, f in zip(rows, fits) if f is not None]
    rejected = {r["run"]: r["fluff"]["rejected"] for r, _ in done if r["fluff"].get("rejected")}
    flagged = {r["run"]: r["fluff"]["flag"] for r, _ in done if r["fluff"].get("flag")}
    failed = {r["run"]: {k: f.failure.get(k) for k in ("kind", "z_m", "p_kPa", "drop_fraction", "cut")}
              for r, f in done if f.failure.get("detected")}
    detected = [r["run"] for r, f in done if f.inflection.get("detected")]
    return {
        "runs_not_fitted": {r["run"]: r["reason"] for r in rows if not r["fitted"]},
        "fluff": {"mode": fluff, "runs_with_offset": sum(1 for _, f in done if f.z0_m > 0),
                  "z0_m": {r["run"]: r["z0_m"] for r, _ in done},
                  "rejected": rejected, "flagged": flagged,
                  "action": (f"offset z0 fitted per run and subtracted where it lowers the RMSE by >= "
                             f"{_pct(FLUFF_MIN_GAIN)}, unless loaded points below it contradict it, it sits at "
                             "the search bound or no unloaded point observes it (then rejected, "
                             "runs[].fluff.rejected)" if fluff == "auto" else
                             "offset fitted and subtracted in every run (objections flagged)" if fluff == "fit" else
                             "no offset fitted")},
        "failure": {"mode": failure, "rule": FAILURE_RULE, "runs_detected": failed,
                    "action": ("none detected" if not failed else
                               "laws fitted up to each run's failure point; its pressure is the run's pmax"
                               if failure == "cut" else "failures reported; laws fitted over every point")},
        "inflection": {"runs_detected": detected,
                       "action": ("none detected" if not detected else
                                  "main fits span both regimes; each detected run reports both branches "
                                  "(runs[].inflection.branches); pass --pmax to fit one regime")},
        "fit_range": {"pmax_limit_kPa": pmax_kPa, "failure": failure},
    }


def _reduce_runs(rows, fits, prepared, *, n_boot, seed, fluff, failure, pmax_kPa):
    """Spreads, the laws over plate sizes and the summaries of a set of runs (a file or a group)."""
    ok = [i for i, f in enumerate(fits) if f is not None]
    done = [fits[i] for i in ok]
    plates = [prepared[i] for i in ok]
    b_runs = np.array([q.b_m for q in plates])
    spread = []
    for b in np.unique(b_runs):
        idx = np.flatnonzero(b_runs == b)
        spread.append({"b_m": float(b), "runs": [plates[i].run for i in idx],
                       "bernstein_n": _spread([done[i].n for i in idx]),
                       "bernstein_k_kPa_m_n": _spread([done[i].k for i in idx]),
                       "rmse_kPa": _spread([done[i].rmse_kPa for i in idx])})
    out = {"runs": rows, "spread_by_size": spread,
           "spread_all_runs": {"bernstein_n": _spread([f.n for f in done]),
                               "bernstein_k_kPa_m_n": _spread([f.k for f in done])}}
    bek = fit_bekker(plates, n_boot=n_boot, seed=seed)
    for r in rows:
        for key, grp in (("rmse_bekker_kPa", "bekker"), ("rmse_reece_kPa", "reece"),
                         ("rmse_wong_keq_kPa", "wong_keq")):
            r[key] = bek[grp]["rmse_per_run_kPa"].get(r["run"])
    out.update(bek)
    out["bernstein_rmse_kPa"] = float(np.sqrt(sum(f.rmse_kPa ** 2 * f.n_points for f in done)
                                              / sum(f.n_points for f in done)))
    out["pmax_kPa"] = float(max(f.pmax_kPa for f in done))
    out["pmax_note"] = ("largest pressure in the fitted data (a run cut at its failure point contributes its "
                        "failure pressure); the laws must not be used above it"
                        + (f" (fit restricted to p <= {pmax_kPa} kPa)" if pmax_kPa is not None else ""))
    out.update(_run_summaries(rows, fits, fluff, failure, pmax_kPa))
    return out


#: Keys of a reduction that describe one soil (laws over plate sizes, spreads); in a file with
#: several groups they are given per group only.
_PER_SOIL_KEYS = ("spread_by_size", "spread_all_runs", "sizes", "bekker", "reece", "wong_keq",
                  "size_dependence", "bootstrap", "bernstein_rmse_kPa", "pmax_kPa", "pmax_common_kPa")


def reduce_plate_table(df, *, source=None, fluff: str = "auto", pmax_kPa: Optional[float] = None,
                       failure: str = "cut", n_boot: int = 2000, seed: int = 0, group=None) -> dict:
    """Reduce a long plate table (``run``, plate size, ``sinkage_m``, ``pressure_kPa``).

    The plate size is ``plate_diameter_m`` (circular plate, b = radius) or ``plate_width_m``
    (rectangular plate, b = the smaller of ``plate_width_m`` and ``plate_length_m`` if given),
    constant within a run. Rows of a run are taken in file order (the loading branch). An
    optional ``pressure_bound_kPa`` column (reading bounds of digitised curves) is used by the
    load-peak rule (:func:`detect_failure`). A ``test_set`` or ``group`` column splits the table
    into groups (one soil state and penetrator each); ``group`` selects one.

    Every run gets its Bernstein fit, or null values and the reason (``runs[].reason``). What one
    plate size cannot identify (Bekker's kc, kphi; Reece's k'c, k'phi) is null with the reason.

    Returns a JSON-ready dict: ``runs``, ``spread_by_size`` (mean, std, 95 % interval of the mean
    over repeated runs of one size), ``sizes``, ``bekker``, ``reece``, ``wong_keq``,
    ``size_dependence``, ``bootstrap``, ``pmax_kPa``, ``fluff``, ``failure``, ``inflection``.
    With several groups the per-soil keys are null at the top level (``not_pooled`` gives the
    reason) and each entry of ``groups`` holds them for its group.
    """
    _require(df, PLATE_COLUMNS, source)
    size_col = next((c for c in PLATE_SIZE_COLUMNS if c in df.columns), None)
    if size_col is None:
        raise FitError("required column missing: give plate_diameter_m (circular plate) or "
                       "plate_width_m (rectangular plate)", path=source, column="plate_diameter_m")
    if len(df) == 0:
        raise FitError("no data rows", path=source, column="run")
    data, group_col = _plate_runs(df, source, size_col)
    if group is not None:
        names = list(dict.fromkeys(d.group for d in data))
        if str(group) not in names:
            raise FitError(f"no group {group!r}" + (f" (groups: {', '.join(map(str, names))})" if group_col
                                                    else " (the table has no test_set or group column)"),
                           path=source, column=group_col or "group")
        data = [d for d in data if d.group == str(group)]
    fitted = [_fit_run(d, size_col, fluff, pmax_kPa, failure) for d in data]
    if not any(f is not None for _, f, _ in fitted):
        raise FitError("no run could be fitted: " + "; ".join(f"run {r['run']}: {r['reason']}" for r, _, _ in fitted),
                       path=source, column="pressure_kPa")
    opts = {"n_boot": n_boot, "seed": seed, "fluff": fluff, "failure": failure, "pmax_kPa": pmax_kPa}
    keys = list(dict.fromkeys(d.group for d in data))

    def reduce(sel):
        part = [fitted[i] for i in sel]
        if not any(f is not None for _, f, _ in part):
            raise FitError("no run of the group could be fitted")
        return _reduce_runs(*map(list, zip(*part)), **opts)

    if len(keys) == 1:
        return {"group_column": group_col, "group": keys[0], **reduce(range(len(data)))}
    rows = [r for r, _, _ in fitted]
    out = {"group_column": group_col, "group": None, "runs": rows, **dict.fromkeys(_PER_SOIL_KEYS),
           "not_pooled": (f"the table holds {len(keys)} groups ({group_col}: {', '.join(keys)}), each its own "
                          "soil state or penetrator: spreads and the laws over plate sizes are fitted per "
                          "group (groups[]); select one with --group")}
    out.update(_run_summaries(rows, [f for _, f, _ in fitted], fluff, failure, pmax_kPa))
    out["groups"] = []
    for g in keys:
        sel = [i for i, d in enumerate(data) if d.group == g]
        try:
            out["groups"].append({"group": g, **reduce(sel)})
        except FitError as exc:
            out["groups"].append({"group": g, "runs": [rows[i] for i in sel], "not_fitted": exc.problem})
    return out


def reduce_shear_table(df, *, source=None) -> dict:
    """Reduce a long shear table (``run``, ``normal_pressure_kPa``, ``shear_displacement_m``,
    ``shear_stress_kPa``) with :func:`fit_shear`."""
    _require(df, SHEAR_COLUMNS, source)
    if len(df) == 0:
        raise FitError("no data rows", path=source, column="run")
    sig = _numeric(df, "normal_pressure_kPa", source)
    j = _numeric(df, "shear_displacement_m", source)
    tau = _numeric(df, "shear_stress_kPa", source)
    if not (sig > 0).all():
        raise FitError("normal pressure must be > 0 kPa", path=source, column="normal_pressure_kPa")
    runs_col = df["run"].astype(str).to_numpy()
    runs = []
    for run in dict.fromkeys(runs_col):
        sel = runs_col == run
        if sel.sum() < MIN_POINTS:
            raise FitError(f"run {run}: fewer than {MIN_POINTS} points", path=source, column="shear_stress_kPa")
        if not (tau[sel] > 0).any():
            raise FitError(f"run {run}: no positive shear stress", path=source, column="shear_stress_kPa")
        runs.append((run, float(np.mean(sig[sel])), j[sel], tau[sel]))
    try:
        return fit_shear(runs)
    except FitError as exc:
        raise FitError(exc.problem, path=source, column=exc.column) from None
