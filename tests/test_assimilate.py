"""``assimilate``: the log reader's errors, the segment and offset arithmetic by hand, and the loop on
a theatre with a hidden truth (tests/assim_synth.py): a wet patch found where it is, a control
(truth = prior) left alone, a mislabelled polygon named, the new folder a complete run."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import rasterio
from click.testing import CliRunner

import assim_synth as S
from ngnrmm_map.assimilate.inversion import OFFSETS, offset_posterior
from ngnrmm_map.assimilate.logs import read_logs
from ngnrmm_map.assimilate.segments import segment_ids
from ngnrmm_map.cli.main import cli
from ngnrmm_map.errors import InputError

PATCH_RC, PATCH_R, WET, DRIVES = (64, 45), 1000.0, 6.0, 6


# --------------------------------------------------------------------------- by hand
def test_offset_summary_of_a_gaussian_likelihood_is_its_mean_and_sd():
    # chi2 = ((d - 3) / 0.5)^2: the 1-sigma set is [2.5, 3.5]; chi2(0) - chi2_min = 36, so the
    # likelihood ratio gives sd = 3 / 6 = 0.5, the Gaussian's own
    chi2 = ((OFFSETS - 3.0) / 0.5)[:, None] ** 2
    mean, sd, best, cmin = offset_posterior(chi2)
    assert mean[0] == pytest.approx(3.0, abs=0.02)
    assert sd[0] == pytest.approx(0.5, abs=0.01)
    assert best[0] == 3.0 and cmin[0] == 0.0


def test_offset_summary_of_a_one_sided_likelihood_is_no_change():
    # flat for d <= 1.5 (a dry clay: no rut at any drier state), rising beyond: the data say "not
    # wetter than ~2"; the summary is 0 with the distance to the set's upper bound (2.5) as sd
    chi2 = np.where(OFFSETS <= 1.5, 0.0, (OFFSETS - 1.5) ** 2)[:, None]
    mean, sd, _, _ = offset_posterior(chi2)
    assert mean[0] == 0.0
    assert sd[0] == pytest.approx(2.5)


def test_offset_summary_of_a_flat_likelihood_weighs_nothing():
    mean, sd, _, _ = offset_posterior(np.zeros((len(OFFSETS), 1)))
    assert mean[0] == 0.0 and sd[0] == OFFSETS[-1] - OFFSETS[0]


def test_segments_break_every_segment_m_at_class_changes_and_gaps():
    x = np.arange(0.0, 200.0, 10.0)           # 20 samples, 10 m apart
    y = np.zeros_like(x)
    drive = np.array(["a"] * 20, dtype=object)
    unit = np.where(x < 120, 1, 2)            # class change at 120 m
    x[15:] += 500.0                           # a 510 m gap after the 15th sample
    seg = segment_ids(drive, x, y, unit, 50.0)
    # 0-40 m, 50-90 m, 100-110 m (class 1); 120-140 m (class 2); after the gap: 650-690 m
    assert seg.tolist() == [0] * 5 + [1] * 5 + [2] * 2 + [3] * 3 + [4] * 5


# --------------------------------------------------------------------------- the log reader
def _log(tmp_path, rows, name="log.csv"):
    p = tmp_path / name
    pd.DataFrame(rows).to_csv(p, index=False)
    return p


GOOD = {"drive_id": ["a", "a", "a"], "time_s": [0, 1, 2], "x": [1.0, 2.0, 3.0], "y": [0.0, 0.0, 0.0],
        "ground_speed_mps": [5.0, 5.0, 5.0], "mr_coef": [0.05, 0.05, 0.05], "rut_depth_m": [0.02, 0.02, 0.02]}


def test_log_with_an_unknown_column_names_file_and_column(tmp_path):
    p = _log(tmp_path, {**GOOD, "slope": [1, 2, 3]})
    with pytest.raises(InputError, match=r"layer 'slope'.*log.csv.*unknown column"):
        read_logs([p], 15000.0)


def test_log_cell_that_is_not_a_number_names_row_and_column(tmp_path):
    p = _log(tmp_path, {**GOOD, "rut_depth_m": [0.02, "deep", 0.02]})
    with pytest.raises(InputError, match=r"layer 'rut_depth_m'.*row 2"):
        read_logs([p], 15000.0)


def test_log_time_running_backwards_names_the_row(tmp_path):
    p = _log(tmp_path, {**GOOD, "time_s": [0, 5, 3]})
    with pytest.raises(InputError, match=r"layer 'time_s'.*time runs backwards at data row 3"):
        read_logs([p], 15000.0)


def test_log_standing_and_blank_samples_are_dropped_and_counted(tmp_path):
    p = _log(tmp_path, {**GOOD, "ground_speed_mps": [5.0, 0.0, 5.0], "mr_coef": [0.05, 0.05, None]})
    s = read_logs([p], 15000.0)
    assert len(s) == 1
    assert sum(s.dropped.values()) == 2


def test_wheel_power_is_mu_times_weight_times_speed(tmp_path):
    rows = {k: v for k, v in GOOD.items() if k != "mr_coef"}
    p = _log(tmp_path, {**rows, "wheel_power_W": [7500.0, 7500.0, 7500.0]})
    s = read_logs([p], 15000.0)
    # P / (W v) = 7500 / (15000 x 5) = 0.1, with the grade still in it (net False)
    assert np.allclose(s.tractive, 0.1) and not s.net.any()


# --------------------------------------------------------------------------- the loop
def _prior(tmp_path, seed, prior=None):
    from ngnrmm_map.config import load_run
    from ngnrmm_map.pipeline import run_pipeline

    prior = S.prior_layers(seed) if prior is None else prior
    cfg = S.write_theatre(tmp_path / "theatre", prior)
    run_pipeline(load_run(cfg), out_dir=tmp_path / "prior", progress=False)
    return prior


def _significant(folder):
    with rasterio.open(folder / "correction_moisture_pct_mean.tif") as ds:
        m = ds.read(1, masked=True).filled(np.nan)
    with rasterio.open(folder / "correction_moisture_pct_sd.tif") as ds:
        sd = ds.read(1, masked=True).filled(np.nan)
    return np.abs(m) >= 2 * sd


def _segment_truth(folder, clean):
    """Per segment of ``folder``'s drives.gpkg: the noise-free rut depth and mu_soil (the mean of
    the clean samples on its path), and its distance to the nearest other drive [m]."""
    import geopandas as gpd

    g = gpd.read_file(folder / "drives.gpkg")
    key = {(d, round(x, 3), round(y, 3)): (z, m) for d, x, y, z, m in
           zip(clean["drive"], clean["x"], clean["y"], clean["rut"], clean["mu"])}
    tz, tm = [], []
    for d, geom in zip(g["drive"], g.geometry):
        vals = [key[(d.split(":", 1)[1], round(x, 3), round(y, 3))] for x, y in dict.fromkeys(geom.coords)]
        tz.append(np.mean([v[0] for v in vals]))
        tm.append(np.mean([v[1] for v in vals]))
    g["true_rut"], g["true_mu"] = tz, tm
    g["to_others_m"] = np.nan
    for d in g["drive"].unique():
        mine = (g["drive"] == d).to_numpy()
        g.loc[mine, "to_others_m"] = g[mine].geometry.distance(g[~mine].geometry.union_all()).to_numpy()
    return g


def _go(folder):
    with rasterio.open(folder / "go_nogo.tif") as ds:
        return ds.read(1)


@pytest.mark.parametrize("seed", range(5))
def test_wet_patch_is_found_predicted_and_mapped_and_a_control_adds_nothing(tmp_path, seed):
    """The issue's criteria on one seed: IoU of the significant region with the patch >= 0.5; on
    held-out-drive segments within one length scale of the other drives the RMSE of rut depth and
    of mu_soil against the noise-free truth falls by >= 50 %; >= 20 % of the undriven patch cells
    whose GO/NOGO the prior has wrong are right after; the control's significant area <= 2 %."""
    from ngnrmm_map.assimilate import assimilate
    from ngnrmm_map.config import load_run
    from ngnrmm_map.pipeline import run_pipeline

    prior = _prior(tmp_path, seed)
    patch = S.wet_patch(PATCH_RC, PATCH_R, WET)
    truth = {**prior, "moisture": prior["moisture"] + patch}
    clean = S.simulate_logs(truth, tmp_path / "wet.csv", seed, n_drives=DRIVES)
    S.simulate_logs(prior, tmp_path / "control.csv", seed, n_drives=DRIVES)
    assimilate(tmp_path / "prior", [tmp_path / "wet.csv"], tmp_path / "wet", progress=False)
    assimilate(tmp_path / "prior", [tmp_path / "control.csv"], tmp_path / "control", progress=False)
    run_pipeline(load_run(S.write_theatre(tmp_path / "truth", truth)), out_dir=tmp_path / "truth_run", progress=False)

    sig = _significant(tmp_path / "wet")
    inside = patch > 0.5 * WET
    iou = (sig & inside).sum() / (sig | inside).sum()
    assert iou >= 0.5, f"seed {seed}: IoU {iou:.2f}"

    rep = json.loads((tmp_path / "wet/assimilation.json").read_text())
    g = _segment_truth(tmp_path / "wet", clean)
    near = g[g["to_others_m"] <= rep["variogram"]["len_scale_m"]]
    assert len(near) > 50
    for q, t in (("rut_depth_m", "true_rut"), ("mu_soil", "true_mu")):
        prior_rmse = np.sqrt(np.mean((near[f"prior_{q}"] - near[t]) ** 2))
        lodo_rmse = np.sqrt(np.mean((near[f"lodo_{q}"] - near[t]) ** 2))
        assert lodo_rmse <= 0.5 * prior_rmse, f"seed {seed}: {q} RMSE {prior_rmse:.4g} -> {lodo_rmse:.4g}"

    driven = np.zeros(inside.shape, bool)
    for _, x, y in S.drive_paths(seed, DRIVES):
        _, r, c = S.truth_at(truth, x, y)
        driven[r, c] = True
    g_prior, g_truth, g_new = _go(tmp_path / "prior"), _go(tmp_path / "truth_run"), _go(tmp_path / "wet")
    wrong = inside & ~driven & (g_prior != g_truth)
    assert wrong.sum() >= 50, f"seed {seed}: only {wrong.sum()} patch cells change GO/NOGO"
    right_after = float((g_new[wrong] == g_truth[wrong]).mean())
    assert right_after >= 0.2, f"seed {seed}: {100 * right_after:.0f} % of {wrong.sum()} cells right after"

    control = _significant(tmp_path / "control")
    assert control.mean() <= 0.02, f"seed {seed}: control significant on {100 * control.mean():.1f} %"


def test_mislabelled_polygon_is_named(tmp_path):
    from ngnrmm_map.assimilate import assimilate

    # a polygon of the soil map labelled CH (fat clay) that is silt (ML) in truth
    prior = S.prior_layers(0)
    prior["uscs"][40:90, 20:60] = 13
    prior["density"] = np.where(prior["uscs"] == S.CL, 1.5, 1.4)
    _prior(tmp_path, 0, prior)
    truth = dict(prior)
    truth["uscs"] = np.where(prior["uscs"] == 13, S.ML, prior["uscs"]).astype(np.uint8)
    S.simulate_logs(truth, tmp_path / "logs.csv", 0, n_drives=DRIVES)
    m = assimilate(tmp_path / "prior", [tmp_path / "logs.csv"], tmp_path / "new", progress=False)
    wrong = [p for p in m["assimilation"]["disagreeing_polygons"] if p["verdict"] == "wrong class"]
    assert [p["uscs"] for p in wrong] == ["CH"], m["assimilation"]["disagreeing_polygons"]
    assert wrong[0]["best_class"] == "ML"


def test_new_folder_is_a_complete_run_that_config_reproduces(tmp_path):
    prior = _prior(tmp_path, 1)
    truth = {**prior, "moisture": prior["moisture"] + S.wet_patch(PATCH_RC, PATCH_R, WET)}
    S.simulate_logs(truth, tmp_path / "logs.csv", 1, n_drives=4)
    r = CliRunner().invoke(cli, ["assimilate", str(tmp_path / "prior"), str(tmp_path / "logs.csv"),
                                 "--out", str(tmp_path / "new"), "--quiet"])
    assert r.exit_code == 0, r.output
    assert "leave-one-drive-out RMSE" in r.output
    new = tmp_path / "new"
    m = json.loads((new / "manifest.json").read_text())
    for name in m["outputs"]:
        assert (new / name).exists(), name
        if name.endswith(".tif"):
            with rasterio.open(new / name) as ds:
                assert ds.tags()["run_id"] == m["run_id"], name
    assert {"drives.gpkg", "assimilation.json", "config.yaml", "correction_moisture_pct_mean.tif"} <= set(m["outputs"])
    # the correction rasters open styled in QGIS: a pseudocolour renderer over the values written
    import xml.etree.ElementTree as ET

    for name in ("correction_moisture_pct_mean", "correction_moisture_pct_sd"):
        r_ = ET.parse(new / f"{name}.qml").getroot().find("pipe/rasterrenderer")
        assert r_ is not None and r_.get("type") == "singlebandpseudocolor"
        with rasterio.open(new / f"{name}.tif") as ds:
            a = ds.read(1, masked=True)
            assert ds.tags(1)["units"] == "%" and ds.descriptions[0]
        lo, hi = float(r_.get("classificationMin")), float(r_.get("classificationMax"))
        if name.endswith("mean"):            # diverging about no change: drier below 0, wetter above
            assert lo == -hi and hi > 0
        else:                                # from 0 to beyond the typical sd
            assert lo == 0.0 and hi >= float(np.ma.median(a))
    assert str(tmp_path / "new") in m["run"]["config_file"]
    assert m["schema_version"] == 1
    r = CliRunner().invoke(cli, ["run", str(new / "config.yaml"), "--out", str(tmp_path / "again"), "--quiet"])
    assert r.exit_code == 0, r.output
    for name in ("go_nogo.tif", "speed_made_good_kph.tif"):
        with rasterio.open(new / name) as a, rasterio.open(tmp_path / "again" / name) as b:
            assert np.array_equal(a.read(1), b.read(1)), name
    # the prior run is never changed, and the new folder may not be inside it
    r = CliRunner().invoke(cli, ["assimilate", str(tmp_path / "prior"), str(tmp_path / "logs.csv"),
                                 "--out", str(tmp_path / "prior" / "sub")])
    assert r.exit_code == 2 and "prior run" in r.output
    # nor inside another run folder (here: the new one)
    r = CliRunner().invoke(cli, ["assimilate", str(tmp_path / "prior"), str(tmp_path / "logs.csv"),
                                 "--out", str(new / "again")])
    assert r.exit_code == 2 and "inside the run folder" in r.output


def test_logs_outside_the_grid_only_exit_2(tmp_path):
    _prior(tmp_path, 0)
    p = _log(tmp_path, {**GOOD, "x": [1.0, 2.0, 3.0]})
    r = CliRunner().invoke(cli, ["assimilate", str(tmp_path / "prior"), str(p), "--out", str(tmp_path / "new")])
    assert r.exit_code == 2
    assert "no usable sample" in r.output and "outside the grid" in r.output


def test_stochastic_new_run_draws_a_conditional_simulation_and_sharpens_along_the_drives(tmp_path):
    import xarray as xr

    from ngnrmm_map.assimilate import assimilate
    from ngnrmm_map.config import load_run
    from ngnrmm_map.pipeline import run_pipeline

    prior = S.prior_layers(0)
    cfg = S.write_theatre(tmp_path / "theatre", prior)
    run_pipeline(load_run(cfg), out_dir=tmp_path / "prior", progress=False, samples=20)
    truth = {**prior, "moisture": prior["moisture"] + S.wet_patch(PATCH_RC, PATCH_R, WET)}
    S.simulate_logs(truth, tmp_path / "logs.csv", 0, n_drives=DRIVES)
    m = assimilate(tmp_path / "prior", [tmp_path / "logs.csv"], tmp_path / "new", samples=20, progress=False)
    new = tmp_path / "new"
    assert {"moisture_draws_pct.nc", "moisture_sd_pct_posterior.tif", "p_go.tif"} <= set(m["outputs"])
    with rasterio.open(new / "moisture_sd_pct_posterior.tif") as ds:
        post = ds.read(1, masked=True)
        t = ds.transform
    with rasterio.open(tmp_path / "prior/p_go.tif") as a, rasterio.open(new / "p_go.tif") as b:
        p0, p1 = a.read(1, masked=True), b.read(1, masked=True)
    # along the drives (the state's sd at most half the prior's 4 %) P(GO) is sharper than before
    near = (post < 2.0).filled(False)
    assert near.sum() > 1000
    assert np.mean(np.minimum(p1[near], 1 - p1[near])) < 0.9 * np.mean(np.minimum(p0[near], 1 - p0[near]))
    # the draws' spread over the samples follows the posterior sd at the lattice's nodes
    with xr.open_dataset(new / "moisture_draws_pct.nc", engine="scipy") as d:
        v = d["moisture_deviation_pct"]
        codes = list(v["uscs"].values)
        xs, ys = v["x"].values, v["y"].values
        spread = v.std("sample").values
    cls = prior["uscs"]
    ratios = []
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            c, r = int((x - t.c) // t.a), int((y - t.f) // t.e)
            if 0 <= r < cls.shape[0] and 0 <= c < cls.shape[1] and cls[r, c] in codes and not post.mask[r, c]:
                ratios.append(spread[codes.index(cls[r, c]), i, j] / post[r, c])
    assert len(ratios) > 50 and 0.7 < np.median(ratios) < 1.3, np.median(ratios)
    # the config reproduces the run, draws included
    r = CliRunner().invoke(cli, ["run", str(new / "config.yaml"), "--out", str(tmp_path / "again"), "--quiet"])
    assert r.exit_code == 0, r.output
    with rasterio.open(tmp_path / "again/p_go.tif") as a:
        np.testing.assert_array_equal(a.read(1), p1.filled(-9999.0))


def test_logs_in_another_crs_and_the_log_vehicle(tmp_path):
    from pyproj import Transformer

    prior = _prior(tmp_path, 2)
    truth = {**prior, "moisture": prior["moisture"] + S.wet_patch(PATCH_RC, PATCH_R, WET)}
    S.simulate_logs(truth, tmp_path / "utm.csv", 2, n_drives=4)
    df = pd.read_csv(tmp_path / "utm.csv")
    lon, lat = Transformer.from_crs(S.UTM, "EPSG:4326", always_xy=True).transform(df["x"].to_numpy(), df["y"].to_numpy())
    df.assign(x=lon, y=lat).to_csv(tmp_path / "lonlat.csv", index=False)
    runner = CliRunner()
    a = runner.invoke(cli, ["assimilate", str(tmp_path / "prior"), str(tmp_path / "utm.csv"), "--out",
                            str(tmp_path / "a"), "--quiet"])
    b = runner.invoke(cli, ["assimilate", str(tmp_path / "prior"), str(tmp_path / "lonlat.csv"), "--crs", "EPSG:4326",
                            "--out", str(tmp_path / "b"), "--quiet"])
    assert a.exit_code == 0 and b.exit_code == 0, a.output + b.output
    ca = json.loads((tmp_path / "a/manifest.json").read_text())["assimilation"]["counts"]
    cb = json.loads((tmp_path / "b/manifest.json").read_text())["assimilation"]["counts"]
    # the same samples (a sample every 10 m on 30 m cells sits on a cell edge every third step, where
    # the round trip through longitude and latitude may move it across by a nanometre)
    assert abs(ca["samples_used"] - cb["samples_used"]) <= 0.01 * ca["samples_used"]
    assert abs(ca["segments"] - cb["segments"]) <= 0.01 * ca["segments"]
    # a tracked vehicle made the logs: exit 2 with the reason
    r = runner.invoke(cli, ["assimilate", str(tmp_path / "prior"), str(tmp_path / "utm.csv"), "--log-vehicle",
                            "tracked_m113", "--out", str(tmp_path / "c")])
    assert r.exit_code == 2 and "tracked" in r.output and "wheeled" in r.output
    # a heavier logging vehicle than the map's: its own running gear inverts the logs
    r = runner.invoke(cli, ["assimilate", str(tmp_path / "prior"), str(tmp_path / "utm.csv"), "--log-vehicle",
                            "hmmwv_m1097", "--out", str(tmp_path / "d"), "--quiet"])
    assert r.exit_code == 0, r.output
    m = json.loads((tmp_path / "d/assimilation.json").read_text())
    assert m["log_vehicle"] == "hmmwv_m1097"
    # a fixed practical range: an exponential model with that range, not a fitted one
    r = runner.invoke(cli, ["assimilate", str(tmp_path / "prior"), str(tmp_path / "utm.csv"), "--variogram-range",
                            "800", "--out", str(tmp_path / "e"), "--quiet"])
    assert r.exit_code == 0, r.output
    v = json.loads((tmp_path / "e/assimilation.json").read_text())["variogram"]
    assert v["fit"] == "fixed range" and v["alpha"] == 1.0 and v["practical_range_m"] == pytest.approx(800.0)
    r = runner.invoke(cli, ["assimilate", str(tmp_path / "prior"), str(tmp_path / "utm.csv"), "--variogram-range",
                            "far", "--out", str(tmp_path / "f")])
    assert r.exit_code == 2 and "--variogram-range" in r.output


def test_wheel_power_with_the_grade_gives_the_soil_resistance_of_mr_coef(tmp_path):
    # P = (mu_soil + G) W v with the logged grade G = grade_pct / 100: the segments' mu_soil equal
    # those of the same logs given as mr_coef
    import geopandas as gpd

    from ngnrmm_map.config import load_vehicle
    from ngnrmm_map.resources import resolve_vehicle

    prior = _prior(tmp_path, 3)
    truth = {**prior, "moisture": prior["moisture"] + S.wet_patch(PATCH_RC, PATCH_R, WET)}
    S.simulate_logs(truth, tmp_path / "mr.csv", 3, n_drives=2)
    df = pd.read_csv(tmp_path / "mr.csv")
    grade = np.random.default_rng(0).uniform(-8, 8, len(df))
    W = load_vehicle(resolve_vehicle(S.VEHICLE)).weight_N
    power = df.assign(grade_pct=grade, wheel_power_W=(df["mr_coef"] + grade / 100) * W * df["ground_speed_mps"])
    power.drop(columns="mr_coef").to_csv(tmp_path / "power.csv", index=False)
    runner = CliRunner()
    for name in ("mr", "power"):
        r = runner.invoke(cli, ["assimilate", str(tmp_path / "prior"), str(tmp_path / f"{name}.csv"), "--out",
                                str(tmp_path / f"out_{name}"), "--quiet"])
        assert r.exit_code == 0, r.output
    a = gpd.read_file(tmp_path / "out_mr/drives.gpkg")
    b = gpd.read_file(tmp_path / "out_power/drives.gpkg")
    np.testing.assert_allclose(b["mu_soil"], a["mu_soil"], atol=1e-9)
    assert set(b["grade_source"]) == {"log"} and set(b["resistance"]) == {"wheel power"}


def test_one_short_drive_is_enough_to_run(tmp_path):
    # a single drive of a few samples: no variogram to fit (the fallback) and no other drive to
    # predict it from; the run still completes and says so
    _prior(tmp_path, 0)
    rows = {"drive_id": ["a"] * 6, "time_s": list(range(6)), "x": S.X0 + 1000 + 10.0 * np.arange(6),
            "y": [S.Y0 - 1000.0] * 6, "ground_speed_mps": [5.0] * 6, "mr_coef": [0.03] * 6,
            "rut_depth_m": [0.02] * 6}
    p = _log(tmp_path, rows)
    r = CliRunner().invoke(cli, ["assimilate", str(tmp_path / "prior"), str(p), "--out", str(tmp_path / "new"),
                                 "--quiet"])
    assert r.exit_code == 0, r.output
    rep = json.loads((tmp_path / "new/assimilation.json").read_text())
    assert rep["variogram"]["fit"].startswith("fallback")
    assert rep["counts"]["drives"] == 1


def test_a_prior_runs_relative_uncertainty_raster_is_found_by_the_new_config(tmp_path):
    import yaml as _yaml

    from conftest import write_raster

    prior = S.prior_layers(0)
    cfg = S.write_theatre(tmp_path / "theatre", prior)
    write_raster(tmp_path / "theatre" / "dsd.tif", np.full((S.N, S.N), 0.02, np.float32), crs=S.UTM,
                 transform=S.TRANSFORM)
    c = _yaml.safe_load(cfg.read_text())
    c["uncertainty"] = {"samples": 4, "density_sd_g_cm3": "dsd.tif"}     # relative to the theatre's config
    cfg.write_text(_yaml.safe_dump(c))
    assert CliRunner().invoke(cli, ["run", str(cfg), "--out", str(tmp_path / "prior"), "--quiet"]).exit_code == 0
    S.simulate_logs({**prior, "moisture": prior["moisture"] + S.wet_patch(PATCH_RC, PATCH_R, WET)},
                    tmp_path / "logs.csv", 0, n_drives=4)
    r = CliRunner().invoke(cli, ["assimilate", str(tmp_path / "prior"), str(tmp_path / "logs.csv"), "--out",
                                 str(tmp_path / "new"), "--quiet"])
    assert r.exit_code == 0, r.output
    new_cfg = _yaml.safe_load((tmp_path / "new" / "config.yaml").read_text())
    assert new_cfg["uncertainty"]["density_sd_g_cm3"] == str(tmp_path / "theatre" / "dsd.tif")
    r = CliRunner().invoke(cli, ["run", str(tmp_path / "new" / "config.yaml"), "--out", str(tmp_path / "again"),
                                 "--quiet"])
    assert r.exit_code == 0, r.output
