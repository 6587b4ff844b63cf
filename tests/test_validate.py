"""validate finds an effect hidden in synthetic measurements, names cause and covariate, and
shows a held-out gain; noise alone gives 'none'; an effect outside the catalogue 'unexplained'."""

import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from ngnrmm_map.cli.main import cli
from ngnrmm_map.soil.database import SoilDatabase
from ngnrmm_map.validate import validate_frame

from conftest import REPO, make_theatre
from synth_measurements import conditions, hidden_truth

DB = SoilDatabase.from_csv(REPO / "configs" / "st_database.csv")


# (hidden effect, rows, magnitude, noise, seed, confounded slip~slope) -> expected cause, covariate.
# Where slope rises with slip (confounded), the two covariates may honestly be told apart or not:
# ``ambiguous`` naming exactly those two is accepted, never another cause. At the detection limit
# (half the effect, twice the noise, 80 rows) the mean softening alone may be all that generalises:
# ``calibration`` is then accepted, or ``unexplained`` on the right covariate, never another mechanism.
CASES = [
    ("slip_stiffness", 160, 1.0, 1.0, 0, False, "slip_sinkage", "slip"),
    ("slip_stiffness", 80, 0.5, 2.0, 5, False, "slip_sinkage", "slip"),
    ("slip_stiffness", 160, 1.0, 1.0, 3, True, "slip_sinkage", "slip"),
    ("passes", 240, 0.5, 1.0, 6, False, "multi_pass", "pass_number"),
    ("passes", 120, 1.0, 1.5, 12, False, "multi_pass", "pass_number"),
    ("wet", 80, 0.7, 2.0, 7, False, "moisture_weakening", "saturation"),
    ("wet", 200, 1.0, 1.0, 13, False, "moisture_weakening", "saturation"),
    ("steep", 160, 1.0, 1.0, 4, True, "slope_degradation", "slope_pct"),
    ("steep", 120, 0.7, 1.0, 14, False, "slope_degradation", "slope_pct"),
    ("hidden", 120, 0.7, 1.0, 8, False, "unexplained", "tire_pressure_kPa"),
    ("hidden", 160, 1.0, 1.0, 0, False, "unexplained", "tire_pressure_kPa"),
]


@pytest.mark.parametrize("effect,n,mag,noise,seed,confound,cause,covariate", CASES)
def test_hidden_effect_is_named_with_heldout_gain(effect, n, mag, noise, seed, confound, cause, covariate):
    df = hidden_truth(conditions(n, seed, confound=confound), DB, effect, magnitude=mag, noise=noise, seed=seed + 100)
    r, _ = validate_frame(df, db=DB, n_perm=99, n_boot=0, seed=seed)
    f = r["finding"]
    assert f["significant"]
    if confound and f["cause"] == "ambiguous":
        assert set(f["covariates"]) == {"slip", "slope_pct"} and r["extension"] is None, f
        return
    if mag < 1 and noise > 1 and f["cause"] == "calibration":
        assert r["calibration"]["gain"] > 0.03 and r["extension"] is None, f
        return
    if mag < 1 and noise > 1 and f["cause"] == "unexplained":
        # at the detection limit the within-group test may find the covariate while no mechanism
        # generalises significantly: honest, on the right covariate
        assert f["covariate"] == covariate, f
        return
    assert (f["cause"], f["covariate"]) == (cause, covariate), (f, r["candidates"])
    scan = {c["name"]: c for c in r["covariate_scan"]}
    limit = mag < 1 and noise > 1
    assert scan[covariate]["p_value"] < 0.05                                 # the covariate's term
    # a real held-out gain, or at the detection limit a real within-group one
    assert scan[covariate]["heldout_gain"] > 0.1 or (limit and scan[covariate]["within_gain"] > 0.05), scan[covariate]
    if cause == "unexplained":
        return
    gains = [g["relative_gain"] for g in r["gain"].values()]
    assert max(gains) > (0.02 if limit else 0.1), r["gain"]      # a held-out improvement on some quantity
    for g in r["gain"].values():
        # and no quantity made much worse (at the detection limit, with twice the noise, a term named
        # on within-group evidence may cost a held-out quantity up to 10 %)
        assert g["rmse_after"] <= g["rmse_before"] * (1.10 if limit else 1.05)


@pytest.mark.parametrize("n,noise,seed,confound", [(80, 1.0, 10, True), (160, 1.0, 11, False), (240, 2.0, 9, False)])
def test_noise_only_gives_none(n, noise, seed, confound):
    df = hidden_truth(conditions(n, seed, confound=confound), DB, "none", noise=noise, seed=seed + 100,
                      sd_columns=noise > 1)
    r, _ = validate_frame(df, db=DB, n_perm=99, n_boot=0, seed=seed)
    # the noise is declared where it is larger than validate would assume
    assert {v["source"] for v in r["noise"].values()} == {"declared" if noise > 1 else "assumed"}
    assert not any(v["exceeds"] for v in r["noise"].values()), r["noise"]
    assert r["finding"]["cause"] == "none" and r["extension"] is None
    assert r["finding"]["significant"] is False


def test_baseline_metrics_by_hand():
    df = hidden_truth(conditions(40, 2), DB, "none", noise=0.0)
    r, plot = validate_frame(df, db=DB, n_perm=19, n_boot=0)
    # without noise the measurements are the baseline model: RMSE 0, R^2 1
    for q in ("sinkage_m", "drawbar_pull_N"):
        assert r["quantities"][q]["rmse"] == pytest.approx(0.0, abs=1e-9)
        assert r["quantities"][q]["r2"] == pytest.approx(1.0)
    # add a known offset to one quantity: bias and RMSE equal it
    df2 = df.copy()
    df2["drawbar_pull_N"] = df2["drawbar_pull_N"] + 100.0
    r2, _ = validate_frame(df2, db=DB, n_perm=19, n_boot=0)
    assert r2["quantities"]["drawbar_pull_N"]["bias"] == pytest.approx(-100.0)
    assert r2["quantities"]["drawbar_pull_N"]["rmse"] == pytest.approx(100.0)


def test_cli_validate_writes_json_report_and_model_config_used_by_run_and_predict(tmp_path, monkeypatch):
    monkeypatch.chdir(REPO)
    df = hidden_truth(conditions(120, 21), DB, "wet", magnitude=1.0, noise=1.0, seed=5)
    csv = tmp_path / "measured.csv"
    df.to_csv(csv, index=False)
    out_json, rep = tmp_path / "out.json", tmp_path / "report"
    r = CliRunner().invoke(cli, ["validate", str(csv), "--json", str(out_json), "--report", str(rep),
                                 "--folds", "4", "--permutations", "99", "--bootstrap", "8"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    j = json.loads(out_json.read_text())
    assert set(j) >= {"n_rows", "quantities", "finding", "extension", "gain", "model_config", "calibration",
                      "covariate_scan", "candidates"}
    assert all(set(c) == {"name", "heldout_gain", "p_value", "p_groups", "p_within", "within_gain"}
               for c in j["covariate_scan"])
    assert set(j["noise"]) == {"sinkage_m", "drawbar_pull_N", "motion_resistance_coef"}
    assert j["noise"]["sinkage_m"]["source"] == "assumed"
    assert j["n_rows"] == 120
    q = j["quantities"]["sinkage_m"]
    assert set(q) >= {"n", "rmse", "bias", "r2", "top_covariates"}
    assert set(q["top_covariates"][0]) == {"name", "explained_fraction", "p_value"}
    assert j["finding"]["cause"] == "moisture_weakening"
    ext = j["extension"]
    for k, (lo, hi) in ext["parameter_ci"].items():
        assert lo <= hi
    assert (rep / "report.md").exists() and (rep / "measured_vs_predicted.png").exists()
    assert (rep / "residuals_vs_covariates.png").exists()
    model_cfg = rep / "extended_model.yaml"
    m = yaml.safe_load(model_cfg.read_text())
    names = [e["name"] for e in m["model"]["extensions"]]
    # the calibration, when there is one, is a model term of its own, before the mechanism
    assert names == (["calibration"] if j["calibration"] else []) + ["moisture_weakening"]
    if j["calibration"]:
        assert m["model"]["extensions"][0]["parameters"] == j["calibration"]["parameters"]

    # predict with the extended model reproduces the held-out improvement on the same rows
    pred_base, pred_ext = tmp_path / "pb.csv", tmp_path / "pe.csv"
    cond = tmp_path / "cond.csv"
    df.drop(columns=["sinkage_m", "drawbar_pull_N", "motion_resistance_coef"]).to_csv(cond, index=False)
    assert CliRunner().invoke(cli, ["predict", str(cond), "--out", str(pred_base)]).exit_code == 0
    assert CliRunner().invoke(cli, ["predict", str(cond), "--out", str(pred_ext), "--model-config", str(model_cfg)]).exit_code == 0
    import pandas as pd
    pb, pe = pd.read_csv(pred_base), pd.read_csv(pred_ext)
    rb = np.sqrt(np.mean((pb["sinkage_m"] - df["sinkage_m"]) ** 2))
    re_ = np.sqrt(np.mean((pe["sinkage_m"] - df["sinkage_m"]) ** 2))
    assert re_ < 0.8 * rb

    # run accepts it and the map changes
    cfg = make_theatre(tmp_path / "t")
    a = CliRunner().invoke(cli, ["run", str(cfg), "--quiet", "--out", str(tmp_path / "a")])
    b = CliRunner().invoke(cli, ["run", str(cfg), "--quiet", "--out", str(tmp_path / "b"), "--model-config", str(model_cfg)])
    assert a.exit_code == 0 and b.exit_code == 0, b.output
    ma = json.loads((tmp_path / "a" / "manifest.json").read_text())["summary"]
    mb = json.loads((tmp_path / "b" / "manifest.json").read_text())["summary"]
    assert (ma["go_fraction"], ma["speed_made_good_kph"]["mean_go"]) != (mb["go_fraction"], mb["speed_made_good_kph"]["mean_go"])


def test_validate_errors(tmp_path):
    csv = tmp_path / "m.csv"
    csv.write_text("slip,load_N\n0.1,100\n")
    r = CliRunner().invoke(cli, ["validate", str(csv), "--json", str(tmp_path / "o.json"), "--report", str(tmp_path / "r")])
    assert r.exit_code == 2 and "no measured quantity" in r.output
    r = CliRunner().invoke(cli, ["validate", str(tmp_path / "nope.csv"), "--json", str(tmp_path / "o.json"),
                                 "--report", str(tmp_path / "r")])
    assert r.exit_code == 2 and "not found" in r.output


def test_real_cmu_smooth_wheel_names_slip_sinkage(tmp_path):
    """Real data: CMU sandbox smooth wheel at 0 deg slip angle (skips without ../shared/data)."""
    from conftest import SHARED_DATA
    if not (SHARED_DATA / "cmu-sandbox" / "wheel_smooth.csv").exists():
        pytest.skip("shared CMU data not present")
    import sys
    sys.path.insert(0, str(REPO / "scripts"))
    from cmu_measurements import build

    df = build(SHARED_DATA / "cmu-sandbox", 0.0)
    assert len(df) == 27
    r, _ = validate_frame(df, n_perm=99, n_boot=0)
    assert r["quantities"]["sinkage_m"]["bias"] < -0.01          # the static law under-predicts sinkage
    assert r["finding"]["cause"] == "slip_sinkage" and r["finding"]["covariate"] == "slip"
    assert r["gain"]["sinkage_m"]["relative_gain"] > 0.5


def test_the_cli_resamples_as_the_library_does():
    """``validate --permutations`` defaults to the library's ``N_PERM`` (the hit-rate table's)."""
    from ngnrmm_map.validate.core import N_PERM

    opt = next(p for p in cli.commands["validate"].params if p.name == "permutations")
    assert opt.default == N_PERM == 999
