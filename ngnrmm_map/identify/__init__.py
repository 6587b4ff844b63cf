"""Parameter identification: turn test data into soil-database rows with their variance.

Two routes, as in the seeds (McCullough et al.):

- :mod:`.bevameter`: plate pressure-sinkage and shear-ring curves -> Bernstein k, n per run;
  Bekker kc, kphi, Reece k'c, k'phi and Wong's equivalent k over plate sizes; Mohr-Coulomb c,
  phi and Janosi-Hanamoto K (``ngnrmm-map fit-bevameter``);
- :mod:`.vehicle_sensor`: the vehicle as a sensor, Bernstein n and k from rut depth and motion
  resistance (measured directly, by coast-down, or from wheel power / torque)
  (``ngnrmm-map identify``).

This module holds the file-level functions the commands call (:func:`fit_bevameter_files`,
:func:`identify_file`), the soil-database row builder (:func:`database_rows_frame`) and atomic
writers. The schema of the rows is that of ``configs/st_database.csv`` (docs/st_database.md);
how each field is filled is in docs/identification.md.
"""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from ..codes import CLASS_INDEX, USCS_CLASSES, canonical_class
from ..atomic import write_csv_atomic, write_json_atomic
from ..errors import DatabaseError, InputError
from ..ranges import BY_COLUMN
from ..soil.database import REQUIRED_COLUMNS, SoilDatabase
from ..soil.state import degree_of_saturation
from ..table import default_config_path, numeric_column, read_table
from .bevameter import FitError, reduce_plate_table, reduce_shear_table
from .vehicle_sensor import (ASSUMPTIONS, RunningGear, identify, mu_soil_coast_down, mu_soil_from_power,
                             mu_vehicle_coast_down, sample_normal)

__all__ = ["FitError", "fit_bevameter_files", "identify_file", "identify_frame", "database_rows_frame",
           "soil_state", "write_json_atomic", "write_csv_atomic", "write_results", "default_database_path", "resolve_vehicle"]



# =========================================================================== paths and writers
def default_database_path() -> Path:
    """``configs/st_database.csv`` in the working folder if there, else in this repository."""
    return default_config_path("st_database.csv")


def write_results(json_out, result, db_rows=None, frame=None):
    """Write the database rows (if any) and the result JSON, each atomically."""
    if frame is not None:
        write_csv_atomic(db_rows, frame, overwrite=True)
    write_json_atomic(json_out, result, overwrite=True)


def resolve_vehicle(name_or_path) -> Path:
    """A vehicle YAML: a packaged vehicle's name or a path (``resources.resolve_vehicle``)."""
    from ..errors import ConfigError
    from ..resources import resolve_vehicle as _resolve

    try:
        p = _resolve(name_or_path)
    except ConfigError as exc:
        raise InputError(str(exc), path=name_or_path, layer="vehicle") from None
    if not p.is_file():
        raise InputError("vehicle file not found", path=p, layer="vehicle")
    return p


def _read_csv(path, what) -> pd.DataFrame:
    try:
        return read_table(path, what)
    except InputError as exc:
        raise FitError.from_input_error(exc, what) from None


# =========================================================================== database rows
#: Fields of a row that the identification commands do not measure, grouped as they are borrowed.
_BORROW_GROUPS = {
    "soil-soil shear": ("c_ss_kPa", "phi_ss_deg", "K_ss_m", "c_ss_std_kPa", "phi_ss_std_deg", "K_ss_std_m"),
    "rubber-soil shear": ("c_rs_kPa", "phi_rs_deg", "K_rs_m", "c_rs_std_kPa", "phi_rs_std_deg", "K_rs_std_m"),
    "second layer": ("n2", "kc2_kN_m_n1", "kphi2_kN_m_n2", "pmax2_kPa"),
    "unload/reload": ("K0_kN_m3", "Au_kN_m4"),
    "cone index": ("ci_0_15_kPa", "ci_15_30_kPa"),
}


def soil_state(uscs: str, moisture_pct: float, dry_density_g_cm3: float, db: SoilDatabase) -> dict:
    """Class code, class constants and degree of saturation S of a tested soil.

    S = w Gs / e with e = Gs / rho_d - 1 at the test's own dry density and the class's Gs from
    the database (:func:`ngnrmm_map.soil.state.degree_of_saturation`), clipped to [0, 1].
    """
    cls = canonical_class(uscs) if uscs is not None else None
    if cls not in USCS_CLASSES:
        raise FitError(f"unknown USCS soil class {uscs!r} (valid: {' '.join(USCS_CLASSES)})", column="uscs")
    if not (moisture_pct is not None and np.isfinite(moisture_pct) and moisture_pct >= 0):
        raise FitError(f"moisture must be a number >= 0 %, got {moisture_pct!r}", column="moisture_pct")
    if not (dry_density_g_cm3 is not None and np.isfinite(dry_density_g_cm3) and dry_density_g_cm3 > 0):
        raise FitError(f"dry density must be a number > 0 g/cm3, got {dry_density_g_cm3!r}",
                       column="dry_density_g_cm3")
    code = CLASS_INDEX[cls]
    const = {k: float(v[0]) for k, v in db.class_constants(np.array([code])).items()}
    gs = const["specific_gravity"]
    if not dry_density_g_cm3 < gs:
        raise FitError(f"dry density {dry_density_g_cm3} g/cm3 is not below the class's specific "
                       f"gravity {gs} (no voids)", column="dry_density_g_cm3")
    s_raw = float(degree_of_saturation(moisture_pct, dry_density_g_cm3, gs))
    return {"uscs": cls, "code": code, "S": min(max(s_raw, 0.0), 1.0), "S_unclipped": s_raw, **const}


def _nearest_row(db: SoilDatabase, cls: str, S: float) -> pd.Series:
    rows = db.rows(cls)
    i = int(np.argmin(np.abs(rows["state_saturation"].to_numpy() - S)))
    return rows.iloc[i]


def _fmt(v):
    return "" if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def build_database_row(*, state: dict, db: SoilDatabase, values: dict, method: str, source: str,
                       test_set: str, n_sets, notes: list) -> tuple[dict, list]:
    """One soil-database row (all REQUIRED_COLUMNS) and a list of warnings.

    ``values`` holds the identified fields (at least n, kc_kN_m_n1, kphi_kN_m_n2; optionally
    their stds, pmax_kPa and shear columns). Every other parameter field is taken from the
    database row of the same class nearest in S and named in ``borrowed_from``; ``status`` is
    ``measured`` (the p-z law is measured), ``class_assignment`` ``stated`` (the user gives the
    class), ``inference_rule`` names the identification method and the borrowing rule.
    """
    cls, S = state["uscs"], state["S"]
    near = _nearest_row(db, cls, S)
    row = {c: "" for c in REQUIRED_COLUMNS}
    row.update({"uscs": cls, "state_saturation": S, "moisture_pct_ref": values.pop("_moisture_pct"),
                "dry_density_ref_g_cm3": state["dry_density_ref_g_cm3"],
                "specific_gravity": state["specific_gravity"], "e_min": state["e_min"], "e_max": state["e_max"]})
    for k, v in values.items():
        row[k] = v
    borrowed, rules = [], [f"ID1 {method}"]
    near_desc = f"{cls} row S={float(near['state_saturation']):.3f} ({near['test_set'] or near['source']})"
    for group, cols in _BORROW_GROUPS.items():
        if all(c in values for c in cols if "std" not in c):
            continue   # identified here: its stds are the identified ones (blank if not measured)
        taken = [c for c in cols if c not in values and str(near[c]) not in ("", "nan")]
        for c in cols:
            if c not in values:
                row[c] = near[c]
        if taken:
            borrowed.append(f"{group} ({', '.join(taken)}): {near_desc} of {db.path.name}")
    if borrowed:
        rules.append("ID2 fields not identified by this test are borrowed from the database row of the "
                     "same class nearest in saturation (values and stds as they are there)")
    row["borrowed_from"] = " | ".join(borrowed)
    row["inference_rule"] = "; ".join(rules)
    row["n_sets"] = n_sets
    row["status"] = "measured"
    row["class_assignment"] = "stated"
    row["source"] = source
    row["test_set"] = test_set
    note = [f"S {S:.4f} from moisture {row['moisture_pct_ref']:.4g} % at the test's dry density "
            f"{state['test_dry_density_g_cm3']:.4g} g/cm3 with Gs {state['specific_gravity']:.3g} "
            f"(class reference density {state['dry_density_ref_g_cm3']:.4g} g/cm3)"]
    if state["S_unclipped"] != S:
        note.append(f"FLAG S clipped to {S:.3f} from {state['S_unclipped']:.3f}")
    row["notes"] = " | ".join(note + list(notes))
    warnings = []
    same = np.abs(db.rows(cls)["state_saturation"].to_numpy() - S) <= 1e-9
    if same.any():
        warnings.append(f"the database already has a {cls} row at S = {S:.6g}; appending this row "
                        "would be rejected (two rows of a class at one saturation): remove or replace "
                        "that row first")
    return {k: _fmt(v) for k, v in row.items()}, warnings


def database_rows_frame(rows: list, db: SoilDatabase) -> pd.DataFrame:
    """Rows as a frame in the schema's column order, checked by appending them to a copy of
    ``db`` (any same-class, same-saturation row of ``db`` left out) and loading it with
    :meth:`SoilDatabase.from_csv`.

    Raises
    ------
    FitError if the appended database would not load (the loader's message is kept).
    """
    frame = pd.DataFrame(rows, columns=list(REQUIRED_COLUMNS))
    base = pd.read_csv(db.path, dtype=str, keep_default_na=False, na_filter=False)
    keep = np.ones(len(base), dtype=bool)
    for r in rows:
        s = pd.to_numeric(base["state_saturation"], errors="coerce").to_numpy()
        keep &= ~((base["uscs"].to_numpy() == r["uscs"]) & (np.abs(s - float(r["state_saturation"])) <= 1e-9))
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d) / "st_database_check.csv"
        text = base[keep].to_csv(index=False, lineterminator="\n")
        text += frame.to_csv(index=False, header=False, float_format="%.10g", lineterminator="\n")
        tmp.write_text(text)
        try:
            SoilDatabase.from_csv(tmp)
        except DatabaseError as exc:
            raise FitError(f"the identified row(s) would not load into the soil database: {exc}") from None
    return frame


def _load_db(database) -> SoilDatabase:
    p = Path(database) if database else default_database_path()
    if not p.is_file():
        raise FitError("soil database not found (pass --database)", path=p)
    return SoilDatabase.from_csv(p)


def _state_from(uscs, moisture_pct, dry_density, db, what):
    missing = [n for n, v in (("--uscs", uscs), ("--moisture-pct", moisture_pct), ("--dry-density", dry_density))
               if v is None]
    if missing:
        raise FitError(f"database rows need the soil's class and state: give {', '.join(missing)}"
                       f" ({what})")
    st = soil_state(uscs, float(moisture_pct), float(dry_density), db)
    st["test_dry_density_g_cm3"] = float(dry_density)
    st["moisture_pct"] = float(moisture_pct)
    return st


# =========================================================================== fit-bevameter
def plate_law_basis(red: dict) -> dict:
    """What a soil-database row built from a plate reduction (one soil: a file or a group) holds.

    - two or more plate sizes, kc >= 0 and kphi >= 0: Bekker n, kc, kphi;
    - two or more sizes with a negative modulus: the common n, kc = 0, kphi = Wong's k_eq (R04 of
      docs/st_database.md), the two-plate values in the notes;
    - one plate size: the common n, kc = 0, kphi = k_eq, the k of that size: kc and kphi are not
      identifiable, and the law holds for that plate size (FLAG in the notes).

    Stds are the bootstrap over runs (null when no size has two runs); pmax is the largest fitted
    pressure (a failure pressure where a run was cut at its failure point). A size-dependent n
    (``size_dependence``), inflections, failure cuts and offsets are flagged in the notes.
    Returns a JSON-ready dict: ``uses``, ``values`` (database columns), ``method``, ``notes``.
    """
    bek, keq, boot = red["bekker"], red["wong_keq"], red.get("bootstrap") or {}

    def std(key):
        return (boot.get(key) or {}).get("std")

    sizes = len(red["sizes"])
    values = {"n": bek["n"]}
    notes = []
    boot_text = "std = bootstrap over runs (moduli as z_ref equivalents, z_ref 0.05 m)" if std("n") is not None \
        else "no std (no plate size has two runs)"
    if bek["kc_kN_m_n1"] is not None and bek["kc_kN_m_n1"] >= 0 and bek["kphi_kN_m_n2"] >= 0:
        uses = "bekker"
        values.update({"kc_kN_m_n1": bek["kc_kN_m_n1"], "kphi_kN_m_n2": bek["kphi_kN_m_n2"], "n_std": std("n"),
                       "kc_std_kN_m_n1": std("kc_kN_m_n1"), "kphi_std_kN_m_n2": std("kphi_kN_m_n2")})
        method = (f"fit-bevameter: Bekker n, kc, kphi by Wong's weighted least squares over {sizes} plate sizes; "
                  f"{boot_text}; pmax = largest fitted pressure")
    else:
        uses = "wong_keq"
        values.update({"kc_kN_m_n1": 0.0, "kphi_kN_m_n2": keq["keq_kN_m_n2"], "n_std": std("n"),
                       "kphi_std_kN_m_n2": std("keq_kN_m_n2")})
        if bek["kc_kN_m_n1"] is None:
            b = red["sizes"][0]["b_m"]
            method = (f"fit-bevameter: one plate size (b = {b:.4g} m): common n and Wong's k_eq by weighted least "
                      f"squares, kc = 0, kphi = k_eq (kc and kphi not identifiable); {boot_text}; pmax = largest "
                      "fitted pressure")
            notes.append(f"FLAG one plate size (b = {b:.4g} m): kc and kphi not identifiable; kphi = k_eq holds "
                         "for this plate size")
        else:
            method = ("fit-bevameter: two-plate Bekker fit gave a negative modulus (kc "
                      f"{bek['kc_kN_m_n1']:.4g}, kphi {bek['kphi_kN_m_n2']:.4g}), so Wong's equivalent k "
                      "is used (n common, kc = 0, kphi = k_eq; as R04 of docs/st_database.md); "
                      f"{boot_text}; pmax = largest fitted pressure")
            notes.append(f"Bekker two-plate fit negative: kc {bek['kc_kN_m_n1']:.4g} kN/m^(n+1), "
                         f"kphi {bek['kphi_kN_m_n2']:.4g} kN/m^(n+2); row uses k_eq")
    values["pmax_kPa"] = red["pmax_kPa"]
    dep = red["size_dependence"]
    if dep.get("n_size_dependent"):
        notes.append(f"FLAG {dep['flag']}; the row's common n misrepresents each size")
    if red["inflection"]["runs_detected"]:
        notes.append("FLAG p-z inflection in run(s) " + ", ".join(red["inflection"]["runs_detected"])
                     + ": the law spans two regimes (see the fit's JSON)")
    cut = [r for r, v in red["failure"]["runs_detected"].items() if v["cut"]]
    if cut:
        notes.append("failure point (load peak or plateau) in run(s) " + ", ".join(cut)
                     + ": law fitted up to it; pmax = the failure pressure")
    if red["fluff"]["runs_with_offset"]:
        notes.append(f"fluff offset subtracted in {red['fluff']['runs_with_offset']} run(s)")
    if red["fluff"]["rejected"]:
        notes.append("fluff offset rejected in run(s) " + ", ".join(red["fluff"]["rejected"]))
    return {"uses": uses, "values": {k: v for k, v in values.items() if v is not None},
            "method": method, "notes": notes}


def fit_bevameter_files(plates, shear=None, *, fluff="auto", pmax_kPa=None, failure="cut", n_boot=2000, seed=0,
                        group=None, shear_ring="grouser", db_rows=False, uscs=None, moisture_pct=None,
                        dry_density=None, source=None, test_set=None, database=None):
    """Reduce a plate table (and optionally a shear table) to parameters.

    Returns (result dict for OUT.json, rows frame or None, warnings). See
    :func:`ngnrmm_map.identify.bevameter.reduce_plate_table` for the plate table (``group``
    selects one group of a table with a ``test_set`` or ``group`` column) and
    :func:`~ngnrmm_map.identify.bevameter.reduce_shear_table` for the shear table. Each
    reduction of one soil (the file, or each group) gets ``database_row_basis``
    (:func:`plate_law_basis`). A database row describes one soil: with several groups
    ``--db-rows`` needs ``group``.
    """
    plates = Path(plates)
    res = reduce_plate_table(_read_csv(plates, "plates"), source=plates, fluff=fluff, pmax_kPa=pmax_kPa,
                             failure=failure, n_boot=n_boot, seed=seed, group=group)
    res = {"input": {"plates": str(plates), "shear": str(shear) if shear else None}, **res}
    soils = [g for g in res.get("groups", []) if "bekker" in g] if "groups" in res else [res]
    for red in soils:
        red["database_row_basis"] = plate_law_basis(red)
    if "groups" in res:
        res["database_row_basis"] = None
    warnings = [f"run {r}: not fitted: {why}" for r, why in res["runs_not_fitted"].items()]
    if shear:
        shear = Path(shear)
        res["shear"] = reduce_shear_table(_read_csv(shear, "shear"), source=shear)
        res["shear"]["ring"] = shear_ring
    frame = None
    if db_rows:
        if "groups" in res:
            raise FitError(f"{res['not_pooled']}; a database row describes one soil: pass --group with --db-rows",
                           path=plates, column=res["group_column"])
        db = _load_db(database)
        st = _state_from(uscs, moisture_pct, dry_density, db, "fit-bevameter")
        basis = res["database_row_basis"]
        values = {"_moisture_pct": st["moisture_pct"], **basis["values"]}
        method, notes = basis["method"], list(basis["notes"])
        if "shear" in res:
            sh = res["shear"]
            tag = "ss" if shear_ring == "grouser" else "rs"
            c = sh["c_kPa"]
            if c < 0:
                notes.append(f"FLAG Mohr-Coulomb intercept {c:.3g} kPa clipped to 0")
                c = 0.0
            values.update({f"c_{tag}_kPa": c, f"phi_{tag}_deg": sh["phi_deg"], f"K_{tag}_m": sh["K_m"]})
            if sh.get("K_std_m") is not None:
                values[f"K_{tag}_std_m"] = sh["K_std_m"]
            method += (f"; {'soil-soil (grouser ring)' if tag == 'ss' else 'rubber-soil (rubber ring)'} "
                       "c, phi = Mohr-Coulomb envelope of the peaks, K = mean Janosi-Hanamoto K over runs")
        row, w = build_database_row(
            state=st, db=db, values=values, method=method,
            source=source or f"fit-bevameter: {plates.name}" + (f", {Path(shear).name}" if shear else ""),
            test_set=test_set or (plates.stem + (f" {res['group']}" if res.get("group") else "")),
            n_sets=sum(1 for r in res["runs"] if r["fitted"]), notes=notes)
        warnings += w
        frame = database_rows_frame([row], db)
        res["database_row"] = row
    return res, frame, warnings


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
