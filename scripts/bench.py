"""Benchmark: the pipeline against its floors, the kernel alone, start-up and peak memory.

    python scripts/bench.py [--size 8192] [--chunks 512] [--workdir out/bench] [--threads N]
                            [--only GROUP,GROUP] [--keep]

Generates a synthetic theatre of SIZE x SIZE cells (tiled 512, DEFLATE, like real inputs:
categorical soil patches, smooth fields) unless it is already there, then runs the groups of
figures (all, in this order, or those of ``--only``; ``make bench ONLY=startup,default``):

* ``plain``: the I/O floor (the same run with the physics replaced by copying inputs into the
  outputs: same readers, chunking, threads, writers and COG conversion), the full ``run`` writing
  the three outputs the plain floor writes (``by_heading: false``, intermediates and quicklook
  off): ``pipeline_s``, and the plain floor: what any rasterio user would write for the same
  theatre (read each of the six inputs block by block, write three tiled DEFLATE outputs of the
  same size; no dask, no COG conversion, one thread): ``ratio_plain``, ``ratio_self``, peak RSS;
* ``heading``: the same run with the 8-band speeds by heading: ``ratio_by_heading``;
* ``assimilate``: ``assimilate`` of 10^5 log samples onto the by-heading run, interleaved with it;
* ``terrain_factors``: the by-heading run with a land-cover and a roughness raster against it;
* ``default``: the default ``run`` (``default.yaml``: inputs, vehicle, database, output folder)
  from outside, a new process, against ``scripts/plain_floor.py --outputs default`` (the same
  four GeoTIFFs, dtypes and codecs), warm, best of two interleaved: ``ratio_default``; against
  the plain floor of ``ratio_plain``: ``ratio_default_vs_plain``; and the same run with
  ``--by-heading`` against ``plain_floor.py --outputs by_heading``: ``ratio_default_by_heading``;
* ``route_default``: ``route`` corner to corner from outside on the default run's folder (no
  speeds by heading: computed from the inputs) against the same route on the by-heading run's
  folder (read from its raster), best of two interleaved: ``route_computed_s``, ``route_file_s``,
  their ratio ``ratio_route_computed`` and each one's peak RSS;
* ``startup``: a default run of a 64 x 64 theatre from outside against the plain floor script
  writing three maps of it, warm, best of five interleaved: ``startup_s``, ``startup_ratio``;
  the same floor after loading one cached numba kernel, and with dask.array too:
  ``startup_numba_floor_ratio``, ``startup_design_floor_ratio``; ``help_s``;
* ``kernel``: the per-cell work alone on in-memory arrays (a window of the same theatre), one
  thread, best of three: the pipeline's per-chunk model call, and the table tools' path;
* ``samples``: the map pass of a wheeled and a tracked vehicle, the stochastic pass's marginal
  cost per sample (512^2 window);
* ``stochastic``: 100 samples (seed 0, the default uncertainty) of a 2048 x 2048 theatre,
  ``stochastic_2048_100_s``, beside the deterministic run of the same theatre;
* ``stochastic_large``: the same on the bench theatre itself (``stochastic_8192_100_s`` in
  ``make bench``), with each run's peak RSS and the ratio ``stochastic_8192_ratio``;
* ``validate``: ``validate`` of a 10^6-row measurement table: ``validate_s`` and
  ``validate_bytes_per_row``.

``--no-heading``, ``--no-stochastic-run``, ``--no-assimilate``, ``--no-validate`` and
``--no-factors`` drop groups from the full set. It prints a table and, as its last line, one JSON
object with every figure (and ``group_s``: each group's own wall time).

Times come from one process on one machine; compare ratios, not absolute seconds.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _profile(dtype, nodata, size, block):
    from affine import Affine
    return dict(driver="GTiff", width=size, height=size, count=1, dtype=dtype, crs="EPSG:32616",
                transform=Affine(10.0, 0, 500000.0, 0, -10.0, 4100000.0 + 10.0 * size), nodata=nodata,
                tiled=True, blockxsize=block, blockysize=block, compress="deflate", BIGTIFF="IF_SAFER")


def generate(folder: Path, size: int, seed: int = 0, block: int = 512):
    """Write the six inputs window by window (memory bounded by one window)."""
    import rasterio
    from rasterio.windows import Window

    folder.mkdir(parents=True, exist_ok=True)
    done = folder / ".complete"
    if done.exists() and done.read_text() == str(size):
        return
    rng = np.random.default_rng(seed)
    patch = 200                                            # soil patches of 200 cells (2 km)
    npatch = size // patch + 2
    classes = rng.choice([1, 2, 5, 6, 7, 8, 9, 10, 12, 13, 11, 14, 15, 20, 21], size=(npatch, npatch),
                         p=[.04, .05, .05, .08, .12, .1, .15, .15, .08, .1, .01, .01, .01, .02, .03])
    phase = rng.uniform(0, 2 * np.pi, 6)
    names = {"dem": ("float32", -9999.0), "uscs": ("uint8", 0), "moisture_pct": ("float32", -9999.0),
             "dry_density_g_cm3": ("float32", -9999.0), "temperature_c": ("float32", -9999.0),
             "layer_depth_m": ("float32", -9999.0)}
    dss = {k: rasterio.open(folder / f"{k}.tif", "w", **_profile(dt, nd, size, block)) for k, (dt, nd) in names.items()}
    try:
        for r0 in range(0, size, block):
            for c0 in range(0, size, block):
                h, w = min(block, size - r0), min(block, size - c0)
                yy, xx = np.mgrid[r0:r0 + h, c0:c0 + w].astype(np.float64)
                dem = (400 + 150 * np.sin(xx / 900 + phase[0]) * np.cos(yy / 700 + phase[1])
                       + 40 * np.sin(xx / 130 + phase[2]) + 30 * np.cos(yy / 110 + phase[3])
                       + 8 * np.sin((xx + yy) / 23 + phase[4]))
                cls = classes[(yy // patch).astype(int), (xx // patch).astype(int)].astype(np.uint8)
                wet = 0.5 + 0.5 * np.sin(xx / 500 + phase[5]) * np.cos(yy / 600)
                fine = np.isin(cls, [9, 10, 11, 12, 13, 14, 15])
                moist = np.where(fine, 15 + 25 * wet, 4 + 12 * wet)
                dens = np.where(fine, 1.25 + 0.15 * (1 - wet), 1.45 + 0.2 * (1 - wet))
                temp = 8.0 - 0.0065 * (dem - 300)
                depth = 0.2 + 2.0 * wet
                win = Window(c0, r0, w, h)
                for k, a in (("dem", dem), ("uscs", cls), ("moisture_pct", moist), ("dry_density_g_cm3", dens),
                             ("temperature_c", temp), ("layer_depth_m", depth)):
                    dss[k].write(a.astype(dss[k].dtypes[0]), 1, window=win)
    finally:
        for ds in dss.values():
            ds.close()
    done.write_text(str(size))


def generate_factors(folder: Path, size: int, seed: int = 1, block: int = 512):
    """The terrain-beyond-soil layers on the bench theatre's grid: ``land_cover.tif`` (ESA
    WorldCover codes in patches of 150 cells, uint8) and ``roughness_m.tif`` (RMS elevation
    5-45 mm, smooth), written window by window."""
    import rasterio
    from rasterio.windows import Window

    done = folder / ".factors_complete"
    if done.exists() and done.read_text() == str(size):
        return
    rng = np.random.default_rng(seed)
    patch = 150
    npatch = size // patch + 2
    lc = rng.choice([10, 20, 30, 40, 50, 60, 80, 90], size=(npatch, npatch),
                    p=[.35, .1, .25, .15, .03, .05, .03, .04]).astype(np.uint8)
    with rasterio.open(folder / "dem.tif") as ref:
        prof = dict(ref.profile)
    out = {"land_cover": dict(prof, dtype="uint8", nodata=0), "roughness_m": dict(prof, dtype="float32", nodata=-9999.0)}
    dss = {k: rasterio.open(folder / f"{k}.tif", "w", **v) for k, v in out.items()}
    try:
        for r0 in range(0, size, block):
            for c0 in range(0, size, block):
                h, w = min(block, size - r0), min(block, size - c0)
                yy, xx = np.mgrid[r0:r0 + h, c0:c0 + w].astype(np.float64)
                win = Window(c0, r0, w, h)
                dss["land_cover"].write(lc[(yy // patch).astype(int), (xx // patch).astype(int)], 1, window=win)
                rms = 0.025 + 0.02 * np.sin(xx / 300) * np.cos(yy / 400)
                dss["roughness_m"].write(rms.astype(np.float32), 1, window=win)
    finally:
        for ds in dss.values():
            ds.close()
    done.write_text(str(size))


def plain_floor(folder: Path, out: Path, block: int = 512) -> float:
    """Seconds of a plain rasterio pass over the theatre: read the six inputs block by block and
    write three tiled DEFLATE outputs (uint8, float32, uint8) of the same size; one thread."""
    import rasterio
    from rasterio.windows import Window

    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    names = ("dem", "uscs", "moisture_pct", "dry_density_g_cm3", "temperature_c", "layer_depth_m")
    srcs = [rasterio.open(folder / f"{n}.tif") for n in names]
    size = srcs[0].width
    outs = [rasterio.open(out / f"{n}.tif", "w", **_profile(dt, nd, size, block))
            for n, dt, nd in (("go", "uint8", 255), ("speed", "float32", -9999.0), ("limit", "uint8", 255))]
    try:
        for r0 in range(0, size, block):
            for c0 in range(0, size, block):
                win = Window(c0, r0, min(block, size - c0), min(block, size - r0))
                a = [s.read(1, window=win) for s in srcs]
                outs[0].write((a[2] > 20).astype(np.uint8), 1, window=win)
                outs[1].write(a[0].astype(np.float32), 1, window=win)
                outs[2].write(a[1], 1, window=win)
    finally:
        for ds in srcs + outs:
            ds.close()
    return time.perf_counter() - t0


def _wall(cmd, **kw) -> float:
    """Wall time [s] of ``cmd`` as a new process (its output captured; a failure raises)."""
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, **kw)
    return time.perf_counter() - t


def _floor_cmd(theatre: Path, out: Path, outputs: str) -> list:
    """The command of the plain floor script (``scripts/plain_floor.py``) on ``theatre``."""
    return [sys.executable, str(REPO / "scripts" / "plain_floor.py"), str(theatre), str(out), "--outputs", outputs]


def _run_cmd(cfg: Path, out: Path) -> list:
    """``ngnrmm-map run CFG --out OUT --overwrite --quiet`` as the console script runs it."""
    return [sys.executable, "-m", "ngnrmm_map.cli.main", "run", str(cfg), "--out", str(out), "--overwrite", "--quiet"]


def interleaved(cmds: dict, rounds: int) -> dict:
    """Best wall time [s] of each command of ``cmds`` (name: argv), run in turn ``rounds`` times
    after one untimed run each (warm: kernels cached, files in the page cache)."""
    for cmd in cmds.values():
        _wall(cmd)
    best = {k: np.inf for k in cmds}
    for _ in range(rounds):
        for k, cmd in cmds.items():
            best[k] = min(best[k], _wall(cmd))
    return best


def startup_times(workdir: Path, rounds: int = 5) -> dict:
    """Start-up from outside, each a new process, warm, best of ``rounds`` interleaved:
    ``startup_s`` a default run of a 64 x 64 theatre (``default.yaml``: the four GeoTIFFs, styles,
    quicklook, STAC Item), ``startup_floor_s`` the plain floor script writing three maps of it
    (``scripts/plain_floor.py``: numpy and rasterio), ``startup_ratio`` the two's ratio;
    ``startup_numba_floor_s`` the same floor after loading one cached numba kernel
    (``plain_floor.py --numba``: what any numba-based run pays before its first cell) and
    ``startup_numba_floor_ratio`` its ratio to the plain floor; ``startup_design_floor_s`` with
    dask.array too (``--numba --dask``: the libraries of a dask-chunked, numba-compiled run, before
    it reads a configuration) and ``startup_design_floor_ratio``; ``startup_three_outputs_s`` the
    bench's three-output run (``bench.yaml``: no quicklook, no speeds by heading) and ``help_s`` of
    ``ngnrmm-map --help``."""
    small = workdir / "theatre_64"
    generate(small, 64, block=64)
    cmds = {"startup_s": _run_cmd(write_config(small, 64, default=True), small / "run_default"),
            "startup_floor_s": _floor_cmd(small, small / "plain", "three"),
            "startup_numba_floor_s": _floor_cmd(small, small / "plain_numba", "three") + ["--numba"],
            "startup_design_floor_s": _floor_cmd(small, small / "plain_design", "three") + ["--numba", "--dask"],
            "startup_three_outputs_s": _run_cmd(write_config(small, 64), small / "run"),
            "help_s": [sys.executable, "-m", "ngnrmm_map.cli.main", "--help"]}
    out = {k: round(v, 3) for k, v in interleaved(cmds, rounds).items()}
    out["startup_ratio"] = round(out["startup_s"] / out["startup_floor_s"], 3)
    out["startup_numba_floor_ratio"] = round(out["startup_numba_floor_s"] / out["startup_floor_s"], 3)
    out["startup_design_floor_ratio"] = round(out["startup_design_floor_s"] / out["startup_floor_s"], 3)
    return out


def default_run_times(work: Path, chunks: int, rounds: int = 2) -> dict:
    """The default run (``default.yaml``: inputs, vehicle, database and an output folder; it writes
    GO/NOGO, speed made good, limiting factor and data quality, their styles, the quicklook and
    the STAC Item) from outside, against the plain floor script writing the same four GeoTIFFs
    (``scripts/plain_floor.py --outputs default``), warm, best of ``rounds`` interleaved:
    ``ratio_default``; against the in-process three-map plain floor of ``ratio_plain``
    (:func:`plain_floor`, timed in the same rounds): ``ratio_default_vs_plain``; the same run with
    ``--by-heading`` (also the 8-band speeds by heading) against ``plain_floor.py --outputs
    by_heading``: ``ratio_default_by_heading``."""
    cfg = write_config(work, chunks, default=True)
    cmds = {"default_s": _run_cmd(cfg, work / "run_default"),
            "default_floor_s": _floor_cmd(work, work / "plain_default", "default"),
            "default_by_heading_s": _run_cmd(cfg, work / "run_default_heading") + ["--by-heading"],
            "default_by_heading_floor_s": _floor_cmd(work, work / "plain_by_heading", "by_heading")}
    for cmd in cmds.values():
        _wall(cmd)
    best = {k: np.inf for k in (*cmds, "plain_floor_s")}
    for _ in range(rounds):
        for k, cmd in cmds.items():
            best[k] = min(best[k], _wall(cmd))
        best["plain_floor_s"] = min(best["plain_floor_s"], plain_floor(work, work / "plain"))
    out = {k: round(v, 2) for k, v in best.items()}
    out["ratio_default"] = round(best["default_s"] / best["default_floor_s"], 3)
    out["ratio_default_vs_plain"] = round(best["default_s"] / best["plain_floor_s"], 3)
    out["ratio_default_by_heading"] = round(best["default_by_heading_s"] / best["default_by_heading_floor_s"], 3)
    man = json.loads((work / "run_default" / "manifest.json").read_text())
    out["default_timings_s"] = man["timings_s"]
    return out


def route_times(work: Path, chunks: int, rounds: int = 2) -> dict:
    """``route`` from the upper-left to the lower-right cell's centre, from outside: on the default
    run's folder (``run_default``: no speeds by heading, so route computes them from the run's
    inputs) and on the by-heading default run's folder (``run_default_heading``, read from
    ``speed_by_heading_kph.tif``), best of ``rounds`` interleaved, with each route's peak RSS
    (the child's resident set, sampled every 20 ms)."""
    import psutil
    import rasterio

    cfg = write_config(work, chunks, default=True)
    folders = {"route_computed_s": work / "run_default", "route_file_s": work / "run_default_heading"}
    for key, folder in folders.items():
        if not (folder / "manifest.json").exists():
            _wall(_run_cmd(cfg, folder) + (["--by-heading"] if key == "route_file_s" else []))
    with rasterio.open(work / "run_default" / "go_nogo.tif") as ds:
        t, w, h = ds.transform, ds.width, ds.height
    a = t @ (0.5, 0.5)
    z = t @ (w - 0.5, h - 0.5)
    cmds = {k: [sys.executable, "-m", "ngnrmm_map.cli.main", "route", str(f), "--from", f"{a[0]},{a[1]}", "--to",
                f"{z[0]},{z[1]}", "--out", str(work / f"{k}.gpkg"), "--overwrite"] for k, f in folders.items()}
    best = {k: np.inf for k in cmds}
    rss = {k: 0 for k in cmds}
    for _ in range(rounds):
        for k, cmd in cmds.items():
            t0 = time.perf_counter()
            proc = psutil.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            while proc.poll() is None:
                try:
                    rss[k] = max(rss[k], proc.memory_info().rss)
                except psutil.Error:
                    pass
                time.sleep(0.02)
            best[k] = min(best[k], time.perf_counter() - t0)
            if proc.returncode:
                raise SystemExit(f"bench: {' '.join(cmd)} exited with {proc.returncode}")
    out = {k: round(v, 2) for k, v in best.items()}
    out["ratio_route_computed"] = round(best["route_computed_s"] / best["route_file_s"], 3)
    out.update({k[:-2] + "_peak_rss_mb": round(v / 2**20, 1) for k, v in rss.items()})
    return out


def write_config(folder: Path, chunks: int, by_heading: bool = False, factors: bool = False,
                 default: bool = False) -> Path:
    """The bench's run configuration: intermediates and quicklook off; with ``by_heading`` False
    (``bench.yaml``) the run writes the three outputs the plain floor writes, with it True
    (``bench_heading.yaml``) also the 8-band ``speed_by_heading_kph.tif``; ``factors`` adds the
    land-cover and roughness layers (``bench_factors.yaml``, by heading). ``default``
    (``default.yaml``) names only the inputs, vehicle, database and output folder: a default run."""
    import yaml
    cfg = {"name": "bench", "grid": {"like": "dem"},
           "inputs": {"dem": "dem.tif", "uscs": "uscs.tif", "moisture": "moisture_pct.tif",
                      "density": "dry_density_g_cm3.tif", "temperature": "temperature_c.tif",
                      "layer_depth": "layer_depth_m.tif"},
           "vehicle": str(REPO / "configs/vehicles/light_utility_4x4.yaml"),
           "database": str(REPO / "configs/st_database.csv"),
           "outputs": {"dir": "out", "intermediates": False, "quicklook": False, "by_heading": by_heading},
           "chunks": chunks}
    if default:
        cfg["outputs"] = {"dir": "out"}
        del cfg["chunks"]
        p = folder / "default.yaml"
        p.write_text(yaml.safe_dump(cfg))
        return p
    if factors:
        cfg["inputs"].update(land_cover={"path": "land_cover.tif", "table": "worldcover"},
                             roughness={"path": "roughness_m.tif"})
    p = folder / ("bench_factors.yaml" if factors else "bench_heading.yaml" if by_heading else "bench.yaml")
    p.write_text(yaml.safe_dump(cfg))
    return p


class RssSampler:
    """Peak resident memory of this process while a block runs (sampled every 50 ms)."""

    def __init__(self):
        import psutil
        self.proc = psutil.Process()
        self.peak = 0

    def __enter__(self):
        self.peak = self.proc.memory_info().rss
        self.stop = threading.Event()
        self.t = threading.Thread(target=self._run, daemon=True)
        self.t.start()
        return self

    def _run(self):
        while not self.stop.wait(0.05):
            self.peak = max(self.peak, self.proc.memory_info().rss)

    def __exit__(self, *exc):
        self.stop.set()
        self.t.join()
        self.peak = max(self.peak, self.proc.memory_info().rss)


def kernel_rate(folder: Path, side=1024):
    """Cells per second per core of the per-cell work on in-memory arrays, one thread, best of three.

    The arrays are a ``side`` x ``side`` window of the generated theatre (spatially coherent, as
    real inputs are, read in the pipeline's dtypes); slope by numpy gradient. Returns a dict:
    ``map`` the pipeline's per-chunk model call (range checks, soil lookup and wheel model in one
    pass, float32 output stack: ``pipeline._model_block``) on the rows a three-output run
    computes (``chunk.stack_fields``); ``all_fields`` the same call for every row of the stack;
    ``table`` the table tools' path (``soil_from_database`` + ``evaluate_cells``) and its two
    parts ``soil`` and ``wheel``.
    """

    from ngnrmm_map.chunk import stack_fields
    from ngnrmm_map.config import ModelOptions, load_vehicle
    from ngnrmm_map.io.outputs import output_specs
    from ngnrmm_map.models.gear import Gear
    from ngnrmm_map.models.simple_terramechanics import evaluate_cells
    from ngnrmm_map.models.soil import soil_from_database
    from ngnrmm_map.pipeline import _model_block, chunk_context
    from ngnrmm_map.soil.database import SoilDatabase

    db = SoilDatabase.from_csv(REPO / "configs/st_database.csv")
    g = Gear.from_vehicle(load_vehicle(REPO / "configs/vehicles/light_utility_4x4.yaml"))
    cls, w, rho, temp, depth, grade = _window(folder, side)
    n = cls.size
    paths = {k: k for k in ("moisture", "density", "temperature", "layer_depth")}
    ctx = chunk_context(db=db, gear=g, options=ModelOptions(), paths=paths)

    def table_path():
        s = soil_from_database(db, cls, w, rho, temp, depth, g.width, g.lug_fraction)
        t = time.perf_counter()
        evaluate_cells(s, g, grade)
        return time.perf_counter() - t

    _model_block(cls[:8], w[:8], rho[:8], temp[:8], depth[:8], grade[:8], ctx=ctx)   # compile / warm up
    table_path()
    run_ctx = chunk_context(db=db, gear=g, options=ModelOptions(), paths=paths,
                            fields=stack_fields(output_specs(False, "simple_terramechanics", False)))
    best = {"map": np.inf, "all_fields": np.inf, "table": np.inf, "wheel": np.inf}
    for _ in range(3):                                                     # best of three: noisy machines
        t0 = time.perf_counter()
        _model_block(cls, w, rho, temp, depth, grade, ctx=run_ctx)
        t1 = time.perf_counter()
        _model_block(cls, w, rho, temp, depth, grade, ctx=ctx)
        t2 = time.perf_counter()
        wheel = table_path()
        t3 = time.perf_counter()
        for k, v in (("map", t1 - t0), ("all_fields", t2 - t1), ("table", t3 - t2), ("wheel", wheel)):
            best[k] = min(best[k], v)
    rate = {k: n / v / 1e6 for k, v in best.items()}
    rate["soil"] = n / (best["table"] - best["wheel"]) / 1e6
    return rate


def gear_and_sample_rates(folder: Path, side=512, samples=20) -> dict:
    """The map pass's rate for a tracked and a wheeled vehicle, and the stochastic pass's marginal
    rate per sample, on the same in-memory window (one thread, best of three).

    ``track_kernel_mcells_per_s_per_core`` (M113, uniform pressure and road wheels) against
    ``wheel_kernel_mcells_per_s_per_core`` (the HMMWV-class 4x4) measured in the same minutes;
    ``stochastic_mcell_samples_per_s_per_core`` = cells x samples / (stochastic - deterministic
    time), and ``stochastic_marginal_per_sample`` = that marginal time per sample over the
    deterministic pass's time, with a key per cell (the dearest: every
    draw its own) and, ``..._class_keys``, with the run's default keys (the class on a raster
    soil map); its parts: ``..._no_draws`` (nothing drawn: the sample machinery) and
    ``..._state_only`` (moisture and density drawn, no database spread).
    """

    from ngnrmm_map.config import ModelOptions, load_vehicle
    from ngnrmm_map.models.gear import Gear
    from ngnrmm_map.models.simple_terramechanics import MapChunk, Sampling, map_cells
    from ngnrmm_map.models.stochastic import Uncertainty, correlation_keys
    from ngnrmm_map.soil.database import SoilDatabase

    db = SoilDatabase.from_csv(REPO / "configs/st_database.csv")
    cls, w, rho, temp, depth, grade = _window(folder, side)
    opts = ModelOptions()
    m113 = load_vehicle(REPO / "configs/vehicles/tracked_m113.yaml")
    gears = {"wheel": Gear.from_vehicle(load_vehicle(REPO / "configs/vehicles/hmmwv_m1097.yaml")),
             "track_uniform_pressure": Gear.from_vehicle(m113, "uniform_pressure"),
             "track_road_wheels": Gear.from_vehicle(m113, "road_wheels")}

    def best(f):
        f()
        return min(_timed(f) for _ in range(3))

    res = {}
    chunk = MapChunk(cls, w, rho, temp, depth, grade)
    for name, g in gears.items():
        t = best(lambda g=g: map_cells(db, chunk, g, opts))
        res[f"{name}_kernel_mcells_per_s_per_core"] = round(cls.size / t / 1e6, 3)
    g = gears["wheel"]
    unc = Uncertainty(samples=samples, correlation="cell")
    r, c = np.indices(cls.shape)
    keys = correlation_keys(unc, cls, r, c, side, 10.0)
    # the rows a three-output run computes (with the stochastic ones for the stochastic pass); the
    # two interleaved, five each, the minimum of each: the machine's speed drifts by minutes
    from ngnrmm_map.chunk import stack_fields
    from ngnrmm_map.io.outputs import output_specs

    det_fields = stack_fields(output_specs(False, "simple_terramechanics", False))
    sto_fields = stack_fields(output_specs(False, "simple_terramechanics", False, stochastic=True), stochastic=True)
    det_f = lambda: map_cells(db, chunk, g, opts, fields=det_fields)  # noqa: E731
    sto_f = lambda: map_cells(db, chunk, g, opts, sampling=Sampling(unc, keys, 4.0, 0.05),  # noqa: E731
                              fields=sto_fields)
    # the run's default correlation: the soil polygon, on a raster soil map its class
    unc_c = Uncertainty(samples=samples)
    keys_c = correlation_keys(unc_c, cls, r, c, side, 10.0)
    sto_c = lambda: map_cells(db, chunk, g, opts, sampling=Sampling(unc_c, keys_c, 4.0, 0.05),  # noqa: E731
                              fields=sto_fields)
    # the parts: nothing drawn (the sample machinery), the soil state only (no database spread)
    unc_0 = Uncertainty(samples=samples, correlation="cell", database=False)
    none_f = lambda: map_cells(db, chunk, g, opts, sampling=Sampling(unc_0, keys, 0.0, 0.0),  # noqa: E731
                               fields=sto_fields)
    state_f = lambda: map_cells(db, chunk, g, opts, sampling=Sampling(unc_0, keys, 4.0, 0.05),  # noqa: E731
                                fields=sto_fields)
    fs = {"det": det_f, "cell": sto_f, "class": sto_c, "none": none_f, "state": state_f}
    for f in fs.values():
        f()
    t = {k: np.inf for k in fs}
    for _ in range(5):
        for k, f in fs.items():
            t[k] = min(t[k], _timed(f))
    det = t["det"]
    res["stochastic_mcell_samples_per_s_per_core"] = round(cls.size * samples / (t["cell"] - det) / 1e6, 3)
    for name, k in (("", "cell"), ("_class_keys", "class"), ("_no_draws", "none"), ("_state_only", "state")):
        res[f"stochastic_marginal_per_sample{name}"] = round((t[k] - det) / samples / det, 3)
    # 100 samples of a 2048^2 theatre on the machine's cores, from the marginal rate
    res["stochastic_2048_100_estimate_s"] = round(2048 ** 2 * 100 / (res["stochastic_mcell_samples_per_s_per_core"]
                                                                   * 1e6 * (os.cpu_count() or 1)), 1)
    return res


def stochastic_run(workdir: Path, chunks: int, threads: int, side: int = 2048, samples: int = 100) -> dict:
    """Wall time of a stochastic run (``samples`` samples, seed 0, the default uncertainty) and of
    the deterministic run of the same ``side`` x ``side`` bench theatre, three outputs each."""
    from ngnrmm_map.config import load_run

    work = workdir / f"theatre_{side}"
    generate(work, side)
    return stochastic_pair(work, load_run(write_config(work, chunks)), threads, side, samples)


def stochastic_pair(work: Path, run, threads: int, side: int, samples: int = 100) -> dict:
    """The deterministic run of ``run`` (the bench theatre in ``work``) and its ``samples``-sample
    stochastic run, in this process, each with its peak RSS: ``deterministic_<side>_s``,
    ``stochastic_<side>_<samples>_s``, their ratio ``stochastic_<side>_ratio`` and
    ``..._peak_rss_mb``."""
    import dask

    from ngnrmm_map.pipeline import run_pipeline

    out = {}
    with dask.config.set(scheduler="threads", num_workers=threads):
        for key, n in ((f"deterministic_{side}", None), (f"stochastic_{side}_{samples}", samples)):
            with RssSampler() as m:
                t = time.perf_counter()
                run_pipeline(run, out_dir=work / ("sto" if n else "det"), overwrite=True, progress=False, samples=n,
                             seed=0)
                out[f"{key}_s"] = round(time.perf_counter() - t, 2)
            out[f"{key}_peak_rss_mb"] = round(m.peak / 2**20, 1)
    out[f"stochastic_{side}_ratio"] = round(out[f"stochastic_{side}_{samples}_s"] / out[f"deterministic_{side}_s"], 2)
    return out


def bench_logs(work: Path, n_samples: int = 100_000, drives: int = 20, seed: int = 0) -> Path:
    """The assimilation's logs (``work/bench_logs.csv``): ``drives`` straight drives across the
    theatre, a sample every 10 m, whose rut depth and motion resistance are ``predict`` at the
    theatre's state plus a wet patch (+5 %-points within an eighth of the side of the centre), with
    the noise of the tests (rut depth 5 % + 5 mm, mu_soil 0.01)."""
    import pandas as pd
    import rasterio

    from ngnrmm_map.codes import DEFAULT_USCS_CODES
    from ngnrmm_map.soil.database import SoilDatabase
    from ngnrmm_map.table import predict_frame

    rng = np.random.default_rng(seed)
    with rasterio.open(work / "dem.tif") as ds:
        b, t = ds.bounds, ds.transform
    per = n_samples // drives
    xs, ys, ids = [], [], []
    for d in range(drives):
        x0, y0 = rng.uniform(b.left, b.right), rng.uniform(b.bottom, b.top)
        ang = rng.uniform(0, 2 * np.pi)
        s = np.arange(per) * 10.0
        xs.append(np.clip(x0 + s * np.cos(ang), b.left + 1, b.right - 1))
        ys.append(np.clip(y0 + s * np.sin(ang), b.bottom + 1, b.top - 1))
        ids += [f"d{d}"] * per
    x, y = np.concatenate(xs), np.concatenate(ys)
    c = np.floor((x - t.c) / t.a).astype(int)
    r = np.floor((y - t.f) / t.e).astype(int)
    state = {}
    for name, f in (("uscs", "uscs.tif"), ("moisture_pct", "moisture_pct.tif"), ("dry_density_g_cm3",
                     "dry_density_g_cm3.tif"), ("temperature_C", "temperature_c.tif"), ("layer_depth_m", "layer_depth_m.tif")):
        with rasterio.open(work / f) as ds:
            state[name] = ds.read(1)[r, c]
    side = b.right - b.left
    wet = np.hypot(x - (b.left + b.right) / 2, y - (b.bottom + b.top) / 2) < side / 8
    df = pd.DataFrame({**state, "vehicle": "light_utility_4x4", "slope_pct": 0.0})
    df["uscs"] = [DEFAULT_USCS_CODES.get(int(k), "water") for k in df["uscs"]]
    df["moisture_pct"] = df["moisture_pct"] + 5.0 * wet
    soil = ~df["uscs"].isin(["water", "rock_paved", "urban"]).to_numpy()
    p = predict_frame(df[soil].reset_index(drop=True), db=SoilDatabase.from_csv(REPO / "configs/st_database.csv"))
    z, mu = p["sinkage_m"].to_numpy(), p["motion_resistance_coef"].to_numpy()
    n = len(z)
    logs = work / "bench_logs.csv"
    pd.DataFrame({"drive_id": np.array(ids)[soil], "time_s": np.concatenate([np.arange(per) * 2.0] * drives)[soil],
                  "x": x[soil], "y": y[soil], "ground_speed_mps": 5.0, "mr_coef": mu + rng.normal(0, 0.01, n),
                  "rut_depth_m": z + rng.normal(0, 1, n) * (0.05 * z + 0.005)}).to_csv(logs, index=False)
    return logs


def assimilation_run(work: Path, prior: Path, logs: Path) -> dict:
    """``assimilate`` of the ``logs`` onto the finished default run ``prior``: wall time, and its
    peak RSS above the process's before, per cell."""
    import psutil

    from ngnrmm_map.assimilate import assimilate

    base = psutil.Process().memory_info().rss
    with RssSampler() as m:
        t0 = time.perf_counter()
        man = assimilate(prior, [logs], work / "assimilated", overwrite=True, progress=False)
        wall = time.perf_counter() - t0
    cells = man["grid"]["width"] * man["grid"]["height"]
    return {"assimilate_s": round(wall, 2), "assimilate_log_samples": man["assimilation"]["counts"]["samples_read"],
            "assimilate_samples_used": man["assimilation"]["counts"]["samples_used"],
            "assimilate_peak_rss_mb": round(m.peak / 2**20, 1),
            "assimilate_rss_above_start_bytes_per_cell": round((m.peak - base) / cells, 2),
            "assimilate_timings_s": man["assimilation"].get("timings_s"),
            "assimilate_new_run_s": man["timings_s"]["total_s"]}


def factor_rounds(work: Path, chunks: int, run_heading, rounds: int = 3) -> dict:
    """The default (by-heading) run with a land-cover and a roughness raster against the same run
    without them, interleaved ``rounds`` times; the ratio of the medians."""
    from ngnrmm_map.config import load_run
    from ngnrmm_map.pipeline import run_pipeline

    generate_factors(work, int(round(np.sqrt(run_heading_cells(run_heading)))))
    run_f = load_run(write_config(work, chunks, by_heading=True, factors=True))
    with_f, without = [], []
    for _ in range(rounds):
        for r, times, out in ((run_heading, without, "run_heading"), (run_f, with_f, "run_factors")):
            t = time.perf_counter()
            run_pipeline(r, out_dir=work / out, overwrite=True, progress=False)
            times.append(round(time.perf_counter() - t, 2))
    return {"factors_rounds_s": with_f, "no_factors_rounds_s": without,
            "ratio_terrain_factors": round(float(np.median(with_f)) / float(np.median(without)), 3)}


def run_heading_cells(run) -> int:
    import rasterio

    with rasterio.open(run.input_path("dem")) as ds:
        return ds.width * ds.height


def validate_rows(n: int = 1_000_000) -> dict:
    """``validate`` of a synthetic measurement table of ``n`` rows (the hit-rate table's ``passes``
    class, tests/synth_measurements.py): wall time and peak memory above the start, per row, the
    table itself included."""
    sys.path.insert(0, str(REPO / "tests"))
    from synth_measurements import make_class

    from ngnrmm_map.resources import packaged_database
    from ngnrmm_map.soil.database import SoilDatabase
    from ngnrmm_map.validate.core import validate_frame

    db = SoilDatabase.from_csv(packaged_database())
    with RssSampler() as m:
        base = m.peak                       # the resident memory at the start
        df = make_class("passes", 0, db, n=n)
        t = time.perf_counter()
        result, _ = validate_frame(df, db=db)
        wall = time.perf_counter() - t
    return {"validate_rows": n, "validate_s": round(wall, 1),
            "validate_bytes_per_row": round((m.peak - base) / n, 1),
            "validate_rows_decided_on": result.get("sample", {}).get("rows_used", n)}


def _window(folder: Path, side: int):
    """The ``side`` x ``side`` top-left window of the generated theatre's inputs, in the pipeline's
    dtypes, and its grade by numpy gradient (float32)."""
    import rasterio

    win = ((0, side), (0, side))

    def rd(name):
        with rasterio.open(folder / name) as ds:
            return ds.read(1, window=win)

    grade = np.hypot(*np.gradient(rd("dem.tif").astype(np.float64), 10.0)).astype(np.float32)
    return (rd("uscs.tif"), rd("moisture_pct.tif"), rd("dry_density_g_cm3.tif"), rd("temperature_c.tif"),
            rd("layer_depth_m.tif"), grade)


def _timed(f) -> float:
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


class Bench:
    """What the groups share on one theatre: the arguments, the theatre, the in-process runs'
    configurations, and the results so far (a group that needs another's figure, e.g. the plain
    floor, measures it when no group before it has)."""

    def __init__(self, a):
        self.a = a
        self.workdir = Path(a.workdir)
        self.res: dict = {}
        self.keep: dict = {}

    @functools.cached_property
    def _theatre(self) -> tuple:
        """(folder, default run, by-heading run) of the SIZE x SIZE theatre, generated when a group
        first needs it (``startup`` does not: its theatre is 64 x 64)."""
        from ngnrmm_map.config import load_run

        work = self.workdir / f"theatre_{self.a.size}"
        t = time.perf_counter()
        generate(work, self.a.size)
        self.res.update(cells=self.a.size * self.a.size, size=self.a.size, chunks=self.a.chunks,
                        threads=self.a.threads, generate_s=round(time.perf_counter() - t, 2))
        return (work, load_run(write_config(work, self.a.chunks)),
                load_run(write_config(work, self.a.chunks, by_heading=True)))

    @property
    def work(self) -> Path:
        """The SIZE x SIZE theatre's folder."""
        return self._theatre[0]

    @property
    def run(self):
        """The default run's configuration on :attr:`work`."""
        return self._theatre[1]

    @property
    def run_heading(self):
        """The by-heading run's configuration on :attr:`work`."""
        return self._theatre[2]

    def threads(self):
        import dask
        return dask.config.set(scheduler="threads", num_workers=self.a.threads)

    def plain_floor_s(self) -> float:
        if "plain_floor_s" not in self.res:
            self.res["plain_floor_s"] = round(plain_floor(self.work, self.work / "plain"), 2)
        return self.res["plain_floor_s"]

    def heading_run(self) -> float:
        """The by-heading run in this process [s] (once; later groups reuse its folder)."""
        from ngnrmm_map.pipeline import run_pipeline

        if "by_heading_s" not in self.res:
            with self.threads():
                t = time.perf_counter()
                man_h = run_pipeline(self.run_heading, out_dir=self.work / "run_heading", overwrite=True, progress=False)
                self.res["by_heading_s"] = round(time.perf_counter() - t, 2)
            self.res["by_heading_timings_s"] = man_h["timings_s"]
        return self.res["by_heading_s"]


def group_plain(b: Bench) -> None:
    """The three-output run against its own I/O floor and the plain floor, peak RSS."""
    from ngnrmm_map.pipeline import RunSettings, run_pipeline, run_with

    res, work = b.res, b.work
    with b.threads():
        with RssSampler() as m_io:
            t = time.perf_counter()
            run_with(b.run, RunSettings(out_dir=work / "io", overwrite=True, progress=False, io_only=True))
            res["io_floor_s"] = round(time.perf_counter() - t, 2)
        with RssSampler() as m_run:
            t = time.perf_counter()
            man = run_pipeline(b.run, out_dir=work / "run", overwrite=True, progress=False)
            res["pipeline_s"] = round(time.perf_counter() - t, 2)
    res["compile_s"] = man["timings_s"]["compile_s"]
    res["timings_s"] = man["timings_s"]
    res["ratio_self"] = round(res["pipeline_s"] / res["io_floor_s"], 3)
    res["ratio_plain"] = round(res["pipeline_s"] / b.plain_floor_s(), 3)
    res["peak_rss_mb"] = round(m_run.peak / 2**20, 1)
    res["io_floor_peak_rss_mb"] = round(m_io.peak / 2**20, 1)
    res["pipeline_mcells_per_s"] = round(res["cells"] / res["pipeline_s"] / 1e6, 3)
    res["go_fraction"] = man["summary"]["go_fraction"]


def group_heading(b: Bench) -> None:
    """The three-output run with the 8-band speeds by heading, in this process, against the plain floor."""
    b.heading_run()
    b.res["ratio_by_heading"] = round(b.res["by_heading_s"] / b.plain_floor_s(), 3)


def group_default(b: Bench) -> None:
    """The default run from outside against the plain floor script writing the same GeoTIFFs."""
    b.res.update(default_run_times(b.work, b.a.chunks))


def group_route_default(b: Bench) -> None:
    """A route on the default run's folder (speeds by heading computed) against one on the by-heading run's."""
    b.res.update(route_times(b.work, b.a.chunks))


def group_startup(b: Bench) -> None:
    """A 64 x 64 default run from outside against a plain numpy + rasterio script; ``--help``."""
    b.res.update(startup_times(b.workdir))


def group_kernel(b: Bench) -> None:
    """The per-cell work alone on in-memory arrays (the map call, every row, the table tools' path)."""
    rate = kernel_rate(b.work)
    b.res["kernel_mcells_per_s_per_core"] = round(rate["map"], 3)
    b.res["kernel_all_fields_mcells_per_s_per_core"] = round(rate["all_fields"], 3)
    b.res["table_path_mcells_per_s"] = round(rate["table"], 3)
    b.res["wheel_kernel_only_mcells_per_s"] = round(rate["wheel"], 3)
    b.res["soil_lookup_only_mcells_per_s"] = round(rate["soil"], 3)


def group_samples(b: Bench) -> None:
    """The map pass of a wheeled and a tracked vehicle, the stochastic pass's marginal cost per sample."""
    b.res.update(gear_and_sample_rates(b.work))


def group_stochastic(b: Bench) -> None:
    """A 100-sample stochastic run of a 2048^2 theatre beside its deterministic run."""
    b.res.update(stochastic_run(b.workdir, b.a.chunks, b.a.threads))


def group_stochastic_large(b: Bench) -> None:
    """A 100-sample stochastic run of the bench theatre itself (SIZE^2) beside its deterministic run."""
    b.res.update(stochastic_pair(b.work, b.run, b.a.threads, b.a.size))
    for d in ("det", "sto"):
        shutil.rmtree(b.work / d, ignore_errors=True)


def group_assimilate(b: Bench) -> None:
    """``assimilate`` of 10^5 log samples onto the by-heading run, interleaved with that run, three times."""
    from ngnrmm_map.pipeline import run_pipeline

    res, work = b.res, b.work
    rounds, defaults = [], [b.heading_run()]
    logs = bench_logs(work)
    with b.threads():
        for _ in range(3):
            rounds.append(assimilation_run(work, work / "run_heading", logs))
            t = time.perf_counter()
            run_pipeline(b.run_heading, out_dir=work / "run_heading", overwrite=True, progress=False)
            defaults.append(round(time.perf_counter() - t, 2))
    res.update(rounds[-1])
    res["assimilate_s"] = float(np.median([r["assimilate_s"] for r in rounds]))
    res["assimilate_rounds_s"] = [r["assimilate_s"] for r in rounds]
    res["default_rounds_s"] = defaults
    res["ratio_assimilate"] = round(res["assimilate_s"] / float(np.median(defaults)), 3)


def group_terrain_factors(b: Bench) -> None:
    """The by-heading run with land cover and roughness against the same run without, three times."""
    with b.threads():
        b.res.update(factor_rounds(b.work, b.a.chunks, b.run_heading))


def group_validate(b: Bench) -> None:
    """``validate`` of a 10^6-row measurement table."""
    b.res.update(validate_rows())


#: the groups of figures, in the order ``make bench`` runs them: ``--only a,b`` runs those alone
GROUPS = {"plain": group_plain, "heading": group_heading, "assimilate": group_assimilate,
          "terrain_factors": group_terrain_factors, "default": group_default, "route_default": group_route_default,
          "startup": group_startup,
          "kernel": group_kernel, "samples": group_samples, "stochastic": group_stochastic,
          "stochastic_large": group_stochastic_large, "validate": group_validate}


def selected_groups(a) -> list:
    """The groups ``a`` (the parsed arguments) asks for, in :data:`GROUPS` order."""
    if a.only:
        names = [n.strip() for n in a.only.split(",") if n.strip()]
        unknown = [n for n in names if n not in GROUPS]
        if unknown:
            raise SystemExit(f"bench: unknown group(s) {', '.join(unknown)}; the groups: {', '.join(GROUPS)}")
        return [n for n in GROUPS if n in names]
    skip = set()
    if a.no_heading:
        skip |= {"heading", "assimilate", "terrain_factors", "default", "route_default"}
    if a.no_stochastic_run:
        skip.add("stochastic_large")
    for flag, group in (("no_stochastic_run", "stochastic"), ("no_assimilate", "assimilate"),
                        ("no_validate", "validate"), ("no_factors", "terrain_factors")):
        if getattr(a, flag):
            skip.add(group)
    return [n for n in GROUPS if n not in skip]


def main(argv=None):
    ap = argparse.ArgumentParser(description="ngnrmm-map benchmark",
                                 epilog="groups: " + "; ".join(f"{k}: {f.__doc__.splitlines()[0]}"
                                                               for k, f in GROUPS.items()))
    ap.add_argument("--size", type=int, default=8192)
    ap.add_argument("--chunks", type=int, default=512)
    ap.add_argument("--workdir", default=str(REPO / "out" / "bench"))
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--keep", action="store_true", help="keep the generated theatre for the next run")
    ap.add_argument("--only", default="", help="comma list of groups to run alone (default: all): "
                    + ", ".join(GROUPS))
    ap.add_argument("--no-heading", action="store_true",
                    help="skip the by-heading runs: groups heading, default, route_default, assimilate, "
                    "terrain_factors")
    ap.add_argument("--no-stochastic-run", action="store_true",
                    help="skip the measured 100-sample runs of a 2048^2 theatre and of the bench theatre (groups "
                    "stochastic, stochastic_large)")
    ap.add_argument("--no-assimilate", action="store_true",
                    help="skip assimilate of 10^5 log samples onto the default (by-heading) run")
    ap.add_argument("--no-validate", action="store_true", help="skip validate of a 10^6-row measurement table")
    ap.add_argument("--no-factors", action="store_true",
                    help="skip the default run with land cover and roughness against the same run without")
    a = ap.parse_args(argv)
    groups = selected_groups(a)

    b = Bench(a)
    res = b.res
    res["groups"] = groups
    for name in groups:
        t = time.perf_counter()
        GROUPS[name](b)
        res.setdefault("group_s", {})[name] = round(time.perf_counter() - t, 1)
    print(f"{'measure':34s} value")
    for k, v in res.items():
        print(f"{k:34s} {v}")
    if not a.keep and "_theatre" in vars(b):         # only a theatre some group generated
        for d in ("io", "run", "run_heading", "run_factors", "run_default", "plain", "plain_default", "assimilated"):
            shutil.rmtree(b.work / d, ignore_errors=True)
    print(json.dumps(res))


if __name__ == "__main__":
    main()
