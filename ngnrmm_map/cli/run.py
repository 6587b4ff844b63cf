"""``ngnrmm-map run``."""

from __future__ import annotations

import click

from ..errors import NgnrmmError
from .common import fail as _fail


@click.command()
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", type=click.Path(file_okay=False), help="output folder (overrides outputs.dir)")
@click.option("--chunks", type=click.IntRange(16, 8192), help="chunk side in cells (default: config, 512)")
@click.option("--overwrite", is_flag=True, help="replace existing outputs in the output folder")
@click.option("--intermediates/--no-intermediates", default=None,
              help="also write sinkage, motion resistance, max slopes, slip, slope, saturation")
@click.option("--model-config", type=click.Path(dir_okay=False), help="model options YAML (e.g. from validate)")
@click.option("--model", "model_name", type=click.Choice(["simple_terramechanics", "cone_index"]),
              help="soil model (overrides the config's model.name; default simple_terramechanics)")
@click.option("--quicklook/--no-quicklook", default=None, help="draw quicklook.png (default: outputs.quicklook)")
@click.option("--by-heading/--no-by-heading", default=None,
              help="write speed_by_heading_kph.tif, the 8-heading speeds route and travel-time read (default: "
                   "outputs.by_heading, off: they compute the speeds from the run's inputs)")
@click.option("--quiet", is_flag=True, help="no progress bar (--progress none)")
@click.option("--progress", "progress_kind", type=click.Choice(["bar", "json", "none"]), default=None,
              help="bar (default) | json: JSON lines on stderr ({\"event\": \"progress\", \"fraction\": 0.42, "
                   "\"phase\": \"compute\"}, then \"done\" with the outputs or \"error\"), for programs | none")
@click.option("--scheduler", default="threads", show_default=True,
              help="threads | synchronous | local:N (a LocalCluster of N worker processes, 1-256) | a "
                   "dask.distributed scheduler address (tcp://host:8786, tls://host:8786 or host:8786)")
@click.option("--samples", type=click.IntRange(1, 100000), default=None,
              help="Monte Carlo samples per cell: P(GO) and speed percentiles (overrides uncertainty.samples)")
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=None, help="seed of the draws (overrides uncertainty.seed)")
@click.option("--vehicle", "vehicles", default=None,
              help="map this vehicle instead of the config's: a packaged name or a vehicle YAML; a comma list maps "
                   "each (outputs in OUTPUTS_DIR-<vehicle>, or --out/<vehicle> for several)")
def run(config, out_dir, chunks, overwrite, intermediates, model_config, model_name, quicklook, by_heading, quiet,
        progress_kind, scheduler, samples, seed, vehicles):
    """Map the theatre described by CONFIG (YAML) and write COG GeoTIFFs."""
    from pathlib import Path

    from ..progress import emit, emit_progress

    progress = "none" if quiet else (progress_kind or "bar")
    as_json = progress == "json"
    done = []
    names = [v.strip() for v in vehicles.split(",") if v.strip()] if vehicles else [None]
    for vehicle in names:
        stem = Path(vehicle).stem if vehicle else None
        out = out_dir
        if vehicle is not None:
            out = str(Path(out_dir) / stem) if out_dir and len(names) > 1 else out_dir
        try:
            if as_json:
                emit_progress(0.0, "setup")
            from ..scheduler import check_scheduler

            scheduler = check_scheduler(scheduler)     # before anything is loaded
            from ..config import load_run
            from ..pipeline import run_pipeline

            r = load_run(config, model_override=model_config, model_name=model_name, vehicle=vehicle)
            if by_heading is not None:       # into the configuration, so the manifest records it
                r.config = r.config.model_copy(
                    update={"outputs": r.config.outputs.model_copy(update={"by_heading": by_heading})})
            if vehicle is not None and out is None:        # a folder of its own beside the config's
                out = f"{r.resolve(r.config.outputs.dir)}-{stem}"
            m = run_pipeline(r, out_dir=out, chunks=chunks, overwrite=overwrite,
                             progress="json" if as_json else progress == "bar",
                             intermediates=intermediates, scheduler=scheduler, quicklook=quicklook, samples=samples,
                             seed=seed)
        except NgnrmmError as exc:
            if as_json:
                emit("error", message=str(exc))
            _fail(exc)
        _summary(m, r, out)
        done.append(str(Path(out or r.resolve(r.config.outputs.dir)).resolve()))
    if as_json:
        emit("done", outputs=done)


def _summary(m, r, out_dir):
    s = m["summary"]
    smg = s["speed_made_good_kph"]
    gf = s["go_fraction"]
    click.echo(f"{m['run']['name']} ({r.model.name}, {r.vehicle.name}): {s['valid_cells']} cells, GO {100 * gf:.1f}%"
               if gf is not None
               else f"{m['run']['name']}: no valid cells")
    if smg["min_go"] is not None:
        click.echo(f"speed made good (GO cells): {smg['min_go']:.1f}-{smg['max']:.1f} km/h, mean {smg['mean_go']:.1f}")
    for line in _quality_lines(s) + _reading_notes(m, r):
        click.echo(line)
    u = s.get("uncertainty")
    if u:
        click.echo(f"P(GO) over {u['samples']} samples: mean {u['p_go_mean']:.3f}, largest standard error "
                   f"{u['p_go_standard_error_max']:.3f}")
    click.echo(f"outputs in {out_dir or r.resolve(r.config.outputs.dir)} ({m['timings_s']['total_s']:.1f} s)")


command = run


def _quality_lines(s) -> list[str]:
    """The data-quality counts of a run's summary ``s``, a line each, with where to see them."""
    n = s["valid_cells"]
    q = s.get("data_quality_cells")
    if q is None:           # a run without data_quality.tif: the model's two counts
        q = {"db_extrapolated": s.get("database_extrapolated_cells", 0),
             "beyond_pmax": s.get("pz_beyond_pmax_cells", 0)}
    text = {"no_soil": "no soil coverage (the soil layer is nodata where the DEM has data: the maps are nodata)",
            "db_extrapolated": "soil database extrapolated beyond its rows' states",
            "beyond_pmax": "wheel pressure beyond the p-z law's measured pmax",
            "db_inferred": "soil parameters from inferred (not measured) database rows",
            "state_nodata": "moisture, density or temperature nodata on soil"}
    from ..quality import BIT

    dq = "data_quality_cells" in s
    unmapped = ("no_soil", "state_nodata")        # nodata on the maps: not a share of the mapped cells
    lines = [f"data quality: {cells} cells {text[k]}"
             + (f" ({100 * cells / n:.1f} % of mapped cells)" if n and k not in unmapped else "")
             + (f" [data_quality.tif bit {BIT[k]}]" if dq else " [manifest.json]")
             for k, cells in q.items() if cells]
    return lines + [f"data quality: {w}" for w in s.get("warnings", ())]


def _reading_notes(m, r) -> list[str]:
    """How to read the intermediates whose values look wrong at first sight, when the run wrote
    them (README, "Model")."""
    out = set(m.get("outputs", ()))
    notes = []
    if "max_slope_power_pct.tif" in out:
        notes.append(f"note: max_slope_power_pct is the grade the engine climbs at the minimum speed "
                     f"({r.vehicle.min_speed_kph:g} km/h): hundreds of % at a crawl; the traction-limited slope binds")
    if "max_slope_traction_pct.tif" in out:
        notes.append("note: a negative max_slope_traction_pct means the tread cannot overcome the soil's resistance "
                     "even on the level (NOGO by traction unless downhill enough)")
    if "saturation.tif" in out:
        notes.append("note: saturation above 1 means moisture and dry density that no soil holds (over-full pores): "
                     "input layers that disagree, kept as they are")
    return notes
