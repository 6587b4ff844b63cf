"""``ngnrmm-map validate``."""

from __future__ import annotations

import click

from ..errors import InputError, NgnrmmError
from .common import fail


@click.command()
@click.argument("measured", type=click.Path(dir_okay=False))
@click.option("--json", "json_out", required=True, type=click.Path(dir_okay=False), help="result JSON")
@click.option("--report", "report_dir", required=True, type=click.Path(file_okay=False), help="report folder")
@click.option("--folds", default=5, show_default=True, type=click.IntRange(2, 50), help="cross-validation folds")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0, 2**32 - 1),
              help="seed of the folds, permutations and bootstrap")
@click.option("--permutations", default=999, show_default=True, type=click.IntRange(19, 10000),
              help="resamples of each significance test (permutations; fewer lose power where many covariates "
                   "are scanned: docs/validation-method.md)")
@click.option("--bootstrap", default=50, show_default=True, type=click.IntRange(0, 2000), help="bootstrap refits for CIs")
@click.option("--database", type=click.Path(dir_okay=False),
              help="soil database: 'default' (the packaged one, the default) or the path of a database CSV")
@click.option("--vehicles-dir", type=click.Path(file_okay=False),
              help="folder of vehicle YAMLs that the vehicle column's names refer to (default: the packaged vehicles)")
@click.option("--model-config", type=click.Path(dir_okay=False), help="start from this model config")
@click.option("--steps", default=1, show_default=True, type=click.IntRange(1, 5),
              help="repeat on what remains after each extension")
@click.option("--noise", help="measurement noise per quantity, one sd in its unit for every row, e.g. "
              "'sinkage_m=0.0005,drawbar_pull_N=2' (a <quantity>_sd column gives it per row; default: from "
              "replicates, else an assumption the report states)")
@click.option("--design", "design_out", type=click.Path(dir_okay=False),
              help="write the next experiment's conditions table here (readable by predict), for an "
                   "unexplained, ambiguous or not yet significant finding")
@click.option("--rows", "design_rows", type=click.IntRange(4, 100000),
              help="about this many rows in the --design table, as whole repeats of every sweep (default: the "
                   "fewest that reach power 0.8)")
@click.option("--design-ranges", help="widen the --design sweep: 'COLUMN=LO:HI,...' (default: the measured range)")
@click.option("--overwrite", is_flag=True, help="replace an existing result JSON, report folder and design table")
def validate(measured, json_out, report_dir, folds, seed, permutations, bootstrap, database, vehicles_dir,
             model_config, steps, noise, design_out, design_rows, design_ranges, overwrite):
    """Show what the model gets wrong on MEASURED.csv, name the cause, extend the model, measure the gain."""
    try:
        from ..resources import resolve_database
        from ..validate import validate_file
        from ..validate.design import parse_ranges
        from ..validate.noise import parse_noise

        if (design_rows or design_ranges) and not design_out:
            raise InputError("--rows and --design-ranges size the --design table: give --design PATH too",
                             layer="--design")
        database = resolve_database(database) if database else None
        r = validate_file(measured, json_out, report_dir, n_folds=folds, seed=seed, database=database,
                          vehicles_dir=vehicles_dir, model_config=model_config, n_perm=permutations,
                          n_boot=bootstrap, overwrite=overwrite, steps=steps, noise=parse_noise(noise),
                          design_out=design_out, design_rows=design_rows, design_ranges=parse_ranges(design_ranges))
    except NgnrmmError as exc:
        fail(exc)
    f = r["finding"]
    click.echo(f"finding: {f['cause']} ({f['covariate']}): {f['summary']}")
    for q, v in (r.get("noise") or {}).items():
        if v["exceeds"]:
            click.echo(f"  misfit: {q} chi2 {v['chi2']:.4g} on {v['dof']} rows (p = {v['p_value']:.2g}); "
                       f"noise {v['description']}")
    for q, g in (r.get("gain") or {}).items():
        click.echo(f"  {q}: held-out RMSE {g['rmse_before']:.4g} -> {g['rmse_after']:.4g} ({100 * g['relative_gain']:.1f}%)")
    for i, st in enumerate(r.get("steps", [])[1:], start=2):
        click.echo(f"step {i}: {st['finding']['cause']} ({st['finding']['covariate']})")
    d = r.get("design")
    if d:
        click.echo(d.get("summary") or f"No experiment proposed: {d['reason']}.")
        if d.get("proposed"):
            click.echo(f"design: {design_out} ({d['rows']} rows; run it, measure, validate again)")
    click.echo(f"report: {report_dir}/report.md; model config: {r.get('model_config')}")


command = validate
