"""Synthetic measurement tables for validate: the baseline model on conditions whose hidden truth
differs in one mechanism, plus measurement noise.

The hidden truths are written here in forms that differ from the catalogue's terms (a stiffness
that falls with |slip| rather than an exponent that grows, a linear rise of stiffness with pass
number rather than a power law, an exponential strength loss above saturation 0.7 rather than a
linear ramp, a hyperbolic friction loss above 20 % slope, a stiffness that follows tire pressure,
a shear strength that falls with temperature, a hyperbolic strength loss above 16 % moisture, a
global misfit of stiffness and strength), so no test passes by knowing its own answer.

``CLASSES`` are the attribution classes of ``docs/validation-method.md``: a truth, the
conditions it is measured under, and the answer ``validate`` should give.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from ngnrmm_map.models.simple_terramechanics import evaluate_cells
from ngnrmm_map.table import prepare_rows


#: explicit soils of the tables without a dry density (n, kc, kphi, c, phi, K)
EXPLICIT_SOILS = ((0.9, 12.0, 900.0, 3.0, 30.0, 0.02), (0.7, 25.0, 1400.0, 6.0, 26.0, 0.025),
                  (1.1, 5.0, 2200.0, 1.5, 33.0, 0.015))


def conditions(n=160, seed=0, confound=False, proxy=None, density=True, proxy_noise=1.0, group=4, sweep=None):
    """Test conditions, ``n`` rows in groups of ``group`` (``test_id``).

    ``sweep="slip"``: each group is one soil, moisture, density, load, slope, pass number, tire
    pressure and temperature, and its rows sweep slip evenly from 0.02 to 0.7 (a slip sweep).

    ``confound``: slope rises with slip; ``proxy="passes_follow_slip"`` / ``"slip_follows_passes"``:
    pass number and slip move together (r about 0.8; closer with ``proxy_noise`` < 1), one of them noisily; ``density=False``:
    explicit soil parameters and a moisture content, no USCS class and no dry density.
    """
    rng = np.random.default_rng(seed)
    uscs = rng.choice(["SM", "SC", "ML", "CL"], n)
    moist = np.where(np.isin(uscs, ["SM", "SC"]), rng.uniform(6, 22, n), rng.uniform(12, 38, n))
    slip = rng.uniform(0.02, 0.7, n)
    slope = rng.uniform(0, 40, n)
    passes = rng.integers(1, 6, n)
    if confound:  # a slope-climb series: slip rises with slope
        slope = 5 + 50 * slip + rng.normal(0, 1.5, n)
    if proxy == "passes_follow_slip":       # later passes were driven at higher slip, noisily
        passes = np.clip(np.round(1 + 4 * (slip - 0.02) / 0.68 + rng.normal(0, 0.8 * proxy_noise, n)), 1, 5).astype(int)
    elif proxy == "slip_follows_passes":    # slip set by the pass schedule, noisily
        slip = np.clip(0.02 + 0.68 * (passes - 1) / 4 + rng.normal(0, 0.19 * proxy_noise, n), 0.02, 0.75)
    df = pd.DataFrame({
        "test_id": [f"t{i // group}" for i in range(n)],
        "uscs": uscs, "moisture_pct": moist, "dry_density_g_cm3": rng.uniform(1.25, 1.6, n),
        "wheel_radius_m": 0.33, "wheel_width_m": 0.22, "tire_deflection_m": 0.01, "lug_fraction": 0.5,
        "load_N": rng.uniform(2500, 5000, n), "slip": slip, "slope_pct": slope,
        "pass_number": passes, "tire_pressure_kPa": rng.uniform(100, 250, n),
        "temperature_C": rng.uniform(5, 35, n),
    })
    if sweep == "slip":
        g = np.arange(n) // group
        pos = np.arange(n) - group * g
        size = np.minimum(group, n - group * g)
        for col in df.columns.drop(["test_id", "slip"]):
            df[col] = df.groupby("test_id")[col].transform("first")
        df["slip"] = 0.02 + 0.68 * pos / np.maximum(size - 1, 1)
    if not density:
        soil = np.array(EXPLICIT_SOILS)[rng.integers(0, len(EXPLICIT_SOILS), n)]
        df = df.drop(columns=["uscs", "dry_density_g_cm3"])
        for j, c in enumerate(("soil_n", "soil_kc_kN_m_n1", "soil_kphi_kN_m_n2", "soil_c_kPa", "soil_phi_deg",
                               "soil_K_m")):
            df[c] = soil[:, j]
        df["moisture_pct"] = rng.uniform(5, 35, n)
    return df


def _multipliers(effect, cov, magnitude, n):
    """The truth's stiffness and strength multipliers of one effect on ``n`` rows."""
    kmult = np.ones(n)
    smult = np.ones(n)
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
    elif effect == "warm":          # strength falls with temperature (no catalogued term)
        smult = 1.0 / (1.0 + 0.025 * magnitude * (cov["temperature_C"] - 5.0))
    elif effect == "wet_pct":       # hyperbolic loss above 16 % moisture, no density needed
        kmult = smult = 1.0 / (1.0 + 0.12 * magnitude * np.clip(cov["moisture_pct"] - 16.0, 0, None))
    elif effect == "bias":          # the soil parameters are off by a factor everywhere
        kmult, smult = kmult * 0.5 ** magnitude, smult * 1.25 ** magnitude
    elif effect == "bias_passes":
        kmult = 0.5 ** magnitude * (1.0 + 0.35 * magnitude * (cov["pass_number"] - 1))
        smult = smult * 1.25 ** magnitude
    return kmult, smult


def truth_outputs(df, db, effect, magnitude=1.0, only=None):
    """Noise-free sinkage, drawbar pull and motion resistance under ``effect`` ("a+b": both),
    on the rows of the mask ``only`` (all rows if None)."""
    prep = prepare_rows(df, db=db)
    out = {q: np.full(len(df), np.nan) for q in ("sinkage_m", "drawbar_pull_N", "motion_resistance_coef")}
    for rows, gear, soil, grade, slip, cov in prep.groups:
        n = int(rows.sum())
        kmult, smult = np.ones(n), np.ones(n)
        for e in effect.split("+"):
            km, sm = _multipliers(e, cov, magnitude, n)
            kmult, smult = kmult * km, smult * sm
        if only is not None:
            on = np.asarray(only, bool)[rows]
            kmult, smult = np.where(on, kmult, 1.0), np.where(on, smult, 1.0)
        s = dataclasses.replace(soil, k1=soil.k1 * kmult, k2=soil.k2 * kmult, c=soil.c * smult,
                                phi=np.arctan(np.tan(soil.phi) * smult))
        o = evaluate_cells(s, gear, grade, slip=slip)
        for q in out:
            out[q][rows] = o[q]
    return out


def hidden_truth(df, db, effect, magnitude=1.0, noise=1.0, seed=1, sd_columns=False, only=None):
    """Measured sinkage, drawbar pull and motion resistance under a hidden effect; with
    ``sd_columns`` each also gets its noise standard deviation (``<quantity>_sd``)."""
    out = truth_outputs(df, db, effect, magnitude, only)
    rng = np.random.default_rng(seed)
    res = df.copy()
    z = out["sinkage_m"]
    z_sd = 0.04 * noise * (np.abs(z) + 0.1 * np.nanmedian(np.abs(z)))    # relative, with a floor
    res["sinkage_m"] = np.maximum(z + z_sd * rng.standard_normal(len(df)), 0.0)   # a gauge reads no less than 0
    res["drawbar_pull_N"] = out["drawbar_pull_N"] + 0.015 * noise * df["load_N"] * rng.standard_normal(len(df))
    res["motion_resistance_coef"] = out["motion_resistance_coef"] + 0.004 * noise * rng.standard_normal(len(df))
    if sd_columns:
        res["sinkage_m_sd"] = z_sd
        res["drawbar_pull_N_sd"] = 0.015 * noise * df["load_N"]
        res["motion_resistance_coef_sd"] = 0.004 * noise
    return res


#: the covariate each effect follows (where its extreme is)
EFFECT_COVARIATE = {"slip_stiffness": "slip", "passes": "pass_number", "wet": "moisture_pct", "steep": "slope_pct",
                    "hidden": "tire_pressure_kPa", "warm": "temperature_C", "wet_pct": "moisture_pct"}


def noise_for_sd(df, db, effect, sds=2.0, only=None):
    """The noise multiplier of :func:`hidden_truth` at which ``effect`` moves a measured quantity
    by ``sds`` noise standard deviations at its covariate's extreme: over the rows in the top
    tenth of the covariate (of the rows ``only``), the median change of each quantity in units of
    its noise at multiplier 1 (4 % of sinkage plus 10 % of its median, 1.5 % of the load on drawbar pull, 0.004 on the
    resistance coefficient), the largest of the three; for "a+b", the smaller of the two effects
    (each is then at least ``sds``)."""
    base = truth_outputs(df, db, "none")
    load = df["load_N"].to_numpy(float)
    sizes = []
    for e in effect.split("+"):
        out = truth_outputs(df, db, e, 1.0, only)
        x = df[EFFECT_COVARIATE[e]].to_numpy(float)
        mask = np.ones(len(df), bool) if only is None else np.asarray(only, bool)
        top = mask & (x >= np.quantile(x[mask], 0.9))
        z = np.abs(base["sinkage_m"])
        units = {"sinkage_m": 0.04 * (z + 0.1 * np.nanmedian(z)), "drawbar_pull_N": 0.015 * load,
                 "motion_resistance_coef": np.full(len(df), 0.004)}
        sizes.append(max(float(np.median(np.abs(out[q][top] - base[q][top]) / units[q][top])) for q in units))
    return min(sizes) / sds


#: attribution classes: name -> (conditions keywords, truth, magnitude, right (cause, covariate));
#: covariate None: any; a tuple of causes: any of them is right
CLASSES = {
    "control": ({}, "none", 1.0, ("none", None)),
    "control_confounded": ({"proxy": "passes_follow_slip"}, "none", 1.0, ("none", None)),
    "global_bias": ({}, "bias", 1.0, ("calibration", None)),
    "bias_plus_passes": ({}, "bias_passes", 1.0, ("multi_pass", "pass_number")),
    "outside_tire_pressure": ({}, "hidden", 1.0, ("unexplained", "tire_pressure_kPa")),
    "outside_temperature": ({}, "warm", 1.0, ("unexplained", "temperature_C")),
    "proxy_truth_slip": ({"proxy": "passes_follow_slip"}, "slip_stiffness", 1.0, ("slip_sinkage", "slip")),
    "proxy_truth_passes": ({"proxy": "slip_follows_passes"}, "passes", 0.7, ("multi_pass", "pass_number")),
    "moisture_no_density": ({"density": False}, "wet_pct", 1.0, ("moisture_weakening", "moisture_pct")),
    "slip": ({}, "slip_stiffness", 1.0, ("slip_sinkage", "slip")),
    "passes": ({}, "passes", 0.7, ("multi_pass", "pass_number")),
    "wet": ({}, "wet", 1.0, ("moisture_weakening", None)),
    "steep": ({}, "steep", 1.0, ("slope_degradation", "slope_pct")),
    # effects of 2 noise sd at the covariate's extreme (``SMALL_EFFECTS``), noise declared per row
    "small_passes": ({"group": 4}, "passes", 1.0, ("multi_pass", "pass_number")),
    "small_wet": ({"group": 5}, "wet", 1.0, ("moisture_weakening", None)),
    "slip_sweeps": ({"group": 6, "sweep": "slip"}, "slip_stiffness", 1.0, ("slip_sinkage", "slip")),
    "two_effects": ({}, "passes+steep", 1.0, (("multi_pass", "slope_degradation"), None)),
    "one_soil": ({}, "passes", 1.0, ("multi_pass", "pass_number")),
    "control_outliers": ({}, "none", 1.0, (("none", "unexplained"), None)),
    # noise only, in the designs of the small effects (their false-positive rate)
    "control_small": ({"group": 4}, "none", 1.0, ("none", None)),
    "control_sweeps": ({"group": 6, "sweep": "slip"}, "none", 1.0, ("none", None)),
}
#: classes whose truth is no catalogued mechanism: naming one is a wrong cause
NO_MECHANISM = ("control", "control_confounded", "global_bias", "outside_tire_pressure", "outside_temperature",
                "control_outliers", "control_small", "control_sweeps")
#: the classes of small effects: rows, noise sd of the effect at its covariate's extreme, the soil class
#: the effect is confined to, gross outliers, validate steps. Their noise is declared (``_sd`` columns).
SMALL_EFFECTS = {
    "small_passes": {"n": 48, "sds": 2.0},
    "small_wet": {"n": 60, "sds": 2.0},
    "slip_sweeps": {"n": 60, "sds": 2.0},
    "two_effects": {"n": 160, "sds": 2.0, "steps": 2},
    "one_soil": {"n": 160, "sds": 2.0, "only_uscs": "CL"},
    "control_outliers": {"n": 160, "outliers": 4},
    "control_small": {"n": 48},
    "control_sweeps": {"n": 60},
}


def steps_of(name) -> int:
    """The ``--steps`` a class is validated with."""
    return SMALL_EFFECTS.get(name, {}).get("steps", 1)


def effect_rows(name, df):
    """The rows of ``df`` a small-effect class's effect acts on (its soil class), None for all."""
    extra = SMALL_EFFECTS.get(name, {})
    return (df["uscs"] == extra["only_uscs"]).to_numpy() if "only_uscs" in extra else None


def make_class(name, seed, db, n=160, noise=0.75, sds=None):
    """The measurement table of one class for one seed (160 rows, 3 % sinkage noise; the classes
    of ``SMALL_EFFECTS`` as they say, with 4 gross outliers in ``control_outliers``: sinkage x 1.8
    and drawbar pull off by 30 % of the load). ``sds``: the effect of a small-effect class in noise
    sd at its covariate's extreme, instead of the class's own (a power curve)."""
    kw, effect, mag, _ = CLASSES[name]
    extra = SMALL_EFFECTS.get(name)
    if extra is None:
        return hidden_truth(conditions(n, seed, **kw), db, effect, magnitude=mag, noise=noise, seed=seed + 1000)
    df = conditions(extra["n"], seed, **kw)
    only = effect_rows(name, df)
    if "sds" in extra:
        noise = noise_for_sd(df, db, effect, extra["sds"] if sds is None else sds, only)
    out = hidden_truth(df, db, effect, magnitude=mag, noise=noise, seed=seed + 1000, sd_columns=True, only=only)
    k = extra.get("outliers", 0)
    if k:
        rng = np.random.default_rng(seed + 2000)
        rows = rng.choice(len(out), k, replace=False)
        out.loc[rows, "sinkage_m"] *= 1.8
        out.loc[rows, "drawbar_pull_N"] += 0.3 * out.loc[rows, "load_N"] * rng.choice([-1.0, 1.0], k)
    return out


def judge(name, finding, steps=None) -> str:
    """'right', 'wrong', 'false alarm' or 'honest'.

    Wrong: a named mechanism that is not the truth's, or a mechanism or calibration named on a
    control (noise only; for ``control_outliers`` also ``none`` is not wrong). False alarm:
    ``unexplained`` on a noise-only control: no cause named, but structure or misfit claimed where
    there is only noise (each test's level, 0.05, is its designed rate). Honest: ``none``,
    ``unexplained``, ``ambiguous``, the right mechanism on another of its covariates, or
    ``calibration`` where the truth has a mean offset besides its structure (every truth but the
    controls'). A class whose right answer is several mechanisms (two effects at once) is right
    when its ``steps`` (the findings of ``validate --steps``) name them all, in any order.
    """
    cause, covariate = CLASSES[name][3]
    got = finding["cause"]
    if name == "control_outliers":
        return "right" if got in cause else "wrong"
    if isinstance(cause, tuple):
        named = [st["cause"] for st in (steps or [finding])]
        mechs = [c for c in named if c not in ("none", "unexplained", "ambiguous", "calibration")]
        if any(c not in cause for c in mechs):
            return "wrong"
        return "right" if set(cause) <= set(mechs) else "honest"
    if got == cause and (covariate is None or finding.get("covariate") == covariate):
        return "right"
    if name.startswith("control"):
        return "false alarm" if got == "unexplained" else "wrong"
    if got in ("none", "unexplained", "ambiguous", "calibration") or got == cause:
        return "honest"
    return "wrong"


#: wheel/soil groups of the small slip-sweep tables: (radius m, width m, load N, soil n, kc, kphi, c kPa, phi deg, K m)
SWEEP_GROUPS = ((0.25, 0.12, 900.0, 1.1, 0.9, 1523.0, 1.04, 28.0, 0.025),
                (0.30, 0.15, 1500.0, 0.7, 5.0, 1000.0, 1.7, 29.8, 0.02),
                (0.20, 0.10, 600.0, 1.0, 2.0, 1800.0, 0.6, 31.0, 0.015),
                (0.35, 0.20, 2400.0, 0.8, 8.0, 1200.0, 2.5, 27.0, 0.022),
                (0.15, 0.08, 300.0, 1.2, 1.0, 2500.0, 0.9, 33.0, 0.012))


def slip_sweeps(seed=0, n_groups=5, points=(5, 6), strength=4.0, sinkage_sd_m=0.0005, dp_sd=0.01,
                slip_max=0.6, spread=0.0):
    """A table shaped like published single-wheel slip sweeps: ``n_groups`` wheel/soil groups
    (``test_id``), each a sweep of 5-6 slips from 0 to ``slip_max`` at one load, with explicit soil
    parameters; the truth's stiffness falls as exp(-strength slip) (sinkage rises 3-8x over the
    sweep for ``strength`` 4); noise: ``sinkage_sd_m`` on sinkage, ``dp_sd`` x load on drawbar pull.

    ``spread`` > 0 makes the groups unlike each other, as published sets from several papers are:
    each group's true stiffness is off its stated parameters by a factor exp(U(-spread, spread)),
    and its effect strength is ``strength`` x exp(U(-spread, spread)) / 2 ... x 2."""
    rng = np.random.default_rng(seed)
    rows = []
    for g in range(n_groups):
        r, b, w, n, kc, kphi, c, phi, k = SWEEP_GROUPS[g % len(SWEEP_GROUPS)]
        m = int(rng.integers(points[0], points[1] + 1))
        for _ in range(50):     # a group whose wheel would sink past 0.4 radius is drawn again
            k_off = float(np.exp(rng.uniform(-spread, spread)))
            st = float(strength * np.exp(rng.uniform(-spread, spread) * 0.7))
            grp = pd.DataFrame([{"_k_off": k_off, "_strength": st, "test_id": f"g{g}", "wheel_radius_m": r,
                                 "wheel_width_m": b, "tire_deflection_m": 0.0, "load_N": w, "slip": round(float(s), 3),
                                 "soil_n": n, "soil_kc_kN_m_n1": kc, "soil_kphi_kN_m_n2": kphi, "soil_c_kPa": c,
                                 "soil_phi_deg": phi, "soil_K_m": k} for s in np.linspace(0.0, slip_max, m)])
            if sweep_truth(grp, 0.0, 0.0)["sinkage_m"].max() <= 0.4 * r:
                break
        rows.append(grp)
    return sweep_truth(pd.concat(rows, ignore_index=True), sinkage_sd_m, dp_sd, seed)


def sweep_truth(df, sinkage_sd_m=0.0005, dp_sd=0.01, seed=0):
    """Sinkage and drawbar pull of the conditions ``df`` under the slip-sweep truth (its hidden
    columns ``_k_off`` and ``_strength``), with noise; the hidden columns are dropped."""
    hidden = df[["_k_off", "_strength"]].to_numpy(float)
    df = df.drop(columns=["_k_off", "_strength"])
    prep = prepare_rows(df)
    z = np.full(len(df), np.nan)
    dp = np.full(len(df), np.nan)
    for rows, gear, soil, grade, slip, cov in prep.groups:
        kmult = hidden[rows, 0] * np.exp(-hidden[rows, 1] * np.abs(cov["slip"]))
        s = dataclasses.replace(soil, k1=soil.k1 * kmult, k2=soil.k2 * kmult)
        o = evaluate_cells(s, gear, grade, slip=slip)
        z[rows], dp[rows] = o["sinkage_m"], o["drawbar_pull_N"]
    rng = np.random.default_rng(seed + 500)
    out = df.copy()
    out["sinkage_m"] = np.maximum(z + sinkage_sd_m * rng.standard_normal(len(df)), 0.0)
    out["drawbar_pull_N"] = dp + dp_sd * df["load_N"].to_numpy(float) * rng.standard_normal(len(df))
    return out
