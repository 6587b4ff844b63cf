"""validate names no wrong cause: calibration before discovery, the covariate before the mechanism.

Synthetic measurement sets built like a test engineer's (160 rows in groups of 4, 3 % sinkage
noise, grouped folds), one truth changed per class (``synth_measurements.CLASSES``), three seeds
per class here; ``scripts/validation_hit_rates.py`` runs 12 (docs/validation-method.md).
"""

import numpy as np
import pytest

from ngnrmm_map.config import ModelOptions
from ngnrmm_map.soil.database import SoilDatabase
from ngnrmm_map.table import evaluate_prepared, prepare_rows
from ngnrmm_map.validate import extension_specs, validate_frame
from ngnrmm_map.validate.attribution import paired_max_p, paired_p, soil_ids

from conftest import REPO
from synth_measurements import CLASSES, NO_MECHANISM, conditions, hidden_truth, judge, make_class, steps_of

DB = SoilDatabase.from_csv(REPO / "configs" / "st_database.csv")
SEEDS = (0, 1, 2)
#: classes that must come out right at every seed (controls, outside the catalogue, calibration,
#: a calibration plus a mechanism, a moisture effect without density, a proxy that is the noisy one)
MUST_BE_RIGHT = (*NO_MECHANISM, "bias_plus_passes", "moisture_no_density", "proxy_truth_passes")
#: classes where an honest answer (ambiguous, unexplained) is acceptable, a wrong one never (the
#: small effects of 2 noise sd: docs/validation-method.md gives their hit rates)
HONEST_OK = ("proxy_truth_slip", "small_passes", "small_wet", "slip_sweeps", "one_soil")


def _run(name, seed):
    df = make_class(name, seed, DB)
    r, _ = validate_frame(df, db=DB, n_perm=99, n_boot=0, seed=seed)
    return df, r


@pytest.mark.parametrize("name,seed", [(n, s) for n in (*MUST_BE_RIGHT, *HONEST_OK) for s in SEEDS])
def test_attribution_class(name, seed):
    df, r = _run(name, seed)
    f = r["finding"]
    verdict = judge(name, f)
    assert verdict != "wrong", (name, seed, f)
    if name in MUST_BE_RIGHT:
        assert verdict == "right", (name, seed, f, r["covariate_scan"][:3])
    cause, covariate = CLASSES[name][3]
    # every finding states its reasoning in the JSON: the calibration step and the covariate scan
    assert "calibration" in r and isinstance(r["covariate_scan"], list)
    assert all(set(c) == {"name", "heldout_gain", "p_value", "p_groups", "p_within", "within_gain"}
               for c in r["covariate_scan"])
    # a soil's own parameters are never scanned as a cause (that is calibration)
    assert not any(c["name"].startswith("soil_") for c in r["covariate_scan"])
    if f["cause"] in ("none",):
        assert r["calibration"] is None and r["extension"] is None
    if f["cause"] == "calibration":
        assert r["extension"] is None and r["calibration"]["gain"] > 0.03
    if name == "global_bias":
        # the truth: k x 0.5, shear strength x 1.25 everywhere
        p = r["calibration"]["parameters"]
        assert 0.35 < p["k_multiplier"] < 0.7 and 1.05 < p["shear_multiplier"] < 1.5, p
    if name == "bias_plus_passes":
        assert r["calibration"] is not None and r["calibration"]["parameters"]["k_multiplier"] < 0.85
    if name == "moisture_no_density":
        assert "dry_density_g_cm3" not in df.columns
        assert "threshold_pct" in r["extension"]["parameters"] and "no dry density" in f["summary"]
    if f["cause"] == "unexplained" and covariate and name in MUST_BE_RIGHT:
        assert "follow " + covariate in f["summary"]


@pytest.mark.parametrize("seed", [0, 8])
def test_an_effect_in_one_soil_is_not_read_as_moisture_weakening(seed):
    """The pass effect in the CL rows only, at 8 noise sd: CL's moisture range is not SM's and SC's,
    so inside groups that mix soils a term on moisture content stands in for the soil, and it won
    the scan at these seeds. The table has a dry density, so moisture_weakening is driven by
    saturation only: no moisture-content form competes, and no wrong mechanism is named."""
    df = make_class("one_soil", seed, DB, sds=8)
    r, _ = validate_frame(df, db=DB, n_perm=199, n_boot=0, seed=seed)
    assert "dry_density_g_cm3" in df.columns
    assert not [c for c in r["candidates"] if c["name"] == "moisture_weakening" and c["covariate"] == "moisture_pct"]
    assert any(c["name"] == "moisture_weakening" and c["covariate"] == "saturation" for c in r["candidates"])
    assert judge("one_soil", r["finding"]) != "wrong", r["finding"]


def test_proxy_almost_the_covariate_never_takes_the_cause():
    """Truth on slip, pass number a rounded, noisy copy of it (r about 0.97): never multi_pass."""
    for seed in (0, 4):
        c = conditions(160, seed, proxy="passes_follow_slip", proxy_noise=0.1)
        assert np.corrcoef(c["slip"], c["pass_number"])[0, 1] > 0.95
        r, _ = validate_frame(hidden_truth(c, DB, "slip_stiffness", noise=0.75, seed=seed + 7), db=DB, n_perm=99,
                              n_boot=0, seed=seed)
        f = r["finding"]
        assert f["cause"] in ("slip_sinkage", "ambiguous", "unexplained"), f
        if f["cause"] == "ambiguous":
            assert set(f["covariates"]) == {"slip", "pass_number"} and r["extension"] is None


@pytest.mark.parametrize("seed", [0, 1])
def test_two_records_of_one_covariate_are_ambiguous(seed):
    """Truth on slip, recorded twice (commanded and measured, r > 0.99): the two cannot be told
    apart, so the finding is ambiguous, names both, says which experiment separates them and
    fits no mechanism."""
    c = conditions(160, seed)
    c["commanded_slip"] = c["slip"] + np.random.default_rng(seed).normal(0, 0.01, len(c))
    assert np.corrcoef(c["slip"], c["commanded_slip"])[0, 1] > 0.99
    r, _ = validate_frame(hidden_truth(c, DB, "slip_stiffness", noise=0.75, seed=seed + 7), db=DB, n_perm=99,
                          n_boot=0, seed=seed)
    f = r["finding"]
    assert f["cause"] == "ambiguous", (f, r["covariate_scan"][:3])
    assert set(f["covariates"]) == {"slip", "commanded_slip"} and r["extension"] is None and f["covariate"] is None
    a, b = f["covariates"]
    assert f"vary {a} at a fixed {b}" in f["summary"]


def test_calibration_round_trips_through_the_model_config():
    df, r = _run("global_bias", 0)
    assert r["finding"]["cause"] == "calibration"
    specs = extension_specs(r)
    assert [s["name"] for s in specs] == ["calibration"]
    opts = ModelOptions(extensions=specs)         # the typed extension schema accepts it
    cond = df.drop(columns=["sinkage_m", "drawbar_pull_N", "motion_resistance_coef"])
    base, _ = evaluate_prepared(prepare_rows(cond, db=DB))
    ext, _ = evaluate_prepared(prepare_rows(cond, db=DB, options=opts), opts.extensions)
    for q in ("sinkage_m", "drawbar_pull_N"):
        before = np.sqrt(np.mean((base[q] - df[q]) ** 2))
        after = np.sqrt(np.mean((ext[q] - df[q]) ** 2))
        assert after < 0.6 * before, (q, before, after)


def test_unknown_calibration_parameter_is_refused():
    with pytest.raises(Exception, match="k_mult"):
        ModelOptions(extensions=[{"name": "calibration", "parameters": {"k_mult": 2.0}}])


def test_paired_sign_flip_tests_by_hand():
    # all 8 groups better by the same amount: exact p = 1/2^8 (only the identity pattern is as large)
    assert paired_p(np.full(8, 2.0)) == pytest.approx(1 / 256)
    # symmetric differences: no evidence
    assert paired_p(np.array([1.0, -1.0] * 4)) > 0.5
    assert paired_p(np.zeros(6)) == 1.0
    # family-wise: a column no better than another gets a p no smaller than alone
    D = np.stack([np.full(8, 2.0), np.array([3.0, -1.0] * 4)], axis=1)
    fw = paired_max_p(D)
    assert fw[0] >= paired_p(D[:, 0]) and fw[1] >= paired_p(D[:, 1])
    # many groups: Monte Carlo p, bounded below by 1/(n_draw + 1)
    assert paired_p(np.ones(40), n_draw=199) == pytest.approx(1 / 200)


def test_soil_ids_need_enough_rows_per_soil():
    df = conditions(160, 0)
    ids = soil_ids(df)
    assert ids is not None and set(ids) == {"SM", "SC", "ML", "CL"}
    assert soil_ids(df.iloc[:30]) is None          # too few rows per soil: global calibration
    ex = conditions(160, 0, density=False)
    assert len(set(soil_ids(ex))) == 3             # explicit parameter sets are soils too


@pytest.mark.parametrize("seed", [0, 1])
def test_two_effects_are_both_named_across_steps(seed):
    """Pass number and slope both matter (independent covariates, each 2 noise sd at its extreme):
    not 'ambiguous', but one mechanism per step of --steps 2, both named."""
    from ngnrmm_map.validate import validate_steps

    rs, _ = validate_steps(make_class("two_effects", seed, DB), steps_of("two_effects"), db=DB, n_perm=99, n_boot=0,
                           seed=seed)
    steps = [r["finding"] for r in rs]
    assert judge("two_effects", steps[0], steps) == "right", steps
    assert {s["covariate"] for s in steps} == {"pass_number", "slope_pct"}


def test_verdicts_on_controls():
    """On a noise-only control, `none` is right, `unexplained` a false alarm (no cause named, but
    structure claimed: each test's level is its rate), a mechanism or a calibration wrong; on the
    control with outliers `unexplained` is right."""
    assert judge("control_small", {"cause": "none"}) == "right"
    assert judge("control_small", {"cause": "unexplained", "covariate": "load_N"}) == "false alarm"
    assert judge("control_sweeps", {"cause": "multi_pass", "covariate": "pass_number"}) == "wrong"
    assert judge("control", {"cause": "calibration", "covariate": None}) == "wrong"
    assert judge("control_outliers", {"cause": "unexplained", "covariate": "slip"}) == "right"
    assert judge("small_passes", {"cause": "unexplained", "covariate": "pass_number"}) == "honest"
