"""How much of a synthetic class's effect the data hold: the bound of any test on it.

For each (class, seed) of the small-effect classes (``tests/synth_measurements.py:
SMALL_EFFECTS``), the noise-free truth is calibrated as validate calibrates (the per-soil
stiffness and strength multipliers, ``ngnrmm_map.validate.attribution.Fitter.calibration``), and
what is left is the effect no calibration absorbs. Its size in units of the declared noise is

    lambda = sum over rows and quantities of ((truth - calibrated truth) / sd)^2

(``lambda_within``: the same after removing each group's mean, what a within-group test can
see). A test that knew the direction of that deviation (one degree of freedom, one-sided at
0.05) would find it with probability Phi(sqrt(lambda) - 1.645); no test that must also find the
direction can do better. A scan that must find it among validate's candidates does worse: with
the deviation lying wholly in one covariate's four within-group directions (stiffness and
strength, a line and a bend), found at 0.05 / 2 (Holm's first step) / 10 (about ten covariates,
Bonferroni), the rate is P(chi2_4(lambda_within) > its critical value), the second bound. The
third is the best any scan at that level can do: each covariate's term a single direction, the
deviation's own (so it knows the effect's form), one-sided: Phi(sqrt(lambda_within) - z), z the
normal quantile of 1 - 0.05 / 2 / 10. Prints a Markdown table: per class, the range of lambda and
lambda_within and the mean of the three bounds over the seeds.

    python scripts/validation_oracle.py --seeds 24 [--classes small_passes,small_wet]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import chi2, ncx2, norm

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from synth_measurements import CLASSES, effect_rows, make_class, truth_outputs  # noqa: E402

QUANTITIES = ("sinkage_m", "drawbar_pull_N", "motion_resistance_coef")
#: one-sided 0.05
Z95 = float(norm.ppf(0.95))
#: the within-group scan's level for one covariate: 0.05, Holm's first step, about ten covariates
SCAN_LEVEL = 0.05 / 2 / 10
#: directions of a covariate's flexible term in the within-group test
SCAN_DF = 4


def deviation(name: str, seed: int, db) -> dict:
    """lambda and lambda_within of one (class, seed)."""
    from ngnrmm_map.config import ModelOptions
    from ngnrmm_map.validate.attribution import Fitter
    from ngnrmm_map.validate.scoring import Setup, derived_covariates

    _, effect, mag, _ = CLASSES[name]
    df = make_class(name, seed, db)
    truth = {q: np.asarray(v, float) for q, v in truth_outputs(df, db, effect, mag, effect_rows(name, df)).items()
             if q in QUANTITIES}
    groups = df["test_id"].astype(str).to_numpy()
    setup = Setup(df, db, REPO / "configs" / "vehicles", ModelOptions(), list(QUANTITIES), truth, groups, "truth")
    rows = np.ones(len(df), bool)
    base, prep = setup.predict(rows, [])
    for q in QUANTITIES:
        setup.scales[q] = max(float(np.sqrt(np.nanmean((base[q] - truth[q]) ** 2))), 1e-12)
    fitter = Fitter(setup, derived_covariates(setup.df, base, prep))
    cal = fitter.predict_fit(fitter.calibration(rows), rows)
    lam = lam_w = 0.0
    for q in QUANTITIES:
        d = np.nan_to_num((truth[q] - np.asarray(cal[q], float)) / df[f"{q}_sd"].to_numpy(float))
        dw = d - pd.Series(d).groupby(groups).transform("mean").to_numpy()
        lam += float(np.sum(d * d))
        lam_w += float(np.sum(dw * dw))
    return {"lambda": lam, "lambda_within": lam_w}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=24)
    ap.add_argument("--classes", default="small_passes,small_wet,slip_sweeps,one_soil")
    a = ap.parse_args(argv)
    from ngnrmm_map.soil.database import SoilDatabase

    db = SoilDatabase.from_csv(REPO / "configs" / "st_database.csv")
    print("| class | lambda (min-max) | lambda within groups (min-max) | bound: a test knowing the direction | "
          "bound: a scan of ten covariates | bound: a scan of ten covariates, each knowing the effect's form |")
    print("| --- | --- | --- | --- | --- | --- |")
    crit = float(chi2.ppf(1 - SCAN_LEVEL, SCAN_DF))
    for name in [c for c in a.classes.split(",") if c]:
        d = [deviation(name, s, db) for s in range(a.seeds)]
        lam = np.array([x["lambda"] for x in d])
        lw = np.array([x["lambda_within"] for x in d])
        bound = float(np.mean(norm.cdf(np.sqrt(lam) - Z95)))
        scan = float(np.mean(ncx2.sf(crit, SCAN_DF, lw)))
        known = float(np.mean(norm.cdf(np.sqrt(lw) - norm.ppf(1 - SCAN_LEVEL))))
        print(f"| {name} | {lam.min():.3g}-{lam.max():.3g} | {lw.min():.3g}-{lw.max():.3g} | {bound:.2f} | {scan:.2f} "
              f"| {known:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
