"""Vehicle as a sensor: the seed's identities, round trips, the CDT table, database rows in a run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from scipy.optimize import brentq

from ngnrmm_map.cli.main import cli
from ngnrmm_map.config import GRAVITY, load_run, load_vehicle
from ngnrmm_map.identify import FitError, identify_frame
from ngnrmm_map.identify.vehicle_sensor import (RunningGear, exponent_from_rut, identify, identify_samples,
                                                implied_contact_length, implied_rigid_radius,
                                                mean_contact_pressure, modulus_from_rut, mu_soil_coast_down,
                                                mu_soil_from_power, sample_normal)
from ngnrmm_map.physics.solvers import solve_sinkage
from ngnrmm_map.physics.wheel import compaction_resistance_coef, contact_length
from ngnrmm_map.pipeline import run_pipeline
from ngnrmm_map.soil.database import SoilDatabase

from conftest import REPO, make_theatre

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CDT = SHARED / "literature" / "cdt_motion_resistance_rut_2018.csv"
VEH = load_vehicle(REPO / "configs" / "vehicles" / "light_utility_4x4.yaml")
GEAR = RunningGear.from_vehicle(VEH)


def _run(*args):
    return CliRunner().invoke(cli, list(map(str, args)), catch_exceptions=False)


def _vehicle_on(k_kN, n):
    """Sinkage and vehicle MR coefficient of the light 4x4 on p = k z^n, from the wheel model."""
    k = np.asarray(k_kN, float) * 1e3
    z, _ = solve_sinkage(VEH.wheel_load_N, VEH.wheel.width_m, VEH.wheel.radius_m, VEH.wheel.tire_deflection_m, k, n)
    mu = compaction_resistance_coef(z, VEH.wheel_load_N, VEH.wheel.width_m, k, n, k, n, np.inf) / VEH.n_axles
    return z, mu


# --------------------------------------------------------------------------- identities
def test_identities_hand_numbers():
    # n = z/(N L mu) - 1 = 0.1/(2 x 0.25 x 0.1) - 1 = 1
    assert exponent_from_rut(0.1, 0.1, 0.25, 2) == pytest.approx(1.0)
    # k = W/(2 N b L z^n) = 20 kN/(4 x 0.2 x 0.25 x 0.1) = 1000 kN/m^3
    assert modulus_from_rut(20e3, 0.1, 1.0, 0.25, 2, 0.2) == pytest.approx(1000.0)
    # pmax = W/(2 N b L) = 20 kN/(4 x 0.2 x 0.25) = 100 kPa; and k z^n equals it
    assert mean_contact_pressure(20e3, 0.25, 2, 0.2) == pytest.approx(100.0)
    # coast-down: 10^2/(2 x 9.80665 x 100) - 0.02 = 0.0509858 - 0.02
    assert mu_soil_coast_down(10.0, 100.0, 0.02) == pytest.approx(0.0309858, abs=1e-7)
    # power: 20 kW/(20 kN x 5 m/s) = 0.2
    assert mu_soil_from_power(20e3, 20e3, 5.0) == pytest.approx(0.2)
    # L = 0.1/(2 x 0.1 x 2) = 0.25; R with sqrt(2 R z - z^2) = 0.16 at z 0.04: (0.0256 + 0.0016)/0.08 = 0.34
    assert implied_contact_length(0.1, 0.1, 1.0, 2) == pytest.approx(0.25)
    assert implied_rigid_radius(0.04, 0.16) == pytest.approx(0.34)


def test_seed_identity_round_trip():
    """Soils k 300-3000 kN/m^(n+2), n 0.5-1.5: the wheel model gives sinkage and MR; the identities
    give back each soil's n and k (measured rut depths, contact length per sample) to 1e-6."""
    k = np.array([300.0, 800.0, 1500.0, 3000.0, 600.0])
    n = np.array([0.5, 0.8, 1.0, 1.5, 1.2])
    z, mu = _vehicle_on(k, n)
    s = identify_samples(mu, z, GEAR, "measured")
    np.testing.assert_allclose(s["n"], n, rtol=1e-6)
    np.testing.assert_allclose(s["k_kN_m_n2"], k, rtol=1e-6)


def test_constant_and_correlated_spreads():
    """MR samples with cv 10 % at a 0.1 m rut. Constant RD: std(n) ~ (n + 1) cv (linearised, +-5 %);
    correlated RD with L at the mean rut: n exactly constant, std(k)/k ~ n cv (+-10 %)."""
    mu = sample_normal(0.1, 0.01, 40000, seed=2)
    z = np.full(mu.shape, 0.1)
    r = identify(mu, z, GEAR)
    c, k = r["constant_rut_depth"], r["correlated_rut_depth"]
    L = float(contact_length(0.1, GEAR.radius_m, GEAR.deflection_m))
    n0 = 0.1 / (2 * L * mu.mean()) - 1          # n at the samples' mean MR
    assert c["n_std"] == pytest.approx((n0 + 1) * 0.1, rel=0.05)
    assert k["n_std"] == 0.0 and k["n_mean"] == pytest.approx(n0, rel=1e-9)
    assert k["k_kN_m_n2_std"] / k["k_kN_m_n2_mean"] == pytest.approx(n0 * 0.1, rel=0.1)
    # both pass through the vehicle's mean contact pressure at the mean rut
    assert k["k_law_kN_m_n2"] * 0.1 ** k["n_mean"] == pytest.approx(k["pmax_kPa"])
    assert k["pmax_kPa"] == pytest.approx(VEH.weight_N / (4 * VEH.wheel.width_m * L) / 1e3)


def test_sample_normal_truncated_and_seeded():
    a = sample_normal(0.05, 0.01, 5000, seed=7)
    assert np.array_equal(a, sample_normal(0.05, 0.01, 5000, seed=7))
    assert a.min() >= 0.02 - 1e-12 and a.max() <= 0.08 + 1e-12
    assert a.mean() == pytest.approx(0.05, abs=5e-4) and a.std() == pytest.approx(0.01 * 0.986, rel=0.05)


# --------------------------------------------------------------------------- tables
def test_coast_down_and_power_tables():
    """Coast-downs: pavement rows give mu_vehicle = V^2/(2 g d); soil rows mu_soil = V^2/(2 g d) -
    mu_vehicle. Wheel power rows: P/(W v). Both recover the wheel model's n and k (measured)."""
    k = np.array([500.0, 700.0, 900.0])
    z, mu = _vehicle_on(k, 1.0)
    v0 = np.array([8.0, 9.0, 10.0])
    mv = 0.025
    rows = [{"run": "p1", "surface": "pavement", "coast_initial_speed_mps": 12.0,
             "coast_distance_m": 144.0 / (2 * GRAVITY * mv), "rut_depth_m": np.nan}]
    rows += [{"run": f"s{i}", "surface": "soil", "coast_initial_speed_mps": v0[i],
              "coast_distance_m": v0[i] ** 2 / (2 * GRAVITY * (mu[i] + mv)), "rut_depth_m": z[i]} for i in range(3)]
    res, _ = identify_frame(pd.DataFrame(rows), vehicle="light_utility_4x4")
    assert res["mu_vehicle"]["value"] == pytest.approx(mv, rel=1e-9)
    assert res["mu_soil_mean"] == pytest.approx(mu.mean(), rel=1e-9)
    assert res["measured_rut_depth"]["n_mean"] == pytest.approx(1.0, abs=1e-6)
    v = 5.0
    pw = pd.DataFrame({"run": ["a", "b", "c"], "rut_depth_m": z, "wheel_power_W": mu * VEH.weight_N * v,
                       "ground_speed_mps": v})
    res, _ = identify_frame(pw, vehicle="light_utility_4x4")
    assert res["mu_sources"] == {"wheel_power": 3}
    assert res["mu_soil_mean"] == pytest.approx(mu.mean(), rel=1e-9)
    # the vehicle by columns instead of --vehicle gives the same result
    cols = pw.assign(vehicle_weight_N=VEH.weight_N, n_axles=2, wheel_radius_m=0.33, wheel_width_m=0.22,
                     tire_deflection_m=0.015)
    res2, _ = identify_frame(cols)
    assert res2["correlated_rut_depth"]["n_mean"] == pytest.approx(res["correlated_rut_depth"]["n_mean"], rel=1e-12)


def test_identify_errors():
    df = pd.DataFrame({"run": [1, 2], "rut_depth_m": [0.05, 0.06], "mr_coef": [0.05, 0.06]})
    with pytest.raises(FitError, match="vehicle is not given"):
        identify_frame(df, source="runs.csv")
    with pytest.raises(FitError, match="column 'rut_depth_m'"):
        identify_frame(df.drop(columns=["rut_depth_m"]), vehicle="light_utility_4x4", source="runs.csv")
    with pytest.raises(FitError, match="no motion resistance"):
        identify_frame(df.drop(columns=["mr_coef"]), vehicle="light_utility_4x4")
    with pytest.raises(FitError, match=r"column 'mr_coef'.*outside the physical range \[0, 2\] at row 2"):
        identify_frame(df.assign(mr_coef=[0.05, -0.01]), vehicle="light_utility_4x4")
    coast = pd.DataFrame({"run": [1], "rut_depth_m": [0.05], "coast_initial_speed_mps": [8.0],
                          "coast_distance_m": [60.0]})
    with pytest.raises(FitError, match="mu_vehicle"):
        identify_frame(coast.assign(vehicle_weight_N=15000.0, n_axles=2, wheel_radius_m=0.33, wheel_width_m=0.22,
                                    tire_deflection_m=0.0))


# --------------------------------------------------------------------------- the CDT table
#: The assumption that reproduces the seed's table (docs/identification.md): N = 2, b = 0.22 m,
#: a rigid-wheel contact chord with R = 0.45 m (delta = 0), W = 41.7 kN.
CDT_OPTS = ["--vehicle", "light_utility_4x4", "--weight-n", "41700", "--wheel-radius", "0.45",
            "--tire-deflection", "0"]


@pytest.mark.skipif(not CDT.exists(), reason="shared literature data not present")
def test_cdt_table_implies_the_contact_radius():
    """Without any sampling: the table's own (z, mu, n) of the correlated rows DB19 and DB13 imply
    (N = 2) a contact length whose rigid-wheel radius is 0.45 m (+-0.01), not the 0.33 m tire; the
    pmax column's ratios (weight-free) imply the same radius."""
    t = pd.read_csv(CDT)
    cor = t[t["rut_depth_assumption"] == "correlated"].set_index("test_set")
    for ts in ("DB19-RR", "DB13-RR"):
        r = cor.loc[ts]
        L = implied_contact_length(r["rut_depth_mean_m"], r["mr_coef_mean"], r["n_mean"], 2)
        assert implied_rigid_radius(r["rut_depth_mean_m"], L) == pytest.approx(0.45, abs=0.01)
    # pmax = W/(2 N b L) for one vehicle, so pmax_13 / pmax_i = L_i / L_13 with L = sqrt(2 R z - z^2):
    # solved for R, the DB24/DB13 ratio (255/141) gives 0.450 m, DB19/DB13 (255/167) 0.465 m
    pm = t.drop_duplicates("test_set").set_index("test_set")

    def radius_from_ratio(ts):
        z1, z2 = pm.loc[ts, "rut_depth_mean_m"], pm.loc["DB13-RR", "rut_depth_mean_m"]
        target = pm.loc["DB13-RR", "pmax_kPa"] / pm.loc[ts, "pmax_kPa"]
        return brentq(lambda R: np.sqrt(2 * R * z1 - z1 ** 2) / np.sqrt(2 * R * z2 - z2 ** 2) - target, 0.16, 5.0)

    assert radius_from_ratio("DB24-RR") == pytest.approx(0.45, abs=0.01)
    assert radius_from_ratio("DB19-RR") == pytest.approx(0.45, abs=0.025)


@pytest.mark.skipif(not CDT.exists(), reason="shared literature data not present")
def test_cdt_reproduction(tmp_path):
    """identify on the seed's table with the reproducing assumption. Tolerances: pmax 1 %; mean n
    0.02 (constant) and 0.01 (correlated); std n 0.04; correlated k 3 % and its std 10 %.
    DB24's correlated row is not consistent with its constant row under any one contact
    length (docs/identification.md) and is not checked."""
    out = tmp_path / "cdt.json"
    r = _run("identify", CDT, *CDT_OPTS, "--json", out)
    assert r.exit_code == 0, r.output
    d = json.loads(out.read_text())
    got = {g["group"]: g for g in d["groups"]}
    t = pd.read_csv(CDT)
    for _, row in t.iterrows():
        g = got[row["test_set"]]
        assert g["pmax_kPa"] == pytest.approx(row["pmax_kPa"], rel=0.01)
        a = g[f"{row['rut_depth_assumption']}_rut_depth"]
        if row["rut_depth_assumption"] == "constant":
            assert a["n_mean"] == pytest.approx(row["n_mean"], abs=0.02)
            assert a["n_std"] == pytest.approx(row["n_std"], abs=0.04)
        elif row["test_set"] != "DB24-RR":
            assert a["n_mean"] == pytest.approx(row["n_mean"], abs=0.01)
            assert a["k_kN_m_n2_mean"] == pytest.approx(row["k_kN_m_n2_mean"], rel=0.03)
            assert a["k_kN_m_n2_std"] == pytest.approx(row["k_kN_m_n2_std"], rel=0.10)
    # the constant-RD k of DB19 is the sample mean, that of DB13 the median (docs)
    assert got["DB19-RR"]["constant_rut_depth"]["k_kN_m_n2_mean"] == pytest.approx(407, rel=0.03)
    assert got["DB13-RR"]["constant_rut_depth"]["k_kN_m_n2_median"] == pytest.approx(19187, rel=0.03)


# --------------------------------------------------------------------------- rows into a run
def test_rows_append_to_database_and_run(tmp_path):
    """Rows of both commands (SP from plates + shear, CL from vehicle runs) appended to a copy of
    the committed database load, are returned by lookup at their own saturation, and a run of
    the tiny theatre on that database completes."""
    ex = REPO / "examples" / "identify"
    a, b = tmp_path / "bev_rows.csv", tmp_path / "veh_rows.csv"
    r = _run("fit-bevameter", ex / "plates.csv", "--shear", ex / "shear.csv", "--json", tmp_path / "bev.json",
             "--db-rows", a, "--uscs", "SP", "--moisture-pct", "3", "--dry-density", "1.5", "--bootstrap", "100")
    assert r.exit_code == 0, r.output
    r = _run("identify", ex / "vehicle_runs.csv", "--vehicle", "light_utility_4x4", "--json", tmp_path / "veh.json",
             "--db-rows", b, "--uscs", "CL", "--moisture-pct", "25", "--dry-density", "1.35")
    assert r.exit_code == 0, r.output
    db_path = tmp_path / "st_database.csv"
    text = (REPO / "configs" / "st_database.csv").read_text()
    for rows in (a, b):
        text += "".join(rows.read_text().splitlines(keepends=True)[1:])
    db_path.write_text(text)
    db = SoilDatabase.from_csv(db_path)
    for rows, code in ((a, 6), (b, 10)):
        row = pd.read_csv(rows).iloc[0]
        out = db.lookup([code], [row["state_saturation"]])
        assert out["n"][0] == pytest.approx(row["n"], rel=1e-9)
        assert out["kphi"][0] == pytest.approx(row["kphi_kN_m_n2"], rel=1e-8)
        assert out["pmax"][0] == pytest.approx(row["pmax_kPa"], rel=1e-8)
    bev = json.loads((tmp_path / "bev.json").read_text())
    assert db.lookup([6], [pd.read_csv(a)["state_saturation"][0]])["phi_ss"][0] == pytest.approx(bev["shear"]["phi_deg"])
    cfg = make_theatre(tmp_path / "theatre", overrides={"database": str(db_path)})
    m = run_pipeline(load_run(cfg), progress=False)
    assert m["summary"]["valid_cells"] > 0


def test_cli_identify_summary_and_rows(tmp_path):
    """A summary table (mean, std of MR per test set) runs through the CLI; the correlated rows'
    law passes through the vehicle's mean contact pressure at the mean rut depth."""
    src = tmp_path / "summary.csv"
    pd.DataFrame({"test_set": ["A", "B"], "mr_coef_mean": [0.08, 0.12], "mr_coef_std": [0.01, 0.015],
                  "rut_depth_mean_m": [0.08, 0.12], "uscs": ["CL", "CL"], "moisture_pct": [22.0, 30.0],
                  "dry_density_g_cm3": [1.3, 1.3]}).to_csv(src, index=False)
    out, rows = tmp_path / "o.json", tmp_path / "rows.csv"
    r = _run("identify", src, "--vehicle", "light_utility_4x4", "--json", out, "--db-rows", rows, "--samples", "5000")
    assert r.exit_code == 0, r.output
    d = json.loads(out.read_text())
    assert {"constant_rut_depth", "correlated_rut_depth", "mu_soil_mean", "mu_soil_std", "groups"} <= set(d)
    for key in ("n_mean", "n_std", "k_kN_m_n2_mean", "k_kN_m_n2_std"):
        assert key in d["constant_rut_depth"] and key in d["correlated_rut_depth"]
    t = pd.read_csv(rows)
    assert list(t["test_set"]) == ["A", "B"] and (t["kc_kN_m_n1"] == 0).all()
    for (_, row), g in zip(t.iterrows(), d["groups"]):
        assert row["kphi_kN_m_n2"] * g["rut_depth_mean_m"] ** row["n"] == pytest.approx(row["pmax_kPa"], rel=1e-8)
        assert "soil-soil shear" in row["borrowed_from"] and "FLAG" in row["notes"]
    r = _run("identify", src, "--json", tmp_path / "x.json")
    assert r.exit_code == 2 and "summary.csv" in r.output and "--vehicle" in r.output
