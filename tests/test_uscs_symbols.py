"""USCS symbols as soil surveys write them: case, spaces, dual (CL-ML) and borderline (CL/ML) symbols."""

from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
from shapely.geometry import box

from ngnrmm_map import codes
from ngnrmm_map.codes import MOBILITY_ORDER, USCS_CLASSES, canonical_class, weaker_class
from ngnrmm_map.config import RasterClasses
from ngnrmm_map.grid import Grid
from ngnrmm_map.physics.cone_index import soil_strength_psi
from ngnrmm_map.resources import packaged_database
from ngnrmm_map.soil.database import SoilDatabase
from ngnrmm_map.table import predict_frame
from ngnrmm_map.terrain import vector_classes

REPO = Path(__file__).resolve().parents[1]
GSSURGO = REPO.parent / "shared" / "data" / "gssurgo"
needs_gssurgo = pytest.mark.skipif(not (GSSURGO / "gssurgo_horizons.csv.gz").is_file(),
                                   reason="../shared/data/gssurgo is not here")


def _fines(row):
    return row["silt_pct_median"] + row["clay_pct_median"]


def test_case_spaces_and_separators():
    for raw, want in [("sm", "SM"), (" SM ", "SM"), ("Cl", "CL"), ("CL-ML", "ML"), ("CL/ML", "ML"),
                      ("ml-cl", "ML"), (" cl / ml ", "ML"), ("SC - SM", "SM"), ("SM-SC", "SM"), ("GP-GM", "GM"),
                      ("SW-SM", "SM"), ("GW-GC", "GC"), ("SP-SC", "SC"), ("GC-GM", "GM"), ("SM/ML", "ML"),
                      ("CL/CH", "CL"), ("ML/MH", "ML"), ("CH/MH", "MH"), ("GW/SW", "SW"), ("GW/GP", "GP"),
                      ("PT/OH", "PT"), ("OL/ML", "OL"), ("OH/CL", "OH"), ("CL/MH", "CL"), ("GP/SW", "GP"),
                      ("SM-SM", "SM")]:
        assert canonical_class(raw) == want, raw
    for bad in ["SM-XX", "CL-", "-", "CL--ML", "CL ML", "CLML", "water-SM", ""]:
        assert canonical_class(bad) is None, bad
    assert canonical_class("rock/paved") == "rock_paved" and canonical_class("Rock-Paved") == "rock_paved"


def test_the_order_is_total_and_symmetric():
    assert sorted(MOBILITY_ORDER) == sorted(USCS_CLASSES)
    for a in USCS_CLASSES:
        for b in USCS_CLASSES:
            assert canonical_class(f"{a}-{b}") == canonical_class(f"{b}/{a}") == weaker_class([a, b])
    fine, coarse = codes.FINE_GRAINED, codes.COARSE_GRAINED
    assert all(weaker_class(["PT", c]) == "PT" for c in USCS_CLASSES)                    # peat first
    assert all(weaker_class([o, m]) == o for o in ("OL", "OH") for m in fine - {"PT", "OL", "OH"})
    assert all(weaker_class([f, c]) == f for f in fine for c in coarse)                  # fine over coarse
    assert all(weaker_class([a + "L", b + "H"]) == a + "L" for a in "MC" for b in "MC")    # low plasticity
    assert weaker_class(["OH", "OL"]) == "OL"
    assert all(weaker_class(["M" + p, "C" + p]) == "M" + p for p in "LH")                 # silt over clay
    assert all(weaker_class([c + "M", c + "C"]) == c + "M" for c in "GS")                 # silt over clay
    assert all(weaker_class([c + g, c + f]) == c + f for c in "GS" for g in "WP" for f in "MC")  # fines first
    assert all(weaker_class(["S" + x, "G" + x]) == "S" + x for x in "WPMC")              # sand over gravel


@needs_gssurgo
def test_the_dual_symbols_of_gssurgo():
    """Every ``unifiedcl`` symbol of the gSSURGO extract maps to a class; each dual symbol to the
    member the rule names, checked against the extract's own medians: with one member clean and
    one named by its fines, the one with more fines (silt + clay); with both named by their
    fines, the one with the lower plasticity index."""
    symbols = pd.read_csv(GSSURGO / "gssurgo_horizons.csv.gz", usecols=["uscs"])["uscs"].dropna().unique()
    assert all(canonical_class(s) is not None for s in symbols), [s for s in symbols if canonical_class(s) is None]
    dual = sorted(s for s in symbols if "-" in s or "/" in s)
    assert dual == ["CL-ML", "SC-SM", "SP-SM"]
    assert {s: canonical_class(s) for s in dual} == {"CL-ML": "ML", "SC-SM": "SM", "SP-SM": "SM"}
    med = pd.read_csv(GSSURGO / "gssurgo_uscs_summary.csv").set_index("uscs")
    for s in dual:
        a, b = s.split("-")
        chosen = canonical_class(s)
        other = b if chosen == a else a
        if (chosen[1] in "MC") != (other[1] in "MC"):         # clean coarse soil against one with fines
            assert _fines(med.loc[chosen]) > _fines(med.loc[other]), s
        else:
            assert med.loc[chosen, "plasticity_index_pct_median"] < med.loc[other, "plasticity_index_pct_median"], s
        # the dual class itself sits on the chosen side: its plasticity and fines are nearer the chosen member's
        pi = "plasticity_index_pct_median"
        assert abs(med.loc[s, pi] - med.loc[chosen, pi]) <= abs(med.loc[s, pi] - med.loc[other, pi]), s
    # CL-ML -> ML: below CL-ML's liquid limit, SMSP II rates ML below CL at the same moisture
    w = np.linspace(5.0, 0.95 * med.loc["CL-ML", "liquid_limit_pct_median"], 50)
    ml, cl = (soil_strength_psi(np.full(w.shape, codes.CLASS_INDEX[c]), w) for c in ("ML", "CL"))
    assert (ml <= cl).all() and (ml < cl)[ml < 300.0].all() and (ml < 300.0).sum() > 10    # 300 psi: the cap


def test_table_uscs_column_takes_dual_symbols():
    db = SoilDatabase.from_csv(packaged_database())
    written = ["CL-ML", "cl/ml", " SP-SM ", "sc-sm", "sm"]
    plain = ["ML", "ML", "SM", "SM", "SM"]
    base = {"moisture_pct": [18.0, 18.0, 9.0, 12.0, 12.0], "dry_density_g_cm3": [1.4, 1.4, 1.55, 1.5, 1.5],
            "vehicle": ["light_utility_4x4"] * 5}
    a = predict_frame(pd.DataFrame({"uscs": written, **base}), db=db)
    b = predict_frame(pd.DataFrame({"uscs": plain, **base}), db=db)
    cols = ["sinkage_m", "max_slope_traction_pct", "speed_kph"]
    assert np.allclose(a[cols].to_numpy(float), b[cols].to_numpy(float), equal_nan=True)
    assert list(a["uscs"]) == written                          # the input column is written as given


def test_code_tables_and_vector_maps_take_dual_symbols(tmp_path):
    assert RasterClasses(path="x.tif", codes={1: "CL-ML", 2: "sp/sm", 3: "GW"}).codes == {1: "ML", 2: "SM", 3: "GW"}
    grid = Grid.from_bounds("EPSG:32616", 10.0, (500000.0, 4000000.0, 500040.0, 4000020.0))
    gdf = gpd.GeoDataFrame({"USCS": ["CL-ML", " sc/sm ", "GP-GM", "CL"]},
                           geometry=[box(500000 + 10 * i, 4000000, 500010 + 10 * i, 4000020) for i in range(4)],
                           crs="EPSG:32616")
    gdf.to_file(tmp_path / "soils.gpkg")
    got = np.asarray(vector_classes(tmp_path / "soils.gpkg", grid, 16).compute())
    want = [codes.CLASS_INDEX[c] for c in ("ML", "SM", "GM", "CL")]
    assert got.shape == (2, 4) and (got == np.array([want, want])).all()
