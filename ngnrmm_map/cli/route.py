"""``ngnrmm-map route``."""

from __future__ import annotations

import math
from pathlib import Path

import click

from ..errors import NgnrmmError
from .common import fail as _fail, note_computed_speeds

_POINT_HELP = "two finite numbers separated by a comma"


def _parse_point(value) -> tuple[float, float] | None:
    parts = str(value).split(",")
    try:
        if len(parts) != 2:
            return None
        x, y = float(parts[0]), float(parts[1])
    except ValueError:
        return None
    return (x, y) if math.isfinite(x) and math.isfinite(y) else None


class PointType(click.ParamType):
    """A point ``X,Y`` (two finite numbers)."""

    name = "X,Y"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        p = _parse_point(value)
        if p is None:
            self.fail(f"'{value}' is not a point X,Y ({_POINT_HELP})", param, ctx)
        return p


class PointOrFileType(click.ParamType):
    """A point ``X,Y``, or the path of an existing vector file of points."""

    name = "X,Y|POINTS.gpkg"

    def convert(self, value, param, ctx):
        if isinstance(value, (tuple, Path)):
            return value
        p = _parse_point(value)
        if p is not None:
            return p
        if Path(value).exists():
            return Path(value)
        self.fail(f"'{value}' is not a point X,Y ({_POINT_HELP}) nor an existing vector file of points", param, ctx)


POINT = PointType()
POINT_OR_FILE = PointOrFileType()
AVOID_HELP = ("vector file of polygons closed to travel (any CRS; every cell they touch is closed); a point inside "
              "one is an error")


@click.command()
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.option("--from", "from_xy", required=True, type=POINT, help="start point X,Y (run CRS unless --crs)")
@click.option("--to", "to", required=True, type=POINT_OR_FILE,
              help="end point X,Y (run CRS unless --crs), or a vector file of points (one layer, its own CRS): a "
                   "route to each, named by its name or id field, else its index")
@click.option("--via", "via", multiple=True, type=POINT,
              help="a point X,Y to pass through (repeatable: visited in the order given)")
@click.option("--avoid", "avoid", default=None, type=click.Path(dir_okay=False), help=AVOID_HELP)
@click.option("--crs", default=None, help="CRS of the points (e.g. EPSG:4326, x = longitude); default: the run's")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="output GeoPackage (.gpkg)")
@click.option("--min-p-go", "min_p_go", type=click.FloatRange(0.0, 1.0), default=None, metavar="P",
              help="stochastic run: close a move unless, in each cell it reads, the fraction of samples GO in every "
                   "heading band it uses is at least P")
@click.option("--objective", type=click.Choice(["mean", "p10"]), default=None,
              help="stochastic run: search at the per-heading mean speed over the samples, or its 10th percentile "
                   "(default: the run's speed_by_heading_kph.tif)")
@click.option("--vehicles", type=click.IntRange(min=1), default=None, metavar="N",
              help="a column of N vehicles in one track, through the run's multi-pass term: the route of the last "
                   "vehicle, each one's time, and where the column first stalls on the first vehicle's route")
@click.option("--overwrite", is_flag=True, help="replace an existing output")
@click.option("--progress", "progress_kind", type=click.Choice(["none", "json"]), default="none", show_default=True,
              help="json: JSON lines on stderr (a progress event as the search starts, then done with the output or "
                   "error), for programs")
def route(run_dir, from_xy, to, via, avoid, crs, out, min_p_go, objective, vehicles, overwrite, progress_kind):
    """Least-time route between two points over a run's direction-dependent speeds.

    Reads RUN_DIR/speed_by_heading_kph.tif (a run made without it, the default: the same speeds
    computed from the run's inputs); writes a GeoPackage with one LineString per
    destination (layer 'route', run CRS, through cell centres and the --via points) and
    travel_time_s, length_m, mean_speed_kph, run_id, from_x, from_y, to_x, to_y (to_name for a
    file of destinations, via with --via, avoid with --avoid). On a stochastic run also
    p_passable, time_p50_s, time_p90_s and samples: the route over the run's own samples,
    recomputed from its inputs. With --vehicles N: vehicles, time_first_s, time_last_s,
    stall_k, stall_x, stall_y.
    """
    from ..progress import emit, emit_progress

    as_json = progress_kind == "json"
    try:
        if as_json:
            emit_progress(0.0, "search")
        from ..routes import find_routes

        note_computed_speeds(run_dir)
        r = find_routes(run_dir, from_xy, to, out, crs=crs, overwrite=overwrite, via=via, avoid=avoid,
                        min_p_go=min_p_go, objective=objective, vehicles=vehicles)
    except NgnrmmError as exc:
        if as_json:
            emit("error", message=str(exc))
        _fail(exc)
    for one in r["routes"]:
        t = one["travel_time_s"]
        name = f" to {one['to_name']}" if "to_name" in one else ""
        click.echo(f"route{name}: {one['length_m'] / 1000:.3f} km in {t:.0f} s ({t / 60:.1f} min), mean "
                   f"{one['mean_speed_kph']:.1f} km/h, {one['cells']} cells -> {r['out']}")
        if "stall_k" in one:
            tf = one["time_first_s"]
            where = "no vehicle stalls on the first vehicle's route" if one["stall_k"] is None else (
                f"vehicle {one['stall_k']} stalls at ({one['stall_x']:.12g}, {one['stall_y']:.12g}) on the first "
                "vehicle's route")
            click.echo(f"  column of {one['vehicles']}: first vehicle "
                       f"{'cannot drive it' if tf is None else f'{tf:.0f} s'}, last {one['time_last_s']:.0f} s; "
                       f"{where}")
        if "p_passable" in one:
            def _s(v):
                return "-" if v is None else f"{v:.0f} s"
            click.echo(f"  over {one['samples']} samples: passable in {100 * one['p_passable']:.1f} %, time p50 "
                       f"{_s(one['time_p50_s'])}, p90 {_s(one['time_p90_s'])}")
    if as_json:
        emit("done", outputs=[str(Path(r['out']).resolve())])


command = route
