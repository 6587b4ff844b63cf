"""Synthetic measurement tables for validate: the baseline model on conditions whose hidden truth
differs in one mechanism, plus measurement noise.

The hidden truths are written here in forms that differ from the catalogue's terms (a stiffness
that falls with |slip| rather than an exponent that grows, a linear rise of stiffness with pass
number rather than a power law, an exponential strength loss above saturation 0.7 rather than a
linear ramp, a hyperbolic friction loss above 20 % slope, a stiffness that follows tire pressure),
so no test passes by knowing its own answer.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from ngnrmm_map.model import evaluate_cells
from ngnrmm_map.table import prepare_rows


def conditions(n=160, seed=0, confound=False):
    rng = np.random.default_rng(seed)
    uscs = rng.choice(["SM", "SC", "ML", "CL"], n)
    moist = np.where(np.isin(uscs, ["SM", "SC"]), rng.uniform(6, 22, n), rng.uniform(12, 38, n))
    slip = rng.uniform(0.02, 0.7, n)
    slope = rng.uniform(0, 40, n)
    if confound:  # a slope-climb series: slip rises with slope
        slope = 5 + 50 * slip + rng.normal(0, 1.5, n)
    return pd.DataFrame({
        "test_id": [f"t{i // 4}" for i in range(n)],
        "uscs": uscs, "moisture_pct": moist, "dry_density_g_cm3": rng.uniform(1.25, 1.6, n),
        "wheel_radius_m": 0.33, "wheel_width_m": 0.22, "tire_deflection_m": 0.01, "lug_fraction": 0.5,
        "load_N": rng.uniform(2500, 5000, n), "slip": slip, "slope_pct": slope,
        "pass_number": rng.integers(1, 6, n), "tire_pressure_kPa": rng.uniform(100, 250, n),
    })


def hidden_truth(df, db, effect, magnitude=1.0, noise=1.0, seed=1):
    """Measured sinkage, drawbar pull and motion resistance under a hidden effect."""
    prep = prepare_rows(df, db=db)
    out = {q: np.full(len(df), np.nan) for q in ("sinkage_m", "drawbar_pull_N", "motion_resistance_coef")}
    for rows, gear, soil, grade, slip, cov in prep.groups:
        s = soil
        kmult = np.ones(int(rows.sum()))
        smult = np.ones(int(rows.sum()))
        if effect == "slip_stiffness":
            kmult = 1.0 - 0.6 * magnitude * np.abs(cov["slip"])
        elif effect == "passes":
            kmult = 1.0 + 0.35 * magnitude * (cov["pass_number"] - 1)
        elif effect == "wet":
            smult = np.exp(-4.0 * magnitude * np.clip(cov["saturation"] - 0.7, 0, None))
            kmult = smult
        elif effect == "steep":
            smult = 1.0 / (1.0 + 2.5 * magnitude * np.clip(cov["slope_pct"] / 100 - 0.2, 0, None))
        elif effect == "hidden":
            kmult = (cov["tire_pressure_kPa"] / 175.0) ** (-1.2 * magnitude)
        s = dataclasses.replace(s, k1=s.k1 * kmult, k2=s.k2 * kmult, c=s.c * smult,
                                phi=np.arctan(np.tan(s.phi) * smult))
        o = evaluate_cells(s, gear, grade, slip=slip)
        for q in out:
            out[q][rows] = o[q]
    rng = np.random.default_rng(seed)
    res = df.copy()
    res["sinkage_m"] = out["sinkage_m"] * (1 + 0.04 * noise * rng.standard_normal(len(df)))
    res["drawbar_pull_N"] = out["drawbar_pull_N"] + 0.015 * noise * df["load_N"] * rng.standard_normal(len(df))
    res["motion_resistance_coef"] = out["motion_resistance_coef"] + 0.004 * noise * rng.standard_normal(len(df))
    return res
