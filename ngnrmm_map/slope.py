"""Slope from the DEM, chunk by chunk: Horn's grade and upslope azimuth from each window with its halo."""

from __future__ import annotations

import dask.array as da
import numpy as np

from .errors import InputError
from .grid import Grid
from .ranges import ELEVATION
from .terrain import WarpedRasterSource

def _horn_differences(dem_block, xres, yres):
    """(dz/dx, dz/dy) of the block's inner cells (rows run south) by Horn's 3x3 differences."""
    z = dem_block.astype(np.float64)
    a, b, c = z[:-2, :-2], z[:-2, 1:-1], z[:-2, 2:]
    d, f = z[1:-1, :-2], z[1:-1, 2:]
    g, h, i = z[2:, :-2], z[2:, 1:-1], z[2:, 2:]
    return ((c + 2 * f + i) - (a + 2 * d + g)) / (8.0 * xres), ((g + 2 * h + i) - (a + 2 * b + c)) / (8.0 * yres)


def horn_grade(dem_block, xres, yres):
    """Steepest grade tan(theta) [-] by Horn's (1981) 3x3 finite differences.

    dz/dx = ((c + 2f + i) - (a + 2d + g)) / (8 xres), dz/dy likewise with rows; the block has a
    one-cell halo, which is trimmed. Horn, B.K.P. (1981), Hill shading and the reflectance map,
    Proc. IEEE 69(1).
    """
    dzdx, dzdy = _horn_differences(dem_block, xres, yres)
    out = np.full(np.shape(dem_block), np.nan, dtype=np.float32)
    out[1:-1, 1:-1] = np.hypot(dzdx, dzdy)
    return out


def horn_gradient(dem_block, xres, yres):
    """(grade tan(theta) [-], upslope azimuth [rad clockwise from grid north]) by Horn's differences.

    As :func:`horn_grade`; rows run south, so dz/dnorth = -dz/dy and the azimuth of steepest
    ascent is atan2(dz/dx, dz/dnorth). On a plane the grade along a heading h is
    tan(theta) cos(azimuth - h). Both (2, rows, cols) float32, the halo trimmed to NaN.
    """
    dzdx, dzdy = _horn_differences(dem_block, xres, yres)
    out = np.full((2,) + np.shape(dem_block), np.nan, dtype=np.float32)
    out[0, 1:-1, 1:-1] = np.hypot(dzdx, dzdy)
    out[1, 1:-1, 1:-1] = np.arctan2(dzdx, -dzdy)
    return out


def _checked_elevations(z, src, r0, c0):
    """The DEM window ``z`` (rows from ``r0``, columns from ``c0``); InputError naming the file,
    the count and the first cell where an elevation is infinite or outside :data:`ELEVATION`
    (NaN is nodata)."""
    bad = np.isinf(z) | ELEVATION.outside(z)
    if bad.any():
        i, j = (int(v[0]) for v in np.nonzero(bad))
        raise InputError(f"{int(bad.sum())} elevation(s) outside {ELEVATION.text()} in the window from row {r0}, "
                         f"col {c0} (first {float(z[i, j]):g} m at row {r0 + i}, col {c0 + j}): {ELEVATION.reason}; "
                         "tag the nodata value (gdal_edit.py -a_nodata VALUE) or fix the units",
                         path=src.path, layer="dem")
    return z


def _with_halo(src, grid: Grid, r0, r1, c0, c1):
    """The DEM window rows r0:r1, columns c0:c1 with a one-cell halo read from disk (the grid's
    edges repeat the nearest cell), its elevations checked (:func:`_checked_elevations`)."""
    H, W = grid.shape
    R0, R1, C0, C1 = max(r0 - 1, 0), min(r1 + 1, H), max(c0 - 1, 0), min(c1 + 1, W)
    z = _checked_elevations(src[R0:R1, C0:C1], src, R0, C0)
    pad = ((1 - (r0 - R0), 1 - (R1 - r1)), (1 - (c0 - C0), 1 - (C1 - c1)))
    return np.pad(z, pad, mode="edge") if any(any(p) for p in pad) else z


def grade_layer(path, grid: Grid, chunks: int) -> da.Array:
    """Grade tan(theta) [-] per chunk, each from its own DEM window read with a one-cell halo.

    The halo is read from disk with the chunk (edges of the grid repeat the nearest cell), so no
    chunk depends on its neighbours: memory stays bounded by the chunks in flight, whatever the
    theatre's size (a ``map_overlap`` keeps neighbouring chunks alive until all their neighbours
    are done).
    """
    src = WarpedRasterSource(path, grid, "dem")
    xres, yres = grid.res

    def block(block_info=None):
        (r0, r1), (c0, c1) = block_info[None]["array-location"]
        return horn_grade(_with_halo(src, grid, r0, r1, c0, c1), xres, yres)[1:-1, 1:-1]

    return da.map_blocks(block, dtype=np.float32, chunks=da.core.normalize_chunks((chunks, chunks), grid.shape),
                         name=f"grade-{abs(hash((src.path, grid)))}")


def slope_layers(path, grid: Grid, chunks: int):
    """(grade tan(theta), upslope azimuth [rad]) per chunk from one read of its DEM window with a
    one-cell halo (:func:`horn_gradient`; see :func:`grade_layer`)."""
    src = WarpedRasterSource(path, grid, "dem")
    xres, yres = grid.res

    def block(block_info=None):
        (r0, r1), (c0, c1) = block_info[None]["array-location"][1:]
        return horn_gradient(_with_halo(src, grid, r0, r1, c0, c1), xres, yres)[:, 1:-1, 1:-1]

    both = da.map_blocks(block, dtype=np.float32,
                         chunks=((2,),) + da.core.normalize_chunks((chunks, chunks), grid.shape),
                         name=f"gradient-{abs(hash((src.path, grid)))}")
    return both[0], both[1]
