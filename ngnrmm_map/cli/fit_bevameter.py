"""``ngnrmm-map fit-bevameter``."""

from __future__ import annotations

import click

from ..errors import NgnrmmError
from .common import echo_warnings
from .common import fail as _fail


@click.command("fit-bevameter")
@click.argument("plates", type=click.Path(dir_okay=False))
@click.option("--shear", "shear", type=click.Path(dir_okay=False),
              help="shear-ring table: run, normal_pressure_kPa, shear_displacement_m, shear_stress_kPa")
@click.option("--json", "json_out", required=True, type=click.Path(dir_okay=False), help="results JSON")
@click.option("--db-rows", "db_rows", type=click.Path(dir_okay=False),
              help="write a soil-database row (the database's schema) to this CSV")
@click.option("--pmax", "pmax_kPa", type=click.FloatRange(min=0, min_open=True),
              help="fit only pressures up to this [kPa] (the application's pressure range)")
@click.option("--fluff", type=click.Choice(["auto", "fit", "none"]), default="auto", show_default=True,
              help="sinkage offset before the soil carries load (regime A)")
@click.option("--failure", type=click.Choice(["cut", "report"]), default="cut", show_default=True,
              help="a load peak or plateau (bearing failure) ends the fitted range (cut) or is only reported")
@click.option("--group", help="fit one group of a table with a test_set or group column")
@click.option("--bootstrap", "n_boot", type=click.IntRange(0, 100000), default=2000, show_default=True,
              help="bootstrap resamples over runs (0: none)")
@click.option("--seed", type=click.IntRange(0, 2**32 - 1), default=0, show_default=True, help="bootstrap seed")
@click.option("--shear-ring", type=click.Choice(["grouser", "rubber"]), default="grouser", show_default=True,
              help="grouser ring -> soil-soil (c_ss...), rubber ring -> rubber-soil (c_rs...)")
@click.option("--uscs", help="USCS class of the tested soil (for --db-rows)")
@click.option("--moisture-pct", type=float, help="gravimetric moisture of the tested soil [%] (for --db-rows)")
@click.option("--dry-density", type=float, help="dry density of the tested soil [g/cm3] (for --db-rows)")
@click.option("--source", help="source text of the row (default: the command and file names)")
@click.option("--test-set", help="test-set text of the row (default: the plate file's name)")
@click.option("--database", type=click.Path(dir_okay=False),
              help="soil database for class constants and borrowed fields: 'default' (the packaged one, the "
                   "default) or a CSV path")
@click.option("--overwrite", is_flag=True, help="replace existing output files")
def fit_bevameter(plates, shear, json_out, db_rows, pmax_kPa, fluff, failure, group, n_boot, seed, shear_ring, uscs,
                  moisture_pct, dry_density, source, test_set, database, overwrite):
    """Reduce bevameter plate (and shear-ring) tests in PLATES.csv to ST parameters.

    PLATES.csv is a long table: run, plate_diameter_m (or plate_width_m [, plate_length_m]),
    sinkage_m, pressure_kPa [, pressure_bound_kPa] [, group]. Writes Bernstein k, n per run, Bekker
    kc, kphi, Reece k'c, k'phi and Wong's equivalent k over plate sizes (per group), spreads and
    confidence intervals to OUT.json; what the data cannot identify is null with its reason.
    """
    try:
        from ..atomic import check_outputs
        from ..identify import default_database_path, fit_bevameter_files, write_results
        from ..resources import resolve_database

        database = resolve_database(database) if database else None
        check_outputs([json_out, db_rows], overwrite, inputs=[plates, shear, database or default_database_path()])
        res, frame, warnings = fit_bevameter_files(
            plates, shear, fluff=fluff, pmax_kPa=pmax_kPa, failure=failure, group=group, n_boot=n_boot,
            seed=seed, shear_ring=shear_ring, db_rows=bool(db_rows), uscs=uscs, moisture_pct=moisture_pct,
            dry_density=dry_density, source=source, test_set=test_set, database=database)
        write_results(json_out, res, db_rows, frame)
    except NgnrmmError as exc:
        _fail(exc)
    echo_warnings(warnings)
    for red in res["groups"] if "groups" in res else [res]:
        click.echo(summary_line(red))
    if "shear" in res:
        s = res["shear"]
        click.echo(f"shear: c {s['c_kPa']:.3g} kPa, phi {s['phi_deg']:.3g} deg, K {s['K_m']:.3g} m")
    click.echo(f"-> {json_out}" + (f", {db_rows}" if db_rows else ""))


def _num(v, fmt):
    return "n/a" if v is None else format(v, fmt)


def summary_line(red: dict) -> str:
    """One line per soil (the file or a group): runs, sizes, the database law and pmax; values the
    data do not identify print as n/a."""
    head = (f"{red['group']}: " if red.get("group") else "")
    runs = red["runs"]
    fitted = sum(1 for r in runs if r["fitted"])
    if "bekker" not in red or red.get("sizes") is None:
        return f"{head}{len(runs)} runs, {fitted} fitted: {red.get('not_fitted') or red.get('not_pooled', '')}"
    b, keq = red["bekker"], red["wong_keq"]
    count = f"{len(runs)} run{'s' if len(runs) != 1 else ''} ({fitted} fitted)"
    sizes = f"{len(red['sizes'])} plate size{'s' if len(red['sizes']) != 1 else ''}"
    text = (f"{head}{count}, {sizes}: n {_num(b['n'], '.3f')}, "
            f"kc {_num(b['kc_kN_m_n1'], '.4g')} kN/m^(n+1), kphi {_num(b['kphi_kN_m_n2'], '.4g')} kN/m^(n+2), "
            f"k_eq {_num(keq['keq_kN_m_n2'], '.4g')}, RMSE Bekker {_num(b['rmse_kPa'], '.3g')} / "
            f"per run {_num(red['bernstein_rmse_kPa'], '.3g')} kPa; pmax {_num(red['pmax_kPa'], '.4g')} kPa")
    failed = red["failure"]["runs_detected"]
    if failed:
        text += "; failure in " + ", ".join(f"{r} ({v['kind']} {v['p_kPa']:.4g} kPa)" for r, v in failed.items())
    if red["size_dependence"].get("n_size_dependent"):
        text += "; FLAG n depends on plate size"
    return text


command = fit_bevameter
