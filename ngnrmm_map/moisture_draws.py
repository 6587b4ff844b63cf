"""Each Monte Carlo sample's moisture deviation, per soil class on a lattice: the stochastic map's
input from a conditional simulation (``assimilate``).

A NetCDF file (``xarray``, NetCDF 3 by SciPy) with the variable ``moisture_deviation_pct``
[%-points] of dimensions (``uscs``: class codes, ``sample``, ``y``, ``x``: the lattice's node
coordinates in the grid's CRS, ``y`` descending), and the attribute ``crs`` (WKT). A cell of a
class in the file takes, in sample s, the bilinear interpolation of that class's field s at its
centre (a field of class code 0 is every soil class's); a cell of another class draws its
moisture from the run's sd as without the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError

VARIABLE = "moisture_deviation_pct"
#: the class code of a field that every soil class takes (a correction across the classes)
ALL_SOIL = 0
#: the soil classes' codes (1 .. 15)
SOIL = tuple(range(1, 16))


@dataclass(frozen=True)
class MoistureDraws:
    """The fields ``data`` (classes, samples, ny, nx) float32 of the class ``codes`` on the lattice
    with node (i, j) at (``x0`` + j ``dx``, ``y0`` - i ``dy``)."""

    codes: tuple
    data: np.ndarray
    x0: float
    y0: float
    dx: float
    dy: float
    crs: str = ""

    @property
    def samples(self) -> int:
        return int(self.data.shape[1])

    def write(self, path: Path) -> None:
        import xarray as xr

        ny, nx = self.data.shape[2:]
        ds = xr.Dataset({VARIABLE: (("uscs", "sample", "y", "x"), self.data.astype(np.float32))},
                        coords={"uscs": np.asarray(self.codes, np.int32), "sample": np.arange(self.samples),
                                "x": self.x0 + np.arange(nx) * self.dx, "y": self.y0 - np.arange(ny) * self.dy})
        ds[VARIABLE].attrs["units"] = "%"
        ds.attrs.update(crs=self.crs, description="each Monte Carlo sample's moisture deviation per soil class "
                                                  "(ngnrmm-map assimilate: conditional simulation)")
        ds.to_netcdf(path, engine="scipy")

    @classmethod
    def read(cls, path, layer="uncertainty.moisture_draws") -> "MoistureDraws":
        import xarray as xr

        p = Path(path)
        if not p.is_file():
            raise InputError("file not found", path=p, layer=layer)
        try:
            with xr.open_dataset(p, engine="scipy") as ds:
                v = ds[VARIABLE]
                if v.dims != ("uscs", "sample", "y", "x"):
                    raise InputError(f"variable {VARIABLE} has dimensions {v.dims}, not (uscs, sample, y, x)",
                                     path=p, layer=layer)
                x, y = ds["x"].to_numpy(), ds["y"].to_numpy()
                if len(x) < 2 or len(y) < 2 or not (np.diff(x) > 0).all() or not (np.diff(y) < 0).all():
                    raise InputError("the lattice needs 2 or more nodes a side, x ascending and y descending",
                                     path=p, layer=layer)
                return cls(tuple(int(c) for c in ds["uscs"].to_numpy()), v.to_numpy().astype(np.float32),
                           float(x[0]), float(y[0]), float(x[1] - x[0]), float(y[0] - y[1]), str(ds.attrs.get("crs", "")))
        except (KeyError, ValueError, OSError, TypeError) as exc:
            raise InputError(f"not a moisture-draws NetCDF ({exc})", path=p, layer=layer) from None

    def deviations(self, cls, x, y, samples: int) -> np.ndarray:
        """(``samples``, cells) float32 deviations at the cells (1-D class codes and centres); NaN
        for a class not in the file."""
        from scipy.ndimage import map_coordinates

        cls = np.asarray(cls).reshape(-1)
        out = np.full((samples, cls.size), np.nan, np.float32)
        fi = (self.y0 - np.asarray(y, float).reshape(-1)) / self.dy
        fj = (np.asarray(x, float).reshape(-1) - self.x0) / self.dx
        for k, c in enumerate(self.codes):
            sel = np.flatnonzero(np.isin(cls, SOIL) if c == ALL_SOIL else cls == c)
            if not sel.size:
                continue
            for s in range(samples):
                out[s, sel] = map_coordinates(self.data[k, s], [fi[sel], fj[sel]], order=1, mode="nearest")
        return out
