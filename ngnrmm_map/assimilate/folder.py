"""``assimilate`` end to end: a finished run and vehicle logs in, a new complete run folder out.

The prior run is never changed. The new folder is one run like any other (its maps re-computed
by :func:`ngnrmm_map.pipeline.run_with` from the corrected moisture), plus the assimilation's own
files, all listed in its manifest and tagged with its ``run_id``:

- ``correction_moisture_pct_mean.tif``, ``correction_moisture_pct_sd.tif``: the kriged moisture
  offset [%-points] and its posterior standard deviation (nodata off soil classes),
- ``moisture_pct_corrected.tif``: the run's moisture on its grid plus the offset (the input of
  the new maps), and with ``--samples`` ``moisture_sd_pct_posterior.tif``, the state's standard
  deviation left by the data, and ``moisture_draws_pct.nc``, each sample's moisture deviation of
  the kriged classes (a conditional simulation: :mod:`ngnrmm_map.moisture_draws`),
- ``config.yaml``: with it, ``ngnrmm-map run config.yaml --out DIR`` reproduces the new maps,
- ``drives.gpkg`` (layer ``segments``), ``assimilation.json``, ``assimilation.png`` and the QGIS
  styles of the correction rasters.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .. import codes
from ..errors import ConfigError, InputError, OutputError
from ..identify.vehicle_sensor import RunningGear
from ..io.folder import check_schema, new_run_id, read_manifest, run_folder_holding
from ..io.outputs import tags as output_tags
from ..io.writers import FLOAT_NODATA, OutputSpec, WindowWriter, blocksize, cast_for, convert, open_stage
from ..moisture_draws import ALL_SOIL
from .analysis import SIGNIFICANT_Z, SOIL_CODES, Analysis, analyse, locate
from .logs import read_logs, to_grid_crs
from .spatial import Lattice

log = logging.getLogger(__name__)

MEAN = OutputSpec("correction_moisture_pct_mean.tif", "correction_mean", "float32", FLOAT_NODATA,
                  "moisture correction: kriged offset added to the map's moisture (posterior mean)", "%",
                  "AVERAGE")
SD = OutputSpec("correction_moisture_pct_sd.tif", "correction_sd", "float32", FLOAT_NODATA,
                "moisture correction: posterior standard deviation of the offset", "%", "AVERAGE")
CORRECTED = OutputSpec("moisture_pct_corrected.tif", "moisture_corrected", "float32", FLOAT_NODATA,
                       "gravimetric moisture, corrected by the vehicles' logs (input of this run)", "%", "AVERAGE",
                       overviews=False)
POSTERIOR_SD = OutputSpec("moisture_sd_pct_posterior.tif", "moisture_sd_posterior", "float32", FLOAT_NODATA,
                          "moisture standard deviation left by the logs (input of this run's samples)", "%",
                          "AVERAGE", overviews=False)
#: each sample's moisture deviation of the kriged classes (a conditional simulation)
DRAWS_FILE = "moisture_draws_pct.nc"


# --------------------------------------------------------------------------- the prior run
def prior_run(run_dir: Path):
    """The finished run of ``run_dir`` as a :class:`~ngnrmm_map.config.ResolvedRun` (from its manifest)."""
    from ..config.loading import _validate
    from ..config.run import ResolvedRun, RunConfig

    m = read_manifest(run_dir)
    if not m or "config" not in m or "run" not in m:
        raise InputError("is not a finished run folder (no manifest.json with the run's config); pass the output "
                         "folder of 'ngnrmm-map run'", path=run_dir, layer="RUN_DIR")
    check_schema(m, run_dir)
    cfg = _validate(RunConfig, m["config"], Path(run_dir) / "manifest.json")
    cfg_file = Path(m["run"]["config_file"])
    mc = m["run"].get("model_config")
    return ResolvedRun(cfg_file, cfg, model_override=mc), m


def _check_out(run_dir: Path, out: Path):
    r, o = Path(os.path.abspath(run_dir)).resolve(), Path(os.path.abspath(out))
    o = o.resolve() if o.exists() else o.parent.resolve() / o.name
    if o == r or r in o.parents:
        raise OutputError(f"output folder '{out}' is the prior run '{run_dir}' or inside it; the prior run is "
                          "never changed: choose a folder of its own")
    held = run_folder_holding(o.parent)
    if held is not None:
        raise OutputError(f"output folder '{out}' is inside the run folder '{held}' (it holds a manifest.json); a "
                          "run folder holds one run's files only: choose a folder beside it")


def log_vehicle(run, name):
    from ..config import load_vehicle
    from ..resources import resolve_vehicle

    v = run.vehicle if name is None else load_vehicle(resolve_vehicle(name, base_dir=Path.cwd()))
    if getattr(v, "running_gear", "wheel") != "wheel":
        raise ConfigError(f"log vehicle {v.name}: a tracked vehicle; the vehicle-as-a-sensor identities "
                          "(n = z/(N L mu) - 1, k = W/(2 N b L z^n)) that assimilate inverts are for wheeled "
                          "vehicles, as identify's")
    return v


# --------------------------------------------------------------------------- the fine grid
class CorrectionField:
    """The kriged offset of each class on the lattice, and its interpolation onto grid windows."""

    def __init__(self, a: Analysis, grid, prior_sd):
        vg = a.variogram
        self.sill = vg.sill
        self.prior_sd = prior_sd
        spacing = max(min(vg.range_m / 4.0, 0.25 * max(grid.width * grid.res[0], grid.height * grid.res[1])),
                      max(grid.res))
        self.lattice = Lattice.over(grid.bounds, spacing)
        xn, yn = self.lattice.nodes()
        shape = (self.lattice.ny, self.lattice.nx)
        self.fields = {}
        for c, k in a.kriging.items():
            m, v = k(xn, yn)
            self.fields[c] = (m.reshape(shape), np.maximum(v, 0.0).reshape(shape))
        self.grid = grid
        self.lock = threading.Lock()
        self.stats = {"soil_cells": 0, "significant_cells": 0, "wetter_cells": 0, "drier_cells": 0}

    def block(self, cls, w, sd_prior=None, block_info=None):
        """Rows: offset mean, offset sd, corrected moisture, posterior state sd (one window)."""
        (r0, r1), (c0, c1) = block_info[0]["array-location"]
        t = self.grid.window_transform(r0, c0)
        jj, ii = np.meshgrid(np.arange(c1 - c0) + 0.5, np.arange(r1 - r0) + 0.5)
        x, y = t.c + jj * t.a, t.f + ii * t.e
        mean = np.zeros(cls.shape)
        var = np.full(cls.shape, self.sill)
        soil_cls = np.isin(cls, SOIL_CODES)
        for c, (fm, fv) in self.fields.items():
            sel = soil_cls if c == ALL_SOIL else cls == c
            if sel.any():
                mean[sel] = self.lattice.interpolate(fm, x[sel], y[sel])
                var[sel] = self.lattice.interpolate(fv, x[sel], y[sel])
        soil = soil_cls & np.isfinite(w)
        sd = np.sqrt(np.maximum(var, 0.0))
        out = np.full((4,) + cls.shape, np.nan, np.float32)
        out[0] = np.where(soil, mean, np.nan)
        out[1] = np.where(soil, sd, np.nan)
        # the map changes where the correction is significant; the prior stands elsewhere
        sig = soil & (np.abs(mean) >= SIGNIFICANT_Z * np.maximum(sd, 1e-12))
        out[2] = np.where(np.isfinite(w), np.where(sig, np.maximum(w + mean, 0.0), w), np.nan)
        if self.prior_sd is not None:
            frac = np.clip(var / self.sill, 0.0, 1.0) if self.sill > 0 else np.ones(cls.shape)
            p = self.prior_sd if sd_prior is None else sd_prior
            out[3] = np.where(np.isfinite(w), p * np.sqrt(np.where(soil, frac, 1.0)), np.nan)
        with self.lock:
            self.stats["soil_cells"] += int(soil.sum())
            self.stats["significant_cells"] += int(sig.sum())
            self.stats["wetter_cells"] += int((sig & (mean > 0)).sum())
            self.stats["drier_cells"] += int((sig & (mean < 0)).sum())
        return out


def write_rasters(field: CorrectionField, layers, grid, chunks, folder: Path, run_id: str, tags,
                  sd_layer=None) -> list[str]:
    """The correction rasters and the corrected inputs as COGs in ``folder``; returns their names.
    ``tags(spec)`` gives a raster's GDAL metadata."""
    import dask
    import dask.array as da

    specs = [MEAN, SD, CORRECTED] + ([POSTERIOR_SD] if field.prior_sd is not None else [])
    args = [layers["uscs"], layers["moisture"]] + ([sd_layer] if sd_layer is not None else [])
    def block(cls, w, *sd, block_info=None):
        return field.block(cls, w, sd[0] if sd else None, block_info=block_info)

    stack = da.map_blocks(block, *args,
                          dtype=np.float32, new_axis=0, chunks=((4,),) + layers["uscs"].chunks)
    lock = threading.Lock()
    datasets: list = []
    targets: list[Any] = []
    bs = blocksize(chunks)
    try:
        for spec in specs:
            ds = open_stage(folder, spec, grid, bs, {**tags(spec), "run_id": run_id})
            datasets.append(ds)
            targets.append(WindowWriter(ds, lock, cast_for(spec)))
        with dask.config.set(scheduler="threads"), np.errstate(all="ignore"):
            dask.compute(da.store([stack[i] for i in range(len(specs))], targets, lock=False, compute=False))
    finally:
        for ds in datasets:
            ds.close()
    for spec in specs:
        convert(folder, spec, grid)
    return [s.name for s in specs]


# --------------------------------------------------------------------------- config of the new run
def new_config(run, manifest: dict, samples, seed, posterior_sd: bool, with_draws: bool = False) -> dict:
    """The new run's configuration: the prior's, every path absolute, the moisture the corrected raster."""
    c = json.loads(json.dumps(manifest["config"]))
    inputs = c["inputs"]
    for k, v in list(inputs.items()):
        if isinstance(v, str):
            inputs[k] = str(run.resolve(v))
        elif isinstance(v, dict):
            for kk, vv in v.items():
                if kk in ("path",) and isinstance(vv, str):
                    v[kk] = str(run.resolve(vv))
                elif kk == "from_texture":
                    v[kk] = {a: (str(run.resolve(b)) if b else b) for a, b in vv.items()}
    inputs["moisture"] = CORRECTED.name
    c["base_dir"] = None
    c["vehicle"] = str(run.vehicle_path)
    c["database"] = str(run.database_path)
    c["model_config"] = str(run.model_config_path) if run.model_config_path else None
    c["outputs"]["dir"] = "rerun"
    c["name"] = f"{c['name']}-assimilated"
    if samples is not None or c.get("uncertainty") is not None:
        u = dict(c.get("uncertainty") or {})
        for key in ("moisture_sd_pct", "density_sd_g_cm3", "moisture_draws"):
            if isinstance(u.get(key), str):               # a raster of the prior run's: its absolute path
                u[key] = str(run.resolve(u[key]))
        if samples is not None:
            u["samples"] = int(samples)
        if seed is not None:
            u["seed"] = int(seed)
        if posterior_sd:
            u["moisture_sd_pct"] = POSTERIOR_SD.name
        if with_draws:
            u["moisture_draws"] = DRAWS_FILE
        c["uncertainty"] = u
    return {k: v for k, v in c.items() if v is not None or k in ("uncertainty",)}


# --------------------------------------------------------------------------- the addenda of the run
class Addenda:
    """The assimilation's files, moved and written into the new run's stage before it commits."""

    def __init__(self, scratch: Path, out: Path, analysis: Analysis, field: CorrectionField, report: dict,
                 grid, staged: list[str]):
        self.scratch, self.out, self.a, self.field, self.report = scratch, out, analysis, field, report
        self.grid, self.staged = grid, staged

    def write(self, stage: Path, run_id: str) -> list[str]:
        from ..io.verify import verify_geotiff, verify_png, writing

        names = []
        for n in self.staged + ["config.yaml"]:
            os.replace(self.scratch / n, stage / n)
            names.append(n)
        for spec in (MEAN, SD, CORRECTED) + ((POSTERIOR_SD,) if self.field.prior_sd is not None else ()):
            verify_geotiff(stage / spec.name, width=self.grid.width, height=self.grid.height, dtype=spec.dtype,
                           run_id=run_id)
        for spec in (MEAN, SD):
            with writing(stage / (spec.name[:-4] + ".qml")):
                (stage / (spec.name[:-4] + ".qml")).write_text(qml_correction(spec, self.field, run_id))
            names.append(spec.name[:-4] + ".qml")
        import threading as _threading

        gpkg_error: list = []

        def gpkg():
            try:
                with writing(stage / "drives.gpkg"):
                    write_drives(self.a, self.grid, stage / "drives.gpkg")
            except BaseException as exc:            # re-raised in this thread below
                gpkg_error.append(exc)
        writer = _threading.Thread(target=gpkg, name="drives.gpkg", daemon=True)
        writer.start()
        names.append("drives.gpkg")
        self.report["run_id"] = run_id
        self.report["correction"].update(self.field.stats)
        sc = max(self.field.stats["soil_cells"], 1)
        self.report["correction"]["significant_fraction_of_soil"] = self.field.stats["significant_cells"] / sc
        with writing(stage / "assimilation.json"):
            (stage / "assimilation.json").write_text(json.dumps(self.report, indent=2, default=_json))
        names.append("assimilation.json")
        png = stage / "assimilation.png"
        with writing(png):
            from .figure import draw_assimilation
            try:
                draw_assimilation(stage, self.a, png, run_id)
            finally:
                writer.join()
        if gpkg_error:
            raise gpkg_error[0]
        verify_png(png)
        names.append("assimilation.png")
        return names

    def manifest(self, m: dict) -> dict:
        old, new = str(self.scratch), str(self.out)

        def fix(v):
            if isinstance(v, str):
                return v.replace(old, new)
            if isinstance(v, dict):
                return {k: fix(x) for k, x in v.items()}
            if isinstance(v, list):
                return [fix(x) for x in v]
            return v
        m = fix(m)
        m["assimilation"] = {k: self.report[k] for k in ("prior_run", "logs", "counts", "correction", "lodo",
                                                       "disagreeing_polygons", "timings_s")}
        m["assimilation"]["report"] = "assimilation.json"
        return m


def _json(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return None if not np.isfinite(o) else float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o))


def qml_correction(spec: OutputSpec, field: CorrectionField, run_id: str) -> str:
    """A QGIS style: diverging (drier blue, wetter brown) for the mean, sequential for the sd."""
    from ..io.styles import qml_ramp

    top = float(max(np.sqrt(field.sill) * 2, 1.0))
    if spec is MEAN:
        stops = [(-top, "#2166ac", f"{-top:.1f} % drier"), (0.0, "#f7f7f7", "0"), (top, "#8c510a", f"+{top:.1f} % wetter")]
        lo = -top
    else:
        stops = [(0.0, "#ffffcc", "0 %"), (top / 2, "#fd8d3c", f"{top / 2:.1f} %"), (top, "#800026", f"{top:.1f} %")]
        lo = 0.0
    return qml_ramp(stops, lo, top).replace("\n", f"\n<!-- run_id: {run_id} -->\n", 1)


SEGMENT_COLUMNS = (
    "drive", "uscs_class", "polygon", "n_samples", "length_m", "grade_pct", "grade_source", "resistance",
    "mu_soil", "mu_soil_se", "rut_depth_m", "rut_depth_se_m", "n", "n_sd", "k_kN_m_n2", "k_sd_kN_m_n2",
    "prior_mu_soil", "prior_rut_depth_m", "residual_mu_soil", "residual_rut_depth_m", "offset_mean", "offset_sd",
    "in_kriging", "corr_offset_mean", "corr_offset_sd", "corrected_mu_soil", "corrected_rut_depth_m",
    "lodo_offset", "lodo_mu_soil", "lodo_rut_depth_m")


def write_drives(a: Analysis, grid, path: Path):
    """The segments as lines (their samples' path) with their attributes (layer ``segments``)."""
    import geopandas as gpd
    from shapely import LineString

    segs = a.segments.copy()
    segs["uscs_class"] = [codes.USCS_CLASSES[int(c) - 1] for c in segs["uscs"]]
    segs["drive"] = segs["drive"].astype(str)
    order = np.argsort(a.cells.seg, kind="stable")
    xs, ys = a.sample_xy
    starts = np.searchsorted(a.cells.seg[order], np.arange(len(segs)))
    ends = np.searchsorted(a.cells.seg[order], np.arange(len(segs)), side="right")
    geoms = []
    for s0, s1 in zip(starts, ends):
        idx = order[s0:s1]
        pts = list(zip(xs[idx], ys[idx]))
        geoms.append(LineString(pts if len(pts) > 1 else pts * 2))
    gdf = gpd.GeoDataFrame(segs[list(SEGMENT_COLUMNS)], geometry=geoms, crs=grid.crs.to_wkt())
    gdf.to_file(path, layer="segments", driver="GPKG")


# --------------------------------------------------------------------------- the command
def assimilate(run_dir, logs, out, *, crs=None, log_vehicle_name=None, segment_m: float = 50.0,
               variogram_range="auto", samples=None, seed=None, overwrite=False, progress=True,
               scheduler="threads") -> dict:
    """Correct a finished run's soil state with vehicle logs and write the new run folder ``out``.

    Returns the new run's manifest. See :mod:`ngnrmm_map.assimilate` and docs/assimilation.md.
    """
    from ..config.run import UncertaintySpec
    from ..grid import target_grid
    from ..inputs import build_inputs
    from ..models import model_spec
    from ..models.gear import Gear
    from ..models.terms import compile_terms, for_map
    from ..pipeline import RunSettings, run_with
    from ..soil.database import SoilDatabase
    from .inversion import Forward

    t0 = time.perf_counter()
    run_dir, out = Path(run_dir), Path(out)
    if not run_dir.is_dir():
        raise InputError("not found or not a folder", path=run_dir, layer="RUN_DIR")
    run, prior_manifest = prior_run(run_dir)
    _check_out(run_dir, out)
    if "sinkage_m" not in (n for n, _ in model_spec(run.model.name).outputs):
        raise ConfigError(f"run '{run_dir}' uses the {run.model.name} model; assimilate inverts the Simple "
                          "Terramechanics cell (its sinkage and motion resistance): assimilate a "
                          "simple_terramechanics run")
    if isinstance(variogram_range, str) and variogram_range != "auto":
        try:
            variogram_range = float(variogram_range)
        except ValueError:
            raise ConfigError(f"--variogram-range: 'auto' or a number of metres, not {variogram_range!r}") from None
    range_m = None if variogram_range in (None, "auto") else float(variogram_range)
    if range_m is not None and not range_m > 0:
        raise ConfigError("--variogram-range must be > 0 m")
    if not segment_m > 0:
        raise ConfigError("--segment-m must be > 0 m")
    veh = log_vehicle(run, log_vehicle_name)
    chunks = int(run.config.chunks)
    grid = target_grid(run)
    layers, paths = build_inputs(run, grid, chunks)
    options, _ = for_map(run.model)
    db = SoilDatabase.from_csv(run.database_path)
    fwd = Forward(db, Gear.from_vehicle(veh, run.model.track_model), options, compile_terms(options.extensions))
    samples_ = to_grid_crs(read_logs(logs, float(veh.weight_N)), crs, grid.crs)
    rows, cols, inside = locate(samples_, grid)
    polygons, cls_all = polygon_ids(run, grid, chunks, layers["uscs"], (rows[inside], cols[inside]))
    at_layers = dict(layers) if cls_all is None else {**layers, "uscs": cls_all}
    if progress:
        print(f"assimilate: {len(samples_)} log samples of {len(set(samples_.drive))} drives", flush=True)
    a = analyse(samples_, grid, at_layers, polygons, fwd, RunningGear.from_vehicle(veh), segment_m=float(segment_m),
                range_m=range_m, frozen_below_c=float(run.model.frozen_below_c), source_names=logs)
    t_analysis = time.perf_counter() - t0
    u = run.config.uncertainty or UncertaintySpec()
    prior_sd, sd_layer = None, None
    if samples is not None or run.config.uncertainty is not None:          # a stochastic new run
        if isinstance(u.moisture_sd_pct, str):
            from ..terrain import raster_layer
            sd_layer = raster_layer(run.resolve(u.moisture_sd_pct), grid, "moisture_sd", chunks)
            prior_sd = 0.0
        else:
            prior_sd = float(u.moisture_sd_pct)
    field = CorrectionField(a, grid, prior_sd)
    draws = None
    if prior_sd is not None and sd_layer is None and a.kriging and a.variogram.sill > 1e-9:
        from ..moisture_draws import MoistureDraws
        from .spatial import MAX_DRAW_NODES, conditional_draws

        n_draws = int(samples or u.samples)
        x0, y0, x1, y1 = grid.bounds
        lat = Lattice.over(grid.bounds, max(a.variogram.len_scale / 3.0, max(x1 - x0, y1 - y0) / (MAX_DRAW_NODES - 1)),
                            MAX_DRAW_NODES)
        fields = conditional_draws(a.kriging, a.variogram, lat, n_draws, int(u.seed if seed is None else seed),
                                   float(prior_sd) / np.sqrt(a.variogram.sill))
        draws = MoistureDraws(tuple(fields), np.stack([fields[c] for c in fields]), lat.x0, lat.y0, lat.dx, lat.dy,
                              grid.crs.to_wkt())
    run_id = new_run_id()
    scratch = out.parent / f".{out.name}.ngnrmm-assimilate-{run_id}"
    out.parent.mkdir(parents=True, exist_ok=True)
    scratch.mkdir()
    try:
        def tags(spec):
            return {**output_tags(spec, run), "run_name": run.config.name + "-assimilated", "log_vehicle": veh.name}
        t1 = time.perf_counter()
        if cls_all is not None:                       # the class raster, read once
            import dask.array as da

            layers = {**layers, "uscs": da.from_array(cls_all, chunks=layers["uscs"].chunks)}
        staged = write_rasters(field, layers, grid, chunks, scratch, run_id, tags, sd_layer)
        if draws is not None:
            draws.write(scratch / DRAWS_FILE)
            staged.append(DRAWS_FILE)
        t_rasters = time.perf_counter() - t1
        cfg = new_config(run, prior_manifest, samples, seed, prior_sd is not None, draws is not None)
        (scratch / "config.yaml").write_text(
            "# written by ngnrmm-map assimilate: `ngnrmm-map run config.yaml --out DIR` reproduces this run's maps\n"
            + yaml.safe_dump(cfg, sort_keys=False))
        report = build_report(a, run_dir, prior_manifest, logs, veh, segment_m, t_analysis, t_rasters)
        from ..config import load_run
        new_run = load_run(scratch / "config.yaml")
        addenda = Addenda(scratch, Path(os.path.abspath(out)), a, field, report, grid, staged)
        m = run_with(new_run, RunSettings(out_dir=out, overwrite=overwrite, progress=progress, scheduler=scheduler,
                                          samples=samples, seed=seed, run_id=run_id, addenda=addenda))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return m


def polygon_ids(run, grid, chunks, uscs_layer, at=None):
    """Soil polygon ids per cell, and the class raster when it was read (else None): the vector
    soil map's features, else the connected areas of one class in the class raster (8-connected,
    numbered within the class; the whole class raster is read, 9 bytes a cell), of the classes
    under the cells ``at`` (rows, cols; None: every class)."""
    from ..soil_polygons import polygon_layer

    p = polygon_layer(run, grid, chunks)
    if p is not None:
        return p, None
    from scipy import ndimage

    cls = np.asarray(uscs_layer.compute())
    # the areas are numbered within their class (a polygon is the class and its number; the classes'
    # areas do not overlap, so their numbers add into one raster)
    ids = np.zeros(cls.shape, np.int32)
    lab = np.empty(cls.shape, np.int32)
    for c in np.unique(cls if at is None else cls[at]):
        if c not in SOIL_CODES:
            continue
        ndimage.label(cls == c, structure=np.ones((3, 3)), output=lab)
        np.add(ids, lab, out=ids)
    return ids, cls


def build_report(a: Analysis, run_dir, prior_manifest, logs, veh, segment_m, t_analysis, t_rasters) -> dict:
    segs = a.segments
    wrong = [p for p in a.polygons if p["verdict"] in ("wrong class", "unexplained")]
    return {
        "prior_run": {"folder": str(Path(run_dir).resolve()), "run_id": prior_manifest.get("run_id")},
        "logs": [str(Path(p).resolve()) for p in logs],
        "log_vehicle": veh.name,
        "segment_m": segment_m,
        "counts": a.counts,
        "log_noise_per_sample": a.sample_sd,
        "variogram": a.variogram.describe(),
        "correction": {"quantity": "moisture offset [%-points, gravimetric]",
                       "significance": f"|mean| >= {SIGNIFICANT_Z} posterior sd",
                       "segments_in_kriging": int(segs["in_kriging"].sum()),
                       "kriged": ("every soil class together (the data say the correction crosses the classes' "
                                  "boundaries)" if a.lodo["mode"] == "pooled"
                                  else [codes.USCS_CLASSES[c - 1] for c in sorted(a.kriging)]),
                       "mode": a.lodo["mode"], "lodo_score_by_mode": a.lodo["scores_by_mode"]},
        "polygons": a.polygons,
        "disagreeing_polygons": wrong,
        "lodo": a.lodo,
        "timings_s": {"analysis_s": t_analysis, "rasters_s": t_rasters},
    }
