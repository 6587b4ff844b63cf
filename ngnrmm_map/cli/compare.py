"""``ngnrmm-map compare``."""

from __future__ import annotations

import click

from ..errors import NgnrmmError
from .common import fail as _fail


@click.command()
@click.argument("run_a", type=click.Path(file_okay=False))
@click.argument("run_b", type=click.Path(file_okay=False))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False), help="output folder")
@click.option("--overwrite", is_flag=True, help="replace existing outputs in the output folder")
@click.option("--no-quicklook", is_flag=True, help="do not draw quicklook.png")
def compare(run_a, run_b, out_dir, overwrite, no_quicklook):
    """Compare the maps of two runs (output folders) on one grid.

    Writes go_agreement.tif (1 both GO, 2 both NOGO, 3 A-only GO, 4 B-only GO), smg_difference_kph.tif
    (A - B), summary.csv (by USCS class and moisture band), quicklook.png and compare.json.
    """
    try:
        from ..compare import compare_runs

        r = compare_runs(run_a, run_b, out_dir, overwrite=overwrite, quicklook=not no_quicklook)
    except NgnrmmError as exc:
        _fail(exc)
    ag = r["agreement"]
    click.echo(f"A: {r['run_a']['model']} ({r['run_a']['vehicle']}), GO {100 * r['go_fraction_a']:.1f}%; "
               f"B: {r['run_b']['model']} ({r['run_b']['vehicle']}), GO {100 * r['go_fraction_b']:.1f}%")
    click.echo(f"{r['cells_compared']} cells: agree {100 * ag['agreement']:.1f}% (both GO {100 * ag['both_go']:.1f}%, "
               f"both NOGO {100 * ag['both_nogo']:.1f}%), A-only GO {100 * ag['a_only_go']:.1f}%, "
               f"B-only GO {100 * ag['b_only_go']:.1f}%; mean SMG A - B {r['mean_smg_kph']['a_minus_b']:+.1f} km/h")
    click.echo(f"outputs in {out_dir}")


command = compare
