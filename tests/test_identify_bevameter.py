"""Bevameter data reduction: hand-solvable fits, synthetic round trips, CMU plate tests, CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from ngnrmm_map.cli.main import cli
from ngnrmm_map.identify import fit_bevameter_files
from ngnrmm_map.identify.bevameter import (FitError, PlateRun, detect_inflection, fit_bekker, fit_bernstein,
                                           fit_shear, reduce_plate_table, reduce_shear_table)

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CMU = SHARED / "cmu-sandbox"


def _run(*args):
    return CliRunner().invoke(cli, list(map(str, args)), catch_exceptions=False)


def _plate_frame(diameters, k_of_d, n, z0=0.0, runs_per=1, noise=0.0, scatter=0.0, seed=0, zmax=0.06, m=241):
    rng = np.random.default_rng(seed)
    rows, run = [], 0
    for d in diameters:
        for _ in range(runs_per):
            run += 1
            k = k_of_d(d) * (1 + scatter * rng.standard_normal())
            z = np.linspace(0.0, zmax, m)
            p = k * np.maximum(z - z0, 0.0) ** n
            p = p * (1 + noise * rng.standard_normal(m)) + (0.2 * rng.standard_normal(m) if noise else 0.0)
            rows.append(pd.DataFrame({"run": run, "plate_diameter_m": d, "sinkage_m": z, "pressure_kPa": p}))
    return pd.concat(rows, ignore_index=True)


# --------------------------------------------------------------------------- hand-solvable
def test_bernstein_exact_power_law():
    z = np.geomspace(1e-3, 0.05, 80)
    f = fit_bernstein(z, 800.0 * z ** 0.9, fluff="none")
    assert f.k == pytest.approx(800.0, rel=1e-10) and f.n == pytest.approx(0.9, abs=1e-12)
    assert f.rmse_kPa < 1e-9 and f.pmax_kPa == pytest.approx(800.0 * 0.05 ** 0.9)


def test_two_plate_bekker_hand_solvable():
    """Exact p = k_j z (n = 1) with k = 1200 (b 0.05 m) and 1000 kPa/m (b 0.10 m).

    By hand: kc = (1200 - 1000)/(1/0.05 - 1/0.10) = 200/10 = 20 kN/m^2, kphi = 1000 - 20/0.10 =
    800 kN/m^3. Reece with n = 1: k_j b_j = 60, 100 = k'c + k'phi b_j, so k'phi = 40/0.05 = 800,
    k'c = 60 - 800 x 0.05 = 20 (for n = 1 Reece and Bekker coincide).
    """
    z = np.linspace(0.0005, 0.04, 60)
    runs = [PlateRun("a", 0.05, z, 1200.0 * z, 0.0), PlateRun("b", 0.10, z, 1000.0 * z, 0.0)]
    r = fit_bekker(runs, n_boot=0)
    assert r["bekker"]["n"] == pytest.approx(1.0, abs=1e-10)
    assert r["bekker"]["kc_kN_m_n1"] == pytest.approx(20.0, rel=1e-8)
    assert r["bekker"]["kphi_kN_m_n2"] == pytest.approx(800.0, rel=1e-8)
    assert r["reece"]["kc_prime_kPa"] == pytest.approx(20.0, rel=1e-8)
    assert r["reece"]["kphi_prime_kN_m3"] == pytest.approx(800.0, rel=1e-8)
    assert r["bekker"]["rmse_kPa"] < 1e-9
    # a width-independent k cannot fit both plates: it lies between them, with a visible error
    assert 1000.0 < r["wong_keq"]["keq_kN_m_n2"] < 1200.0 and r["wong_keq"]["rmse_kPa"] > 1.0


def test_reece_hand_solvable_n_half():
    """n = 0.5, k = 1200 and 1000 kPa/m^0.5 at b = 0.05 and 0.10 m.

    k_j b_j^0.5 = 1200 x 0.223607 = 268.328 and 1000 x 0.316228 = 316.228; k'phi = (316.228 -
    268.328)/0.05 = 958.00 kN/m^3, k'c = 268.328 - 0.05 x 958.00 = 220.43 kPa.
    """
    z = np.linspace(0.0005, 0.04, 60)
    runs = [PlateRun("a", 0.05, z, 1200.0 * z ** 0.5, 0.0), PlateRun("b", 0.10, z, 1000.0 * z ** 0.5, 0.0)]
    r = fit_bekker(runs, n_boot=0)
    assert r["reece"]["kphi_prime_kN_m3"] == pytest.approx(958.00, abs=0.01)
    assert r["reece"]["kc_prime_kPa"] == pytest.approx(220.43, abs=0.01)
    assert r["bekker"]["kc_kN_m_n1"] == pytest.approx(20.0, rel=1e-8)


def test_shear_hand_solvable():
    """Exact Janosi-Hanamoto curves: peaks 2 + 10 tan 30 = 7.7735 and 2 + 30 tan 30 = 19.3205 kPa
    give c = 2 kPa, phi = 30 deg; K = 0.02 m is recovered from each run."""
    j = np.linspace(0.0, 0.3, 301)
    runs = [(f"r{s}", s, j, (2.0 + s * np.tan(np.radians(30.0))) * (1 - np.exp(-j / 0.02))) for s in (10.0, 30.0)]
    r = fit_shear(runs)
    assert r["c_kPa"] == pytest.approx(2.0, abs=2e-3)
    assert r["phi_deg"] == pytest.approx(30.0, abs=0.01)
    assert r["K_m"] == pytest.approx(0.02, rel=0.01)
    assert r["ci95"] is None  # two points: no residual degrees of freedom


# --------------------------------------------------------------------------- round trips
def test_round_trip_noise_and_fluff():
    """Bekker n 0.9, kc 300, kphi 2000; 3 runs per plate (k scatter 3 %), noise 1.5 % + 0.2 kPa,
    fluff offset 2 mm. Tolerances: z0 +-0.3 mm, n +-0.02, kc and kphi +-15 %, and the bootstrap
    95 % intervals contain the truth."""
    df = _plate_frame((0.10, 0.20), lambda d: 300.0 / (d / 2) + 2000.0, 0.9, z0=0.002, runs_per=3,
                      noise=0.015, scatter=0.03, seed=3)
    r = reduce_plate_table(df, n_boot=500, seed=1)
    for run in r["runs"]:
        assert run["z0_m"] == pytest.approx(0.002, abs=3e-4)
        assert run["bernstein_n"] == pytest.approx(0.9, abs=0.03)
    b = r["bekker"]
    assert b["n"] == pytest.approx(0.9, abs=0.02)
    assert b["kc_kN_m_n1"] == pytest.approx(300.0, rel=0.15)
    assert b["kphi_kN_m_n2"] == pytest.approx(2000.0, rel=0.15)
    lo, hi = b["ci95_bootstrap"]["n"]
    assert lo <= 0.9 <= hi
    lo, hi = b["ci95_bootstrap"]["kphi_kN_m_n2"]
    assert lo <= 2000.0 <= hi
    assert r["fluff"]["runs_with_offset"] == 6
    assert r["pmax_kPa"] == pytest.approx(max(run["pmax_kPa"] for run in r["runs"]))
    # the spread over repeated runs reflects the 3 % k scatter (std of k within a size > 0.5 %)
    for s in r["spread_by_size"]:
        assert s["bernstein_k_kPa_m_n"]["std"] / s["bernstein_k_kPa_m_n"]["mean"] > 0.005


def test_fluff_offset_matters():
    """Without the offset the same curve fits worse and n is biased upward (the curve looks
    steeper in ln z when the dead zone is counted as sinkage)."""
    z = np.linspace(0.0, 0.05, 201)
    p = 3000.0 * np.maximum(z - 0.003, 0.0) ** 0.8
    with_off = fit_bernstein(z, p, fluff="auto")
    without = fit_bernstein(z, p, fluff="none")
    assert with_off.z0_m == pytest.approx(0.003, abs=1e-4)
    assert with_off.n == pytest.approx(0.8, abs=0.01)
    assert without.n > 0.85 and without.rmse_kPa > 5 * with_off.rmse_kPa
    assert "subtracted" in with_off.fluff["action"]


def test_auto_fluff_keeps_zero_offset_on_clean_data():
    z = np.linspace(0.0, 0.05, 201)
    f = fit_bernstein(z, 3000.0 * z ** 0.8, fluff="auto")
    assert f.z0_m == 0.0 and "no offset" in f.fluff["action"]


def _kinked(z, zb=0.02, n1=1.5, n2=0.6, k1=2.0e5):
    pb = k1 * zb ** n1
    return np.where(z < zb, k1 * z ** n1, pb * (z / zb) ** n2)


def test_inflection_detected_branches_and_pmax():
    """Regime B (n 1.5) to C (n 0.6) at z = 20 mm, p = 2e5 x 0.02^1.5 = 565.7 kPa."""
    z = np.geomspace(5e-4, 0.08, 300)
    p = _kinked(z)
    inf = detect_inflection(z, p)
    assert inf["detected"]
    assert inf["n_below"] == pytest.approx(1.5, abs=0.1) and inf["n_above"] == pytest.approx(0.6, abs=0.1)
    assert inf["z_m"] == pytest.approx(0.02, rel=0.25)
    f = fit_bernstein(z, p, fluff="none")
    br = f.inflection["branches"]
    assert br["below"]["n"] == pytest.approx(1.5, abs=0.1) and br["above"]["n"] == pytest.approx(0.6, abs=0.1)
    # restricting the fit to the lower regime (below the inflection pressure) recovers it
    low = fit_bernstein(z, p, fluff="none", pmax_kPa=500.0)
    assert low.n == pytest.approx(1.5, abs=1e-6) and low.pmax_kPa <= 500.0
    assert not low.inflection["detected"]
    assert not detect_inflection(z, 1e4 * z ** 1.1)["detected"]


def test_shear_round_trip_with_noise():
    """c 2 kPa, phi 30 deg, K 0.02 m at 10, 25, 40 kPa, two runs each, noise 0.15 kPa:
    c +-0.4 kPa, phi +-1 deg, K +-15 %."""
    rng = np.random.default_rng(5)
    rows = []
    run = 0
    for s in (10.0, 25.0, 40.0):
        for _ in range(2):
            run += 1
            j = np.linspace(0, 0.15, 151)
            tau = (2.0 + s * np.tan(np.radians(30))) * (1 - np.exp(-j / 0.02)) + 0.15 * rng.standard_normal(151)
            rows.append(pd.DataFrame({"run": run, "normal_pressure_kPa": s, "shear_displacement_m": j,
                                      "shear_stress_kPa": tau}))
    r = reduce_shear_table(pd.concat(rows))
    assert r["c_kPa"] == pytest.approx(2.0, abs=0.4)
    assert r["phi_deg"] == pytest.approx(30.0, abs=1.0)
    assert r["K_m"] == pytest.approx(0.02, rel=0.15)
    assert r["ci95"]["phi_deg"][0] < r["phi_deg"] < r["ci95"]["phi_deg"][1]


def test_shear_humped_curve_uses_measured_peak():
    """A brittle curve: Janosi-Hanamoto rise (K 5 mm) to about A = 2 + sigma tan 30 deg by
    j = 30 mm (A (1 - e^-6) = 0.9975 A), then a fall to 0.8 A by 80 mm. The peaks, not the
    residual stresses, make the envelope: c 2 kPa +-0.1, phi 30 deg +-0.3."""
    j = np.linspace(0.0, 0.12, 241)
    runs = []
    for s in (10.0, 30.0):
        A = 2.0 + s * np.tan(np.radians(30.0))
        runs.append((f"r{s}", s, j, A * (1 - np.exp(-j / 0.005)) * (1 - 0.2 * np.clip((j - 0.03) / 0.05, 0, 1))))
    r = fit_shear(runs)
    assert all("measured peak" in x["peak_from"] for x in r["runs"])
    assert r["c_kPa"] == pytest.approx(2.0, abs=0.1) and r["phi_deg"] == pytest.approx(30.0, abs=0.3)
    assert r["K_m"] == pytest.approx(0.005, rel=0.2)


def test_rectangular_plates_use_smaller_side():
    df = _plate_frame((0.10, 0.20), lambda w: 100.0 / w + 900.0, 1.0)
    df = df.rename(columns={"plate_diameter_m": "plate_width_m"})
    df["plate_length_m"] = 0.5
    r = reduce_plate_table(df, n_boot=0)
    assert [s["b_m"] for s in r["sizes"]] == [0.10, 0.20]
    assert r["bekker"]["kc_kN_m_n1"] == pytest.approx(100.0, rel=1e-6)
    assert r["runs"][0]["plate_width_m"] == 0.10 and r["runs"][0]["plate_diameter_m"] is None


# --------------------------------------------------------------------------- real plate tests
@pytest.mark.skipif(not (CMU / "plate_tests.csv").exists(), reason="shared CMU data not present")
def test_cmu_plate_tests():
    """Per-run n and k against the independent least-squares fits of plate_fits.csv (an
    unweighted fit of the pressures): our weighted log fit differs only by its weighting, so
    n agrees to 0.04 and k to 15 %; the per-run laws reproduce the curves to < 1 kPa RMSE
    (2 % of pmax); the common-n Bekker law is worse than per-run laws but better than one
    width-independent k."""
    df = pd.read_csv(CMU / "plate_tests.csv")
    ref = pd.read_csv(CMU / "plate_fits.csv")
    ref = ref[ref["sinkage_column"] == "sinkage_m"].set_index("run")
    r = reduce_plate_table(df, n_boot=300)
    assert len(r["runs"]) == 9 and len(r["sizes"]) == 3
    for run in r["runs"]:
        rr = ref.loc[int(run["run"])]
        assert run["bernstein_n"] == pytest.approx(rr["n"], abs=0.04)
        assert abs(np.log(run["bernstein_k_kPa_m_n"] / rr["k_kPa_per_m_n"])) < 0.15
        assert run["rmse_kPa"] < 1.0
        assert run["pmax_kPa"] == pytest.approx(rr["pressure_max_kPa"], abs=0.01)
        assert run["b_m"] == pytest.approx(rr["plate_diameter_m"] / 2)
    assert r["bernstein_rmse_kPa"] < r["bekker"]["rmse_kPa"] < r["wong_keq"]["rmse_kPa"]
    assert 1.35 < r["bekker"]["n"] < 1.55
    assert r["pmax_kPa"] == pytest.approx(ref["pressure_max_kPa"].max(), abs=0.01)


# --------------------------------------------------------------------------- errors and CLI
def test_errors_name_file_column_problem(tmp_path):
    one = _plate_frame((0.1,), lambda d: 1000.0, 1.0, runs_per=2)
    f = tmp_path / "one.csv"
    one.to_csv(f, index=False)
    # one plate size: the per-run and common fits, Bekker's kc and kphi not identifiable (null, with why)
    res, _, _ = fit_bevameter_files(f, n_boot=0)
    assert res["bekker"]["kc_kN_m_n1"] is None and "one plate size" in res["bekker"]["not_identifiable"]
    bad = one.drop(columns=["pressure_kPa"])
    bad.to_csv(f, index=False)
    with pytest.raises(FitError, match="column 'pressure_kPa'.*missing"):
        fit_bevameter_files(f)
    neg = _plate_frame((0.1, 0.2), lambda d: 1000.0, 1.0)
    neg["pressure_kPa"] = -neg["pressure_kPa"] - 1.0
    neg.to_csv(f, index=False)
    with pytest.raises(FitError, match="no positive pressures"):
        fit_bevameter_files(f)
    with pytest.raises(FitError, match="not found"):
        fit_bevameter_files(tmp_path / "absent.csv")


def test_cli_fit_bevameter(tmp_path):
    plates = tmp_path / "plates.csv"
    _plate_frame((0.10, 0.20), lambda d: 300.0 / (d / 2) + 2000.0, 0.9, z0=0.002, runs_per=2,
                 noise=0.01, scatter=0.02).to_csv(plates, index=False)
    shear = tmp_path / "shear.csv"
    j = np.linspace(0, 0.1, 101)
    pd.concat([pd.DataFrame({"run": i, "normal_pressure_kPa": s, "shear_displacement_m": j,
                             "shear_stress_kPa": (1.5 + s * np.tan(np.radians(32))) * (1 - np.exp(-j / 0.015))})
               for i, s in enumerate((10.0, 20.0, 40.0))]).to_csv(shear, index=False)
    out, rows = tmp_path / "fit.json", tmp_path / "rows.csv"
    r = _run("fit-bevameter", plates, "--shear", shear, "--json", out, "--db-rows", rows, "--uscs", "SM",
             "--moisture-pct", "12", "--dry-density", "1.5", "--bootstrap", "200")
    assert r.exit_code == 0, r.output
    d = json.loads(out.read_text())
    for run in d["runs"]:
        assert {"run", "plate_diameter_m", "bernstein_k_kPa_m_n", "bernstein_n", "rmse_kPa"} <= set(run)
    assert {"n", "kc_kN_m_n1", "kphi_kN_m_n2", "rmse_kPa"} <= set(d["bekker"])
    assert "reece" in d and d["pmax_kPa"] > 0
    assert d["shear"]["phi_deg"] == pytest.approx(32.0, abs=0.1) and d["shear"]["K_m"] == pytest.approx(0.015, rel=0.02)
    row = pd.read_csv(rows).iloc[0]
    assert row["uscs"] == "SM" and row["status"] == "measured" and row["class_assignment"] == "stated"
    assert row["n"] == pytest.approx(d["bekker"]["n"]) and row["kc_kN_m_n1"] == pytest.approx(d["bekker"]["kc_kN_m_n1"])
    assert row["phi_ss_deg"] == pytest.approx(d["shear"]["phi_deg"]) and row["pmax_kPa"] == pytest.approx(d["pmax_kPa"])
    assert "rubber-soil shear" in row["borrowed_from"] and "soil-soil" not in row["borrowed_from"]
    # outputs exist: a second run refuses without --overwrite
    r = _run("fit-bevameter", plates, "--json", out)
    assert r.exit_code == 2 and "--overwrite" in r.output


def test_cli_errors_exit_2(tmp_path):
    one = tmp_path / "one.csv"
    _plate_frame((0.1,), lambda d: 1000.0, 1.0).to_csv(one, index=False)
    r = _run("fit-bevameter", one, "--json", tmp_path / "o1.json")
    assert r.exit_code == 0 and "kc n/a" in r.output
    plates = tmp_path / "p.csv"
    _plate_frame((0.1, 0.2), lambda d: 100.0 / d + 900.0, 1.0).to_csv(plates, index=False)
    shear = tmp_path / "s.csv"
    j = np.linspace(0, 0.1, 50)
    pd.DataFrame({"run": 1, "normal_pressure_kPa": 10.0, "shear_displacement_m": j,
                  "shear_stress_kPa": 5 * (1 - np.exp(-j / 0.01))}).to_csv(shear, index=False)
    r = _run("fit-bevameter", plates, "--shear", shear, "--json", tmp_path / "o.json")
    assert r.exit_code == 2 and "s.csv" in r.output and "normal_pressure_kPa" in r.output
    r = _run("fit-bevameter", plates, "--json", tmp_path / "o.json", "--db-rows", tmp_path / "r.csv")
    assert r.exit_code == 2 and "--uscs" in r.output
    assert not (tmp_path / "o.json").exists()


def test_negative_or_constant_sinkage_is_named(tmp_path):
    """A negative sinkage is an error naming the column and rows (it was dropped without a word);
    a run whose plate never sinks is not fitted, with the reason (it gave n = -1 +- 4e5)."""
    f = tmp_path / "plates.csv"
    neg = _plate_frame((0.1, 0.2), lambda d: 1000.0, 1.0)
    neg.loc[3, "sinkage_m"] = -0.002
    neg.to_csv(f, index=False)
    with pytest.raises(FitError, match=r"negative sinkage.*row 4.*-0.002") as e:
        fit_bevameter_files(f)
    assert "sinkage_m" in str(e.value)
    flat = _plate_frame((0.1, 0.2), lambda d: 1000.0, 1.0, runs_per=2)
    first = flat["run"] == flat["run"].iloc[0]
    flat.loc[first, "sinkage_m"] = 0.01
    flat.to_csv(f, index=False)
    res, _, _ = fit_bevameter_files(f, n_boot=0)
    bad = [r for r in res["runs"] if not r["fitted"]]
    assert len(bad) == 1 and "distinct sinkage" in bad[0]["reason"] and bad[0]["bernstein_n"] is None
