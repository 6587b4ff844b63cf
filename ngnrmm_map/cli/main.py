"""``ngnrmm-map`` entry point. Heavy imports live inside the commands to keep --help fast."""

from __future__ import annotations

import logging
import sys

import click

from ..errors import NgnrmmError


def _fail(exc: Exception):
    click.echo(f"error: {exc}", err=True)
    sys.exit(2 if isinstance(exc, NgnrmmError) else 1)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="ngnrmm-map")
@click.option("-v", "--verbose", count=True, help="more log output")
def cli(verbose):
    """Simple Terramechanics vehicle mobility maps: GO/NOGO and speed made good."""
    logging.basicConfig(level=logging.WARNING - 10 * verbose, format="%(levelname)s %(name)s: %(message)s")


@cli.command()
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", type=click.Path(file_okay=False), help="output folder (overrides outputs.dir)")
@click.option("--chunks", type=click.IntRange(16, 8192), help="chunk side in cells (default: config, 512)")
@click.option("--overwrite", is_flag=True, help="replace existing outputs in the output folder")
@click.option("--intermediates/--no-intermediates", default=None,
              help="also write sinkage, motion resistance, max slopes, slip, slope, saturation")
@click.option("--model-config", type=click.Path(dir_okay=False), help="model options YAML (e.g. from validate)")
@click.option("--quiet", is_flag=True, help="no progress bar")
def run(config, out_dir, chunks, overwrite, intermediates, model_config, quiet):
    """Map the theatre described by CONFIG (YAML) and write COG GeoTIFFs."""
    try:
        from ..config import load_run
        from ..pipeline import run_pipeline

        r = load_run(config, model_override=model_config)
        m = run_pipeline(r, out_dir=out_dir, chunks=chunks, overwrite=overwrite, progress=not quiet,
                         intermediates=intermediates)
    except NgnrmmError as exc:
        _fail(exc)
    s = m["summary"]
    smg = s["speed_made_good_kph"]
    gf = s["go_fraction"]
    click.echo(f"{m['run']['name']}: {s['valid_cells']} cells, GO {100 * gf:.1f}%" if gf is not None
               else f"{m['run']['name']}: no valid cells")
    if smg["min_go"] is not None:
        click.echo(f"speed made good (GO cells): {smg['min_go']:.1f}-{smg['max']:.1f} km/h, mean {smg['mean_go']:.1f}")
    click.echo(f"outputs in {out_dir or r.resolve(r.config.outputs.dir)} ({m['timings_s']['total_s']:.1f} s)")


@cli.command()
@click.argument("conditions", type=click.Path(dir_okay=False))
@click.option("--out", "out_csv", required=True, type=click.Path(dir_okay=False), help="predictions CSV")
@click.option("--database", type=click.Path(dir_okay=False), help="soil database CSV (default: configs/st_database.csv)")
@click.option("--vehicles-dir", type=click.Path(file_okay=False), help="folder of vehicle YAMLs (default: configs/vehicles)")
@click.option("--model-config", type=click.Path(dir_okay=False), help="model options YAML")
@click.option("--overwrite", is_flag=True, help="replace an existing output file")
def predict(conditions, out_csv, database, vehicles_dir, model_config, overwrite):
    """Evaluate the model on the rows of CONDITIONS.csv and write PRED.csv."""
    try:
        from ..table import predict_file

        n = predict_file(conditions, out_csv, database=database, vehicles_dir=vehicles_dir,
                         model_config=model_config, overwrite=overwrite)
    except NgnrmmError as exc:
        _fail(exc)
    click.echo(f"{n} rows -> {out_csv}")


if __name__ == "__main__":  # pragma: no cover
    cli()
