"""Cheap explicit fixtures: a tiny georeferenced theatre built in tmp_path from a seeded RNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rasterio
import yaml
from affine import Affine

REPO = Path(__file__).resolve().parents[1]

# Property tests draw a fixed sequence of examples (the same in CI as here): a run that fails can
# be rerun and fails again; set HYPOTHESIS_PROFILE=explore to draw fresh examples locally.
try:
    import os

    from hypothesis import settings

    settings.register_profile("fixed", derandomize=True)
    settings.register_profile("explore", derandomize=False)
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fixed"))
except ImportError:         # hypothesis comes with the test dependencies (pyproject [test])
    pass
SHARED_DATA = REPO.parent / "shared" / "data"

UTM = "EPSG:32616"
X0, Y0, RES = 700000.0, 4070000.0, 30.0
H, W = 48, 64


def write_rows(path, rows):
    """Write a list of dicts as a CSV table (columns in order of first appearance); returns the path."""
    import csv

    cols = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, cols)
        w.writeheader()
        w.writerows(rows)
    return path


def write_raster(path, array, crs=UTM, transform=None, nodata=-9999.0, dtype=None):
    array = np.asarray(array)
    dtype = dtype or array.dtype
    transform = transform or Affine(RES, 0, X0, 0, -RES, Y0)
    with rasterio.open(path, "w", driver="GTiff", width=array.shape[1], height=array.shape[0], count=1,
                       dtype=dtype, crs=crs, transform=transform, nodata=nodata) as ds:
        ds.write(array.astype(dtype), 1)
    return path


def make_theatre(folder: Path, seed=0, overrides=None):
    """Write a small theatre (6 rasters) and its run config; return the config path."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    yy, xx = np.mgrid[0:H, 0:W]
    dem = 300 + 4.0 * xx + 25 * np.exp(-((xx - 40) ** 2 + (yy - 20) ** 2) / 60.0) + rng.normal(0, 0.3, (H, W))
    write_raster(folder / "dem.tif", dem.astype("float32"))
    classes = np.full((H, W), 10, np.uint8)              # CL
    classes[:, :16] = 6                                     # SP
    classes[:, 16:28] = 7                                   # SM
    classes[:, 28:40] = 13                                  # CH
    classes[:6, :] = 20                                     # water strip
    classes[40:, 50:] = 21                                  # paved
    classes[20:30, 54:60] = 15                              # PT
    write_raster(folder / "uscs.tif", classes, nodata=0, dtype="uint8")
    moist = np.where(np.isin(classes, [6, 7]), 8.0, 30.0) + 5 * yy / H
    # moisture on a coarser grid in a geographic CRS, to exercise reprojection
    from rasterio.warp import reproject, Resampling, calculate_default_transform
    src_t = Affine(RES, 0, X0, 0, -RES, Y0)
    t, w2, h2 = calculate_default_transform(UTM, "EPSG:4326", W, H, X0, Y0 - H * RES, X0 + W * RES, Y0, resolution=0.0006)
    t = Affine(t.a, 0, t.c - 0.002, 0, t.e, t.f + 0.002)
    w2, h2 = w2 + 8, h2 + 8
    m2 = np.full((h2, w2), -9999.0, np.float32)
    reproject(moist.astype("float32"), m2, src_transform=src_t, src_crs=UTM, dst_transform=t, dst_crs="EPSG:4326",
              resampling=Resampling.nearest, dst_nodata=-9999.0)
    # fill the padding with the nearest valid value so that the footprint is covered
    from scipy import ndimage
    invalid = m2 == -9999.0
    idx = ndimage.distance_transform_edt(invalid, return_distances=False, return_indices=True)
    m2 = m2[tuple(idx)]
    write_raster(folder / "moisture_pct.tif", m2, crs="EPSG:4326", transform=t)
    dens = np.where(np.isin(classes, [6, 7]), 1.5, 1.3) + rng.normal(0, 0.02, (H, W))
    dens[classes == 15] = 0.6
    write_raster(folder / "dry_density_g_cm3.tif", dens.astype("float32"))
    temp = 5.0 - 0.2 * (dem - 300) / 10.0
    write_raster(folder / "temperature_c.tif", temp.astype("float32"))
    depth = np.where(xx > 44, 0.3, 2.0)
    write_raster(folder / "layer_depth_m.tif", depth.astype("float32"))
    cfg = {
        "name": "tiny",
        "grid": {"like": "dem"},
        "inputs": {"dem": "dem.tif", "uscs": "uscs.tif", "moisture": "moisture_pct.tif",
                   "density": "dry_density_g_cm3.tif", "temperature": "temperature_c.tif",
                   "layer_depth": "layer_depth_m.tif"},
        "vehicle": str(REPO / "configs/vehicles/light_utility_4x4.yaml"),
        "database": str(REPO / "configs/st_database.csv"),
        # the speeds by heading written: most tests here read them (a run's default leaves them out,
        # tests/test_heading_on_demand.py routes such a folder)
        "outputs": {"dir": "out", "intermediates": True, "by_heading": True},
        "chunks": 32,
    }
    for k, v in (overrides or {}).items():
        cfg[k] = v
    p = folder / "run.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


@pytest.fixture
def theatre(tmp_path):
    return make_theatre(tmp_path / "theatre")


def track_compaction_coef(z, W_track, b, k1, n1, k2, n2, d):
    """A track's compaction resistance coefficient as the ST cell evaluates it: the package's
    compaction coefficient b I(z) / W_t of the two-layer law's work (0 for no load)."""
    from ngnrmm_map.physics.pressure_sinkage import pressure_and_work
    from ngnrmm_map.physics.wheel import compaction_coef

    if not W_track > 0.0:
        return 0.0
    return compaction_coef(b, pressure_and_work(z, k1, n1, k2, n2, d)[1], W_track)


def track_traction_coef(i, b, L, W_track, c, tan_phi, K):
    """A track's gross thrust coefficient as the ST cell evaluates it: the package's soil traction
    coefficient at the patch factor b L c / W_t + tan(phi) over b x L, and K / L."""
    from ngnrmm_map.physics.shear import soil_traction_coef, traction_soil_factor

    return soil_traction_coef(i, traction_soil_factor(b, L, c, W_track, tan_phi), K / L)
