"""``ngnrmm-map assimilate``."""

from __future__ import annotations

import click

from ..errors import NgnrmmError
from .common import fail as _fail


@click.command()
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.argument("logs", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="the new run folder (not the prior run or inside it)")
@click.option("--crs", help="CRS of the logs' x, y (default: the run's; EPSG:4326 is lon, lat)")
@click.option("--log-vehicle", help="the vehicle that made the logs: a packaged name or a YAML (default: the run's)")
@click.option("--segment-m", type=float, default=50.0, show_default=True, help="path length of a segment [m]")
@click.option("--variogram-range", default="auto", show_default=True,
              help="practical range of the correction's variogram [m], or auto (fitted)")
@click.option("--samples", type=click.IntRange(1, 100000), default=None,
              help="a stochastic new run: Monte Carlo samples, the logs' posterior sd as the moisture sd")
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=None, help="seed of the new run's draws")
@click.option("--overwrite", is_flag=True, help="replace an earlier run in --out")
@click.option("--quiet", is_flag=True, help="no progress output")
def assimilate(run_dir, logs, out_dir, crs, log_vehicle, segment_m, variogram_range, samples, seed, overwrite, quiet):
    """Correct RUN_DIR's soil state with vehicle LOGS (CSV) and write the re-mapped run to --out.

    A log row is one sample of one drive: drive_id, time_s, x, y, ground_speed_mps, rut_depth_m and
    mr_coef, or wheel_power_W, or wheel_torque_Nm + wheel_speed_rad_s; optionally slip, grade_pct
    (docs/assimilation.md).
    """
    try:
        from ..assimilate import assimilate as run_assimilate

        m = run_assimilate(run_dir, list(logs), out_dir, crs=crs, log_vehicle_name=log_vehicle, segment_m=segment_m,
                           variogram_range=variogram_range, samples=samples, seed=seed, overwrite=overwrite,
                           progress=not quiet)
    except NgnrmmError as exc:
        _fail(exc)
    a = m["assimilation"]
    c = a["counts"]
    click.echo(f"assimilated {c['samples_used']} of {c['samples_read']} log samples ({c['segments']} segments, "
               f"{c['drives']} drives); dropped: " + (", ".join(f"{v} {k}" for k, v in c["dropped"].items()) or "none"))
    corr = a["correction"]
    click.echo(f"moisture correction significant on {100 * corr['significant_fraction_of_soil']:.1f}% of the soil "
               f"cells ({corr['wetter_cells']} wetter, {corr['drier_cells']} drier)")
    p = a["lodo"]["pooled"]
    if p["rmse_rut_depth_m_prior"] is not None:
        click.echo(f"leave-one-drive-out RMSE: rut depth {1000 * p['rmse_rut_depth_m_prior']:.1f} -> "
                   f"{1000 * p['rmse_rut_depth_m_corrected']:.1f} mm, mu_soil {p['rmse_mu_soil_prior']:.4f} -> "
                   f"{p['rmse_mu_soil_corrected']:.4f}")
    for q in a["disagreeing_polygons"]:
        click.echo(f"soil polygon {q['polygon']} (labelled {q['uscs']}, {q['segments']} segments): {q['verdict']}"
                   + (f"; the logs fit {q['best_class']} (chi2 {q['chi2_best']:.1f} against {q['chi2_labelled']:.1f}, "
                      f"limit {q['chi2_limit']:.1f})" if q["best_class"] else ""))
    click.echo(f"outputs in {out_dir}")


command = assimilate
