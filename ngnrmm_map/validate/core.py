"""validate: what the model gets wrong, where the error lives, the cause, the extension and its gain.

1. Baseline predictions of every measured quantity by the same model ``predict`` uses; metrics.
2. Residual structure against every candidate covariate (numeric columns and derived ones), on
   held-out folds, with a family-wise permutation test (``diagnose``).
3. Every applicable mechanism of the catalogue (``physics.extensions``) is fitted on training
   folds and scored on held-out folds over all measured quantities; the mechanism that predicts
   held-out data best is the cause, provided it recovers a fair share of what an unconstrained
   empirical correction on the top covariate recovers. Otherwise the finding is ``unexplained``
   (with that covariate and the empirical correction), or ``none`` if nothing is significant.
4. Parameters refitted on all rows, bootstrap confidence intervals (resampling groups).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from ..config import ModelOptions
from ..errors import InputError
from ..physics.extensions import CATALOGUE, Mechanism, apply_empirical, hinge_eval
from ..table import _at, _plural, _require, check_table, evaluate_prepared, numeric_column, prepare_rows
from .diagnose import covariate_structure, fit_hinge, make_folds

log = logging.getLogger(__name__)

MEASURED = ("drawbar_pull_N", "dp_coef", "sinkage_m", "motion_resistance_coef", "torque_Nm",
            "max_slope_pct", "go", "speed_kph")
ID_COLUMNS = ("test_id", "group", "trial", "run", "repeat")
#: the share of the empirical correction's held-out gain a mechanism must reach to be the cause
MECHANISM_SHARE = 0.5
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
    groups: object
    source: str = "table"
    scales: dict = field(default_factory=dict)

    _cache: dict = field(default_factory=dict)

    def predict(self, rows, extensions):
        key = np.asarray(rows, bool).tobytes()
        prep = self._cache.get(key)
        if prep is None:
            sub = self.df[rows].reset_index(drop=True)
            prep = prepare_rows(sub, db=self.db, vehicles_dir=self.vehicles_dir, options=self.options,
                                source=self.source)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = prep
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
    p = baseline[q]
    r = measured - p
    if q in RELATIVE:
        scale = np.abs(p) + 0.1 * np.nanmedian(np.abs(p))
        return r / scale
    if q == "drawbar_pull_N":
        return r / baseline["normal_load_N"]
    return r


def derived_covariates(df, baseline, prep):
    """Condition columns plus |slip|, predicted sinkage / radius and saturation."""
    cov = {}
    for c in df.columns:
        if c in MEASURED or c in ID_COLUMNS:
            continue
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


def _objective_rows(setup: Setup, rows, res):
    parts = []
    for q in setup.quantities:
        if q == "go":
            continue
        r = (res[q] - setup.measured[q][rows]) / setup.scales[q]
        parts.append(np.where(np.isfinite(r), r, 0.0))
    return np.concatenate(parts)


def _starts(mech: Mechanism):
    if mech.name == "moisture_weakening":
        return [(0.5, t) for t in (0.5, 0.65, 0.8, 0.9)]
    if mech.name == "slip_sinkage":
        return [(0.1, 0.1), (0.8, 0.8)]
    return [mech.initial]


def fit_mechanism(setup: Setup, mech: Mechanism, rows):
    """Least-squares fit of a mechanism's parameters on ``rows`` (normalised residuals)."""
    best = None
    lo = np.array([b[0] for b in mech.bounds])
    hi = np.array([b[1] for b in mech.bounds])

    def fun(theta):
        ext = [{"name": mech.name, "parameters": dict(zip(mech.parameters, map(float, theta)))}]
        res, _ = setup.predict(rows, ext)
        return _objective_rows(setup, rows, res)

    for x0 in _starts(mech):
        try:
            sol = least_squares(fun, np.clip(np.array(x0, float), lo + 1e-9, hi - 1e-9), bounds=(lo, hi),
                                diff_step=1e-3, max_nfev=60, x_scale="jac")
        except KeyError:
            return None
        if best is None or sol.cost < best.cost:
            best = sol
    return dict(zip(mech.parameters, map(float, best.x)))


def _ext(mech, params):
    return [{"name": mech.name, "parameters": params}]


def cross_validated(setup: Setup, folds, k, fit, predict):
    """Held-out predictions for every measured quantity from a fit on the other folds."""
    n = len(setup.df)
    out = {q: np.full(n, np.nan) for q in setup.quantities}
    for f in range(k):
        tr, te = folds != f, folds == f
        if te.sum() == 0 or tr.sum() < 4:
            continue
        model = fit(tr)
        if model is None:
            return None
        pred = predict(model, te)
        for q in setup.quantities:
            out[q][te] = pred[q]
    return out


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


def mechanism_model(setup: Setup, mech: Mechanism):
    def fit(rows):
        return fit_mechanism(setup, mech, rows)

    def predict(params, rows):
        res, _ = setup.predict(rows, _ext(mech, params))
        return res

    return fit, predict


def applicable(mech: Mechanism, cov: dict, setup: Setup):
    if not any(q in setup.quantities for q in mech.quantities):
        return False
    name = mech.covariate
    if name == "slip" and "slip" in cov:
        return True
    return name in cov and np.nanstd(cov[name]) > 0


def bootstrap(setup: Setup, mech: Mechanism, n_boot, seed):
    rng = np.random.default_rng(seed + 1)
    groups = setup.groups if setup.groups is not None else np.arange(len(setup.df))
    uniq = np.array(sorted(set(groups), key=str), dtype=object)
    draws = []
    for _ in range(n_boot):
        pick = rng.choice(len(uniq), len(uniq), replace=True)
        idx = np.concatenate([np.flatnonzero(groups == uniq[j]) for j in pick])
        sub = Setup(setup.df.iloc[idx].reset_index(drop=True), setup.db, setup.vehicles_dir, setup.options,
                    setup.quantities, {q: v[idx] for q, v in setup.measured.items()}, None, setup.source, setup.scales)
        p = fit_mechanism(sub, mech, np.ones(len(idx), bool))
        if p is not None:
            draws.append([p[k] for k in mech.parameters])
    d = np.array(draws)
    return {k: [float(np.percentile(d[:, j], 2.5)), float(np.percentile(d[:, j], 97.5))]
            for j, k in enumerate(mech.parameters)} if len(d) else {}


def check_enough_data(measured: dict, groups, gcol, folds, n_folds: int, source):
    """InputError unless the table can carry a grouped ``n_folds``-fold validation.

    Needed: at least ``n_folds`` groups (one held out per fold; rows count as groups when no
    ``group`` or ``test_id`` column is given), ``MIN_ROWS`` measured values of every measured
    quantity, and ``MIN_TRAIN_ROWS`` training rows in every fold, so
    max(MIN_ROWS, ceil(MIN_TRAIN_ROWS k / (k - 1))) rows at the least.
    """
    n = len(folds)
    n_groups = len(set(groups)) if groups is not None else n
    min_rows = max(MIN_ROWS, int(np.ceil(MIN_TRAIN_ROWS * n_folds / (n_folds - 1))))
    held = f"groups ('{gcol}')" if gcol else "rows (no 'group' or 'test_id' column: each row is held out alone)"
    need = (f"a {n_folds}-fold validation needs at least {n_folds} {held} and {min_rows} rows, with "
            f"{MIN_ROWS} measured values of each quantity and {MIN_TRAIN_ROWS} training rows in every fold")
    if n_groups < n_folds or n < min_rows:
        have = f"{_plural(n, 'row')}" + (f" in {_plural(n_groups, 'group')}" if gcol else "")
        raise InputError(f"too little data: {have}; {need} (--folds can go down to 2)",
                         path=source, layer=gcol or "measurements")
    for q, v in measured.items():
        k = int(np.isfinite(v).sum())
        if k < MIN_ROWS:
            raise InputError(f"too little data: {k} measured values; {need} (leave the column out, or empty, "
                             "to validate the others)", path=source, layer=q)
    train = [int(np.sum(folds != f)) for f in range(n_folds)]
    if min(train) < MIN_TRAIN_ROWS:
        raise InputError(f"too little data: one group holds so many of the {n} rows that fold "
                         f"{int(np.argmin(train)) + 1} trains on {min(train)}; {need}",
                         path=source, layer=gcol or "measurements")


def validate_frame(df: pd.DataFrame, db=None, vehicles_dir="configs/vehicles", options: ModelOptions = ModelOptions(),
                   n_folds=5, seed=0, n_perm=199, n_boot=50, source="table"):
    """Run the whole validation on a measurement table; returns (result dict, plot data).

    Raises InputError when a measured column holds text or non-finite values (``go``: other than
    0 and 1), or when the table is too small for the grouped K-fold (:func:`check_enough_data`).
    """
    df = check_table(df, source).reset_index(drop=True)
    measured = {q: numeric_column(df, q, source, empty_hint="if not measured") for q in MEASURED if q in df.columns}
    measured = {q: v for q, v in measured.items() if np.isfinite(v).any()}
    quantities = list(measured)
    if not quantities:
        raise InputError(f"no measured quantity column (any of: {', '.join(MEASURED)})", path=source, layer="measurements")
    if "go" in measured:
        bad = np.isfinite(measured["go"]) & ~np.isin(measured["go"], (0.0, 1.0))
        if bad.any():
            raise InputError(f"values other than 0 (NOGO) and 1 (GO) at {_at(bad)} "
                             f"(first: {measured['go'][bad][0]:g})", path=source, layer="go")
    gcol = "group" if "group" in df.columns else "test_id" if "test_id" in df.columns else None
    if gcol:
        _require(df, np.ones(len(df), bool), (gcol,), source, "to hold out whole groups in the K-fold")
    groups = df[gcol].astype(str).str.strip().to_numpy() if gcol else None
    folds, k = make_folds(len(df), n_folds, groups, seed)
    check_enough_data(measured, groups, gcol, folds, n_folds, source)
    setup = Setup(df, db, vehicles_dir, options, quantities, measured, groups, source)
    all_rows = np.ones(len(df), bool)
    baseline, prep = setup.predict(all_rows, [])
    for q in quantities:
        ok = np.isfinite(measured[q]) & np.isfinite(baseline[q])
        if ok.sum() < MIN_ROWS:
            raise InputError(f"the model predicts this quantity at {int(ok.sum())} of the "
                             f"{int(np.isfinite(measured[q]).sum())} measured rows, fewer than the {MIN_ROWS} validate "
                             "needs (speed, power-limited slope and GO need a vehicle: a single wheel has no "
                             "powertrain)", path=source, layer=q)
        rm = float(np.sqrt(np.mean((baseline[q][ok] - measured[q][ok]) ** 2))) if ok.any() else 1.0
        sd = float(np.nanstd(measured[q])) or 1.0
        setup.scales[q] = max(rm, 1e-3 * sd, 1e-12)

    cov = derived_covariates(setup.df, baseline, prep)
    result = {"n_rows": int(len(df)), "n_folds": int(k), "grouped_by": gcol, "quantities": {}}
    structure = {}
    for j, q in enumerate(quantities):
        r = diagnostic_residual(q, measured[q], baseline)
        st = covariate_structure(r, cov, folds, k, n_perm=n_perm, seed=seed + j)
        structure[q] = st
        result["quantities"][q] = {**metrics(measured[q], baseline[q], q), "top_covariates": st[:5]}

    nq = max(1, len([q for q in quantities if structure[q]]))
    if nq / (n_perm + 1) >= ALPHA:
        log.warning("with %d permutations and %d quantities no structure can reach p < %.2f; use more",
                    n_perm, nq, ALPHA)
    sig = [(q, s) for q in quantities for s in structure[q][:1] if s["p_value"] * nq < ALPHA]
    plot = {"baseline": baseline, "measured": measured, "covariates": cov, "after": None, "structure": structure}

    if not sig:
        result["finding"] = {"cause": "none", "covariate": None, "quantities": [], "significant": False,
                             "summary": "Residuals show no structure beyond noise against any covariate "
                                        "(family-wise permutation test); the baseline model stands."}
        result["extension"] = None
        result["gain"] = {}
        result["candidates"] = []
        return result, plot

    top_q, top = max(sig, key=lambda t: t[1]["explained_fraction"])
    top_cov = top["name"]
    # the quantities whose residuals follow that covariate significantly
    emp_qs = [q for q in quantities for c in structure[q] if c["name"] == top_cov and c["p_value"] * nq < ALPHA]
    emp_fit, emp_pred = empirical_model(setup, top_cov, cov, baseline, emp_qs)
    emp_held = cross_validated(setup, folds, k, emp_fit, emp_pred)
    emp_score, emp_perq = score(setup, baseline, emp_held)

    candidates = []
    for mech in CATALOGUE.values():
        if not applicable(mech, cov, setup):
            continue
        fit, pred = mechanism_model(setup, mech)
        held = cross_validated(setup, folds, k, fit, pred)
        if held is None:
            continue
        s, perq = score(setup, baseline, held)
        candidates.append({"name": mech.name, "covariate": mech.covariate, "heldout_gain": s, "per_quantity": perq,
                           "_held": held})
    candidates.sort(key=lambda c: -c["heldout_gain"])
    result["candidates"] = [{k2: v for k2, v in c.items() if k2 != "_held"} for c in candidates]
    result["candidates"].append({"name": "empirical", "covariate": top_cov, "heldout_gain": emp_score,
                                 "per_quantity": emp_perq})

    best = candidates[0] if candidates else None
    if best is not None and best["heldout_gain"] >= MIN_GAIN and best["heldout_gain"] >= MECHANISM_SHARE * emp_score:
        mech = CATALOGUE[best["name"]]
        params = fit_mechanism(setup, mech, all_rows)
        ci = bootstrap(setup, mech, n_boot, seed) if n_boot else {}
        qs = [q for q, g in best["per_quantity"].items() if g["relative_gain"] > 0.01]
        result["finding"] = {
            "cause": mech.name, "covariate": mech.covariate, "quantities": qs, "significant": True,
            "summary": (f"Residuals follow {mech.covariate}; the {mech.name} term ({mech.doc}) cuts the held-out "
                        f"normalised error by {100 * best['heldout_gain']:.0f}% ({mech.reference}).")}
        result["extension"] = {"name": mech.name, "parameters": params, "parameter_ci": ci,
                               "reference": mech.reference, "doc": mech.doc}
        result["gain"] = best["per_quantity"]
        plot["after"] = best["_held"]
    elif emp_score < MIN_GAIN:
        result["finding"] = {
            "cause": "unexplained", "covariate": top_cov, "quantities": emp_qs, "significant": True,
            "summary": (f"Residuals of {', '.join(emp_qs)} follow {top_cov} (permutation test), but neither a "
                        f"catalogued mechanism nor an empirical correction on {top_cov} improves held-out "
                        f"predictions (empirical {100 * emp_score:.0f}%); no extension is fitted.")}
        result["extension"] = None
        result["gain"] = emp_perq
        plot["after"] = None
    else:
        specs = emp_fit(all_rows)
        result["finding"] = {
            "cause": "unexplained", "covariate": top_cov, "quantities": emp_qs, "significant": True,
            "summary": (f"Residuals of {', '.join(emp_qs)} follow {top_cov}, which no catalogued mechanism explains "
                        f"(best: {best['name'] if best else 'none'}, held-out gain "
                        f"{100 * (best['heldout_gain'] if best else 0):.0f}% vs {100 * emp_score:.0f}% for an "
                        f"empirical correction); an empirical correction is fitted, labelled as such.")}
        result["extension"] = {"name": "empirical", "covariate": top_cov, "parameters": {"corrections": specs},
                               "parameter_ci": {}, "doc": "piecewise-linear correction of the residuals (empirical)"}
        result["gain"] = emp_perq
        plot["after"] = emp_held
    return result, plot


def extension_specs(result) -> list:
    """The model-config extension list for a validate result (empty for 'none')."""
    ext = result.get("extension")
    if not ext:
        return []
    if ext["name"] == "empirical":
        return list(ext["parameters"]["corrections"])
    return [{"name": ext["name"], "parameters": ext["parameters"]}]
