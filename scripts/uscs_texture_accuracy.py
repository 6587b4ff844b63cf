"""Measure the USCS-from-texture classifier against the classes recorded in gSSURGO.

Reads ``gssurgo_horizons.csv.gz`` from the shared data folder (not copied into the project),
classifies every horizon by :func:`ngnrmm_map.soil.classify.uscs_from_texture` from its sand,
silt, clay, liquid limit, plasticity index and organic matter (the file has no gravel fraction),
maps the recorded symbols through :func:`ngnrmm_map.codes.canonical_class` (dual symbols to the
weaker class) and writes overall accuracy, per-class recall and precision and the confusion
table to a JSON (the numbers of docs/st_database.md, "USCS from texture").

    python scripts/uscs_texture_accuracy.py --data ../shared/data/gssurgo/gssurgo_horizons.csv.gz \
        --out docs/uscs-from-texture.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from ngnrmm_map import codes
from ngnrmm_map.soil import classify

COMMAND = ("python scripts/uscs_texture_accuracy.py --data ../shared/data/gssurgo/gssurgo_horizons.csv.gz "
           "--out docs/uscs-from-texture.json")


def score(recorded: np.ndarray, predicted: np.ndarray) -> dict:
    """Overall accuracy, per-class recall / precision / counts and the confusion table."""
    classes = [c for c in codes.USCS_CLASSES if c in set(recorded) | set(predicted)]
    confusion = {r: {p: int(np.sum((recorded == r) & (predicted == p))) for p in classes} for r in classes}
    per_class = {}
    for c in classes:
        n_rec, n_pred = int(np.sum(recorded == c)), int(np.sum(predicted == c))
        hit = confusion[c][c]
        per_class[c] = {"recorded": n_rec, "predicted": n_pred,
                        "recall": round(hit / n_rec, 4) if n_rec else None,
                        "precision": round(hit / n_pred, 4) if n_pred else None}
    return {"n": int(len(recorded)), "overall_accuracy": round(float(np.mean(recorded == predicted)), 4),
            "per_class": per_class, "confusion": {"rows": "recorded", "columns": "predicted", "table": confusion}}


def symbols(sand, silt, clay, ll, pi, classes) -> np.ndarray:
    """The ASTM symbol before dual symbols are resolved, for soils without gravel: ``CL-ML`` and
    ``SC-SM`` in the hatched zone of the plasticity chart, ``SP-SM`` / ``SP-SC`` at 5-12 % fines,
    else the class (the classifier's, without organic matter)."""
    fines = 100.0 * (silt + clay) / (sand + silt + clay)
    hatched = (pi >= classify.a_line(ll) - 1e-9) & (ll < 50) & (pi >= 4) & (pi <= 7)
    out = np.asarray(classes, dtype=object).copy()
    fine = fines >= classify.FINE_GRAINED_FINES_PCT
    dual = (fines >= classify.CLEAN_FINES_PCT) & (fines <= classify.DUAL_FINES_PCT)
    out[fine & hatched] = "CL-ML"
    out[~fine & ~dual & (fines > classify.DUAL_FINES_PCT) & hatched] = "SC-SM"
    out[dual] = np.where(np.asarray(classes)[dual] == "SC", "SP-SC", "SP-SM")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, type=Path, help="gssurgo_horizons.csv.gz")
    ap.add_argument("--out", required=True, type=Path, help="JSON to write")
    a = ap.parse_args(argv)
    d = pd.read_csv(a.data)
    recorded = d["uscs"].map(codes.canonical_class).to_numpy(dtype=object)
    args = [d[c].to_numpy(float) for c in ("sand_pct", "silt_pct", "clay_pct", "liquid_limit_pct",
                                           "plasticity_index_pct")]
    om = d["organic_matter_pct"].to_numpy(float)
    predicted = classify.uscs_from_texture(*args, organic_matter_pct=om)
    without_om = classify.uscs_from_texture(*args)
    main_score = score(recorded, predicted)
    false_organic = int(np.isin(predicted, ["OL", "OH", "PT"]).sum())
    out = {
        "command": COMMAND,
        "data": "gSSURGO horizons (USDA-NRCS), 93,499 rows: recorded unifiedcl, sand/silt/clay of the < 2 mm "
                "fraction, organic matter, LL, PI; no gravel fraction (../shared/data/gssurgo/README.md)",
        "reference": "ASTM D2487-17",
        "rules": classify.RULES,
        "thresholds": {"organic_om_pct": classify.ORGANIC_OM_PCT, "peat_om_pct": classify.PEAT_OM_PCT},
        "recorded_symbols": {k: int(v) for k, v in d["uscs"].value_counts().items()},
        **main_score,
        "without_organic_matter": {"overall_accuracy": score(recorded, without_om)["overall_accuracy"]},
        "symbol_accuracy_without_organic_matter": round(float(np.mean(
            d["uscs"].str.strip().to_numpy(dtype=object) == symbols(*args, without_om))), 4),
        "predicted_organic_or_peat": false_organic,
        "above_u_line": int(classify.above_u_line(args[3], args[4]).sum()),
        "not_covered": "the file records no gravels (GW, GP, GM, GC), no SW and no organic soils (OL, OH, PT): "
                       "the gravel, grading and organic rules are not measured here",
    }
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"overall accuracy {out['overall_accuracy']:.4f} over {out['n']} horizons; "
          f"without organic matter {out['without_organic_matter']['overall_accuracy']:.4f} (symbols, dual "
          f"unresolved: {out['symbol_accuracy_without_organic_matter']:.4f})")
    for c, v in out["per_class"].items():
        print(f"  {c}: recall {v['recall']}, precision {v['precision']} ({v['recorded']} recorded, "
              f"{v['predicted']} predicted)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
