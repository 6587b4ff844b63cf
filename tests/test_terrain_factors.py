"""Terrain beyond soil: ride, vegetation, water and roads (ngnrmm_map.factors, physics.surface_limits).

The laws are checked against numbers worked by hand from their stated relations; the map is
checked against runs that need no factor code: a cap on a cell is, by definition, that cell's
maximum speed, so a capped cell must give what the same model gives for a vehicle whose maximum
speed is the cap (speeds, GO, per-heading speeds, samples), and a road cell what the model gives
on a paved cell.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import rasterio
import yaml
from affine import Affine

from conftest import H, REPO, RES, UTM, W, X0, Y0, make_theatre, write_raster
from ngnrmm_map.config import load_run
from ngnrmm_map.errors import ConfigError, InputError
from ngnrmm_map.physics.surface_limits import (fording_nogo, mean_free_path_m, ride_limited_speed_kph,
                                               stand_limits, stopping_sight_speed_kph)
from ngnrmm_map.pipeline import run_pipeline
from ngnrmm_map.roughness import detrended_rms

LIGHT = REPO / "configs/vehicles/light_utility_4x4.yaml"
M113 = REPO / "configs/vehicles/tracked_m113.yaml"
#: the light 4x4's top speed and the WorldCover tree-cover factor
VMAX, TREE = 80.0, 0.4


# ----------------------------------------------------------------------------- the laws, by hand
def test_ride_speed_interpolates_the_curve_and_holds_its_ends():
    rms = [0.0, 0.01, 0.025, 0.05]
    kph = [80.0, 80.0, 50.0, 25.0]
    # 0.0175 m is half way from 0.01 (80) to 0.025 (50): 65 km/h; beyond the last point: 25
    got = ride_limited_speed_kph([0.005, 0.0175, 0.05, 0.2, np.nan], rms, kph)
    np.testing.assert_allclose(got[:4], [80.0, 65.0, 25.0, 25.0], rtol=0, atol=1e-12)
    assert np.isnan(got[4])


def test_stopping_speed_stops_within_the_distance():
    """v t + v^2 / (2 a) = D with AASHTO's t = 2.5 s, a = 3.4 m/s^2; D = 10 m by hand: 12.03 km/h."""
    d = np.array([2.0, 10.0, 40.0, 200.0])
    v = stopping_sight_speed_kph(d) / 3.6
    np.testing.assert_allclose(2.5 * v + v * v / (2 * 3.4), d, rtol=1e-12)
    # sqrt(2.5^2 + 2 * 10 / 3.4) = sqrt(12.132353) = 3.483153, minus 2.5, times 3.4 m/s^2, times 3.6
    assert stopping_sight_speed_kph(10.0) == pytest.approx(3.6 * 3.4 * (3.483153 - 2.5), abs=1e-4)
    assert stopping_sight_speed_kph(0.0) == 0.0


def test_mean_free_path_and_the_stand_rules():
    # s = 4 m: 1/16 stems per m2; width 1.8 + stem 0.2 = 2 m: lambda = 16 / 2 = 8 m
    assert mean_free_path_m(4.0, 0.2, 1.8) == pytest.approx(8.0, rel=1e-12)
    # s = 6 m, d = 0.3 m, W = 1.9 m: lambda = 36 / 2.2 = 16.3636 m; v = 3.4 (sqrt(6.25 + 2 lambda / 3.4) - 2.5)
    lam = 36.0 / 2.2
    v_hand = 3.6 * 3.4 * (math.sqrt(6.25 + 2 * lam / 3.4) - 2.5)
    cap, nogo = stand_limits([6.0, 1.5, 1.5, np.nan], [0.3, 0.3, 0.04, np.nan], 0.05, 1.9)
    assert cap[0] == pytest.approx(v_hand, rel=1e-12) and v_hand == pytest.approx(18.17, abs=0.01)
    assert nogo.tolist() == [False, True, False, False]        # 1.5 m < 1.9 m wide; 4 cm stems pushed over
    assert np.isnan(cap[1:]).all()
    assert fording_nogo([0.49, 0.51, np.nan], 0.5).tolist() == [False, True, False]


def test_detrended_rms_is_the_residual_of_a_least_squares_plane():
    rng = np.random.default_rng(3)
    k = 5
    z = rng.normal(0, 0.02, (3 * k, 4 * k)) + 0.3 * np.arange(4 * k)[None, :]
    z[2, 3] = np.nan
    got = detrended_rms(z, k)
    for r in range(3):
        for c in range(4):
            b = z[r * k:(r + 1) * k, c * k:(c + 1) * k]
            yy, xx = np.mgrid[0:k, 0:k]
            ok = np.isfinite(b)
            A = np.column_stack([np.ones(ok.sum()), xx[ok], yy[ok]])
            res = b[ok] - A @ np.linalg.lstsq(A, b[ok], rcond=None)[0]
            assert got[r, c] == pytest.approx(np.sqrt(np.mean(res ** 2)), rel=1e-5)
    # a checkerboard of +-h on a tilted plane, k even: orthogonal to the plane, so RMS = h exactly
    yy, xx = np.mgrid[0:8, 0:8]
    board = 100.0 + 0.5 * xx - 0.2 * yy + 0.03 * (-1.0) ** (xx + yy)
    assert detrended_rms(board, 4) == pytest.approx(np.full((2, 2), 0.03), rel=1e-5)


def test_the_lowest_cap_binds_and_names_its_factor(tiny):
    """Per cell, by hand (light 4x4: 80 km/h; its ride curve 80 km/h to 10 mm, 50 at 25 mm, 25 at
    50 mm): tree cover 0.4 x 80 = 32 against ride 25 -> ride 25; tree cover against ride 80 ->
    vegetation 32; grassland 68 against ride 50 -> ride 50; bare ground, smooth -> no cap; water ->
    NOGO water."""
    from ngnrmm_map.factors import terrain_factors
    from ngnrmm_map.grid import target_grid

    lc = _land_cover(tiny.parent, np.full((H, W), 60))
    rms = write_raster(tiny.parent / "rms.tif", np.zeros((H, W), np.float32))
    data = yaml.safe_load(tiny.read_text())
    data["inputs"].update(land_cover={"path": str(lc)}, roughness={"path": str(rms)})
    cfg = tiny.parent / "lim.yaml"
    cfg.write_text(yaml.safe_dump(data))
    run = load_run(cfg)
    tf, _, _ = terrain_factors(run, target_grid(run), 32)
    cells = {"land_cover": np.array([[10, 10, 30, 60, 80]], np.int32),
             "roughness": np.array([[0.05, 0.005, 0.025, 0.0, 0.0]], np.float32)}
    lim = tf.limits(cells, np.zeros((1, 5)))
    cap = lim.cap_kph[0]
    np.testing.assert_allclose(cap[:3], [25.0, 32.0, 50.0], rtol=1e-6)   # float32 roughness
    assert np.isinf(cap[3:]).all()
    assert lim.cap_code[0].tolist() == [9, 10, 9, 0, 0]
    assert lim.nogo_code[0].tolist() == [0, 0, 0, 0, 11]
    assert cells == {}                                   # the factor layers are taken out of the chunk's layers


# ----------------------------------------------------------------------------- map runs
def _vehicle(tmp_path: Path, base=LIGHT, **changes) -> Path:
    v = yaml.safe_load(base.read_text())
    if "max_speed_kph" in changes:        # the road speeds may not exceed the lowered top speed
        v.pop("on_road_kph", None)
    v.update(changes)
    p = tmp_path / f"vehicle_{abs(hash(tuple(sorted(map(str, changes.items())))))}.yaml"
    p.write_text(yaml.safe_dump(v))
    return p


def _run(cfg: Path, out: Path, **inputs):
    """Run ``cfg`` with ``inputs`` added (and top-level keys from ``_top``); the outputs by name."""
    data = yaml.safe_load(cfg.read_text())
    top = inputs.pop("_top", {})
    data["inputs"].update(inputs)
    data.update(top)
    data["outputs"] = {"dir": str(out), "intermediates": True, "by_heading": True, **top.get("outputs", {})}
    p = cfg.parent / f"run_{out.name}.yaml"
    p.write_text(yaml.safe_dump(data))
    m = run_pipeline(load_run(p), progress=False)
    return _read(out), m


def _read(folder: Path) -> dict:
    out = {}
    for f in sorted(folder.glob("*.tif")):
        with rasterio.open(f) as ds:
            out[f.stem] = ds.read()
    return out


def _land_cover(folder, codes, name="lc.tif"):
    return write_raster(folder / name, codes, nodata=0, dtype="uint8")


@pytest.fixture
def tiny(tmp_path):
    return make_theatre(tmp_path / "t")


def test_factors_that_never_bind_leave_every_output_identical(tiny, tmp_path):
    """Bare ground (factor 1), zero roughness (the ride curve's top speed = the vehicle's) and
    fordable water: every raster equals the run without the layers, value for value."""
    base, _ = _run(tiny, tmp_path / "base")
    lc = _land_cover(tiny.parent, np.full((H, W), 60))
    rms = write_raster(tiny.parent / "rms.tif", np.zeros((H, W), np.float32))
    depth = write_raster(tiny.parent / "depth.tif", np.full((H, W), 0.2, np.float32))
    got, m = _run(tiny, tmp_path / "f", land_cover={"path": str(lc)}, roughness=str(rms), water_depth=str(depth))
    assert set(got) == set(base)
    for name in base:
        np.testing.assert_array_equal(got[name], base[name], err_msg=name)
    assert "lc.tif" in json.dumps(m["inputs"])


def test_a_speed_factor_is_the_cells_maximum_speed(tiny, tmp_path):
    """Tree cover (factor 0.4) on the east half: those cells are what the model gives a 32 km/h
    vehicle (both ways and in every heading), limited by vegetation where that vehicle is at its
    top speed; the west half is the unchanged map."""
    codes = np.full((H, W), 30, np.uint8)          # grassland: 0.85 x 80 = 68 km/h
    codes[:, 32:] = 10
    lc = _land_cover(tiny.parent, codes)
    got, _ = _run(tiny, tmp_path / "f", land_cover={"path": str(lc)})
    slow = yaml.safe_load(tiny.read_text())
    slow_v = _vehicle(tmp_path, max_speed_kph=VMAX * TREE)
    grass_v = _vehicle(tmp_path, max_speed_kph=VMAX * 0.85)
    slow_cfg = tiny.parent / "slow.yaml"
    slow_cfg.write_text(yaml.safe_dump({**slow, "vehicle": str(slow_v)}))
    grass_cfg = tiny.parent / "grass.yaml"
    grass_cfg.write_text(yaml.safe_dump({**slow, "vehicle": str(grass_v)}))
    tree, _ = _run(slow_cfg, tmp_path / "tree")
    grass, _ = _run(grass_cfg, tmp_path / "grass")
    east, west = np.s_[:, :, 32:], np.s_[:, :, :32]
    for name in ("speed_made_good_kph", "go_nogo", "speed_by_heading_kph"):
        np.testing.assert_array_equal(got[name][east], tree[name][east], err_msg=name)
        np.testing.assert_array_equal(got[name][west], grass[name][west], err_msg=name)
    lf, lf_tree = got["limiting_factor"][0], tree["limiting_factor"][0]
    at_top = lf_tree[:, 32:] == 1
    assert at_top.sum() > 20
    assert (lf[:, 32:][at_top] == 10).all()
    assert (lf[:, 32:][~at_top] == lf_tree[:, 32:][~at_top]).all()
    assert got["speed_made_good_kph"][0][:, 32:].max() <= VMAX * TREE + 1e-4


def test_water_is_nogo_unless_the_vehicle_fords_it(tiny, tmp_path):
    codes = np.full((H, W), 60, np.uint8)
    codes[10:16, :] = 80                                # a river across the theatre
    lc = _land_cover(tiny.parent, codes)
    depth = np.full((H, W), np.nan, np.float32)
    depth[10:16, :32] = 0.3                             # the light 4x4 fords 0.5 m
    depth[10:16, 32:] = 1.0
    depth[30:34, 10:20] = 0.8                           # a flooded field, not water on the map
    dp = write_raster(tiny.parent / "depth.tif", np.nan_to_num(depth, nan=-9999.0))
    base, _ = _run(tiny, tmp_path / "base")
    only_lc, _ = _run(tiny, tmp_path / "lc", land_cover={"path": str(lc)})
    got, m = _run(tiny, tmp_path / "f", land_cover={"path": str(lc)}, water_depth=str(dp))
    lf, go = got["limiting_factor"][0], got["go_nogo"][0]
    assert (only_lc["limiting_factor"][0][10:16] == 11).all() and (only_lc["go_nogo"][0][10:16] == 0).all()
    np.testing.assert_array_equal(lf[10:16, :32], base["limiting_factor"][0][10:16, :32])   # fordable
    assert (lf[10:16, 32:] == 11).all() and (go[10:16, 32:] == 0).all()
    assert (lf[30:34, 10:20] == 11).all()
    assert (got["speed_by_heading_kph"][:, 10:16, 32:] == 0).all()
    assert m["summary"]["limiting_factor_cells"]["water"] == 6 * 32 + 4 * 10


def test_a_road_is_a_firm_surface_and_a_bridge(tiny, tmp_path):
    """A track (40 km/h for the light 4x4) along row 3 (the water strip) and column 56 (through the
    peat): its cells give what a 40 km/h vehicle gives on paved cells."""
    import geopandas as gpd
    from shapely.geometry import LineString

    y3 = Y0 - 3.5 * RES
    x56 = X0 + 56.5 * RES
    lines = [LineString([(X0 + 2 * RES, y3), (X0 + 60 * RES, y3)]),
             LineString([(x56, Y0 - 10 * RES), (x56, Y0 - 40 * RES)])]
    gpkg = tiny.parent / "roads.gpkg"
    gpd.GeoDataFrame({"kind": ["dirt", "dirt"]}, geometry=lines, crs=UTM).to_file(gpkg, layer="roads")
    got, m = _run(tiny, tmp_path / "f", roads={"path": str(gpkg), "class_field": "kind", "classes": {"dirt": "track"}})
    road = np.zeros((H, W), bool)
    road[3, 2:60] = True
    road[10:40, 56] = True
    # the oracle: the same theatre with those cells paved, for a vehicle whose top speed is 40 km/h
    with rasterio.open(tiny.parent / "uscs.tif") as ds:
        cls, prof = ds.read(1), ds.profile
    cls[road] = 21
    with rasterio.open(tiny.parent / "paved.tif", "w", **prof) as ds:
        ds.write(cls, 1)
    data = yaml.safe_load(tiny.read_text())
    data["inputs"]["uscs"] = "paved.tif"
    data["vehicle"] = str(_vehicle(tmp_path, max_speed_kph=40.0))
    oracle_cfg = tiny.parent / "paved.yaml"
    oracle_cfg.write_text(yaml.safe_dump(data))
    paved, _ = _run(oracle_cfg, tmp_path / "paved")
    burned = got["limiting_factor"][0] == 12
    assert (road & burned).sum() >= 0.9 * road.sum()
    on = road & (got["go_nogo"][0] == 1)
    assert on.sum() == road.sum()                       # the water strip is bridged, the peat firm
    for name in ("speed_made_good_kph", "go_nogo"):
        np.testing.assert_array_equal(got[name][0][road], paved[name][0][road], err_msg=name)
    assert m["summary"]["limiting_factor_cells"]["road"] >= road.sum() - 2


def test_built_up_is_closed_off_road_and_open_along_its_roads(tiny, tmp_path):
    """WorldCover built-up (factor 0, as Esri's FACC table gives it): NOGO by land cover; a road
    through it is GO at the road speed."""
    import geopandas as gpd
    from shapely.geometry import LineString

    codes = np.full((H, W), 60, np.uint8)
    codes[30:40, 10:30] = 50
    lc = _land_cover(tiny.parent, codes)
    y = Y0 - 35.5 * RES
    gpkg = tiny.parent / "street.gpkg"
    gpd.GeoDataFrame({"c": [1]}, geometry=[LineString([(X0 + 5 * RES, y), (X0 + 35 * RES, y)])], crs=UTM).to_file(gpkg)
    got, _ = _run(tiny, tmp_path / "f", land_cover={"path": str(lc)},
                  roads={"path": str(gpkg), "class_field": "c", "classes": {1: "secondary"}})
    lf, go, smg = got["limiting_factor"][0], got["go_nogo"][0], got["speed_made_good_kph"][0]
    town = np.zeros((H, W), bool)
    town[30:40, 10:30] = True
    street = np.zeros((H, W), bool)
    street[35, 5:35] = True
    assert (lf[town & ~street] == 10).all() and (go[town & ~street] == 0).all() and (smg[town & ~street] == 0).all()
    assert (go[town & street] == 1).all() and (lf[town & street] == 12).all()
    assert smg[street].max() <= 65.0 + 1e-4                  # the light 4x4 on a secondary road


def test_dense_stems_stop_a_light_vehicle_not_one_that_pushes_them_over(tiny, tmp_path):
    table = tiny.parent / "stands.csv"
    table.write_text("code,name,water,wetland,built_up,stem_spacing_m,stem_diameter_m,speed_factor,rule\n"
                     "1,open,0,0,0,,,,none\n"
                     "2,thicket,0,0,0,1.5,0.15,,test: 15 cm stems 1.5 m apart\n"
                     "3,open stand,0,0,0,6.0,0.3,,test: 30 cm stems 6 m apart\n")
    codes = np.ones((H, W), np.uint8)
    codes[:, 20:30] = 2
    codes[:, 40:50] = 3
    lc = _land_cover(tiny.parent, codes)
    spec = {"path": str(lc), "table": str(table)}
    light, _ = _run(tiny, tmp_path / "light", land_cover=spec)
    assert (light["limiting_factor"][0][:, 20:30] == 10).all() and (light["go_nogo"][0][:, 20:30] == 0).all()
    v_stand = 3.6 * 3.4 * (math.sqrt(6.25 + 2 * (36.0 / 2.2) / 3.4) - 2.5)     # 18.17 km/h, by hand
    assert light["speed_made_good_kph"][0][:, 40:50].max() <= v_stand + 1e-4
    m113, _ = _run(tiny, tmp_path / "m113", land_cover=spec, _top={"vehicle": str(M113)})
    m113_base, _ = _run(tiny, tmp_path / "m113b", _top={"vehicle": str(M113)})
    # 15 cm stems are below the M113's 20 cm override diameter, 30 cm are not (2.69 m wide: 6 m passes)
    np.testing.assert_array_equal(m113["speed_made_good_kph"][0][:, 20:30], m113_base["speed_made_good_kph"][0][:, 20:30])
    lam = 36.0 / (2.69 + 0.3)
    v_m113 = 3.6 * 3.4 * (math.sqrt(6.25 + 2 * lam / 3.4) - 2.5)
    assert m113["speed_made_good_kph"][0][:, 40:50].max() <= v_m113 + 1e-4
    assert (m113["limiting_factor"][0][:, 40:50] == 10).any()


def test_ride_caps_speed_where_the_ground_is_rough(tiny, tmp_path):
    rms = np.full((H, W), 0.0, np.float32)
    rms[:, 32:] = 0.125                                  # beyond the light 4x4's curve (10 km/h from 0.1 m on)
    rp = write_raster(tiny.parent / "rms.tif", rms)
    got, _ = _run(tiny, tmp_path / "f", roughness={"path": str(rp)})
    data = yaml.safe_load(tiny.read_text())
    data["vehicle"] = str(_vehicle(tmp_path, max_speed_kph=10.0))
    cfg25 = tiny.parent / "v10.yaml"
    cfg25.write_text(yaml.safe_dump(data))
    v25, _ = _run(cfg25, tmp_path / "v25")
    np.testing.assert_array_equal(got["speed_made_good_kph"][0][:, 32:], v25["speed_made_good_kph"][0][:, 32:])
    assert (got["limiting_factor"][0][:, 32:][v25["limiting_factor"][0][:, 32:] == 1] == 9).all()


def test_stochastic_and_cone_index_runs_take_the_same_caps(tiny, tmp_path):
    codes = np.full((H, W), 60, np.uint8)
    codes[:, 32:] = 10
    codes[10:16, :] = 80
    lc = _land_cover(tiny.parent, codes)
    data = yaml.safe_load(tiny.read_text())
    data["vehicle"] = str(_vehicle(tmp_path, max_speed_kph=VMAX * TREE))
    slow_cfg = tiny.parent / "slow.yaml"
    slow_cfg.write_text(yaml.safe_dump(data))
    unc = {"samples": 8, "seed": 1, "correlation": "cell"}
    got, _ = _run(tiny, tmp_path / "s", land_cover={"path": str(lc)}, _top={"uncertainty": unc})
    slow, _ = _run(slow_cfg, tmp_path / "s_slow", _top={"uncertainty": unc})
    e = np.s_[:, 16:, 32:]
    for name in ("p_go", "speed_made_good_p10_kph", "speed_made_good_p50_kph", "speed_made_good_p90_kph"):
        np.testing.assert_array_equal(got[name][e], slow[name][e], err_msg=name)
    assert (got["p_go"][0][10:16] == 0).all() and (got["speed_made_good_p90_kph"][0][10:16] == 0).all()
    ci, _ = _run(tiny, tmp_path / "ci", land_cover={"path": str(lc)}, _top={"model": "cone_index"})
    ci_slow, _ = _run(slow_cfg, tmp_path / "ci_slow", _top={"model": "cone_index"})
    np.testing.assert_array_equal(ci["speed_made_good_kph"][0][16:, 32:], ci_slow["speed_made_good_kph"][0][16:, 32:])
    assert (ci["limiting_factor"][0][10:16] == 11).all()


def test_land_cover_in_another_crs_and_resolution_aligns_by_nearest(tiny, tmp_path):
    """WorldCover codes on a 10 m-class geographic grid: every map cell takes the class at its
    centre (nearest), checked away from the boundary by the class of the centre's own pixel."""
    from rasterio.warp import transform, transform_bounds

    from ngnrmm_map.factors import terrain_factors
    from ngnrmm_map.grid import target_grid

    west, south, east, north = transform_bounds(UTM, "EPSG:4326", X0 - 200, Y0 - H * RES - 200, X0 + W * RES + 200,
                                                Y0 + 200)
    res = 1.0 / 10800.0                                  # 1/3 arc-second, about 10 m
    t = Affine(res, 0, west, 0, -res, north)
    w, h = int((east - west) / res) + 1, int((north - south) / res) + 1
    lon = west + (np.arange(w) + 0.5) * res
    lat = north - (np.arange(h) + 0.5) * res
    # classes by longitude band and latitude band: 10 | 30 | 40, 80 below a latitude
    lon_cut = np.quantile(lon, [0.35, 0.7])
    codes = np.where(lon[None, :] < lon_cut[0], 10, np.where(lon[None, :] < lon_cut[1], 30, 40)).repeat(h, 0)
    codes[lat < np.quantile(lat, 0.25)] = 80
    path = tiny.parent / "worldcover.tif"
    with rasterio.open(path, "w", driver="GTiff", width=w, height=h, count=1, dtype="uint8", crs="EPSG:4326",
                       transform=t, nodata=0) as ds:
        ds.write(codes.astype(np.uint8), 1)
    data = yaml.safe_load(tiny.read_text())
    data["inputs"]["land_cover"] = {"path": str(path), "table": "worldcover"}
    cfg = tiny.parent / "wc.yaml"
    cfg.write_text(yaml.safe_dump(data))
    run = load_run(cfg)
    grid = target_grid(run)
    _, layers, _ = terrain_factors(run, grid, 32)
    got = np.asarray(layers["land_cover"].compute())
    rows, cols = np.mgrid[0:H, 0:W]
    xs, ys = X0 + (cols + 0.5) * RES, Y0 - (rows + 0.5) * RES
    lo, la = transform(UTM, "EPSG:4326", xs.ravel(), ys.ravel())
    pc = np.floor((np.array(lo) - west) / res).astype(int).reshape(H, W)
    pr = np.floor((north - np.array(la)) / res).astype(int).reshape(H, W)
    expected = codes[pr, pc]
    # a centre more than one source pixel from a boundary must take its own pixel's class
    near = np.zeros((H, W), bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            near |= codes[np.clip(pr + dr, 0, h - 1), np.clip(pc + dc, 0, w - 1)] != expected
    assert (~near).sum() > 0.9 * H * W
    np.testing.assert_array_equal(got[~near], expected[~near])
    assert set(np.unique(got)) == {10, 30, 40, 80}


def test_roughness_from_a_finer_dem_is_its_detrended_rms(tiny, tmp_path):
    """A 7.5 m DEM (4 x 4 samples per 30 m cell): a tilted plane plus a checkerboard of +-2 cm
    over the west half, the plane alone over the east. The checkerboard is orthogonal to a plane
    on an even block, so the detrended RMS is 0.02 m west and 0 east; a 20 m DEM (1.5 per cell)
    is refused."""
    from ngnrmm_map.factors import terrain_factors
    from ngnrmm_map.grid import target_grid

    k = 4
    yy, xx = np.mgrid[0:H * k, 0:W * k]
    z = 300.0 + 0.3 * xx - 0.1 * yy + np.where(xx < W * k // 2, 0.02 * (-1.0) ** (xx + yy), 0.0)
    fine = write_raster(tiny.parent / "fine_dem.tif", z.astype(np.float64), transform=Affine(RES / k, 0, X0, 0, -RES / k, Y0),
                        dtype="float64")
    data = yaml.safe_load(tiny.read_text())
    data["inputs"]["roughness"] = {"from_dem": {"path": str(fine)}}
    cfg = tiny.parent / "fine.yaml"
    cfg.write_text(yaml.safe_dump(data))
    run = load_run(cfg)
    _, layers, _ = terrain_factors(run, target_grid(run), 32)
    rms = np.asarray(layers["roughness"].compute())
    np.testing.assert_allclose(rms[:, :W // 2], 0.02, rtol=1e-4)
    np.testing.assert_allclose(rms[:, W // 2:], 0.0, atol=1e-5)
    got, _ = _run(cfg, tmp_path / "f")
    # 20 mm on the light 4x4's curve: 80 - 30 (20 - 10) / 15 = 60 km/h
    assert got["speed_made_good_kph"][0][:, :W // 2].max() <= 60.0 + 1e-3
    coarse = write_raster(tiny.parent / "dem20.tif", z[::3, ::3][:H * 2 // 3 + 1, :W * 2 // 3 + 1].astype(np.float32),
                          transform=Affine(20.0, 0, X0, 0, -20.0, Y0))
    data["inputs"]["roughness"] = {"from_dem": {"path": str(coarse)}}
    cfg.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"not at least 3 times finer than the grid's"):
        _run(cfg, tmp_path / "g")


# ----------------------------------------------------------------------------- errors
def test_a_layer_needs_its_vehicle_figure(tiny, tmp_path):
    v = yaml.safe_load(LIGHT.read_text())
    del v["ride"]
    vp = tmp_path / "noride.yaml"
    vp.write_text(yaml.safe_dump(v))
    rp = write_raster(tiny.parent / "rms.tif", np.zeros((H, W), np.float32))
    with pytest.raises(ConfigError, match=r"roughness needs the vehicle's 'ride'.*noride.yaml"):
        _run(tiny, tmp_path / "f", roughness=str(rp), _top={"vehicle": str(vp)})
    assert not (tmp_path / "f").exists()


def test_bad_land_cover_input_names_file_layer_and_problem(tiny, tmp_path):
    codes = np.full((H, W), 30, np.uint8)
    codes[5, 7] = 77
    lc = _land_cover(tiny.parent, codes)
    with pytest.raises(InputError, match=r"layer 'land_cover', file '.*lc.tif'.*\[77\] are not in the table"):
        _run(tiny, tmp_path / "f", land_cover={"path": str(lc)})
    bad = tiny.parent / "bad.csv"
    bad.write_text("code,name,water,wetland,built_up,stem_spacing_m,stem_diameter_m,speed_factor,rule\n"
                   "1,a,0,0,0,,,0.5,x\n2,b,0,0,0,3.0,,,x\n")
    with pytest.raises(ConfigError, match=r"bad.csv', line 3 \(code '2'\): give both stem_spacing_m"):
        _run(tiny, tmp_path / "g", land_cover={"path": str(lc), "table": str(bad)})
    rms = np.zeros((H, W), np.float32)
    rms[40, 3] = -0.1
    rp = write_raster(tiny.parent / "rms.tif", rms)
    with pytest.raises(InputError, match=r"layer 'roughness', file '.*rms.tif'.*row 40, column 3 \(-0.1\)"):
        _run(tiny, tmp_path / "h", roughness=str(rp))
    assert not any((tmp_path / n).exists() for n in ("f", "g", "h"))


def test_the_sample_run_uses_land_cover_roughness_and_roads():
    data = yaml.safe_load((REPO / "configs/sample.yaml").read_text())
    assert {"land_cover", "roughness", "roads"} <= set(data["inputs"])
    for key in ("land_cover", "roughness", "roads"):
        assert (REPO / data["inputs"][key]["path"]).is_file()


def test_bad_roads_name_the_file_and_the_problem(tiny, tmp_path):
    import geopandas as gpd
    from shapely.geometry import LineString

    gpkg = tiny.parent / "r.gpkg"
    gpd.GeoDataFrame({"kind": ["paved"]}, geometry=[LineString([(X0 + 100, Y0 - 100), (X0 + 900, Y0 - 900)])],
                     crs=UTM).to_file(gpkg)
    with pytest.raises(InputError, match=r"layer 'roads', file '.*r.gpkg': no feature's 'kind' is a key of classes "
                                         r"\(dirt\); values found: \['paved'\]"):
        _run(tiny, tmp_path / "f", roads={"path": str(gpkg), "class_field": "kind", "classes": {"dirt": "track"}})
    with pytest.raises(InputError, match=r"has no field 'highway' \(fields: kind\)"):
        _run(tiny, tmp_path / "g", roads={"path": str(gpkg), "class_field": "highway", "classes": {"x": "track"}})
    with pytest.raises(ConfigError, match=r"non_soil.rock_paved is 'nogo'; set it to firm"):
        _run(tiny, tmp_path / "h", roads={"path": str(gpkg), "class_field": "kind", "classes": {"paved": "primary"}},
             _top={"model": {"name": "simple_terramechanics", "non_soil": {"rock_paved": "nogo"}}})
    assert not any((tmp_path / n).exists() for n in ("f", "g", "h"))
