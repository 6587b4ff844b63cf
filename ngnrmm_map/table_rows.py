"""Table mode's rows: a conditions table checked, prepared and evaluated by each model
(:func:`predict_rows`, Simple Terramechanics; :func:`predict_rows_ci`, the cone-index model), which
:func:`ngnrmm_map.table.predict_frame` picks through the model registry.

Column names follow DESIGN section 5. Soil per row either by ``uscs`` + state
(``moisture_pct``, ``dry_density_g_cm3``, ``temperature_C`` default 20, ``layer_depth_m``
default none; a row without ``uscs`` gets its class from ``sand_pct, silt_pct, clay_pct,
liquid_limit_pct, plasticity_index_pct``, optionally ``organic_matter_pct, gravel_pct``:
:func:`uscs_by_texture`) or by explicit parameters (``soil_n, soil_kc_kN_m_n1, soil_kphi_kN_m_n2,
soil_c_kPa, soil_phi_deg, soil_K_m``; the shear values are then the interface's). Running gear
per row either by ``vehicle`` (a YAML name in the vehicles folder) or by ``wheel_radius_m,
wheel_width_m, load_N`` (per wheel), ``tire_deflection_m`` (default 0), ``n_axles`` (default 1),
``lug_fraction`` (default 1 where ``grouser_height_m`` > 0, else 0), ``design_slip``
(default 0.2). Operating point: ``slip`` (default: design slip), ``slope_pct`` (default 0).

An empty cell takes the column's default. Anything else that cannot be used is an InputError
naming the file, the column, the count, the rows and the first bad value: text in a numeric
input column, a number that is not finite or lies outside its physical range
(:mod:`ngnrmm_map.ranges`, shared with ``run``), an empty cell where no default applies, a
Bekker modulus kc/b + kphi not > 0 at the row's wheel width, a repeated column name.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import codes, resources
from .config import ModelOptions, load_vehicle
from .errors import ConfigError, InputError
from .models.gear import KIND, Gear
from .models.simple_terramechanics import evaluate_cells
from .models.soil import soil_from_database, soil_from_parameters
from .models.terms import compile_terms
from .physics.extensions import MissingCovariate
from .ranges import bekker_modulus_bad
from .soil.database import SoilDatabase
from .table_io import (_all_or_none, _at, _blank, _class_codes, _columns, _has, _num, _require,
                       check_table, uscs_by_texture)

SOIL_PARAM_COLUMNS = ("soil_n", "soil_kc_kN_m_n1", "soil_kphi_kN_m_n2", "soil_c_kPa", "soil_phi_deg", "soil_K_m")
WHEEL_COLUMNS = ("wheel_radius_m", "wheel_width_m", "load_N")
#: the explicit running gear's columns, which a row naming a 'vehicle' must leave empty
GEAR_OVERRIDES = ("wheel_radius_m", "wheel_width_m", "load_N", "tire_deflection_m", "n_axles", "grouser_height_m",
                  "lug_fraction", "track_width_m", "track_length_m", "n_road_wheels", "road_wheel_radius_m",
                  "track_thickness_m")
#: a track row (``running_gear`` = ``track``): ``load_N`` is the load per track
TRACK_COLUMNS = ("track_width_m", "track_length_m", "load_N")
PREDICTED_COLUMNS = ("sinkage_m", "motion_resistance_coef", "traction_coef", "dp_coef", "drawbar_pull_N",
                     "max_slope_traction_pct", "max_slope_power_pct", "operating_slip", "speed_kph", "go",
                     "limiting_factor")
#: Also computed for validate: per-wheel torque (gross thrust x radius) and max slope (min of both).
EXTRA_COLUMNS = ("torque_Nm", "max_slope_pct", "normal_load_N")

#: the folder that vehicle names of a table resolve in unless one is given (the packaged vehicles)
DEFAULT_VEHICLES = resources.packaged_vehicles_dir()


def predict_rows(df: pd.DataFrame, db: SoilDatabase | None = None, vehicles_dir=DEFAULT_VEHICLES,
                 options: ModelOptions = ModelOptions(), source="table", samples: int | None = None,
                 seed: int = 0) -> pd.DataFrame:
    """The Simple Terramechanics model on every row of ``df``: ``df`` with :data:`PREDICTED_COLUMNS`
    appended (:func:`prepare_rows`, :func:`evaluate_prepared`).

    With ``samples``, also the stochastic columns over that many Monte Carlo samples per row
    (:func:`ngnrmm_map.table_stochastic.stochastic_columns`)."""
    prepared = prepare_rows(df, db=db, vehicles_dir=vehicles_dir, options=options, source=source)
    results, lf = evaluate_prepared(prepared, options.extensions)
    res = df.copy()
    for c in PREDICTED_COLUMNS:
        res[c] = lf if c == "limiting_factor" else results[c]
    if samples:
        from .table_stochastic import stochastic_columns

        for c, v in stochastic_columns(df, prepared, results, db, options, samples, seed).items():
            res[c] = v
    return res


@dataclass
class PreparedRows:
    """Rows grouped by running gear, with soil, grade, slip and covariates ready for the model."""

    n: int
    groups: list  # (row mask, Gear, SoilCells, grade, slip, covariates)
    source: str = "table"
    #: the soil state per row (class codes, moisture, density, temperature, layer depth; class 0
    #: where the soil is given explicitly), for the stochastic columns
    state: dict | None = None


def numeric_covariates(df: pd.DataFrame) -> dict[str, np.ndarray]:
    """Every numeric column of the table, as float arrays (candidate covariates and inputs)."""
    out = {}
    for c in df.columns:
        v = pd.to_numeric(df[c], errors="coerce")
        if v.notna().any():
            out[c] = v.to_numpy(dtype=float)
    return out


def prepare_rows(df: pd.DataFrame, db: SoilDatabase | None = None, vehicles_dir=DEFAULT_VEHICLES,
                 options: ModelOptions = ModelOptions(), source="table") -> PreparedRows:
    """Validate a conditions table and build the per-group model inputs (no evaluation).

    Every input column is checked against its physical range (:func:`check_table`); each row
    needs its soil and running gear given in full (no empty cell where no default applies).
    """
    df = check_table(df, source)
    n = len(df)
    given = np.array([np.isfinite(_num(df, c)) for c in SOIL_PARAM_COLUMNS])
    explicit_soil: np.ndarray = np.asarray(given.all(axis=0))
    _all_or_none(given, given.any(axis=0) & ~explicit_soil, SOIL_PARAM_COLUMNS, "some explicit soil parameters",
                 f"give all of {', '.join(SOIL_PARAM_COLUMNS)}, or none and 'uscs'", source, "soil")
    need_db = ~explicit_soil
    df = uscs_by_texture(df, source, need_db)
    classes = np.zeros(n, np.int64)            # USCS codes; 0 = nodata where the soil is explicit
    if need_db.any():
        if "uscs" not in df.columns:
            missing = [c for c in SOIL_PARAM_COLUMNS if c not in df.columns]
            raise InputError(f"{_at(need_db)}: no soil: give 'uscs' with 'moisture_pct' and "
                             f"'dry_density_g_cm3', or all of {', '.join(SOIL_PARAM_COLUMNS)}"
                             + (f" (missing: {', '.join(missing)}; the table has: {_columns(df)})" if missing else ""),
                             path=source, layer="soil")
        for col in ("moisture_pct", "dry_density_g_cm3"):
            if col not in df.columns:
                raise InputError(f"column '{col}' is needed with 'uscs'", path=source, layer="soil")
        _require(df, need_db, ("uscs", "moisture_pct", "dry_density_g_cm3"), source,
                 "for soil by USCS class (or give the explicit soil parameters)")
        if db is None:
            raise ConfigError("a soil database is needed for rows given by 'uscs'")
        classes[need_db] = _class_codes(df["uscs"][need_db], source, np.flatnonzero(need_db))
        gs = db.class_constants(classes)["specific_gravity"]      # NaN for non-soil classes: not checked
        rho = _num(df, "dry_density_g_cm3")
        bad = need_db & (rho >= gs)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(f"dry density not below the class's specific gravity at {_at(bad)} (first: "
                             f"{rho[i]:g} g/cm3 for {str(df['uscs'].iloc[i]).strip()}, Gs {gs[i]:g}): no voids",
                             path=source, layer="dry_density_g_cm3")

    if "vehicle" in df.columns:
        has_vehicle = ~_blank(df["vehicle"])
    else:
        has_vehicle = np.zeros(n, bool)
    # a row names its gear once: a vehicle's own gear would silently win over explicit columns
    both = [c for c in GEAR_OVERRIDES if c in df.columns and (has_vehicle & ~_blank(df[c])).any()]
    if both:
        rows = has_vehicle & ~_blank(df[both[0]])
        raise InputError(f"{_at(rows)}: names a 'vehicle' and gives '{both[0]}' too: the vehicle's own running gear "
                         f"would be used and {', '.join(repr(c) for c in both)} ignored; leave one of them empty",
                         path=source, layer=both[0])
    track_rows = np.zeros(n, bool)
    if "running_gear" in df.columns:
        kind = df["running_gear"].astype(str).str.strip().str.lower().to_numpy()
        bad = ~has_vehicle & ~np.isin(kind, ("", "wheel", "track", "nan"))
        if bad.any():
            raise InputError(f"running_gear must be 'wheel' or 'track' at {_at(bad)} (first: "
                             f"{df['running_gear'].iloc[int(np.flatnonzero(bad)[0])]!r})", path=source, layer="running_gear")
        track_rows = ~has_vehicle & (kind == "track")
    wheel_rows = ~has_vehicle & ~track_rows
    if wheel_rows.any():
        if not _has(df, WHEEL_COLUMNS):
            raise InputError(f"{_at(wheel_rows)}: no running gear: give 'vehicle' or all of "
                             f"{', '.join(WHEEL_COLUMNS)} (the table has: {_columns(df)})", path=source,
                             layer="running gear")
        _require(df, wheel_rows, WHEEL_COLUMNS, source, "for the running gear (or give a 'vehicle')")
        defl, radius = _num(df, "tire_deflection_m", 0.0), _num(df, "wheel_radius_m")
        bad = wheel_rows & (defl >= radius)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(f"tire deflection not less than the wheel radius at {_at(bad)} (first: "
                             f"{defl[i]:g} m with radius {radius[i]:g} m)", path=source, layer="tire_deflection_m")

    gear_groups = []
    if has_vehicle.any():
        names = df["vehicle"].astype(str).str.strip().to_numpy()
        for name in sorted(set(names[has_vehicle])):
            rows = has_vehicle & (names == name)
            gear_groups.append((rows, Gear.from_vehicle(_vehicle(name, vehicles_dir, source, rows), options.track_model)))
    if wheel_rows.any():
        sub = df[wheel_rows]
        grouser = _num(sub, "grouser_height_m", 0.0)
        lug = _num(sub, "lug_fraction", np.nan)
        lug = np.where(np.isfinite(lug), lug, np.where(grouser > 0, 1.0, 0.0))
        gear_groups.append((wheel_rows, Gear(
            radius=_num(sub, "wheel_radius_m"), width=_num(sub, "wheel_width_m"),
            deflection=_num(sub, "tire_deflection_m", 0.0), wheel_load=_num(sub, "load_N"),
            n_axles=_num(sub, "n_axles", 1.0), lug_fraction=lug, design_slip=_num(sub, "design_slip", 0.2))))
    if track_rows.any():
        gear_groups.append((track_rows, _track_gear(df, track_rows, options.track_model, source)))

    if explicit_soil.any():
        width = np.full(n, np.nan)
        for rows, gear in gear_groups:
            width[rows] = gear.width
        kc, kphi = _num(df, "soil_kc_kN_m_n1"), _num(df, "soil_kphi_kN_m_n2")
        bad = explicit_soil & bekker_modulus_bad(kc, kphi, width)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(f"Bekker modulus kc/b + kphi not > 0 at the wheel width b at {_at(bad)} "
                             f"(first: kc {kc[i]:g}, kphi {kphi[i]:g}, b {width[i]:g} m: {kc[i] / width[i] + kphi[i]:.6g} "
                             "kN/m^(n+2)); the soil would carry no load", path=source, layer="soil_kc_kN_m_n1")

    covs = numeric_covariates(df)
    prepared = []
    for rows, gear in gear_groups:
        sub = df[rows]
        gw = gear.width
        soil_e = soil_d = None
        ex = explicit_soil[rows]
        if ex.any():
            soil_e = soil_from_parameters(_num(sub, "soil_n"), _num(sub, "soil_kc_kN_m_n1"), _num(sub, "soil_kphi_kN_m_n2"),
                                          _num(sub, "soil_c_kPa"), _num(sub, "soil_phi_deg"), _num(sub, "soil_K_m"),
                                          gw, pmax_kPa=_num(sub, "soil_pmax_kPa"))
        if (~ex).any():
            soil_d = soil_from_database(db, classes[rows], _num(sub, "moisture_pct"), _num(sub, "dry_density_g_cm3"),
                                        _num(sub, "temperature_C", 20.0), _num(sub, "layer_depth_m", np.inf),
                                        gw, gear.lug_fraction, options)
        soil = soil_e if soil_d is None else soil_d if soil_e is None else _merge(ex, soil_e, soil_d)
        assert soil is not None
        grade = _num(sub, "slope_pct", 0.0) / 100.0
        slip = _num(sub, "slip", np.nan)
        slip = np.where(np.isfinite(slip), slip, gear.design_slip)
        cov = {k: v[rows] for k, v in covs.items()}
        cov["slip"] = slip
        cov["slope_pct"] = 100.0 * np.abs(grade)
        if soil.saturation is not None:
            sat = np.broadcast_to(soil.saturation, (int(rows.sum()),))
            cov["saturation"] = np.where(ex, np.nan, sat) if ex.any() else sat
        if "pass_number" not in cov:
            cov["pass_number"] = np.full(int(rows.sum()), float(options.pass_number))
        prepared.append((rows, gear, soil, grade, slip, cov))
    state = {"cls": np.where(explicit_soil, 0, classes), "moisture_pct": _num(df, "moisture_pct"),
             "dry_density_g_cm3": _num(df, "dry_density_g_cm3"), "temperature_C": _num(df, "temperature_C", 20.0),
             "layer_depth_m": _num(df, "layer_depth_m", np.inf)}
    return PreparedRows(n, prepared, str(source), state)


def _track_gear(df, rows, track_model, source) -> Gear:
    """The gear of track rows (``running_gear`` = ``track``): ``track_width_m``, ``track_length_m``,
    ``load_N`` per track; ``road_wheels`` also needs ``n_road_wheels`` and ``road_wheel_radius_m``
    (``track_thickness_m`` default 0). ``lug_fraction`` default 1 with grousers, else 0.5."""
    need = TRACK_COLUMNS + (("n_road_wheels", "road_wheel_radius_m") if track_model == "road_wheels" else ())
    if not _has(df, need):
        raise InputError(f"{_at(rows)}: track rows need {', '.join(need)} (track_model {track_model}; the table "
                         f"has: {_columns(df)})", path=source, layer="running gear")
    _require(df, rows, need, source, f"for a track (track_model {track_model})")
    sub = df[rows]
    grouser = _num(sub, "grouser_height_m", 0.0)
    lug = _num(sub, "lug_fraction", np.nan)
    lug = np.where(np.isfinite(lug), lug, np.where(grouser > 0, 1.0, 0.5))
    W_t = _num(sub, "load_N")
    r = _num(sub, "road_wheel_radius_m", np.nan) + _num(sub, "track_thickness_m", 0.0)
    common = dict(width=_num(sub, "track_width_m"), deflection=0.0, lug_fraction=lug,
                  design_slip=_num(sub, "design_slip", 0.2), track_length=_num(sub, "track_length_m"))
    if track_model == "road_wheels":
        nw = _num(sub, "n_road_wheels")
        return Gear(radius=r, wheel_load=W_t / nw, n_axles=nw, kind=float(KIND["track_road_wheels"]), **common)
    return Gear(radius=r, wheel_load=W_t, n_axles=1.0, kind=float(KIND["track_uniform_pressure"]), **common)


def evaluate_prepared(prepared: PreparedRows, extensions=()) -> tuple[dict, np.ndarray]:
    """Evaluate the model on prepared rows; returns (predicted columns, limiting-factor names).

    ``extensions`` are specs or compiled terms (:func:`ngnrmm_map.models.terms.compile_terms`).
    InputError when a term needs a column the table does not give.
    """
    n = prepared.n
    terms = compile_terms(extensions) if not hasattr(extensions, "codes") else extensions
    results = {c: np.full(n, np.nan) for c in PREDICTED_COLUMNS + EXTRA_COLUMNS if c != "limiting_factor"}
    lf = np.full(n, "", dtype=object)
    for rows, gear, soil, grade, slip, cov in prepared.groups:
        m = int(rows.sum())
        try:
            with np.errstate(all="ignore"):
                out = evaluate_cells(soil, gear, grade, slip=slip, extensions=terms, covariates=dict(cov))
        except MissingCovariate as e:
            raise InputError(f"the model's extension '{e.term}' needs '{e.covariate}' on every row, which these "
                             f"rows do not give (add a '{e.covariate}' column, or use a model config without "
                             "that term)", path=prepared.source, layer=e.covariate) from None
        tracked = np.asarray(gear.kind) != KIND["wheel"]
        # torque per wheel (a track's sprocket torque is not modelled: NaN)
        out["torque_Nm"] = np.where(tracked, np.nan, out["traction_coef"] * gear.wheel_load * gear.radius)
        out["max_slope_pct"] = np.fmin(out["max_slope_traction_pct"], out["max_slope_power_pct"])
        n_ax = np.asarray(gear.n_axles)
        out["normal_load_N"] = gear.wheel_load * (2.0 * n_ax if gear.has_powertrain else np.where(tracked, n_ax, 1.0))
        for c in results:
            results[c][rows] = np.broadcast_to(out[c], (m,))
        if gear.has_powertrain:
            codes_ = np.broadcast_to(out["limiting_factor"], (m,))
            lf[rows] = [codes.LIMITING_FACTORS.get(int(k), "") for k in codes_]
    return results, lf


def _merge(ex, a, b):
    from dataclasses import fields
    kw = {}
    for f in fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if va is None or vb is None:
            kw[f.name] = vb if va is None else va
            continue
        kw[f.name] = np.where(ex, np.broadcast_to(va, ex.shape), np.broadcast_to(vb, ex.shape))
    return type(a)(**kw)


def _vehicle(name, vehicles_dir, source, rows):
    """The vehicle config named ``name`` for ``rows``: a name in ``vehicles_dir`` (default: the
    packaged vehicles) or a path (:func:`ngnrmm_map.resources.resolve_vehicle`)."""
    d = Path(vehicles_dir) if vehicles_dir is not None else DEFAULT_VEHICLES
    try:
        p = resources.resolve_vehicle(name, vehicles_dir=d)
    except ConfigError:
        p = None
    if p is None or not p.is_file():
        known = resources.vehicle_names(d)
        raise InputError(f"unknown vehicle '{name}' at {_at(rows)} (known in {d}: {', '.join(known) or 'none'}; "
                         "or give the path of a vehicle YAML)", path=source, layer="vehicle")
    try:
        return load_vehicle(p)
    except (ConfigError, OSError, UnicodeDecodeError) as exc:
        raise InputError(f"vehicle '{name}' at {_at(rows)} cannot be used: {exc}", path=source,
                         layer="vehicle") from None


# --------------------------------------------------------------------------- the cone-index model
#: Columns the cone-index model adds in table mode (``predict --model cone_index``).
CI_COLUMNS = ("rci_psi", "vci1_psi", "go_50_passes")


def predict_rows_ci(df, db=None, vehicles_dir=DEFAULT_VEHICLES, options: ModelOptions = ModelOptions(),
                    source="table", samples=None, seed=0):
    """The cone-index model on every row of ``df``: ``df`` with the predicted columns appended
    (``db``, ``samples`` and ``seed`` are not used: the model reads no database and draws no samples).

    Rows need ``uscs``, ``moisture_pct`` and ``vehicle`` (a YAML name in ``vehicles_dir``: the
    mobility index needs the whole vehicle); ``temperature_C`` (default 20), ``slope_pct``
    (default 0) and ``slip`` (default: the design slip) are optional. Written: the columns of
    :data:`PREDICTED_COLUMNS` (``sinkage_m`` NaN) and :data:`CI_COLUMNS`.
    """
    from .models.cone_index import evaluate_cells_ci

    raw, df = df, check_table(df, source)
    df = uscs_by_texture(df, source)
    n = len(df)
    for col in ("uscs", "moisture_pct", "vehicle"):
        if col not in df.columns:
            raise InputError(f"column '{col}' is needed by the cone-index model (it rates soil by USCS class and "
                             "moisture and the vehicle by its mobility index)", path=source, layer=col)
    _require(df, np.ones(n, bool), ("vehicle", "uscs", "moisture_pct"), source,
             "by the cone-index model (it rates every row's soil and vehicle)")
    names = df["vehicle"].astype(str).str.strip().to_numpy()
    cls = _class_codes(df["uscs"], source)
    w, temp = _num(df, "moisture_pct"), _num(df, "temperature_C", 20.0)
    grade, slip = _num(df, "slope_pct", 0.0) / 100.0, _num(df, "slip", np.nan)
    cols = [c for c in PREDICTED_COLUMNS if c != "limiting_factor"] + list(CI_COLUMNS)
    results = {c: np.full(n, np.nan) for c in cols}
    lf = np.full(n, "", dtype=object)
    for name in sorted(set(names)):
        rows = names == name
        vehicle = _vehicle(name, vehicles_dir, source, rows)
        gear = Gear.from_vehicle(vehicle)
        s = np.where(np.isfinite(slip[rows]), slip[rows], gear.design_slip)
        out = evaluate_cells_ci(cls[rows], w[rows], temp[rows], gear, vehicle, grade[rows], options, slip=s)
        for c in cols:
            results[c][rows] = out[c]
        lf[rows] = [codes.LIMITING_FACTORS.get(int(k), "") for k in out["limiting_factor"]]
    res = raw.copy()
    for c in PREDICTED_COLUMNS:
        res[c] = lf if c == "limiting_factor" else results[c]
    for c in CI_COLUMNS:
        res[c] = results[c]
    return res
