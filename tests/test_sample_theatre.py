"""The committed sample theatre (sample_terrain/) and the script that makes it.

Checks that the files open, carry a CRS, nodata, units and plausible ranges, that the soil map
covers the DEM footprint without gaps or overlaps, and that re-running the script with the same
seed reproduces the committed rasters exactly.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
gpd = pytest.importorskip("geopandas")

from rasterio.warp import Resampling, reproject  # noqa: E402

from ngnrmm_map.codes import COARSE_GRAINED, FINE_GRAINED, known_class_names  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_terrain"
SCRIPT = REPO / "scripts" / "make_sample_theatre.py"
NODATA = -9999.0
RASTERS = ("dem.tif", "moisture_pct.tif", "dry_density_g_cm3.tif", "temperature_c.tif",
           "layer_depth_m.tif")
DEM_GRID_RASTERS = ("dry_density_g_cm3.tif", "temperature_c.tif", "layer_depth_m.tif")


def read(path):
    with rasterio.open(path) as src:
        return src.read(1), src.profile


@pytest.fixture(scope="module")
def dem():
    with rasterio.open(SAMPLE / "dem.tif") as src:
        a = src.read(1)
        return dict(array=a, valid=a != NODATA, transform=src.transform, crs=src.crs,
                    shape=a.shape)


@pytest.fixture(scope="module")
def soils():
    return gpd.read_file(SAMPLE / "soils.gpkg", layer="soils")


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("make_sample_theatre", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    try:
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.modules.pop(spec.name, None)


@pytest.mark.parametrize("name", RASTERS)
def test_raster_has_crs_nodata_tiles_and_units(name):
    with rasterio.open(SAMPLE / name) as src:
        assert src.crs is not None
        assert src.nodata == NODATA
        assert src.dtypes[0] == "float32"
        assert src.count == 1
        assert src.compression is not None and src.compression.name.lower() == "deflate"
        assert src.profile["tiled"]
        assert src.block_shapes[0] in {(256, 256), (128, 128)}
        assert src.tags(1).get("units")
        a = src.read(1)
    assert np.isfinite(a).all()
    assert (a != NODATA).mean() > 0.5


def test_dem_is_utm_90m_and_plausible(dem):
    with rasterio.open(SAMPLE / "dem.tif") as src:
        assert src.crs.to_epsg() == 32616
        assert src.res == (90.0, 90.0)
    v = dem["array"][dem["valid"]]
    assert 200 < v.min() < 300 and 1000 < v.max() < 1100  # Jacksboro DEM: 236..1076 m
    assert dem["valid"].mean() > 0.9


@pytest.mark.parametrize("name", DEM_GRID_RASTERS)
def test_fields_on_dem_grid_valid_exactly_in_footprint(name, dem):
    with rasterio.open(SAMPLE / name) as src:
        assert src.crs == dem["crs"]
        assert src.transform == dem["transform"]
        a = src.read(1)
    assert a.shape == dem["shape"]
    np.testing.assert_array_equal(a != NODATA, dem["valid"])


def test_value_ranges(dem):
    valid = dem["valid"]
    rho = read(SAMPLE / "dry_density_g_cm3.tif")[0][valid]
    assert rho.min() >= 0.5 and rho.max() <= 2.8
    temp = read(SAMPLE / "temperature_c.tif")[0][valid]
    assert -15.0 < temp.min() and temp.max() < 25.0
    frozen = (temp < -1.0).mean()
    assert 0.005 < frozen < 0.15  # the highest ridges, a few % of the cells
    assert 2.0 < np.median(temp) < 6.0
    depth = read(SAMPLE / "layer_depth_m.tif")[0][valid]
    assert depth.min() > 0.0 and depth.max() <= 5.0
    assert depth.min() < 0.4 and depth.max() > 1.0
    moist, _ = read(SAMPLE / "moisture_pct.tif")
    mv = moist[moist != NODATA]
    assert mv.min() >= 0.0 and mv.max() < 200.0


def test_moisture_is_coarser_other_crs_and_covers_footprint(dem):
    with rasterio.open(SAMPLE / "moisture_pct.tif") as src:
        assert src.crs.to_epsg() != 32616
        assert src.res[0] > 90.0
        out = np.full(dem["shape"], NODATA, dtype=np.float32)
        reproject(src.read(1), out, src_transform=src.transform, src_crs=src.crs,
                  src_nodata=NODATA, dst_transform=dem["transform"], dst_crs=dem["crs"],
                  dst_nodata=NODATA, resampling=Resampling.bilinear)
    assert (out[dem["valid"]] != NODATA).all()
    assert (out[dem["valid"]] >= 0.0).all()


def test_soils_classes(soils):
    assert soils.crs is not None and soils.crs.to_epsg() == 4326
    assert "USCS" in soils.columns
    assert soils["USCS"].map(type).eq(str).all()
    names = set(soils["USCS"])
    assert names <= set(known_class_names())
    assert len(names & COARSE_GRAINED) >= 3
    assert len(names & FINE_GRAINED) >= 3
    assert {"water", "rock_paved", "urban"} <= names
    assert soils.geometry.is_valid.all()


def test_soils_cover_footprint_without_gaps_or_overlaps(soils, dem):
    import shapely
    from rasterio.features import rasterize

    from ngnrmm_map.codes import CLASS_INDEX

    g = soils.to_crs(dem["crs"])
    assert shapely.coverage_is_valid(g.geometry.values)  # edge-matched, no overlaps
    union = shapely.union_all(g.geometry.values)
    footprint_area = dem["valid"].sum() * 90.0 * 90.0
    assert g.area.sum() == pytest.approx(union.area, rel=1e-9)
    assert union.area == pytest.approx(footprint_area, rel=1e-6)
    codes = rasterize([(geom, CLASS_INDEX[c]) for geom, c in zip(g.geometry, g["USCS"])],
                      out_shape=dem["shape"], transform=dem["transform"], fill=0, dtype="int32")
    assert (codes[dem["valid"]] != 0).all()
    assert (codes[~dem["valid"]] == 0).all()
    frac = {c: (codes[dem["valid"]] == k).mean() for c, k in CLASS_INDEX.items()}
    assert sum(frac[c] for c in COARSE_GRAINED | FINE_GRAINED) > 0.9  # most cells are soil
    assert frac["water"] > 0.002


def test_fields_plausible_by_class(soils, dem):
    """Water, rock and urban cells carry values; density follows the class."""
    from rasterio.features import rasterize

    from ngnrmm_map.codes import CLASS_INDEX

    g = soils.to_crs(dem["crs"])
    codes = rasterize([(geom, CLASS_INDEX[c]) for geom, c in zip(g.geometry, g["USCS"])],
                      out_shape=dem["shape"], transform=dem["transform"], fill=0, dtype="int32")
    rho = read(SAMPLE / "dry_density_g_cm3.tif")[0]
    med = {c: np.median(rho[codes == CLASS_INDEX[c]]) for c in ("GW", "CL", "PT", "rock_paved")}
    assert med["PT"] < med["CL"] < med["GW"] < med["rock_paved"]
    assert 1.2 < med["CL"] < 1.45  # gSSURGO CL median 1.32


def test_fallback_density_table_matches_gssurgo(script):
    csv = REPO.parent / "shared" / "data" / "gssurgo" / "gssurgo_uscs_summary.csv"
    if not csv.is_file():
        pytest.skip("shared gSSURGO summary not present")
    from_csv, used = script.load_density_table(csv)
    fallback, none = script.load_density_table(csv.parent / "does-not-exist.csv")
    assert used == csv and none is None
    assert from_csv == fallback


def test_rerun_reproduces_committed_files(tmp_path, soils):
    out = tmp_path / "theatre"
    subprocess.run([sys.executable, str(SCRIPT), "--out", str(out), "--seed", "0",
                    "--no-quicklook"], check=True, cwd=REPO, capture_output=True)
    for name in RASTERS:
        new, new_prof = read(out / name)
        old, old_prof = read(SAMPLE / name)
        assert new_prof["crs"] == old_prof["crs"] and new_prof["transform"] == old_prof["transform"]
        assert np.array_equal(new, old), name
    new_soils = gpd.read_file(out / "soils.gpkg", layer="soils")
    assert set(new_soils["USCS"]) == set(soils["USCS"])
    assert (out / "README.md").read_text() == (SAMPLE / "README.md").read_text()
