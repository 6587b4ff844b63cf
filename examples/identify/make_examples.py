"""Write the synthetic example inputs of ``ngnrmm-map fit-bevameter`` and ``identify``.

Deterministic (seeded). Every curve is synthesised from stated parameters, so the commands'
outputs can be compared with the truth:

- ``plates.csv``: circular plates of 0.10 and 0.20 m diameter (Bekker b = radius 0.05, 0.10 m),
  three runs each, Bekker n 0.9, kc 300 kN/m^(n+1), kphi 2000 kN/m^(n+2); run-to-run scatter of
  k 3 %, per-point noise 1.5 % + 0.2 kPa; a 2 mm fluff offset (regime A).
- ``shear.csv``: grouser shear ring at 10, 25 and 40 kPa normal pressure, two runs each,
  c 2.0 kPa, phi 30 deg, K 0.02 m, noise 0.15 kPa.
- ``vehicle_runs.csv``: 40 path segments of the light_utility_4x4 on a soil with Bernstein
  n 1.0 and k lognormal about 600 kN/m^3 (20 % scatter along the path): each segment's sinkage
  solves the wheel's load balance and its MR coefficient is the compaction resistance
  (:mod:`ngnrmm_map.physics.wheel`), rounded to 5 decimals.
- ``coast_down.csv``: the same vehicle's coast-downs, 5 on pavement (mu_vehicle 0.02) and 20 on
  segments of that soil.

Run: ``python examples/identify/make_examples.py`` (from the repository root).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ngnrmm_map.config import GRAVITY, load_vehicle
from ngnrmm_map.physics.wheel import compaction_resistance_coef, contact_length, solve_sinkage

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]


def plates(rng):
    n, kc, kphi, z0 = 0.9, 300.0, 2000.0, 0.002
    rows = []
    run = 0
    for d in (0.10, 0.20):
        for _ in range(3):
            run += 1
            k = (kc / (d / 2) + kphi) * (1 + 0.03 * rng.standard_normal())
            z = np.linspace(0.0, 0.06, 241)
            p = k * np.maximum(z - z0, 0.0) ** n
            p = p * (1 + 0.015 * rng.standard_normal(z.size)) + 0.2 * rng.standard_normal(z.size)
            rows += [{"run": run, "plate_diameter_m": d, "sinkage_m": round(a, 6), "pressure_kPa": round(b, 4)}
                     for a, b in zip(z, p)]
    return pd.DataFrame(rows)


def shear(rng):
    c, phi, K = 2.0, 30.0, 0.02
    rows, run = [], 0
    for s in (10.0, 25.0, 40.0):
        for _ in range(2):
            run += 1
            j = np.linspace(0.0, 0.15, 151)
            tau = (c + s * np.tan(np.radians(phi))) * (1 - np.exp(-j / K)) + 0.15 * rng.standard_normal(j.size)
            rows += [{"run": run, "normal_pressure_kPa": s, "shear_displacement_m": round(a, 5),
                      "shear_stress_kPa": round(b, 4)} for a, b in zip(j, tau)]
    return pd.DataFrame(rows)


def vehicle_soil(k_kN=600.0, n=1.0):
    """Sinkage [m] and vehicle soil MR coefficient of the light_utility_4x4 on p = k z^n."""
    v = load_vehicle(REPO / "configs" / "vehicles" / "light_utility_4x4.yaml")
    k = np.asarray(k_kN, dtype=float) * 1e3                # Pa/m^n
    W_w = v.wheel_load_N
    z, _ = solve_sinkage(W_w, v.wheel.width_m, v.wheel.radius_m, v.wheel.tire_deflection_m, k, n)
    mu = compaction_resistance_coef(z, W_w, v.wheel.width_m, k, n) / v.n_axles
    return v, z, mu


def vehicle_runs(rng):
    k = 600.0 * np.exp(0.2 * rng.standard_normal(40))
    v, z, mu = vehicle_soil(k)
    return pd.DataFrame({"run": [f"seg{i + 1:02d}" for i in range(40)], "rut_depth_m": z.round(5),
                         "mr_coef": mu.round(5)})


def coast_down(rng):
    mu_vehicle = 0.02
    rows = []
    for i in range(5):
        v0 = 12.0 + rng.uniform(-1, 1)
        d = v0 ** 2 / (2 * GRAVITY * mu_vehicle)
        rows.append({"run": f"pave{i + 1}", "surface": "pavement", "rut_depth_m": "",
                     "coast_initial_speed_mps": round(v0, 3), "coast_distance_m": round(d, 3)})
    k = 600.0 * np.exp(0.2 * rng.standard_normal(20))
    v, z, mu = vehicle_soil(k)
    for i in range(20):
        v0 = 8.0 + rng.uniform(-1, 1)
        d = v0 ** 2 / (2 * GRAVITY * (mu[i] + mu_vehicle))
        rows.append({"run": f"soil{i + 1:02d}", "surface": "soil", "rut_depth_m": round(float(z[i]), 5),
                     "coast_initial_speed_mps": round(v0, 3), "coast_distance_m": round(d, 3)})
    return pd.DataFrame(rows)


def main():
    rng = np.random.default_rng(20240601)
    plates(rng).to_csv(HERE / "plates.csv", index=False)
    shear(rng).to_csv(HERE / "shear.csv", index=False)
    vehicle_runs(rng).to_csv(HERE / "vehicle_runs.csv", index=False)
    coast_down(rng).to_csv(HERE / "coast_down.csv", index=False)
    v, z, mu = vehicle_soil()
    L = float(contact_length(z, v.wheel.radius_m, v.wheel.tire_deflection_m))
    print(f"k 600, n 1.0: sinkage {float(z):.5f} m, mu_soil {float(mu):.5f}, L {L:.5f} m")


if __name__ == "__main__":
    main()
