"""Table mode: evaluate the per-cell model on the rows of a conditions table (``predict``).

Column names follow DESIGN section 5. Soil per row either by ``uscs`` + state
(``moisture_pct``, ``dry_density_g_cm3``, ``temperature_C`` default 20, ``layer_depth_m``
default none) or by explicit parameters (``soil_n, soil_kc_kN_m_n1, soil_kphi_kN_m_n2,
soil_c_kPa, soil_phi_deg, soil_K_m``; the shear values are then the interface's). Running gear
per row either by ``vehicle`` (a YAML name in the vehicles folder) or by ``wheel_radius_m,
wheel_width_m, load_N`` (per wheel), ``tire_deflection_m`` (default 0), ``n_axles`` (default 1),
``lug_fraction`` (default 1 where ``grouser_height_m`` > 0, else 0), ``design_slip``
(default 0.2). Operating point: ``slip`` (default: design slip), ``slope_pct`` (default 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import codes
from .atomic import check_output, write_csv_atomic
from .config import ModelOptions, load_model_options, load_vehicle
from .errors import ConfigError, InputError, UnknownSoilClassError
from .model import Gear, evaluate_cells, soil_from_database, soil_from_parameters
from .soil.database import SoilDatabase

SOIL_PARAM_COLUMNS = ("soil_n", "soil_kc_kN_m_n1", "soil_kphi_kN_m_n2", "soil_c_kPa", "soil_phi_deg", "soil_K_m")
WHEEL_COLUMNS = ("wheel_radius_m", "wheel_width_m", "load_N")
PREDICTED_COLUMNS = ("sinkage_m", "motion_resistance_coef", "traction_coef", "dp_coef", "drawbar_pull_N",
                     "max_slope_traction_pct", "max_slope_power_pct", "operating_slip", "speed_kph", "go",
                     "limiting_factor")
#: Also computed for validate: per-wheel torque (gross thrust x radius) and max slope (min of both).
EXTRA_COLUMNS = ("torque_Nm", "max_slope_pct", "normal_load_N")
_REPO_CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def default_config_path(name: str) -> Path:
    """``configs/<name>`` in the working folder if it is there, else the project's own copy."""
    local = Path("configs") / name
    return local if local.exists() else _REPO_CONFIGS / name


DEFAULT_VEHICLES = Path("configs/vehicles")


def _num(df, col, default=np.nan):
    if col not in df.columns:
        return np.full(len(df), default, dtype=float)
    v = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
    return np.where(np.isnan(v), default, v)


def _has(df, cols):
    return all(c in df.columns for c in cols)


def predict_frame(df: pd.DataFrame, db: SoilDatabase | None = None, vehicles_dir=DEFAULT_VEHICLES,
                  options: ModelOptions = ModelOptions(), source="table") -> pd.DataFrame:
    """Predict every row of ``df``; returns ``df`` with the predicted columns appended."""
    if options.name == "cone_index":     # the legacy model: its own columns (rci_psi, vci1_psi, go_50_passes)
        from .cone_index_model import predict_frame_ci
        return predict_frame_ci(df, vehicles_dir, options, source)
    prepared = prepare_rows(df, db=db, vehicles_dir=vehicles_dir, options=options, source=source)
    results, lf = evaluate_prepared(prepared, options.extensions)
    res = df.copy()
    for c in PREDICTED_COLUMNS:
        res[c] = lf if c == "limiting_factor" else results[c]
    return res


@dataclass
class PreparedRows:
    """Rows grouped by running gear, with soil, grade, slip and covariates ready for the model."""

    n: int
    groups: list  # (row mask, Gear, SoilCells, grade, slip, covariates)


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
    """Validate a conditions table and build the per-group model inputs (no evaluation)."""
    n = len(df)
    explicit_soil = np.zeros(n, bool)
    if _has(df, SOIL_PARAM_COLUMNS):
        explicit_soil = np.all([np.isfinite(_num(df, c)) for c in SOIL_PARAM_COLUMNS], axis=0)
    need_db = ~explicit_soil
    if need_db.any():
        if "uscs" not in df.columns:
            missing = [c for c in SOIL_PARAM_COLUMNS if c not in df.columns]
            raise InputError(f"rows {_rows(need_db)} have no soil: give 'uscs' with 'moisture_pct' and "
                             f"'dry_density_g_cm3', or all of {', '.join(SOIL_PARAM_COLUMNS)} (missing: {', '.join(missing)})",
                             path=source, layer="soil")
        for col in ("moisture_pct", "dry_density_g_cm3"):
            if col not in df.columns:
                raise InputError(f"column '{col}' is needed with 'uscs'", path=source, layer="soil")
        if db is None:
            raise ConfigError("a soil database is needed for rows given by 'uscs'")

    if "vehicle" in df.columns:
        has_vehicle = df["vehicle"].notna().to_numpy() & (df["vehicle"].astype(str).str.strip() != "").to_numpy()
    else:
        has_vehicle = np.zeros(n, bool)
    if (~has_vehicle).any() and not _has(df, WHEEL_COLUMNS):
        raise InputError(f"rows {_rows(~has_vehicle)} have no running gear: give 'vehicle' or all of "
                         f"{', '.join(WHEEL_COLUMNS)}", path=source, layer="running gear")

    # Validate ranges of what is given.
    for col, lo, hi in (("moisture_pct", 0, 1000), ("dry_density_g_cm3", 0.5, 2.8), ("slope_pct", -500, 500),
                        ("slip", -1, 1), ("wheel_radius_m", 1e-3, 5), ("wheel_width_m", 1e-3, 5), ("load_N", 0, 1e7)):
        if col in df.columns:
            v = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
            bad = np.isfinite(v) & ((v < lo) | (v > hi))
            if bad.any():
                raise InputError(f"column '{col}' out of physical range [{lo}, {hi}] at rows {_rows(bad)} "
                                 f"(e.g. {v[bad][0]})", path=source, layer=col)

    gear_groups = []
    if has_vehicle.any():
        for name in sorted(set(df.loc[has_vehicle, "vehicle"].astype(str).str.strip())):
            rows = has_vehicle & (df["vehicle"].astype(str).str.strip() == name).to_numpy()
            gear_groups.append((rows, Gear.from_vehicle(_vehicle(name, vehicles_dir, source))))
    if (~has_vehicle).any():
        rows = ~has_vehicle
        sub = df[rows]
        grouser = _num(sub, "grouser_height_m", 0.0)
        lug = _num(sub, "lug_fraction", np.nan)
        lug = np.where(np.isfinite(lug), lug, np.where(grouser > 0, 1.0, 0.0))
        gear_groups.append((rows, Gear(
            radius=_num(sub, "wheel_radius_m"), width=_num(sub, "wheel_width_m"),
            deflection=_num(sub, "tire_deflection_m", 0.0), wheel_load=_num(sub, "load_N"),
            n_axles=_num(sub, "n_axles", 1.0), lug_fraction=lug, design_slip=_num(sub, "design_slip", 0.2))))

    covs = numeric_covariates(df)
    prepared = []
    for rows, gear in gear_groups:
        sub = df[rows]
        width = gear.width
        soil_e = soil_d = None
        ex = explicit_soil[rows]
        if ex.any():
            soil_e = soil_from_parameters(_num(sub, "soil_n"), _num(sub, "soil_kc_kN_m_n1"), _num(sub, "soil_kphi_kN_m_n2"),
                                          _num(sub, "soil_c_kPa"), _num(sub, "soil_phi_deg"), _num(sub, "soil_K_m"),
                                          width, pmax_kPa=_num(sub, "soil_pmax_kPa"))
        if (~ex).any():
            cls = _class_codes(sub["uscs"], source)
            soil_d = soil_from_database(db, cls, _num(sub, "moisture_pct"), _num(sub, "dry_density_g_cm3"),
                                        _num(sub, "temperature_C", 20.0), _num(sub, "layer_depth_m", np.inf),
                                        width, gear.lug_fraction, options)
        soil = soil_e if soil_d is None else soil_d if soil_e is None else _merge(ex, soil_e, soil_d)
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
    return PreparedRows(n, prepared)


def evaluate_prepared(prepared: PreparedRows, extensions=()) -> tuple[dict, np.ndarray]:
    """Evaluate the model on prepared rows; returns (predicted columns, limiting-factor names)."""
    n = prepared.n
    results = {c: np.full(n, np.nan) for c in PREDICTED_COLUMNS + EXTRA_COLUMNS if c != "limiting_factor"}
    lf = np.full(n, "", dtype=object)
    for rows, gear, soil, grade, slip, cov in prepared.groups:
        m = int(rows.sum())
        with np.errstate(all="ignore"):
            out = evaluate_cells(soil, gear, grade, slip=slip, extensions=extensions, covariates=dict(cov))
        out["torque_Nm"] = out["traction_coef"] * gear.wheel_load * gear.radius
        out["max_slope_pct"] = np.fmin(out["max_slope_traction_pct"], out["max_slope_power_pct"])
        out["normal_load_N"] = gear.wheel_load * (2.0 * np.asarray(gear.n_axles) if gear.has_powertrain else 1.0)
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


def _rows(mask):
    idx = np.flatnonzero(mask) + 1
    s = ", ".join(str(i) for i in idx[:8])
    return s + (" ..." if len(idx) > 8 else "")


def _class_codes(series, source):
    names = series.astype(str)
    canon = names.map(codes.canonical_class)
    bad = sorted(set(names[canon.isna()]))
    if bad:
        raise UnknownSoilClassError(f"unknown USCS class(es) {bad[:10]} (known: {', '.join(codes.known_class_names())})",
                                    path=source, layer="uscs")
    return canon.map(codes.CLASS_INDEX).to_numpy(dtype=np.int64)


def _vehicle(name, vehicles_dir, source):
    d = Path(vehicles_dir)
    p = d / f"{name}.yaml"
    if not p.exists():
        p = Path(name)
    if not p.exists():
        known = sorted(q.stem for q in d.glob("*.yaml")) if d.is_dir() else []
        raise InputError(f"unknown vehicle '{name}' (known in {d}: {', '.join(known) or 'none'})",
                         path=source, layer="vehicle")
    return load_vehicle(p)


def predict_file(conditions, out_csv, database=None, vehicles_dir=None, model_config=None, overwrite=False,
                 model_name=None) -> int:
    """Read a conditions CSV, predict, write the predictions CSV atomically. Returns the row count."""
    src = Path(conditions)
    if not src.exists():
        raise InputError("file not found", path=src, layer="conditions")
    out = check_output(out_csv, overwrite)
    try:
        df = pd.read_csv(src)
    except Exception as exc:  # noqa: BLE001 - pandas raises many types
        raise InputError(f"cannot be read as CSV ({exc})", path=src, layer="conditions") from None
    options = load_model_options(model_config) if model_config else ModelOptions()
    if model_name:
        options = options.model_copy(update={"name": model_name})
    db = None
    if "uscs" in df.columns and options.name != "cone_index":
        dbp = Path(database) if database else default_config_path("st_database.csv")
        if not dbp.exists():
            raise InputError("soil database not found (pass --database)", path=dbp, layer="database")
        db = SoilDatabase.from_csv(dbp)
    res = predict_frame(df, db=db, vehicles_dir=Path(vehicles_dir) if vehicles_dir else default_config_path("vehicles"),
                        options=options, source=str(src))
    write_csv_atomic(out, res, overwrite=True, float_format=None)
    return len(res)
