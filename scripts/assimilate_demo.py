"""The assimilation loop on the sample theatre: a hidden wet patch, drives along least-time routes,
logs simulated from the truth, ``assimilate``, and the figure of docs/assimilation.md.

1. ``run`` the sample theatre stochastically (the prior map, P(GO) over ``--samples`` samples);
2. the truth: the sample's moisture plus a wet patch (+``--wet`` %-points in a disc of
   ``--radius-m`` with Gaussian edges, centred at ``--centre``);
3. drives: ``route`` between pairs of points across the theatre on the prior map, sampled every
   20 m; each sample's rut depth and motion resistance are ``predict`` (the table path) at the
   truth's state of its cell, with noise (rut depth sd 5 % + 5 mm, mu_soil sd 0.01); a sample
   the truth has NOGO is left out;
4. ``assimilate`` the prior run with the logs into a stochastic run;
5. the figure: the hidden truth's offset, the kriged correction with the drives, P(GO) before
   and after.

    python scripts/assimilate_demo.py [--out out/assimilate] [--figure docs/assimilation-sample.png]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import rasterio
import yaml

ROOT = Path(__file__).resolve().parents[1]
PAIRS = (((733500, 4067000), (759500, 4038500)), ((733500, 4039000), (759500, 4066500)),
         ((733500, 4053000), (759500, 4053000)), ((746000, 4068000), (746000, 4038000)),
         ((738000, 4061000), (755000, 4045000)))


def sh(args):
    print("$", " ".join(map(str, args)), flush=True)
    subprocess.run([str(a) for a in args], check=True)


def route_points(gpkg: Path, step: float):
    import geopandas as gpd

    line = gpd.read_file(gpkg).geometry.iloc[0]
    d = np.arange(0.0, line.length, step)
    pts = [line.interpolate(v) for v in d]
    return np.array([p.x for p in pts]), np.array([p.y for p in pts])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "out/assimilate")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs/assimilation-sample.png")
    ap.add_argument("--samples", type=int, default=50)
    ap.add_argument("--wet", type=float, default=8.0)
    ap.add_argument("--radius-m", type=float, default=5000.0)
    ap.add_argument("--centre", type=float, nargs=2, default=(745000.0, 4054000.0))
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    exe = Path(sys.executable).with_name("ngnrmm-map")
    prior = out / "prior"
    sh([exe, "run", ROOT / "configs/sample_soil.yaml", "--out", prior, "--overwrite", "--quiet", "--samples", args.samples,
        "--by-heading"])

    from ngnrmm_map.config import load_run
    from ngnrmm_map.grid import target_grid
    from ngnrmm_map.inputs import build_inputs
    from ngnrmm_map.codes import DEFAULT_USCS_CODES
    from ngnrmm_map.soil.database import SoilDatabase
    from ngnrmm_map.table import predict_frame

    run = load_run(ROOT / "configs/sample_soil.yaml")
    grid = target_grid(run)
    layers, _ = build_inputs(run, grid, 512)
    state = {k: np.asarray(layers[k].compute()) for k in ("uscs", "moisture", "density", "temperature", "layer_depth")}
    rows, cols = np.mgrid[0:grid.height, 0:grid.width]
    x = grid.transform.c + (cols + 0.5) * grid.transform.a
    y = grid.transform.f + (rows + 0.5) * grid.transform.e
    r = np.hypot(x - args.centre[0], y - args.centre[1])
    patch = args.wet * np.where(r <= args.radius_m, 1.0, np.exp(-((r - args.radius_m) / (0.3 * args.radius_m)) ** 2))
    truth_w = state["moisture"] + patch

    rng = np.random.default_rng(args.seed)
    db = SoilDatabase.from_csv(run.database_path)
    logs = []
    inv = ~grid.transform
    for i, (a, b) in enumerate(PAIRS):
        g = out / f"drive{i + 1}.gpkg"
        sh([exe, "route", prior, "--from", f"{a[0]},{a[1]}", "--to", f"{b[0]},{b[1]}", "--out", g, "--overwrite"])
        px, py = route_points(g, 20.0)
        c, rr = inv * (px, py)
        rr, c = np.floor(rr).astype(int), np.floor(c).astype(int)
        cls = state["uscs"][rr, c]
        df = pd.DataFrame({"uscs": [DEFAULT_USCS_CODES.get(int(k), "water") for k in cls],
                           "moisture_pct": truth_w[rr, c], "dry_density_g_cm3": state["density"][rr, c],
                           "temperature_C": state["temperature"][rr, c], "layer_depth_m": state["layer_depth"][rr, c],
                           "vehicle": "light_utility_4x4", "slope_pct": 0.0})
        soil = np.array([u not in ("water", "rock_paved", "urban") for u in df["uscs"]])
        p = predict_frame(df[soil], db=db)
        z, mu, go = p["sinkage_m"].to_numpy(), p["motion_resistance_coef"].to_numpy(), p["go"].to_numpy() == 1
        n = len(z)
        logs.append(pd.DataFrame({
            "drive_id": f"route{i + 1}", "time_s": np.arange(n) * 4.0, "x": px[soil], "y": py[soil],
            "ground_speed_mps": 5.0, "mr_coef": mu + rng.normal(0, 0.01, n),
            "rut_depth_m": z + rng.normal(0, 1, n) * (0.05 * z + 0.005)})[go])
    log_csv = out / "logs.csv"
    pd.concat(logs).to_csv(log_csv, index=False)
    new = out / "assimilated"
    sh([exe, "assimilate", prior, log_csv, "--out", new, "--samples", args.samples, "--overwrite"])
    # the truth's own map, for the agreement counts
    tw = out / "truth_moisture_pct.tif"
    with rasterio.open(tw, "w", driver="GTiff", width=grid.width, height=grid.height, count=1, dtype="float32",
                       crs=grid.crs, transform=grid.transform, nodata=-9999.0) as ds:
        ds.write(np.where(np.isfinite(truth_w), truth_w, -9999.0).astype("float32"), 1)
    cfg = yaml.safe_load((ROOT / "configs/sample_soil.yaml").read_text())
    cfg["base_dir"] = str(ROOT)
    cfg["inputs"]["moisture"] = str(tw)
    cfg["outputs"] = {"dir": str(out / "truth"), "intermediates": False, "quicklook": False}
    (out / "truth.yaml").write_text(yaml.safe_dump(cfg))
    sh([exe, "run", out / "truth.yaml", "--overwrite", "--quiet"])
    figure(out, prior, new, patch, grid, args.figure)


def _read(p):
    with rasterio.open(p) as ds:
        return ds.read(1, masked=True)


def figure(out, prior, new, patch, grid, png):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    import geopandas as gpd

    b = grid.bounds
    ext = (b[0], b[2], b[1], b[3])
    corr = _read(new / "correction_moisture_pct_mean.tif")
    p0, p1 = _read(prior / "p_go.tif"), _read(new / "p_go.tif")
    g0, g1, gt = _read(prior / "go_nogo.tif"), _read(new / "go_nogo.tif"), _read(out / "truth/go_nogo.tif")
    segs = gpd.read_file(new / "drives.gpkg")
    rep = json.loads((new / "assimilation.json").read_text())
    fig = Figure(figsize=(20, 10))
    FigureCanvasAgg(fig)
    ax = fig.subplots(2, 4)
    fig.subplots_adjust(left=0.03, right=0.97, bottom=0.04, top=0.9, wspace=0.3, hspace=0.2)
    top = float(max(np.nanmax(patch), 1.0))
    im = ax[0, 0].imshow(np.ma.masked_where(np.ma.getmaskarray(corr), patch), cmap="BrBG_r", vmin=-top, vmax=top,
                         extent=ext)
    fig.colorbar(im, ax=ax[0, 0], shrink=0.75, label="%-points")
    ax[0, 0].set_title("truth: the hidden moisture offset")
    im = ax[0, 1].imshow(corr, cmap="BrBG_r", vmin=-top, vmax=top, extent=ext)
    fig.colorbar(im, ax=ax[0, 1], shrink=0.75, label="%-points")
    segs.plot(ax=ax[0, 1], color="black", linewidth=0.8)
    ax[0, 1].set_title("corrected: kriged offset, and the drives")
    for a, p, t in ((ax[0, 2], p0, "P(GO) before"), (ax[0, 3], p1, "P(GO) after")):
        im = a.imshow(p, cmap="RdYlGn", vmin=0, vmax=1, extent=ext)
        fig.colorbar(im, ax=a, shrink=0.75)
        a.set_title(t)
    cm = ListedColormap(["#d7191c", "#1a9641"])
    for a, g, t in ((ax[1, 0], g0, "GO/NOGO: prior"), (ax[1, 1], gt, "GO/NOGO: truth"), (ax[1, 2], g1, "GO/NOGO: corrected")):
        a.imshow(g, cmap=cm, vmin=0, vmax=1, extent=ext, interpolation="nearest")
        a.set_title(t)
    differ = (g0 != gt).filled(False)
    agree = (g1 == gt).filled(False)
    code = np.ma.masked_where(~differ, np.where(agree, 1, 0))
    ax[1, 3].imshow(code, cmap=ListedColormap(["#7b3294", "#fdb863"]), vmin=0, vmax=1, extent=ext,
                    interpolation="nearest")
    segs.plot(ax=ax[1, 3], color="black", linewidth=0.5)
    ax[1, 3].set_title("prior wrong: still wrong (purple), right after (orange)")
    lodo = rep["lodo"]["pooled"]
    fig.suptitle(f"sample theatre: {int(differ.sum())} cells whose GO/NOGO the prior map has wrong; after the "
                 f"update {int((differ & agree).sum())} of them agree with the truth. Leave-one-drive-out RMSE of "
                 f"rut depth {1000 * lodo['rmse_rut_depth_m_prior']:.1f} -> {1000 * lodo['rmse_rut_depth_m_corrected']:.1f} mm, "
                 f"of mu_soil {lodo['rmse_mu_soil_prior']:.4f} -> {lodo['rmse_mu_soil_corrected']:.4f}", fontsize=11)
    fig.savefig(png, dpi=70)
    summary = {"cells_prior_wrong": int(differ.sum()), "of_them_right_after": int((differ & agree).sum()),
               "cells_prior_right_now_wrong": int((~differ & ~agree & ~np.ma.getmaskarray(g0)).sum()),
               "p_go_mean_before": float(p0.mean()), "p_go_mean_after": float(p1.mean()), "lodo": lodo,
               "mode": rep["correction"]["mode"], "lodo_score_by_mode": rep["correction"]["lodo_score_by_mode"],
               "variogram": {k: v for k, v in rep["variogram"].items() if k != "empirical"},
               "counts": rep["counts"]}
    (out / "demo.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))
    print(f"figure: {png}")


if __name__ == "__main__":
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    main()
