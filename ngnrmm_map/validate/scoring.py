"""The validation set-up (cached model inputs), its thresholds, metrics, diagnostic residuals,
derived covariates and the held-out score."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..config import ModelOptions
from ..physics.extensions import apply_empirical, hinge_eval
from ..table import evaluate_prepared, prepare_rows
from .diagnose import fit_hinge
from .noise import condition_columns

MEASURED = ("drawbar_pull_N", "dp_coef", "sinkage_m", "motion_resistance_coef", "torque_Nm",
            "max_slope_pct", "go", "speed_kph")
ID_COLUMNS = ("test_id", "group", "trial", "run", "repeat")
#: the share of the flexible term's held-out gain (over the calibrated model) a mechanism on the
#: same covariate must reach to be the cause
MECHANISM_SHARE = 0.35
#: smallest held-out gain (fraction of normalised SSE) that counts as an improvement
MIN_GAIN = 0.03
ALPHA = 0.05
#: rows a covariate needs to be scored at all (``covariate_structure``, ``derived_covariates``);
#: so also the fewest measured values of a quantity that validate will judge
MIN_ROWS = 8
#: training rows every fold needs: the hinge fit of a residual has up to 5 coefficients
#: (intercept, slope, 3 knots), the empirical correction is fitted only on 6 or more
MIN_TRAIN_ROWS = 6


@dataclass
class Setup:
    df: pd.DataFrame
    db: object
    vehicles_dir: object
    options: ModelOptions
    quantities: list
    measured: dict
    groups: np.ndarray | None      # the group label of each row; None: each row is its own group
    source: str = "table"
    scales: dict = field(default_factory=dict)
    #: the baseline's chi-square against the measurement noise per quantity (``noise.misfit``)
    misfit: dict = field(default_factory=dict)
    #: the measurement noise per quantity (``noise.noise_model``)
    noise: dict = field(default_factory=dict)

    _cache: dict = field(default_factory=dict)

    def prepared(self, rows):
        """The model inputs of ``rows`` (cached)."""
        key = np.asarray(rows, bool).tobytes()
        prep = self._cache.get(key)
        if prep is None:
            sub = self.df[rows].reset_index(drop=True)
            prep = prepare_rows(sub, db=self.db, vehicles_dir=self.vehicles_dir, options=self.options,
                                source=self.source)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = prep
        return prep

    def predict(self, rows, extensions):
        prep = self.prepared(rows)
        res, _ = evaluate_prepared(prep, list(self.options.extensions) + list(extensions))
        return res, prep


def metrics(measured, predicted, quantity):
    ok = np.isfinite(measured) & np.isfinite(predicted)
    m, p = measured[ok], predicted[ok]
    if ok.sum() == 0:
        return {"n": 0}
    if quantity == "go":
        tp = int(np.sum((m == 1) & (p == 1)))
        tn = int(np.sum((m == 0) & (p == 0)))
        fp = int(np.sum((m == 0) & (p == 1)))
        fn = int(np.sum((m == 1) & (p == 0)))
        return {"n": int(ok.sum()), "accuracy": (tp + tn) / ok.sum(),
                "confusion": {"go_predicted_go": tp, "nogo_predicted_nogo": tn, "nogo_predicted_go": fp,
                              "go_predicted_nogo": fn},
                "rmse": float(np.sqrt(np.mean((p - m) ** 2))), "bias": float(np.mean(p - m))}
    res = p - m
    ss = float(np.sum((m - m.mean()) ** 2))
    constant = np.ptp(m) <= 1e-12 * np.max(np.abs(m))    # no variance to explain: R^2 undefined (null)
    return {"n": int(ok.sum()), "rmse": float(np.sqrt(np.mean(res ** 2))), "bias": float(np.mean(res)),
            "r2": None if constant or not ss > 0 else float(1 - np.sum(res ** 2) / ss)}


RELATIVE = ("sinkage_m", "motion_resistance_coef", "torque_Nm", "speed_kph")


def diagnostic_residual(q, measured, baseline):
    """Residual on a scale where measurement noise is roughly homoscedastic, for the diagnosis.

    Sinkage, resistance, torque and speed: relative to the prediction (|p| + 10 % of the median
    |p|, so near-zero predictions do not blow up); drawbar pull: per unit normal load (a
    coefficient); coefficients, slopes and GO: as they are.
    """
    return (measured - baseline[q]) / diagnostic_scale(q, baseline)


def diagnostic_scale(q, pred):
    """The divisor of :func:`diagnostic_residual` for quantity ``q`` at the predictions ``pred``."""
    p = np.asarray(pred[q], float)
    if q in RELATIVE:
        return np.abs(p) + 0.1 * np.nanmedian(np.abs(p))
    if q == "drawbar_pull_N":
        return np.asarray(pred["normal_load_N"], float)
    return np.ones_like(p)


def derived_covariates(df, baseline, prep):
    """Condition columns plus |slip|, predicted sinkage / radius and saturation."""
    cov = {}
    for c in condition_columns(df, MEASURED, ID_COLUMNS):
        v = pd.to_numeric(df[c], errors="coerce")
        if v.notna().sum() >= 8 and v.nunique() > 1:
            cov[c] = v.to_numpy(dtype=float)
    if "slip" in cov:
        cov["abs_slip"] = np.abs(cov["slip"])
    sat = np.full(len(df), np.nan)
    radius = np.full(len(df), np.nan)
    for rows, gear, soil, grade, slip, c in prep.groups:
        if "saturation" in c:
            sat[rows] = c["saturation"]
        radius[rows] = np.broadcast_to(gear.radius, (int(rows.sum()),))
    if np.isfinite(sat).sum() >= 8 and np.nanstd(sat) > 0:
        cov["saturation"] = sat
    cov["sinkage_ratio"] = baseline["sinkage_m"] / radius
    return {k: v for k, v in cov.items() if np.isfinite(v).sum() >= 8 and np.nanstd(v) > 0}


def score(setup, baseline, heldout):
    """Gain in normalised held-out SSE over all continuous measured quantities (0 = none)."""
    before = after = 0.0
    per_q = {}
    for q in setup.quantities:
        m = setup.measured[q]
        ok = np.isfinite(m) & np.isfinite(baseline[q]) & np.isfinite(heldout[q])
        if ok.sum() == 0:
            continue
        b = float(np.sqrt(np.mean((baseline[q][ok] - m[ok]) ** 2)))
        a = float(np.sqrt(np.mean((heldout[q][ok] - m[ok]) ** 2)))
        per_q[q] = {"rmse_before": b, "rmse_after": a, "relative_gain": (1 - a / b) if b > 0 else 0.0}
        if q != "go":
            before += ok.sum() * (b / setup.scales[q]) ** 2
            after += ok.sum() * (a / setup.scales[q]) ** 2
    return (1 - after / before) if before > 0 else 0.0, per_q


def empirical_model(setup: Setup, covariate: str, cov: dict, baseline, quantities):
    """Fit/predict pair for a hinge correction of ``quantities`` against one covariate."""
    x = cov[covariate]

    def fit(rows):
        specs = []
        for q in quantities:
            p = baseline[q]
            eps = float(0.1 * np.nanmedian(np.abs(p[rows]))) if q in RELATIVE else None
            r = (setup.measured[q] - p) / ((np.abs(p) + eps) if eps is not None else 1.0)
            ok = rows & np.isfinite(r) & np.isfinite(x)
            if ok.sum() >= 6:
                specs.append({"name": "empirical", "quantity": q, "covariate": covariate, "relative_eps": eps,
                              **fit_hinge(x[ok], r[ok])})
        return specs

    def predict(specs, rows):
        out = {q: baseline[q][rows].copy() for q in setup.quantities}
        for s in specs:
            corr = hinge_eval(x[rows], s["x_mean"], s["x_scale"], s["knots"], s["coefficients"])
            out[s["quantity"]] = apply_empirical(out[s["quantity"]], corr, s["relative_eps"])
        return out

    return fit, predict
