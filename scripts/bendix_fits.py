"""Fit the Bendix 1968 load-penetration tests group by group and write the numbers of the Bendix
check in docs/identification.md to a JSON.

Reads ``plate_tests.csv`` from the shared data folder (not copied into the project) and runs the
reduction of ``ngnrmm-map fit-bevameter PLATES --group G`` on each group twice: as the command
does by default (each run fitted up to its failure point) and with ``--failure report`` (every
point fitted), which shows what the failure cut changes.

    python scripts/bendix_fits.py --data ../shared/data/bendix-1968 --out docs/bendix-1968-fits.json --markdown
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

from ngnrmm_map.identify import fit_bevameter_files

COMMAND = "ngnrmm-map fit-bevameter {path} --group {group} --json OUT.json"


def _round(v, digits=6):
    """Floats to ``digits`` significant digits (JSON readable, stable across platforms)."""
    if isinstance(v, float):
        return float(f"{v:.{digits}g}")
    if isinstance(v, dict):
        return {k: _round(x, digits) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_round(x, digits) for x in v]
    return v


def _fluff_text(fluff: dict) -> str:
    if fluff.get("offset_m"):
        return f"offset {1e3 * fluff['offset_m']:.2f} mm subtracted"
    if fluff.get("rejected"):
        why = fluff["rejected"].split(" (")[0].split(":")[0]
        return f"{1e3 * fluff['z0_fitted_m']:.2f} mm rejected: {why}"
    return "no offset (RMSE gain below 5 %)" if fluff.get("z0_fitted_m") else "no offset (fitted z0 = 0)"


def _run_entry(run: dict, whole: dict) -> dict:
    fail = run["failure"]
    return {
        "run": run["run"], "group": run["group"], "plate_diameter_mm": 1e3 * run["plate_diameter_m"],
        "n": run["bernstein_n"], "k_kPa_m_n": run["bernstein_k_kPa_m_n"], "n_ci95_fit": run["ci95_fit"]["n"],
        "rmse_kPa": run["rmse_kPa"], "n_points": run["n_points"], "pmax_kPa": run["pmax_kPa"],
        "failure": ({"kind": fail["kind"], "z_mm": 1e3 * fail["z_m"], "p_kPa": fail["p_kPa"],
                     "drop_fraction": fail.get("drop_fraction")} if fail["detected"] else None),
        "fluff": _fluff_text(run["fluff"]), "fluff_offset_m": run["fluff"]["offset_m"],
        "fluff_z0_fitted_m": run["fluff"].get("z0_fitted_m"), "fluff_rejected": run["fluff"]["rejected"],
        "inflection": run["inflection"]["detected"],
        "whole_curve": {"n": whole["bernstein_n"], "k_kPa_m_n": whole["bernstein_k_kPa_m_n"],
                        "rmse_kPa": whole["rmse_kPa"], "pmax_kPa": whole["pmax_kPa"],
                        "fluff": _fluff_text(whole["fluff"]), "fluff_rejected": whole["fluff"]["rejected"]},
    }


def _group_entry(res: dict) -> dict:
    bek, keq, dep = res["bekker"], res["wong_keq"], res["size_dependence"]
    boot = res.get("bootstrap") or {}
    return {
        "group": res["group"], "runs": [r["run"] for r in res["runs"]],
        "sizes": [{"b_m": s["b_m"], "k_kPa_m_n": s["k_kPa_m_n"], "runs": s["runs"]} for s in res["sizes"]],
        "n_common": bek["n"], "n_common_std_bootstrap": (boot.get("n") or {}).get("std"),
        "kc_kN_m_n1": bek["kc_kN_m_n1"], "kphi_kN_m_n2": bek["kphi_kN_m_n2"],
        "bekker_not_identifiable": bek.get("not_identifiable"), "keq_kN_m_n2": keq["keq_kN_m_n2"],
        "rmse_bekker_kPa": bek["rmse_kPa"], "rmse_keq_kPa": keq["rmse_kPa"],
        "lack_of_fit": dep["lack_of_fit"],
        "n_by_size": [{k: s[k] for k in ("b_m", "runs", "n_per_run", "n_mean", "n_std", "ci95_mean", "n_fit",
                                         "ci95_fit")} for s in dep["sizes"]],
        "within_size_std_n": dep["within_size_std_n"], "n_size_dependent": dep["n_size_dependent"],
        "size_dependence_note": dep.get("flag") or dep.get("reason"),
        "pmax_kPa": res["pmax_kPa"], "pmax_common_kPa": res["pmax_common_kPa"],
        "database_row_basis": res["database_row_basis"],
    }


def summarise(data_dir: Path, n_boot: int = 2000, seed: int = 0) -> dict:
    """The per-run and per-group numbers of the Bendix check (JSON-ready, rounded)."""
    path = Path(data_dir) / "plate_tests.csv"
    groups = list(dict.fromkeys(pd.read_csv(path)["group"].astype(str)))
    runs, out_groups = [], []
    for g in groups:
        res, _, _ = fit_bevameter_files(path, group=g, n_boot=n_boot, seed=seed)
        whole, _, _ = fit_bevameter_files(path, group=g, n_boot=0, failure="report")
        by_run = {r["run"]: r for r in whole["runs"]}
        runs += [_run_entry(r, by_run[r["run"]]) for r in res["runs"]]
        out_groups.append(_group_entry(res))
    return _round({"source": str(path), "command": COMMAND.format(path="../shared/data/bendix-1968/plate_tests.csv",
                                                                  group="GROUP"),
                   "bootstrap": {"n_boot": n_boot, "seed": seed}, "runs": runs, "groups": out_groups})


def markdown(summary: dict) -> str:
    """The two tables of the Bendix check, as docs/identification.md prints them."""

    def f(v, fmt):
        return "n/a" if v is None else format(v, fmt)

    lines = ["| run | group | plate mm | n | k kPa/m^n | n 95 % (fit cov.) | RMSE kPa | pmax kPa | failure "
             "| fluff offset | whole curve: n, k, RMSE |", "|" + " --- |" * 11]
    for r in summary["runs"]:
        fail = r["failure"]
        ftxt = ("none" if fail is None else
                f"{fail['kind']} at {fail['z_mm']:.2f} mm, {fail['p_kPa']:.1f} kPa"
                + (f", drop {100 * fail['drop_fraction']:.1f} %" if fail.get("drop_fraction") else ""))
        w = r["whole_curve"]
        lines.append(f"| {r['run']} | {r['group']} | {r['plate_diameter_mm']:.1f} | {r['n']:.3f} | {r['k_kPa_m_n']:.0f} "
                     f"| {r['n_ci95_fit'][0]:.3f}-{r['n_ci95_fit'][1]:.3f} | {r['rmse_kPa']:.1f} | {r['pmax_kPa']:.1f} "
                     f"| {ftxt} | {r['fluff']} | {w['n']:.3f}, {w['k_kPa_m_n']:.0f}, {w['rmse_kPa']:.1f} |")
    lines += ["", "| group | sizes (runs) | common n (boot. std) | kc | kphi | k_eq | RMSE common n / per size / "
              "per run kPa | n by size: runs' mean +- std; joint fit (95 %) | n size-dependent | database row |",
              "|" + " --- |" * 10]
    for g in summary["groups"]:
        lof = g["lack_of_fit"]
        sizes = ", ".join(f"{2000 * s['b_m']:.1f} mm ({len(s['runs'])})" for s in g["sizes"])
        nbs = "; ".join(f"{2000 * s['b_m']:.1f} mm: {s['n_mean']:.3f}"
                        + (f" +- {s['n_std']:.3f}" if s["n_std"] is not None else "")
                        + f"; {s['n_fit']:.3f} ({s['ci95_fit'][0]:.3f}-{s['ci95_fit'][1]:.3f})" for s in g["n_by_size"])
        basis = g["database_row_basis"]["values"]
        lines.append(f"| {g['group']} | {sizes} | {g['n_common']:.3f} ({f(g['n_common_std_bootstrap'], '.3f')}) "
                     f"| {f(g['kc_kN_m_n1'], '.4g')} | {f(g['kphi_kN_m_n2'], '.4g')} | {g['keq_kN_m_n2']:.4g} "
                     f"| {lof['rmse_common_n_kPa']:.1f} / {lof['rmse_per_size_n_kPa']:.1f} / {lof['rmse_per_run_kPa']:.1f} "
                     f"| {nbs} | {'n/a' if g['n_size_dependent'] is None else ('yes' if g['n_size_dependent'] else 'no')} "
                     f"| {g['database_row_basis']['uses']}: n {basis['n']:.3f}, kc {basis['kc_kN_m_n1']:.4g}, "
                     f"kphi {basis['kphi_kN_m_n2']:.4g}, pmax {basis['pmax_kPa']:.4g} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data/bendix-1968"),
                    help="folder holding plate_tests.csv")
    ap.add_argument("--out", type=Path, default=Path("docs/bendix-1968-fits.json"), help="JSON to write")
    ap.add_argument("--bootstrap", type=int, default=2000, help="bootstrap resamples over runs")
    ap.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    ap.add_argument("--markdown", action="store_true", help="print the tables of the documentation")
    args = ap.parse_args(argv)
    summary = summarise(args.data, args.bootstrap, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=1) + "\n")
    if args.markdown:
        print(markdown(summary))
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
