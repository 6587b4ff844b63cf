"""validate: what the model gets wrong, where the error lives, the cause, the extension and its gain.

1. Baseline predictions of every measured quantity by the same model ``predict`` uses; metrics.
2. Residual structure against every candidate covariate (numeric columns and derived ones), on
   held-out folds, with a family-wise permutation test (``diagnose``).
3. Attribution (``attribute``, fitting and tests in ``attribution``), in this order:
   (a) calibrate: a stiffness and a shear-strength multiplier (per soil where the data allow),
       held out, against the baseline; a set whose only error is that gets ``calibration``;
   (b) covariate: a flexible in-model term per covariate, held out, against the calibrated
       model; the winner by a paired sign-flip test over groups; two that cannot be told
       apart (and that no one mechanism shares) give ``ambiguous``;
   (c) mechanism: only the catalogue terms driven by the winning covariate compete, each with
       the same calibration nuisance; the best is the cause if it is significant and recovers
       at least ``MECHANISM_SHARE`` of the flexible term's gain, else ``unexplained`` (with an
       empirical correction, labelled as such). ``none`` when nothing is significant.
4. Parameters refitted on all rows, bootstrap confidence intervals (resampling groups).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..config import ModelOptions
from ..errors import InputError
from ..physics.extensions import CATALOGUE, NOT_MECHANISMS, apply_empirical, hinge_eval
from ..table import _at, _plural, _require, check_table, evaluate_prepared, numeric_column, prepare_rows
from .attribution import Fitter, Term, paired_max_p, paired_p
from .diagnose import covariate_structure, fit_hinge, make_folds

log = logging.getLogger(__name__)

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
    groups: object
    source: str = "table"
    scales: dict = field(default_factory=dict)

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


def bootstrap(setup: Setup, cov: dict, term: Term, n_boot, seed):
    """Percentile 95 % intervals of a term's parameters, refitted on groups resampled with
    replacement (Efron & Tibshirani 1993, ch. 13)."""
    rng = np.random.default_rng(seed + 1)
    groups = setup.groups if setup.groups is not None else np.arange(len(setup.df))
    uniq = np.array(sorted(set(groups), key=str), dtype=object)
    draws = []
    for _ in range(n_boot):
        pick = rng.choice(len(uniq), len(uniq), replace=True)
        idx = np.concatenate([np.flatnonzero(groups == uniq[j]) for j in pick])
        sub = Setup(setup.df.iloc[idx].reset_index(drop=True), setup.db, setup.vehicles_dir, setup.options,
                    setup.quantities, {q: v[idx] for q, v in setup.measured.items()}, None, setup.source, setup.scales)
        sub.scales = setup.scales
        p = Fitter(sub, {c: v[idx] for c, v in cov.items()}).fit(term, np.ones(len(idx), bool)).params
        draws.append([p[k] for k in term.form()[0]])
    d = np.array(draws)
    return {k: [float(np.percentile(d[:, j], 2.5)), float(np.percentile(d[:, j], 97.5))]
            for j, k in enumerate(term.form()[0])} if len(d) else {}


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
    plot = {"baseline": baseline, "measured": measured, "covariates": cov, "after": None, "structure": structure}
    attribute(result, plot, setup, cov, baseline, folds, k, seed=seed, n_perm=n_perm, n_boot=n_boot)
    return result, plot


def scan_covariates(cov: dict) -> dict:
    """The covariates a cause may be named on: every candidate except soil-parameter columns
    (a soil's own parameters are calibration, never the cause of their own misfit), and one of
    each set that orders the rows identically (|Spearman rho| >= 0.999, e.g. |slip| = slip when
    no wheel brakes), the first listed kept."""
    keep = {}
    ranks = {}
    for name, x in cov.items():
        if name.startswith("soil_"):
            continue
        ok = np.isfinite(x)
        r = pd.Series(x).rank().to_numpy()
        dup = False
        for other, ro in ranks.items():
            both = ok & np.isfinite(cov[other])
            if both.sum() >= MIN_ROWS and both.sum() >= 0.95 * max(ok.sum(), np.isfinite(cov[other]).sum()):
                rho = np.corrcoef(r[both], ro[both])[0, 1]
                if np.isfinite(rho) and abs(rho) >= 0.999:
                    dup = True
                    break
        if not dup:
            keep[name] = x
            ranks[name] = r
    return keep


#: covariates the model derives from the conditions (``derived_covariates``)
DERIVED = ("abs_slip", "saturation", "sinkage_ratio")
#: R^2 above which one covariate counts as a function of another (piecewise-linear fit)
NESTED_R2 = 0.97


def function_of(a, b) -> bool:
    """True if covariate ``a`` is (almost) a function of ``b`` in these rows: a piecewise-linear
    (hinge) fit of a on b leaves less than 1 - ``NESTED_R2`` of a's variance. Then every
    structure along a is structure along b too, and only b's own term can show more."""
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < MIN_ROWS or np.std(a[ok]) == 0:
        return False
    s = fit_hinge(b[ok], a[ok])
    pred = hinge_eval(b[ok], s["x_mean"], s["x_scale"], s["knots"], s["coefficients"])
    return bool(1.0 - np.sum((a[ok] - pred) ** 2) / np.sum((a[ok] - a[ok].mean()) ** 2) >= NESTED_R2)


def _gain(sse, ref):
    return float(1.0 - np.sum(sse) / np.sum(ref)) if np.sum(ref) > 0 else 0.0


def _pct(v):
    return f"{100 * v:.0f}%"


def attribute(result, plot, setup: Setup, cov, baseline, folds, k, seed=0, n_perm=199, n_boot=50):
    """Calibrate, then choose the covariate, then the mechanism (module ``attribution``); fills
    ``calibration``, ``covariate_scan``, ``candidates``, ``finding``, ``extension`` and ``gain``."""
    n = len(setup.df)
    units = setup.groups if setup.groups is not None else np.arange(n).astype(str)
    fitter = Fitter(setup, cov)
    n_draw = max(n_perm, 199)
    all_rows = np.ones(n, bool)

    # 1. calibration: the nuisance alone, held out, against the baseline
    base_sse = fitter.group_sse(baseline, units)
    cal_term = Term("calibration")
    cal_held = fitter.heldout(cal_term, folds, k)
    cal_sse = fitter.group_sse(cal_held, units)
    cal_gain = _gain(cal_sse, base_sse)
    cal_p = paired_p(base_sse - cal_sse, n_draw, seed)
    cal_sig = cal_gain >= MIN_GAIN and cal_p < ALPHA
    cal_perq = score(setup, baseline, cal_held)[1]
    cal_fit = fitter.calibration(all_rows, per_soil=False) if cal_sig else None
    per_soil = fitter.calibration(all_rows).multipliers().get("per_soil") if cal_sig and fitter.soil is not None \
        else None

    # 2. covariate: a flexible in-model term per covariate, against the calibrated baseline
    scan_cov = scan_covariates(cov)
    flex = {}
    for name in scan_cov:
        held = fitter.heldout(Term(f"flexible:{name}", flex_covariate=name), folds, k)
        sse = fitter.group_sse(held, units)
        flex[name] = {"held": held, "sse": sse, "gain": _gain(sse, cal_sse)}
    names = list(flex)
    pvals = paired_max_p(np.stack([cal_sse - flex[c]["sse"] for c in names], axis=1), n_draw, seed + 1) \
        if names else []
    for c, p in zip(names, pvals):
        flex[c]["p"] = float(p)
    result["covariate_scan"] = sorted(({"name": c, "heldout_gain": flex[c]["gain"], "p_value": flex[c]["p"]}
                                       for c in names), key=lambda d: -d["heldout_gain"])
    sig = [d["name"] for d in result["covariate_scan"] if d["p_value"] < ALPHA and d["heldout_gain"] >= MIN_GAIN]

    # every applicable mechanism form, scored the same way (the decision looks only at the winner's)
    candidates = []
    for mech in CATALOGUE.values():
        if mech.name in NOT_MECHANISMS or not any(q in setup.quantities for q in mech.quantities):
            continue
        for c in mech.covariates:
            if c not in cov or not np.nanstd(cov[c]) > 0:
                continue
            term = Term(mech.name, mech=mech, form_covariate=c)
            held = fitter.heldout(term, folds, k)
            sse = fitter.group_sse(held, units)
            candidates.append({"name": mech.name, "covariate": c, "heldout_gain": _gain(sse, cal_sse),
                               "p_value": paired_p(cal_sse - sse, n_draw, seed + 2),
                               "per_quantity": score(setup, baseline, held)[1], "_held": held, "_term": term})
    candidates.sort(key=lambda c: -c["heldout_gain"])
    result["candidates"] = [{k2: v for k2, v in c.items() if not k2.startswith("_")} for c in candidates]
    result["calibration"] = None
    if cal_sig:
        result["calibration"] = {"parameters": {k2: v for k2, v in cal_fit.multipliers().items() if k2 != "per_soil"},
                                 "gain": cal_gain, "p_value": cal_p, "per_soil": per_soil, "per_quantity": cal_perq}

    def cal_note():
        if not cal_sig:
            return ""
        p = result["calibration"]["parameters"]
        return (f" A calibration comes first: k x {p['k_multiplier']:.3g}, shear strength x "
                f"{p['shear_multiplier']:.3g} (held-out gain {_pct(cal_gain)} over the baseline, p = {cal_p:.3g}).")

    def finish(cause, covariate, quantities, summary, extension, gain, after, **extra):
        result["finding"] = {"cause": cause, "covariate": covariate, "quantities": quantities,
                             "significant": cause != "none", "summary": summary, **extra}
        result["extension"] = extension
        result["gain"] = gain
        plot["after"] = after

    if not sig:
        if cal_sig:
            finish("calibration", None, [q for q, g in cal_perq.items() if g["relative_gain"] > 0.01],
                   f"The only structure is a global misfit of the soil parameters: k x "
                   f"{result['calibration']['parameters']['k_multiplier']:.3g} and shear strength x "
                   f"{result['calibration']['parameters']['shear_multiplier']:.3g} cut the held-out normalised "
                   f"error by {_pct(cal_gain)} (paired sign-flip test over groups, p = {cal_p:.3g}); no covariate "
                   f"adds significant held-out structure beyond it, so no mechanism is named.", None, cal_perq,
                   cal_held)
        else:
            finish("none", None, [],
                   "Residuals show no structure beyond noise: neither a global recalibration nor a flexible "
                   "term on any covariate improves held-out predictions significantly; the baseline model "
                   "stands.", None, {}, None)
        return

    best = sig[0]
    second = sig[1] if len(sig) > 1 else None
    p12 = paired_p(flex[second]["sse"] - flex[best]["sse"], n_draw, seed + 3) if second else 0.0
    family = [best]
    either = False          # mechanisms on either covariate of the family may compete
    nested_note = ""
    if second and p12 >= ALPHA:
        family = [best, second]
        # only a covariate the model derives from the conditions (sinkage ratio, saturation, |slip|)
        # counts as the coarser reading of a condition it is a function of
        ab = best in DERIVED and function_of(cov[best], cov[second])
        ba = second in DERIVED and function_of(cov[second], cov[best])
        if ab and ba:
            either = True
            nested_note = f" {best} and {second} determine each other in these data."
        elif ab or ba:
            coarse, fine = (best, second) if ab else (second, best)
            family = [coarse]
            nested_note = (f" {coarse} is a function of {fine} in these data (R^2 >= {NESTED_R2:g}), and {fine} "
                           f"adds nothing significant beyond it (paired p = {p12:.3g}); to tell them apart, vary "
                           f"{coarse} at a fixed {fine}.")
    result["finding_test"] = {"best": best, "runner_up": second, "p_value": p12 if second else None,
                              "test": "paired sign-flip test over held-out groups, one-sided",
                              "chosen": family if len(family) == 1 else None}
    eligible = [c for c in candidates if c["covariate"] in family and
                (len(family) == 1 or either or all(f in CATALOGUE[c["name"]].covariates for f in family))]
    gain_flex = max(flex[f]["gain"] for f in family)
    best = family[0] if len(family) == 1 else best
    ok = [c for c in eligible if c["heldout_gain"] >= MIN_GAIN and c["p_value"] < ALPHA
          and c["heldout_gain"] >= MECHANISM_SHARE * gain_flex]
    if ok:
        c = ok[0]
        mech = CATALOGUE[c["name"]]
        final = Term(mech.name, mech=mech, form_covariate=c["covariate"], nuisance=cal_sig, per_soil=False)
        fit = fitter.fit(final, all_rows)
        ci = bootstrap(setup, cov, final, n_boot, seed) if n_boot else {}
        if cal_sig:
            result["calibration"]["parameters"] = {k2: v for k2, v in fit.multipliers().items() if k2 != "per_soil"}
        qs = [q for q, g in c["per_quantity"].items() if g["relative_gain"] > 0.01]
        other = f"; next: {second} ({_pct(flex[second]['gain'])}, paired p = {p12:.3g})" if second else ""
        used = f" (on {c['covariate']}, as the table has no dry density for saturation)" \
            if c["covariate"] != mech.covariate and mech.covariate not in cov else \
            f" (on {c['covariate']})" if c["covariate"] != mech.covariate else ""
        finish(mech.name, c["covariate"], qs,
               f"Residuals follow {c['covariate']}: a flexible stiffness/strength term on it gains "
               f"{_pct(flex[c['covariate']]['gain'] if c['covariate'] in flex else gain_flex)} held out over the "
               f"calibrated model{other}. The {mech.name} term{used} ({mech.doc}) gains "
               f"{_pct(c['heldout_gain'])} (p = {c['p_value']:.3g}) ({mech.reference}).{nested_note}{cal_note()}",
               {"name": mech.name, "covariate": c["covariate"], "parameters": fit.params, "parameter_ci": ci,
                "reference": mech.reference, "doc": mech.doc}, c["per_quantity"], c["_held"])
        return
    if len(family) == 2:
        a, b = family

        def would_be(x):
            q = [c for c in candidates if c["covariate"] == x and c["heldout_gain"] >= MIN_GAIN
                 and c["p_value"] < ALPHA and c["heldout_gain"] >= MECHANISM_SHARE * flex[x]["gain"]]
            return (f"on {x}, {q[0]['name']} would explain it ({_pct(q[0]['heldout_gain'])})" if q else
                    f"on {x}, no catalogued mechanism would")

        finish("ambiguous", None, [],
               f"Residuals follow {a} or {b}: flexible terms on either gain {_pct(flex[a]['gain'])} and "
               f"{_pct(flex[b]['gain'])} held out over the calibrated model, and a paired sign-flip test over "
               f"groups cannot tell them apart (p = {p12:.3g}); no cause is named ({would_be(a)}; {would_be(b)}). "
               f"To separate them, vary {a} at a fixed {b}, and {b} at a fixed {a}.{cal_note()}", None,
               cal_perq if cal_sig else {}, cal_held if cal_sig else None, covariates=[a, b])
        return

    # 3. unexplained: no catalogued mechanism on the winning covariate recovers a fair share
    emp_held, emp_score, emp_perq, specs = empirical_term(setup, fitter, cov, best, folds, k, cal_sig)
    result["candidates"].append({"name": "empirical", "covariate": best, "heldout_gain": emp_score,
                                 "per_quantity": emp_perq})
    mechs = [c for c in candidates if c["covariate"] == best]
    why = (f"best catalogued term on it: {mechs[0]['name']}, {_pct(mechs[0]['heldout_gain'])}" if mechs else
           f"no catalogued mechanism is driven by {best}")
    emp_qs = list(emp_perq)
    if emp_score < MIN_GAIN:
        finish("unexplained", best, emp_qs,
               f"Residuals follow {best}: a flexible stiffness/strength term on it gains "
               f"{_pct(flex[best]['gain'])} held out over the calibrated model ({why}), but an empirical "
               f"correction of the outputs does not generalise ({_pct(emp_score)}); no extension is fitted."
               f"{cal_note()}", None, emp_perq, None)
        return
    finish("unexplained", best, emp_qs,
           f"Residuals follow {best}: a flexible stiffness/strength term on it gains {_pct(flex[best]['gain'])} "
           f"held out over the calibrated model, which no catalogued mechanism explains ({why}); an empirical "
           f"correction of the outputs ({_pct(emp_score)} held out) is fitted, labelled as such.{cal_note()}",
           {"name": "empirical", "covariate": best, "parameters": {"corrections": specs}, "parameter_ci": {},
            "doc": "piecewise-linear correction of the residuals (empirical)"}, emp_perq, emp_held)


def empirical_term(setup: Setup, fitter: Fitter, cov, covariate, folds, k, with_calibration):
    """Held-out and final empirical (output-space hinge) correction of every continuous measured
    quantity against ``covariate``, on top of the calibration when there is one."""
    n = len(setup.df)
    qs = [q for q in setup.quantities if q != "go"]
    held = {q: np.full(n, np.nan) for q in setup.quantities}

    def base_for(rows):
        if not with_calibration:
            return setup.predict(np.ones(n, bool), [])[0]
        return fitter.predict_fit(fitter.calibration(rows, per_soil=False), np.ones(n, bool))

    for f in range(k):
        tr, te = folds != f, folds == f
        if te.sum() == 0 or tr.sum() < 4:
            continue
        base = base_for(tr)
        fit, pred = empirical_model(setup, covariate, cov, base, qs)
        out = pred(fit(tr), te)
        for q in setup.quantities:
            held[q][te] = out[q]
    baseline = setup.predict(np.ones(n, bool), [])[0]
    s, perq = score(setup, baseline, held)
    ref, _ = score(setup, baseline, base_for(np.ones(n, bool))) if with_calibration else (0.0, None)
    gain = (1 - (1 - s) / (1 - ref)) if ref < 1 else 0.0       # over the calibrated model
    base = base_for(np.ones(n, bool))
    fit, _ = empirical_model(setup, covariate, cov, base, qs)
    return held, float(gain), perq, fit(np.ones(n, bool))


def extension_specs(result) -> list:
    """The model-config extension list for a validate result (empty for 'none')."""
    out = []
    cal = result.get("calibration")
    if cal:
        out.append({"name": "calibration", "parameters": dict(cal["parameters"])})
    ext = result.get("extension")
    if not ext:
        return out
    if ext["name"] == "empirical":
        return out + list(ext["parameters"]["corrections"])
    return out + [{"name": ext["name"], "parameters": ext["parameters"]}]
