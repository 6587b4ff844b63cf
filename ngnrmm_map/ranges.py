"""Physical ranges of model inputs: one table for ``run``, ``predict`` and ``validate``.

Each range names the quantity as a table column, the map layer it is read from (if any), its
bounds and units. Values outside are an error naming the file, the layer or column, the count
and the first offending cell or row; values that are not finite (and not nodata) are too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional


@dataclass(frozen=True)
class Range:
    """Closed physical range [lo, hi] of one input quantity (``None``: unbounded on that side)."""

    column: str                 # name in tables (predict / validate)
    lo: Optional[float]
    hi: Optional[float]
    units: str
    layer: Optional[str] = None  # name of the map layer (run), if the quantity is mapped

    def text(self) -> str:
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"[{lo}, {hi}] {self.units}"

    def contains(self, lo: float, hi: float) -> bool:
        """True if the finite extent [lo, hi] lies inside the range."""
        return (self.lo is None or lo >= self.lo) and (self.hi is None or hi <= self.hi)


#: Soil state, mapped as layers and given as table columns.
STATE_RANGES = (
    Range("moisture_pct", 0.0, 1000.0, "% (gravimetric, dry basis)", "moisture"),
    Range("dry_density_g_cm3", 0.5, 2.8, "g/cm3", "density"),
    Range("temperature_C", -80.0, 80.0, "degC", "temperature"),
    Range("layer_depth_m", 0.0, None, "m", "layer_depth"),
)

BY_LAYER = {r.layer: r for r in STATE_RANGES if r.layer}
BY_COLUMN = {r.column: r for r in STATE_RANGES}


def is_finite_number(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False
