"""The experiment to run next (``validate --design``): a conditions table the lab can run, sized
by simulating the rival hypotheses through the model.

When a finding is ``unexplained`` (a covariate but no mechanism), ``ambiguous`` (two covariates
that cannot be told apart), or ``none``/``calibration`` with a leading covariate that is not
significant, the data are too few or too confounded to decide. The design:

* **Conditions.** One base per measured group (its first row: soil, wheel, load and every other
  condition as measured; without a group column, one per soil), at most ``MAX_BASES``. Each base
  sweeps the target covariate's raw column (``slip`` for |slip|, ``moisture_pct`` for
  saturation, ``load_N`` for the sinkage ratio) over ``LEVELS`` evenly spaced values of its
  measured range (``--design-ranges COLUMN=LO:HI`` widens it), ``repeat`` times each. For two
  rivals a and b, each base is swept twice, a at the base's b and b at the base's a, in groups of
  their own, so that each covariate varies where the other is fixed.
* **Hypotheses.** H1: the leading fitted alternative, the calibration plus the flexible term on
  the target covariate fitted on all measured rows. H0: the calibrated model (for rivals, each is
  the other's null: a table simulated under the rival must not make the covariate significant).
  Both are evaluated on the design through the model; the residuals are taken against the
  calibrated model, as validate's own test takes them.
* **Noise.** Per quantity, the alternative's in-sample residual scatter on the measured rows,
  on the scale the diagnosis uses (relative for sinkage, resistance, torque and speed, per unit
  load for drawbar pull), inflated by sqrt(n / (n - parameters)): whatever H1 leaves
  unexplained counts as noise, so the power is not overstated.
* **Test.** The within-group score test of the target's flexible term (``within``) on each
  simulated table, at ALPHA / 2, the least level Holm's step-down gives it in validate.
* **Size.** Repeats 1, 2, 3, ... until the power under H1 reaches ``TARGET_POWER`` with a
  false-positive rate under H0 at most ``MAX_FPR`` (``N_SIM`` tables each); ``--rows N`` fixes the
  size instead, to the whole number of repeats nearest N (every group keeps its full sweep). The search stops at the time budget (``budget_s``: 5x the validate run).
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from ..errors import InputError
from .attribution import Term, predict_fields
from .decision import flexible_directions, leading
from .noise import condition_columns
from .scoring import ALPHA, ID_COLUMNS, MEASURED, Setup, derived_covariates, diagnostic_residual, diagnostic_scale
from .within import MIN_WITHIN_SHARE, WithinTest, within_share

#: the table column that sets a derived covariate
RAW_OF = {"abs_slip": "slip", "saturation": "moisture_pct", "sinkage_ratio": "load_N"}
LEVELS = 5
MAX_BASES = 12
TARGET_POWER = 0.8
MAX_FPR = 0.05
N_SIM = 100
N_PERM_SIM = 99
REPEATS = (1, 2, 3, 4, 6, 8, 12, 16, 24, 32)
FD_STEP = 1e-3


def design_target(result: dict):
    """(kind, covariates) the next experiment should decide, or None (a named mechanism, or
    nothing with a positive gain to follow)."""
    f = result["finding"]
    if f["cause"] == "ambiguous" and f.get("covariates"):
        return "rivals", list(f["covariates"])
    if f["cause"] == "unexplained" and f.get("covariate"):
        return "sweep", [f["covariate"]]
    if f["cause"] in ("none", "calibration", "unexplained"):
        best = leading([c for c in result.get("covariate_scan", [])
                        if c["heldout_gain"] > 0 or (c.get("within_gain") or 0) > 0])
        if best:
            return "sweep", [best["name"]]
    return None


def parse_ranges(text: str | None) -> dict:
    """``"slip=0:0.8,load_N=100:400"`` -> {column: (lo, hi)}; InputError naming the item."""
    out = {}
    for item in (text or "").split(","):
        item = item.strip()
        if not item:
            continue
        col, eq, rng = item.partition("=")
        lo, colon, hi = rng.partition(":")
        try:
            a, b = float(lo), float(hi)
        except ValueError:
            a = b = float("nan")
        if not eq or not colon or not (np.isfinite(a) and np.isfinite(b) and a < b):
            raise InputError(f"'{item}' is not COLUMN=LO:HI with numbers LO < HI", layer="--design-ranges")
        out[col.strip()] = (a, b)
    return out


def _bases(df, gcol, measured):
    """One row per measured group (or per soil), at most ``MAX_BASES``; with its group label."""
    if gcol:
        first = df.groupby(df[gcol].astype(str).str.strip(), sort=True).head(1)
        labels = first[gcol].astype(str).str.strip().tolist()
    else:
        soil_cols = [c for c in ("uscs", "soil_n", "soil_kc_kN_m_n1", "soil_kphi_kN_m_n2", "soil_c_kPa",
                                 "soil_phi_deg", "soil_K_m") if c in df.columns]
        first = df.drop_duplicates(soil_cols).head(MAX_BASES) if soil_cols else df.head(1)
        labels = [f"d{i + 1}" for i in range(len(first))]
    return first.head(MAX_BASES).reset_index(drop=True), labels[:MAX_BASES]


def _levels(values, lo, hi):
    v = np.linspace(lo, hi, LEVELS)
    finite = values[np.isfinite(values)]
    if finite.size and np.all(finite == np.round(finite)):       # a count (pass number): whole values
        v = np.unique(np.round(v))
    return v


def build_design(df, gcol, raws, repeats, ranges, measured):
    """The conditions table: every base swept along each raw column in ``raws`` (for two, each at
    the base's value of the other), ``repeats`` times per level."""
    bases, labels = _bases(df, gcol, measured)
    conds = condition_columns(df, measured, ID_COLUMNS)
    gname = gcol or "test_id"
    rows = []
    for raw in raws:
        vals = pd.to_numeric(df[raw], errors="coerce").to_numpy(float)
        lo, hi = ranges.get(raw, (float(np.nanmin(vals)), float(np.nanmax(vals))))
        for b, lab in zip(bases.itertuples(index=False), labels):
            base = dict(zip(bases.columns, b))
            for level in _levels(vals, lo, hi):
                for r in range(repeats):
                    row = {c: base[c] for c in conds}
                    row[raw] = float(level)
                    row[gname] = f"{lab}:{raw}" if len(raws) > 1 else lab
                    row["repeat"] = r + 1
                    rows.append(row)
    out = pd.DataFrame(rows)
    return out[[gname] + [c for c in out.columns if c != gname]]


class Hypothesis:
    """A fitted term (calibration, or calibration plus a flexible term) that can predict new rows."""

    def __init__(self, fitter, term: Term, label: str):
        n = len(fitter.setup.df)
        self.fit = fitter.fit(term, np.ones(n, bool))
        self.label = label
        meas = fitter.predict_fit(self.fit, np.ones(n, bool))
        npar = 2 * (self.fit.basis.size if self.fit.basis is not None else 0)
        self.sd = {}
        for q in fitter.qs:
            r = diagnostic_residual(q, fitter.setup.measured[q], meas)
            k = int(np.isfinite(r).sum())
            self.sd[q] = float(np.sqrt(np.nanmean(r * r) * k / max(k - npar, 1))) if k else float("nan")

    def predict(self, setup, cov, log_shift=(0.0, 0.0)):
        n = len(setup.df)
        x = cov[self.fit.term.flex_covariate] if self.fit.term.flex_covariate else np.zeros(n)
        B = self.fit.basis.matrix(None, x)
        return predict_fields(setup, np.ones(n, bool), self.fit.extension(),
                              B @ self.fit.gamma_k + log_shift[0], B @ self.fit.gamma_s + log_shift[1])


def evaluate_design(design, setup0, quantities, h1: Hypothesis, h0: Hypothesis, target, alpha, seed=0,
                    reference: Hypothesis | None = None):
    """Power under ``h1`` and false-positive rate under ``h0`` of the within-group test of
    ``target``'s flexible term on ``design`` (``N_SIM`` simulated tables each), the residuals
    taken against ``reference`` (the calibrated model validate's test uses; default ``h0``)."""
    reference = reference or h0
    gname = design.columns[0]
    measured = {q: np.zeros(len(design)) for q in quantities}
    setup = Setup(design, setup0.db, setup0.vehicles_dir, setup0.options, quantities, measured,
                  design[gname].astype(str).to_numpy(), setup0.source)
    base, prep = setup.predict(np.ones(len(design), bool), [])
    cov = derived_covariates(design, base, prep)
    if target not in cov:
        return None
    p0 = reference.predict(setup, cov)
    sd = {q: max(h1.sd[q], h0.sd[q]) for q in quantities}
    scale = {q: diagnostic_scale(q, p0) * sd[q] for q in quantities}
    pk = reference.predict(setup, cov, (FD_STEP, 0.0))
    ps = reference.predict(setup, cov, (0.0, FD_STEP))
    fields = np.stack([np.stack([(pk[q] - p0[q]) / FD_STEP / scale[q] for q in quantities]),
                       np.stack([(ps[q] - p0[q]) / FD_STEP / scale[q] for q in quantities])], axis=-1)
    groups = setup.groups
    terms = {c: flexible_directions(fields, x) for c, x in cov.items()
             if within_share(x, groups) >= MIN_WITHIN_SHARE}
    if target not in terms:
        return None
    truth = {"h1": h1.predict(setup, cov), "h0": h0.predict(setup, cov) if h0 is not reference else p0}
    rng = np.random.default_rng(seed)
    where = np.stack([np.where(np.isfinite(p0[q]) & np.isfinite(scale[q]), 0.0, np.nan) for q in quantities])
    test = WithinTest(where, fields, groups, n_perm=N_PERM_SIM, seed=seed)
    hits = {}
    for name, pred in truth.items():
        k = 0
        for _ in range(N_SIM):
            r = np.stack([(pred[q] + scale[q] * rng.standard_normal(len(design)) - p0[q]) / scale[q]
                          for q in quantities])
            p = test.with_residual(r).family(terms)[target]["p_value"]
            k += p < alpha
        hits[name] = k / N_SIM
    return {"power": hits["h1"], "false_positive_rate": hits["h0"], "noise_sd": sd}


def propose(df, setup, fitter, cov, result, rows=None, ranges=None, seed=0, budget_s=60.0):
    """(design table, report dict) for the finding in ``result``; (None, report) when there is
    nothing to decide or no design reaches the target within the budget (the report says why)."""
    t0 = time.monotonic()
    tgt = design_target(result)
    if tgt is None:
        return None, {"proposed": False, "reason": f"the finding ({result['finding']['cause']}) needs no "
                                                   "experiment to decide it"}
    kind, covs = tgt
    raws = [RAW_OF.get(c, c) for c in covs]
    missing = [r for r in raws if r not in df.columns]
    if missing:
        return None, {"proposed": False, "reason": f"{', '.join(missing)} is not a column of the table, so "
                                                   f"it cannot be set in a new test"}
    ranges = ranges or {}
    unknown = sorted(set(ranges) - set(df.columns))
    if unknown:
        raise InputError(f"--design-ranges names {', '.join(unknown)}, not a column of the measurements",
                         layer="--design-ranges")
    quantities = [q for q in fitter.qs]
    gcol = result.get("grouped_by")
    alpha = ALPHA / 2
    cal = Hypothesis(fitter, Term("calibration", per_soil=False), "calibrated model")
    hyps = {c: Hypothesis(fitter, Term(f"flexible:{c}", flex_covariate=c, per_soil=False), f"flexible term on {c}")
            for c in covs}
    # for rivals each is the other's null; for a sweep the calibrated model is
    pairs = [(c, hyps[c], hyps[covs[1 - i]] if kind == "rivals" else cal) for i, c in enumerate(covs)]
    ladder = []
    choice = None
    # --rows: the whole number of repeats nearest to it (every group keeps its full sweep)
    sizes = [max(1, int(round(rows / max(1, len(build_design(df, gcol, raws, 1, ranges, MEASURED))))))] \
        if rows else REPEATS
    for reps in sizes:
        design = build_design(df, gcol, raws, reps, ranges, MEASURED)
        evals = {}
        for c, h1, h0 in pairs:
            e = evaluate_design(design, setup, quantities, h1, h0, c, alpha, seed=seed + len(ladder), reference=cal)
            if e is None:
                return None, {"proposed": False, "reason": f"{c} does not vary within the design's groups"}
            evals[c] = e
        power = min(e["power"] for e in evals.values())
        fpr = max(e["false_positive_rate"] for e in evals.values())
        ladder.append({"rows": int(len(design)), "repeats": reps, "power": power, "false_positive_rate": fpr})
        choice = (design, evals, power, fpr)
        if rows or (power >= TARGET_POWER and fpr <= MAX_FPR) or time.monotonic() - t0 > budget_s:
            break
    design, evals, power, fpr = choice
    met = power >= TARGET_POWER and fpr <= MAX_FPR
    report = {"proposed": True, "kind": kind, "covariates": covs, "columns": raws, "rows": int(len(design)),
              "groups": int(design[design.columns[0]].nunique()), "levels": LEVELS, "alpha": alpha,
              "power": power, "false_positive_rate": fpr, "target_power": TARGET_POWER, "max_fpr": MAX_FPR,
              "met": bool(met), "simulations": N_SIM, "ladder": ladder,
              "noise_sd": {c: e["noise_sd"] for c, e in evals.items()},
              "ranges": {r: list(ranges.get(r, (float(np.nanmin(pd.to_numeric(df[r], errors="coerce"))),
                                                float(np.nanmax(pd.to_numeric(df[r], errors="coerce"))))))
                         for r in raws},
              "hypotheses": {c: {"alternative": h1.label, "null": h0.label} for c, h1, h0 in pairs},
              "seconds": time.monotonic() - t0}
    report["summary"] = design_summary(report)
    return design, report


def design_summary(d: dict) -> str:
    """The design in one paragraph (report and terminal)."""
    if not d.get("proposed"):
        return f"No experiment proposed: {d['reason']}."
    what = (" and ".join(f"{c} (column {r}, {d['ranges'][r][0]:.4g} to {d['ranges'][r][1]:.4g})"
                         for c, r in zip(d["covariates"], d["columns"])))
    how = ("each swept at a fixed value of the other" if d["kind"] == "rivals" else "swept within each group")
    verdict = ("meets the target" if d["met"] else
               f"does NOT meet the target (power >= {d['target_power']:g}, false positives <= {d['max_fpr']:g}) "
               "within the sizes tried")
    hyp = "; ".join(f"for {c}: {h['alternative']} against the {h['null']}" for c, h in d["hypotheses"].items())
    return (f"Next experiment: {d['rows']} rows in {d['groups']} groups, {what} {how}, {d['levels']} levels. "
            f"Simulated through the model ({d['simulations']} tables per hypothesis; {hyp}), the within-group "
            f"test at p < {d['alpha']:g} has power {d['power']:.2f} and a false-positive rate "
            f"{d['false_positive_rate']:.2f}: it {verdict}.")
