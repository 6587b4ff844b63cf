"""The assimilation's analysis: logs on the map's cells, segments, offsets, class test, kriging,
leave-one-drive-out scores. No output is written here (:mod:`.folder` writes the new run)."""

from __future__ import annotations

import logging
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
import pandas as pd

from .. import codes
from ..errors import InputError
from .inversion import OFFSETS, THREADS, Forward, SampleCells, class_misfit, identify_segments, misfit, offset_posterior
from .logs import Samples
from .segments import MIN_SAMPLES, segment_ids, segment_table
from ..moisture_draws import ALL_SOIL
from .spatial import Variogram, class_kriging, fit_variogram

log = logging.getLogger(__name__)

#: significance of a correction: |mean| >= this many posterior standard deviations
SIGNIFICANT_Z = 2.0
#: the class test's level: a polygon's misfit above the chi-square quantile of this probability
#: (degrees of freedom: its segments) rejects its class
CLASS_TEST_P = 0.999
#: level of the test that a class's offsets depart from 0 at all (chi-square of mean/sd over its
#: segments), Bonferroni-divided over the classes with segments
STRUCTURE_TEST_P = 0.01
#: most segments of a polygon the other classes are tried on
CLASS_TEST_MAX_SEGMENTS = 40
#: the fitted variogram's length scale is tried at these fractions too, in turn: a shorter one is
#: kept while each step predicts the held-out drives better by ACROSS_CLASSES_GAIN or more (the
#: variogram of one patch rises to the largest lag, so its fit often sits at the bound)
LENGTH_FRACTIONS = (0.5, 0.25, 0.125, 0.0625)
#: most drives held out, one at a time, to choose the model and its length scale (evenly chosen;
#: the chosen model's scores are then of every drive)
SELECT_DRIVES = 8
#: the spatial models: one kriging per soil class, or one over every class
MODES = ("class", "pooled")
#: how much better (relative leave-one-drive-out score) the model over every class must predict
#: the held-out drives for a correction to cross the classes' boundaries
ACROSS_CLASSES_GAIN = 0.05
#: fewest segments a polygon needs for the class test
CLASS_TEST_MIN_SEGMENTS = 3
SOIL_CODES = tuple(range(1, len(codes.USCS_CLASSES) + 1))


@dataclass
class MapState:
    """The map's layers at the samples' cells and the grid they come from."""

    row: np.ndarray
    col: np.ndarray
    cls: np.ndarray
    polygon: np.ndarray
    moisture: np.ndarray
    density: np.ndarray
    temperature: np.ndarray
    layer_depth: np.ndarray
    elevation: np.ndarray


@dataclass
class Analysis:
    """What the logs say about the map: the segments (one row each, every attribute of
    ``drives.gpkg``), the samples' cells, the variogram, the kriging of each class, the class
    verdicts of the polygons, the leave-one-drive-out scores and the counts."""

    segments: pd.DataFrame
    cells: SampleCells
    variogram: Variogram
    kriging: dict
    polygons: list
    lodo: dict
    counts: dict
    sample_sd: dict
    sample_xy: tuple = ()


def locate(samples: Samples, grid):
    """(row, col, inside) of the samples on ``grid``."""
    t = grid.transform                      # north-up (the target grid's rule)
    c = np.floor((samples.x - t.c) / t.a)
    r = np.floor((samples.y - t.f) / t.e)
    inside = (r >= 0) & (r < grid.height) & (c >= 0) & (c < grid.width) & np.isfinite(r) & np.isfinite(c)
    return np.where(inside, r, 0).astype(np.int64), np.where(inside, c, 0).astype(np.int64), inside


def state_at(layers: dict, polygons, row, col) -> MapState:
    """The layers' values at the cells (dask arrays: only the chunks holding a sample are read;
    a layer given as an array is indexed)."""
    import dask

    names = ("uscs", "moisture", "density", "temperature", "layer_depth", "dem")

    def at(a):
        return a.vindex[row, col] if hasattr(a, "vindex") else np.asarray(a)[row, col]
    got = dask.compute(*(at(layers[n]) for n in names), at(polygons))
    cls, w, rho, t, d, z, poly = (np.asarray(v) for v in got)
    return MapState(row, col, cls.astype(np.uint8), poly.astype(np.int64), w.astype(float), rho.astype(float),
                    t.astype(float), d.astype(float), z.astype(float))


def _interp_offsets(table, offset):
    """Linear interpolation of (offsets, segments) ``table`` at each segment's ``offset``."""
    o = np.clip(offset, OFFSETS[0], OFFSETS[-1])
    j = np.clip(np.searchsorted(OFFSETS, o) - 1, 0, len(OFFSETS) - 2)
    f = (o - OFFSETS[j]) / (OFFSETS[j + 1] - OFFSETS[j])
    s = np.arange(table.shape[1])
    return table[j, s] * (1 - f) + table[j + 1, s] * f


def krige_classes(vg: Variogram, segs: pd.DataFrame, still=frozenset()) -> dict:
    """A :class:`~.spatial.ClassKriging` per class code from the segments that enter the kriging
    (the classes ``still`` keep mean 0: their data show no correction)."""
    out = {}
    use = segs[segs["in_kriging"]]
    for c, g in use.groupby("unit"):
        k = class_kriging(vg, g["x"].to_numpy(), g["y"].to_numpy(), g["offset_mean"].to_numpy(),
                          g["offset_sd"].to_numpy() ** 2)
        if k is not None:
            k.zero_mean = int(c) in still
            out[int(c)] = k
    return out


def predict_offsets(kriging: dict, vg: Variogram, segs: pd.DataFrame):
    """Kriged offset mean and sd at the segments (0 and the prior sd where their class has none)."""
    mean = np.zeros(len(segs))
    var = np.full(len(segs), vg.sill)
    for c, k in kriging.items():
        sel = (segs["unit"] == c).to_numpy()
        if sel.any():
            m, v = k(segs["x"].to_numpy()[sel], segs["y"].to_numpy()[sel])
            mean[sel], var[sel] = m, v
    return mean, np.sqrt(np.maximum(var, 0.0))


def analyse(samples: Samples, grid, layers: dict, polygons, forward: Forward, running_gear, *, segment_m: float,
            range_m: float | None, frozen_below_c: float, source_names=None) -> Analysis:
    """The analysis of the logs' ``samples`` (in the grid's CRS) on the map's ``layers``."""
    counts: dict[str, Any] = {"samples_read": int(len(samples) + sum(samples.dropped.values()))}
    row, col, inside = locate(samples, grid)
    s = samples.take(inside, "outside the grid")
    st = state_at(layers, polygons, row[inside], col[inside])
    soil = np.isin(st.cls, SOIL_CODES)
    keep = soil & np.isfinite(st.moisture) & np.isfinite(st.density) & np.isfinite(st.temperature) \
        & np.isfinite(st.layer_depth) & np.isfinite(st.elevation)
    s = s.take(soil, "on a non-soil class or soil nodata (water, rock, urban, no class)")
    st = _sub(st, soil)
    keep = keep[soil]
    s = s.take(keep, "a map input is nodata at the sample")
    st = _sub(st, keep)
    warm = st.temperature >= frozen_below_c
    s = s.take(warm, f"frozen soil (temperature below {frozen_below_c} degC: a firm surface)")
    st = _sub(st, warm)
    if len(s) == 0:
        raise InputError("no usable sample is left in the logs: " + "; ".join(
            f"{v} {k}" for k, v in s.dropped.items()), path=", ".join(map(str, source_names or [])), layer="logs")
    unit = st.cls.astype(np.int64) * 2**32 + st.polygon
    seg = segment_ids(s.drive, s.x, s.y, unit, segment_m)
    segs = segment_table(seg, s.x, s.y, s.drive, st.cls, st.polygon, s.rut, s.tractive, s.net, s.grade,
                         st.elevation)
    short = ~np.isin(seg, segs.index.to_numpy())
    s = s.take(~short, f"in a segment of fewer than {MIN_SAMPLES} samples")
    st = _sub(st, ~short)
    seg = seg[~short]
    # segment numbers 0 .. n-1 in table order
    renum = pd.Series(np.arange(len(segs)), index=segs.index)
    seg = renum.reindex(seg).to_numpy()
    segs = segs.reset_index(drop=True)
    counts["samples_used"] = int(len(s))
    counts["dropped"] = dict(s.dropped)
    counts["segments"] = int(len(segs))
    counts["drives"] = int(segs["drive"].nunique())
    cells = SampleCells(st.cls, st.moisture, st.density, st.temperature, st.layer_depth, seg)

    z_t, mu_t = forward.predict(cells, OFFSETS)
    mean, sd, _, cmin = offset_posterior(misfit(z_t, mu_t, segs))
    j0 = int(np.argmin(np.abs(OFFSETS)))
    segs["prior_mu_soil"], segs["prior_rut_depth_m"] = mu_t[j0], z_t[j0]
    segs["residual_mu_soil"] = segs["mu_soil"] - segs["prior_mu_soil"]
    segs["residual_rut_depth_m"] = segs["rut_depth_m"] - segs["prior_rut_depth_m"]
    segs["offset_mean"], segs["offset_sd"], segs["chi2_min"] = mean, sd, cmin
    for k, v in identify_segments(segs, running_gear).items():
        segs[k] = v

    polygons_out = class_test(forward, cells, segs)
    wrong = {p["polygon"] for p in polygons_out if p["verdict"] == "wrong class"}
    segs["in_kriging"] = ~segs["polygon"].isin(wrong) & np.isfinite(segs["offset_mean"])
    use = segs[segs["in_kriging"]]
    x0, y0, x1, y1 = grid.bounds
    fit = dict(max_lag=float(np.hypot(x1 - x0, y1 - y0)) / 3.0, min_lag=max(segment_m, max(grid.res)), range_m=range_m)
    xy = (use["x"].to_numpy(), use["y"].to_numpy(), use["offset_mean"].to_numpy(), use["offset_sd"].to_numpy() ** 2)
    all_drives = list(dict.fromkeys(segs["drive"]))
    pick = (None if len(all_drives) <= SELECT_DRIVES else
            [all_drives[i] for i in np.unique(np.linspace(0, len(all_drives) - 1, SELECT_DRIVES).astype(int))])
    models = {}
    for mode in MODES:
        segs["unit"] = segs["uscs"].astype(np.int64) if mode == "class" else ALL_SOIL
        vg_m = fit_variogram(*xy, segs.loc[use.index, "unit"].to_numpy(), **fit)
        best = spatial_model(vg_m, segs, mu_t, z_t, pick)
        tried = {round(vg_m.len_scale, 1): best["lodo"]["pooled"]["score"]}
        # shorter while each halving predicts the held-out drives better by ACROSS_CLASSES_GAIN or more
        for f in (LENGTH_FRACTIONS if range_m is None else ()):
            nxt = spatial_model(replace(vg_m, len_scale=f * vg_m.len_scale,
                                        fit=f"{vg_m.fit}, length scale x {f} by leave-one-drive-out"), segs, mu_t, z_t,
                                pick)
            tried[round(nxt["variogram"].len_scale, 1)] = nxt["lodo"]["pooled"]["score"]
            if not _better(nxt, best):
                break
            best = nxt
        best["lodo"]["length_scales_tried"] = tried
        models[mode] = best
    score = {m: models[m]["lodo"]["pooled"]["score"] for m in MODES}
    # a correction crosses the classes' boundaries only when the data say so
    mode = "pooled" if _better(models["pooled"], models["class"]) else "class"
    chosen = models[mode]
    segs["unit"] = segs["uscs"].astype(np.int64) if mode == "class" else ALL_SOIL
    if pick is not None:                  # the choice was scored on a subset: every drive for the report
        tried_lengths = chosen["lodo"].get("length_scales_tried")
        chosen = spatial_model(chosen["variogram"], segs, mu_t, z_t)
        chosen["lodo"]["length_scales_tried"] = tried_lengths
        chosen["lodo"]["chosen_on_drives"] = pick
    for k, v in chosen["columns"].items():
        segs[k] = v
    vg, kriging, departs, lodo = chosen["variogram"], chosen["kriging"], chosen["departs"], chosen["lodo"]
    lodo["mode"] = mode
    lodo["scores_by_mode"] = score
    counts["units"] = {("all soil classes" if c == ALL_SOIL else codes.USCS_CLASSES[c - 1]): t
                       for c, t in departs.items()}
    return Analysis(segs, cells, vg, kriging, polygons_out, lodo, counts, segs.attrs.get("sample_sd", {}),
                    (s.x, s.y))


def _better(a: dict, b: dict) -> bool:
    """Whether model ``a`` predicts the held-out drives better than ``b`` by ACROSS_CLASSES_GAIN."""
    sa, sb = a["lodo"]["pooled"]["score"], b["lodo"]["pooled"]["score"]
    return sa is not None and sb is not None and sa < (1.0 - ACROSS_CLASSES_GAIN) * sb


def spatial_model(vg: Variogram, segs: pd.DataFrame, mu_t, z_t, drives=None) -> dict:
    """The kriging of the segments' offsets by ``segs["unit"]`` (a class, or :data:`ALL_SOIL`),
    the structure test, the corrected and kriged columns and the leave-one-drive-out scores
    (``drives``: of those drives only)."""
    departs = structure_test(segs)
    still = frozenset(c for c, t in departs.items() if not t["departs"])
    kriging = krige_classes(vg, segs, still)
    km, ksd = predict_offsets(kriging, vg, segs)
    cols = {"corr_offset_mean": km, "corr_offset_sd": ksd, "corrected_mu_soil": _interp_offsets(mu_t, km),
            "corrected_rut_depth_m": _interp_offsets(z_t, km)}
    lodo, lodo_cols = leave_one_drive_out(vg, segs, mu_t, z_t, still, drives)
    return {"variogram": vg, "kriging": kriging, "departs": departs, "lodo": lodo, "columns": {**cols, **lodo_cols}}


def structure_test(segs: pd.DataFrame) -> dict:
    """Per class code: do its segments' offsets depart from 0 beyond their errors? chi2 = sum of
    (mean / sd)^2 over its kriged segments against its count (Bonferroni over the classes). A
    class that does not gets no correction (its kriging keeps the variance, mean 0)."""
    from scipy.stats import chi2 as chi2_dist

    use = segs[segs["in_kriging"]]
    groups = list(use.groupby("unit"))
    level = STRUCTURE_TEST_P / max(len(groups), 1)
    out = {}
    for c, g in groups:
        stat = float(((g["offset_mean"] / g["offset_sd"]) ** 2).sum())
        p = float(chi2_dist.sf(stat, len(g)))
        out[int(c)] = {"segments": int(len(g)), "chi2": round(stat, 2), "p_value": p, "level": level,
                       "departs": bool(p < level)}
    return out


def _sub(st: MapState, keep) -> MapState:
    return MapState(*(getattr(st, f.name)[keep] for f in fields(MapState)))


def class_test(forward: Forward, cells: SampleCells, segs: pd.DataFrame) -> list:
    """Per soil polygon with segments: its class's misfit at the best offset of each segment, and,
    where that rejects the class, the database class that fits best (``verdict``: consistent |
    wrong class | unexplained).

    A rejected polygon is tested on at most :data:`CLASS_TEST_MAX_SEGMENTS` of its segments
    (evenly spread along their order) against the other classes, all rejected polygons in one
    model call per class; the limit is the chi-square quantile for the segments tested."""
    from scipy.stats import chi2 as chi2_dist

    out, rejected = [], []
    for (poly, c), g in segs.groupby(["polygon", "uscs"]):
        n = len(g)
        fit = float(np.nansum(g["chi2_min"]))
        row = {"polygon": int(poly), "uscs": codes.USCS_CLASSES[int(c) - 1], "segments": n,
               "chi2_labelled": round(fit, 2), "chi2_limit": None, "verdict": "too few segments",
               "best_class": None, "chi2_best": None,
               "offset_mean_pct": round(float(np.average(g["offset_mean"], weights=1 / g["offset_sd"] ** 2)), 3)}
        if n >= CLASS_TEST_MIN_SEGMENTS:
            limit = float(chi2_dist.ppf(CLASS_TEST_P, n))
            row["chi2_limit"] = round(limit, 2)
            row["verdict"] = "consistent"
            if fit > limit:
                take = g.index.to_numpy()[np.unique(np.linspace(0, n - 1, min(n, CLASS_TEST_MAX_SEGMENTS)).astype(int))]
                rejected.append((row, int(c), take))
        out.append(row)
    if not rejected:
        return out
    # every rejected polygon's tested segments, renumbered 0 .. k-1, in one set of cells
    tested = np.concatenate([t for _, _, t in rejected])
    renum = np.full(len(segs), -1)
    renum[tested] = np.arange(len(tested))
    mask = renum[cells.seg] >= 0
    sub = cells.subset(mask)
    sub = SampleCells(sub.cls, sub.moisture, sub.density, sub.temperature, sub.layer_depth, renum[sub.seg])
    table = segs.loc[tested].reset_index(drop=True)
    alt = class_misfit(forward, sub, table, SOIL_CODES, per_segment=True)
    start = 0
    for row, c, take in rejected:
        k = len(take)
        sl = slice(start, start + k)
        start += k
        limit = float(chi2_dist.ppf(CLASS_TEST_P, k))
        own = float(alt[c][sl].sum())
        others = {b: float(v[sl].sum()) for b, v in alt.items() if b != c}
        best = min(others, key=lambda b: others[b])
        row.update(tested_segments=k, chi2_labelled_tested=round(own, 2), chi2_limit_tested=round(limit, 2),
                   best_class=codes.USCS_CLASSES[best - 1], chi2_best=round(others[best], 2))
        row["verdict"] = "wrong class" if others[best] <= limit else "unexplained"
    return out


def leave_one_drive_out(vg: Variogram, segs: pd.DataFrame, mu_t, z_t, still=frozenset(),
                        only=None) -> tuple[dict, dict]:
    """Each drive's segments predicted from the other drives (the same variogram; the model at
    the kriged offset, as the prior's prediction is the model at offset 0): the prior's and
    the corrected RMSE of mu_soil and rut depth against the observed segment means, per drive and
    pooled; the per-segment predictions go into ``segs`` (``lodo_*``)."""
    lodo_mu = np.full(len(segs), np.nan)
    lodo_z = np.full(len(segs), np.nan)
    lodo_off = np.full(len(segs), np.nan)
    drives = list(dict.fromkeys(segs["drive"])) if only is None else list(only)
    per = []

    def held_out(d):
        held = (segs["drive"] == d).to_numpy()
        # the kriging of the units the held-out drive crosses, from the other drives' segments
        others = segs[segs["unit"].isin(segs.loc[held, "unit"].unique())].copy()
        others["in_kriging"] = others["in_kriging"] & (others["drive"] != d)
        kr = krige_classes(vg, others, still)
        m, _ = predict_offsets(kr, vg, segs[held])
        return held, m

    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(THREADS) as ex:           # GSTools' solves release the GIL in LAPACK
        results = list(ex.map(held_out, drives))
    for held, m in results:
        lodo_off[held] = m
        idx = np.flatnonzero(held)
        lodo_mu[held] = _interp_offsets(mu_t[:, idx], m)
        lodo_z[held] = _interp_offsets(z_t[:, idx], m)
    cols = {"lodo_offset": lodo_off, "lodo_mu_soil": lodo_mu, "lodo_rut_depth_m": lodo_z}
    segs = segs.assign(**cols)
    segs = segs[segs["drive"].isin(drives)]            # the held-out drives' segments

    def rmse(a, b):
        return float(np.sqrt(np.mean((a - b) ** 2))) if len(a) else None

    for d in drives:
        g = segs[segs["drive"] == d]
        per.append({"drive": d, "segments": int(len(g)),
                    "rmse_mu_soil_prior": rmse(g["mu_soil"], g["prior_mu_soil"]),
                    "rmse_mu_soil_corrected": rmse(g["mu_soil"], g["lodo_mu_soil"]),
                    "rmse_rut_depth_m_prior": rmse(g["rut_depth_m"], g["prior_rut_depth_m"]),
                    "rmse_rut_depth_m_corrected": rmse(g["rut_depth_m"], g["lodo_rut_depth_m"])})
    pooled = {"rmse_mu_soil_prior": rmse(segs["mu_soil"], segs["prior_mu_soil"]),
              "rmse_mu_soil_corrected": rmse(segs["mu_soil"], segs["lodo_mu_soil"]),
              "rmse_rut_depth_m_prior": rmse(segs["rut_depth_m"], segs["prior_rut_depth_m"]),
              "rmse_rut_depth_m_corrected": rmse(segs["rut_depth_m"], segs["lodo_rut_depth_m"])}
    for q in ("mu_soil", "rut_depth_m"):
        p, c = pooled[f"rmse_{q}_prior"], pooled[f"rmse_{q}_corrected"]
        pooled[f"gain_{q}"] = (1.0 - c / p) if p else None
    e = (((segs["mu_soil"] - segs["lodo_mu_soil"]) / segs["mu_soil_se"]) ** 2
         + ((segs["rut_depth_m"] - segs["lodo_rut_depth_m"]) / segs["rut_depth_se_m"]) ** 2)
    pooled["score"] = float(np.sqrt(np.nanmean(e) / 2.0)) if len(segs) else None
    return {"method": "each drive's segments predicted by kriging the other drives' offsets (same variogram), "
                      "scored against the observed segment means; score: RMS of the residuals in standard "
                      "errors", "pooled": pooled, "drives": per}, cols
