"""The plain floor of a run, as its own process: what a rasterio user would write for a theatre.

    python scripts/plain_floor.py THEATRE OUT [--outputs three|default|by_heading] [--block 512] [--numba] [--dask]

Reads the six bench inputs of THEATRE (``dem.tif``, ``uscs.tif``, ``moisture_pct.tif``,
``dry_density_g_cm3.tif``, ``temperature_c.tif``, ``layer_depth_m.tif``) block by block and
writes, in one thread, tiled GeoTIFFs into OUT with the dtypes, nodata and codecs of the run's
outputs (``ngnrmm_map.io.writers.to_cog``: DEFLATE with the floating-point predictor at level 3
for floats, plain DEFLATE for classes; tiles of 256 up to 4096 cells a side, 512 beyond):

* ``three``: go_nogo (uint8), speed_made_good_kph (float32), limiting_factor (uint8);
* ``default``: those and data_quality (uint8), the GeoTIFFs of a default ``run``;
* ``by_heading``: those and speed_by_heading_kph (8 uint16 bands, DEFLATE with the horizontal
  differencing predictor at level 3, as the run stores its speeds by heading), the GeoTIFFs of a
  run with ``outputs: {by_heading: true}``.

The values are copies and thresholds of the inputs (no model); no overviews, styles, quicklook,
STAC Item or manifest. It imports only numpy and rasterio, so its wall time from outside is also
the floor of a small run's start-up. ``scripts/bench.py`` times it (groups ``default`` and
``startup``).

``--numba`` first imports numba and calls one trivial kernel from numba's disk cache (compiled on
the first call, loaded after it), as any numba-based tool must before its first cell: the floor
of a start-up whose kernels are numba's (``startup_numba_floor_s``). ``--dask`` also imports
dask.array and computes one small sum on dask's threads, as a run over dask-chunked arrays must:
with ``--numba``, the floor of a start-up of this design (``startup_design_floor_s``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import rasterio
from rasterio.windows import Window

INPUTS = ("dem", "uscs", "moisture_pct", "dry_density_g_cm3", "temperature_c", "layer_depth_m")
FLOAT = {"compress": "deflate", "predictor": 3, "zlevel": 3}       # the outputs' FLOAT_CODEC
QUANTISED = {"compress": "deflate", "predictor": 2, "zlevel": 3}   # FLOAT_CODEC on whole numbers
CLASS = {"compress": "deflate"}
CODECS = {"float32": FLOAT, "uint16": QUANTISED, "uint8": CLASS}


def outputs(kind: str):
    """(name, dtype, nodata, bands) of the files written; a band is a function of the inputs' window."""
    three = [("go_nogo", "uint8", 255, [lambda a: (a[2] > 20).astype(np.uint8)]),
             ("speed_made_good_kph", "float32", -9999.0, [lambda a: a[0].astype(np.float32)]),
             ("limiting_factor", "uint8", 255, [lambda a: a[1]])]
    if kind == "three":
        return three
    default = three + [("data_quality", "uint8", 255, [lambda a: (a[1] > 12).astype(np.uint8)])]
    if kind == "default":
        return default
    # the float inputs in turn, as whole hundredths clipped to the uint16 range
    heading = [lambda a, k=k: np.clip(np.rint(a[(0, 2, 3, 4, 5)[k % 5]] * 100.0), 0, 65534) for k in range(8)]
    return default + [("speed_by_heading_kph", "uint16", 65535, heading)]


def numba_kernel_loaded() -> float:
    """Import numba and call one cached trivial kernel (a sum); its result, so the call is not idle."""
    from numba import njit

    @njit(cache=True, nogil=True)
    def total(a):
        s = 0.0
        for v in a:
            s += v
        return s

    return total(np.ones(4))


def dask_array_computed() -> float:
    """Import dask.array and compute one small chunked sum on dask's threaded scheduler."""
    import dask.array as da

    return float(da.ones(4, chunks=2).sum().compute(scheduler="threads"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("theatre")
    ap.add_argument("out")
    ap.add_argument("--outputs", choices=("three", "default", "by_heading"), default="three")
    ap.add_argument("--block", type=int, default=512, help="read window side [cells]")
    ap.add_argument("--numba", action="store_true", help="first load one cached numba kernel")
    ap.add_argument("--dask", action="store_true", help="first compute one small dask array")
    a = ap.parse_args(argv)
    if a.numba and numba_kernel_loaded() != 4.0:
        raise SystemExit("the numba kernel gave a wrong sum")
    if a.dask and dask_array_computed() != 4.0:
        raise SystemExit("the dask array gave a wrong sum")
    theatre, out = Path(a.theatre), Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    srcs = [rasterio.open(theatre / f"{n}.tif") for n in INPUTS]
    ref = srcs[0]
    tile = 256 if max(ref.width, ref.height) <= 4096 else 512
    specs = outputs(a.outputs)
    dsts = [rasterio.open(out / f"{name}.tif", "w", driver="GTiff", width=ref.width, height=ref.height,
                          count=len(bands), dtype=dtype, nodata=nodata, crs=ref.crs, transform=ref.transform,
                          tiled=True, blockxsize=tile, blockysize=tile, BIGTIFF="IF_SAFER",
                          **CODECS[dtype])
            for name, dtype, nodata, bands in specs]
    try:
        for r0 in range(0, ref.height, a.block):
            for c0 in range(0, ref.width, a.block):
                win = Window(c0, r0, min(a.block, ref.width - c0), min(a.block, ref.height - r0))
                arr = [s.read(1, window=win) for s in srcs]
                for ds, (_, dtype, _, bands) in zip(dsts, specs):
                    ds.write(np.stack([f(arr).astype(dtype, copy=False) for f in bands]), window=win)
    finally:
        for ds in srcs + dsts:
            ds.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
