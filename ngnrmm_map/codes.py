"""Code tables: USCS soil classes as raster codes, and the limiting-factor codes of the outputs."""

from __future__ import annotations

#: The fifteen USCS soil classes, in code order (code = index + 1 in the default table).
USCS_CLASSES: tuple[str, ...] = (
    "GW", "GP", "GM", "GC", "SW", "SP", "SM", "SC",
    "ML", "CL", "OL", "MH", "CH", "OH", "PT",
)
#: Non-soil surface classes.
NON_SOIL_CLASSES: tuple[str, ...] = ("water", "rock_paved", "urban")

COARSE_GRAINED = frozenset({"GW", "GP", "GM", "GC", "SW", "SP", "SM", "SC"})
FINE_GRAINED = frozenset({"ML", "CL", "OL", "MH", "CH", "OH", "PT"})

NODATA_CODE = 0
#: The default raster code table: code -> class name (0 is nodata).
DEFAULT_USCS_CODES: dict[int, str] = {
    **{i + 1: name for i, name in enumerate(USCS_CLASSES)},
    20: "water",
    21: "rock_paved",
    22: "urban",
}
#: Internal class index used by the model: name -> int (same as the default table).
CLASS_INDEX: dict[str, int] = {name: code for code, name in DEFAULT_USCS_CODES.items()}

_ALIASES = {
    "rock": "rock_paved", "paved": "rock_paved", "rock or paved": "rock_paved",
    "rock/paved": "rock_paved", "road": "rock_paved", "w": "water", "wat": "water",
}


def canonical_class(name: str) -> str | None:
    """Return the canonical class name for a USCS or surface label, or None if unknown.

    >>> canonical_class(" cl "), canonical_class("Water"), canonical_class("paved")
    ('CL', 'water', 'rock_paved')
    """
    s = str(name).strip()
    if s.upper() in USCS_CLASSES:
        return s.upper()
    low = s.lower().replace("-", "_")
    if low in NON_SOIL_CLASSES:
        return low
    return _ALIASES.get(s.lower())


def known_class_names() -> list[str]:
    return list(USCS_CLASSES) + list(NON_SOIL_CLASSES)


#: Limiting-factor codes written to ``limiting_factor.tif`` (255 = nodata).
LIMITING_FACTORS: dict[int, str] = {
    1: "max_speed",        # GO; the vehicle's top speed bounds speed
    2: "power",            # GO; engine power against grade and motion resistance bounds speed
    3: "traction",         # NOGO; traction needed uphill exceeds what the tread gives at design slip
    4: "sinkage",          # NOGO; sinkage reaches ground clearance (or the wheel is buried)
    5: "min_speed",        # NOGO; speed below the vehicle's minimum useful speed
    6: "non_soil",         # NOGO; impassable surface class (e.g. water)
    7: "braking",          # NOGO; downhill, braking traction cannot hold the vehicle
    8: "soil_strength",    # NOGO; cone-index model: rating cone index below the vehicle cone index VCI1
}
LIMITING_CODE: dict[str, int] = {v: k for k, v in LIMITING_FACTORS.items()}
UINT8_NODATA = 255
