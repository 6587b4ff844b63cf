"""Bernstein's p = k (z - z0)^n on one plate run, by Wong's weighted least squares [1, 2], with
the fitted range (pmax and the failure cut) and the fluff-offset decision.

Units, methods and references [n] as in :mod:`ngnrmm_map.identify.bevameter`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .core import MIN_DISTINCT_SINKAGES, MIN_POINTS, FitError, _fit_at_offset, _pct, _t95
from .regimes import FLUFF_MIN_GAIN, detect_failure, detect_inflection, find_fluff_offset, fluff_offset_objection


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
    distinct = np.unique(z[p > 0])
    if len(distinct) < MIN_DISTINCT_SINKAGES:
        raise FitError(f"{len(distinct)} distinct sinkage(s) among the loaded points "
                       f"({', '.join(f'{v:g}' for v in distinct[:3])} m): a pressure-sinkage law needs the plate "
                       f"to sink, at least {MIN_DISTINCT_SINKAGES} distinct sinkages", column="sinkage_m")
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
    if pmax_kPa is not None and idx.size < MIN_POINTS:
        raise FitError(f"--pmax {pmax_kPa:g} kPa keeps {idx.size} point(s) of a loading curve (its first pressure "
                       f"is {p[0]:.4g} kPa); a fit needs at least {MIN_POINTS}: raise --pmax", column="pressure_kPa")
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
