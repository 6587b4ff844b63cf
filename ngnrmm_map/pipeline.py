"""The raster pipeline's orchestration: the lazy map, the computation of its chunks, the run.

A run builds the target grid (:mod:`.grid`) and the input layers (:mod:`.inputs`), maps the
chunk model (:mod:`.chunk`) over them with dask, writes every chunk's windows into the staged
outputs (:mod:`.io`), converts them to COGs, reads them back and commits the result folder by one
atomic swap (:mod:`.io.folder`). The distributed path is in :mod:`.scheduler`.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path

import dask
import dask.array as da
import numpy as np
import rasterio

from . import codes
from . import manifest as run_manifest
from .codes import HEADING_SPEED_FIELDS
from .chunk import BLOCK_FIELDS, CHECKED_LAYERS, ChunkContext, Stochastic, io_block as _io_block, \
    model_block as _model_block, stack_fields
from .config import ResolvedRun
from .grid import Grid, target_grid
from .inputs import build_inputs, derived_soil_classes, moisture_as_fraction
from .io.folder import ResultFolder, checkpoint
from .io.outputs import OUTPUTS, RUN_FILES, output_names, output_specs, tags  # noqa: F401 (re-exported)
from .io.verify import verify_png, writing
from .io.writers import StackSink, WindowWriter, blocksize, cast_for, check_free_space, convert, \
    estimate_output_bytes, open_stage, publish
from .manifest import Stats
from .models import model_spec
from .models.gear import Gear
from .models.stochastic import HEADING_ROWS as STOCHASTIC_HEADING_ROWS
from .models.terms import compile_terms, for_map
from .progress import COMPUTE_END, COMPUTE_START, JsonProgress, emit_progress, progress_kind
from .scheduler import check_scheduler, compute_distributed, is_distributed
from .soil.database import SoilDatabase
from .slope import grade_layer, slope_layers
from .terrain import raster_layer

log = logging.getLogger(__name__)


#: GDAL block cache for a run [MB]: GDAL's default (5 % of RAM) lets dirty output blocks pile up
#: with the theatre's size; a fixed cache keeps memory bounded by chunks. The inputs' datasets
#: stay open per thread (terrain), so their decoded tiles fill it too; 128 MB holds the DEM tiles
#: the next chunk's halo needs (a row of tiles per thread is 16 MB at 8192 cells wide) and costs
#: ~130 MB less peak RSS than 256 MB (4096^2 bench: 650 against 780 MB).
GDAL_CACHE_MB = 128


@dataclass
class MapGraph:
    """A theatre's lazy map: the target grid, the inputs' paths and the dask stack of the rows
    ``ctx.fields`` of :data:`BLOCK_FIELDS` (one chunk's model call per block; nothing is read
    until computed)."""

    grid: Grid
    paths: dict
    stack: da.Array
    skipped_extensions: list
    block_fn: object
    ctx: ChunkContext

    @property
    def fields(self) -> tuple:
        return self.ctx.fields

    def warm_up(self, progress=False) -> float:
        """Compile the model's kernels on one cell [s] (see :func:`warm_up`)."""
        return warm_up(self.block_fn, self.ctx, progress)


def chunk_context(options, db, gear, paths, **kw) -> ChunkContext:
    """The :class:`~ngnrmm_map.chunk.ChunkContext` of a run of ``options``' model (the registry's),
    its extension terms compiled unless ``terms`` is given; ``kw``: the context's other fields."""
    kw.setdefault("terms", compile_terms(options.extensions))
    return ChunkContext(model=model_spec(options.name), db=db, gear=gear, options=options, paths=paths, **kw)


#: the stack rows that need the cells' upslope azimuth (speeds and stochastic rows by heading)
_HEADING_FIELDS = frozenset(HEADING_SPEED_FIELDS + STOCHASTIC_HEADING_ROWS)


def build_map(run: ResolvedRun, chunks=None, io_only=False, unc=None, fields=BLOCK_FIELDS) -> MapGraph:
    """Check the run's grid, inputs and vehicle and build its lazy map (no chunk is computed).

    ``unc`` (:class:`~ngnrmm_map.models.stochastic.Uncertainty`) adds the stochastic rows;
    ``fields`` are the stack's rows (default every field of :data:`BLOCK_FIELDS`; a run asks
    for those its outputs and summary need, :func:`ngnrmm_map.chunk.stack_fields`)."""
    fields = tuple(fields)
    chunks = int(chunks or run.config.chunks)
    db = SoilDatabase.from_csv(run.database_path)
    grid = target_grid(run)
    layers, paths = build_inputs(run, grid, chunks)
    model = model_spec(run.model.name)
    # the upslope azimuth where per-heading rows are asked for (a run writing them, a route on a run
    # that did not: ``routes.speeds.heading_codes``)
    headings = model.per_heading and bool(set(fields) & _HEADING_FIELDS)
    extra: dict = {}
    if headings:            # grade and upslope azimuth from one read of each DEM window
        grade, extra["aspect"] = slope_layers(paths["dem"], grid, chunks)
    else:
        grade = grade_layer(paths["dem"], grid, chunks)
    stochastic = None
    if unc is not None and model.stochastic:
        from .soil_polygons import polygon_layer

        draws = None
        if unc.moisture_draws:
            from .errors import ConfigError
            from .moisture_draws import MoistureDraws

            p = run.resolve(unc.moisture_draws)
            draws = MoistureDraws.read(p)
            if draws.samples < unc.samples:
                raise ConfigError(f"uncertainty.moisture_draws '{p}' holds {draws.samples} samples; the run asks "
                                  f"for {unc.samples} (use --samples {draws.samples} or fewer)")
            paths["moisture_draws"] = str(p)
        stochastic = Stochastic(unc, grid.width, float(min(abs(grid.transform.a), abs(grid.transform.e))), draws,
                                grid.transform)
        for name, v in (("moisture_sd", unc.moisture_sd_pct), ("density_sd", unc.density_sd_g_cm3)):
            if isinstance(v, str):
                p = run.resolve(v)
                extra[name] = raster_layer(p, grid, name, chunks)
                paths[name] = str(p)
        if unc.correlation == "polygon":
            poly = polygon_layer(run, grid, chunks)
            if poly is not None:
                extra["polygons"] = poly
    from .factors import terrain_factors

    factors, factor_layers, factor_paths = terrain_factors(run, grid, chunks)
    extra.update(factor_layers)
    paths.update(factor_paths)
    gear = Gear.from_vehicle(run.vehicle, run.model.track_model)
    model.check_vehicle(run.vehicle)        # configuration errors before any chunk is computed
    model_opts, skipped_ext = for_map(run.model)
    block_fn = _io_block if io_only else _model_block
    ctx = ChunkContext(model=model, db=db, gear=gear, options=model_opts, paths=paths, vehicle=run.vehicle,
                       terms=compile_terms(model_opts.extensions), stochastic=stochastic, extra=tuple(extra),
                       fields=fields, factors=factors)
    stack = da.map_blocks(
        block_fn, layers["uscs"], layers["moisture"], layers["density"], layers["temperature"],
        layers["layer_depth"], grade, *extra.values(), ctx=ctx, dtype=np.float32, meta=np.empty((0, 0, 0), np.float32),
        new_axis=0, chunks=((len(fields),),) + layers["dem"].chunks)
    return MapGraph(grid, paths, stack, skipped_ext, block_fn, ctx)


@dataclass(frozen=True)
class RunSettings:
    """How a run runs, beside what its configuration says; None takes the configuration's value.

    ``out_dir`` (default ``outputs.dir``), ``chunks`` (chunk side [cells]), ``overwrite`` (replace an
    existing run folder), ``progress`` (True or ``bar``: the progress bar and notes; ``json``: JSON
    lines on stderr, :mod:`.progress`; False or ``none``: silent), ``scheduler`` (``threads``,
    ``synchronous``, ``local:N`` or a dask scheduler address), ``intermediates`` and ``quicklook``
    (the optional outputs), ``samples`` and ``seed`` (override ``uncertainty``: ``samples`` alone
    turns a run stochastic with the section's defaults), ``io_only`` (no physics: the benchmark's
    I/O floor, :func:`ngnrmm_map.chunk.io_block`), ``run_id`` (the folder's id, None: a new one)
    and ``addenda`` (an object whose ``write(stage, run_id)`` adds files to the staged folder and
    returns their names, and whose ``manifest(m)`` returns the manifest to commit: e.g.
    ``assimilate``'s corrections).
    """

    out_dir: Path | str | None = None
    chunks: int | None = None
    overwrite: bool = False
    progress: bool | str = True
    scheduler: str = "threads"
    intermediates: bool | None = None
    quicklook: bool | None = None
    samples: int | None = None
    seed: int | None = None
    io_only: bool = False
    run_id: str | None = None
    addenda: object | None = None

    def resolved(self, run: ResolvedRun) -> RunSettings:
        """These settings with the configuration's values in place of None (the scheduler checked)."""
        out = run.config.outputs
        kind = progress_kind(self.progress)
        return replace(self, out_dir=Path(self.out_dir) if self.out_dir is not None else run.resolve(out.dir),
                       progress="json" if kind == "json" else kind == "bar",
                       chunks=int(self.chunks or run.config.chunks), scheduler=check_scheduler(self.scheduler),
                       intermediates=out.intermediates if self.intermediates is None else self.intermediates,
                       quicklook=out.quicklook if self.quicklook is None else self.quicklook)


def run_pipeline(run: ResolvedRun, out_dir=None, chunks=None, overwrite=False, progress=True,
                 scheduler="threads", intermediates=None, quicklook=None, samples=None, seed=None) -> dict:
    """Map a theatre: read and align inputs, evaluate the model, write outputs atomically.

    The arguments are those of :class:`RunSettings` (None: the configuration's); returns the
    manifest (also written to ``manifest.json``). :func:`run_with` takes the settings whole.
    """
    return run_with(run, RunSettings(out_dir, chunks, overwrite, progress, scheduler, intermediates, quicklook,
                                     samples, seed))


def run_with(run: ResolvedRun, settings: RunSettings) -> dict:
    """:func:`run_pipeline` with its settings in one (e.g. ``io_only``)."""
    s = settings.resolved(run)
    unc = None
    if run.config.uncertainty is not None or s.samples is not None:
        from .config.run import UncertaintySpec

        unc = (run.config.uncertainty or UncertaintySpec()).settings(s.samples, s.seed)
    if not model_spec(run.model.name).stochastic:
        if settings.samples is not None:
            from .errors import ConfigError

            raise ConfigError(f"--samples: the {run.model.name} model draws no Monte Carlo samples (a stochastic map "
                              "is of the simple_terramechanics model); drop --samples or use --model "
                              "simple_terramechanics")
        unc = None
    with rasterio.Env(GDAL_CACHEMAX=GDAL_CACHE_MB * 2**20):
        return _run_pipeline(run, s, unc)


def _run_pipeline(run, s, unc):
    """The run of :func:`run_with`: ``s`` its resolved :class:`RunSettings`, ``unc`` the stochastic
    settings (None: deterministic)."""
    t0 = time.perf_counter()
    timings: dict = {}
    model = model_spec(run.model.name)
    specs = output_specs(bool(s.intermediates), model.name, run.config.outputs.by_heading,
                         stochastic=unc is not None, soil_classes=derived_soil_classes(run.config.inputs.uscs))
    names = output_names(specs, s.quicklook)

    m = build_map(run, s.chunks, io_only=s.io_only, unc=unc,
                  fields=stack_fields(specs, model.summary_fields, unc is not None))
    grid, paths, skipped_ext = m.grid, m.paths, m.skipped_extensions
    warnings_ = [w for w in (moisture_as_fraction(run.config.inputs.moisture, paths["moisture"]),) if w]
    for w in warnings_:
        log.warning(w)
    inputs = [Path(p) for p in paths.values() if not p.startswith("(constant")]
    inputs += [run.path, run.vehicle_path, run.database_path, run.model_config_path]

    with ResultFolder(s.out_dir, known=RUN_FILES, overwrite=s.overwrite, inputs=inputs, what="run",
                      run_id=s.run_id) as folder:
        check_free_space(folder.path, estimate_output_bytes(grid, specs))
        timings["setup_s"] = time.perf_counter() - t0
        timings["compile_s"] = m.warm_up(s.progress)
        draw = None
        if s.quicklook:
            def draw():
                from .quicklook import write_quicklook
                t3 = time.perf_counter()
                png = folder.stage / "quicklook.png"
                with writing(png):
                    write_quicklook(folder.stage, png, title=f"{run.config.name}: {run.vehicle.name} "
                                    f"({run.model.name})", run_id=folder.run_id)
                verify_png(png)
                timings["quicklook_s"] = time.perf_counter() - t3
        stats = _compute_and_stage(run, m, specs, folder, s, timings, draw)
        summary = run_manifest.summary(stats)
        if skipped_ext:
            summary["skipped_extensions"] = skipped_ext
        if warnings_:
            summary["warnings"] = warnings_
        summary.update(model.run_summary(run, stats))
        if unc is not None:
            summary["uncertainty"] = run_manifest.stochastic_summary(unc, stats)
        tmp_dir = folder.stage
        if s.addenda is not None:
            names = names[:-1] + s.addenda.write(tmp_dir, folder.run_id) + names[-1:]
        from .io.stac import write_stac_item
        with writing(tmp_dir / "stac-item.json"):
            write_stac_item(tmp_dir, [n for n in names if n.endswith((".tif", ".qml"))], folder.run_id,
                            {"ngnrmm:model": run.model.name, "ngnrmm:vehicle": run.vehicle.name,
                             "ngnrmm:run_name": run.config.name, "ngnrmm:go_fraction": summary["go_fraction"]})
        timings["total_s"] = time.perf_counter() - t0
        m_out = run_manifest.manifest(run, grid, paths, s.chunks, specs, summary, timings, s.scheduler)
        if s.addenda is not None:
            m_out = s.addenda.manifest(m_out)
        with writing(tmp_dir / "manifest.json"):
            return folder.commit(names, m_out)


def warm_up(block_fn, ctx: ChunkContext, progress=False) -> float:
    """Run the model on one cell so that its kernels compile before the chunks start [s].

    numba compiles the kernels on the first run after an install (about 15-20 s) and caches them
    beside the package; later runs load them in a fraction of a second. With ``progress`` a note
    says so when compiling takes longer than a second (``json``: a ``compile`` progress event).
    """
    t0 = time.perf_counter()

    def say():
        if progress == "json":
            emit_progress(COMPUTE_START / 2, "compile")
        else:
            print("compiling the model kernels (once after an install) ...", file=sys.stderr, flush=True)
    note = threading.Timer(1.0, say)
    if progress:
        note.start()
    try:
        def one(v, dtype=np.float32):
            return np.full((1, 1), v, dtype)
        nodata = {"land_cover": one(-1, np.int32), "roads": one(0, np.uint8)}   # class layers: no class
        block_fn(one(codes.CLASS_INDEX["SM"], np.uint8), one(10.0), one(1.5), one(20.0), one(10.0), one(0.0),
                 *(nodata.get(name, one(0.0)) for name in ctx.extra), ctx=ctx)
    finally:
        note.cancel()
    return time.perf_counter() - t0


def precompile() -> float:
    """Compile (or load from numba's cache) the map kernels once, e.g. at install [s].

    The cache is made current first (stale kernels dropped: :mod:`ngnrmm_map.physics._law`), as
    any first compilation of a process does."""
    from .config import ModelOptions, load_vehicle
    from .physics._law import ensure_fresh_cache
    from .resources import resolve_database, resolve_vehicle

    from .models.stochastic import Uncertainty

    t0 = time.perf_counter()
    ensure_fresh_cache()
    t_check = time.perf_counter() - t0
    db = SoilDatabase.from_csv(resolve_database("default"))
    gear = Gear.from_vehicle(load_vehicle(resolve_vehicle("light_utility_4x4")))
    kw = dict(options=ModelOptions(), db=db, gear=gear, paths={k: k for k in CHECKED_LAYERS})
    t = t_check + warm_up(_model_block, chunk_context(**kw))            # the plain map pass
    t += warm_up(_model_block, chunk_context(**kw, extra=("aspect",)))  # with the per-heading speeds
    t += warm_up(_model_block, chunk_context(**kw, stochastic=Stochastic(Uncertainty(samples=2), 1, 1.0)))
    return t + _warm_up_tables(db) + _warm_up_routes()


def _warm_up_routes() -> float:
    """Compile the route search on a 3 x 3 grid [s]."""
    from affine import Affine

    from .routes.search import least_time, moves_for

    t0 = time.perf_counter()
    least_time(np.ones((3, 3, 8), np.float32), moves_for(Affine(10.0, 0.0, 0.0, 0.0, -10.0, 30.0)), (0, 0), (2, 2))
    least_time(np.ones((3, 3, 8), np.float32), moves_for(Affine(10.0, 0.0, 0.0, 0.0, -10.0, 30.0)), (0, 0))
    return time.perf_counter() - t0


def _warm_up_tables(db) -> float:
    """Compile the table tools' path (``predict``, ``validate``; with samples) on a few rows [s]."""
    import pandas as pd

    from .table import predict_frame

    t0 = time.perf_counter()
    rows = pd.DataFrame({"uscs": ["CL", "SP"], "moisture_pct": [20.0, 8.0], "dry_density_g_cm3": [1.4, 1.6],
                         "vehicle": ["light_utility_4x4", ""], "wheel_radius_m": [float("nan"), 0.3],
                         "wheel_width_m": [float("nan"), 0.2], "load_N": [float("nan"), 2000.0], "slope_pct": 5.0})
    predict_frame(rows, db=db, samples=2)
    return time.perf_counter() - t0


def stack_index(specs, fields=BLOCK_FIELDS) -> dict:
    """Rows of the chunk stack (rows ``fields``) by field, and the row slice of each multi-band output."""
    fields = tuple(fields)
    idx: dict = {f: i for i, f in enumerate(fields)}
    for spec in specs:
        if spec.band_fields:
            first = fields.index(spec.band_fields[0])
            idx[spec.field] = slice(first, first + spec.count)
    return idx


def _compute_and_stage(run, m, specs, folder, s, timings, draw=None):
    """Compute every chunk of the map ``m`` (:class:`MapGraph`; its stack's rows ``m.fields``) with
    the settings ``s`` (:class:`RunSettings`), write the outputs as COGs into the stage folder and
    read them back; ``draw()`` (the quicklook) once the outputs it reads are COGs
    (:func:`publish_outputs`)."""
    grid, stack, scheduler, progress = m.grid, m.stack, s.scheduler, s.progress
    tmp_dir = folder.stage
    idx = stack_index(specs, m.fields)
    lock = threading.Lock()
    datasets, targets = [], []
    bs = blocksize(s.chunks)
    try:
        for spec in specs:
            ds = open_stage(tmp_dir, spec, grid, bs, {**tags(spec, run), "run_id": folder.run_id})
            datasets.append(ds)
            targets.append(WindowWriter(ds, lock, cast_for(spec)))
        # One store target takes each chunk's whole stack: it writes every output window and adds
        # the chunk to the summary, so a chunk is released as soon as it is written (no
        # reductions in the graph holding chunks back).
        go_50 = "go_50_passes" in m.ctx.model.summary_fields
        field_targets = [(spec.field, t) for spec, t in zip(specs, targets)]
        t1 = time.perf_counter()
        with writing(tmp_dir / "stage-*.tif", "the staged GeoTIFFs"):
            if is_distributed(scheduler):
                stats = compute_distributed(stack, idx, field_targets, scheduler, progress, go_50)
            else:
                acc = Stats(idx, go_50)
                sink = StackSink(field_targets, idx, acc, lock, stack.shape)
                stored = da.store(stack, sink, lock=False, compute=False)
                bar = _progress_bar(progress) if progress else nullcontext()
                # the scheduler's function itself: dask given a name imports dask.distributed to
                # look for a client (a fifth of a small run's start-up)
                from dask import local as dask_local, threaded as dask_threaded
                get = {"threads": dask_threaded.get, "synchronous": dask_local.get_sync}.get(scheduler, scheduler)
                with bar, dask.config.set(scheduler=get), np.errstate(all="ignore"):
                    dask.compute(stored, scheduler=get)
                stats = acc.result()
            for ds in datasets:
                ds.close()
        checkpoint("computed")
        if progress == "json":
            emit_progress(COMPUTE_END, "write")
        timings["compute_write_s"] = time.perf_counter() - t1
    finally:
        # after a failure, chunks already running go on in the pool: close under the writers'
        # lock, so that none is inside a write when its file closes (they skip closed files)
        with lock:
            for ds in datasets:
                if not ds.closed:
                    ds.close()

    t2 = time.perf_counter()
    publish_outputs(tmp_dir, specs, grid, folder.run_id, run.vehicle.max_speed_kph, draw)
    timings["cog_s"] = time.perf_counter() - t2          # with the quicklook drawn beside the conversions
    return stats


def publish_outputs(tmp_dir, specs, grid, run_id, speed_max, draw=None):
    """Convert, read back and style each staged output, in output order; ``draw()`` once the
    quicklook's outputs (``quicklook.DRAWN``) are COGs.

    While ``draw`` runs in this thread (matplotlib: Python, holding the GIL), a second thread
    converts the outputs after those (GDAL, without the GIL: e.g. the 8-band speeds by heading).
    That thread does GDAL work only, because ``warnings.catch_warnings``, which the drawing and
    the read-backs use, is not thread-safe; the read-backs and styles follow here, in order. The
    conversion thread is always joined before an error leaves, so nothing writes into a stage
    folder being removed.
    """
    import threading

    from .quicklook import DRAWN

    last = max((i for i, spec in enumerate(specs) if spec.name in DRAWN), default=len(specs) - 1)
    head, todo = (specs, []) if draw is None else (specs[:last + 1], specs[last + 1:])
    for spec in head:
        publish(tmp_dir, spec, grid, run_id, speed_max=speed_max)
        checkpoint("cog:" + spec.name)
    if draw is None:
        return
    errors: list = []

    def convert_rest():
        try:
            for spec in todo:
                convert(tmp_dir, spec, grid)
        except BaseException as exc:          # re-raised below, in the run's thread
            errors.append(exc)

    worker = threading.Thread(target=convert_rest, name="cog", daemon=True)
    worker.start()
    try:
        draw()
    finally:
        worker.join()
    if errors:
        raise errors[0]
    for spec in todo:
        publish(tmp_dir, spec, grid, run_id, speed_max=speed_max, converted=True)
        checkpoint("cog:" + spec.name)


def _progress_bar(kind=True):
    """The dask callback that shows a computation's progress: a text bar, or ``json`` lines."""
    if kind == "json":
        return JsonProgress()
    from dask.diagnostics import ProgressBar
    return ProgressBar(minimum=1.0, out=sys.stderr)



