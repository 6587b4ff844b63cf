"""Writing result files atomically: a temporary name in the same folder, then os.replace.

A failed write never leaves a half-written file under the final name, and never removes what was
there before.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import OutputExistsError


def jsonable(o):
    """``o`` with numpy scalars and arrays as Python values and NaN / inf as None (JSON null)."""
    if isinstance(o, dict):
        return {str(k): jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return jsonable(o.tolist())
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, (float, np.floating)):
        f = float(o)
        return f if math.isfinite(f) else None
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def check_output(path, overwrite: bool) -> Path:
    """The output path, or OutputExistsError when it exists and ``overwrite`` is false."""
    p = Path(path)
    if p.exists() and not overwrite:
        raise OutputExistsError(f"output '{p}' exists; pass --overwrite to replace it")
    return p


def write_text_atomic(path, text: str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def write_json_atomic(path, obj, overwrite: bool = True) -> Path:
    """Write ``obj`` as JSON (NaN / inf as null)."""
    p = check_output(path, overwrite)
    return write_text_atomic(p, json.dumps(jsonable(obj), indent=2) + "\n")


def write_csv_atomic(path, frame, overwrite: bool = True, float_format: str | None = "%.10g") -> Path:
    """Write a pandas frame as CSV (floats to 10 significant digits unless ``float_format`` is None)."""
    p = check_output(path, overwrite)
    return write_text_atomic(p, frame.to_csv(index=False, float_format=float_format, lineterminator="\n"))
