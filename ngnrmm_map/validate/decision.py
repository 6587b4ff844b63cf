"""The ``attribute`` decision procedure: calibration, then covariate, then mechanism (or an
empirical correction), with the bootstrap intervals of the chosen term (see ``core``)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..physics.extensions import CATALOGUE, NOT_MECHANISMS, hinge_design, hinge_eval
from .attribution import Fitter, Term, paired_max_p, paired_p
from .diagnose import _knots, fit_hinge
from .noise import misfit, misfit_text
from .scoring import ALPHA, MECHANISM_SHARE, MIN_GAIN, MIN_ROWS, Setup, empirical_model, metrics, score
from .within import MIN_WITHIN_SHARE, WithinTest, within_share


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


def scan_covariates(cov: dict) -> dict:
    """The covariates a cause may be named on: every candidate except soil-parameter columns
    (a soil's own parameters are calibration, never the cause of their own misfit), and one of
    each set that orders the rows identically (|Spearman rho| >= 0.999, e.g. |slip| = slip when
    no wheel brakes), the first listed kept."""
    keep = {}
    ranks: dict[str, np.ndarray] = {}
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


#: knots of the flexible term's basis in the within-group test (a straight line and one bend: the
#: test looks for structure inside groups of a few rows, where more shape only costs power)
WITHIN_KNOTS = 1


def split_by_soil(Z, soil):
    """Directions ``Z`` (quantities x rows x k) split by soil (one copy per soil, zero on the
    others' rows), so that a term may act with a strength of its own in each soil; unchanged
    when the calibration is global (``soil`` None)."""
    if soil is None:
        return Z
    return np.concatenate([Z * (soil == s).astype(float)[None, :, None] for s in sorted(set(soil))], axis=-1)


def flexible_directions(fields, x):
    """Directions of a covariate's flexible term: the stiffness and strength responses
    (quantities x rows x 2) times a piecewise-linear basis of x without its constant (the
    calibration's), zero where x is missing."""
    ok = np.isfinite(x)
    m, s = float(np.mean(x[ok])), float(np.std(x[ok])) or 1.0
    h = hinge_design(np.where(ok, x, m), m, s, _knots((x[ok] - m) / s, most=WITHIN_KNOTS))[:, 1:]
    h[~ok] = 0.0
    return np.concatenate([fields[..., :1] * h[None], fields[..., 1:] * h[None]], axis=-1)


#: smallest chance-corrected within-group gain that counts (a structure explaining less of the
#: within-group residual variance is not worth naming a cause for, however significant)
MIN_WITHIN_GAIN = 0.05
#: |Spearman rho| from which two significant covariates are rival readings of one structure
RIVAL_RHO = 0.3


def rank_correlation(a, b) -> float:
    """|Spearman rho| of two covariates over the rows where both are finite (0 if either is constant)."""
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3:
        return 0.0
    ra, rb = pd.Series(a[ok]).rank().to_numpy(), pd.Series(b[ok]).rank().to_numpy()
    if np.std(ra) == 0 or np.std(rb) == 0:
        return 0.0
    return float(abs(np.corrcoef(ra, rb)[0, 1]))


def holm_two(pg: dict, pw: dict):
    """Holm-adjusted p-values of two families of tests (each already family-wise within itself):
    the family with the smaller least p is tested at ALPHA / 2 (its p doubled), and the other at
    ALPHA once the first has rejected (its p, but never below the first's adjusted least p)
    (Holm 1979, Scand. J. Stat. 6: 65-70). Without a second family the first stands as it is."""
    if not pw:
        return dict(pg), {}
    if not pg:
        return {}, dict(pw)
    first, second = (pg, pw) if min(pg.values()) <= min(pw.values()) else (pw, pg)
    m1 = min(1.0, 2 * min(first.values()))
    a1 = {c: min(1.0, 2 * p) for c, p in first.items()}
    a2 = {c: min(1.0, max(m1, p)) for c, p in second.items()}
    return (a1, a2) if first is pg else (a2, a1)


def leading(scan):
    """The scanned covariate with the most evidence: among those with a held-out or within-group
    gain of at least MIN_GAIN, the smallest combined p (then the largest gain); without any, the
    largest gain (None for an empty scan)."""
    if not scan:
        return None
    gain = {c["name"]: max(c["heldout_gain"], c.get("within_gain") or -1.0) for c in scan}
    real = [c for c in scan if gain[c["name"]] >= MIN_GAIN] or [max(scan, key=lambda c: gain[c["name"]])]
    return min(real, key=lambda c: (c["p_value"], -gain[c["name"]]))


def _route_note(f) -> str:
    """The within-group evidence of a covariate established by it (empty otherwise)."""
    if not f or f.get("by") != ["within"]:
        return ""
    return f" within groups ({_evidence(f)})"


def _mech_within(c) -> str:
    if c.get("p_within") is None:
        return ""
    return (f"; within groups it explains {_pct(c['within_gain'])} of the residual variance beyond chance "
            f"(within-group permutation p = {c['p_within']:.2g})")


def _evidence(f) -> str:
    """The two tests of a scanned covariate, in words."""
    w = (f"within-group permutation p = {f['p_within']:.2g}, chance-corrected within-group gain "
         f"{_pct(f['within_gain'])}" if f.get("p_within") is not None else "constant within groups")
    return f"group sign-flip p = {f['p_groups']:.2g}; {w}"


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
    # within-group evidence for the covariates that vary inside the groups (module ``within``);
    # with both families tested, Holm's step-down over the two (``holm_two``) keeps the
    # family-wise error of the scan at ALPHA
    within, wtest = {}, None
    inside = [c for c in names if setup.groups is not None and within_share(scan_cov[c], setup.groups) >= MIN_WITHIN_SHARE]
    if inside:
        cal_all = fitter.calibration(all_rows)
        resid, fields, state = fitter.directions(cal_all, all_rows)
        soils = cal_all.basis.soils if cal_all.basis is not None else []
        nuisance = fields if not soils else np.concatenate(
            [fields * (fitter.soil == sl).astype(float)[None, :, None] for sl in soils], axis=-1)
        wtest = WithinTest(resid, nuisance, setup.groups, n_perm=n_draw, seed=seed + 4)
        within = wtest.family({c: flexible_directions(fields, scan_cov[c]) for c in inside})
    adj_g, adj_w = holm_two({c: float(p) for c, p in zip(names, pvals)},
                            {c: w["p_value"] for c, w in within.items()})
    for c, p in zip(names, pvals):
        flex[c]["p_groups"] = float(p)
        w: dict = within.get(c) or {}
        flex[c]["p_within"] = w.get("p_value")
        flex[c]["within_gain"] = w.get("within_gain")
        flex[c]["p"] = float(min(adj_g[c], adj_w.get(c, 1.0)))
        by_groups = adj_g[c] < ALPHA and flex[c]["gain"] >= MIN_GAIN
        by_within = bool(w) and adj_w[c] < ALPHA and w["within_gain"] >= MIN_WITHIN_GAIN
        # the tests that establish the covariate (empty: not significant)
        flex[c]["by"] = [t for t, ok in (("groups", by_groups), ("within", by_within)) if ok]
    result["covariate_scan"] = sorted(({"name": c, "heldout_gain": flex[c]["gain"], "p_value": flex[c]["p"],
                                        "p_groups": flex[c]["p_groups"], "p_within": flex[c]["p_within"],
                                        "within_gain": flex[c]["within_gain"]}
                                       for c in names), key=lambda d: -d["heldout_gain"])
    result["scan_tests"] = ("group sign-flip and within-group permutation, Holm over the two families"
                            if within else "group sign-flip")
    # the significant covariates, largest gain first: the held-out gain, or for one established
    # within groups its within-group gain where that is larger (a sweep inside groups of unlike
    # soils can explain more within them than it transfers to a held-out group)
    sig = sorted((d["name"] for d in result["covariate_scan"] if flex[d["name"]]["by"]),
                 key=lambda c: -max(flex[c]["gain"], flex[c]["within_gain"] or -1.0))

    # every applicable mechanism form, scored the same way (the decision looks only at the winner's)
    def varies(c):
        return c in cov and np.nanstd(cov[c]) > 0

    candidates = []
    for mech in CATALOGUE.values():
        if mech.name in NOT_MECHANISMS or not any(q in setup.quantities for q in mech.quantities):
            continue
        for c in mech.covariates:
            # a stand-in covariate only where the term's own is missing: with a dry density the
            # moisture content is no reading of saturation but a soil's, and a structure confined
            # to one soil class (whose moisture range is not the others') would pass for weakening
            if not varies(c) or (c in mech.fallback and varies(mech.covariate)):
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
        assert cal_fit is not None
        result["calibration"] = {"parameters": {k2: v for k2, v in cal_fit.multipliers().items() if k2 != "per_soil"},
                                 "gain": cal_gain, "p_value": cal_p, "per_soil": per_soil, "per_quantity": cal_perq}

    def cal_note():
        if not cal_sig:
            return ""
        p = result["calibration"]["parameters"]
        return (f" A calibration comes first: k x {p['k_multiplier']:.3g}, shear strength x "
                f"{p['shear_multiplier']:.3g} (held-out gain {_pct(cal_gain)} over the baseline, p = {cal_p:.3g}).")

    def lead_text():
        lead = leading(result["covariate_scan"])
        return (f"The leading covariate is {lead['name']}: held-out gain {_pct(lead['heldout_gain'])}, "
                f"family-wise p = {lead['p_value']:.2g} ({_evidence(flex[lead['name']])})."
                if lead else "No covariate could be scanned.")

    def misfit_note():
        # the calibrated model's held-out residuals against the noise
        r2 = {q: metrics(setup.measured[q], cal_held[q], q).get("r2") for q in setup.noise}
        after = misfit(setup.measured, cal_held, setup.noise, r2, ALPHA, fitter.soil)
        result["calibration"]["misfit_after"] = after
        if not any(v["exceeds"] for v in after.values()):
            return ""
        return (f" The calibrated model's held-out residuals still exceed the measurement noise "
                f"({misfit_text(after)}): the calibration is what generalises, not all there is. {lead_text()} "
                f"More rows along it would tell (validate --design).")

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
                   f"adds significant held-out structure beyond it, so no mechanism is named.{misfit_note()}", None,
                   cal_perq, cal_held)
        elif any(v["exceeds"] for v in setup.misfit.values()):
            lead = leading(result["covariate_scan"])
            finish("unexplained", lead["name"] if lead else None, [q for q, v in setup.misfit.items() if v["exceeds"]],
                   f"The baseline's residuals exceed the measurement noise ({misfit_text(setup.misfit)}), but "
                   f"no term tested here explains them significantly: neither a global recalibration "
                   f"(held-out gain {_pct(cal_gain)}, p = {cal_p:.2g}) nor a flexible term on any covariate. "
                   f"{lead_text()} The model does not stand on these data; more rows along the leading "
                   f"covariate would tell (validate --design).", None, {}, None, misfit=True)
        else:
            assumed = [q for q, v in setup.misfit.items() if v["source"] == "assumed"]
            note = (f" The noise of {', '.join(assumed)} is assumed, not measured: declare it (a "
                    f"<quantity>_sd column or --noise) or measure replicates." if assumed else "")
            finish("none", None, [],
                   "Residuals are consistent with the measurement noise (chi-square of the baseline within "
                   "its degrees of freedom) and show no structure: neither a global recalibration nor a "
                   "flexible term on any covariate improves held-out predictions significantly; the baseline "
                   f"model stands on these data.{note}", None, {}, None)
        return

    best = sig[0]
    second = sig[1] if len(sig) > 1 else None
    p12 = paired_p(flex[second]["sse"] - flex[best]["sse"], n_draw, seed + 3) if second else 0.0
    family = [best]
    either = False          # mechanisms on either covariate of the family may compete
    nested_note = ""
    # two covariates that vary independently of each other are two effects, not rival readings of
    # one: the best is named now, the other is left to the next step (``--steps``)
    rivals = bool(second) and rank_correlation(cov[best], cov[second]) >= RIVAL_RHO
    if rivals and p12 >= ALPHA:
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
    # within-group evidence of each eligible mechanism on a covariate that varies inside groups
    w_elig = [c for c in eligible if "within" in flex.get(c["covariate"], {}).get("by", [])] if wtest else []
    if w_elig and wtest is not None:
        keys = [f"mechanism:{c['name']}:{c['covariate']}" for c in w_elig]
        wm = wtest.family({key: split_by_soil(fitter.mechanism_directions(c["_term"], all_rows, state), fitter.soil)
                           for key, c in zip(keys, w_elig)})
        for key, c in zip(keys, w_elig):
            c["p_within"], c["within_gain"] = wm[key]["p_value"], wm[key]["within_gain"]
    # a mechanism is judged by the tests that established its covariate (gatekeeping: the scan has
    # already held the family-wise error), each at ALPHA / (their number), and by its share of the
    # flexible term's gain by that test; the least gain that counts (MIN_GAIN, MIN_WITHIN_GAIN) is
    # the covariate's to pass, and it has: a mechanism explains that structure, or not
    w_ids = {id(c) for c in w_elig}
    for c in candidates:
        by = flex.get(c["covariate"], {}).get("by") or ["groups"]
        level = ALPHA / len(by)
        c["route"] = None
        if "groups" in by and (c["p_value"] < level and c["heldout_gain"] >= MECHANISM_SHARE * gain_flex):
            c["route"] = "groups"
        elif "within" in by and id(c) in w_ids and (
                c["p_within"] < level and c["within_gain"] >= MECHANISM_SHARE * flex[c["covariate"]]["within_gain"]):
            c["route"] = "within"
    result["candidates"] = [{k2: v for k2, v in c.items() if not k2.startswith("_")} for c in candidates]
    ok = [c for c in eligible if c["route"]]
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
               f"Residuals follow {c['covariate']}{_route_note(flex.get(c['covariate']))}: a flexible "
               f"stiffness/strength term on it gains "
               f"{_pct(flex[c['covariate']]['gain'] if c['covariate'] in flex else gain_flex)} held out over the "
               f"calibrated model{other}. The {mech.name} term{used} ({mech.doc}) gains "
               f"{_pct(c['heldout_gain'])} on held-out groups (p = {c['p_value']:.3g}){_mech_within(c)} "
               f"({mech.reference}).{nested_note}{cal_note()}",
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
               f"Residuals follow {best} ({_evidence(flex[best])}): a flexible stiffness/strength term on it "
               f"gains {_pct(flex[best]['gain'])} held out over the calibrated model ({why}), but an empirical "
               f"correction of the outputs does not generalise ({_pct(emp_score)}); no extension is fitted."
               f"{cal_note()}", None, emp_perq, None)
        return
    finish("unexplained", best, emp_qs,
           f"Residuals follow {best} ({_evidence(flex[best])}): a flexible stiffness/strength term on it gains "
           f"{_pct(flex[best]['gain'])} held out over the calibrated model, which no catalogued mechanism explains ({why}); an empirical "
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
