"""fit-bevameter on one plate size, groups, failure peaks and plateaus, fluff-offset objections,
the size dependence of n; and the Bendix 1968 load-penetration tests (shared data)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from ngnrmm_map.cli.main import cli
from ngnrmm_map.identify import fit_bevameter_files
from ngnrmm_map.identify.bevameter import (PlateRun, detect_failure, fit_bekker, fit_bernstein,
                                           fluff_offset_objection, reduce_plate_table)

REPO = Path(__file__).resolve().parents[1]
BENDIX = REPO.parent / "shared" / "data" / "bendix-1968"
PLATES = BENDIX / "plate_tests.csv"
needs_bendix = pytest.mark.skipif(not PLATES.exists(), reason="shared Bendix data not present")


def _run(*args):
    return CliRunner().invoke(cli, list(map(str, args)), catch_exceptions=False)


def _frame(runs):
    """Plate table from (run, diameter [m], z array, p array[, group]) tuples."""
    return pd.concat([pd.DataFrame({"run": r[0], "plate_diameter_m": r[1], "sinkage_m": r[2], "pressure_kPa": r[3],
                                    **({"group": r[4]} if len(r) > 4 else {})}) for r in runs], ignore_index=True)


Z = np.linspace(0.0005, 0.06, 120)   # 0.5 mm steps


def _peaked(z=Z, k=5000.0, n=0.6, zp=0.02, drop=0.12):
    """p = k z^n up to the grid point zp, then a dip of ``drop`` over 30 mm, then a rise (punching)."""
    zp = float(z[np.argmin(np.abs(z - zp))])
    pp = k * zp ** n
    tail = pp * (1 - drop * np.sin(np.pi * np.clip((z - zp) / 0.03, 0, 1))) + 2e4 * np.maximum(z - zp - 0.03, 0) ** 1.2
    return np.where(z <= zp, k * z ** n, tail), zp, pp


# --------------------------------------------------------------------------- failure
def test_load_peak_found_and_law_fitted_below_it():
    """The law below a known peak is recovered exactly (k 5000, n 0.6 to 1e-9); the peak is the
    run's pmax (5000 x 0.02^0.6 = 478.18 kPa) and the drop is the dip's 12 %. Fitting through the
    dip instead biases n by more than 0.3."""
    p, zp, pp = _peaked()
    assert pp == pytest.approx(478.176, abs=1e-3)
    f = fit_bernstein(Z, p)
    assert f.failure["kind"] == "peak" and f.failure["cut"]
    assert f.failure["z_m"] == pytest.approx(zp) and f.failure["drop_fraction"] == pytest.approx(0.12, abs=1e-3)
    assert f.pmax_kPa == pytest.approx(pp, rel=1e-12) and f.z_max_m == pytest.approx(zp)
    assert f.k == pytest.approx(5000.0, rel=1e-9) and f.n == pytest.approx(0.6, abs=1e-9)
    whole = fit_bernstein(Z, p, failure="report")
    assert whole.failure["detected"] and not whole.failure["cut"] and whole.pmax_kPa > pp
    assert abs(whole.n - 0.6) > 0.3


def test_load_plateau_found_without_a_drop():
    """p = 5000 z^0.6 to 25 mm, then a near-flat stretch (log slope 0.05) to 40 mm, then p ~ z:
    no drop, so no peak; the plateau starts within two 0.5 mm steps of 25 mm, and the law
    below it is the exact one."""
    zk = 0.025
    pk = 5000 * zk ** 0.6
    p = np.where(Z <= zk, 5000 * Z ** 0.6, pk * (Z / zk) ** 0.05)
    p = np.where(Z > 1.6 * zk, pk * 1.6 ** 0.05 * (Z / (1.6 * zk)), p)
    assert np.all(np.diff(p) > 0)
    f = fit_bernstein(Z, p)
    assert f.failure["kind"] == "plateau"
    assert zk - 0.0011 <= f.failure["z_m"] <= zk
    assert f.k == pytest.approx(5000.0, rel=1e-9) and f.n == pytest.approx(0.6, abs=1e-9)


def test_no_failure_on_power_laws_with_scatter_or_relaxation():
    """Pure power laws (n 0.5 to 1.5) with 1.5 % + 0.2 kPa point scatter (seeded, 40 curves of
    241 points) show no failure; nor does a 10 % load relaxation at constant sinkage."""
    rng = np.random.default_rng(7)
    z = np.linspace(0.0, 0.06, 241)
    for _ in range(40):
        n = rng.uniform(0.5, 1.5)
        p = 10 ** rng.uniform(3, 4.5) * z ** n
        p = p * (1 + 0.015 * rng.standard_normal(z.size)) + 0.2 * rng.standard_normal(z.size)
        assert not detect_failure(z, p)["detected"], n
    zr = np.concatenate([np.linspace(0.001, 0.02, 100), np.full(20, 0.02), np.linspace(0.0201, 0.05, 100)])
    pr = 3000 * zr ** 0.9
    pr[100:120] *= np.linspace(1.0, 0.9, 20)        # relaxation at z = 20 mm
    assert not detect_failure(zr, pr)["detected"]


def test_peak_needs_a_drop_beyond_the_reading_bounds():
    """A 4 % dip is a peak with 2 kPa reading bounds, but not with 30 kPa bounds (the readings
    overlap: 4 % of ~480 kPa is 19 kPa < hypot(30, 30))."""
    p, zp, _ = _peaked(drop=0.04)
    assert detect_failure(Z, p, np.full(Z.size, 2.0))["kind"] == "peak"
    assert detect_failure(Z, p, np.full(Z.size, 30.0)).get("kind") != "peak"


# --------------------------------------------------------------------------- fluff objections
def test_fluff_objections_by_hand():
    """z = 0..5 mm, p = 0, 0.1, 0.2, 50, 100, 150 kPa: the search ends at 3 mm (first p >= 15);
    the last unloaded point (p <= 7.5 kPa) is at 2 mm, so offsets above 2.5 mm are at the bound.
    A point with p > 7.5 at z <= z0 contradicts. z = 2.4, 3, 4, 5 mm with p = 10, 50, 100, 150:
    no unloaded point, so the bound is at offsets above 1.5 mm, and a 1.2 mm offset, below every
    point, is unobserved (the first point carries 10 > 7.5 kPa)."""
    z = np.arange(6) * 1e-3
    p = np.array([0.0, 0.1, 0.2, 50.0, 100.0, 150.0])
    assert fluff_offset_objection(z, p, 0.0023, 0.003) is None
    assert fluff_offset_objection(z, p, 0.0028, 0.003).startswith("at search bound")
    assert fluff_offset_objection(z, p, 0.0, 0.003) is None
    q = p.copy(); q[1] = 20.0
    assert fluff_offset_objection(z, q, 0.0023, 0.003).startswith("contradicted by 1 point with p > 7.5 kPa")
    z2, p2 = np.array([2.4, 3.0, 4.0, 5.0]) * 1e-3, np.array([10.0, 50.0, 100.0, 150.0])
    assert fluff_offset_objection(z2, p2, 0.0012, 0.003).startswith("unobserved")
    assert fluff_offset_objection(z2, p2, 0.0016, 0.003).startswith("at search bound")


def test_fluff_free_steep_curve_rejects_offset():
    """p = 600 (1 - exp(-z/8 mm)) sampled every 2 mm from z = 0 has no dead zone; the offset
    search runs to 1.98 mm of its 2 mm range and would lower the RMSE by 32 %. auto rejects
    it (z0 = 0, reason given), fit uses it with a flag."""
    z = np.arange(0.0, 0.0601, 0.002)
    p = 600 * (1 - np.exp(-z / 0.008))
    f = fit_bernstein(z, p, failure="report")
    assert f.z0_m == 0.0 and f.fluff["offset_m"] is None
    assert f.fluff["rejected"].startswith("at search bound") and f.fluff["rmse_gain"] > 0.3
    assert f.fluff["z0_fitted_m"] == pytest.approx(0.002, abs=5e-5)
    forced = fit_bernstein(z, p, failure="report", fluff="fit")
    assert forced.z0_m > 0.0019 and forced.fluff["flag"].startswith("at search bound")


def test_true_offset_resolved_by_points_is_kept():
    """p = 3000 (z - 3 mm)^0.8 sampled every 0.5 mm: unloaded points up to 3 mm, so the offset is
    kept and recovered to 0.05 mm, n to 0.01."""
    z = np.arange(0.0, 0.05, 0.0005)
    f = fit_bernstein(z, 3000 * np.maximum(z - 0.003, 0) ** 0.8)
    assert f.fluff["rejected"] is None and f.fluff["offset_m"] == pytest.approx(0.003, abs=5e-5)
    assert f.n == pytest.approx(0.8, abs=0.01)


# --------------------------------------------------------------------------- one size, groups
def _one_size():
    z = np.linspace(0.001, 0.05, 60)
    return _frame([("a", 0.1, z, 1000 * z ** 0.8), ("b", 0.1, z, 1100 * z ** 0.8), ("c", 0.1, z[:3], 1000 * z[:3])])


def test_one_plate_size_fits_what_it_identifies():
    """Two exact runs (k 1000, 1100, n 0.8, same sinkages) of one 0.1 m plate and a 3-point run.

    Per run: k, n exact; run c is not fitted, with its reason. Common n = 0.8 exactly; with
    weights p^2 = k_r^2 z^1.6 on the same z, ln k_eq = (1000^2 ln 1000 + 1100^2 ln 1100) /
    (1000^2 + 1100^2), k_eq = 1053.5. kc, kphi (and Reece) are null with the reason."""
    r = reduce_plate_table(_one_size(), n_boot=200)
    a, b, c = r["runs"]
    assert a["bernstein_k_kPa_m_n"] == pytest.approx(1000.0, rel=1e-9) and b["bernstein_n"] == pytest.approx(0.8)
    assert not c["fitted"] and "fewer than 5 points" in c["reason"] and c["bernstein_n"] is None
    assert r["runs_not_fitted"] == {"c": c["reason"]}
    keq = np.exp((1e6 * np.log(1000) + 1.21e6 * np.log(1100)) / 2.21e6)
    assert keq == pytest.approx(1053.5, abs=0.1)
    assert r["wong_keq"]["keq_kN_m_n2"] == pytest.approx(keq, rel=1e-9)
    assert r["bekker"]["n"] == pytest.approx(0.8, abs=1e-12)
    for key in ("kc_kN_m_n1", "kphi_kN_m_n2"):
        assert r["bekker"][key] is None
    assert "one plate size" in r["bekker"]["not_identifiable"] and r["reece"]["kc_prime_kPa"] is None
    assert r["size_dependence"]["n_size_dependent"] is None
    assert r["bootstrap"]["n"]["std"] < 1e-9 and r["bootstrap"]["keq_kN_m_n2"]["std"] > 0
    assert r["bootstrap"]["kc_kN_m_n1"] is None


def test_one_plate_size_cli_and_database_row(tmp_path):
    """The CLI fits a one-size file (exit 0, n/a in the summary, a warning for the unfitted run)
    and its database row holds kc = 0, kphi = k_eq, flagged."""
    plates = tmp_path / "one.csv"
    _one_size().to_csv(plates, index=False)
    out, rows = tmp_path / "o.json", tmp_path / "rows.csv"
    r = _run("fit-bevameter", plates, "--json", out, "--db-rows", rows, "--uscs", "SM", "--moisture-pct", "12",
             "--dry-density", "1.5", "--bootstrap", "100")
    assert r.exit_code == 0, r.output
    assert "kc n/a" in r.output and "run c: not fitted" in r.output
    d = json.loads(out.read_text())
    assert d["bekker"]["kc_kN_m_n1"] is None and d["database_row_basis"]["uses"] == "wong_keq"
    row = pd.read_csv(rows).iloc[0]
    assert row["kc_kN_m_n1"] == 0.0 and row["kphi_kN_m_n2"] == pytest.approx(d["wong_keq"]["keq_kN_m_n2"])
    assert "FLAG one plate size" in row["notes"] and row["n_sets"] == 2


def test_groups_fitted_apart(tmp_path):
    """Two groups: the top level lists every run and leaves the per-soil laws null (reason in
    not_pooled); each group has its own; --group selects one; --db-rows needs --group."""
    z = np.linspace(0.001, 0.05, 60)
    df = _frame([("a", 0.1, z, 1000 * z ** 0.8, "loose"), ("b", 0.2, z, 900 * z ** 0.8, "loose"),
                 ("c", 0.1, z, 5000 * z ** 0.5, "dense")])
    plates = tmp_path / "g.csv"
    df.to_csv(plates, index=False)
    res, _, _ = fit_bevameter_files(plates, n_boot=0)
    assert [r["run"] for r in res["runs"]] == ["a", "b", "c"] and res["bekker"] is None
    assert "2 groups" in res["not_pooled"]
    loose, dense = res["groups"]
    assert loose["group"] == "loose" and loose["bekker"]["kc_kN_m_n1"] is not None
    assert dense["bekker"]["kc_kN_m_n1"] is None and dense["runs"][0]["bernstein_n"] == pytest.approx(0.5)
    one, _, _ = fit_bevameter_files(plates, group="dense", n_boot=0)
    assert one["group"] == "dense" and [r["run"] for r in one["runs"]] == ["c"]
    r = _run("fit-bevameter", plates, "--json", tmp_path / "o.json", "--db-rows", tmp_path / "r.csv", "--uscs", "SM",
             "--moisture-pct", "12", "--dry-density", "1.5")
    assert r.exit_code == 2 and "--group" in r.output
    r = _run("fit-bevameter", plates, "--json", tmp_path / "o.json", "--group", "nope")
    assert r.exit_code == 2 and "no group 'nope'" in r.output


# --------------------------------------------------------------------------- size dependence
def _two_sizes(n_a, n_b):
    z = np.linspace(0.001, 0.05, 60)
    return [PlateRun(f"a{i}", 0.05, z, 800 * z ** n, 0.0) for i, n in enumerate(n_a)] + \
           [PlateRun(f"b{i}", 0.10, z, 3000 * z ** n, 0.0) for i, n in enumerate(n_b)]


def test_size_dependence_of_n_flagged_by_hand():
    """Exact runs, n 0.50, 0.54 (b 0.05 m) and 0.90, 0.94 (b 0.10 m): within-size std
    0.04/sqrt(2) = 0.02828, limit 2 x 0.02828 x sqrt(1/2 + 1/2) = 0.05657 < 0.4: flagged, and one
    n misfits (RMSE > 1 kPa where the per-run laws are exact). n 0.5, 0.7 and 0.6, 0.8: std
    0.1414, limit 0.2828 > 0.1: not flagged."""
    dep = fit_bekker(_two_sizes((0.50, 0.54), (0.90, 0.94)), n_boot=0)["size_dependence"]
    assert dep["within_size_std_n"] == pytest.approx(0.04 / np.sqrt(2), rel=1e-6)
    (pair,) = dep["pairs"]
    assert pair["limit"] == pytest.approx(2 * 0.04 / np.sqrt(2), rel=1e-6)
    assert pair["n_difference"] == pytest.approx(0.4, abs=1e-9) and dep["n_size_dependent"]
    assert dep["lack_of_fit"]["rmse_per_run_kPa"] < 1e-9 < 1.0 < dep["lack_of_fit"]["rmse_common_n_kPa"]
    assert "n depends on the plate size" in dep["flag"]
    dep = fit_bekker(_two_sizes((0.5, 0.7), (0.6, 0.8)), n_boot=0)["size_dependence"]
    assert dep["pairs"][0]["limit"] == pytest.approx(0.2828, abs=1e-4) and dep["n_size_dependent"] is False


def test_size_dependence_needs_a_repeated_size():
    dep = fit_bekker(_two_sizes((0.5,), (0.9,)), n_boot=0)["size_dependence"]
    assert dep["n_size_dependent"] is None and "no plate size was repeated" in dep["reason"]


# --------------------------------------------------------------------------- Bendix 1968
@pytest.fixture(scope="module")
def bendix():
    res, _, warnings = fit_bevameter_files(PLATES, n_boot=300)
    return res, {r["run"]: r for r in res["runs"]}, {g["group"]: g for g in res["groups"]}, warnings


@needs_bendix
def test_bendix_every_run_fitted_per_group(bendix):
    res, runs, groups, warnings = bendix
    assert len(runs) == 10 and not res["runs_not_fitted"] and not warnings
    assert set(groups) == {"RS-dense-cylinder", "RS-loose-cylinder", "RS-loose-footpad", "RS-intermediate-footpad"}
    for r in runs.values():
        assert r["fitted"] and 0.3 < r["bernstein_n"] < 1.1 and r["bernstein_k_kPa_m_n"] > 0
    for g in ("RS-dense-cylinder", "RS-loose-footpad", "RS-intermediate-footpad"):
        assert groups[g]["bekker"]["kc_kN_m_n1"] is None and "one plate size" in groups[g]["bekker"]["not_identifiable"]
        assert groups[g]["wong_keq"]["keq_kN_m_n2"] > 0 and groups[g]["database_row_basis"]["uses"] == "wong_keq"


@needs_bendix
def test_bendix_failure_points(bendix):
    """The dense runs' failure points are data points of the file (to 0.01 mm and 0.1 kPa): load
    peaks of 24, 64A, 73 and 75 (drops 5.3, 41, 9.3 and 4.5 % to the trough), the plateau of 25
    (no drop in its points); each is the run's pmax. The loose and footpad runs have none."""
    _, runs, _, _ = bendix
    expect = {"lpt024": ("peak", 22.59, 495.6, 0.053), "lpt064a": ("peak", 17.70, 614.6, 0.413),
              "lpt073": ("peak", 11.99, 483.1, 0.093), "lpt075": ("peak", 31.75, 956.4, 0.045),
              "lpt025": ("plateau", 22.95, 546.8, None)}
    for run, (kind, z_mm, p, drop) in expect.items():
        f = runs[run]["failure"]
        assert f["kind"] == kind and f["cut"], run
        assert 1e3 * f["z_m"] == pytest.approx(z_mm, abs=0.01) and f["p_kPa"] == pytest.approx(p, abs=0.1)
        assert runs[run]["pmax_kPa"] == pytest.approx(f["p_kPa"]), run
        if drop is not None:
            assert f["drop_fraction"] == pytest.approx(drop, abs=0.001)
    for run in ("lpt052", "lpt053", "lpt095", "lpt079", "lpt089"):
        assert not runs[run]["failure"]["detected"], run


@needs_bendix
def test_bendix_no_offset_at_a_bound_unflagged(bendix):
    """Every offset used passes the objections; the dense runs' offsets are rejected with the
    reason (at the search bound, or unobserved for 25); 053 keeps its 0.43 mm dead zone, which a
    zero-load point at 0.43 mm supports."""
    _, runs, _, _ = bendix
    data = pd.read_csv(PLATES)
    for run, r in runs.items():
        fl = r["fluff"]
        if fl["offset_m"] is not None:
            sel = data[data["run"] == run]
            keep = sel["pressure_kPa"].to_numpy()[: r["n_points"]]
            z = sel["sinkage_m"].to_numpy()[: r["n_points"]]
            assert fluff_offset_objection(z, keep, fl["offset_m"], fl["search_range_m"][1]) is None
    for run in ("lpt024", "lpt064a", "lpt073", "lpt075"):
        assert runs[run]["fluff"]["rejected"].startswith("at search bound") and runs[run]["z0_m"] == 0.0
    assert runs["lpt025"]["fluff"]["rejected"].startswith("unobserved")
    assert runs["lpt053"]["fluff"]["offset_m"] == pytest.approx(0.00043, abs=2e-5)


@needs_bendix
def test_bendix_whole_curve_offsets_rejected():
    """Fitted over every point (--failure report), the offsets of 24, 25 and 75 run to the top of
    the search range (3.3, 1.1 and 6.2 mm); auto rejects them (24 and 25: points at 2.4 mm and
    0.5-0.6 mm carry 43-56 kPa below the offset), fit reproduces them with a flag."""
    res, _, _ = fit_bevameter_files(PLATES, group="RS-dense-cylinder", failure="report", n_boot=0)
    runs = {r["run"]: r for r in res["runs"]}
    for run, z0_mm, why in (("lpt024", 3.31, "contradicted by 1 point"), ("lpt025", 1.14, "contradicted by 2 points"),
                            ("lpt075", 6.24, "at search bound")):
        fl = runs[run]["fluff"]
        assert 1e3 * fl["z0_fitted_m"] == pytest.approx(z0_mm, abs=0.02) and fl["rejected"].startswith(why), run
        assert runs[run]["z0_m"] == 0.0
    forced, _, _ = fit_bevameter_files(PLATES, group="RS-dense-cylinder", failure="report", fluff="fit", n_boot=0)
    for r in forced["runs"]:
        if r["run"] in ("lpt024", "lpt025", "lpt075"):
            assert r["z0_m"] > 0 and r["fluff"]["flag"]


@needs_bendix
def test_bendix_size_dependence_of_n(bendix):
    """RS loose cylinders: 2 in runs n 0.593 and 0.450, 4 in run 0.979 (each to 0.005); kc < 0, so
    the database row uses k_eq with the common n, flagged; n is size-dependent (0.46 apart
    against a limit of 0.25) and one n fits 3 times worse than the per-run laws."""
    _, runs, groups, _ = bendix
    for run, n in (("lpt052", 0.593), ("lpt053", 0.450), ("lpt095", 0.979)):
        assert runs[run]["bernstein_n"] == pytest.approx(n, abs=0.005)
    g = groups["RS-loose-cylinder"]
    assert g["bekker"]["kc_kN_m_n1"] < 0 and g["database_row_basis"]["uses"] == "wong_keq"
    dep = g["size_dependence"]
    assert dep["n_size_dependent"] and dep["pairs"][0]["n_difference"] == pytest.approx(0.458, abs=0.005)
    assert dep["lack_of_fit"]["ratio_common_to_per_run"] > 3
    assert any("n depends on the plate size" in note for note in g["database_row_basis"]["notes"])


@needs_bendix
def test_bendix_cli_summary_with_nulls(tmp_path):
    r = _run("fit-bevameter", PLATES, "--json", tmp_path / "b.json", "--bootstrap", "50")
    assert r.exit_code == 0, r.output
    lines = [x for x in r.output.splitlines() if x.startswith("RS-")]
    assert len(lines) == 4 and "kc n/a" in r.output and "FLAG n depends on plate size" in r.output


@needs_bendix
def test_bendix_documented_numbers_reproduce():
    """docs/bendix-1968-fits.json (written by make bendix) equals a fresh run of the script."""
    spec = importlib.util.spec_from_file_location("bendix_fits", REPO / "scripts" / "bendix_fits.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    doc = json.loads((REPO / "docs" / "bendix-1968-fits.json").read_text())
    fresh = json.loads(json.dumps(mod.summarise(BENDIX, doc["bootstrap"]["n_boot"], doc["bootstrap"]["seed"])))
    doc.pop("source"); fresh.pop("source")
    _assert_close(fresh, doc)


def _assert_close(a, b, path="$"):
    """Same structure and strings; numbers equal to 1e-4 relative (the JSON keeps 6 digits)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), path
        for k in a:
            _assert_close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert b == pytest.approx(a, rel=1e-4, abs=1e-12), path
    else:
        assert a == b, path
