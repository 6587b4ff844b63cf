"""The run's direction-dependent speed raster: open and check it, place points on it, load it.

``RUN_DIR/speed_by_heading_kph.tif``: 8 bands = headings 0, 45, ..., 315 deg clockwise from grid
north (``heading_000`` ... ``heading_315``), km/h when crossing the cell in that heading, 0 where
NOGO in that heading, nodata outside the theatre: uint16 steps of 0.01 km/h with the band scale
set (nodata 65535), or, from runs before that encoding, float32 km/h (nodata -9999). Either is read
as float32 km/h with nodata -9999. Its ``run_id`` tag must be the run folder's (``manifest.json``).

A run made without it (``outputs: {by_heading: false}``, the default) has its speeds by heading
computed when a route or a travel-time raster needs them (:class:`ComputedSpeeds`): the run
rebuilt from its folder (:func:`ngnrmm_map.routes.risk.rebuild`: the manifest's configuration,
the same inputs, checked unchanged by path and size) computes the 8 heading rows chunk by chunk
and stores them as the raster would (uint16 steps of 0.01 km/h, ``io.writers.cast_for``), so a
route on such a folder reads the same codes, to the bit, as on a run that wrote the file.
"""

from __future__ import annotations

import logging
import math
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import rasterio
from rasterio.windows import Window

from ..errors import InputError
from ..grid import Grid, to_grid_crs
from ..io.folder import check_schema, read_manifest
from .search import N_HEADINGS, SpeedCodes, kph_block_to_ms

log = logging.getLogger(__name__)

SPEED_FILE = "speed_by_heading_kph.tif"
#: the run's GO map, whose grid and run_id a run without the speed raster is routed on
GO_FILE = "go_nogo.tif"
NODATA = -9999.0
#: Rows read at a time when loading (8 bands x rows x width float32, twice).
_READ_ROWS = 256


@dataclass(frozen=True)
class SpeedRaster:
    path: Path
    run_id: str
    grid: Grid
    nodata: float      # of the values as read (km/h): :data:`NODATA`
    unit_m: float      # metres per CRS unit
    scale: float = 1.0           # the file's band scale and offset: km/h = stored x scale + offset
    offset: float = 0.0
    stored_nodata: float = NODATA  # the file's own nodata value
    #: the run has no speed raster: its stored values computed from the run's inputs
    computed: ComputedSpeeds | None = None

    @property
    def transform(self):
        return self.grid.transform

    @property
    def source(self) -> str:
        """What the speeds are read from, for messages."""
        return self.path.name if self.computed is None else f"{self.path.stem} computed from the run's inputs"


@dataclass(frozen=True)
class Endpoint:
    """A point given on the command line, in the run's CRS, and its cell."""

    name: str          # "--from" / "--to"
    given: tuple[float, float]
    x: float
    y: float
    row: int
    col: int


def open_run(run_dir) -> SpeedRaster:
    """The speed raster of a run folder, checked (bands, CRS in metres, run_id); for a run without
    one, the grid of its ``go_nogo.tif`` and its speeds computed when first read
    (:class:`ComputedSpeeds`)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError("is not a run folder (no such folder)", path=run_dir)
    m = read_manifest(run_dir)
    if m is None or not isinstance(m.get("run_id"), str):
        raise InputError("has no readable manifest.json with a run_id; is it a run folder?", path=run_dir)
    check_schema(m, run_dir)
    path = run_dir / SPEED_FILE
    if not path.exists():
        return _computed_run(run_dir, m, path)
    try:
        with rasterio.open(path) as ds:
            count, crs, transform = ds.count, ds.crs, ds.transform
            width, height, nodata, tag = ds.width, ds.height, ds.nodata, ds.tags().get("run_id")
            scales, offsets = set(ds.scales), set(ds.offsets)
    except rasterio.errors.RasterioError as exc:
        raise InputError(f"cannot be opened as a raster: is it damaged or incomplete? ({exc}); re-run the map",
                         path=path, layer="speed_by_heading") from None
    if count != N_HEADINGS:
        raise InputError(f"has {count} bands; expected {N_HEADINGS} (headings 0, 45, ..., 315 deg)",
                         path=path, layer="speed_by_heading")
    _check_tag(tag, m, path, "speed_by_heading")
    if len(scales) != 1 or len(offsets) != 1:
        raise InputError(f"has bands of different scales {sorted(scales)} or offsets {sorted(offsets)}; its 8 "
                         "headings are one quantity", path=path, layer="speed_by_heading")
    return SpeedRaster(path, m["run_id"], Grid(crs, transform, width, height), NODATA,
                       _metres_per_unit(crs, path, "speed_by_heading"), float(scales.pop()), float(offsets.pop()),
                       NODATA if nodata is None else float(nodata))


def _check_tag(tag, manifest: dict, path: Path, layer: str) -> None:
    if tag != manifest["run_id"]:
        raise InputError(f"carries run_id {tag!r}, not the run folder's {manifest['run_id']!r} (a file of another "
                         "run)", path=path, layer=layer)


def _metres_per_unit(crs, path: Path, layer: str) -> float:
    """Metres per unit of the raster's CRS; InputError without a CRS or for a geographic one."""
    if crs is None:
        raise InputError("has no CRS", path=path, layer=layer)
    if crs.is_geographic:
        raise InputError(f"has a geographic CRS ({crs.to_string()}); route lengths need a projected CRS",
                         path=path, layer=layer)
    try:
        return float(crs.linear_units_factor[1])
    except Exception:  # noqa: BLE001 - rasterio raises CRSError for CRSs without linear units
        return 1.0


def _computed_run(run_dir: Path, m: dict, path: Path) -> SpeedRaster:
    """The :class:`SpeedRaster` of a run folder without ``speed_by_heading_kph.tif``: the grid and
    run_id of its ``go_nogo.tif``, the speeds computed on first read; InputError for a model
    without per-heading speeds or a folder without its GO map."""
    from ..io.outputs import HEADING_NODATA, HEADING_STEP_KPH
    from ..models import model_names, model_spec

    model = ((m.get("model") or {}).get("name")) if isinstance(m.get("model"), dict) else None
    if isinstance(model, str) and model in model_names() and not model_spec(model).per_heading:
        heading_models = [n for n in model_names() if model_spec(n).per_heading]
        raise InputError(f"the run has no {SPEED_FILE}: the {model} model gives no per-heading speeds; map the "
                         f"theatre with --model {' or '.join(heading_models)} for routes", path=run_dir)
    go = run_dir / GO_FILE
    if not go.exists():
        raise InputError(f"has neither {SPEED_FILE} nor {GO_FILE}: an incomplete run folder; re-run the map",
                         path=run_dir)
    try:
        with rasterio.open(go) as ds:
            crs, transform, width, height, tag = ds.crs, ds.transform, ds.width, ds.height, ds.tags().get("run_id")
    except rasterio.errors.RasterioError as exc:
        raise InputError(f"cannot be opened as a raster: is it damaged or incomplete? ({exc}); re-run the map",
                         path=go, layer="go_nogo") from None
    _check_tag(tag, m, go, "go_nogo")
    grid = Grid(crs, transform, width, height)
    return SpeedRaster(path, m["run_id"], grid, NODATA, _metres_per_unit(crs, go, "go_nogo"), HEADING_STEP_KPH, 0.0,
                       float(HEADING_NODATA), ComputedSpeeds(run_dir, m, grid))


class ComputedSpeeds:
    """The stored values of the speed raster a run folder does not hold, computed on first read:
    uint16 codes, as the run would have written them, cell-major (H, W, 8) as the search takes
    them (:class:`~ngnrmm_map.routes.search.SpeedCodes`), so that loading them for a search
    needs no second copy (:meth:`take`)."""

    def __init__(self, run_dir: Path, manifest: dict, grid: Grid):
        self.run_dir, self.manifest, self.grid = run_dir, manifest, grid
        self._codes: np.ndarray | None = None

    def codes(self) -> np.ndarray:
        if self._codes is None:
            from .risk import rebuild

            log.info("%s: the run has no %s; computing its speeds by heading from its inputs (%d x %d cells)",
                     self.run_dir, SPEED_FILE, self.grid.width, self.grid.height)
            self._codes = heading_codes(rebuild(self.run_dir, self.manifest, self.grid, samples=False), self.grid)
        return self._codes

    def take(self) -> np.ndarray:
        """The codes, handed over: this object forgets them (read again, they are computed again)."""
        codes = self.codes()
        self._codes = None
        return codes


def heading_codes(rb, grid: Grid) -> np.ndarray:
    """The speeds by heading of a rebuilt run (``routes.risk.rebuild``) on ``grid`` as
    ``speed_by_heading_kph.tif`` stores them: uint16 whole steps of 0.01 km/h, nodata 65535
    (``io.outputs.heading_cast``), cell-major (H, W, 8), chunk by chunk."""
    import time

    import dask
    import dask.array as da

    from ..io.outputs import heading_cast
    from .risk import SPEED_ROWS

    t0 = time.perf_counter()
    stack = rb.build(SPEED_ROWS).stack
    cast = heading_cast()
    out = np.empty((grid.height, grid.width, N_HEADINGS), np.uint16)

    class Sink:
        shape, ndim, dtype = (N_HEADINGS, grid.height, grid.width), 3, out.dtype

        def __setitem__(self, key, value):
            bands, rows, cols = key
            out[rows, cols, bands] = cast(value).transpose(1, 2, 0)

    from dask import threaded

    with np.errstate(all="ignore"):
        # a store target needs only __setitem__ (dask's annotation asks for an array)
        target: Any = Sink()
        dask.compute(da.store(stack, target, lock=False, compute=False), scheduler=threaded.get)
    log.info("speeds by heading computed in %.1f s", time.perf_counter() - t0)
    return out


@contextmanager
def _stored(run: SpeedRaster, codes: np.ndarray | None = None):
    """What the stored values are read from: the raster (rasterio dataset) or the computed codes
    (``codes``: those, taken from :attr:`SpeedRaster.computed`)."""
    if run.computed is not None:
        yield _CodesReader(run.computed.codes() if codes is None else codes)
        return
    with rasterio.open(run.path) as ds:
        yield ds


class _CodesReader:
    """Computed codes (H, W, 8) read as a rasterio dataset is: ``dtypes`` and
    ``read(window=, out_dtype=)``, a copy (8, rows, cols)."""

    def __init__(self, codes: np.ndarray):
        self.codes = codes
        self.dtypes = (str(codes.dtype),) * codes.shape[2]

    def read(self, window, out_dtype=None):
        r0, c0 = int(window.row_off), int(window.col_off)
        a = self.codes[r0:r0 + int(window.height), c0:c0 + int(window.width)].transpose(2, 0, 1)
        return np.array(a, dtype=out_dtype or a.dtype, order="C")


def to_run_crs(run: SpeedRaster, points, crs: str | None):
    """``points`` [(x, y)] from ``crs`` (None: already the run's) into the run's CRS."""
    if crs is None:
        return [(float(x), float(y)) for x, y in points]
    xs, ys = to_grid_crs([p[0] for p in points], [p[1] for p in points], crs, run.grid.crs)
    return [(float(x), float(y)) for x, y in zip(xs, ys)]


def swapped_hint(run: SpeedRaster, given, crs: str | None) -> str:
    """A hint when ``given`` (x, y) lies outside the grid but (y, x) would be inside: latitude
    and longitude swapped (EPSG:4326 takes longitude first)."""
    try:
        ((x, y),) = to_run_crs(run, [(given[1], given[0])], crs)
    except Exception:  # noqa: BLE001 - a swapped point may not transform at all
        return ""
    col, row = ~run.transform @ (x, y)
    if 0 <= row < run.grid.height and 0 <= col < run.grid.width:
        order = "longitude first" if crs and "4326" in str(crs) else "x first"
        return f"; ({given[1]:.12g}, {given[0]:.12g}) is inside it: are x and y swapped? (X,Y is {order})"
    return ""


def locate(run: SpeedRaster, name: str, given, xy) -> Endpoint:
    """The cell of point ``xy`` (run CRS); InputError naming the point when it is outside the grid,
    on nodata, or NOGO in every heading."""
    x, y = xy
    label = f"{name} point ({given[0]:.12g}, {given[1]:.12g})"
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputError(f"{label} cannot be placed in the run's CRS ({run.grid.crs.to_string()})")
    col_f, row_f = ~run.transform @ (x, y)
    row, col = math.floor(row_f), math.floor(col_f)
    if not (0 <= row < run.grid.height and 0 <= col < run.grid.width):
        b = run.grid.bounds
        raise InputError(f"{label} is outside the grid of {run.source} (x {b[0]:.12g} .. {b[2]:.12g}, "
                         f"y {b[1]:.12g} .. {b[3]:.12g} in {run.grid.crs.to_string()})")
    with _stored(run) as ds:
        v = _read(ds, run, Window(col, row, 1, 1))[:, 0, 0].astype(np.float64)
    where = f"(cell row {row}, col {col})"
    if np.all((v == run.nodata) | ~np.isfinite(v)):
        raise InputError(f"{label} is on nodata {where} of {run.source}")
    if not np.any(np.isfinite(v) & (v > 0) & (v != run.nodata)):
        raise InputError(f"{label} is NOGO in every heading {where} of {run.source}")
    return Endpoint(name, (float(given[0]), float(given[1])), float(x), float(y), int(row), int(col))


def load_speeds(run: SpeedRaster) -> np.ndarray:
    """The speeds as (rows, cols, 8) float32 m/s, 0 where NOGO or nodata, read in row blocks."""
    H, W = run.grid.height, run.grid.width
    out = np.empty((H, W, N_HEADINGS), np.float32)
    with _stored(run) as ds:
        for r0 in range(0, H, _READ_ROWS):
            h = min(_READ_ROWS, H - r0)
            block = _read(ds, run, Window(0, r0, W, h))
            _check_speeds(block, run, r0)
            kph_block_to_ms(block, out[r0:r0 + h], np.float32(run.nodata))
    return out


def load_speed_codes(run: SpeedRaster) -> SpeedCodes | np.ndarray:
    """The speeds as the raster stores them, for the search: a uint16 raster's codes (H, W, 8),
    cell-major, 0 where NOGO or nodata, with the table of the m/s of each code
    (:class:`~ngnrmm_map.routes.search.SpeedCodes`: 16 B/cell, the same floats as
    :func:`load_speeds`, which needs 32); a float32 raster (runs before the uint16 encoding) as
    :func:`load_speeds` gives it. Checked as :func:`load_speeds` checks, read in row blocks."""
    with _stored(run) as ds:
        dtype = ds.dtypes[0]
    if dtype != "uint16":
        return load_speeds(run)
    kph = _decode(np.arange(1 << 16, dtype=np.float32), run)     # what _read makes of each code
    table = np.empty(1 << 16, np.float32)
    kph_block_to_ms(kph.reshape(1, 1, -1), table.reshape(1, -1, 1), np.float32(run.nodata))
    if table[0] != 0.0:                                     # an offset that makes code 0 a speed
        return load_speeds(run)
    bad, go = _bad_speeds(kph, run), table > 0.0
    H, W = run.grid.height, run.grid.width
    # computed codes are cell-major already: each block is read out and written back in place
    codes = run.computed.take() if run.computed is not None else np.empty((H, W, N_HEADINGS), np.uint16)
    with _stored(run, codes) as ds:
        for r0 in range(0, H, _READ_ROWS):
            raw = _read_stored(ds, run, Window(0, r0, W, min(_READ_ROWS, H - r0)))
            if bad[raw].any():
                _check_speeds(kph[raw], run, r0)
            raw[~go[raw]] = 0
            codes[r0:r0 + raw.shape[1]] = raw.transpose(1, 2, 0)
    return SpeedCodes(codes, table)


#: the fastest speed a mobility map can hold [km/h]: no ground vehicle crosses terrain faster
MAX_SPEED_KPH = 500.0


def _decode(a: np.ndarray, run: SpeedRaster) -> np.ndarray:
    """Stored values (float32, in place) as km/h: the band scale and offset applied, the file's
    nodata as :data:`NODATA`."""
    if (run.scale, run.offset, run.stored_nodata) == (1.0, 0.0, NODATA):
        return a
    nodata = a == np.float32(run.stored_nodata)
    a *= np.float32(run.scale)
    a += np.float32(run.offset)
    a[nodata] = NODATA
    return a


def _read_stored(ds, run: SpeedRaster, window, dtype=None) -> np.ndarray:
    """A window of the speed raster as stored (or as ``dtype``); InputError naming it where GDAL
    cannot decode it (a truncated or damaged file)."""
    try:
        return ds.read(window=window, out_dtype=dtype)
    except rasterio.errors.RasterioError as exc:
        raise InputError(f"is damaged or incomplete: rows {window.row_off}..{window.row_off + window.height - 1} "
                         f"cannot be read ({str(exc).split('. See')[0]}); re-run the map", path=run.path,
                         layer="speed_by_heading") from None


def _read(ds, run: SpeedRaster, window) -> np.ndarray:
    """A window of the speed raster as km/h (float32, nodata :data:`NODATA`)."""
    return _decode(_read_stored(ds, run, window, np.float32), run)


def _bad_speeds(kph: np.ndarray, run: SpeedRaster) -> np.ndarray:
    """Where a speed [km/h] is not nodata and is NaN, infinite or above :data:`MAX_SPEED_KPH`."""
    with np.errstate(invalid="ignore"):
        return (kph != np.float32(run.nodata)) & (~np.isfinite(kph) | (kph > MAX_SPEED_KPH))


def _check_speeds(block, run: SpeedRaster, r0: int):
    """InputError naming the raster and the first cell where a speed is not nodata and is NaN,
    infinite or above :data:`MAX_SPEED_KPH` (a route would be planned at that speed, or not at all)."""
    bad = _bad_speeds(block, run)
    if bad.any():
        b, i, j = (int(v[0]) for v in np.nonzero(bad))
        raise InputError(f"{int(bad.sum())} speed(s) NaN, infinite or above {MAX_SPEED_KPH:g} km/h (first "
                         f"{float(block[b, i, j]):g} km/h in band {b + 1}, row {r0 + i}, col {j}): not a mobility "
                         "map's speed (nodata is the file's nodata value); re-run the map",
                         path=run.path, layer="speed_by_heading")


def cell_centre(run: SpeedRaster, row: int, col: int) -> tuple[float, float]:
    x, y = run.transform @ (col + 0.5, row + 0.5)
    return float(x), float(y)
