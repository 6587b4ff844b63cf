"""The Python API: a lazy Dataset equal to the CLI's maps, written the same way; predict on defaults."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import rasterio
from click.testing import CliRunner

import ngnrmm_map
from conftest import make_theatre
from ngnrmm_map.cli.main import cli


def test_map_theatre_is_lazy_and_equals_the_run(tmp_path):
    cfg = make_theatre(tmp_path / "t")
    ds = ngnrmm_map.map_theatre(cfg)
    assert ds["speed_kph"].attrs["units"] == "km/h" and ds["go"].chunks is not None      # dask-backed
    assert ds["speed_kph"].shape == (48, 64)
    assert "crs_wkt" in ds["spatial_ref"].attrs
    out = tmp_path / "cli"
    assert CliRunner().invoke(cli, ["run", str(cfg), "--out", str(out), "--quiet"]).exit_code == 0
    with rasterio.open(out / "speed_made_good_kph.tif") as s, rasterio.open(out / "go_nogo.tif") as g:
        speed, go = s.read(1, masked=True), g.read(1, masked=True)
        t = s.transform
    np.testing.assert_allclose(ds["speed_kph"].values, speed.filled(np.nan), rtol=0, atol=0, equal_nan=True)
    np.testing.assert_array_equal(np.nan_to_num(ds["go"].values, nan=255).astype(np.uint8), go.filled(255))
    # cell centres on the run's grid
    assert ds["x"].values[0] == t.c + t.a / 2 and ds["y"].values[0] == t.f + t.e / 2


def test_write_a_subset_of_the_dataset(tmp_path):
    cfg = make_theatre(tmp_path / "t")
    ds = ngnrmm_map.map_theatre(cfg)[["go", "speed_kph"]]
    m = ngnrmm_map.write(ds, tmp_path / "w")
    assert m["outputs"] == ["go_nogo.tif", "go_nogo.qml", "speed_made_good_kph.tif", "speed_made_good_kph.qml",
                            "manifest.json"]
    manifest = json.loads((tmp_path / "w" / "manifest.json").read_text())
    with rasterio.open(tmp_path / "w" / "speed_made_good_kph.tif") as s:
        assert s.tags()["run_id"] == manifest["run_id"] and s.units == ("km/h",)
        np.testing.assert_allclose(s.read(1, masked=True).filled(np.nan), ds["speed_kph"].values, equal_nan=True)
        assert s.crs.to_epsg() == 32616
    r = ngnrmm_map.write(ds, tmp_path / "w", overwrite=True)
    assert r["run_id"] != manifest["run_id"]


def test_predict_with_the_packaged_defaults():
    df = pd.DataFrame({"uscs": ["SM", "CL"], "moisture_pct": [10.0, 25.0], "dry_density_g_cm3": [1.55, 1.4],
                       "vehicle": ["light_utility_4x4"] * 2, "slope_pct": [5.0, 5.0]})
    out = ngnrmm_map.predict(df)
    assert list(out.columns[:5]) == list(df.columns) and out["go"].notna().all()
    assert (out["sinkage_m"] > 0).all() and (out["speed_kph"] > 0).all()
