"""Hit rates of validate's attribution per class of synthetic measurement set, over seeds.

Each class (``tests/synth_measurements.py: CLASSES``) is a hidden truth, the conditions it is
measured under (160 rows in groups of 4, 3 % sinkage noise, grouped 5-fold) and the answer
validate should give. Every (class, seed) is judged right, honest (none, unexplained,
ambiguous, or calibration where the truth also has a mean offset), a false alarm (unexplained on
a noise-only control) or wrong (a named mechanism that is not the truth's, or a mechanism or
calibration named on a control). Prints a Markdown table.

    python scripts/validation_hit_rates.py --seeds 12 --jobs 2 [--first-seed 0] [--classes a,b] [--sds 3]
        [--json out/hit_rates.json]

``--sds`` sets the effect of the small-effect classes (``SMALL_EFFECTS``) in noise sd at the
covariate's extreme (their own: 2), for a power curve.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from synth_measurements import CLASSES, NO_MECHANISM, judge, make_class, steps_of  # noqa: E402


def one(args):
    name, seed, args_perm, sds = args
    from ngnrmm_map.soil.database import SoilDatabase
    from ngnrmm_map.validate import validate_steps

    from ngnrmm_map.errors import InputError

    db = SoilDatabase.from_csv(REPO / "configs" / "st_database.csv")
    try:
        rs, _ = validate_steps(make_class(name, seed, db, sds=sds), steps_of(name), db=db, n_perm=args_perm, n_boot=0,
                               seed=seed)
    except InputError as e:     # validate refuses the table (a value outside its physical range): no cause named
        return {"class": name, "seed": seed, "cause": "table refused", "covariate": None, "covariates": None,
                "verdict": "honest", "error": str(e)}
    f = rs[0]["finding"]
    steps = [r["finding"] for r in rs]
    return {"class": name, "seed": seed, "cause": "+".join(s["cause"] for s in steps),
            "covariate": "+".join(str(s.get("covariate")) for s in steps) if len(steps) > 1 else f.get("covariate"),
            "covariates": f.get("covariates"), "verdict": judge(name, f, steps)}


def table(rows, n_seeds):
    lines = ["| class | truth | right answer | right | honest | false alarm | wrong | outcomes |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, (kw, effect, mag, (cause, cov)) in CLASSES.items():
        mine = [r for r in rows if r["class"] == name]
        count = {v: sum(r["verdict"] == v for r in mine) for v in ("right", "honest", "false alarm", "wrong")}
        outcomes = {}
        for r in mine:
            key = r["cause"] + (f" ({'/'.join(r['covariates'])})" if r["covariates"] else
                                f" ({r['covariate']})" if r["covariate"] else "")
            outcomes[key] = outcomes.get(key, 0) + 1
        cond = ", ".join(f"{k}={v}" for k, v in kw.items()) or "independent"
        cause = " and ".join(cause) if isinstance(cause, tuple) else cause
        lines.append(f"| {name}{' *' if name in NO_MECHANISM else ''} | {effect} ({cond}) | {cause}"
                     f"{f' ({cov})' if cov else ''} | {count['right']}/{len(mine)} | {count['honest']} | "
                     f"{count['false alarm']} | {count['wrong']} | {'; '.join(f'{k}: {v}' for k, v in sorted(outcomes.items()))} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=12)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--first-seed", type=int, default=0, help="seeds first-seed .. first-seed+seeds-1")
    ap.add_argument("--classes", default="", help="comma-separated subset")
    ap.add_argument("--permutations", type=int, default=None,
                    help="resamples of each test (default: validate's own, ngnrmm_map.validate.core.N_PERM)")
    ap.add_argument("--sds", type=float, default=None,
                    help="effect of the small-effect classes in noise sd at the covariate's extreme (default: theirs)")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    from ngnrmm_map.validate.core import N_PERM

    n_perm = a.permutations or N_PERM
    names = [c for c in a.classes.split(",") if c] or list(CLASSES)
    work = [(n, s, n_perm, a.sds) for n in names for s in range(a.first_seed, a.first_seed + a.seeds)]
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(one, work))
    print(table(rows, a.seeds))
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
