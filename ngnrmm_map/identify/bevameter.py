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
  :data:`FLUFF_MIN_GAIN` (5 %), otherwise z0 = 0. Points at z <= z0 are predicted as p = 0.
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
    inflection: dict = field(default_factory=dict)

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

    Searched in [0, z at which p first reaches FLUFF_SEARCH_FRACTION of the largest pressure]:
    a grid of ``n_grid`` offsets, then a bounded scalar minimisation around the best one.
    Returns (z0, rmse_kPa).
    """
    z = np.asarray(z, dtype=float)
    p = np.asarray(p, dtype=float)
    reach = np.flatnonzero(p >= FLUFF_SEARCH_FRACTION * p.max())
    z_hi = float(z[reach[0]]) if reach.size else 0.0
    z_hi = min(z_hi, float(np.quantile(z, 0.9)))
    if not z_hi > 0:
        return 0.0, _fit_at_offset(z, p, 0.0)[4]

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
            return float(res.x), float(res.fun)
    return float(grid[i]), float(vals[i])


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


def fit_bernstein(z_m, p_kPa, *, fluff: str = "auto", pmax_kPa: Optional[float] = None) -> BernsteinFit:
    """Fit Bernstein's p = k (z - z0)^n to one loading curve by Wong's weighted least squares.

    Parameters
    ----------
    z_m, p_kPa : sinkage [m] and pressure [kPa] of the loading branch, in test order.
    fluff : ``"auto"`` (fit an offset z0 and keep it if it lowers the RMSE by FLUFF_MIN_GAIN),
        ``"fit"`` (always use the fitted z0) or ``"none"`` (z0 = 0).
    pmax_kPa : fit only the points before the first pressure above this [kPa]; None: all.

    Returns
    -------
    BernsteinFit, with ``fluff`` (what was done about regime A) and ``inflection`` (regimes B to
    C: detection, and when detected the two branches' own k and n).

    Example: exact data p = 800 z^0.9 are fitted with k = 800, n = 0.9.

    >>> z = np.linspace(0.001, 0.05, 50)
    >>> f = fit_bernstein(z, 800 * z ** 0.9, fluff="none")
    >>> round(f.k, 6), round(f.n, 9)
    (800.0, 0.9)
    """
    z = np.asarray(z_m, dtype=float)
    p = np.asarray(p_kPa, dtype=float)
    if z.shape != p.shape or z.ndim != 1:
        raise FitError("sinkage and pressure must be 1-D arrays of the same length")
    if not np.all(np.isfinite(z)) or not np.all(np.isfinite(p)):
        raise FitError("sinkage and pressure must be finite numbers")
    if not (p > 0).any():
        raise FitError("no positive pressures")
    keep = pressure_range_mask(p, pmax_kPa)
    z, p = z[keep], p[keep]
    if (p > 0).sum() < MIN_POINTS:
        raise FitError(f"fewer than {MIN_POINTS} points with positive pressure"
                       + (f" below pmax {pmax_kPa} kPa" if pmax_kPa is not None else ""))
    if fluff not in ("auto", "fit", "none"):
        raise ValueError(f"fluff must be 'auto', 'fit' or 'none', not {fluff!r}")
    k0, n0, cov0, dof0, rmse0, m0, pred0 = _fit_at_offset(z, p, 0.0)
    z0, info = 0.0, {"mode": fluff, "z0_m": 0.0, "rmse_without_kPa": rmse0}
    if fluff != "none":
        z0_fit, rmse_fit = find_fluff_offset(z, p)
        gain = 1.0 - rmse_fit / rmse0 if rmse0 > 0 else 0.0
        info.update({"z0_fitted_m": z0_fit, "rmse_with_kPa": rmse_fit, "rmse_gain": gain})
        if fluff == "fit" or (gain >= FLUFF_MIN_GAIN and z0_fit > 0):
            z0 = z0_fit
            info["action"] = "offset subtracted: p = k (z - z0)^n, p = 0 for z <= z0"
        else:
            info["action"] = f"no offset: fitted z0 lowers the RMSE by less than {FLUFF_MIN_GAIN:.0%}"
    else:
        info["action"] = "no offset (fluff='none')"
    info["z0_m"] = z0
    k, n, cov, dof, rmse, m, pred = _fit_at_offset(z, p, z0)
    ss_tot = float(((p - p.mean()) ** 2).sum())
    r2 = 1.0 - float(((p - pred) ** 2).sum()) / ss_tot if ss_tot > 0 else np.nan
    infl = detect_inflection(z, p, z0)
    if infl.get("detected"):
        branches = {}
        for name, sel in (("below", z < infl["z_m"]), ("above", z >= infl["z_m"])):
            try:
                kb, nb, _, _, rb, mb, _ = _fit_at_offset(z[sel], p[sel], z0)
                branches[name] = {"k_kPa_m_n": kb, "n": nb, "rmse_kPa": rb, "n_points": mb,
                                  "p_range_kPa": [float(p[sel].min()), float(p[sel].max())]}
            except FitError as exc:
                branches[name] = {"error": exc.problem}
        infl["branches"] = branches
        infl["action"] = ("main fit spans both regimes; both branches fitted and reported; "
                          "restrict the fit with pmax to the application's pressure range")
    else:
        infl["action"] = "none needed"
    return BernsteinFit(k=k, n=n, z0_m=z0, rmse_kPa=rmse, r_squared=r2, n_points=int(len(p)),
                        n_log_points=m, pmax_kPa=float(p.max()), z_max_m=float(z.max()),
                        cov_lnk_n=cov, dof=dof, fluff=info, inflection=infl)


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


def fit_bekker(runs: Sequence[PlateRun], *, n_boot: int = 2000, seed: int = 0) -> dict:
    """Bekker kc, kphi, Reece k'c, k'phi and Wong's k_eq with one common n, over plate sizes.

    Parameters
    ----------
    runs : the plate runs with their fitted ranges and fluff offsets; two or more distinct b.
    n_boot : bootstrap resamples over runs (within each plate size); 0 disables it.
    seed : seed of the bootstrap.

    Returns
    -------
    dict with ``sizes`` (b_m, k_kPa_m_n at the common n, runs), ``bekker``, ``reece``,
    ``wong_keq`` (values, pressure RMSE over all points and per run, fit-covariance 95 %
    intervals, bootstrap std and 95 % percentile intervals), ``pmax_kPa``.

    Raises
    ------
    FitError with fewer than two plate sizes.

    Example (hand-solvable): exact curves p = k_j z for b = 0.05 and 0.10 m with k_j = 1200 and
    1000 kPa/m give kc = (1200 - 1000)/(1/0.05 - 1/0.10) = 20 and kphi = 1000 - 20/0.10 = 800.
    """
    b_all = np.array([r.b_m for r in runs], dtype=float)
    sizes = np.unique(b_all)
    if len(sizes) < 2:
        raise FitError(f"Bekker's kc and kphi need two or more plate sizes; the data have one "
                       f"(b = {sizes[0] if len(sizes) else 'none'} m)")
    J = len(sizes)
    size_of = np.searchsorted(sizes, b_all)
    S_run = np.array([r.log_sums() for r in runs])                     # (R, 5)
    onehot = (size_of[None, :] == np.arange(J)[:, None]).astype(float)  # (J, R)
    n, lnk, lnkeq = _bekker_from_sums(onehot @ S_run, sizes)
    k = np.exp(lnk)
    kc, kphi, kcp, kphip, Ap, Bp = _moduli_from_k(k, n, sizes)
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
    XtWX = X.T @ (X * w[:, None])
    cov = s2 * np.linalg.inv(XtWX)                                     # (J+1, J+1)
    t = _t95(dof)
    # d(kc, kphi)/d(lnk_j) = Ap[:, j] k_j ; no dependence on n
    G_b = np.zeros((2, J + 1)); G_b[:, :J] = Ap * k
    cov_b = G_b @ cov @ G_b.T
    kb = k * sizes ** n
    G_r = np.zeros((2, J + 1)); G_r[:, :J] = Bp * kb; G_r[:, J] = Bp @ (kb * np.log(sizes))
    cov_r = G_r @ cov @ G_r.T
    # keq: ln keq = weighted mean of (y - n x) over all points; its variance via n and intercepts
    Wtot = w.sum(); xm = (w * x).sum() / Wtot
    var_lnkeq = s2 / Wtot + xm * xm * cov[J, J]

    def ci_lin(v, var):
        se = float(np.sqrt(max(var, 0.0)))
        return [float(v - t * se), float(v + t * se)]

    # ---- pressure RMSE of each law on each run
    def run_rmse(pred_k):
        out, sq, cnt = [], 0.0, 0
        for r, kk in zip(runs, pred_k):
            pred = kk * np.maximum(r.z_m - r.z0_m, 0.0) ** n
            e = r.p_kPa - pred
            out.append(float(np.sqrt(np.mean(e * e))))
            sq += float((e * e).sum()); cnt += len(e)
        return out, float(np.sqrt(sq / cnt))

    k_bekker_run = kc / b_all + kphi
    k_reece_run = (kcp + b_all * kphip) / b_all ** n
    rm_b, rm_b_all = run_rmse(k_bekker_run)
    rm_r, rm_r_all = run_rmse(k_reece_run)
    rm_e, rm_e_all = run_rmse(np.full(len(runs), keq))

    result = {
        "sizes": [{"b_m": float(sizes[j]), "k_kPa_m_n": float(k[j]),
                   "runs": [r.run for r, s in zip(runs, size_of) if s == j]} for j in range(J)],
        "bekker": {"n": float(n), "kc_kN_m_n1": float(kc), "kphi_kN_m_n2": float(kphi),
                   "rmse_kPa": rm_b_all, "rmse_per_run_kPa": dict(zip([r.run for r in runs], rm_b)),
                   "ci95_fit": {"n": ci_lin(n, cov[J, J]), "kc_kN_m_n1": ci_lin(kc, cov_b[0, 0]),
                                "kphi_kN_m_n2": ci_lin(kphi, cov_b[1, 1])}},
        "reece": {"n": float(n), "kc_prime_kPa": float(kcp), "kphi_prime_kN_m3": float(kphip),
                  "rmse_kPa": rm_r_all, "rmse_per_run_kPa": dict(zip([r.run for r in runs], rm_r)),
                  "ci95_fit": {"kc_prime_kPa": ci_lin(kcp, cov_r[0, 0]),
                               "kphi_prime_kN_m3": ci_lin(kphip, cov_r[1, 1])}},
        "wong_keq": {"n": float(n), "keq_kN_m_n2": keq, "rmse_kPa": rm_e_all,
                     "rmse_per_run_kPa": dict(zip([r.run for r in runs], rm_e)),
                     "ci95_fit": {"keq_kN_m_n2": [keq * float(np.exp(-t * np.sqrt(var_lnkeq))),
                                                  keq * float(np.exp(t * np.sqrt(var_lnkeq)))]}},
        "pmax_kPa": float(max(r.p_kPa.max() for r in runs)),
        "pmax_common_kPa": float(min(r.p_kPa.max() for r in runs)),
        "fit_covariance_note": "fit-covariance intervals treat the points of a curve as independent; "
                               "for densely sampled curves they understate the uncertainty - use the "
                               "bootstrap over runs",
    }

    # ---- bootstrap over runs, within each plate size
    if n_boot and n_boot > 0:
        rng = np.random.default_rng(seed)
        M = np.zeros((n_boot, len(runs)))
        for j in range(J):
            members = np.flatnonzero(size_of == j)
            draws = rng.integers(0, len(members), size=(n_boot, len(members)))
            np.add.at(M, (np.repeat(np.arange(n_boot), len(members)), members[draws].ravel()), 1.0)
        S_boot = np.einsum("jr,br,rk->bjk", onehot, M, S_run)             # (B, J, 5)
        nb, lnkb, lnkeqb = _bekker_from_sums(S_boot, sizes)
        kcb, kphib, kcpb, kphipb, _, _ = _moduli_from_k(np.exp(lnkb), nb, sizes)
        keqb = np.exp(lnkeqb)
        zfac = Z_REF_M ** (nb - n)    # z_ref-equivalent moduli (R03 of docs/st_database.md)

        def summ(v, raw=None):
            v = np.asarray(v, dtype=float)
            out = {"std": float(np.std(v, ddof=1)),
                   "ci95": [float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5))]}
            if raw is not None:
                out["std_raw"] = float(np.std(raw, ddof=1))
            return out

        result["bootstrap"] = {
            "n_boot": int(n_boot), "seed": int(seed),
            "method": "runs resampled with replacement within each plate size; moduli spreads (std, "
                      "ci95) as z_ref-equivalents k z_ref^(n_b - n), z_ref = 0.05 m; std_raw: the "
                      "moduli themselves (n and k covary, so std_raw is larger)",
            "runs_per_size": [int((size_of == j).sum()) for j in range(J)],
            "n": summ(nb), "kc_kN_m_n1": summ(kcb * zfac, kcb), "kphi_kN_m_n2": summ(kphib * zfac, kphib),
            "kc_prime_kPa": summ(kcpb), "kphi_prime_kN_m3": summ(kphipb),
            "keq_kN_m_n2": summ(keqb * zfac, keqb),
        }
        for key, (grp, name) in {"n": ("bekker", "n"), "kc_kN_m_n1": ("bekker", "kc_kN_m_n1"),
                                 "kphi_kN_m_n2": ("bekker", "kphi_kN_m_n2"),
                                 "kc_prime_kPa": ("reece", "kc_prime_kPa"),
                                 "kphi_prime_kN_m3": ("reece", "kphi_prime_kN_m3"),
                                 "keq_kN_m_n2": ("wong_keq", "keq_kN_m_n2")}.items():
            result[grp].setdefault("std_bootstrap", {})[name] = result["bootstrap"][key]["std"]
            result[grp].setdefault("ci95_bootstrap", {})[name] = result["bootstrap"][key]["ci95"]
        if any((size_of == j).sum() < 2 for j in range(J)):
            result["bootstrap"]["note"] = ("a plate size with one run contributes no run-to-run spread; "
                                           "repeat each size to measure the variance")
    return result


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
SHEAR_COLUMNS = ("run", "normal_pressure_kPa", "shear_displacement_m", "shear_stress_kPa")


def _numeric(df, col, source):
    """A column of finite numbers (no empty cells); FitError naming the column and rows."""
    from ..table import _at, numeric_column

    try:
        v = numeric_column(df, col, source, empty_hint=None)
    except InputError as exc:
        raise FitError.from_input_error(exc) from None
    empty = np.isnan(v)
    if empty.any():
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


def reduce_plate_table(df, *, source=None, fluff: str = "auto", pmax_kPa: Optional[float] = None,
                       n_boot: int = 2000, seed: int = 0) -> dict:
    """Reduce a long plate table (``run``, plate size, ``sinkage_m``, ``pressure_kPa``).

    The plate size is ``plate_diameter_m`` (circular plate, b = radius) or ``plate_width_m``
    (rectangular plate, b = the smaller of ``plate_width_m`` and ``plate_length_m`` if given),
    constant within a run. Rows of a run are taken in file order (the loading branch).

    Returns a JSON-ready dict: ``runs`` (per-run Bernstein fit), ``spread_by_size`` (mean, std,
    95 % interval of the mean over repeated runs of one size), ``bekker``, ``reece``,
    ``wong_keq``, ``bootstrap``, ``pmax_kPa``, ``fluff``, ``inflection``.
    """
    _require(df, PLATE_COLUMNS, source)
    size_col = next((c for c in PLATE_SIZE_COLUMNS if c in df.columns), None)
    if size_col is None:
        raise FitError("required column missing: give plate_diameter_m (circular plate) or "
                       "plate_width_m (rectangular plate)", path=source, column="plate_diameter_m")
    if len(df) == 0:
        raise FitError("no data rows", path=source, column="run")
    z = _numeric(df, "sinkage_m", source)
    p = _numeric(df, "pressure_kPa", source)
    size = _numeric(df, size_col, source)
    length = _numeric(df, "plate_length_m", source) if (size_col == "plate_width_m" and "plate_length_m" in df.columns) else None
    if not (size > 0).all():
        raise FitError("plate size must be > 0 m", path=source, column=size_col)
    if not (p > 0).any():
        raise FitError("no positive pressures in the table", path=source, column="pressure_kPa")
    runs_col = df["run"].astype(str).to_numpy()
    order = list(dict.fromkeys(runs_col))
    fits, prepared, rows = [], [], []
    for run in order:
        sel = runs_col == run
        sz = np.unique(size[sel])
        if len(sz) != 1:
            raise FitError(f"run {run}: plate size changes within the run ({sz.tolist()})", path=source, column=size_col)
        if size_col == "plate_diameter_m":
            b = float(sz[0]) / 2.0
        else:
            b = float(sz[0]) if length is None else float(min(sz[0], np.unique(length[sel]).min()))
        try:
            f = fit_bernstein(z[sel], p[sel], fluff=fluff, pmax_kPa=pmax_kPa)
        except FitError as exc:
            raise FitError(f"run {run}: {exc.problem}", path=source, column="pressure_kPa") from None
        keep = pressure_range_mask(p[sel], pmax_kPa)
        prepared.append(PlateRun(run=run, b_m=b, z_m=z[sel][keep], p_kPa=p[sel][keep], z0_m=f.z0_m))
        fits.append(f)
        ci = f.ci95()
        rows.append({
            "run": run,
            "plate_diameter_m": float(sz[0]) if size_col == "plate_diameter_m" else None,
            "plate_width_m": float(sz[0]) if size_col == "plate_width_m" else None,
            "b_m": b,
            "bernstein_k_kPa_m_n": f.k, "bernstein_n": f.n, "rmse_kPa": f.rmse_kPa, "r_squared": f.r_squared,
            "ci95_fit": ci, "n_se": f.n_se, "z0_m": f.z0_m, "n_points": f.n_points,
            "pmax_kPa": f.pmax_kPa, "z_max_m": f.z_max_m,
            "fluff": f.fluff, "inflection": f.inflection,
        })
    b_runs = np.array([r.b_m for r in prepared])
    spread = []
    for b in np.unique(b_runs):
        idx = np.flatnonzero(b_runs == b)
        spread.append({"b_m": float(b), "runs": [rows[i]["run"] for i in idx],
                       "bernstein_n": _spread([fits[i].n for i in idx]),
                       "bernstein_k_kPa_m_n": _spread([fits[i].k for i in idx]),
                       "rmse_kPa": _spread([fits[i].rmse_kPa for i in idx])})
    out = {"runs": rows, "spread_by_size": spread,
           "spread_all_runs": {"bernstein_n": _spread([f.n for f in fits]),
                               "bernstein_k_kPa_m_n": _spread([f.k for f in fits])}}
    try:
        bek = fit_bekker(prepared, n_boot=n_boot, seed=seed)
    except FitError as exc:
        raise FitError(exc.problem, path=source, column=size_col) from None
    for r in rows:
        r["rmse_bekker_kPa"] = bek["bekker"]["rmse_per_run_kPa"][r["run"]]
        r["rmse_reece_kPa"] = bek["reece"]["rmse_per_run_kPa"][r["run"]]
        r["rmse_wong_keq_kPa"] = bek["wong_keq"]["rmse_per_run_kPa"][r["run"]]
    out.update(bek)
    out["bernstein_rmse_kPa"] = float(np.sqrt(np.mean([f.rmse_kPa ** 2 * f.n_points for f in fits])
                                              * len(fits) / sum(f.n_points for f in fits)))
    out["pmax_kPa"] = float(max(f.pmax_kPa for f in fits))
    out["pmax_note"] = ("largest pressure in the fitted data; the laws must not be used above it"
                        + (f" (fit restricted to p <= {pmax_kPa} kPa)" if pmax_kPa is not None else ""))
    n_off = sum(1 for f in fits if f.z0_m > 0)
    out["fluff"] = {"mode": fluff, "runs_with_offset": n_off,
                    "z0_m": {r["run"]: r["z0_m"] for r in rows},
                    "action": ("offset z0 fitted per run and subtracted where it lowers the RMSE by "
                               f">= {FLUFF_MIN_GAIN:.0%}" if fluff == "auto" else
                               "offset fitted and subtracted in every run" if fluff == "fit" else
                               "no offset fitted")}
    detected = [r["run"] for r, f in zip(rows, fits) if f.inflection.get("detected")]
    out["inflection"] = {"runs_detected": detected,
                         "action": ("none detected" if not detected else
                                    "main fits span both regimes; each detected run reports both "
                                    "branches (runs[].inflection.branches); pass --pmax to fit "
                                    "one regime")}
    out["fit_range"] = {"pmax_limit_kPa": pmax_kPa}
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
