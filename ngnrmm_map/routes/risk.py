"""Risk-aware routes on a stochastic run folder: the run's samples, recomputed.

A stochastic run's draws are counter-based and keyed (:mod:`ngnrmm_map.models.random`): sample s
of a cell is a pure function of (seed, correlation key, s, variable) and the cell's inputs, so
the samples can be computed again, exactly, from the run folder alone. :func:`rebuild` reads
``manifest.json`` (the resolved configuration, model options, vehicle path, the run's
``samples`` and ``seed``), checks that the inputs are the files the run read (same paths and
byte sizes), and rebuilds the run's lazy map (:func:`ngnrmm_map.pipeline.build_map`: the same
inputs, alignment, terrain factors, correlation keys and model) with the stochastic per-heading
rows (:data:`ngnrmm_map.models.stochastic.HEADING_ROWS`). Two uses:

* :func:`heading_rows`: grid-wide rows for the search, every chunk computed: per heading band
  the fraction of samples GO, the fraction GO in the band and the next both, the mean speed and
  its 10th percentile (``--min-p-go``, ``--objective mean|p10``);
* :func:`cell_samples`: each sample's speed in each band at chosen cells (a route's cells and
  the cells its moves' corner rule checks), only the chunks holding them computed: the samples
  kept by the chunk's own sample pass (:class:`~ngnrmm_map.models.stochastic.Headings`).

:func:`route_distribution` evaluates a route in every sample with the search's rules (the
move's speed in each of its two cells interpolated between the heading's bands, NOGO where a
band with weight is 0; the corner cells GO; L/2 at each end cell's speed): the sample's time,
or infinite where a move of the route is NOGO in that sample.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..codes import HEADING_SPEED_FIELDS
from ..errors import InputError
from ..models.stochastic import NH, Headings
from ..models.stochastic import P_GO_ROWS
from .search import Moves, N_HEADINGS, heading_class

log = logging.getLogger(__name__)

OBJECTIVES = ("mean", "p10")


class Rebuilt:
    """A run rebuilt from its folder: the resolved run, its
    :class:`~ngnrmm_map.models.stochastic.Uncertainty` (None: deterministic) and chunk size."""

    def __init__(self, run, unc, chunks: int, run_dir: Path):
        self.run, self.unc, self.chunks, self.run_dir = run, unc, int(chunks), run_dir

    def at_pass(self, k: int) -> Rebuilt:
        """The same run for the vehicle of pass ``k`` of a column (the model's ``pass_number``)."""
        import copy

        run = copy.copy(self.run)
        run.model = run.model.model_copy(update={"pass_number": int(k)})
        return Rebuilt(run, self.unc, self.chunks, self.run_dir)

    @property
    def pass_number(self) -> int:
        return int(self.run.model.pass_number)

    def build(self, fields):
        from ..pipeline import build_map

        return build_map(self.run, self.chunks, unc=self.unc, fields=tuple(fields))


def is_stochastic(manifest: dict) -> bool:
    return isinstance(((manifest.get("summary") or {}).get("uncertainty")), dict)


#: why a route needs a run's inputs, for the messages of :func:`rebuild`
_RECOMPUTES = ("route and travel-time recompute a stochastic run's samples, a column's passes and the speeds by "
               "heading of a run without speed_by_heading_kph.tif from the run's inputs")


def rebuild(run_dir, manifest: dict, grid, samples: bool = True) -> Rebuilt:
    """The run of the folder ``run_dir`` (its manifest ``manifest``) rebuilt, for its samples
    (``samples``) or deterministic; InputError naming the folder or the file where it cannot be
    (not stochastic, an input missing or changed since the run, another grid)."""
    from ..config.run import ResolvedRun, RunConfig, UncertaintySpec

    run_dir = Path(run_dir)
    u = (manifest.get("summary") or {}).get("uncertainty")
    if samples and not isinstance(u, dict):
        raise InputError("is not a stochastic run (its manifest has no summary.uncertainty); --min-p-go and "
                         "--objective need a run made with --samples N or an uncertainty: section", path=run_dir)
    for name, entry in (manifest.get("inputs") or {}).items():
        if not isinstance(entry, dict) or not entry.get("path"):
            continue
        p = Path(entry["path"])
        if not p.exists():
            raise InputError(f"the run's input '{name}' is missing; {_RECOMPUTES} (restore the file, or re-run the "
                             "map)", path=p, layer=name)
        size = entry.get("bytes")
        if isinstance(size, int) and p.is_file() and p.stat().st_size != size:
            raise InputError(f"the run's input '{name}' has changed since the run ({p.stat().st_size} bytes, the run "
                             f"read {size}); {_RECOMPUTES}, and cannot from another file: re-run the map", path=p,
                             layer=name)
    try:
        cfg_data = dict(manifest["config"])
        cfg_data["model"] = manifest.get("model") or cfg_data.get("model")
        cfg_data["model_config"] = None
        cfg = RunConfig.model_validate(cfg_data)
        config_file = (manifest.get("run") or {}).get("config_file") or str(run_dir / "run.yaml")
        run = ResolvedRun(config_file, cfg)
    except Exception as exc:  # noqa: BLE001 - pydantic and the loaders raise several types
        raise InputError(f"manifest.json's configuration cannot be loaded again ({exc}); re-run the map",
                         path=run_dir) from None
    unc = None
    if samples and isinstance(u, dict):
        unc = (cfg.uncertainty or UncertaintySpec()).settings(int(u["samples"]), int(u["seed"]))
    chunks = int((manifest.get("run") or {}).get("chunks") or cfg.chunks)
    rb = Rebuilt(run, unc, chunks, run_dir)
    from ..grid import target_grid

    g = target_grid(run)
    if (g.width, g.height) != (grid.width, grid.height) or not g.transform.almost_equals(grid.transform):
        raise InputError("the run's configuration gives another grid than its outputs'; re-run the map",
                         path=run_dir)
    return rb


def heading_rows(rb: Rebuilt, fields) -> np.ndarray:
    """The grid's stochastic per-heading rows ``fields`` (names of :data:`HEADING_ROWS`), float32
    (len(fields), rows, cols), NaN where there is no data."""
    import dask

    m = rb.build(fields)
    with np.errstate(all="ignore"):
        (a,) = dask.compute(m.stack, scheduler="threads")
    return np.asarray(a, np.float32)


def cell_samples(rb: Rebuilt, cells) -> np.ndarray:
    """Each sample's speed [m/s] in each heading band at ``cells`` ([(row, col)], distinct):
    float64 (samples, 8, len(cells)); 0 where NOGO in that band, NaN where the cell is invalid."""
    import dask

    cells = [(int(r), int(c)) for r, c in cells]
    N = rb.unc.samples
    m = rb.build(P_GO_ROWS[:1])
    rch, cch = m.stack.chunks[1], m.stack.chunks[2]
    r_edges, c_edges = np.cumsum((0,) + rch), np.cumsum((0,) + cch)
    by_chunk: dict = {}
    for q, (r, c) in enumerate(cells):
        bi = int(np.searchsorted(r_edges, r, side="right") - 1)
        bj = int(np.searchsorted(c_edges, c, side="right") - 1)
        by_chunk.setdefault((int(r_edges[bi]), int(c_edges[bj])), (bi, bj, []))[2].append(q)
    kept: dict = {}

    def keep(r0, c0, shape):
        entry = by_chunk.get((r0, c0))
        if entry is None:
            return None
        qs = entry[2]
        idx = np.array([(cells[q][0] - r0) * shape[1] + (cells[q][1] - c0) for q in qs], np.int64)
        order = np.argsort(idx, kind="stable")
        out = np.full((N, NH, len(qs)), np.nan)
        kept[(r0, c0)] = ([qs[i] for i in order], out)
        return Headings(1, np.ascontiguousarray(idx[order]), out)

    st = m.ctx.stochastic
    assert st is not None
    st.keep = keep
    blocks = [m.stack.blocks[0, bi, bj] for bi, bj, _ in by_chunk.values()]
    with np.errstate(all="ignore"):
        dask.compute(*blocks, scheduler="threads")
    res = np.full((N, NH, len(cells)), np.nan)
    for qs, out in kept.values():
        res[:, :, qs] = out
    return res


SPEED_ROWS = HEADING_SPEED_FIELDS


def _as_stored(kph: np.ndarray) -> np.ndarray:
    """km/h as ``speed_by_heading_kph.tif`` stores and ``route`` reads them: the raster's codes
    (``io.outputs.heading_cast``) times the step (:data:`~ngnrmm_map.io.outputs.HEADING_STEP_KPH`,
    float32 arithmetic), NaN kept."""
    from ..io.outputs import HEADING_NODATA, HEADING_STEP_KPH, heading_cast

    with np.errstate(invalid="ignore"):
        codes = heading_cast()(np.asarray(kph, np.float32))
    return np.where(codes == HEADING_NODATA, np.float32(np.nan), codes.astype(np.float32) * np.float32(HEADING_STEP_KPH))


def pass_speeds(rb: Rebuilt, cells=None) -> np.ndarray:
    """The deterministic speeds in the 8 bands of the rebuilt run (its pass number), as the run
    writes and ``route`` reads them (steps of 0.01 km/h): over the grid (rows, cols, 8) float32
    m/s, 0 where NOGO or nodata; or, at ``cells`` [(row, col)], (8, len(cells)) m/s computing only
    the chunks that hold them."""
    import dask

    m = rb.build(SPEED_ROWS)
    with np.errstate(all="ignore"):
        if cells is None:
            (a,) = dask.compute(m.stack, scheduler="threads")
            return speeds_from_rows(_as_stored(a))
        rch, cch = m.stack.chunks[1], m.stack.chunks[2]
        r_edges, c_edges = np.cumsum((0,) + rch), np.cumsum((0,) + cch)
        where = [(int(np.searchsorted(r_edges, r, side="right") - 1), int(np.searchsorted(c_edges, c, side="right") - 1))
                 for r, c in cells]
        need = sorted(set(where))
        blocks = dict(zip(need, dask.compute(*[m.stack.blocks[0, bi, bj] for bi, bj in need], scheduler="threads")))
    out = np.empty((N_HEADINGS, 1, len(cells)), np.float32)
    for q, ((r, c), (bi, bj)) in enumerate(zip(cells, where)):
        out[:, 0, q] = blocks[(bi, bj)][:, r - r_edges[bi], c - c_edges[bj]]
    return speeds_from_rows(_as_stored(out))[0].T.copy()


def open_bits(p_band: np.ndarray, p_pair: np.ndarray, p_min: float) -> np.ndarray:
    """The search's closure bits (:func:`~ngnrmm_map.routes.search.least_time` ``open_``):
    bit k where the fraction of samples GO in band k is at least ``p_min``, bit 8 + k where the
    fraction GO in bands k and k + 1 both is (NaN: closed)."""
    bits = np.zeros(p_band.shape[1:], np.uint16)
    with np.errstate(invalid="ignore"):
        for k in range(N_HEADINGS):
            bits |= (p_band[k] >= p_min).astype(np.uint16) << np.uint16(heading_class(k, False))
            bits |= (p_pair[k] >= p_min).astype(np.uint16) << np.uint16(heading_class(k, True))
    return bits


def speeds_from_rows(rows_kph: np.ndarray) -> np.ndarray:
    """Band-major km/h rows (8, H, W) as the search's (H, W, 8) float32 m/s, 0 where NaN or <= 0
    (the conversion :func:`~ngnrmm_map.routes.speeds.load_speeds` makes)."""
    from .search import kph_block_to_ms

    block = np.ascontiguousarray(rows_kph, np.float32)
    out = np.empty(block.shape[1:] + (block.shape[0],), np.float32)
    kph_block_to_ms(block, out, np.float32(-9999.0))
    return out


def move_cells(path, moves: Moves):
    """The moves of a path of cells [(row, col)] (consecutive cells one move apart): a list of
    (move index, (row, col) of its start, of its end, [the corner cells the rule checks])."""
    index = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(moves.dr, moves.dc))}
    out = []
    for (r0, c0), (r1, c1) in zip(path[:-1], path[1:]):
        k = index.get((r1 - r0, c1 - c0))
        if k is None:
            raise ValueError(f"cells ({r0}, {c0}) and ({r1}, {c1}) of the path are not one move apart")
        sides = [(r0 + int(moves.side[k, j, 0]), c0 + int(moves.side[k, j, 1])) for j in range(int(moves.nside[k]))]
        out.append((k, (r0, c0), (r1, c1), sides))
    return out


def route_cells(path, moves: Moves) -> list:
    """The distinct cells a path's moves read (its cells and their corner cells), in order."""
    seen: dict = {}
    for _, a, b, sides in move_cells(path, moves):
        for cell in (a, b, *sides):
            seen.setdefault(cell, None)
    if not seen and path:
        seen[tuple(path[0])] = None
    return list(seen)


def route_distribution(path, moves: Moves, samples: np.ndarray, where: dict) -> np.ndarray:
    """The path's time [s] in each sample (float64 (samples,)), infinite where one of its moves is
    NOGO in that sample. ``samples`` from :func:`cell_samples`, ``where`` (row, col) -> its column."""
    N = samples.shape[0]
    t = np.zeros(N)
    ok = np.ones(N, bool)
    for k, a, b, sides in move_cells(path, moves):
        lo, hi, wlo, whi = int(moves.lo[k]), int(moves.hi[k]), float(moves.wlo[k]), float(moves.whi[k])

        def speed(cell):
            s = samples[:, :, where[cell]]
            v = wlo * np.nan_to_num(s[:, lo]) + whi * np.nan_to_num(s[:, hi])
            blocked = (wlo > 0) & ~(s[:, lo] > 0) | (whi > 0) & ~(s[:, hi] > 0)
            return np.where(blocked, 0.0, v)

        va, vb = speed(a), speed(b)
        good = (va > 0) & (vb > 0)
        for c in sides:
            good &= speed(c) > 0
        ok &= good
        with np.errstate(divide="ignore"):
            t += 0.5 * float(moves.length[k]) * (1.0 / np.where(good, va, 1.0) + 1.0 / np.where(good, vb, 1.0))
    return np.where(ok, t, np.inf)


def summary(times: np.ndarray) -> dict:
    """``p_passable`` (the fraction of samples with a finite time) and the times' 50th and 90th
    percentiles (numpy's default; None where the percentile falls among impassable samples)."""
    with np.errstate(invalid="ignore"):
        p50, p90 = (float(v) for v in np.percentile(times, [50, 90]))
    return {"p_passable": float(np.isfinite(times).mean()),
            "time_p50_s": p50 if np.isfinite(p50) else None,
            "time_p90_s": p90 if np.isfinite(p90) else None,
            "samples": int(times.size)}
