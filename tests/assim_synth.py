"""A test theatre with a hidden truth, and vehicle logs simulated from the truth by ``predict``.

The theatre (128 x 128 cells of 30 m): silt (ML, 1.4 g/cm3) on the west two thirds, lean clay (CL,
1.5 g/cm3) on the east third, hills (slopes up to ~50 %). The prior map's moisture is a smooth
field near 19 %. The truth differs by a wet patch (+``wet`` %-points in a
disc of ``radius_m`` with Gaussian edges) and, optionally, by a mislabelled polygon: a block the
prior map calls CL is ML in truth. The logs are ``predict`` rows (the table path, not the map's) at
the truth's state of each sample's cell, with the noise of the issue: rut depth sd 5 % + 5 mm,
mu_soil sd 0.01, per sample; a sample the truth has NOGO is left out (the vehicle stalls there).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from affine import Affine

from conftest import REPO, UTM, write_raster

N = 128
RES = 30.0
X0, Y0 = 500000.0, 4000000.0
TRANSFORM = Affine(RES, 0, X0, 0, -RES, Y0)
CL, ML = 10, 9
VEHICLE = "light_utility_4x4"


def xy_of(rows, cols):
    return X0 + (np.asarray(cols) + 0.5) * RES, Y0 - (np.asarray(rows) + 0.5) * RES


def prior_layers(seed=0):
    rng = np.random.default_rng(1000 + seed)
    yy, xx = np.mgrid[0:N, 0:N].astype(float)
    cls = np.full((N, N), ML, np.uint8)
    cls[:, 86:] = CL
    dem = 200.0 + 0.0 * xx
    for _ in range(14):
        cy, cx = rng.uniform(0, N, 2)
        h, s = rng.uniform(60, 160), rng.uniform(6, 14)
        dem += h * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * s * s))
    # a steep hill under the wet patch's site (slopes to ~40 %): cells near the traction limit
    dem += 150.0 * np.exp(-((xx - 45) ** 2 + (yy - 64) ** 2) / (2 * 8.0 ** 2))
    w = np.where(cls == CL, 19.0, 19.0) + 1.0 * np.sin(xx / 23.0) * np.cos(yy / 31.0)
    rho = np.where(cls == CL, 1.5, 1.4)
    return {"uscs": cls, "dem": dem, "moisture": w, "density": rho}


def wet_patch(centre_rc, radius_m, wet):
    yy, xx = np.mgrid[0:N, 0:N].astype(float)
    r = np.hypot(yy - centre_rc[0], xx - centre_rc[1]) * RES
    return wet * np.where(r <= radius_m, 1.0, np.exp(-((r - radius_m) / (0.3 * radius_m)) ** 2))


def write_theatre(folder: Path, layers, vehicle=VEHICLE) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    write_raster(folder / "dem.tif", layers["dem"].astype("float32"), crs=UTM, transform=TRANSFORM)
    write_raster(folder / "uscs.tif", layers["uscs"], crs=UTM, transform=TRANSFORM, nodata=0, dtype="uint8")
    write_raster(folder / "moisture_pct.tif", layers["moisture"].astype("float32"), crs=UTM, transform=TRANSFORM)
    write_raster(folder / "dry_density_g_cm3.tif", layers["density"].astype("float32"), crs=UTM, transform=TRANSFORM)
    cfg = {"name": "assim", "grid": {"like": "dem"},
           "inputs": {"dem": "dem.tif", "uscs": "uscs.tif", "moisture": "moisture_pct.tif",
                      "density": "dry_density_g_cm3.tif", "temperature": 15.0, "layer_depth": 5.0},
           "vehicle": vehicle, "database": str(REPO / "configs/st_database.csv"),
           "outputs": {"dir": "out", "intermediates": True, "quicklook": False}, "chunks": 64}
    p = folder / "run.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def drive_paths(seed=0, n_drives=6, step_m=10.0):
    """Drives across the theatre, half west to east and half north to south (a grid whose lines
    cross), each with a wiggle: [(drive, x, y)]."""
    rng = np.random.default_rng(2000 + seed)
    out = []
    n_we = (n_drives + 1) // 2
    for k in range(n_drives):
        across = k < n_we
        m = n_we if across else n_drives - n_we
        f = (k % n_we if across else k - n_we) + 1
        f = f / (m + 1) + rng.uniform(-0.03, 0.03)
        s = np.arange(2 * RES, (N - 2) * RES, step_m)
        wiggle = 120.0 * np.sin(s / 400.0 + rng.uniform(0, 6))
        if across:
            x, y = X0 + s, Y0 - f * N * RES + wiggle
        else:
            x, y = X0 + f * N * RES + wiggle, Y0 - s
        out.append((f"d{k + 1}", x, y))
    return out


def truth_at(truth, x, y):
    c = np.floor((np.asarray(x) - X0) / RES).astype(int)
    r = np.floor((Y0 - np.asarray(y)) / RES).astype(int)
    return {k: v[r, c] for k, v in truth.items()}, r, c


def predict_truth(truth, x, y, vehicle=VEHICLE):
    """``predict`` (table path) at the truth's state under (x, y): sinkage_m, motion_resistance_coef, go."""
    from ngnrmm_map.codes import USCS_CLASSES
    from ngnrmm_map.soil.database import SoilDatabase
    from ngnrmm_map.table import predict_frame

    st, r, c = truth_at(truth, x, y)
    df = pd.DataFrame({"uscs": [USCS_CLASSES[int(k) - 1] for k in st["uscs"]], "moisture_pct": st["moisture"],
                       "dry_density_g_cm3": st["density"], "temperature_C": 15.0, "layer_depth_m": 5.0,
                       "vehicle": vehicle, "slope_pct": 0.0})
    db = SoilDatabase.from_csv(REPO / "configs/st_database.csv")
    return predict_frame(df, db=db), r, c


def simulate_logs(truth, path: Path, seed=0, n_drives=6, vehicle=VEHICLE) -> pd.DataFrame:
    """Write the logs CSV; returns the noise-free truth per sample (drive, x, y, rut, mu)."""
    rng = np.random.default_rng(3000 + seed)
    rows, clean = [], []
    for d, x, y in drive_paths(seed, n_drives):
        p, _, _ = predict_truth(truth, x, y, vehicle)
        go = p["go"].to_numpy() == 1
        z, mu = p["sinkage_m"].to_numpy(), p["motion_resistance_coef"].to_numpy()
        zn = z + rng.normal(0, 1, len(z)) * (0.05 * z + 0.005)
        mun = mu + rng.normal(0, 0.01, len(mu))
        t = np.arange(len(x)) * 2.0
        rows.append(pd.DataFrame({"drive_id": d, "time_s": t, "x": x, "y": y, "ground_speed_mps": 5.0,
                                  "mr_coef": mun, "rut_depth_m": zn})[go])
        clean.append(pd.DataFrame({"drive": d, "x": x, "y": y, "rut": z, "mu": mu})[go])
    pd.concat(rows).to_csv(path, index=False)
    return pd.concat(clean)
