#!/usr/bin/env bash
# The package as a user installs it: build the wheel, install it into a fresh virtual environment
# outside the repository, then, from an empty folder, run `predict` on a two-row table and `run`
# on a tiny generated theatre, both with packaged vehicle names and the packaged soil database.
#
#   scripts/wheel_check.sh            (make wheel-check; PYTHON=python3.x to choose the interpreter)
#
# Needs network access (or a pip cache) for the dependencies. Exit status 0 when every step works.
set -euo pipefail

REPO=$(cd "$(dirname "$0")/.." && pwd)
PY=${PYTHON:-python3}
WORK=$(mktemp -d "${TMPDIR:-/tmp}/ngnrmm-wheel-check.XXXXXX")
trap 'rm -rf "$WORK"' EXIT

step() { printf '\n== %s\n' "$*"; }

step "build the wheel (dist/)"
cd "$REPO"
rm -f dist/ngnrmm_map-*.whl
had_build=$([ -d build ] && echo 1 || true)
"$PY" -m pip wheel . --no-deps -w dist --quiet
[ -n "$had_build" ] || rm -rf build          # setuptools' build folder, unless one was there before
WHEEL=$(ls dist/ngnrmm_map-*.whl)
echo "$WHEEL"
"$PY" - "$WHEEL" <<'EOF'
import sys, zipfile
names = zipfile.ZipFile(sys.argv[1]).namelist()
data = sorted(n for n in names if n.startswith("ngnrmm_map/data/"))
print("packaged data:", ", ".join(data))
need = {"ngnrmm_map/data/st_database.csv", "ngnrmm_map/data/vehicles/light_utility_4x4.yaml",
        "ngnrmm_map/data/vehicles/hmmwv_m1097.yaml", "ngnrmm_map/data/vehicles/wheeled_8x8.yaml"}
missing = need - set(names)
if missing:
    sys.exit(f"the wheel lacks {sorted(missing)}")
EOF

step "install it into a fresh environment ($WORK/venv)"
"$PY" -m venv "$WORK/venv"
"$WORK/venv/bin/python" -m pip install --quiet --upgrade pip
"$WORK/venv/bin/python" -m pip install --quiet "$REPO/$WHEEL"
BIN="$WORK/venv/bin"
mkdir "$WORK/empty"
cd "$WORK/empty"
"$BIN/python" -c "import ngnrmm_map, ngnrmm_map.resources as r; print('imported from', ngnrmm_map.__file__); \
print('database', r.packaged_database()); print('vehicles', ', '.join(r.vehicle_names()))"

step "predict a two-row table from an empty folder"
cat > conditions.csv <<'EOF'
uscs,moisture_pct,dry_density_g_cm3,slope_pct,vehicle
SP,6,1.6,5,light_utility_4x4
CL-ML,22,1.45,10,hmmwv_m1097
EOF
"$BIN/ngnrmm-map" predict conditions.csv --out predictions.csv
"$BIN/python" - <<'EOF'
import pandas as pd
p = pd.read_csv("predictions.csv")
print(p[["uscs", "vehicle", "sinkage_m", "speed_kph", "go", "limiting_factor"]].to_string(index=False))
assert len(p) == 2 and p["sinkage_m"].notna().all()
EOF

step "run a tiny theatre (vehicle by name, database omitted)"
"$BIN/python" - <<'EOF'
import numpy as np
import rasterio
from rasterio.transform import from_origin

h, w = 40, 48
t = from_origin(500000.0, 4000000.0, 30.0, 30.0)
yy, xx = np.mgrid[0:h, 0:w]
layers = {
    "dem.tif": (300 + 2.0 * xx + 10 * np.exp(-((xx - 24) ** 2 + (yy - 20) ** 2) / 50.0), "float32", None),
    "uscs.tif": (np.select([xx < 16, xx < 32], [6, 7], 10), "uint8", 0),   # SP, SM, CL
    "moisture_pct.tif": (8.0 + 0.4 * yy, "float32", None),
}
for name, (a, dtype, nodata) in layers.items():
    with rasterio.open(name, "w", driver="GTiff", width=w, height=h, count=1, dtype=dtype, crs="EPSG:32616",
                       transform=t, nodata=nodata) as dst:
        dst.write(a.astype(dtype), 1)
open("run.yaml", "w").write("""name: wheel-check
inputs:
  dem: dem.tif
  uscs: uscs.tif
  moisture: moisture_pct.tif
  density: 1.5
  temperature: 15.0
  layer_depth: 2.0
vehicle: hmmwv_m1097
outputs: {dir: out}
chunks: 32
""")
EOF
"$BIN/ngnrmm-map" run run.yaml --quiet
"$BIN/python" - <<'EOF'
import json
import rasterio
m = json.load(open("out/manifest.json"))
print("vehicle:", m["inputs"]["vehicle"]["path"])
print("database:", m["inputs"]["database"]["path"])
with rasterio.open("out/go_nogo.tif") as src:
    go = src.read(1)
print("go_nogo.tif:", go.shape, "GO cells", int((go == 1).sum()), "NOGO", int((go == 0).sum()))
assert "site-packages" in m["inputs"]["vehicle"]["path"] and "site-packages" in m["inputs"]["database"]["path"]
EOF

step "wheel check passed"
