"""A run folder without speed_by_heading_kph.tif (the default run): route and travel-time compute
the speeds by heading from the run's inputs, and what they compute is what the run would have
written, so routes and travel times equal those on a run that wrote the raster, to the bit.

The reference here is the raster itself: the same configuration run once with ``by_heading: true``
(the map's own output, read with rasterio) and once without.
"""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pytest
import rasterio
import yaml
from click.testing import CliRunner

from conftest import H, W, make_theatre, write_raster
from ngnrmm_map.cli.main import cli
from ngnrmm_map.io.folder import read_manifest

HEADING = "speed_by_heading_kph.tif"


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def _with_land_cover(cfg):
    """The theatre's config with a WorldCover layer: a river (80, water: NOGO for the light 4x4)
    across rows 20-22 west of column 30, tree cover (10, a speed cap) on the east half."""
    codes = np.full((H, W), 30, np.uint8)
    codes[:, 40:] = 10
    codes[20:23, :30] = 80
    lc = write_raster(cfg.parent / "land_cover.tif", codes, nodata=0, dtype="uint8")
    data = yaml.safe_load(cfg.read_text())
    data["inputs"]["land_cover"] = {"path": str(lc), "table": "worldcover"}
    cfg.write_text(yaml.safe_dump(data))
    return cfg


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same theatre (with land cover) run with and without the speeds by heading."""
    root = tmp_path_factory.mktemp("on_demand")
    cfg = _with_land_cover(make_theatre(root / "t", overrides={"outputs": {"dir": "out"}}))
    for name, flag in (("file", "--by-heading"), ("computed", None)):
        r = invoke("run", cfg, "--out", root / name, "--quiet", "--no-quicklook", *([flag] if flag else []))
        assert r.exit_code == 0, r.output
    return root


def _centre(folder, row, col):
    with rasterio.open(folder / "go_nogo.tif") as ds:
        x, y = ds.transform @ (col + 0.5, row + 0.5)
    return f"{x},{y}"


def test_the_default_run_writes_no_heading_raster_and_the_flag_writes_it(runs):
    assert not (runs / "computed" / HEADING).exists()
    assert (runs / "file" / HEADING).exists()
    assert read_manifest(runs / "computed")["config"]["outputs"]["by_heading"] is False
    assert read_manifest(runs / "file")["config"]["outputs"]["by_heading"] is True
    assert HEADING not in read_manifest(runs / "computed")["outputs"]


def test_computed_codes_are_the_written_raster(runs):
    from ngnrmm_map.routes.speeds import open_run

    run = open_run(runs / "computed")
    assert run.computed is not None
    codes = run.computed.codes()
    with rasterio.open(runs / "file" / HEADING) as ds:
        written = ds.read()
    np.testing.assert_array_equal(codes.transpose(2, 0, 1), written)
    # the land cover's water is NOGO in every heading, and the test sees GO cells elsewhere
    assert (written[:, 20:23, :30] == 0).all() and (written[:, 30:, :20] > 0).any()


def test_route_and_travel_time_equal_those_on_the_written_raster(runs, tmp_path):
    a, b = _centre(runs / "file", 30, 3), _centre(runs / "file", 10, 60)
    got = {}
    for name in ("file", "computed"):
        r = invoke("route", runs / name, "--from", a, "--to", b, "--out", tmp_path / f"{name}.gpkg")
        assert r.exit_code == 0, r.output
        # the wait is announced where there is one
        assert ("computing the speeds by heading from the run's inputs" in r.output) == (name == "computed")
        got[name] = gpd.read_file(tmp_path / f"{name}.gpkg")
        r = invoke("travel-time", runs / name, "--from", a, "--out", tmp_path / f"{name}.tif")
        assert r.exit_code == 0, r.output
    assert got["file"].travel_time_s.iloc[0] > 0
    assert got["file"].travel_time_s.iloc[0] == got["computed"].travel_time_s.iloc[0]
    assert got["file"].geometry.iloc[0].equals_exact(got["computed"].geometry.iloc[0], 0.0)
    with rasterio.open(tmp_path / "file.tif") as fa, rasterio.open(tmp_path / "computed.tif") as fb:
        ta, tb = fa.read(1), fb.read(1)
        source = fb.tags()["source"]
    assert (ta > 0).sum() > 1000
    np.testing.assert_array_equal(ta, tb)
    assert "computed from the run's inputs" in source


def test_a_changed_or_missing_input_stops_the_route_naming_it(runs, tmp_path):
    import shutil

    folder = tmp_path / "run"
    shutil.copytree(runs / "computed", folder)
    m = read_manifest(folder)
    dem = tmp_path / "dem.tif"
    shutil.copy(m["inputs"]["dem"]["path"], dem)
    m["inputs"]["dem"]["path"] = str(dem)
    (folder / "manifest.json").write_text(__import__("json").dumps(m))
    a, b = _centre(folder, 30, 3), _centre(folder, 10, 60)
    with open(dem, "ab") as f:
        f.write(b"\0" * 16)
    r = invoke("route", folder, "--from", a, "--to", b, "--out", tmp_path / "r.gpkg")
    assert r.exit_code == 2
    assert "'dem' has changed since the run" in r.output and str(dem) in r.output
    dem.unlink()
    r = invoke("travel-time", folder, "--from", a, "--out", tmp_path / "t.tif")
    assert r.exit_code == 2
    assert "'dem' is missing" in r.output and "speeds by heading" in r.output
    assert not (tmp_path / "r.gpkg").exists() and not (tmp_path / "t.tif").exists()



def test_a_risk_aware_route_on_a_stochastic_run_without_the_rasters(tmp_path):
    """--min-p-go and p_passable need no p_go_by_heading.tif either: the same route and figures as on
    the run that wrote both per-heading rasters."""
    cfg = make_theatre(tmp_path / "t", overrides={"outputs": {"dir": "out"},
                                                  "uncertainty": {"samples": 40, "seed": 3, "moisture_sd_pct": 3.0}})
    for name, flag in (("file", "--by-heading"), ("computed", "--no-by-heading")):
        r = invoke("run", cfg, "--out", tmp_path / name, "--quiet", "--no-quicklook", flag)
        assert r.exit_code == 0, r.output
    assert not (tmp_path / "computed" / "p_go_by_heading.tif").exists()
    a, b = _centre(tmp_path / "file", 10, 5), _centre(tmp_path / "file", 46, 20)
    got = {}
    for name in ("file", "computed"):
        r = invoke("route", tmp_path / name, "--from", a, "--to", b, "--min-p-go", "0.5", "--out",
                   tmp_path / f"{name}.gpkg")
        assert r.exit_code == 0, r.output
        got[name] = gpd.read_file(tmp_path / f"{name}.gpkg").iloc[0]
    for field in ("travel_time_s", "p_passable", "time_p50_s", "time_p90_s"):
        assert got["file"][field] == got["computed"][field], field
    assert got["file"].geometry.equals_exact(got["computed"].geometry, 0.0)
