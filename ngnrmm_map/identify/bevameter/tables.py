"""Table reduction: long plate and shear tables (a frame, as read from a file) to the JSON-ready
reductions of ``ngnrmm-map fit-bevameter``.

Units, methods and references as in :mod:`ngnrmm_map.identify.bevameter`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ...errors import InputError
from .bekker import PlateRun, fit_bekker
from .bernstein import fit_bernstein
from .core import MIN_POINTS, FitError, _pct, _spread
from .regimes import FAILURE_RULE, FLUFF_MIN_GAIN
from .shear import fit_shear


PLATE_COLUMNS = ("run", "sinkage_m", "pressure_kPa")
PLATE_SIZE_COLUMNS = ("plate_diameter_m", "plate_width_m")
PLATE_GROUP_COLUMNS = ("test_set", "group")
PLATE_BOUND_COLUMN = "pressure_bound_kPa"
SHEAR_COLUMNS = ("run", "normal_pressure_kPa", "shear_displacement_m", "shear_stress_kPa")


def _numeric(df, col, source, allow_empty=False):
    """A column of finite numbers; FitError naming the column and rows. Empty cells are an error,
    or NaN with ``allow_empty``."""
    from ...table_io import _at, numeric_column

    try:
        v = numeric_column(df, col, source, empty_hint="if not known" if allow_empty else None)
    except InputError as exc:
        raise FitError.from_input_error(exc) from None
    empty = np.isnan(v)
    if empty.any() and not allow_empty:
        raise FitError(f"empty cell at {_at(empty)}: every data row needs a number", path=source, column=col)
    return v


def _require(df, cols, source):
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise FitError(f"required column missing (the table has: {', '.join(map(str, df.columns))})",
                       path=source, column=missing[0])



@dataclass(frozen=True)
class _RunData:
    """One run of a plate table: its group, plate size [m], b [m] and curve (z [m], p [kPa],
    optional reading bound of p [kPa])."""

    run: str
    group: Optional[str]
    size_m: float
    b_m: float
    z_m: np.ndarray
    p_kPa: np.ndarray
    p_bound_kPa: Optional[np.ndarray]


def _plate_runs(df, source, size_col):
    """The runs of a plate table, in file order (FitError naming the file and column)."""
    z = _numeric(df, "sinkage_m", source)
    p = _numeric(df, "pressure_kPa", source)
    size = _numeric(df, size_col, source)
    length = (_numeric(df, "plate_length_m", source)
              if size_col == "plate_width_m" and "plate_length_m" in df.columns else None)
    bound = _numeric(df, PLATE_BOUND_COLUMN, source, allow_empty=True) if PLATE_BOUND_COLUMN in df.columns else None
    if not (size > 0).all():
        raise FitError("plate size must be > 0 m", path=source, column=size_col)
    if (z < 0).any():
        from ...table_io import _at

        raise FitError(f"{int((z < 0).sum())} negative sinkage(s) at {_at(z < 0)} (first: {z[z < 0][0]:g} m): a "
                       "plate cannot stand above the surface it is zeroed on; re-zero the run or remove the points",
                       path=source, column="sinkage_m")
    if not (p > 0).any():
        raise FitError("no positive pressures in the table", path=source, column="pressure_kPa")
    group_col = next((c for c in PLATE_GROUP_COLUMNS if c in df.columns), None)
    groups = df[group_col].astype(str).to_numpy() if group_col else None
    runs_col = df["run"].astype(str).to_numpy()
    out = []
    for run in dict.fromkeys(runs_col):
        sel = runs_col == run
        sz = np.unique(size[sel])
        if len(sz) != 1:
            raise FitError(f"run {run}: plate size changes within the run ({sz.tolist()})", path=source,
                           column=size_col)
        grp = None
        if groups is not None:
            g = list(dict.fromkeys(groups[sel]))
            if len(g) != 1:
                raise FitError(f"run {run} is in more than one group ({', '.join(g)})", path=source,
                               column=group_col)
            grp = g[0]
        if size_col == "plate_diameter_m":
            b = float(sz[0]) / 2.0
        else:
            b = float(sz[0]) if length is None else float(min(sz[0], np.unique(length[sel]).min()))
        out.append(_RunData(run, grp, float(sz[0]), b, z[sel], p[sel], None if bound is None else bound[sel]))
    return out, group_col


_RUN_VALUE_KEYS = ("bernstein_k_kPa_m_n", "bernstein_n", "rmse_kPa", "r_squared", "ci95_fit", "n_se", "z0_m",
                   "n_points", "pmax_kPa", "pmax_from", "z_max_m", "fluff", "failure", "inflection")


def _fit_run(rd, size_col, fluff, pmax_kPa, failure):
    """(JSON row, BernsteinFit or None, PlateRun or None) of one run; a run that cannot be fitted
    gets null values and its reason."""
    row = {"run": rd.run}
    if rd.group is not None:
        row["group"] = rd.group
    row.update({"plate_diameter_m": rd.size_m if size_col == "plate_diameter_m" else None,
                "plate_width_m": rd.size_m if size_col == "plate_width_m" else None, "b_m": rd.b_m})
    try:
        f = fit_bernstein(rd.z_m, rd.p_kPa, fluff=fluff, pmax_kPa=pmax_kPa, failure=failure,
                          p_bound_kPa=rd.p_bound_kPa)
    except FitError as exc:
        row.update({"fitted": False, "reason": exc.problem, **dict.fromkeys(_RUN_VALUE_KEYS)})
        return row, None, None
    cut = f.failure.get("cut")
    row.update({
        "fitted": True,
        "bernstein_k_kPa_m_n": f.k, "bernstein_n": f.n, "rmse_kPa": f.rmse_kPa, "r_squared": f.r_squared,
        "ci95_fit": f.ci95(), "n_se": f.n_se, "z0_m": f.z0_m, "n_points": f.n_points,
        "pmax_kPa": f.pmax_kPa,
        "pmax_from": (f"failure {f.failure['kind']} (the law is fitted up to it)" if cut else
                      "largest pressure of the fitted range"),
        "z_max_m": f.z_max_m, "fluff": f.fluff, "failure": f.failure, "inflection": f.inflection,
    })
    return row, f, PlateRun(run=rd.run, b_m=rd.b_m, z_m=rd.z_m[f.range_mask], p_kPa=rd.p_kPa[f.range_mask],
                            z0_m=f.z0_m)


def _run_summaries(rows, fits, fluff, failure, pmax_kPa):
    """File- or group-level records of the per-run decisions: fluff, failure, inflection."""
    done = [(r, f) for r, f in zip(rows, fits) if f is not None]
    rejected = {r["run"]: r["fluff"]["rejected"] for r, _ in done if r["fluff"].get("rejected")}
    flagged = {r["run"]: r["fluff"]["flag"] for r, _ in done if r["fluff"].get("flag")}
    failed = {r["run"]: {k: f.failure.get(k) for k in ("kind", "z_m", "p_kPa", "drop_fraction", "cut")}
              for r, f in done if f.failure.get("detected")}
    detected = [r["run"] for r, f in done if f.inflection.get("detected")]
    return {
        "runs_not_fitted": {r["run"]: r["reason"] for r in rows if not r["fitted"]},
        "fluff": {"mode": fluff, "runs_with_offset": sum(1 for _, f in done if f.z0_m > 0),
                  "z0_m": {r["run"]: r["z0_m"] for r, _ in done},
                  "rejected": rejected, "flagged": flagged,
                  "action": (f"offset z0 fitted per run and subtracted where it lowers the RMSE by >= "
                             f"{_pct(FLUFF_MIN_GAIN)}, unless loaded points below it contradict it, it sits at "
                             "the search bound or no unloaded point observes it (then rejected, "
                             "runs[].fluff.rejected)" if fluff == "auto" else
                             "offset fitted and subtracted in every run (objections flagged)" if fluff == "fit" else
                             "no offset fitted")},
        "failure": {"mode": failure, "rule": FAILURE_RULE, "runs_detected": failed,
                    "action": ("none detected" if not failed else
                               "laws fitted up to each run's failure point; its pressure is the run's pmax"
                               if failure == "cut" else "failures reported; laws fitted over every point")},
        "inflection": {"runs_detected": detected,
                       "action": ("none detected" if not detected else
                                  "main fits span both regimes; each detected run reports both branches "
                                  "(runs[].inflection.branches); pass --pmax to fit one regime")},
        "fit_range": {"pmax_limit_kPa": pmax_kPa, "failure": failure},
    }


def _reduce_runs(rows, fits, prepared, *, n_boot, seed, fluff, failure, pmax_kPa):
    """Spreads, the laws over plate sizes and the summaries of a set of runs (a file or a group)."""
    ok = [i for i, f in enumerate(fits) if f is not None]
    done = [fits[i] for i in ok]
    plates = [prepared[i] for i in ok]
    b_runs = np.array([q.b_m for q in plates])
    spread = []
    for b in np.unique(b_runs):
        idx = np.flatnonzero(b_runs == b)
        spread.append({"b_m": float(b), "runs": [plates[i].run for i in idx],
                       "bernstein_n": _spread([done[i].n for i in idx]),
                       "bernstein_k_kPa_m_n": _spread([done[i].k for i in idx]),
                       "rmse_kPa": _spread([done[i].rmse_kPa for i in idx])})
    out = {"runs": rows, "spread_by_size": spread,
           "spread_all_runs": {"bernstein_n": _spread([f.n for f in done]),
                               "bernstein_k_kPa_m_n": _spread([f.k for f in done])}}
    bek = fit_bekker(plates, n_boot=n_boot, seed=seed)
    for r in rows:
        for key, grp in (("rmse_bekker_kPa", "bekker"), ("rmse_reece_kPa", "reece"),
                         ("rmse_wong_keq_kPa", "wong_keq")):
            r[key] = bek[grp]["rmse_per_run_kPa"].get(r["run"])
    out.update(bek)
    out["bernstein_rmse_kPa"] = float(np.sqrt(sum(f.rmse_kPa ** 2 * f.n_points for f in done)
                                              / sum(f.n_points for f in done)))
    out["pmax_kPa"] = float(max(f.pmax_kPa for f in done))
    out["pmax_note"] = ("largest pressure in the fitted data (a run cut at its failure point contributes its "
                        "failure pressure); the laws must not be used above it"
                        + (f" (fit restricted to p <= {pmax_kPa} kPa)" if pmax_kPa is not None else ""))
    out.update(_run_summaries(rows, fits, fluff, failure, pmax_kPa))
    return out


#: Keys of a reduction that describe one soil (laws over plate sizes, spreads); in a file with
#: several groups they are given per group only.
_PER_SOIL_KEYS = ("spread_by_size", "spread_all_runs", "sizes", "bekker", "reece", "wong_keq",
                  "size_dependence", "bootstrap", "bernstein_rmse_kPa", "pmax_kPa", "pmax_common_kPa")


def reduce_plate_table(df, *, source=None, fluff: str = "auto", pmax_kPa: Optional[float] = None,
                       failure: str = "cut", n_boot: int = 2000, seed: int = 0, group=None) -> dict:
    """Reduce a long plate table (``run``, plate size, ``sinkage_m``, ``pressure_kPa``).

    The plate size is ``plate_diameter_m`` (circular plate, b = radius) or ``plate_width_m``
    (rectangular plate, b = the smaller of ``plate_width_m`` and ``plate_length_m`` if given),
    constant within a run. Rows of a run are taken in file order (the loading branch). An
    optional ``pressure_bound_kPa`` column (reading bounds of digitised curves) is used by the
    load-peak rule (:func:`detect_failure`). A ``test_set`` or ``group`` column splits the table
    into groups (one soil state and penetrator each); ``group`` selects one.

    Every run gets its Bernstein fit, or null values and the reason (``runs[].reason``). What one
    plate size cannot identify (Bekker's kc, kphi; Reece's k'c, k'phi) is null with the reason.

    Returns a JSON-ready dict: ``runs``, ``spread_by_size`` (mean, std, 95 % interval of the mean
    over repeated runs of one size), ``sizes``, ``bekker``, ``reece``, ``wong_keq``,
    ``size_dependence``, ``bootstrap``, ``pmax_kPa``, ``fluff``, ``failure``, ``inflection``.
    With several groups the per-soil keys are null at the top level (``not_pooled`` gives the
    reason) and each entry of ``groups`` holds them for its group.
    """
    _require(df, PLATE_COLUMNS, source)
    size_col = next((c for c in PLATE_SIZE_COLUMNS if c in df.columns), None)
    if size_col is None:
        raise FitError("required column missing: give plate_diameter_m (circular plate) or "
                       "plate_width_m (rectangular plate)", path=source, column="plate_diameter_m")
    if len(df) == 0:
        raise FitError("no data rows", path=source, column="run")
    data, group_col = _plate_runs(df, source, size_col)
    if group is not None:
        names = list(dict.fromkeys(d.group for d in data))
        if str(group) not in names:
            raise FitError(f"no group {group!r}" + (f" (groups: {', '.join(map(str, names))})" if group_col
                                                    else " (the table has no test_set or group column)"),
                           path=source, column=group_col or "group")
        data = [d for d in data if d.group == str(group)]
    fitted = [_fit_run(d, size_col, fluff, pmax_kPa, failure) for d in data]
    if not any(f is not None for _, f, _ in fitted):
        raise FitError("no run could be fitted: " + "; ".join(f"run {r['run']}: {r['reason']}" for r, _, _ in fitted),
                       path=source, column="pressure_kPa")
    opts = {"n_boot": n_boot, "seed": seed, "fluff": fluff, "failure": failure, "pmax_kPa": pmax_kPa}
    keys = list(dict.fromkeys(d.group for d in data))

    def reduce(sel):
        part = [fitted[i] for i in sel]
        if not any(f is not None for _, f, _ in part):
            raise FitError("no run of the group could be fitted")
        return _reduce_runs(*map(list, zip(*part)), **opts)

    if len(keys) == 1:
        return {"group_column": group_col, "group": keys[0], **reduce(range(len(data)))}
    rows = [r for r, _, _ in fitted]
    out = {"group_column": group_col, "group": None, "runs": rows, **dict.fromkeys(_PER_SOIL_KEYS),
           "not_pooled": (f"the table holds {len(keys)} groups ({group_col}: {', '.join(keys)}), each its own "
                          "soil state or penetrator: spreads and the laws over plate sizes are fitted per "
                          "group (groups[]); select one with --group")}
    out.update(_run_summaries(rows, [f for _, f, _ in fitted], fluff, failure, pmax_kPa))
    out["groups"] = []
    for g in keys:
        sel = [i for i, d in enumerate(data) if d.group == g]
        try:
            out["groups"].append({"group": g, **reduce(sel)})
        except FitError as exc:
            out["groups"].append({"group": g, "runs": [rows[i] for i in sel], "not_fitted": exc.problem})
    return out


def reduce_shear_table(df, *, source=None) -> dict:
    """Reduce a long shear table (``run``, ``normal_pressure_kPa``, ``shear_displacement_m``,
    ``shear_stress_kPa``) with :func:`fit_shear`."""
    _require(df, SHEAR_COLUMNS, source)
    if len(df) == 0:
        raise FitError("no data rows", path=source, column="run")
    sig = _numeric(df, "normal_pressure_kPa", source)
    j = _numeric(df, "shear_displacement_m", source)
    tau = _numeric(df, "shear_stress_kPa", source)
    if not (sig > 0).all():
        raise FitError("normal pressure must be > 0 kPa", path=source, column="normal_pressure_kPa")
    runs_col = df["run"].astype(str).to_numpy()
    runs = []
    for run in dict.fromkeys(runs_col):
        sel = runs_col == run
        if sel.sum() < MIN_POINTS:
            raise FitError(f"run {run}: fewer than {MIN_POINTS} points", path=source, column="shear_stress_kPa")
        if not (tau[sel] > 0).any():
            raise FitError(f"run {run}: no positive shear stress", path=source, column="shear_stress_kPa")
        runs.append((run, float(np.mean(sig[sel])), j[sel], tau[sel]))
    try:
        return fit_shear(runs)
    except FitError as exc:
        raise FitError(exc.problem, path=source, column=exc.column) from None
