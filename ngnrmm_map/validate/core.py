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
import time
from typing import Any

import numpy as np
import pandas as pd

from ..config import ModelOptions
from ..errors import InputError
from ..ranges import MEASURED_BY_COLUMN
from ..table_io import _at, _plural, _require, check_table, numeric_column
from .diagnose import covariate_structure, make_folds
from .noise import misfit, noise_model
from .attribution import soil_ids
from .decision import attribute
from .scoring import ALPHA, MEASURED, MIN_ROWS, MIN_TRAIN_ROWS, Setup, derived_covariates, diagnostic_residual, metrics

# the names this module defined before the split into scoring and decision
from .decision import DERIVED, NESTED_R2, bootstrap, empirical_term, function_of, scan_covariates  # noqa: F401
from .scoring import (ID_COLUMNS, MECHANISM_SHARE, MIN_GAIN, RELATIVE, empirical_model,  # noqa: F401
                      score)

log = logging.getLogger(__name__)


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


#: the most rows the decision (fits, bootstraps, permutation tests) is made on: a larger table is
#: read and checked whole, and decided on a sample of whole groups (:func:`decision_sample`); 10 000
#: rows take about 90 s on one core (the fits evaluate the model about 9 000 times on every row)
MAX_DECISION_ROWS = 10_000
SAMPLE_RULE = (f"whole groups (or rows, without a group column) drawn at random (the seed) until {MAX_DECISION_ROWS} "
               "rows: the fits and tests are made on them")


def decision_sample(groups, n: int, seed: int, cap: int = MAX_DECISION_ROWS) -> np.ndarray:
    """Mask of the rows the decision is made on: whole groups in a random order (``seed``) while
    the total stays within ``cap`` (at least one group), or ``cap`` random rows without groups."""
    rng = np.random.default_rng([seed, 33])
    keep = np.zeros(n, bool)
    if groups is None:
        keep[rng.choice(n, cap, replace=False)] = True
        return keep
    names, inverse, counts = np.unique(groups, return_inverse=True, return_counts=True)
    total = 0
    chosen: list[int] = []
    for g in rng.permutation(len(names)):
        if total + counts[g] > cap and chosen:
            continue
        chosen.append(g)
        total += counts[g]
    keep[np.isin(inverse, chosen)] = True
    return keep


#: resamples of each significance test by default (``validate --permutations``): the covariate scan's
#: family-wise min-P p over about ten covariates moves in steps of about ten resamples' share, so
#: with 199 a covariate whose observed statistic is second in its own null lands at p 0.055, above
#: the level; with 999 at about 0.01 (docs/validation-method.md, "Resamples")
N_PERM = 999


def validate_frame(df: pd.DataFrame, db=None, vehicles_dir="configs/vehicles", options: ModelOptions = ModelOptions(),
                   n_folds=5, seed=0, n_perm=N_PERM, n_boot=50, source="table", noise: dict | None = None,
                   design: dict | None = None):
    """Run the whole validation on a measurement table; returns (result dict, plot data).

    ``noise``: {quantity: sd} declared for every row (``--noise``); a ``<quantity>_sd`` column
    declares it per row; otherwise replicates or an assumption (module ``noise``).
    ``design``: {"rows": N or None, "ranges": {column: (lo, hi)}}: also propose the next
    experiment (module ``design``), in ``result["design"]`` and ``plot["design_table"]``, within
    4x the time the validation took.

    Raises InputError when a measured column holds text or non-finite values (``go``: other than
    0 and 1), or when the table is too small for the grouped K-fold (:func:`check_enough_data`).
    """
    t0 = time.monotonic()
    df = check_table(df, source).reset_index(drop=True)
    measured = {q: numeric_column(df, q, source, rng=MEASURED_BY_COLUMN.get(q), empty_hint="if not measured")
                for q in MEASURED if q in df.columns}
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
    n_read = len(df)
    if n_read > MAX_DECISION_ROWS:             # every row is checked above; the decision takes a sample
        keep = decision_sample(groups, n_read, seed, MAX_DECISION_ROWS)
        df, groups = df[keep].reset_index(drop=True), None if groups is None else groups[keep]
        measured = {q: v[keep] for q, v in measured.items()}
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
    result: dict[str, Any] = {"n_rows": int(len(df)), "n_folds": int(k), "grouped_by": gcol, "quantities": {}}
    if n_read > len(df):
        result["sample"] = {"rows_read": int(n_read), "rows_used": int(len(df)), "rule": SAMPLE_RULE}
    structure = {}
    for j, q in enumerate(quantities):
        r = diagnostic_residual(q, measured[q], baseline)
        st = covariate_structure(r, cov, folds, k, n_perm=n_perm, seed=seed + j)
        structure[q] = st
        result["quantities"][q] = {**metrics(measured[q], baseline[q], q), "top_covariates": st[:5]}
    unknown = sorted(set(noise or {}) - set(quantities))
    if unknown:
        raise InputError(f"--noise names {', '.join(unknown)}, which the table does not measure "
                         f"(measured: {', '.join(quantities)})", path=source, layer="--noise")
    nz = noise_model(setup.df, measured, baseline, declared=noise, ids=ID_COLUMNS, source=source)
    setup.noise = nz
    setup.misfit = misfit(measured, baseline, nz, {q: result["quantities"][q].get("r2") for q in nz}, ALPHA,
                          soil_ids(setup.df))
    result["noise"] = setup.misfit

    nq = max(1, len([q for q in quantities if structure[q]]))
    if nq / (n_perm + 1) >= ALPHA:
        log.warning("with %d permutations and %d quantities no structure can reach p < %.2f; use more",
                    n_perm, nq, ALPHA)
    plot = {"baseline": baseline, "measured": measured, "covariates": cov, "after": None, "structure": structure}
    attribute(result, plot, setup, cov, baseline, folds, k, seed=seed, n_perm=n_perm, n_boot=n_boot)
    plot["setup"], plot["elapsed_s"], plot["seed"] = setup, time.monotonic() - t0, seed
    if design is not None:
        add_design(result, plot, design)
    return result, plot


def add_design(result, plot, design: dict):
    """Propose the next experiment for ``result`` (module ``design``) into ``result["design"]`` and
    ``plot["design_table"]``, within 4x the time its validation took."""
    from .attribution import Fitter
    from .design import propose

    setup, cov = plot["setup"], plot["covariates"]
    table, report = propose(setup.df, setup, Fitter(setup, cov), cov, result, rows=design.get("rows"),
                            ranges=design.get("ranges"), seed=plot["seed"], budget_s=4 * plot["elapsed_s"])
    result["design"] = report
    plot["design_table"] = table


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


#: causes after which nothing named is left to build on (``validate --steps`` stops)
FINAL_CAUSES = ("none", "unexplained", "ambiguous", "calibration")


def validate_steps(df: pd.DataFrame, steps=1, options: ModelOptions = ModelOptions(), **kw):
    """:func:`validate_frame` repeated up to ``steps`` times, each time on the model extended by
    the previous finding's calibration and extension, until a finding of ``FINAL_CAUSES``;
    returns the lists of results and plot data. ``design`` (as :func:`validate_frame`'s) is
    proposed for the last step's finding."""
    results, plots = [], []
    design = kw.pop("design", None)
    for i in range(max(1, steps)):
        r, pl = validate_frame(df, options=options, **kw)
        if design is not None and (i == max(1, steps) - 1 or r["finding"]["cause"] in FINAL_CAUSES):
            add_design(r, pl, design)
        results.append(r)
        plots.append(pl)
        if r["finding"]["cause"] in FINAL_CAUSES:
            break
        options = options.model_copy(update={"extensions": list(options.extensions) + extension_specs(r)})
    return results, plots
