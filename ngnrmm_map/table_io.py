"""Reading and checking conditions tables: columns, numbers, ranges, soil classes (shared by
``predict``, ``validate``, ``identify`` and ``fit-bevameter``).

Anything that cannot be used is an InputError naming the file, the column, the count, the rows
and the first bad value (module docstring of :mod:`ngnrmm_map.table`).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from . import codes
from .errors import InputError, UnknownSoilClassError
from .ranges import BY_COLUMN, TEXTURE_BY_COLUMN, Range
from .soil.classify import texture_sum_bad, uscs_from_texture

#: Columns from which a row without ``uscs`` gets its class (:func:`uscs_by_texture`), and the
#: optional ones.
TEXTURE_COLUMNS = ("sand_pct", "silt_pct", "clay_pct", "liquid_limit_pct", "plasticity_index_pct")
TEXTURE_OPTIONAL_COLUMNS = ("organic_matter_pct", "gravel_pct")


def read_table(path, what="table") -> pd.DataFrame:
    """Read a CSV table (UTF-8, an optional BOM) with clean, unique column names.

    Raises InputError naming the file when it is missing, not a file, empty, not text or not CSV,
    or when a column name repeats.
    """
    p = Path(path)
    if not p.exists():
        raise InputError("file not found", path=p, layer=what)
    if not p.is_file():
        raise InputError("not a file", path=p, layer=what)
    try:
        df = pd.read_csv(p, encoding="utf-8-sig")
    except pd.errors.EmptyDataError:
        raise InputError("empty file (no header row)", path=p, layer=what) from None
    except UnicodeDecodeError:
        raise InputError("not a text CSV file (not UTF-8)", path=p, layer=what) from None
    except Exception as exc:  # noqa: BLE001 - pandas raises many types
        raise InputError(f"cannot be read as CSV ({exc})", path=p, layer=what) from None
    return _clean_columns(df, p)


def _clean_columns(df: pd.DataFrame, source) -> pd.DataFrame:
    """``df`` with its column names stripped of spaces and a BOM; InputError if a name repeats.

    pandas renames a repeated column ``x`` to ``x.1``, ``x.2``: such a name next to ``x`` counts
    as a repeat too.
    """
    names = [str(c).strip().lstrip("\ufeff").strip() for c in df.columns]
    first: dict[str, int] = {}
    for i, c in enumerate(names):
        m = re.fullmatch(r"(.+)\.(\d+)", c)
        base = m.group(1) if m and m.group(1) in first else c
        if base in first:
            raise InputError(f"duplicate column: columns {first[base] + 1} and {i + 1} are both '{base}' "
                             "(each column may appear once)", path=source, layer=base)
        first[base] = i
    if names != list(df.columns):
        df = df.copy()
        df.columns = names
    return df


def _blank(series: pd.Series) -> np.ndarray:
    """Cells that are empty: missing or only spaces."""
    return (series.isna() | (series.astype(str).str.strip() == "")).to_numpy()


def _show(x) -> str:
    """A cell as the message shows it: text quoted, numbers as Python floats."""
    return repr(x) if isinstance(x, str) else repr(float(x))


def _plural(k: int, word: str) -> str:
    return f"{k} {word}" if k == 1 else f"{k} {word}s"


def numeric_column(df: pd.DataFrame, col: str, source, rng: Range | None = None,
                   empty_hint: str | None = "for the default") -> np.ndarray:
    """Column ``col`` as floats, empty cells NaN (``empty_hint``: when the message suggests leaving a
    cell empty; None: never).

    Raises InputError naming the column, the count, the rows and the first bad value when a
    cell holds text that is not a number, a number that is not finite, or (with ``rng``) a
    value outside the physical range.
    """
    s = df[col]
    if s.dtype.kind in "fiub":              # read as numbers: a blank cell is NaN already
        v = s.to_numpy(dtype=float)
        blank = np.isnan(v)
    else:
        blank = _blank(s)
        v = pd.to_numeric(s.where(~blank), errors="coerce").to_numpy(dtype=float)
    or_empty = f", or leave the cell empty {empty_hint}" if empty_hint else ""
    checks = [(~blank & np.isnan(v), "not a number", "give a number" + or_empty),
              (np.isinf(v), "not finite", "give a finite number" + or_empty)]
    if rng is not None:
        checks.append((rng.outside(v), f"outside the physical range {rng.text()}", rng.reason))
    for bad, what, hint in checks:
        if bad.any():
            k = int(bad.sum())
            raise InputError(f"{_plural(k, 'value')} {what} at {_at(bad)} (first: {_show(s[bad].iloc[0])})"
                             + (f"; {hint}" if hint else ""), path=source, layer=col)
    return v


def check_table(df: pd.DataFrame, source="table") -> pd.DataFrame:
    """The table with clean column names and every input column of :data:`ranges.BY_COLUMN` as
    floats, checked (:func:`numeric_column`). InputError if it has no data rows."""
    df = _clean_columns(df, source)
    if len(df) == 0:
        raise InputError("no data rows (a header only)", path=source)
    out = df.copy()
    for c in df.columns:
        if c in BY_COLUMN:
            out[c] = numeric_column(df, c, source, BY_COLUMN[c])
    return out


def _require(df, rows, cols, source, needed_for):
    """InputError if a row of ``rows`` has an empty cell in one of ``cols``."""
    for c in cols:
        empty = rows & _blank(df[c])
        if empty.any():
            raise InputError(f"{_plural(int(empty.sum()), 'empty cell')} at {_at(empty)}; a value is needed "
                             f"{needed_for}", path=source, layer=c)


def _num(df, col, default=np.nan):
    """A column of a :func:`check_table` frame as floats, empty cells ``default``."""
    if col not in df.columns:
        return np.full(len(df), default, dtype=float)
    v = np.asarray(df[col], dtype=float)
    return np.where(np.isnan(v), default, v)


def _columns(df, k=12):
    """The first ``k`` column names, for messages."""
    names = [str(c) for c in df.columns]
    return ", ".join(names[:k]) + (" ..." if len(names) > k else "")


def _has(df, cols):
    return all(c in df.columns for c in cols)


def _all_or_none(given, partial, columns, what, remedy, source, layer):
    """InputError at the rows in ``partial`` that give some of ``columns`` (``given``: columns x rows) but not all."""
    if partial.any():
        i = int(np.flatnonzero(partial)[0])
        empty = [c for c, g in zip(columns, given[:, i]) if not g]
        raise InputError(f"{_at(partial)}: {what} but not all (row {i + 1} has no {', '.join(empty)}): {remedy}",
                         path=source, layer=layer)


def _rows(mask):
    """The 1-based data rows of ``mask`` (the first 8)."""
    idx = np.flatnonzero(mask) + 1
    s = ", ".join(str(i) for i in idx[:8])
    return s + (" ..." if len(idx) > 8 else "")


def _at(mask):
    """'row 3' or 'rows 3, 5, ...' for the rows of ``mask``."""
    return ("row " if int(np.count_nonzero(mask)) == 1 else "rows ") + _rows(mask)


def uscs_by_texture(df: pd.DataFrame, source="table", rows=None) -> pd.DataFrame:
    """``df`` with the ``uscs`` of its ``rows`` (a mask; all rows if None) that have no class
    filled in from texture and Atterberg limits (:func:`ngnrmm_map.soil.classify.uscs_from_texture`).

    Such a row needs all of :data:`TEXTURE_COLUMNS` (sand, silt and clay % of the < 2 mm
    fraction, liquid limit and plasticity index %); ``organic_matter_pct`` and ``gravel_pct``
    are optional (without them no soil is organic and coarse soils are sands). A row's ``uscs``,
    where given, is kept. InputError naming the column and the rows for a value outside its range
    (:data:`ngnrmm_map.ranges.TEXTURE_RANGES`), a row with some of the columns but not all, or
    sand + silt + clay more than 5 % from 100.
    """
    present = [c for c in TEXTURE_COLUMNS + TEXTURE_OPTIONAL_COLUMNS if c in df.columns]
    if not present:
        return df
    n = len(df)
    rows = np.ones(n, bool) if rows is None else np.asarray(rows, bool)
    no_class = rows & (_blank(df["uscs"]) if "uscs" in df.columns else np.ones(n, bool))
    vals = {c: numeric_column(df, c, source, TEXTURE_BY_COLUMN[c], empty_hint="where 'uscs' is given")
            for c in present}
    given = np.array([np.isfinite(vals[c]) if c in vals else np.zeros(n, bool) for c in TEXTURE_COLUMNS])
    by_texture = no_class & given.all(axis=0)
    _all_or_none(given, no_class & given.any(axis=0) & ~by_texture, TEXTURE_COLUMNS,
                 "no 'uscs' and some texture columns", f"give 'uscs', or all of {', '.join(TEXTURE_COLUMNS)}",
                 source, "uscs")
    if not by_texture.any():
        return df
    bad = by_texture & texture_sum_bad(vals["sand_pct"], vals["silt_pct"], vals["clay_pct"])
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        total = vals["sand_pct"][i] + vals["silt_pct"][i] + vals["clay_pct"][i]
        raise InputError(f"sand + silt + clay not within 5 of 100 % at {_at(bad)} (first: {total:g}): they are % of "
                         "the < 2 mm fraction and sum to 100", path=source, layer="sand_pct, silt_pct, clay_pct")
    sel = {c: v[by_texture] for c, v in vals.items()}
    sand, silt, clay, ll, pi = (sel[c] for c in TEXTURE_COLUMNS)
    names = uscs_from_texture(sand, silt, clay, ll, pi, organic_matter_pct=sel.get("organic_matter_pct"),
                              gravel_pct=sel.get("gravel_pct"))
    none = np.zeros(n, bool)
    none[np.flatnonzero(by_texture)[names == ""]] = True
    if none.any():
        raise InputError(f"no class from texture at {_at(none)}: sand + silt + clay is 0", path=source,
                         layer="sand_pct, silt_pct, clay_pct")
    out = df.copy()
    uscs = out["uscs"].astype(object).to_numpy(copy=True) if "uscs" in out.columns else np.full(n, "", object)
    uscs[by_texture] = names
    out["uscs"] = uscs
    return out


def _class_codes(series, source, index=None):
    """Class codes of the USCS names in ``series``, which holds the table rows ``index`` (0-based;
    all rows if None). UnknownSoilClassError names the unknown names and their rows."""
    names = series.astype(str).str.strip()
    canon = names.map(codes.canonical_class)
    unknown = canon.isna().to_numpy()
    if unknown.any():
        at = (np.arange(len(names)) if index is None else np.asarray(index))[unknown]
        mask = np.zeros(int(at.max()) + 1, bool)
        mask[at] = True
        raise UnknownSoilClassError(f"unknown USCS class(es) {sorted(set(names[unknown]))[:10]} at {_at(mask)} "
                                    f"(known: {', '.join(codes.known_class_names())})", path=source, layer="uscs")
    return canon.map(codes.CLASS_INDEX).to_numpy(dtype=np.int64)
