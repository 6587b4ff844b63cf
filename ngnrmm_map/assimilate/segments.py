"""Path-average segments of drives (pure functions of arrays, no I/O).

A drive is cut into segments of ``segment_m`` metres of path (the briefing's "Path Average
Values"); a segment also ends where the soil class or polygon under the vehicle changes, and
where consecutive samples are further apart than ``segment_m`` (a gap in the log). A segment
keeps its samples' mean rut depth and mean motion resistance; the grade is removed from a
resistance measured as wheel power, from the samples' ``grade_pct`` where logged, else from the
DEM as the segment's rise over its path length (its path-average grade).

The segment means carry the standard error of the mean, from the within-segment scatter of every
segment pooled (the log's noise, per sample), plus a floor for what averaging cannot remove
(:data:`FLOOR_MU`, :data:`FLOOR_RUT_M`, :data:`FLOOR_RUT_REL`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

#: fewest samples a segment keeps
MIN_SAMPLES = 2
#: standard-error floors of a segment mean: motion-resistance coefficient [-], rut depth [m] and
#: the rut depth's relative part [-] (reading error of a rut profile, model error of the static
#: sinkage as a rut)
FLOOR_MU = 0.003
FLOOR_RUT_M = 0.0015
FLOOR_RUT_REL = 0.02


def segment_ids(drive, x, y, unit, segment_m: float) -> np.ndarray:
    """Segment number per sample (samples in drive and time order): breaks at a new drive, a new
    ``unit`` (the soil class and polygon under the sample), every ``segment_m`` of path, and a
    step longer than ``segment_m``."""
    n = len(x)
    if n == 0:
        return np.zeros(0, np.int64)
    step = np.hypot(np.diff(x), np.diff(y))
    new = np.ones(n, bool)
    same_drive = drive[1:] == drive[:-1]
    new[1:] = ~same_drive | (unit[1:] != unit[:-1]) | (step > segment_m)
    run = np.cumsum(new) - 1                      # runs without a break
    # within a run, a new segment every segment_m of path
    dist = np.concatenate([[0.0], np.cumsum(step)])
    start = dist[np.flatnonzero(new)][run]
    bucket = np.floor((dist - start) / segment_m).astype(np.int64)
    key = run * (n + 1) + bucket
    return pd.factorize(key)[0].astype(np.int64)


def pooled_sd(values, seg) -> float:
    """The per-sample standard deviation pooled over segments (within-segment scatter)."""
    df = pd.DataFrame({"v": values, "s": seg})
    g = df.groupby("s")["v"]
    dev = df["v"] - g.transform("mean")
    dof = len(df) - g.ngroups
    return float(np.sqrt((dev ** 2).sum() / dof)) if dof > 0 else float("nan")


def segment_table(seg, x, y, drive, unit_cls, unit_poly, rut, tractive, net, grade_pct, elev) -> pd.DataFrame:
    """One row per segment: ``drive``, ``uscs`` (code), ``polygon``, ``n_samples``, ``length_m``,
    ``x``, ``y`` (mean position), ``x0, y0, x1, y1`` (ends), ``grade_pct``, ``mu_soil``,
    ``rut_depth_m`` and their standard errors ``mu_soil_se``, ``rut_depth_se_m``; segments of
    fewer than :data:`MIN_SAMPLES` samples are left out.

    ``grade_pct`` per sample (NaN: from ``elev``, the DEM at the sample [m]); ``net`` True where
    ``tractive`` is the soil's coefficient already, False where the grade is removed from it.
    """
    df = pd.DataFrame({"seg": seg, "x": x, "y": y, "drive": drive, "uscs": unit_cls, "polygon": unit_poly,
                       "rut": rut, "tr": tractive, "net": net, "g": grade_pct, "z": elev})
    step = np.zeros(len(df))
    same = np.r_[False, seg[1:] == seg[:-1]]
    step[1:] = np.hypot(np.diff(x), np.diff(y))
    df["step"] = np.where(same, step, 0.0)
    g = df.groupby("seg", sort=True)
    t = pd.DataFrame({
        "drive": g["drive"].first(), "uscs": g["uscs"].first(), "polygon": g["polygon"].first(),
        "n_samples": g.size(), "length_m": g["step"].sum(), "x": g["x"].mean(), "y": g["y"].mean(),
        "x0": g["x"].first(), "y0": g["y"].first(), "x1": g["x"].last(), "y1": g["y"].last(),
    })
    logged = g["g"].mean()
    rise = g["z"].last() - g["z"].first()
    with np.errstate(divide="ignore", invalid="ignore"):
        dem_grade = np.where(t["length_m"] > 0, 100.0 * rise / t["length_m"], 0.0)
    t["grade_pct"] = np.where(g["g"].count() == t["n_samples"], logged, dem_grade)
    t["grade_source"] = np.where(g["g"].count() == t["n_samples"], "log", "dem")
    gs = t["grade_pct"].reindex(df["seg"]).to_numpy()
    mu = df["tr"].to_numpy() - np.where(df["net"].to_numpy(), 0.0, gs / 100.0)
    df["mu"] = mu
    t["mu_soil"] = df.groupby("seg")["mu"].mean()
    t["rut_depth_m"] = g["rut"].mean()
    t["resistance"] = np.where(g["net"].all(), "mr_coef", np.where(~g["net"].any(), "wheel power", "mixed"))
    keep = t["n_samples"] >= MIN_SAMPLES
    kept = df["seg"].isin(t.index[keep]).to_numpy()
    s_mu = pooled_sd(mu[kept], df["seg"].to_numpy()[kept])
    s_z = pooled_sd(df["rut"].to_numpy()[kept], df["seg"].to_numpy()[kept])
    n = t["n_samples"].to_numpy(float)
    s_mu = 0.0 if not np.isfinite(s_mu) else s_mu
    s_z = 0.0 if not np.isfinite(s_z) else s_z
    t["mu_soil_se"] = np.sqrt(s_mu ** 2 / n + FLOOR_MU ** 2)
    t["rut_depth_se_m"] = np.sqrt(s_z ** 2 / n + FLOOR_RUT_M ** 2 + (FLOOR_RUT_REL * t["rut_depth_m"]) ** 2)
    t.attrs["sample_sd"] = {"mu_soil": s_mu, "rut_depth_m": s_z}
    return t[keep]
