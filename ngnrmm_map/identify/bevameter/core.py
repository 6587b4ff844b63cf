"""Shared parts of the bevameter reduction: the fit error, the weighted least-squares line and
the log points of a power-law fit, and small statistics helpers.

Units as in :mod:`ngnrmm_map.identify.bevameter`.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from ...errors import InputError

#: Reference sinkage for z_ref-equivalent moduli spreads [m] (same as the database).
Z_REF_M = 0.05
#: Fewest points a run must have (with p > 0) for a fit.
MIN_POINTS = 5
#: distinct sinkages a loading curve needs for k, n and the offset z0 to be determined
MIN_DISTINCT_SINKAGES = 3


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


def _spread(values):
    v = np.asarray(values, dtype=float)
    m = len(v)
    out = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if m > 1 else None, "runs": m}
    if m > 1:
        h = _t95(m - 1) * out["std"] / np.sqrt(m)
        out["ci95_mean"] = [out["mean"] - h, out["mean"] + h]
    return out
