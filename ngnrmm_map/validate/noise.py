"""Measurement noise per quantity, and whether the baseline's residuals exceed it.

``none`` ("the model stands") is a claim about noise: it needs the residuals to be consistent
with the measurement error. The error of each measured quantity comes from, in this order:

1. a column ``<quantity>_sd`` (one standard deviation per row, in the quantity's unit);
2. ``--noise QUANTITY=SD`` (one value for every row);
3. replicates: rows whose conditions are identical (every column but the measured ones, their
   ``_sd`` columns and the identifiers ``test_id``, ``group``, ``trial``, ``run``, ``repeat``):
   the pooled within-replicate standard deviation, with at least ``MIN_REPLICATE_DOF`` degrees of
   freedom;
4. failing these, the assumption :data:`ASSUMED_NOISE`, stated as such in the result.

The baseline's misfit is the chi-square S = sum(((predicted - measured) / sd)^2) over the rows
of a quantity, against its number of rows (the baseline fits no parameter to these data):
p = P(chi2_n >= S). A quantity exceeds the noise when p < ``ALPHA`` / (number of quantities)
(Bonferroni), or, where the noise is only assumed, when its R^2 is negative (the model is worse
than the quantity's mean, whatever the noise).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from ..errors import InputError
from ..table_io import _at

#: assumed noise where none is declared or estimated: quantity -> (fraction of |measured|,
#: absolute floor in the quantity's unit, fraction of the normal load (drawbar pull)); the sd of
#: a row is the largest of the three. Typical single-wheel and vehicle test repeatability, an
#: assumption the result states, not a measured value.
ASSUMED_NOISE = {
    "sinkage_m": (0.05, 0.001, 0.0),
    "drawbar_pull_N": (0.0, 0.0, 0.02),
    "dp_coef": (0.0, 0.02, 0.0),
    "motion_resistance_coef": (0.0, 0.005, 0.0),
    "torque_Nm": (0.05, 0.0, 0.0),
    "speed_kph": (0.05, 0.1, 0.0),
    "max_slope_pct": (0.0, 2.0, 0.0),
}
#: degrees of freedom the replicates of a quantity need before they estimate its noise
MIN_REPLICATE_DOF = 3
SD_SUFFIX = "_sd"


def parse_noise(text: str | None, quantities=tuple(ASSUMED_NOISE)) -> dict:
    """``"sinkage_m=0.0005,drawbar_pull_N=2"`` -> {quantity: sd}; InputError naming the item."""
    out: dict[str, float] = {}
    for item in (text or "").split(","):
        item = item.strip()
        if not item:
            continue
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq or name not in quantities:
            raise InputError(f"'{item}' is not QUANTITY=SD with a measured quantity "
                             f"({', '.join(quantities)})", layer="--noise")
        try:
            sd = float(value)
        except ValueError:
            sd = float("nan")
        if not (np.isfinite(sd) and sd > 0):
            raise InputError(f"'{item}': the standard deviation must be a positive number "
                             f"(in the quantity's unit)", layer="--noise")
        out[name] = sd
    return out


def condition_columns(df: pd.DataFrame, measured=(), ids=()) -> list:
    """The columns that set a row's conditions: all but the measured quantities, their ``_sd``
    columns and the identifiers."""
    skip = set(measured) | {q + SD_SUFFIX for q in measured} | set(ids)
    return [c for c in df.columns if c not in skip and not c.startswith("_")]


def replicate_sd(df: pd.DataFrame, values: np.ndarray, conditions: list):
    """Pooled within-replicate sd of ``values`` over sets of rows with identical ``conditions``,
    and its degrees of freedom; (nan, 0) without replicates."""
    ok = np.isfinite(values)
    if not conditions or ok.sum() < 2:
        return float("nan"), 0
    key = df.loc[ok, conditions].astype(str).agg("|".join, axis=1).to_numpy()
    v = values[ok]
    uniq, inv = np.unique(key, return_inverse=True)
    n = np.bincount(inv)
    mean = np.bincount(inv, weights=v) / n
    ss = float(np.sum((v - mean[inv]) ** 2))
    dof = int(np.sum(n - 1))
    return (float(np.sqrt(ss / dof)) if dof > 0 else float("nan")), dof


def noise_model(df: pd.DataFrame, measured: dict, baseline: dict, declared: dict | None = None,
                ids=(), source="table") -> dict:
    """Per quantity: ``sd`` (per row), ``source`` and a readable ``description``.

    InputError when a ``<quantity>_sd`` column holds a value that is not a positive number on a
    row where the quantity is measured.
    """
    declared = declared or {}
    conds = condition_columns(df, measured, ids)
    out = {}
    for q, m in measured.items():
        if q == "go":
            continue
        n = len(m)
        col = q + SD_SUFFIX
        if col in df.columns:
            sd = pd.to_numeric(df[col], errors="coerce").to_numpy(float)
            bad = np.isfinite(m) & ~(np.isfinite(sd) & (sd > 0))
            if bad.any():
                raise InputError(f"the standard deviation of {q} must be a positive number wherever {q} is "
                                 f"measured; not so at {_at(bad)}", path=source, layer=col)
            out[q] = {"sd": sd, "source": "declared", "description": f"declared per row (column {col})"}
            continue
        if q in declared:
            out[q] = {"sd": np.full(n, declared[q]), "source": "declared",
                      "description": f"declared: sd {declared[q]:.3g} (--noise)"}
            continue
        s, dof = replicate_sd(df, m, conds)
        if dof >= MIN_REPLICATE_DOF and s > 0:
            out[q] = {"sd": np.full(n, s), "source": "replicates",
                      "description": f"estimated from replicates: sd {s:.3g} ({dof} degrees of freedom)"}
            continue
        rel, floor, per_load = ASSUMED_NOISE.get(q, (0.05, 0.0, 0.0))
        load = np.asarray(baseline.get("normal_load_N", np.full(n, np.nan)), float)
        med = float(np.nanmedian(np.abs(m))) if np.isfinite(m).any() else 0.0
        sd = np.fmax.reduce([rel * np.abs(m), np.full(n, max(floor, 0.1 * rel * med)),
                             per_load * np.nan_to_num(load, nan=0.0)])
        parts = [f"{100 * rel:g} % of the value" if rel else "", f"{floor:g}" if floor else "",
                 f"{100 * per_load:g} % of the normal load" if per_load else ""]
        out[q] = {"sd": sd, "source": "assumed",
                  "description": "assumed (not declared, no replicates): sd the largest of "
                                 + ", ".join(p for p in parts if p)}
    return out


#: a soil carries a quantity's misfit when it holds at least this share of the chi-square ...
CONCENTRATED_SHARE = 0.5
#: ... at least this many times the other soils' chi-square per row
CONCENTRATED_RATIO = 2.0


def concentrated_in(contrib: np.ndarray, ok: np.ndarray, soils) -> dict | None:
    """The soil that carries a misfit: {soil, chi2, rows} of the soil holding at least
    ``CONCENTRATED_SHARE`` of the chi-square ``contrib`` (per row, over the rows ``ok``) at
    ``CONCENTRATED_RATIO`` times the other soils' chi-square per row; None when no soil does, or
    with one soil (an effect confined to one soil class shows here before any term finds it)."""
    if soils is None:
        return None
    lab = np.asarray(soils).astype(str)
    uniq = sorted(set(lab[ok]))
    if len(uniq) < 2:
        return None
    total = float(np.sum(contrib[ok]))
    if total <= 0:
        return None
    best = max(uniq, key=lambda u: float(np.sum(contrib[ok & (lab == u)])))
    mine, rest = ok & (lab == best), ok & (lab != best)
    chi_b, chi_r = float(np.sum(contrib[mine])), float(np.sum(contrib[rest]))
    if chi_b < CONCENTRATED_SHARE * total or chi_b / mine.sum() < CONCENTRATED_RATIO * chi_r / max(rest.sum(), 1):
        return None
    # an explicit parameter set's label is its values joined by "|": written with " / " instead
    return {"soil": best.strip("|").replace("|", " / "), "chi2": chi_b, "rows": int(mine.sum())}


def misfit(measured: dict, predicted: dict, noise: dict, r2: dict, alpha: float, soils=None) -> dict:
    """Chi-square of ``predicted`` against ``measured`` per quantity, on the ``noise`` model.

    Returns {quantity: {chi2, dof, p_value, exceeds, source, description, worst_rows,
    worst_share, concentrated_in}}; ``exceeds`` as the module says (Bonferroni over the
    quantities; R^2 < 0 where the noise is assumed); ``concentrated_in`` for a quantity that
    exceeds the noise, the soil (of the per-row labels ``soils``,
    :func:`ngnrmm_map.validate.attribution.soil_ids`) that carries most of its misfit
    (:func:`concentrated_in`), else None.
    """
    out = {}
    nq = max(1, len(noise))
    for q, nz in noise.items():
        m, p, sd = measured[q], predicted[q], nz["sd"]
        ok = np.isfinite(m) & np.isfinite(p) & np.isfinite(sd) & (sd > 0)
        s = float(np.sum(((p[ok] - m[ok]) / sd[ok]) ** 2))
        dof = int(ok.sum())
        pv = float(stats.chi2.sf(s, dof)) if dof else 1.0
        neg = r2.get(q) is not None and r2[q] < 0
        exceeds = bool(pv < alpha / nq or (nz["source"] == "assumed" and neg))
        contrib = ((p - m) / np.where(ok, sd, np.nan)) ** 2
        worst = np.argsort(-np.nan_to_num(contrib, nan=-1.0))[:3]
        share = float(np.nansum(contrib[worst]) / s) if s > 0 else 0.0
        out[q] = {"chi2": s, "dof": dof, "p_value": pv, "exceeds": exceeds, "source": nz["source"],
                  "description": nz["description"], "worst_rows": [int(i) + 1 for i in worst if ok[i]],
                  "worst_share": share,
                  "concentrated_in": concentrated_in(np.nan_to_num(contrib), ok, soils) if exceeds else None}
    return out


def misfit_text(mf: dict) -> str:
    """One sentence on the quantities whose baseline residuals exceed the noise."""
    parts = []
    for q, v in mf.items():
        if v["exceeds"]:
            c = v.get("concentrated_in")
            where = f"; most of it in soil {c['soil']}: chi2 {c['chi2']:.4g} on {c['rows']} rows" if c else ""
            parts.append(f"{q}: chi2 {v['chi2']:.4g} on {v['dof']} rows (p = {v['p_value']:.2g}; noise "
                         f"{v['description']}{where})")
    return "; ".join(parts)
