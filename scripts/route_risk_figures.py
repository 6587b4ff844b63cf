"""Risk-aware routes and columns on the sample theatre: docs/routes-risk.png and the table of
docs/routes.md ("Risk-aware routes and columns on the sample theatre").

Per vehicle (default ``light_utility_4x4`` and ``tracked_m113``): a stochastic run of
``configs/sample_soil.yaml`` (100 samples, seed 0, the default uncertainty) with the model's
``multi_pass`` term (a = ``--multi-pass-a``, default -0.15: an assumption for the figure, the
sample configuration has none; at pass 1 it changes nothing) into ``OUT/<vehicle>``; then
``route`` from A to B four ways: the plain route (the map at the mean state, with its P(passable)
over the samples), ``--min-p-go 0.9``, ``--min-p-go 0.9 --objective p10`` and ``--vehicles 10``.
Writes ``OUT/routes-risk.json``, ``OUT/routes-risk.md`` and the figure (``--figure``): per vehicle
the least P(GO) over the 8 headings (``p_go_by_heading.tif``) with the four lines.

The CLI runs use a numba cache of their own (``--numba-cache``, default OUT/.numba-cache).
Deterministic; about 5 min on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import rasterio
import yaml

ROOT = Path(__file__).resolve().parents[1]
CLI = Path(sys.executable).with_name("ngnrmm-map")
A = (734445.0, 4064895.0)
B = (758385.0, 4040415.0)
#: the four ways: name, route options
WAYS = (("plain", []), ("p90", ["--min-p-go", "0.9"]), ("p90_p10", ["--min-p-go", "0.9", "--objective", "p10"]),
        ("column10", ["--vehicles", "10"]))


def sh(args):
    cmd = [str(CLI), *map(str, args)]
    print("+", " ".join(["ngnrmm-map", *cmd[1:]]), flush=True)
    return subprocess.run(cmd, check=False, capture_output=True, text=True, env=os.environ)


def xy(p):
    return f"{p[0]:.0f},{p[1]:.0f}"


def write_config(config: Path, out: Path, vehicle: str, a: float) -> Path:
    base = yaml.safe_load(config.read_text())
    base_dir = (config.parent / (base.get("base_dir") or ".")).resolve()
    model = dict(base.get("model") or {})
    model["extensions"] = [{"name": "multi_pass", "parameters": {"a": a}}]
    c = dict(base, name=f"routes_risk_{vehicle}", base_dir=str(base_dir), vehicle=vehicle, model=model)
    c["outputs"] = dict(base.get("outputs") or {}, dir=str((out / vehicle).resolve()), intermediates=False)
    c["uncertainty"] = {"samples": 100, "seed": 0}
    p = out / "configs" / f"{vehicle}.yaml"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(yaml.safe_dump(c, sort_keys=False))
    return p


def run_vehicle(config, out, vehicle, a_exp, skip):
    import geopandas as gpd

    d = out / vehicle
    if not skip:
        cfg = write_config(config, out, vehicle, a_exp)
        r = sh(["run", cfg, "--out", d, "--overwrite", "--quiet", "--no-quicklook", "--no-intermediates", "--by-heading"])
        if r.returncode:
            raise SystemExit(r.stderr)
    res = {"vehicle": vehicle}
    for name, opts in WAYS:
        gp = out / f"{vehicle}-{name}.gpkg"
        if not skip:
            r = sh(["route", d, "--from", xy(A), "--to", xy(B), *opts, "--out", gp, "--overwrite"])
            if r.returncode:
                res[name] = {"error": r.stderr.strip().splitlines()[-1]}
                continue
        row = gpd.read_file(gp, layer="route").iloc[0]
        keep = ("travel_time_s", "length_m", "p_passable", "time_p50_s", "time_p90_s", "time_first_s", "time_last_s",
                "stall_k", "stall_x", "stall_y")
        res[name] = {k: (None if row[k] is None or (isinstance(row[k], float) and np.isnan(row[k])) else
                         float(row[k])) for k in keep if k in row}
        res[name]["line"] = [list(c) for c in row.geometry.coords]
    with rasterio.open(d / "p_go_by_heading.tif") as ds:
        res["p_go_cells_min_0.9"] = float((ds.read().min(axis=0)[ds.read(1) != 255] * 0.004 >= 0.9).mean())
    return res


def figure(out: Path, results, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(6.2 * len(results), 6.0), constrained_layout=True)
    colours = {"plain": "#000000", "p90": "#e0209a", "p90_p10": "#ff8c00", "column10": "#00b8e6"}
    styles = {"plain": "--", "p90": "-", "p90_p10": "-", "column10": ":"}
    labels = {"plain": "mean state", "p90": "--min-p-go 0.9", "p90_p10": "--min-p-go 0.9 --objective p10",
              "column10": "--vehicles 10 (last vehicle)"}
    for ax, res in zip(np.atleast_1d(axes), results):
        with rasterio.open(out / res["vehicle"] / "p_go_by_heading.tif") as ds:
            a = ds.read().astype(float)
            t = ds.transform
        a[a == 255] = np.nan
        with np.errstate(all="ignore"):
            pmin = np.round(np.fmin.reduce(a, axis=0) * 0.004 * 10) / 10     # 11 grey levels: a smaller PNG
        ext = (t.c, t.c + t.a * a.shape[2], t.f + t.e * a.shape[1], t.f)
        im = ax.imshow(pmin, cmap="gray", vmin=-0.4, vmax=1.0, extent=ext)
        for name, _ in WAYS:
            r = res.get(name) or {}
            if "line" in r:
                xs, ys = zip(*r["line"])
                ax.plot(xs, ys, color=colours[name], ls=styles[name], lw=2.2, label=labels[name])
        ax.plot(*A, "ko")
        ax.plot(*B, "ks")
        ax.set_title(f"{res['vehicle']}: least P(GO) over the 8 headings")
        ax.legend(loc="lower left", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    cb = fig.colorbar(im, ax=axes, shrink=0.7, label="P(GO), the least of the 8 headings")
    cb.ax.set_ylim(0.0, 1.0)
    fig.savefig(path, dpi=80)
    from PIL import Image

    with Image.open(path) as im_:                          # a palette of 128 colours: a smaller PNG
        im_.convert("RGB").quantize(128, method=Image.Quantize.FASTOCTREE).save(path, optimize=True)
    print("figure:", path)


def markdown(results) -> str:
    lines = ["| vehicle | route | time [min] | length [km] | p_passable | time p50 / p90 [min] | column |",
             "| --- | --- | --- | --- | --- | --- | --- |"]

    def m(v):
        return "-" if v is None else f"{v / 60:.1f}"
    for res in results:
        for name, _ in WAYS:
            r = res.get(name) or {}
            if "error" in r:
                lines.append(f"| `{res['vehicle']}` | {name} | no route: {r['error']} | | | | |")
                continue
            col = ""
            if name == "column10":
                sk = r.get("stall_k")
                col = (f"first {m(r.get('time_first_s'))}, last {m(r.get('time_last_s'))} min; "
                       + ("no stall" if sk is None else f"vehicle {sk:.0f} stalls at ({r['stall_x']:.0f}, "
                                                         f"{r['stall_y']:.0f})"))
            pp = r.get("p_passable")
            lines.append(f"| `{res['vehicle']}` | {name} | {m(r['travel_time_s'])} | {r['length_m'] / 1000:.2f} | "
                         f"{'-' if pp is None else f'{pp:.2f}'} | {m(r.get('time_p50_s'))} / "
                         f"{m(r.get('time_p90_s'))} | {col} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "sample_soil.yaml")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "routes_risk")
    ap.add_argument("--vehicles", default="light_utility_4x4,tracked_m113")
    ap.add_argument("--multi-pass-a", type=float, default=-0.15)
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "routes-risk.png")
    ap.add_argument("--numba-cache", type=Path, default=None)
    ap.add_argument("--skip-runs", action="store_true", help="read the results of an earlier run")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    os.environ["NUMBA_CACHE_DIR"] = str(a.numba_cache or a.out / ".numba-cache")
    results = [run_vehicle(a.config, a.out, v, a.multi_pass_a, a.skip_runs) for v in a.vehicles.split(",")]
    (a.out / "routes-risk.json").write_text(json.dumps(results, indent=1))
    (a.out / "routes-risk.md").write_text(markdown(results))
    print(markdown(results))
    figure(a.out, results, a.figure)


if __name__ == "__main__":
    main()
