"""Turn the CMU single-wheel sandbox trials into a validate measurement table.

Reads ``wheel_smooth.csv`` from the shared data folder (not copied into the project) and writes a
table with the project's column names: the smooth K10-mini wheel (r 0.058 m, b 0.050 m, rigid,
no grousers) on dry sand described by the plate tests (Bernstein median of the 9 plate runs,
n 1.44, k 9864 kPa/m^n, as kc = 0, kphi = k) and the shear values the dataset's README gives
(c 1.0 kPa, phi 29 deg, K 0.021 m).

    python scripts/cmu_measurements.py --data ../shared/data/cmu-sandbox --max-slip-angle 0 --out out/cmu.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

SOIL = {"soil_n": 1.44, "soil_kc_kN_m_n1": 0.0, "soil_kphi_kN_m_n2": 9864.0, "soil_c_kPa": 1.0,
        "soil_phi_deg": 29.0, "soil_K_m": 0.021, "soil_pmax_kPa": 53.0}
WHEEL = {"wheel_radius_m": 0.058, "wheel_width_m": 0.050, "tire_deflection_m": 0.0, "grouser_height_m": 0.0,
         "n_axles": 1}


def build(data_dir: Path, max_slip_angle: float) -> pd.DataFrame:
    w = pd.read_csv(Path(data_dir) / "wheel_smooth.csv")
    w = w[w["slip_angle_deg"] <= max_slip_angle].copy()
    out = pd.DataFrame({
        "test_id": w["trial"].astype(int),
        "group": [f"beta{int(a)}_v{int(v)}" for a, v in zip(w["slip_angle_deg"], w["commanded_wheel_surface_speed_mm_s"])],
        **{k: v for k, v in SOIL.items()}, **{k: v for k, v in WHEEL.items()},
        "load_N": w["load_N"].to_numpy(), "slip": w["slip"].to_numpy(),
        "slip_angle_deg": w["slip_angle_deg"].to_numpy(), "test_day": pd.to_datetime(w["test_date"]).dt.day_of_year,
        "drawbar_pull_N": w["drawbar_pull_N"].to_numpy(), "sinkage_m": w["sinkage_m"].to_numpy(),
    })
    return out.reset_index(drop=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu-sandbox"))
    ap.add_argument("--max-slip-angle", type=float, default=0.0)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    src = Path(a.data) / "wheel_smooth.csv"
    if not src.is_file():
        raise SystemExit(f"error: the CMU sandbox data are not at '{a.data}' (no wheel_smooth.csv); "
                         "give the folder with --data (make validate-cmu DATA=/path/to/cmu-sandbox)")
    df = build(Path(a.data), a.max_slip_angle)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(a.out, index=False)
    print(f"{len(df)} trials -> {a.out}")


if __name__ == "__main__":
    main()
