"""``ngnrmm-map identify`` on tables: the vehicle as a sensor on a runs table
(:func:`identify_frame`; running gear, motion-resistance sources, groups) and on a CSV with,
optionally, one soil-database row per group (:func:`identify_file`). The analysis itself is
:mod:`.vehicle_sensor`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError
from ..ranges import BY_COLUMN
from ..table_io import numeric_column
from .bevameter import FitError
from .files import _load_db, _read_csv, resolve_vehicle
from .rows import _state_from, build_database_row, database_rows_frame
from .vehicle_sensor import (ASSUMPTIONS, RunningGear, identify, mu_soil_coast_down, mu_soil_from_power,
                             mu_vehicle_coast_down, sample_normal)


# =========================================================================== identify
MU_SOURCES = (
    ("mr_coef", ("mr_coef",)),
    ("wheel_power", ("wheel_power_W", "ground_speed_mps")),
    ("wheel_torque", ("wheel_torque_Nm", "wheel_speed_rad_s", "ground_speed_mps")),
    ("coast_down", ("coast_initial_speed_mps", "coast_distance_m")),
)
GEAR_COLUMNS = ("vehicle_weight_N", "n_axles", "wheel_radius_m", "wheel_width_m", "tire_deflection_m")
SUMMARY_COLUMNS = ("mr_coef_mean", "mr_coef_std", "rut_depth_mean_m")


def _num_col(df, col, source):
    try:
        return numeric_column(df, col, source, BY_COLUMN.get(col), empty_hint="if not given")
    except InputError as exc:
        raise FitError.from_input_error(exc) from None


def _gear(df, source, vehicle, overrides):
    """RunningGear per row: table columns, else the vehicle config; then the overrides."""
    veh = None
    if vehicle is not None:
        from ..config import load_vehicle

        veh = load_vehicle(resolve_vehicle(vehicle))
    have = [c for c in GEAR_COLUMNS if c in df.columns]
    vals = {}
    if veh is not None:
        vals = {"weight_N": veh.weight_N, "n_axles": veh.n_axles, "radius_m": veh.wheel.radius_m,
                "width_m": veh.wheel.width_m, "deflection_m": veh.wheel.tire_deflection_m}
    names = dict(zip(GEAR_COLUMNS, ("weight_N", "n_axles", "radius_m", "width_m", "deflection_m")))
    for c in have:
        v = _num_col(df, c, source)
        if np.isnan(v).any():
            if veh is None:
                raise FitError("blank value and no --vehicle to fall back on", path=source, column=c)
            v = np.where(np.isnan(v), vals[names[c]], v)
        vals[names[c]] = v
    for k, v in (overrides or {}).items():
        if v is not None:
            vals[k] = float(v)
    missing = [c for c in GEAR_COLUMNS if names[c] not in vals]
    if missing:
        raise FitError("the vehicle is not given: pass --vehicle (a config name or YAML) or give the "
                       f"columns {', '.join(GEAR_COLUMNS)}", path=source, column=missing[0])
    for key in ("weight_N", "n_axles", "radius_m", "width_m"):
        if not np.all(np.asarray(vals[key]) > 0):
            raise FitError(f"vehicle {key} must be > 0", path=source)
    if not np.all(np.asarray(vals["deflection_m"]) >= 0):
        raise FitError("tire deflection must be >= 0 m", path=source, column="tire_deflection_m")
    return RunningGear(**vals), veh


def _mu_vehicle(df, source, mu_vehicle_opt, veh, pavement):
    if mu_vehicle_opt is not None:
        return float(mu_vehicle_opt), "option --mu-vehicle"
    if "mu_vehicle" in df.columns:
        v = _num_col(df, "mu_vehicle", source)
        if np.isfinite(v).all():
            return v, "column mu_vehicle"
    if pavement.any():
        for c in ("coast_initial_speed_mps", "coast_distance_m"):
            if c not in df.columns:
                raise FitError("pavement rows need coast-down columns", path=source, column=c)
        v0 = _num_col(df, "coast_initial_speed_mps", source)[pavement]
        d = _num_col(df, "coast_distance_m", source)[pavement]
        m = mu_vehicle_coast_down(v0, d)
        return float(np.mean(m)), f"pavement coast-down rows (n = {int(pavement.sum())}, mean V^2/(2 g d))"
    if veh is not None:
        return float(veh.vehicle_resistance_coef), f"vehicle config {veh.name} (vehicle_resistance_coef)"
    raise FitError("coast-down rows need mu_vehicle: pavement coast-down rows (surface = pavement), "
                   "a mu_vehicle column, --mu-vehicle or --vehicle", path=source, column="mu_vehicle")


def _mu_per_row(df, source, gear, mu_vehicle_opt, veh, pavement):
    n = len(df)
    mu = np.full(n, np.nan)
    how = np.full(n, "", dtype=object)
    info = {}
    W = np.broadcast_to(np.asarray(gear.weight_N, dtype=float), (n,))
    for name, cols in MU_SOURCES:
        if not all(c in df.columns for c in cols):
            continue
        vals = [_num_col(df, c, source) for c in cols]
        if name == "mr_coef":
            m = vals[0]
        elif name == "wheel_power":
            m = mu_soil_from_power(vals[0], W, vals[1])
        elif name == "wheel_torque":
            m = mu_soil_from_power(vals[0] * vals[1], W, vals[2])
        else:
            need = np.isnan(mu) & np.isfinite(vals[0]) & np.isfinite(vals[1]) & ~pavement
            if not need.any():
                continue
            mv, mv_src = _mu_vehicle(df, source, mu_vehicle_opt, veh, pavement)
            m = mu_soil_coast_down(vals[0], vals[1], mv)
            info["mu_vehicle"] = {"value": float(np.mean(mv)), "from": mv_src}
        take = np.isnan(mu) & np.isfinite(m)
        mu[take] = m[take]
        how[take] = name
    soil = ~pavement
    lacking = soil & np.isnan(mu)
    if lacking.any():
        i = int(np.flatnonzero(lacking)[0])
        raise FitError(f"data row {i + 1} has no motion resistance: give mr_coef, or wheel_power_W + "
                       "ground_speed_mps, or wheel_torque_Nm + wheel_speed_rad_s + ground_speed_mps, or "
                       "coast_initial_speed_mps + coast_distance_m", path=source, column="mr_coef")
    info["mu_sources"] = {k: int((how[soil] == k).sum()) for k, _ in MU_SOURCES if (how[soil] == k).any()}
    return mu, info


def _group_keys(df, form):
    for c in ("test_set", "group"):
        if c in df.columns:
            return c, df[c].astype(str).to_numpy()
    if form == "summary" and "run" in df.columns:
        return "run", df["run"].astype(str).to_numpy()
    return None, np.full(len(df), "all", dtype=object)


def identify_frame(df: pd.DataFrame, *, source=None, vehicle=None, gear_overrides=None, mu_vehicle=None,
                   contact_length_at="mean", n_samples=20000, seed=0, group=None) -> tuple[dict, dict]:
    """Vehicle-as-a-sensor identification on a table. Returns (result dict, per-group data).

    Two table forms:

    - samples: one row per sample (a path segment or a run): ``run``, ``rut_depth_m`` and a
      motion-resistance source (``mr_coef``; ``wheel_power_W`` + ``ground_speed_mps``;
      ``wheel_torque_Nm`` + ``wheel_speed_rad_s`` + ``ground_speed_mps``;
      ``coast_initial_speed_mps`` + ``coast_distance_m``, with ``surface = pavement`` rows giving
      mu_vehicle). Rows are grouped by ``test_set`` or ``group`` if present.
    - summary: one row per test set with ``mr_coef_mean``, ``mr_coef_std``,
      ``rut_depth_mean_m`` (as the seed's CDT table), keyed by ``test_set`` or ``run``;
      duplicate rows of a key must agree. The MR statistics are propagated by sampling
      (:func:`~ngnrmm_map.identify.vehicle_sensor.sample_normal`, seeded).

    The top level of the result is the analysis of all soil samples together (of group
    ``group`` if given); ``groups`` has one entry per group when there are several.
    """
    if len(df) == 0:
        raise FitError("no data rows", path=source)
    form = "summary" if all(c in df.columns for c in SUMMARY_COLUMNS) and "rut_depth_m" not in df.columns else "samples"
    if form == "samples":
        for c in ("run", "rut_depth_m"):
            if c not in df.columns:
                raise FitError("required column missing (a samples table needs run, rut_depth_m and a "
                               "motion-resistance source; a summary table needs "
                               f"{', '.join(SUMMARY_COLUMNS)})", path=source, column=c)
    gear, veh = _gear(df, source, vehicle, gear_overrides)
    key_col, keys = _group_keys(df, form)
    pavement = (df["surface"].astype(str).str.strip().str.lower() == "pavement").to_numpy() \
        if "surface" in df.columns else np.zeros(len(df), dtype=bool)
    info = {}
    if form == "samples":
        z_all = _num_col(df, "rut_depth_m", source)
        mu_all, info = _mu_per_row(df, source, gear, mu_vehicle, veh, pavement)
        soil = ~pavement
        bad = soil & ~(z_all > 0)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise FitError(f"rut depth must be > 0 m (data row {i + 1})", path=source, column="rut_depth_m")
        radius = np.broadcast_to(np.asarray(gear.radius_m, dtype=float), z_all.shape)
        bad = soil & (z_all >= radius)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise FitError(f"rut depth {z_all[i]:g} m at data row {i + 1} is at least the wheel radius "
                           f"({radius[i]:g} m): a wheel cannot sink by its radius; check the units (mm?)",
                           path=source, column="rut_depth_m")
        bad = soil & ~(mu_all > 0)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise FitError(f"soil motion-resistance coefficient must be > 0 (data row {i + 1}: {mu_all[i]:.4g}); "
                           "check mu_vehicle or the resistance data", path=source, column="mr_coef")
        samples = {}
        for k in dict.fromkeys(keys[soil]):
            sel = soil & (keys == k)
            samples[k] = (np.flatnonzero(sel), mu_all[sel], z_all[sel])
    else:
        m = _num_col(df, "mr_coef_mean", source)
        s = _num_col(df, "mr_coef_std", source)
        z = _num_col(df, "rut_depth_mean_m", source)
        for col, v, ok in (("mr_coef_mean", m, m > 0), ("mr_coef_std", s, s >= 0), ("rut_depth_mean_m", z, z > 0)):
            if not ok.all():
                i = int(np.flatnonzero(~ok)[0])
                raise FitError(f"must be {'>= 0' if col == 'mr_coef_std' else '> 0'} (data row {i + 1}: {v[i]!r})",
                               path=source, column=col)
        samples = {}
        for gi, k in enumerate(dict.fromkeys(keys)):
            idx = np.flatnonzero(keys == k)
            trio = np.column_stack([m[idx], s[idx], z[idx]])
            if not np.allclose(trio, trio[0]):
                raise FitError(f"rows of {key_col} {k} disagree on the MR or rut-depth statistics",
                               path=source, column="mr_coef_mean")
            draws = sample_normal(m[idx[0]], s[idx[0]], n_samples, seed + gi)
            samples[k] = (np.full(n_samples, idx[0]), draws, np.full(n_samples, z[idx[0]]))
        info["propagation"] = {"method": "sampling", "distribution": "normal truncated at +-3 std",
                               "samples": int(n_samples), "seed": int(seed),
                               "note": "seed + i for the i-th test set"}

    def gear_for(rows_idx):
        def pick(v):
            a = np.asarray(v, dtype=float)
            return a[rows_idx] if a.ndim else float(a)
        return RunningGear(pick(gear.weight_N), pick(gear.n_axles), pick(gear.radius_m), pick(gear.width_m),
                           pick(gear.deflection_m))

    def analyse(idx, mu, z):
        g = gear_for(idx)
        assumptions = ["constant", "correlated"]
        if form == "samples" and len(z) > 1 and not np.allclose(z, z[0]):
            assumptions.append("measured")
        r = identify(mu, z, g, contact_length_at=contact_length_at, assumptions=tuple(assumptions))
        r["vehicle"] = g.describe()
        return r

    if group is not None:
        if str(group) not in samples:
            raise FitError(f"no group {group!r} (groups: {', '.join(map(str, samples))})", path=source,
                           column=key_col or "test_set")
        samples = {str(group): samples[str(group)]}
    groups = {k: analyse(*v) for k, v in samples.items()}
    if len(samples) == 1:
        top = dict(next(iter(groups.values())))
    else:
        idx = np.concatenate([v[0] for v in samples.values()])
        top = analyse(idx, np.concatenate([v[1] for v in samples.values()]),
                      np.concatenate([v[2] for v in samples.values()]))
        top["pooled_note"] = (f"top level pools the samples of {len(samples)} groups ({key_col}); "
                              "read 'groups' for each test set")
    result = {"input": str(source) if source else None, "form": form, "group_column": key_col,
              "contact_length_at": contact_length_at, **info, **top}
    result["assumptions"] = {
        "constant_rut_depth": "rut depth fixed at the mean; n varies with each MR sample",
        "correlated_rut_depth": "rut depth z_i = z_mean mu_i / mu_mean (100 % correlated with MR)",
        "measured_rut_depth": "each sample's own rut depth (present when rut depths vary)",
        "contact_length": ("L = sqrt(2 R D - D^2), D = z + tire deflection, at the mean rut depth"
                           if contact_length_at == "mean" else
                           "L = sqrt(2 R D - D^2), D = z + tire deflection, at each sample's rut depth"),
        "pmax_kPa": "mean contact pressure W / (2 N b L) at the mean rut depth",
        "k_law_kN_m_n2": "k of the law p = k z^n_mean through pmax at the mean rut depth (the database value)",
    }
    if len(samples) > 1:
        result["groups"] = [{"group": k, **v} for k, v in groups.items()]
    return result, {"groups": groups, "key_col": key_col, "keys": keys, "form": form, "samples": samples}


def identify_file(runs, *, vehicle=None, gear_overrides=None, mu_vehicle=None, contact_length_at="mean",
                  n_samples=20000, seed=0, group=None, db_rows=False, assumption="correlated", uscs=None,
                  moisture_pct=None, dry_density=None, source=None, test_set=None, database=None):
    """Run :func:`identify_frame` on a CSV; optionally build one database row per group.

    Returns (result dict for OUT.json, rows frame or None, warnings).
    """
    runs = Path(runs)
    df = _read_csv(runs, "runs")
    res, data = identify_frame(df, source=runs, vehicle=vehicle, gear_overrides=gear_overrides,
                               mu_vehicle=mu_vehicle, contact_length_at=contact_length_at,
                               n_samples=n_samples, seed=seed, group=group)
    frame, warnings = None, []
    if db_rows:
        if assumption not in ASSUMPTIONS:
            raise FitError(f"assumption must be one of {', '.join(ASSUMPTIONS)}")
        db = _load_db(database)
        rows = []
        for k, g in data["groups"].items():
            key = f"{assumption}_rut_depth"
            if key not in g:
                raise FitError(f"group {k}: the {assumption} rut-depth assumption needs varying measured rut "
                               "depths; use correlated or constant")
            a = g[key]
            idx = data["samples"][k][0]
            sub = df.iloc[np.unique(idx)]

            def per_group(col, opt):
                if col in sub.columns:
                    vals = sub[col].dropna().unique()
                    if len(vals) > 1:
                        raise FitError(f"group {k}: {col} differs within the group", path=runs, column=col)
                    if len(vals) == 1:
                        return vals[0]
                return opt

            st = _state_from(per_group("uscs", uscs), per_group("moisture_pct", moisture_pct),
                             per_group("dry_density_g_cm3", dry_density), db, f"identify, group {k}")
            if not a["n_mean"] > 0:
                raise FitError(f"group {k}: identified n = {a['n_mean']:.3g} <= 0: the data do not describe a "
                               "compaction law (motion resistance too high for the rut depth)")
            values = {"_moisture_pct": st["moisture_pct"], "n": a["n_mean"], "kc_kN_m_n1": 0.0,
                      "kphi_kN_m_n2": a["k_law_kN_m_n2"], "pmax_kPa": a["pmax_kPa"]}
            if a["n_std"] is not None:
                values["n_std"] = a["n_std"]
            if a["k_law_std_kN_m_n2"] is not None:
                values["kphi_std_kN_m_n2"] = a["k_law_std_kN_m_n2"]
            method = (f"identify (vehicle as a sensor): Bernstein n = z/(N L mu) - 1, k = W/(2 N b L z^n), "
                      f"{assumption} rut depth, L = sqrt(2 R D - D^2) at the "
                      f"{'mean' if contact_length_at == 'mean' else 'sample'} rut depth; kc = 0, kphi = k of "
                      "the law through the mean contact pressure at the mean rut depth; std over samples "
                      "(moduli as z_ref equivalents); pmax = W/(2 N b L)")
            notes = [f"mu_soil {g['mu_soil_mean']:.4g} (std {g['mu_soil_std'] if g['mu_soil_std'] is None else round(g['mu_soil_std'], 4)}), "
                     f"mean rut depth {g['rut_depth_mean_m']:.4g} m, vehicle {json.dumps(g['vehicle'])}"]
            if data["form"] == "summary":
                notes.append("FLAG propagated from published mean and std by sampling, not from samples")
            row, w = build_database_row(
                state=st, db=db, values=values, method=method,
                source=source or f"identify: {runs.name}",
                test_set=test_set or (str(k) if k != "all" else runs.stem),
                n_sets=("" if data["form"] == "summary" else int(len(idx))), notes=notes)
            rows.append(row)
            warnings += [f"group {k}: {x}" for x in w]
        frame = database_rows_frame(rows, db)
        res["database_rows"] = rows
    return res, frame, warnings
