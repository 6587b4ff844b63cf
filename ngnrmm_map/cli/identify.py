"""``ngnrmm-map identify``."""

from __future__ import annotations

import click

from ..errors import NgnrmmError
from .common import echo_warnings
from .common import fail as _fail


@click.command("identify")
@click.argument("runs", type=click.Path(dir_okay=False))
@click.option("--vehicle", help="packaged vehicle name (light_utility_4x4, hmmwv_m1097, wheeled_8x8) or the path "
                                 "of a vehicle YAML")
@click.option("--json", "json_out", required=True, type=click.Path(dir_okay=False), help="results JSON")
@click.option("--db-rows", "db_rows", type=click.Path(dir_okay=False),
              help="write soil-database rows (the database's schema), one per group, to this CSV")
@click.option("--weight-n", "weight_N", type=click.FloatRange(100.0, 1e7),
              help="override the vehicle weight W [N] (100 N-10 MN)")
@click.option("--n-axles", type=click.IntRange(1, 12), help="override the number of axles N")
@click.option("--wheel-radius", type=click.FloatRange(0.05, 3.0), help="override the wheel radius R [m] (0.05-3)")
@click.option("--wheel-width", type=click.FloatRange(0.01, 2.0), help="override the tire width b [m] (0.01-2)")
@click.option("--tire-deflection", type=click.FloatRange(min=0), help="override the tire deflection [m]")
@click.option("--mu-vehicle", type=click.FloatRange(min=0),
              help="vehicle (powertrain) resistance for coast-down rows (default: pavement rows, column, config)")
@click.option("--contact-length", "contact_length_at", type=click.Choice(["mean", "sample"]), default="mean",
              show_default=True, help="contact length at the mean rut depth or at each sample's")
@click.option("--samples", "n_samples", type=click.IntRange(100, 10_000_000), default=20000, show_default=True,
              help="draws per test set when propagating summary statistics")
@click.option("--seed", type=click.IntRange(0, 2**32 - 1), default=0, show_default=True, help="seed of those draws")
@click.option("--group", help="analyse only this test_set / group")
@click.option("--assumption", type=click.Choice(["correlated", "constant", "measured"]), default="correlated",
              show_default=True, help="rut-depth assumption of the database rows")
@click.option("--uscs", help="USCS class of the soil (for --db-rows; or a uscs column)")
@click.option("--moisture-pct", type=float, help="gravimetric moisture [%] (for --db-rows; or a moisture_pct column)")
@click.option("--dry-density", type=float,
              help="dry density [g/cm3] (for --db-rows; or a dry_density_g_cm3 column)")
@click.option("--source", help="source text of the rows (default: the command and file name)")
@click.option("--test-set", help="test-set text of the rows (default: the group or file name)")
@click.option("--database", type=click.Path(dir_okay=False),
              help="soil database for class constants and borrowed fields: 'default' (the packaged one, the "
                   "default) or a CSV path")
@click.option("--overwrite", is_flag=True, help="replace existing output files")
def identify(runs, vehicle, json_out, db_rows, weight_N, n_axles, wheel_radius, wheel_width, tire_deflection,
             mu_vehicle, contact_length_at, n_samples, seed, group, assumption, uscs, moisture_pct, dry_density,
             source, test_set, database, overwrite):
    """Identify Bernstein n, k from rut depth and motion resistance in RUNS.csv (vehicle as a sensor).

    One row per sample: run, rut_depth_m and one of mr_coef; wheel_power_W + ground_speed_mps;
    wheel_torque_Nm + wheel_speed_rad_s + ground_speed_mps; coast_initial_speed_mps +
    coast_distance_m. Or one row per test set with mr_coef_mean, mr_coef_std, rut_depth_mean_m.
    """
    try:
        from ..atomic import check_outputs
        from ..identify import default_database_path, identify_file, write_results
        from ..resources import resolve_database, resolve_vehicle

        vehicle = str(resolve_vehicle(vehicle)) if vehicle else None
        database = resolve_database(database) if database else None
        check_outputs([json_out, db_rows], overwrite, inputs=[runs, vehicle, database or default_database_path()])
        overrides = {"weight_N": weight_N, "n_axles": n_axles, "radius_m": wheel_radius, "width_m": wheel_width,
                     "deflection_m": tire_deflection}
        res, frame, warnings = identify_file(
            runs, vehicle=vehicle, gear_overrides=overrides, mu_vehicle=mu_vehicle,
            contact_length_at=contact_length_at, n_samples=n_samples, seed=seed, group=group,
            db_rows=bool(db_rows), assumption=assumption, uscs=uscs, moisture_pct=moisture_pct,
            dry_density=dry_density, source=source, test_set=test_set, database=database)
        write_results(json_out, res, db_rows, frame)
    except NgnrmmError as exc:
        _fail(exc)
    echo_warnings(warnings)
    entries = res.get("groups") or [{"group": group or "all", **res}]
    for g in entries:
        c, r = g["constant_rut_depth"], g["correlated_rut_depth"]
        sd = "n/a" if c["n_std"] is None else f"{c['n_std']:.3f}"
        click.echo(f"{g['group']}: mu_soil {g['mu_soil_mean']:.4g}, rut {g['rut_depth_mean_m']:.4g} m, "
                   f"pmax {g['pmax_kPa']:.4g} kPa | constant RD n {c['n_mean']:.3f} (std {sd}) | "
                   f"correlated RD n {r['n_mean']:.3f}, k {r['k_kN_m_n2_mean']:.4g} kN/m^(n+2)")
    click.echo(f"-> {json_out}" + (f", {db_rows}" if db_rows else ""))


command = identify
