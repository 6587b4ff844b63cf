"""validate on small real-shaped data: misfit against the measurement noise is not "no structure",
within-group evidence, and the experiment to run next (``--design``).

Oracles: chi-square sums and pooled replicate variances worked by hand; the within-group score
test against an ordinary least-squares R^2 computed here with numpy; the slip-sweep tables from
``synth_measurements`` (a truth unlike the catalogue's form: stiffness falling exponentially with
slip).
"""

import json

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from scipy import stats

from ngnrmm_map.cli.main import cli
from ngnrmm_map.errors import InputError
from ngnrmm_map.validate import validate_frame
from ngnrmm_map.validate.noise import misfit, noise_model, parse_noise
from ngnrmm_map.validate.within import WithinTest, within_perm

import synth_measurements as sm


def sm_db():
    """The soil database the synthetic measurement sets are made with (configs/st_database.csv)."""
    from conftest import REPO
    from ngnrmm_map.soil.database import SoilDatabase

    return SoilDatabase.from_csv(REPO / "configs" / "st_database.csv")


def test_chi_square_by_hand():
    m = {"sinkage_m": np.array([0.010, 0.020, 0.030])}
    p = {"sinkage_m": np.array([0.011, 0.020, 0.027])}
    nz = {"sinkage_m": {"sd": np.full(3, 0.001), "source": "declared", "description": "declared"}}
    out = misfit(m, p, nz, {"sinkage_m": 0.5}, 0.05)["sinkage_m"]
    # (1)^2 + 0^2 + (3)^2 = 10 on 3 rows
    assert out["chi2"] == pytest.approx(10.0, rel=1e-9) and out["dof"] == 3
    assert out["p_value"] == pytest.approx(stats.chi2.sf(10.0, 3), rel=1e-9)     # 0.0186
    assert out["exceeds"] and out["worst_rows"][0] == 3                          # row 3 carries 9 of 10
    # consistent residuals with an assumed noise but R^2 < 0: still a misfit (the model is worse
    # than the mean); with a declared noise the chi-square alone decides
    nz2 = {"sinkage_m": {"sd": np.full(3, 0.01), "source": "assumed", "description": "assumed"}}
    assert misfit(m, p, nz2, {"sinkage_m": -0.2}, 0.05)["sinkage_m"]["exceeds"]
    nz2["sinkage_m"]["source"] = "declared"
    assert not misfit(m, p, nz2, {"sinkage_m": -0.2}, 0.05)["sinkage_m"]["exceeds"]


def test_noise_sources_in_order():
    df = pd.DataFrame({"slip": [0.1, 0.1, 0.1, 0.3, 0.3, 0.5], "load_N": 100.0,
                       "sinkage_m": [0.010, 0.012, 0.014, 0.020, 0.024, 0.030], "test_id": ["a"] * 6})
    meas = {"sinkage_m": df["sinkage_m"].to_numpy()}
    base = {"sinkage_m": np.full(6, 0.02), "normal_load_N": np.full(6, 100.0)}
    # replicates: slip 0.1 (0.010, 0.012, 0.014: ss 8e-6, 2 dof) and 0.3 (0.020, 0.024: ss 8e-6, 1 dof)
    nz = noise_model(df, meas, base, ids=("test_id",))["sinkage_m"]
    assert nz["source"] == "replicates"
    assert nz["sd"][0] == pytest.approx(np.sqrt(16e-6 / 3), rel=1e-9)
    # --noise beats replicates; a column beats both
    assert noise_model(df, meas, base, {"sinkage_m": 0.002}, ids=("test_id",))["sinkage_m"]["sd"][0] == 0.002
    df["sinkage_m_sd"] = 0.0007
    assert noise_model(df, meas, base, {"sinkage_m": 0.002}, ids=("test_id",))["sinkage_m"]["sd"][0] == 0.0007
    # no replicates and nothing declared: the stated assumption (5 % or 1 mm)
    one = df.drop(columns="sinkage_m_sd").assign(slip=np.arange(6) / 10)
    nz = noise_model(one, meas, base, ids=("test_id",))["sinkage_m"]
    assert nz["source"] == "assumed" and "assumed" in nz["description"]
    assert nz["sd"] == pytest.approx(np.maximum(0.05 * meas["sinkage_m"], 0.001))
    bad = df.assign(sinkage_m_sd=[0.001, 0.001, -1, 0.001, np.nan, 0.001])
    with pytest.raises(InputError) as e:
        noise_model(bad, meas, base, ids=("test_id",))
    assert "sinkage_m_sd" in str(e.value) and "rows 3, 5" in str(e.value)


@pytest.mark.parametrize("text,word", [("sinkage=1", "QUANTITY=SD"), ("sinkage_m=-1", "positive"),
                                       ("sinkage_m=abc", "positive")])
def test_parse_noise_errors(text, word):
    with pytest.raises(InputError) as e:
        parse_noise(text)
    assert word in str(e.value)


def test_within_statistic_is_the_within_group_r2():
    """One quantity, no nuisance: T is the R^2 of the group-centred residual on the group-centred
    directions, computed here by least squares."""
    rng = np.random.default_rng(3)
    g = np.repeat(["a", "b", "c"], 7)
    x = rng.uniform(0, 1, 21)
    r = 0.5 * x + rng.normal(0, 0.3, 21) + np.repeat([1.0, -2.0, 0.5], 7)
    Z = np.stack([x, x ** 2], axis=-1)[None]
    test = WithinTest(r[None], np.zeros((1, 21, 0)), g, n_perm=19)
    t_obs, _ = test.statistics({"x": Z})["x"]

    def centre(v):
        return v - pd.DataFrame(v).groupby(g).transform("mean").to_numpy()

    rc, Xc = centre(r[:, None])[:, 0], centre(Z[0])
    beta, *_ = np.linalg.lstsq(Xc, rc, rcond=None)
    assert t_obs == pytest.approx(1 - np.sum((rc - Xc @ beta) ** 2) / np.sum(rc ** 2), rel=1e-9)
    p = within_perm(pd.factorize(g)[0], 0, 5)
    assert (g[p] == g).all() and sorted(p) == list(range(21))


def test_within_test_holds_its_level_and_finds_a_trend():
    """Pure noise with large group offsets: p < 0.05 in at most 10 % of 60 tables (the level,
    with Monte Carlo error); a within-group trend of 2 sd over the range is found in at least
    80 % of them (5 groups x 6 rows)."""
    rng = np.random.default_rng(0)
    g = np.repeat(np.arange(5), 6)
    x = np.tile(np.linspace(0, 1, 6), 5)
    Z = x[None, :, None]
    low = hit = 0
    for s in range(60):
        off = rng.normal(0, 5, 5)[g]
        noise = rng.normal(0, 1, 30)
        low += WithinTest((noise + off)[None], None, g, n_perm=99, seed=s).family({"x": Z})["x"]["p_value"] < 0.05
        hit += WithinTest((noise + off + 2 * x)[None], None, g, n_perm=99, seed=s).family({"x": Z})["x"]["p_value"] < 0.05
    assert low <= 6 and hit >= 48, (low, hit)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_five_slip_sweeps_never_say_none(seed):
    """The issue's shape: 5 wheel/soil groups, a slip sweep of 5-6 points each at one load, soils off
    their stated parameters by up to e^1, sinkage rising 3-8x with slip: the baseline's R^2 < 0,
    and the answer is slip_sinkage or unexplained (slip), never none."""
    df = sm.slip_sweeps(seed, spread=1.0)
    r, _ = validate_frame(df, n_perm=199, n_boot=0, seed=seed)
    assert r["quantities"]["sinkage_m"]["r2"] < 0
    f = r["finding"]
    assert (f["cause"], f["covariate"]) in (("slip_sinkage", "slip"), ("unexplained", "slip")), f
    assert "stands" not in f["summary"]
    assert any(v["exceeds"] for v in r["noise"].values())


def test_misfit_without_structure_is_unexplained():
    """Noise three times the declared one and no effect: the residuals exceed the noise, so the
    answer is unexplained with the leading covariate and its p, not 'the model stands'."""
    db = sm_db()
    df = sm.hidden_truth(sm.conditions(80, 4), db, "none", noise=1.5, seed=9, sd_columns=True)
    for q in ("sinkage_m", "drawbar_pull_N", "motion_resistance_coef"):
        df[q + "_sd"] = df[q + "_sd"] / 3
    r, _ = validate_frame(df, db=db, n_perm=99, n_boot=0, seed=1)
    f = r["finding"]
    assert f["cause"] == "unexplained" and f.get("misfit"), f
    assert "exceed the measurement noise" in f["summary"] and "stands" not in f["summary"]
    # the leading covariate: the one with the most evidence (smallest p) in the scan
    scan = {c["name"]: c for c in r["covariate_scan"]}
    assert scan[f["covariate"]]["p_value"] == min(c["p_value"] for c in scan.values())
    assert f"{f['covariate']}: held-out gain" in f["summary"]


def _with_hidden(seed, **kw):
    """A slip-sweep table and the hidden truth of its groups."""
    keep = {}
    orig = sm.sweep_truth

    def spy(df, *a, **k):
        if "_k_off" in df:
            keep["df"] = df.copy()
        return orig(df, *a, **k)

    sm.sweep_truth = spy
    try:
        df = sm.slip_sweeps(seed, **kw)
    finally:
        sm.sweep_truth = orig
    return df, keep["df"].groupby("test_id")[["_k_off", "_strength"]].first()


def test_design_makes_a_weak_answer_significant(tmp_path):
    """5 groups of 3 slips with 2 cm sinkage noise: slip is not significant. --design proposes a
    table (readable by predict); the same truth measured on it gives a significant answer on slip."""
    df, hidden = _with_hidden(0, points=(3, 3), spread=1.0, sinkage_sd_m=0.02)
    csv = tmp_path / "m.csv"
    df.to_csv(csv, index=False)
    out = tmp_path / "next.csv"
    res = CliRunner().invoke(cli, ["validate", str(csv), "--json", str(tmp_path / "v.json"), "--report",
                                   str(tmp_path / "rep"), "--bootstrap", "0", "--design", str(out)])
    assert res.exit_code == 0, res.output
    j = json.loads((tmp_path / "v.json").read_text())
    assert j["finding"]["cause"] != "slip_sinkage"
    d = j["design"]
    assert d["proposed"] and d["met"] and d["power"] >= 0.8 and d["false_positive_rate"] <= 0.05
    assert "Next experiment" in res.output and "experiment to run next" in (tmp_path / "rep" / "report.md").read_text()
    design = pd.read_csv(out)
    assert len(design) == d["rows"] and "repeat" in design.columns
    assert set(design["test_id"]) == set(df["test_id"])
    assert design["slip"].min() == pytest.approx(df["slip"].min()) and design["slip"].max() == pytest.approx(df["slip"].max())
    # every group keeps its measured conditions; only slip and the repeat vary
    for col in ("wheel_radius_m", "load_N", "soil_kphi_kN_m_n2"):
        assert (design.groupby("test_id")[col].nunique() == 1).all()
    pr = CliRunner().invoke(cli, ["predict", str(out), "--out", str(tmp_path / "p.csv")])
    assert pr.exit_code == 0, pr.output
    sim = sm.sweep_truth(design.join(hidden, on="test_id"), 0.02, 0.01, 7)
    r, _ = validate_frame(sim, n_perm=199, n_boot=0, seed=0)
    scan = {c["name"]: c for c in r["covariate_scan"]}
    assert r["finding"]["covariate"] == "slip" and scan["slip"]["p_value"] < 0.05, r["finding"]


def test_design_cli_errors(tmp_path):
    df = sm.slip_sweeps(0)
    csv = tmp_path / "m.csv"
    df.to_csv(csv, index=False)
    base = ["validate", str(csv), "--json", str(tmp_path / "v.json"), "--report", str(tmp_path / "rep")]
    r = CliRunner().invoke(cli, base + ["--rows", "40"])
    assert r.exit_code == 2 and "--design PATH" in r.output
    r = CliRunner().invoke(cli, base + ["--design", str(tmp_path / "d.csv"), "--design-ranges", "slip=0.5:0.1"])
    assert r.exit_code == 2 and "LO < HI" in r.output
    r = CliRunner().invoke(cli, base + ["--noise", "torque_Nm=1"])
    assert r.exit_code == 2 and "does not measure" in r.output
    r = CliRunner().invoke(cli, base + ["--design", str(csv)])
    assert r.exit_code == 2 and "replace the measurements" in r.output


def test_design_for_two_rivals_varies_each_at_a_fixed_other():
    """An ambiguous finding between slip and pass number (a proxy of it, r about 0.97): the design
    sweeps each at a fixed value of the other, in groups of their own; a table simulated under the
    rival does not make the covariate significant (false positives <= 5 %)."""
    from ngnrmm_map.validate.attribution import Fitter
    from ngnrmm_map.validate.design import propose

    db = sm_db()
    c = sm.conditions(160, 0, proxy="passes_follow_slip", proxy_noise=0.1)
    assert np.corrcoef(c["slip"], c["pass_number"])[0, 1] > 0.95
    df = sm.hidden_truth(c, db, "slip_stiffness", noise=0.75, seed=7)
    r, pl = validate_frame(df, db=db, n_perm=99, n_boot=0, seed=0)
    r["finding"] = {"cause": "ambiguous", "covariate": None, "covariates": ["slip", "pass_number"]}
    table, rep = propose(pl["setup"].df, pl["setup"], Fitter(pl["setup"], pl["covariates"]), pl["covariates"], r,
                         budget_s=60)
    assert rep["proposed"] and rep["kind"] == "rivals" and rep["met"], rep
    varied = table.groupby("test_id")[["slip", "pass_number"]].nunique()
    sweeps_slip = varied.index.str.endswith(":slip")
    assert (varied.loc[sweeps_slip, "pass_number"] == 1).all() and (varied.loc[sweeps_slip, "slip"] == 5).all()
    assert (varied.loc[~sweeps_slip, "slip"] == 1).all() and (varied.loc[~sweeps_slip, "pass_number"] == 5).all()
    assert rep["false_positive_rate"] <= 0.05 and rep["power"] >= 0.8


def test_design_rows_keep_every_sweep_whole(tmp_path):
    """--rows 50 on 5 groups x 5 slip levels: 2 repeats of every level (50 rows), the top level kept."""
    df, _ = _with_hidden(0, points=(3, 3), spread=1.0, sinkage_sd_m=0.02)
    r, pl = validate_frame(df, n_perm=99, n_boot=0, seed=0, design={"rows": 50})
    d = pl["design_table"]
    assert r["design"]["rows"] == len(d) == 50
    assert (d.groupby(["test_id", "slip"]).size() == 2).all()
    assert d["slip"].max() == pytest.approx(df["slip"].max())
    assert len(r["design"]["ladder"]) == 1


@pytest.mark.parametrize("col,value,word", [("sinkage_m", -0.01, "[0, 3] m"), ("sinkage_m", 1e306, "[0, 3] m"),
                                            ("drawbar_pull_N", 1e306, "[-1e+07, 1e+07] N"),
                                            ("motion_resistance_coef", 5.0, "[-0.5, 2]")])
def test_measured_values_outside_physics_are_named(col, value, word):
    """A negative sinkage or 1e306 in a measured column was validated as data; now an error naming
    the column, the row and the range."""
    df = sm.slip_sweeps(0).assign(motion_resistance_coef=0.1)
    df.loc[2, col] = value
    with pytest.raises(InputError) as e:
        validate_frame(df, n_perm=19, n_boot=0)
    msg = str(e.value)
    assert col in msg and "row 3" in msg and word in msg, msg


def test_a_table_beyond_the_cap_is_checked_whole_and_decided_on_whole_groups(monkeypatch, tmp_path):
    """With the cap at 60 rows, a 160-row table in groups of 4: every row is checked (a bad value
    outside the sample is still an error), and the decision is made on whole groups, at most 60
    rows, which the result and the report say."""
    from ngnrmm_map.soil.database import SoilDatabase
    from ngnrmm_map.resources import packaged_database
    from ngnrmm_map.validate import core
    from ngnrmm_map.validate.report import write_report

    db = SoilDatabase.from_csv(packaged_database())
    df = sm.make_class("passes", 0, db)
    monkeypatch.setattr(core, "MAX_DECISION_ROWS", 60)
    keep = core.decision_sample(df["test_id"].astype(str).to_numpy(), len(df), 0, 60)
    assert 56 <= keep.sum() <= 60
    sizes = df[keep].groupby("test_id").size()
    assert (sizes == df.groupby("test_id").size()[sizes.index]).all()          # whole groups
    bad = df.copy()
    outside = int(np.flatnonzero(~keep)[0])
    bad.loc[outside, "sinkage_m"] = -0.5
    with pytest.raises(InputError, match="sinkage_m"):
        validate_frame(bad, db=db, n_perm=19, n_boot=5)
    result, plot = validate_frame(df, db=db, n_perm=19, n_boot=5)
    assert result["sample"]["rows_read"] == 160 and result["sample"]["rows_used"] == keep.sum()
    assert result["n_rows"] == keep.sum()
    write_report(tmp_path, result, plot, "t")
    assert f"Decided on {keep.sum()} of the 160 rows read" in (tmp_path / "report.md").read_text()


def test_the_soil_that_carries_a_misfit_by_hand():
    """Soil A: 4 rows of chi-square 6 each (24 of 30, 80 %), B and C: 3 rows of 1 each: A's 6 per
    row is 6x the others' 1, so A carries it; spread evenly, or a soil that holds most but not at
    twice the others' rate per row, or one soil only: none does."""
    from ngnrmm_map.validate.noise import concentrated_in

    soils = np.array(["A"] * 4 + ["B"] * 3 + ["C"] * 3)
    ok = np.ones(10, bool)
    got = concentrated_in(np.array([6.0] * 4 + [1.0] * 6), ok, soils)
    assert got == {"soil": "A", "chi2": 24.0, "rows": 4}
    assert concentrated_in(np.ones(10), ok, soils) is None
    # A holds 8 of 14 (57 %) but 2 per row against 1 per row: exactly twice, carries it; 1.9 per row does not
    assert concentrated_in(np.array([2.0] * 4 + [1.0] * 6), ok, soils)["soil"] == "A"
    assert concentrated_in(np.array([1.9] * 4 + [1.0] * 6), ok, soils) is None
    assert concentrated_in(np.array([6.0] * 4 + [1.0] * 6), ok, np.array(["A"] * 10)) is None
    assert concentrated_in(np.array([6.0] * 4 + [1.0] * 6), ok, None) is None
    # an explicit parameter set (soil_ids joins its values with "|") is named without a table's "|"
    sets = np.array(["|0.9|12.0"] * 4 + ["|0.7|25.0"] * 6)
    assert concentrated_in(np.array([6.0] * 4 + [1.0] * 6), ok, sets)["soil"] == "0.9 / 12.0"


def test_an_effect_in_one_soil_shows_where_the_misfit_is():
    """The pass effect in the CL rows only (``one_soil``, seed 8): the baseline's sinkage misfit
    is carried by CL, and the finding's text says so; drawbar pull, within its noise, names no
    soil."""
    db = sm_db()
    r, _ = validate_frame(sm.make_class("one_soil", 8, db), db=db, n_perm=99, n_boot=0, seed=8)
    c = r["noise"]["sinkage_m"]["concentrated_in"]
    assert r["noise"]["sinkage_m"]["exceeds"] and c["soil"] == "CL" and c["rows"] < 60, c
    assert not r["noise"]["drawbar_pull_N"]["exceeds"] and r["noise"]["drawbar_pull_N"]["concentrated_in"] is None
    assert "most of it in soil CL" in r["finding"]["summary"], r["finding"]["summary"]
