"""The fused numba kernel against the numpy reference (evaluate_cells(backend="numpy"))."""

import numpy as np
import pytest

from ngnrmm_map.config import load_vehicle
from ngnrmm_map.model import Gear, evaluate_cells, soil_from_database, soil_from_parameters
from ngnrmm_map.soil.database import SoilDatabase

from conftest import REPO

DB = SoilDatabase.from_csv(REPO / "configs" / "st_database.csv")
FIELDS = ("sinkage_m", "motion_resistance_coef", "traction_coef", "dp_coef", "drawbar_pull_N",
          "max_slope_traction_pct", "operating_slip", "max_slope_power_pct", "speed_up_mps",
          "speed_down_mps", "speed_kph", "go", "buried", "pz_extrapolated", "limiting_factor")
#: the reference bisects to ~1e-13; the kernel's Newton stops at 1e-10 in ln z and 1e-12 in slip
RTOL = 1e-8


def _compare(a, b):
    for k in FIELDS:
        x, y = np.asarray(a[k], float), np.asarray(b[k], float)
        np.testing.assert_array_equal(np.isfinite(x), np.isfinite(y), err_msg=k)
        f = np.isfinite(x)
        scale = max(1.0, float(np.median(np.abs(x[f])))) if f.any() else 1.0
        np.testing.assert_allclose(y[f], x[f], rtol=RTOL, atol=1e-9 * scale, err_msg=k)


@pytest.mark.parametrize("vname", ["light_utility_4x4", "hmmwv_m1097", "wheeled_8x8"])
def test_kernel_equals_reference_on_database_soils(vname):
    g = Gear.from_vehicle(load_vehicle(REPO / f"configs/vehicles/{vname}.yaml"))
    rng = np.random.default_rng(7)
    n = 20000
    cls = rng.choice(list(range(0, 16)) + [20, 21, 22], n)
    s = soil_from_database(DB, cls, rng.uniform(3, 60, n), rng.uniform(0.6, 1.8, n), rng.uniform(-3, 10, n),
                           rng.uniform(0.05, 2, n), g.width, g.lug_fraction)
    grade = rng.uniform(0, 0.7, n)
    _compare(evaluate_cells(s, g, grade, backend="numpy"), evaluate_cells(s, g, grade))


def test_kernel_equals_reference_for_table_rows_with_extensions():
    rng = np.random.default_rng(3)
    n = 5000
    width = rng.uniform(0.05, 0.4, n)
    s = soil_from_parameters(rng.uniform(0.3, 1.6, n), rng.uniform(0, 50, n), rng.uniform(200, 6000, n),
                             rng.uniform(0, 15, n), rng.uniform(15, 40, n), rng.uniform(0.005, 0.04, n), width)
    g = Gear(radius=rng.uniform(0.05, 0.6, n), width=width, deflection=rng.uniform(0, 0.03, n),
             wheel_load=rng.uniform(10, 20000, n), n_axles=rng.integers(1, 4, n).astype(float), lug_fraction=0.5)
    slip = rng.uniform(-1, 1, n)
    ext = [{"name": "slip_sinkage", "parameters": {"n1_drive": 0.5, "n1_brake": 0.9}},
           {"name": "bulldozing", "parameters": {"a": 1.2}},
           {"name": "slope_degradation", "parameters": {"loss": 0.4}}]
    grade = rng.uniform(0, 0.5, n)
    _compare(evaluate_cells(s, g, grade, slip=slip, extensions=ext, backend="numpy"),
             evaluate_cells(s, g, grade, slip=slip, extensions=ext))


@pytest.mark.parametrize("opts", [{}, {"pressure_sinkage": "bernstein", "second_layer": False},
                                  {"frozen_below_c": 2.0, "non_soil": {"urban": "nogo", "water": "firm"}}])
def test_soil_kernel_equals_reference(opts):
    from ngnrmm_map.config import ModelOptions
    options = ModelOptions(**opts)
    rng = np.random.default_rng(11)
    n = 30000
    cls = rng.choice(list(range(0, 16)) + [20, 21, 22, 30], n)
    w = rng.uniform(0, 80, n)
    w[::97] = np.nan
    rho = rng.uniform(0.5, 2.0, n)
    temp = rng.uniform(-5, 10, n)
    depth = np.where(rng.random(n) < 0.1, np.inf, rng.uniform(0.0, 2.5, n))
    ref = soil_from_database(DB, cls, w, rho, temp, depth, 0.22, 0.3, options, backend="numpy")
    fast = soil_from_database(DB, cls, w, rho, temp, depth, 0.22, 0.3, options)
    for k in ("k1", "n1", "k2", "n2", "layer_depth", "c", "phi", "K", "pmax", "saturation"):
        a, b = np.asarray(getattr(ref, k), float), np.asarray(getattr(fast, k), float)
        ok = ref.valid & ~ref.firm & ~ref.impassable if k not in ("saturation",) else np.isfinite(a)
        np.testing.assert_allclose(b[ok], a[ok], rtol=1e-12, err_msg=k)
    for k in ("firm", "impassable", "valid", "extrapolated"):
        np.testing.assert_array_equal(np.asarray(getattr(fast, k)), np.asarray(getattr(ref, k)), err_msg=k)
