"""The command lines of the algorithms: one function per ``ngnrmm-map`` command (no QGIS).

Each returns the arguments after the executable; points are ``(x, y)`` with an optional CRS
(``EPSG:xxxx``), the command's ``--crs``.
"""

from __future__ import annotations


def _xy(point) -> str:
    return f"{float(point[0])!r},{float(point[1])!r}"


def run_args(config, out_dir, overwrite=True, vehicle=None, model=None, intermediates=None, quicklook=True,
             by_heading=None) -> list:
    """``run CONFIG --out DIR --progress json`` with the chosen options (None: the configuration's)."""
    args = ["run", str(config), "--out", str(out_dir), "--progress", "json"]
    if overwrite:
        args.append("--overwrite")
    if vehicle:
        args += ["--vehicle", vehicle]
    if model:
        args += ["--model", model]
    if intermediates is not None:
        args.append("--intermediates" if intermediates else "--no-intermediates")
    args.append("--quicklook" if quicklook else "--no-quicklook")
    if by_heading is not None:
        args.append("--by-heading" if by_heading else "--no-by-heading")
    return args


def route_args(run_dir, start, end, out, crs=None, overwrite=True, via=(), avoid=None, min_p_go=None, objective=None,
               vehicles=None) -> list:
    """``route RUN_DIR --from X,Y --to X,Y [--via X,Y ...] [--avoid AREAS] [--crs CRS] --out ROUTE.gpkg
    --progress json``, with a stochastic run's ``--min-p-go P`` and ``--objective mean|p10`` and a
    column's ``--vehicles N`` where given (None: the command's default). The via points are in the
    CRS of the start and end points."""
    args = ["route", str(run_dir), "--from", _xy(start), "--to", _xy(end)]
    for point in via:
        args += ["--via", _xy(point)]
    args += ["--out", str(out), "--progress", "json"]
    if avoid:
        args += ["--avoid", str(avoid)]
    if min_p_go is not None:
        args += ["--min-p-go", repr(float(min_p_go))]
    if objective:
        args += ["--objective", str(objective)]
    if vehicles is not None:
        args += ["--vehicles", str(int(vehicles))]
    return args + (["--crs", crs] if crs else []) + (["--overwrite"] if overwrite else [])


def travel_time_args(run_dir, origin, out, crs=None, overwrite=True, avoid=None, isochrones=None,
                     isochrones_out=None) -> list:
    """``travel-time RUN_DIR --from X,Y [--avoid AREAS] [--crs CRS] --out TT.tif --progress json``, and
    ``--isochrones T,... --isochrones-out ISO.gpkg`` where times are given (text as typed,
    ``300,600,900`` seconds: the command checks it and names what is wrong)."""
    args = ["travel-time", str(run_dir), "--from", _xy(origin), "--out", str(out), "--progress", "json"]
    if avoid:
        args += ["--avoid", str(avoid)]
    if isochrones:
        if not isochrones_out:
            raise ValueError("isochrones need a GeoPackage to go to (isochrones_out)")
        args += ["--isochrones", str(isochrones).strip(), "--isochrones-out", str(isochrones_out)]
    return args + (["--crs", crs] if crs else []) + (["--overwrite"] if overwrite else [])


def compare_args(run_a, run_b, out_dir, overwrite=True, quicklook=True) -> list:
    """``compare RUN_A RUN_B --out DIR``."""
    args = ["compare", str(run_a), str(run_b), "--out", str(out_dir)]
    return args + (["--overwrite"] if overwrite else []) + ([] if quicklook else ["--no-quicklook"])


def predict_args(conditions, out_csv, model=None, samples=None, seed=0, overwrite=True) -> list:
    """``predict CONDITIONS.csv --out PRED.csv`` with the model and Monte Carlo samples (None: none)."""
    args = ["predict", str(conditions), "--out", str(out_csv)]
    if model:
        args += ["--model", model]
    if samples:
        args += ["--samples", str(int(samples)), "--seed", str(int(seed))]
    return args + (["--overwrite"] if overwrite else [])
