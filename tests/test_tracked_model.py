"""Tracked gear in the ST cell: the compiled model against the track laws and hand numbers, in
tables (predict rows and the M113), in maps (chunk invariance) and in the cone-index model.

The laws themselves are checked by hand in tests/test_track_physics.py; here the cell that maps
and tables run must give the same numbers (rtol 1e-12 where the cell evaluates the same closed
form, 1e-9 where a solver is involved).
"""

import math

import numpy as np
import pandas as pd
import pytest
import rasterio
import yaml

import oracle
from ngnrmm_map.config import ModelOptions, load_run, load_vehicle
from ngnrmm_map.models.cone_index import cone_index_vehicle, evaluate_cells_ci
from ngnrmm_map.models.gear import Gear
from ngnrmm_map.models.simple_terramechanics import evaluate_cells
from ngnrmm_map.models.soil import soil_from_parameters
from ngnrmm_map.pipeline import run_pipeline
from ngnrmm_map.table import predict_frame

from conftest import REPO, make_theatre, track_traction_coef

M113 = load_vehicle(REPO / "configs/vehicles/tracked_m113.yaml")
#: Wong's dry sand (kc 0.99 kN/m^2.1, kphi 1528.43 kN/m^3.1, n 1.1, c 1.04 kPa, phi 28 deg), K 25 mm
SAND = (1.1, 0.99, 1528.43, 1.04, 28.0, 0.025)


def test_uniform_pressure_track_in_the_cell_equals_the_laws_and_the_hand_example():
    g = Gear.from_vehicle(M113, "uniform_pressure")
    W_t = M113.track_load_N                                   # 12338 kg x 9.80665 / 2 = 60497.2 N
    assert g.wheel_load == pytest.approx(60497.2, rel=1e-5) and g.n_axles == 1.0
    soil = soil_from_parameters(*SAND, g.width)
    out = evaluate_cells(soil, g, np.array([0.0, 0.1, 0.25]))
    k = 0.99e3 / 0.38 + 1528.43e3                             # Bekker k for b = 0.38 m
    p = W_t / (0.38 * 2.67)                                   # 59,626.7 Pa
    z = (p / k) ** (1 / 1.1)                                  # 0.052311 m (test_track_physics by hand)
    assert out["sinkage_m"][0] == pytest.approx(z, rel=1e-12) and z == pytest.approx(0.052311, rel=1e-5)
    # compaction resistance z/(L (n+1)) for one layer at equilibrium (= 564.42 N / W_t)
    assert out["motion_resistance_coef"][0] == pytest.approx(z / (2.67 * 2.1), rel=1e-12)
    assert out["motion_resistance_coef"][0] * W_t == pytest.approx(564.42, rel=1e-4)
    mu_t = float(track_traction_coef(0.2, 0.38, 2.67, W_t, 1040.0, math.tan(math.radians(28.0)), 0.025))
    assert out["traction_coef"][0] == pytest.approx(mu_t, rel=1e-12) and mu_t == pytest.approx(0.523442, rel=1e-5)
    # the vehicle's drawbar pull: dp x W (two tracks)
    assert out["drawbar_pull_N"][0] == pytest.approx(out["dp_coef"][0] * 2 * W_t, rel=1e-12)
    # traction-limited slope: mu_t - mu_soil - mu_vehicle
    assert out["max_slope_traction_pct"][0] == pytest.approx(100 * (mu_t - z / (2.67 * 2.1) - 0.04), rel=1e-12)
    assert np.all(out["go"] == 1) and np.all(np.diff(out["speed_kph"]) < 0)


def test_road_wheels_track_is_the_wheel_model_with_the_tracks_thrust():
    g = Gear.from_vehicle(M113, "road_wheels")
    assert g.radius == pytest.approx(0.305 + 0.04) and g.n_axles == 5 and g.deflection == 0.0
    assert g.wheel_load * g.n_axles == pytest.approx(M113.track_load_N, rel=1e-12)
    soil = soil_from_parameters(*SAND, g.width)
    out = evaluate_cells(soil, g, np.array([0.0, 0.2]))
    # sinkage and compaction: the wheel oracle (bisection) for a rigid r + t wheel at W_t / 5 in one rut
    wheel = Gear(radius=g.radius, width=g.width, deflection=0.0, wheel_load=g.wheel_load, n_axles=5.0)
    ref = oracle.evaluate_cells(soil, wheel, np.array([0.0, 0.2]))
    np.testing.assert_allclose(out["sinkage_m"], ref["sinkage_m"], rtol=1e-9)
    np.testing.assert_allclose(out["motion_resistance_coef"], ref["motion_resistance_coef"], rtol=1e-8)
    # thrust over the track's b x L with W_t, as the uniform-pressure track
    mu_t = float(track_traction_coef(0.2, 0.38, 2.67, M113.track_load_N, 1040.0, math.tan(math.radians(28.0)),
                                           0.025))
    assert out["traction_coef"][0] == pytest.approx(mu_t, rel=1e-12)
    # deeper ruts and more resistance than the uniform track (five road wheels, ~1 m of contact)
    u = evaluate_cells(soil, Gear.from_vehicle(M113, "uniform_pressure"), np.array([0.0, 0.2]))
    assert np.all(out["sinkage_m"] > 1.5 * u["sinkage_m"])
    assert np.all(out["motion_resistance_coef"] > u["motion_resistance_coef"])


def test_predict_track_rows_and_the_m113_by_name(tmp_path):
    rows = pd.DataFrame({
        "running_gear": ["track", "track", "", ""],
        "track_width_m": [0.38, 0.38, np.nan, np.nan], "track_length_m": [2.67, 2.67, np.nan, np.nan],
        "load_N": [M113.track_load_N, M113.track_load_N, np.nan, np.nan],
        "n_road_wheels": [5, 5, np.nan, np.nan], "road_wheel_radius_m": [0.305, 0.305, np.nan, np.nan],
        "track_thickness_m": [0.04, 0.04, np.nan, np.nan],
        "vehicle": ["", "", "tracked_m113", "tracked_m113"],
        "soil_n": 1.1, "soil_kc_kN_m_n1": 0.99, "soil_kphi_kN_m_n2": 1528.43, "soil_c_kPa": 1.04,
        "soil_phi_deg": 28.0, "soil_K_m": 0.025, "lug_fraction": [0.3, 0.3, np.nan, np.nan], "slip": 0.2,
        "slope_pct": [0, 10, 0, 10]})
    for model in ("uniform_pressure", "road_wheels"):
        res = predict_frame(rows, options=ModelOptions(track_model=model))
        # explicit rows (no powertrain: a single track) and the named M113 share soil and gear
        np.testing.assert_allclose(res["sinkage_m"][:2], res["sinkage_m"][2:], rtol=1e-12)
        np.testing.assert_allclose(res["traction_coef"][:2], res["traction_coef"][2:], rtol=1e-12)
        np.testing.assert_allclose(res["motion_resistance_coef"][:2], res["motion_resistance_coef"][2:], rtol=1e-12)
        # a single track's drawbar pull is dp x its load; the vehicle's is dp x its weight
        np.testing.assert_allclose(res["drawbar_pull_N"][:2], res["dp_coef"][:2] * M113.track_load_N, rtol=1e-12)
        assert res["speed_kph"][:2].isna().all() and (res["go"][2:] == 1).all()
    a = predict_frame(rows, options=ModelOptions(track_model="uniform_pressure"))
    b = predict_frame(rows, options=ModelOptions(track_model="road_wheels"))
    assert (b["sinkage_m"] > a["sinkage_m"]).all()


def test_track_rows_need_their_columns(tmp_path):
    from ngnrmm_map.errors import InputError
    rows = pd.DataFrame({"running_gear": ["track"], "track_width_m": [0.38], "load_N": [6e4], "soil_n": 1.1,
                         "soil_kc_kN_m_n1": 0.99, "soil_kphi_kN_m_n2": 1528.43, "soil_c_kPa": 1.04, "soil_phi_deg": 28.0,
                         "soil_K_m": 0.025})
    with pytest.raises(InputError, match="track_length_m"):
        predict_frame(rows)
    rows["track_length_m"] = 2.67
    with pytest.raises(InputError, match="n_road_wheels"):
        predict_frame(rows, options=ModelOptions(track_model="road_wheels"))
    rows["running_gear"] = "tank"
    with pytest.raises(InputError, match="running_gear must be 'wheel' or 'track'"):
        predict_frame(rows)


@pytest.mark.parametrize("track_model", ["uniform_pressure", "road_wheels"])
def test_m113_map_invariant_to_chunks(tmp_path, track_model):
    cfg = make_theatre(tmp_path / "t")
    d = yaml.safe_load(cfg.read_text())
    d["vehicle"] = "tracked_m113"
    d.setdefault("model", {})["track_model"] = track_model
    cfg.write_text(yaml.safe_dump(d))
    a = run_pipeline(load_run(cfg), out_dir=tmp_path / "a", chunks=16, progress=False, quicklook=False)
    run_pipeline(load_run(cfg), out_dir=tmp_path / "b", chunks=48, progress=False, quicklook=False)
    for name in ("go_nogo.tif", "speed_made_good_kph.tif", "limiting_factor.tif", "speed_by_heading_kph.tif"):
        with rasterio.open(tmp_path / "a" / name) as x, rasterio.open(tmp_path / "b" / name) as y:
            np.testing.assert_array_equal(x.read(), y.read(), err_msg=name)
    with rasterio.open(tmp_path / "a" / "go_nogo.tif") as ds:
        assert ds.tags()["vehicle"] == "tracked_m113" and ds.tags()["run_id"] == a["run_id"]
        go = ds.read(1)
    assert (go == 1).any() and (go == 0).any()


def test_cone_index_model_runs_the_m113():
    p = cone_index_vehicle(M113)
    # the M113's tracked mobility index by hand (NRMM form [(CPF WF)/(TkF GF) + BF - CF] EF TrF):
    # W = 12,338 kg = 27,200.63 lb; L = 2.67 m = 105.1181 in; b = 0.38 m = 14.96063 in;
    # CPF = W / (2 L b) = 27,200.63 / 3145.27 = 8.648118; WF = 1.0 (W < 50,000 lb); TkF = b / 100
    # = 0.1496063; GF = 1.0 (grouser 0); BF = (W / 10) / (10 bogies x 0.0581 m2 = 90.05518 in2)
    # = 2720.063 / 900.5518 = 3.020441; CF = 0.43 m = 16.92913 in / 10 = 1.692913; 205 kW = 274.9 hp
    # over 13.600 short tons = 20.2 hp/ton (EF = 1.0), automatic (TrF = 1.0):
    # MI = 8.648118 / 0.1496063 + 3.020441 - 1.692913 = 57.80584 + 1.327528 = 59.13337.
    # VCI1 by the published tracked relation 7.0 + 0.2 MI - 39.2 / (MI + 5.6) (NRMM II; Priddy &
    # Willoughby 2006): 7.0 + 11.82667 - 39.2 / 64.73337 = 18.22111 psi. Tolerance 1e-4: the hand
    # values' 7 significant digits
    assert p.tracked
    assert p.mobility_index == pytest.approx(59.13337, abs=1e-4)
    assert p.vci1_psi == pytest.approx(18.22111, abs=1e-4)
    g = Gear.from_vehicle(M113)
    cls = np.array([10, 10, 21])                              # CL dry, CL wet, rock/paved
    out = evaluate_cells_ci(cls, np.array([15.0, 45.0, 5.0]), np.full(3, 15.0), g, M113, np.full(3, 0.05))
    assert out["rci_psi"][0] > p.vci1_psi > out["rci_psi"][1]
    assert list(out["go"]) == [1.0, 0.0, 1.0] and np.isnan(out["go_50_passes"]).all()
    # the stand-in for tracked traction on GO soil is the firm-surface curve: same speed as paved
    assert out["speed_kph"][0] == pytest.approx(out["speed_kph"][2], rel=1e-12)
