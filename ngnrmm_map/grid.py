"""The target grid as an immutable value object (CRS, transform, shape)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import rasterio
from affine import Affine
from rasterio.crs import CRS
from rasterio.errors import RasterioIOError
from rasterio.windows import Window

from .errors import GridError, InputError


@dataclass(frozen=True)
class Grid:
    """A north-up raster grid. ``transform`` maps (col, row) to the upper-left corner in ``crs``."""

    crs: CRS
    transform: Affine
    width: int
    height: int

    @classmethod
    def from_raster(cls, path, layer="grid") -> "Grid":
        try:
            with rasterio.open(path) as src:
                if src.crs is None:
                    raise InputError("has no CRS; assign one (e.g. gdal_edit.py -a_srs EPSG:xxxx)", path=path, layer=layer)
                return cls(src.crs, src.transform, src.width, src.height)
        except RasterioIOError as exc:
            raise InputError(f"cannot be opened as a raster ({exc})", path=path, layer=layer) from None

    @classmethod
    def from_bounds(cls, crs, resolution: float, bounds) -> "Grid":
        try:
            crs = CRS.from_user_input(crs)
        except Exception as exc:  # noqa: BLE001 - pyproj/rasterio raise several types
            raise GridError(f"grid: unknown CRS '{crs}' ({exc})") from None
        x0, y0, x1, y1 = bounds
        width = int(math.ceil((x1 - x0) / resolution - 1e-9))
        height = int(math.ceil((y1 - y0) / resolution - 1e-9))
        return cls(crs, Affine(resolution, 0.0, x0, 0.0, -resolution, y1), width, height)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.height, self.width)

    @property
    def res(self) -> tuple[float, float]:
        return (abs(self.transform.a), abs(self.transform.e))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        x0, y1 = self.transform.c, self.transform.f
        return (x0, y1 + self.transform.e * self.height, x0 + self.transform.a * self.width, y1)

    def window_transform(self, row0: int, col0: int) -> Affine:
        return rasterio.windows.transform(Window(col0, row0, 1, 1), self.transform)

    def check_projected(self):
        if self.crs.is_geographic:
            raise GridError(
                f"the target grid CRS ({self.crs.to_string()}) is geographic; slope needs metres. "
                "Set grid.crs, grid.resolution and grid.bounds to a projected CRS (e.g. UTM)")
        if self.transform.b != 0 or self.transform.d != 0 or self.transform.e >= 0:
            raise GridError("the target grid must be north-up without rotation")


def target_grid(run) -> Grid:
    """The run's target grid (``grid: {like: <layer>}`` or explicit crs, resolution, bounds), checked."""
    g = run.config.grid
    if g.like is not None:
        if g.like not in ("dem", "moisture", "density", "temperature", "layer_depth", "uscs"):
            raise InputError(f"grid.like must name an input layer, got '{g.like}'", path=run.path, layer="grid")
        p = run.input_path(g.like)
        if p is None:
            raise InputError(f"grid.like names '{g.like}', which is a constant, not a raster", path=run.path, layer="grid")
        if not p.exists():
            raise InputError("file not found", path=p, layer=g.like)
        grid = Grid.from_raster(p, layer=g.like)
    else:
        grid = Grid.from_bounds(g.crs, g.resolution, g.bounds)
    grid.check_projected()
    return grid
