"""Vehicle logs for ``assimilate``: read, check and reduce to the samples a segment can use.

A log is a CSV with one row per sample of one drive. Columns (units):

========================  =====================================================================
``drive_id``              the drive (text or number; as ``identify``'s ``run``)
``time_s``                time [s]; must not decrease within a drive
``x``, ``y``              position in the run's CRS (``--crs`` names another; EPSG:4326 is lon, lat)
``ground_speed_mps``      ground speed over the terrain (GPS) [m/s]
``rut_depth_m``           rut depth behind the vehicle [m] (the static sinkage of the map's model)
resistance, one of        ``mr_coef`` (the soil's motion-resistance coefficient mu_soil [-]), or
                          ``wheel_power_W`` [W] (mu = P / (W v)), or ``wheel_torque_Nm`` [N m] +
                          ``wheel_speed_rad_s`` [rad/s] (P = torque x wheel speed, summed over the
                          wheels); per row the first present of these, in that order
``slip`` (optional)       the wheels' slip [-] (reported; the map's sinkage is the static one)
``grade_pct`` (optional)  grade along the heading of travel [%]; else from the DEM per segment
========================  =====================================================================

Wheel power and torque measure the soil's resistance plus the grade: mu_soil = P / (W v) - G,
G = grade / 100, the grade removed per segment (:mod:`.segments`). ``mr_coef`` is the soil's
coefficient as ``identify`` reads it (no grade is removed). The vehicle's internal resistance is
outside the wheel power, as in ``identify`` (McCullough et al., "Vehicle as a Sensor": mu_soil =
P_wheels / (W v_GPS)).

Errors name the file, the row and the column (exit 2): an unknown column, a cell that is not a
number, a drive whose time runs backwards. A sample that cannot be used is dropped and counted by
reason: outside the grid, not moving (speed below :data:`MIN_SPEED_MPS`), a blank required value
(the map's inputs dropping out are counted later, where they are read).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InputError
from ..table_io import numeric_column, read_table

REQUIRED = ("drive_id", "time_s", "x", "y", "ground_speed_mps", "rut_depth_m")
RESISTANCE = (("mr_coef",), ("wheel_power_W",), ("wheel_torque_Nm", "wheel_speed_rad_s"))
OPTIONAL = ("slip", "grade_pct")
ARRAYS = ("drive", "time_s", "x", "y", "speed", "rut", "tractive", "net", "grade", "slip", "source")
KNOWN = REQUIRED + tuple(c for cols in RESISTANCE for c in cols) + OPTIONAL
#: a sample slower than this is standing [m/s]
MIN_SPEED_MPS = 0.2


@dataclass
class Samples:
    """The usable samples of every log, in drive and time order (1-D arrays, one entry per sample).

    ``tractive`` is the resistance coefficient as measured (mr_coef, or P / (W v)), ``net`` True
    where it is the soil's already (mr_coef) and False where the grade is still in it (power).
    ``dropped`` counts the samples left out by reason; ``files`` the rows read per file.
    """

    drive: np.ndarray
    time_s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    speed: np.ndarray
    rut: np.ndarray
    tractive: np.ndarray
    net: np.ndarray
    grade: np.ndarray
    slip: np.ndarray
    source: np.ndarray
    dropped: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)

    def __len__(self):
        return len(self.x)

    def take(self, keep: np.ndarray, reason: str) -> "Samples":
        """These samples without those not in ``keep`` (counted under ``reason``)."""
        lost = int(np.count_nonzero(~keep))
        out = self.subset(keep)
        if lost:
            out.dropped[reason] = out.dropped.get(reason, 0) + lost
        return out

    def subset(self, index) -> "Samples":
        """The samples ``index`` selects (a mask or an order), with the same counts."""
        arrays: dict[str, Any] = {k: getattr(self, k)[index] for k in ARRAYS}
        return Samples(**arrays, dropped=dict(self.dropped), files=self.files)


def _error(problem, path, column):
    return InputError(problem, path=path, layer=column)


def _one_file(path, weight_N: float, index: int):
    df = read_table(path, "vehicle log")
    unknown = [c for c in df.columns if c not in KNOWN]
    if unknown:
        raise _error(f"unknown column '{unknown[0]}' (a log has {', '.join(REQUIRED)}, a resistance source "
                     "(mr_coef | wheel_power_W | wheel_torque_Nm + wheel_speed_rad_s) and optionally slip, "
                     "grade_pct)", path, unknown[0])
    for c in REQUIRED:
        if c not in df.columns:
            raise _error("required column missing", path, c)
    if not any(all(c in df.columns for c in cols) for cols in RESISTANCE):
        raise _error("no resistance source: give mr_coef, or wheel_power_W, or wheel_torque_Nm + "
                     "wheel_speed_rad_s", path, "mr_coef")
    n = len(df)
    num = {c: numeric_column(df, c, path, empty_hint="to drop the sample")
           for c in df.columns if c != "drive_id"}
    drive_raw = df["drive_id"]
    blank_drive = (drive_raw.isna() | (drive_raw.astype(str).str.strip() == "")).to_numpy()
    drive = np.array([f"{v}" for v in drive_raw.astype(str).str.strip()], dtype=object)
    # time must not run backwards within a drive (rows of a drive in file order)
    t = num["time_s"]
    for d in pd.unique(drive[~blank_drive]):
        rows = np.flatnonzero((drive == d) & np.isfinite(t))
        back = np.flatnonzero(np.diff(t[rows]) < 0)
        if len(back):
            r = rows[back[0] + 1]
            raise _error(f"drive {d!r}: time runs backwards at data row {r + 1} ({t[r]:g} s after "
                         f"{t[rows[back[0]]]:g} s); sort the log by time within each drive", path, "time_s")
    tractive = np.full(n, np.nan)
    net = np.zeros(n, bool)
    source = np.full(n, "", dtype=object)
    v = num["ground_speed_mps"]
    with np.errstate(divide="ignore", invalid="ignore"):
        for cols in RESISTANCE:
            if not all(c in df.columns for c in cols):
                continue
            if cols == ("mr_coef",):
                m = num["mr_coef"]
            elif cols == ("wheel_power_W",):
                m = num["wheel_power_W"] / (weight_N * v)
            else:
                m = num["wheel_torque_Nm"] * num["wheel_speed_rad_s"] / (weight_N * v)
            take = np.isnan(tractive) & np.isfinite(m)
            tractive[take] = m[take]
            net[take] = cols == ("mr_coef",)
            source[take] = cols[0]
    nan = np.full(n, np.nan)
    s = Samples(drive=np.array([f"{index}:{d}" for d in drive], dtype=object), time_s=t, x=num["x"], y=num["y"],
                speed=v, rut=num["rut_depth_m"], tractive=tractive, net=net, grade=num.get("grade_pct", nan),
                slip=num.get("slip", nan), source=source, files={str(path): n})
    required = ~blank_drive
    for c in ("time_s", "x", "y", "ground_speed_mps", "rut_depth_m"):
        required &= np.isfinite(num[c])
    required &= np.isfinite(tractive)
    return s, required


def read_logs(paths, weight_N: float) -> Samples:
    """Every usable sample of the logs ``paths`` (CSV), with blank and standing samples dropped.

    ``weight_N`` is the logging vehicle's weight W [N] (for mu = P / (W v)). A drive id names a
    drive within its file: the same id in two files is two drives.
    """
    parts, ok = [], []
    for i, p in enumerate(paths):
        s, good = _one_file(p, weight_N, i)
        parts.append(s)
        ok.append(good)
    arrays: dict[str, Any] = {k: np.concatenate([getattr(q, k) for q in parts]) for k in ARRAYS}
    s = Samples(**arrays,
                files={k: v for q in parts for k, v in q.files.items()})
    s = s.take(np.concatenate(ok), "a blank required value (drive_id, time_s, x, y, speed, rut depth, resistance)")
    s = s.take(s.speed >= MIN_SPEED_MPS, f"standing (ground speed below {MIN_SPEED_MPS} m/s)")
    # drive and time order (stable: a drive's samples stay in file order at equal times)
    order = np.lexsort((s.time_s, pd.factorize(s.drive)[0]))
    return s.subset(order)


def to_grid_crs(s: Samples, crs: str | None, grid_crs) -> Samples:
    """The samples' positions in the grid's CRS (``crs`` None: they are already)."""
    if crs is None:
        return s
    from ..grid import to_grid_crs as transform

    out = s.subset(slice(None))
    out.x, out.y = transform(s.x, s.y, crs, grid_crs)
    return out
