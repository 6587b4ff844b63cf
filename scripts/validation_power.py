"""Power of validate's two covariate tests on slip sweeps, by simulation.

Tables of G groups (``test_id``), each one soil, load, slope, pass number, ... with a slip sweep of
R rows from 0.02 to 0.7 (``tests/synth_measurements.py: conditions(sweep="slip")``); the truth's
stiffness falls with |slip|, at E noise sd at the sweep's end (``noise_for_sd``); the noise is
declared per row. For each (G, R, E) and seed, validate's covariate scan is run and three rates
are counted: slip significant by the group sign-flip test, by the within-group test (each at the
Bonferroni level validate applies), and by either (the scan's combined p < 0.05). E = 0 is the
control (the noise of the E = 2 table, no effect): its rates are false positives.

    python scripts/validation_power.py --seeds 16 --jobs 2 [--json out/power.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

GRID = [(g, r, e) for g in (5, 10) for r in (4, 6) for e in (0, 1, 2, 4)]


def one(args):
    g, rows, effect, seed = args
    from synth_measurements import conditions, hidden_truth, noise_for_sd

    from ngnrmm_map.soil.database import SoilDatabase
    from ngnrmm_map.validate import validate_frame
    from ngnrmm_map.validate.scoring import ALPHA

    db = SoilDatabase.from_csv(REPO / "configs" / "st_database.csv")
    df = conditions(g * rows, seed, group=rows, sweep="slip")
    noise = noise_for_sd(df, db, "slip_stiffness", effect or 2.0)
    truth = "slip_stiffness" if effect else "none"
    r, _ = validate_frame(hidden_truth(df, db, truth, noise=noise, seed=seed + 1000, sd_columns=True), db=db,
                          n_perm=199, n_boot=0, seed=seed)
    scan = {c["name"]: c for c in r["covariate_scan"]}
    c = scan.get("slip")
    k = 2 if c and c.get("p_within") is not None else 1
    return {"groups": g, "rows_per_group": rows, "effect_sd": effect, "seed": seed,
            "groups_test": bool(c and k * c["p_groups"] < ALPHA),
            "within_test": bool(c and c.get("p_within") is not None and 2 * c["p_within"] < ALPHA),
            "either": bool(c and c["p_value"] < ALPHA)}


def table(rows):
    lines = ["| groups | rows per group | effect (noise sd at the sweep's end) | sign-flip over groups, p < 0.025 | "
             "within-group, p < 0.025 | validate's scan (Holm) |", "| --- | --- | --- | --- | --- | --- |"]
    for g, r, e in GRID:
        mine = [x for x in rows if (x["groups"], x["rows_per_group"], x["effect_sd"]) == (g, r, e)]
        if not mine:
            continue
        rate = {k: sum(x[k] for x in mine) / len(mine) for k in ("groups_test", "within_test", "either")}
        label = "0 (control)" if e == 0 else f"{e}"
        lines.append(f"| {g} | {r} | {label} | {rate['groups_test']:.2f} | {rate['within_test']:.2f} | "
                     f"{rate['either']:.2f} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    work = [(g, r, e, s) for g, r, e in GRID for s in range(a.seeds)]
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(one, work))
    print(table(rows))
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
