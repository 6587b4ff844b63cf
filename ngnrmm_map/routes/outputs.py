"""The two products of the search: least-time routes (GeoPackage) and a travel-time raster (COG),
with its isochrones (GeoPackage).

Each is written under a hidden temporary name in the output's folder, read back, then renamed
onto the output in one step: a failed or killed command never leaves a partial file under the
output's name and never removes what was there.
"""

from __future__ import annotations

import logging
import os
import time as _time
from pathlib import Path

import numpy as np
import rasterio

from ..errors import InputError, NgnrmmError, OutputError
from ..io.verify import verify_geotiff, writing
from ..io.writers import OutputSpec, describe_band, to_cog
from ..vectors import discard, prepare_output, publish, stage_layer, tmp_beside, unit_metres, write_layer
from .planning import avoid_mask, check_open, close_cells, isochrone_frame, read_destinations
from .search import SpeedCodes, least_time, moves_for, time_to_float32, trace
from .speeds import NODATA, Endpoint, cell_centre, load_speed_codes, locate, open_run, swapped_hint, to_run_crs

log = logging.getLogger(__name__)

ROUTE_LAYER = "route"
ISOCHRONE_LAYER = "isochrones"
TRAVEL_TIME_SPEC = OutputSpec(name="travel_time_s.tif", field="travel_time_s", dtype="float32", nodata=NODATA,
                              description="least travel time from the origin", units="s", resampling="average")


class NoRouteError(NgnrmmError):
    """No path of GO cells joins the two points."""


_tmp_beside = tmp_beside
_prepare = prepare_output
_publish = publish


# --------------------------------------------------------------------------- route
def find_route(run_dir, from_xy, to_xy, out, crs: str | None = None, overwrite: bool = False,
               connectivity: int = 16, via=(), avoid=None, **risk) -> dict:
    """The least-time route between two points of a run (through the ``via`` points in order,
    around the polygons of the file ``avoid``), written to the GeoPackage ``out`` (layer
    ``route``, one LineString in the run's CRS); returns its attributes. ``risk``: the
    keywords of :func:`find_routes` for a stochastic run (``min_p_go``, ``objective``)."""
    r = find_routes(run_dir, from_xy, to_xy, out, crs=crs, overwrite=overwrite, connectivity=connectivity,
                    via=via, avoid=avoid, **risk)
    return {**r["routes"][0], "settled": r["settled"], "out": r["out"], "search_s": r["search_s"]}


def _is_point(to) -> bool:
    return isinstance(to, (tuple, list)) and len(to) == 2 and not isinstance(to[0], (str, Path))


def find_routes(run_dir, from_xy, to, out, crs: str | None = None, overwrite: bool = False,
                connectivity: int = 16, via=(), avoid=None, min_p_go: float | None = None,
                objective: str | None = None, vehicles: int | None = None) -> dict:
    """Least-time routes from ``from_xy`` through the ``via`` points (in order) to ``to``: a point
    (x, y) or the path of a vector file of destination points (a route to each), avoiding the
    polygons of the vector file ``avoid``; written to the GeoPackage ``out`` (layer ``route``, a
    LineString per destination). Returns ``routes`` (each route's attributes, ``cells``),
    ``settled``, ``out`` and ``search_s``.

    On a stochastic run (:mod:`ngnrmm_map.routes.risk`): ``min_p_go`` closes a move unless, in
    each cell it reads, the fraction of samples GO in every band its heading uses is at least it;
    ``objective`` (``mean`` or ``p10``) searches at the per-heading mean speed over the samples or
    its 10th percentile instead of the run's speeds; every route gets ``p_passable``,
    ``time_p50_s`` and ``time_p90_s`` over the run's samples. ``vehicles`` N: a column in one
    track through the model's multi-pass term (:mod:`ngnrmm_map.routes.column`): the route of the
    last vehicle, with ``time_first_s``, ``time_last_s``, ``stall_k``, ``stall_x``, ``stall_y``."""
    from ..io.folder import read_manifest
    from ..models.stochastic import MEAN_ROWS, P10_ROWS, P_GO_ROWS, P_PAIR_ROWS
    from . import risk as rk

    run = open_run(run_dir)
    manifest = read_manifest(Path(run_dir)) or {}
    stochastic = rk.is_stochastic(manifest)
    if min_p_go is not None and not 0.0 <= float(min_p_go) <= 1.0:
        raise InputError(f"--min-p-go {min_p_go:g}: a probability is between 0 and 1")
    if objective is not None and objective not in rk.OBJECTIVES:
        raise InputError(f"--objective {objective!r}: one of {', '.join(rk.OBJECTIVES)}")
    if (min_p_go is not None or objective is not None) and not stochastic:
        flag = "--min-p-go" if min_p_go is not None else "--objective"
        raise InputError(f"{flag} needs a stochastic run (made with --samples N or an uncertainty: section); this "
                         "run has no samples", path=Path(run_dir))
    if vehicles is not None and (int(vehicles) < 1 or int(vehicles) != vehicles):
        raise InputError(f"--vehicles {vehicles}: the number of vehicles in the column is a whole number >= 1")
    if vehicles is not None and (min_p_go is not None or objective is not None):
        raise InputError("--vehicles does not combine with --min-p-go or --objective (the column's vehicles are "
                         "mapped at the mean soil state)")
    single = _is_point(to)
    inputs = [run.path, avoid, None if single else to]
    out = _prepare(out, overwrite, inputs)
    via = [tuple(v) for v in via]
    given = [tuple(from_xy), *via] + ([tuple(to)] if single else [])
    xy = to_run_crs(run, given, crs)
    stops = [_located(run, "--from", from_xy, xy[0], crs)]
    stops += [_located(run, "--via", v, p, crs) for v, p in zip(via, xy[1:1 + len(via)])]
    if single:
        ends = [_located(run, "--to", to, xy[-1], crs)]
        names: list[str | None] = [None]
    else:
        dests = read_destinations(to, run.grid.crs)
        ends = [_located(run, f"--to {name!r}", (x, y), (x, y), None) for name, x, y in dests]
        names = [name for name, _, _ in dests]
    t0 = _time.perf_counter()
    mask = avoid_mask(run, avoid) if avoid is not None else None
    for e in (*stops, *ends):
        check_open(mask, e, avoid)
    rb = rk.rebuild(run_dir, manifest, run.grid) if stochastic else None
    open_ = None
    speeds: np.ndarray | SpeedCodes
    first = None                                  # a column's first vehicle's speeds
    rbv = None
    if vehicles is not None:
        from .column import check_multi_pass

        rbv = rk.rebuild(run_dir, manifest, run.grid, samples=stochastic)
        check_multi_pass(rbv.run, Path(run_dir))
        rb = rbv.at_pass(int(vehicles)) if stochastic else None   # P(passable) of the last vehicle
        speeds = rk.pass_speeds(rbv.at_pass(int(vehicles)))
        first = rk.pass_speeds(rbv.at_pass(1))
        close_cells(first, mask)
    elif rb is not None and (min_p_go is not None or objective is not None):
        want = (P_GO_ROWS + P_PAIR_ROWS if min_p_go is not None else ()) + \
            ((MEAN_ROWS if objective == "mean" else P10_ROWS) if objective is not None else ())
        rows_h = rk.heading_rows(rb, want)
        at = {f: i for i, f in enumerate(want)}
        if min_p_go is not None:
            open_ = rk.open_bits(rows_h[[at[f] for f in P_GO_ROWS]], rows_h[[at[f] for f in P_PAIR_ROWS]],
                                 float(min_p_go))
        speeds = rk.speeds_from_rows(rows_h[[at[f] for f in (MEAN_ROWS if objective == "mean" else P10_ROWS)]]) \
            if objective is not None else load_speed_codes(run)
        del rows_h
    else:
        speeds = load_speed_codes(run)
    close_cells(speeds, mask)
    moves = moves_for(run.transform, connectivity, run.unit_m)
    t1 = _time.perf_counter()
    closed = " or areas to avoid" if mask is not None else ""
    if min_p_go is not None:
        closed += f" or moves below P(GO) {float(min_p_go):g}"
    try:
        legs, tails, settled = _search(run, speeds, moves, stops, ends, open_, closed)
    except NoRouteError as exc:
        if first is None or rbv is None or vehicles is None:
            raise
        raise NoRouteError(f"{exc} for the last vehicle of the column (pass {int(vehicles)}); "
                           + _stall_note(run, rbv, first, moves, stops, ends, int(vehicles), closed)) from None
    del speeds, open_
    t2 = _time.perf_counter()
    rows, lines, paths = [], [], []
    for b, name, tail in zip(ends, names, tails):
        seconds = sum(leg[0] for leg in legs) + tail[0]
        length = sum(leg[1] for leg in legs) + tail[1]
        coords = list(legs[0][2]) if legs else []
        for leg in [*legs[1:], tail] if legs else [tail]:
            coords += leg[2][1:] if coords else leg[2]
        a = stops[0]
        attrs = {
            "travel_time_s": seconds,
            "length_m": length,
            "mean_speed_kph": 3.6 * length / seconds if seconds > 0 else float("nan"),
            "run_id": run.run_id,
            "from_x": a.x, "from_y": a.y, "to_x": b.x, "to_y": b.y,
        }
        if name is not None:
            attrs["to_name"] = name
        if via:
            attrs["via"] = "; ".join(f"{s.x:.12g},{s.y:.12g}" for s in stops[1:])
        if avoid is not None:
            attrs["avoid"] = Path(avoid).name
        if objective is not None:
            attrs["objective"] = objective
        if min_p_go is not None:
            attrs["min_p_go"] = float(min_p_go)
        path: list = []
        for leg in [*legs, tail]:
            path += leg[4][1:] if path else leg[4]
        rows.append({**attrs, "cells": sum(leg[3] for leg in legs) + tail[3] - len(legs)})
        lines.append((coords, attrs))
        paths.append(path)
    if first is not None and rbv is not None and vehicles is not None:
        _column(run, rbv, first, moves, stops, ends, int(vehicles), closed, rows, lines, paths)
        del first
    if rb is not None:                           # the routes over the run's own samples
        t3 = _time.perf_counter()
        cells = list(dict.fromkeys(c for p in paths for c in rk.route_cells(p, moves)))
        samples = rk.cell_samples(rb, cells)
        where = {c: i for i, c in enumerate(cells)}
        for row, (_, attrs), p in zip(rows, lines, paths):
            stats = rk.summary(rk.route_distribution(p, moves, samples, where))
            attrs.update(stats)
            row.update(stats)
        log.info("route: the samples of %d cells recomputed in %.2f s", len(cells), _time.perf_counter() - t3)
    log.info("route: read %.2f s, search %.2f s, %d cells settled", t1 - t0, t2 - t1, settled)
    _write_routes(out, lines, run.grid.crs)
    return {"routes": rows, "settled": settled, "out": str(out), "search_s": t2 - t1}


def _search(run, speeds, moves, stops, ends, open_, closed):
    """The least-time legs between the stops, then from the last stop to each end: (legs, the
    tail to each end, cells settled); each leg as :func:`_leg` gives it."""
    w = run.grid.width
    settled = 0
    legs = []                                    # (seconds, length, coords, n, cells) via the via points
    for a, b in zip(stops[:-1], stops[1:]):
        time, pred, n = least_time(speeds, moves, (a.row, a.col), (b.row, b.col), open_)
        settled += n
        legs.append(_leg(run, time, pred, moves, w, a, b, n, closed))
    last = stops[-1]
    target = (ends[0].row, ends[0].col) if len(ends) == 1 else None
    time, pred, n = least_time(speeds, moves, (last.row, last.col), target, open_)
    settled += n
    tails = [_leg(run, time, pred, moves, w, last, b, n, closed) for b in ends]
    return legs, tails, settled


def _column(run, rbv, first, moves, stops, ends, vehicles, closed, rows, lines, paths):
    """A column's attributes (:mod:`ngnrmm_map.routes.column`) into each route's row and attributes:
    the first vehicle's time on the last vehicle's route, and where on its own route the column
    first stalls."""
    from .column import path_time, stall

    try:
        own_legs, own_tails, _ = _search(run, first, moves, stops, ends, None, closed)
    except NoRouteError:
        own_legs, own_tails = [], [None] * len(ends)
    for row, (_, attrs), p, tail in zip(rows, lines, paths, own_tails):
        col = {"vehicles": vehicles, "time_first_s": path_time(p, moves, first),
               "time_last_s": attrs["travel_time_s"], "stall_k": None, "stall_x": None, "stall_y": None}
        if tail is not None:
            own: list = []
            for leg in [*own_legs, tail]:
                own += leg[4][1:] if own else leg[4]
            st = stall(rbv, own, moves, vehicles)
            if st is not None:
                x, y = cell_centre(run, *st[1])
                col.update(stall_k=st[0], stall_x=x, stall_y=y)
        attrs.update(col)
        row.update(col)


def _stall_note(run, rbv, first, moves, stops, ends, vehicles, closed) -> str:
    """Where a column first stalls on the first vehicle's own route (to the first end), in words."""
    from .column import stall

    try:
        legs, tails, _ = _search(run, first, moves, stops, ends[:1], None, closed)
    except NoRouteError:
        return "the first vehicle has no route either"
    own: list = []
    for leg in [*legs, tails[0]]:
        own += leg[4][1:] if own else leg[4]
    st = stall(rbv, own, moves, vehicles)
    if st is None:
        return "every vehicle of the column makes the first vehicle's own route"
    x, y = cell_centre(run, *st[1])
    return f"on the first vehicle's own route vehicle {st[0]} stalls first, at ({x:.12g}, {y:.12g})"


def _leg(run, time, pred, moves, w, a: Endpoint, b: Endpoint, settled: int, closed: str):
    """(seconds, length [m], coords, number of cells, cells) of the least-time path from ``a`` to
    ``b`` in a search from ``a``: through the centres of its cells, the first and last replaced by
    the points."""
    seconds = float(time[b.row * w + b.col])
    if not np.isfinite(seconds):
        raise NoRouteError(f"no path from {a.name} point ({a.given[0]:.12g}, {a.given[1]:.12g}) to {b.name} point "
                           f"({b.given[0]:.12g}, {b.given[1]:.12g}): NOGO or nodata cells{closed} separate them in "
                           f"every heading (the origin reaches {settled} cells)")
    cells, length = trace(pred, moves, w, (b.row, b.col))
    coords = [cell_centre(run, r, c) for r, c in cells]
    coords[0], coords[-1] = (a.x, a.y), (b.x, b.y)
    if len(coords) == 1:
        coords = [(a.x, a.y), (b.x, b.y)]
    return seconds, length, coords, len(cells), cells


def _write_routes(out: Path, lines, crs):
    import geopandas as gpd
    from shapely.geometry import LineString

    cols = {k: [attrs[k] for _, attrs in lines] for k in lines[0][1]}
    gdf = gpd.GeoDataFrame(cols, geometry=[LineString(c) for c, _ in lines], crs=crs.to_wkt())
    write_layer(out, gdf, ROUTE_LAYER, "route")


# --------------------------------------------------------------------------- travel time
def travel_time_raster(run_dir, from_xy, out, crs: str | None = None, overwrite: bool = False,
                       connectivity: int = 16, avoid=None, isochrones=(), isochrones_out=None) -> dict:
    """The least travel time [s] from one point to every cell of a run, written as the COG ``out``
    (float32, nodata -9999 where unreachable or nodata, ``run_id`` tag of the run, units ``s``),
    around the polygons of the vector file ``avoid``; with ``isochrones`` (seconds) also the
    GeoPackage ``isochrones_out`` (layer ``isochrones``: a (multi)polygon per time, ``time_s``)."""
    run = open_run(run_dir)
    isochrones = sorted(float(t) for t in isochrones)
    if bool(isochrones) != (isochrones_out is not None):
        raise InputError("--isochrones and --isochrones-out go together: give the times and the GeoPackage")
    out = _prepare(out, overwrite, [run.path, avoid])
    iso_out = None
    if isochrones_out is not None:
        if Path(os.path.abspath(Path(isochrones_out).expanduser())) == out:
            raise OutputError(f"--out and --isochrones-out name one file '{out}'; give each its own file")
        iso_out = _prepare(isochrones_out, overwrite, [run.path, avoid, out])
    ((fx, fy),) = to_run_crs(run, [from_xy], crs)
    a = _located(run, "--from", from_xy, (fx, fy), crs)
    t0 = _time.perf_counter()
    mask = avoid_mask(run, avoid) if avoid is not None else None
    check_open(mask, a, avoid)
    speeds = load_speed_codes(run)
    close_cells(speeds, mask)
    moves = moves_for(run.transform, connectivity, run.unit_m)
    t1 = _time.perf_counter()
    time, _pred, settled = least_time(speeds, moves, (a.row, a.col))
    del speeds, _pred
    t2 = _time.perf_counter()
    grid = run.grid
    tt = np.empty(time.shape[0], np.float32)
    t_max = float(time_to_float32(time, tt, np.float32(NODATA)))
    del time
    tt = tt.reshape(grid.height, grid.width)
    iso = None
    if iso_out is not None:
        iso = isochrone_frame(tt, NODATA, isochrones, grid.transform, grid.crs, unit_metres(grid.crs), run.run_id)
    stage, tmp = _tmp_beside(out, ".stage.tif"), _tmp_beside(out, ".tif")
    iso_tmp = None
    tags = {"run_id": run.run_id, "units": "s", "origin_x": repr(a.x), "origin_y": repr(a.y),
            "source": run.source, "software": "ngnrmm-map travel-time"}
    if avoid is not None:
        tags["avoid"] = Path(avoid).name
    try:
        with writing(out, "travel-time raster"):
            block = 256 if max(grid.shape) <= 4096 else 512
            with rasterio.open(stage, "w", driver="GTiff", width=grid.width, height=grid.height, count=1,
                               dtype="float32", crs=grid.crs, transform=grid.transform, nodata=NODATA, tiled=True,
                               blockxsize=block, blockysize=block, BIGTIFF="IF_SAFER") as ds:
                describe_band(ds, TRAVEL_TIME_SPEC)
                ds.update_tags(**tags)
                ds.write(tt, 1)
            del tt
            to_cog(stage, tmp, TRAVEL_TIME_SPEC, grid)
        verify_geotiff(tmp, width=grid.width, height=grid.height, dtype="float32", run_id=run.run_id)
        if iso is not None and iso_out is not None:
            iso_tmp = stage_layer(iso_out, iso, ISOCHRONE_LAYER, "isochrones")
        _publish(tmp, out)
        if iso_tmp is not None and iso_out is not None:
            _publish(iso_tmp, iso_out)
    finally:
        for p in (stage, tmp):
            if p.exists():
                p.unlink()
        discard(iso_tmp)
    t3 = _time.perf_counter()
    log.info("travel-time: read %.2f s, search %.2f s, write %.2f s", t1 - t0, t2 - t1, t3 - t2)
    r = {"run_id": run.run_id, "origin": (a.x, a.y), "reached": settled, "cells": grid.width * grid.height,
         "max_s": t_max, "out": str(out), "search_s": t2 - t1}
    if iso is not None:
        r["isochrones_out"] = str(iso_out)
        r["isochrones"] = [{"time_s": float(t), "area_m2": float(s), "cells": int(c)}
                           for t, s, c in zip(iso["time_s"], iso["area_m2"], iso["cells"])]
    return r


def _located(run, name, given, xy, crs):
    """:func:`~ngnrmm_map.routes.speeds.locate`, with a hint where the point is outside the grid
    but would be inside with x and y swapped."""
    try:
        return locate(run, name, given, xy)
    except InputError as exc:
        if "is outside the grid" not in str(exc):
            raise
        hint = swapped_hint(run, given, crs)
        if not hint:
            raise
        raise InputError(exc.problem + hint, path=exc.path, layer=exc.layer) from None
