"""``ngnrmm-map travel-time``."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import NgnrmmError
from .common import fail as _fail, note_computed_speeds
from .route import AVOID_HELP, POINT


class SecondsListType(click.ParamType):
    """Times ``T1,T2,...`` in seconds (positive, distinct)."""

    name = "T1,T2,..."

    def convert(self, value, param, ctx):
        if isinstance(value, list):
            return value
        from ..routes.planning import parse_thresholds

        try:
            return parse_thresholds(value)
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


@click.command(name="travel-time")
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.option("--from", "from_xy", required=True, type=POINT, help="origin X,Y (run CRS unless --crs)")
@click.option("--crs", default=None, help="CRS of the origin (e.g. EPSG:4326, x = longitude); default: the run's")
@click.option("--avoid", "avoid", default=None, type=click.Path(dir_okay=False), help=AVOID_HELP)
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="output GeoTIFF (COG)")
@click.option("--isochrones", "isochrones", default=None, type=SecondsListType(),
              help="times in seconds, e.g. 300,600,900: write the area reachable within each as a polygon "
                   "(needs --isochrones-out)")
@click.option("--isochrones-out", "isochrones_out", default=None, type=click.Path(dir_okay=False),
              help="output GeoPackage of the isochrones (layer 'isochrones', attribute time_s)")
@click.option("--overwrite", is_flag=True, help="replace an existing output")
@click.option("--progress", "progress_kind", type=click.Choice(["none", "json"]), default="none", show_default=True,
              help="json: JSON lines on stderr (a progress event as the search starts, then done with the output or "
                   "error), for programs")
def travel_time(run_dir, from_xy, crs, avoid, out, isochrones, isochrones_out, overwrite, progress_kind):
    """Least travel time from one point to every cell of a run (direction-dependent speeds).

    Reads RUN_DIR/speed_by_heading_kph.tif (a run made without it, the default: the same speeds
    computed from the run's inputs); writes a float32 COG of seconds, 0 at the origin,
    -9999 (nodata) where unreachable or nodata, tagged with the run's run_id; with --isochrones,
    the area reachable within each time as (multi)polygons.
    """
    from ..progress import emit, emit_progress

    as_json = progress_kind == "json"
    if (isochrones is None) != (isochrones_out is None):
        raise click.UsageError("--isochrones and --isochrones-out go together: give the times and the GeoPackage")
    try:
        if as_json:
            emit_progress(0.0, "search")
        from ..routes import travel_time_raster

        note_computed_speeds(run_dir)
        r = travel_time_raster(run_dir, from_xy, out, crs=crs, overwrite=overwrite, avoid=avoid,
                               isochrones=isochrones or (), isochrones_out=isochrones_out)
    except NgnrmmError as exc:
        if as_json:
            emit("error", message=str(exc))
        _fail(exc)
    click.echo(f"travel time: {r['reached']} of {r['cells']} cells reachable, longest {r['max_s']:.0f} s "
               f"({r['max_s'] / 60:.1f} min) -> {r['out']}")
    outputs = [str(Path(r['out']).resolve())]
    if "isochrones" in r:
        parts = ", ".join(f"{i['time_s']:g} s {i['area_m2'] / 1e6:.3f} km2" for i in r["isochrones"])
        click.echo(f"isochrones: {parts} -> {r['isochrones_out']}")
        outputs.append(str(Path(r["isochrones_out"]).resolve()))
    if as_json:
        emit("done", outputs=outputs)


command = travel_time
