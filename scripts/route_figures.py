"""Least-time routes and isochrones on the sample theatre for two vehicles: docs/routes-sample.png.

Runs ``configs/sample_soil.yaml`` (or ``--config``) through the CLI for each vehicle (default
``light_utility_4x4`` and ``tracked_m113``) into ``OUT/<vehicle>``, then per vehicle
``ngnrmm-map route`` from A to B and from B to A (``OUT/<vehicle>-route_ab.gpkg``,
``OUT/<vehicle>-route_ba.gpkg``: beside the run folder, which holds one run's files only) and
``ngnrmm-map travel-time`` from A (``OUT/<vehicle>-tt_from_a.tif``), and
draws the figure (``--figure``): per vehicle, the travel-time raster as isochrones every
``--step-min`` minutes over a hillshade of the DEM with the vehicle's NOGO cells tinted, and the
two routes. Writes ``OUT/routes.md`` (the table of docs/routes.md, "Sample theatre") and
``OUT/routes.json``.

A and B (``--a``, ``--b``, in the theatre's CRS, EPSG:32616) default to two cells near the
north-west and south-east corners of the sample theatre that are GO in every heading, with all
their neighbours within two cells, for both default vehicles.

The CLI runs use a numba cache of their own (``--numba-cache``, default OUT/.numba-cache; see
scripts/track_comparison.py). Deterministic; about 1 min.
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
A_DEFAULT = (734445.0, 4064895.0)
B_DEFAULT = (758385.0, 4040415.0)


def sh(args, quiet=False):
    cmd = [str(CLI), *map(str, args)]
    if not quiet:
        print("+", " ".join(["ngnrmm-map", *cmd[1:]]), flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=os.environ)


def point(s: str):
    x, y = (float(v) for v in s.split(","))
    return (x, y)


def write_config(config: Path, out: Path, vehicle: str) -> Path:
    base = yaml.safe_load(config.read_text())
    base_dir = (config.parent / (base.get("base_dir") or ".")).resolve()
    c = dict(base, name=f"routes_{vehicle}", base_dir=str(base_dir), vehicle=vehicle)
    c["outputs"] = dict(base.get("outputs") or {}, dir=str((out / vehicle).resolve()), intermediates=False)
    p = out / "configs" / f"{vehicle}.yaml"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(yaml.safe_dump(c, sort_keys=False))
    return p


def xy(p):
    return f"{p[0]:.0f},{p[1]:.0f}"


def run_vehicle(config: Path, out: Path, vehicle: str, a, b, quiet, skip_runs=False) -> dict:
    cfg = write_config(config, out, vehicle)
    d = out / vehicle
    if not skip_runs:
        _commands(cfg, d, a, b, quiet)
    return _read_results(d, vehicle)


def _commands(cfg, d, a, b, quiet):
    sh(["run", cfg, "--out", d, "--overwrite", "--quiet", "--no-quicklook", "--no-intermediates", "--by-heading"], quiet)
    sh(["route", d, "--from", xy(a), "--to", xy(b), "--out", beside(d, "route_ab.gpkg"), "--overwrite"], quiet)
    sh(["route", d, "--from", xy(b), "--to", xy(a), "--out", beside(d, "route_ba.gpkg"), "--overwrite"], quiet)
    sh(["travel-time", d, "--from", xy(a), "--out", beside(d, "tt_from_a.tif"), "--overwrite"], quiet)


def beside(d: Path, name: str) -> Path:
    """A route's or a raster's file beside the run folder ``d`` (``<folder>-<name>``)."""
    return d.parent / f"{d.name}-{name}"


def _read_results(d: Path, vehicle: str) -> dict:
    import geopandas as gpd

    res = {"vehicle": vehicle, "folder": str(d)}
    m = json.loads((d / "manifest.json").read_text())
    res["go_fraction"] = m["summary"]["go_fraction"]
    res["mean_smg_go_kph"] = m["summary"]["speed_made_good_kph"]["mean_go"]
    for k in ("ab", "ba"):
        g = gpd.read_file(beside(d, f"route_{k}.gpkg"))
        row = g.iloc[0]
        res[k] = {"travel_time_s": float(row["travel_time_s"]), "length_m": float(row["length_m"]),
                  "mean_speed_kph": float(row["mean_speed_kph"]),
                  "xy": np.asarray(row.geometry.coords).tolist()}
    with rasterio.open(beside(d, "tt_from_a.tif")) as ds:
        tt = ds.read(1).astype(float)
        tt[tt == ds.nodata] = np.nan
    res["reachable_fraction"] = float(np.isfinite(tt).mean())
    res["max_time_s"] = float(np.nanmax(tt))
    return res


def hillshade(dem, res, az=315.0, alt=45.0):
    gy, gx = np.gradient(dem, res)
    slope = np.arctan(np.hypot(gx, gy))
    aspect = np.arctan2(-gx, gy)
    a, z = np.radians(az), np.radians(90.0 - alt)
    hs = np.cos(z) * np.cos(slope) + np.sin(z) * np.sin(slope) * np.cos(a - aspect)
    return np.clip(hs, 0, 1)


def figure(out: Path, results: list, a, b, step_min: float, path: Path):
    import geopandas as gpd  # noqa: F401  (the routes were read with it)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = Path(results[0]["folder"])
    with rasterio.open(first / "go_nogo.tif") as ds:
        T, shape = ds.transform, (ds.height, ds.width)
    from rasterio.warp import Resampling, reproject

    dem = np.zeros(shape)
    with rasterio.open(ROOT / "sample_terrain/dem.tif") as src:
        reproject(rasterio.band(src, 1), dem, dst_transform=T, dst_crs=src.crs, resampling=Resampling.bilinear)
    hs = np.round(hillshade(dem, abs(T.a)) * 16) / 16      # 17 grey levels: a smaller PNG
    ext = [T.c / 1e3, (T.c + T.a * shape[1]) / 1e3, (T.f + T.e * shape[0]) / 1e3, T.f / 1e3]
    X = (T.c + T.a * (np.arange(shape[1]) + 0.5)) / 1e3
    Y = (T.f + T.e * (np.arange(shape[0]) + 0.5)) / 1e3
    fig, axes = plt.subplots(1, len(results), figsize=(5.6 * len(results), 5.4), constrained_layout=True)
    vmax = max(r["max_time_s"] for r in results) / 60.0
    levels = np.arange(step_min, vmax + step_min, step_min)
    for ax, r in zip(np.atleast_1d(axes), results):
        d = Path(r["folder"])
        with rasterio.open(d / "go_nogo.tif") as ds:
            go = ds.read(1)
        with rasterio.open(beside(d, "tt_from_a.tif")) as ds:
            tt = ds.read(1).astype(float)
            tt[tt == ds.nodata] = np.nan
        ax.imshow(hs, cmap="gray", extent=ext, vmin=0, vmax=1, interpolation="bilinear")
        nogo = np.ma.masked_where(go != 0, np.ones(shape))
        ax.imshow(nogo, cmap=matplotlib.colors.ListedColormap(["#e06060"]), alpha=0.3, extent=ext,
                  interpolation="nearest")
        cs = ax.contour(X, Y, tt / 60.0, levels=levels, cmap="plasma_r", vmin=0, vmax=vmax, linewidths=1.3)
        ax.clabel(cs, levels[1::2], fmt="%d min", fontsize=7, inline=True)
        fig.colorbar(cs, ax=ax, shrink=0.7, label="travel time from A [min]")
        for k, style, label in (("ab", "-", "A -> B"), ("ba", "--", "B -> A")):
            c = np.asarray(r[k]["xy"]) / 1e3
            ax.plot(c[:, 0], c[:, 1], style, color="black" if k == "ab" else "#ff7f0e", lw=1.8,
                    label=f"{label}: {r[k]['travel_time_s'] / 60:.1f} min, {r[k]['length_m'] / 1e3:.1f} km")
        for p, name in ((a, "A"), (b, "B")):
            ax.plot(p[0] / 1e3, p[1] / 1e3, "o", ms=7, mfc="white", mec="black")
            ax.annotate(name, (p[0] / 1e3, p[1] / 1e3), xytext=(6, 4), textcoords="offset points",
                        fontsize=10, weight="bold")
        ax.set_title(f"{r['vehicle']}: GO {100 * r['go_fraction']:.1f} % (NOGO tinted red),\n"
                     f"isochrones from A every {step_min:g} min", fontsize=9)
        ax.legend(loc="lower left", fontsize=8, framealpha=0.85)
        ax.set_xlabel("easting [km], EPSG:32616", fontsize=8)
        ax.set_ylabel("northing [km]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
    fig.suptitle("Sample theatre: least-time routes (16-connected, heading-dependent speeds) and travel time",
                 fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    import io

    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=75, metadata={"Software": None})
    plt.close(fig)
    buf.seek(0)
    # a 256-colour palette PNG: the same figure at under half the size
    Image.open(buf).convert("RGB").quantize(colors=256, method=Image.Quantize.FASTOCTREE).save(path, optimize=True)


def markdown(results, a, b, cmd) -> str:
    L = [f"Reproduce with `{cmd}` (about 1 min; runs, routes and rasters in `out/routes/`). "
         f"A = ({a[0]:.0f}, {a[1]:.0f}), B = ({b[0]:.0f}, {b[1]:.0f}) in EPSG:32616 "
         f"(straight line {np.hypot(b[0] - a[0], b[1] - a[1]) / 1e3:.1f} km).", "",
         "| vehicle | GO | A -> B time | A -> B length | A -> B mean speed | B -> A time | B -> A length "
         "| B -> A mean speed | cells reachable from A | longest time from A |",
         "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in results:
        ab, ba = r["ab"], r["ba"]
        L.append(f"| `{r['vehicle']}` | {100 * r['go_fraction']:.1f} % | {ab['travel_time_s'] / 60:.1f} min "
                 f"| {ab['length_m'] / 1e3:.2f} km | {ab['mean_speed_kph']:.1f} km/h "
                 f"| {ba['travel_time_s'] / 60:.1f} min | {ba['length_m'] / 1e3:.2f} km | {ba['mean_speed_kph']:.1f} km/h "
                 f"| {100 * r['reachable_fraction']:.1f} % | {r['max_time_s'] / 60:.1f} min |")
    return "\n".join(L) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--config", type=Path, default=ROOT / "configs/sample_soil.yaml", help="the theatre's run config")
    ap.add_argument("--out", type=Path, default=ROOT / "out/routes", help="output folder (default out/routes)")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs/routes-sample.png")
    ap.add_argument("--vehicles", nargs="+", default=["light_utility_4x4", "tracked_m113"])
    ap.add_argument("--a", type=point, default=A_DEFAULT, help="point A as X,Y in the theatre's CRS")
    ap.add_argument("--b", type=point, default=B_DEFAULT, help="point B as X,Y in the theatre's CRS")
    ap.add_argument("--step-min", type=float, default=5.0, help="isochrone interval [min] (default 5)")
    ap.add_argument("--numba-cache", type=Path, default=None, help="NUMBA_CACHE_DIR of the runs (default OUT/.numba-cache)")
    ap.add_argument("--skip-runs", action="store_true", help="reuse the runs, routes and rasters in --out")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    out = args.out.resolve()
    os.environ["NUMBA_CACHE_DIR"] = str((args.numba_cache or out / ".numba-cache").resolve())
    results = [run_vehicle(args.config.resolve(), out, v, args.a, args.b, args.quiet, args.skip_runs)
               for v in args.vehicles]
    md = markdown(results, args.a, args.b, "make routes")
    (out / "routes.md").write_text(md)
    (out / "routes.json").write_text(json.dumps(
        [{k: ({kk: vv for kk, vv in v.items() if kk != "xy"} if isinstance(v, dict) else v) for k, v in r.items()}
         for r in results], indent=2))
    figure(out, results, args.a, args.b, args.step_min, args.figure)
    if not args.quiet:
        print(md)
        print(f"figure: {args.figure} ({args.figure.stat().st_size / 1024:.0f} kB)")


if __name__ == "__main__":
    main()
