"""Invariants of the per-cell model under physically valid random inputs (hypothesis)."""

import dataclasses

from hypothesis import given, settings
from hypothesis import strategies as st

from ngnrmm_map.config import load_vehicle
from ngnrmm_map.model import Gear, evaluate_cells, soil_from_parameters

VEHICLE = load_vehicle("configs/vehicles/light_utility_4x4.yaml")

soils = st.fixed_dictionaries({
    "n": st.floats(0.2, 1.6), "kc": st.floats(0.0, 60.0), "kphi": st.floats(100.0, 6000.0),
    "c": st.floats(0.0, 20.0), "phi": st.floats(10.0, 40.0), "K": st.floats(0.005, 0.04),
})


def _soil(s, width):
    return soil_from_parameters(s["n"], s["kc"], s["kphi"], s["c"], s["phi"], s["K"], width)


@settings(max_examples=150, deadline=None)
@given(soils, st.floats(0.0, 0.5), st.floats(0.0, 2.0), st.sampled_from(["light_utility_4x4", "hmmwv_m1097", "wheeled_8x8"]))
def test_heavier_never_faster(s, grade, extra, vname):
    v = load_vehicle(f"configs/vehicles/{vname}.yaml")
    light = Gear.from_vehicle(v)
    heavy = dataclasses.replace(light, wheel_load=light.wheel_load * (1.0 + extra))
    a = evaluate_cells(_soil(s, light.width), light, grade)
    b = evaluate_cells(_soil(s, heavy.width), heavy, grade)
    assert b["speed_kph"] <= a["speed_kph"] + 1e-6
    assert b["go"] <= a["go"]


@settings(max_examples=150, deadline=None)
@given(soils, st.floats(50.0, 20000.0), st.floats(0.0, 3.0))
def test_sinkage_monotone_in_load(s, load, extra):
    g1 = Gear(radius=0.4, width=0.25, deflection=0.02, wheel_load=load)
    g2 = dataclasses.replace(g1, wheel_load=load * (1.0 + extra))
    z1 = evaluate_cells(_soil(s, 0.25), g1, 0.0)["sinkage_m"]
    z2 = evaluate_cells(_soil(s, 0.25), g2, 0.0)["sinkage_m"]
    assert z2 >= z1 - 1e-12


@settings(max_examples=150, deadline=None)
@given(soils, st.floats(0.0, 0.6), st.floats(0.0, 0.4))
def test_steeper_never_faster_uphill(s, grade, extra):
    g = Gear.from_vehicle(VEHICLE)
    a = evaluate_cells(_soil(s, g.width), g, grade)
    b = evaluate_cells(_soil(s, g.width), g, grade + extra)
    assert b["speed_up_mps"] <= a["speed_up_mps"] + 1e-9
    assert b["go"] <= a["go"]
