#!/usr/bin/env python
"""Build the Simple Terramechanics soil database ``ngnrmm_map/data/st_database.csv`` from literature tables.

Inputs (transcribed published tables; see their README files):
  --literature  folder with wong_terrain_values.csv, cdt_bevameter_2018.csv,
                cdt_motion_resistance_rut_2018.csv, smsp2_strength_moisture.csv
  --gssurgo     gssurgo_uscs_summary.csv (dry bulk density median / p10 / p90 per USCS class)
Output:
  --out         the database CSV (columns: ngnrmm_map.soil.database.REQUIRED_COLUMNS)

The build is deterministic (no randomness, fixed row order, fixed number formatting). Every rule
is written below as a comment at the place it is applied, with its identifier (R01 ...), and the
identifiers of the rules applied to a row are recorded in that row's ``inference_rule`` column.
docs/st_database.md repeats the rules and lists the source of every class's rows.

Units: Bekker p = (kc/b + kphi) z^n with p in kPa, z and b in m; kc in kN/m^(n+1), kphi in
kN/m^(n+2); c in kPa, phi in degrees, K in m; moisture in % (gravimetric, dry basis); density
in g/cm3.
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run as a plain script from a checkout
    sys.path.insert(0, str(REPO))

from ngnrmm_map.codes import COARSE_GRAINED, USCS_CLASSES  # noqa: E402
from ngnrmm_map.soil.database import REQUIRED_COLUMNS  # noqa: E402
from ngnrmm_map.soil.state import degree_of_saturation, void_ratio  # noqa: E402

log = logging.getLogger("build_st_database")

DEFAULT_LITERATURE = REPO / ".." / "shared" / "data" / "literature"
DEFAULT_GSSURGO = REPO / ".." / "shared" / "data" / "gssurgo" / "gssurgo_uscs_summary.csv"
DEFAULT_OUT = REPO / "ngnrmm_map" / "data" / "st_database.csv"   # the packaged database

PSI_TO_KPA = 6.894757
MM_TO_M = 1e-3
#: Reference sinkage and width at which power laws are compared and averaged [m].
Z_REF_M = 0.05
B_REF_M = 0.22
#: Assumed degree of saturation of the CDT pits, which report no moisture (R02).
S_DRY_PIT = 0.3
S_WET_PIT = 0.9
#: Saturations equal at this many decimals are one soil state (R12).
S_DECIMALS = 3
#: Number format in the CSV: 10 significant digits reproduces every transcribed value.
FLOAT_FORMAT = "{:.10g}"

WONG_SOURCE = "Wong, Theory of Ground Vehicles, terrain-value table (wong_terrain_values.csv)"
CDT_SOURCE = ("NG-NRMM CDT 2018 bevameter, Keweenaw Research Center "
              "(cdt_bevameter_2018.csv; seed 000_080f4eba9bab94f7, CDT Bevameter Data Sets)")
DAS = "Das, Principles of Geotechnical Engineering"

# --------------------------------------------------------------------------- rule texts
#: Short forms written into ``inference_rule``; the full text is in docs/st_database.md.
RULES = {
    "R01": "S = w Gs / e with e = Gs/rho_ref - 1 at the class reference density (clipped to [0, 1])",
    "R02": "CDT pit moisture not reported: S assumed 0.3 (dry pit) or 0.9 (wet pit); moisture = S e / Gs",
    "R03": "repeated CDT sets averaged: mean n; kc, kphi reproduce the mean of each set's kc z_ref^n, "
           "kphi z_ref^n (z_ref 0.05 m), hence the mean pressure at z_ref for b = 0.22 m (and any b); "
           "std = sample std over sets (ddof 1), moduli as z_ref-equivalents",
    "R04": "group with a negative two-plate kc or kphi: Wong equivalent-k for every set (n = n_keq, kc = 0, kphi = keq)",
    "R05": "shear values absent in the source borrowed from the CDT group mean (coarse sets 1,2,12,13,14,35; "
           "fine sets 9,10,17,18,34,36), std = spread over those sets",
    "R06": "borrowed rubber-soil c, phi capped at the row's soil-soil c, phi (interface not stronger than the soil)",
    "R07": "class without data: rows copied from a named neighbour class at the same S; own Gs, rho_ref, "
           "e limits; moisture and CI recomputed",
    "R08": "class with one measured state: second state scaled from it with a named neighbour's moisture trend "
           "(p at z_ref ratio, change in n and phi, ratio of c)",
    "R09": "second layer n2, kc2, kphi2, pmax2 = the class's strongest row (highest p at z_ref 0.05 m, b 0.22 m)",
    "R10": "pmax from the CDT motion-resistance table for the same pit",
    "R11": "CI from SMSP II ln CI = a + b ln MC [psi] at moisture_pct_ref, capped, x 6.894757 kPa/psi; "
           "both depth layers the same value",
    "R12": "two literature rows of one class at the same S: the one needing the least clipping is kept",
    "R13": "class reference dry density: typical value (class absent from gSSURGO)",
}

# --------------------------------------------------------------------------- class constants
# Gs: typical specific gravity of solids (Das, "specific gravity of some soils": quartz sand
# 2.64-2.66, silt 2.67-2.73, clay 2.70-2.9, peat 1.30-1.9; organic matter lowers Gs).
# e_min, e_max: typical void-ratio limits of granular soils (Das, table of typical maximum and
# minimum void ratios: gravel 0.30-0.60, fine to coarse sand 0.20-0.95, fine sand 0.45-0.95,
# silty sand 0.40-1.00, silty sand and gravel 0.14-0.85). Blank for fine-grained classes.
CLASS_CONSTANTS: dict[str, dict] = {
    "GW": dict(gs=2.65, e_min=0.30, e_max=0.60, e_note="gravel"),
    "GP": dict(gs=2.65, e_min=0.30, e_max=0.60, e_note="gravel"),
    "GM": dict(gs=2.67, e_min=0.14, e_max=0.85, e_note="silty sand and gravel"),
    "GC": dict(gs=2.68, e_min=0.14, e_max=0.85, e_note="silty sand and gravel (no clayey-gravel range given; GM's used)"),
    "SW": dict(gs=2.65, e_min=0.20, e_max=0.95, e_note="fine to coarse sand"),
    "SP": dict(gs=2.65, e_min=0.45, e_max=0.95, e_note="fine sand (uniform)"),
    "SM": dict(gs=2.67, e_min=0.40, e_max=1.00, e_note="silty sand"),
    "SC": dict(gs=2.68, e_min=0.40, e_max=1.00, e_note="silty sand (no clayey-sand range given; silty sand's used)"),
    "ML": dict(gs=2.70),
    "CL": dict(gs=2.72),
    "OL": dict(gs=2.50),
    "MH": dict(gs=2.72),
    "CH": dict(gs=2.75),
    "OH": dict(gs=2.40),
    "PT": dict(gs=1.60),
}
GS_NOTE = {
    "GW": "quartz-dominated gravel", "GP": "quartz-dominated gravel", "GM": "silty gravel",
    "GC": "clayey gravel", "SW": "quartz sand 2.64-2.66", "SP": "quartz sand 2.64-2.66",
    "SM": "silty sand", "SC": "clayey sand", "ML": "silt 2.67-2.73", "CL": "clay 2.70-2.9",
    "OL": "organic silt: organic matter lowers Gs (estimate)", "MH": "elastic silt, silt/clay range",
    "CH": "clay 2.70-2.9", "OH": "organic clay: organic matter lowers Gs (estimate)",
    "PT": "peat 1.30-1.9 (mid-range)",
}
#: Classes whose reference density is the gSSURGO median (others: R13).
GSSURGO_CLASSES = ("SP", "SM", "SC", "ML", "CL", "CH", "MH")

# --------------------------------------------------------------------------- class assignment
# Wong terrain name -> (USCS, class_assignment, reason). "stated": the source name makes the
# class unambiguous; "assumed": assigned from a texture or site name.
# Sandy loams go to SC where the site's cohesion exceeds ~4 kPa in a row (a clay binder), else SM.
WONG_CLASS: dict[str, tuple[str, str, str]] = {
    "Dry sand (Land Locomotion Lab)": ("SP", "assumed", "laboratory sand taken as poorly graded (uniform)"),
    "Sandy loam (Land Locomotion Lab)": ("SM", "assumed", "sandy loam with c < 4 kPa"),
    "Sandy loam (Michigan)": ("SC", "assumed", "sandy loam with c > 4 kPa (4.8, 9.7 kPa): clayey sand"),
    "Sandy loam (Hanamoto)": ("SC", "assumed", "sandy loam with c > 4 kPa (13.8, 5.2 kPa): clayey sand"),
    "Clayey soil (Thailand)": ("MH", "assumed",
                               "clayey soil at 38-55% moisture with low cohesion (2-4 kPa): taken as a "
                               "high-LL silt (MH); keeps CH to one site (WES heavy clay)"),
    "Heavy clay (Waterways Experiment Station)": ("CH", "stated", "heavy clay = fat clay CH"),
    "Lean clay (Waterways Experiment Station)": ("CL", "stated", "lean clay = CL"),
    "Upland sandy loam": ("SM", "assumed", "sandy loam with c < 4 kPa"),
    "Rubicon sandy loam": ("SM", "assumed", "sandy loam with c < 4 kPa"),
    "North Gower clayey loam": ("CL", "assumed", "clayey loam taken as lean clay"),
    "Grenville loam": ("ML", "assumed", "loam taken as low-plasticity silt"),
}
#: Wong rows not used, with the reason (listed in docs/st_database.md).
WONG_SKIPPED: dict[str, str] = {
    "LETE sand": "no moisture content given, so the row has no soil state on the S axis",
    "Snow (U.S.)": "snow, not a soil", "Snow (Harrison)": "snow, not a soil",
    "Snow (Sweden)": "snow, not a soil",
}

# CDT repeated test sets -> one row each (R03). The pit moisture is not reported (R02).
CDT_GROUPS = (
    dict(uscs="SP", sets=(1, 2), label="2NS Sand (Variable Hill Climb), dry", S=S_DRY_PIT, pmax_location=None,
         reason="2NS sand (a clean sand) taken as SP"),
    dict(uscs="SW", sets=(12, 13, 14, 35), label="Coarse Pit, dry", S=S_DRY_PIT, pmax_location="Coarse Pit Dry",
         reason="coarse-grained pit taken as well-graded sand SW"),
    dict(uscs="ML", sets=(9, 10, 34), label="Fine grain soil pit (dry)", S=S_DRY_PIT,
         pmax_location="Fine grain soil pit (dry)", reason="fine-grained pit taken as ML"),
    dict(uscs="ML", sets=(17, 18, 36), label="Fine grain soil pit (wet)", S=S_WET_PIT,
         pmax_location="Fine grain soil pit (wet)", reason="fine-grained pit taken as ML"),
)
#: CDT sets whose shear means are borrowed by rows without K or rubber-soil values (R05).
CDT_SHEAR_GROUPS = {"coarse": (1, 2, 12, 13, 14, 35), "fine": (9, 10, 17, 18, 34, 36)}

# Classes without data borrow every row from a named neighbour (R07), in this order.
BORROW = (
    ("GW", "SW", "gravel with the well-graded sand's rows"),
    ("GP", "SP", "gravel with the poorly graded sand's rows"),
    ("GM", "SM", "silty gravel with the silty sand's rows"),
    ("GC", "SC", "clayey gravel with the clayey sand's rows"),
    ("OL", "ML", "organic silt with the inorganic silt's rows"),
    ("OH", "CH", "organic clay with the fat clay's rows"),
    ("PT", "OH", "peat with the organic clay's rows (themselves CH's): a crude stand-in, no peat data"),
)
# Classes with one measured state get a second one from a neighbour's moisture trend (R08).
SCALE = (("SW", "SP"),)

SHEAR_SS = ("c_ss_kPa", "phi_ss_deg", "K_ss_m")
SHEAR_RS = ("c_rs_kPa", "phi_rs_deg", "K_rs_m")
#: value column -> its spread column
STD_COL = {
    "c_ss_kPa": "c_ss_std_kPa", "phi_ss_deg": "phi_ss_std_deg", "K_ss_m": "K_ss_std_m",
    "c_rs_kPa": "c_rs_std_kPa", "phi_rs_deg": "phi_rs_std_deg", "K_rs_m": "K_rs_std_m",
}


# --------------------------------------------------------------------------- helpers
def pressure_ref(n, kc, kphi, z=Z_REF_M, b=B_REF_M):
    """Bekker pressure (kc/b + kphi) z^n [kPa] at sinkage z [m] for width b [m]."""
    return (kc / b + kphi) * z ** n


def mean_power_law(ns, kcs, kphis):
    """Average repeated power-law fits (R03).

    n_mean = mean(n_i); kc_mean = mean(kc_i z_ref^n_i) / z_ref^n_mean and likewise kphi, so the
    mean law gives the mean of the sets' pressures at z_ref for every width b. The spread of the
    moduli is the sample std of the z_ref-equivalent values k_i z_ref^(n_i - n_mean).
    Returns (n, kc, kphi, n_std, kc_std, kphi_std).
    """
    ns, kcs, kphis = (np.asarray(a, dtype=float) for a in (ns, kcs, kphis))
    n_mean = float(np.mean(ns))
    kc_eq = kcs * Z_REF_M ** (ns - n_mean)
    kphi_eq = kphis * Z_REF_M ** (ns - n_mean)
    std = (lambda a: float(np.std(a, ddof=1))) if len(ns) > 1 else (lambda a: None)
    return n_mean, float(np.mean(kc_eq)), float(np.mean(kphi_eq)), std(ns), std(kc_eq), std(kphi_eq)


def fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(v):
            return ""
        out = FLOAT_FORMAT.format(float(v))
        return "0" if out == "-0" else out
    return str(v)


def blank_row(uscs: str) -> dict:
    row = {c: None for c in REQUIRED_COLUMNS}
    row["uscs"] = uscs
    row["_rules"] = []       # rule identifiers, in the order applied
    row["_notes"] = []       # free-text flags
    row["_borrowed"] = []    # "<fields>: <origin>" entries
    row["_borrowed_fields"] = set()
    return row


def add_rule(row, rid):
    if rid not in row["_rules"]:
        row["_rules"].append(rid)


# --------------------------------------------------------------------------- class table
def class_table(gssurgo_csv: Path) -> dict[str, dict]:
    """Gs, e limits and reference dry density per class, with their notes."""
    g = pd.read_csv(gssurgo_csv).set_index("uscs")
    out = {}
    for uscs in USCS_CLASSES:
        cc = dict(CLASS_CONSTANTS[uscs])
        notes = [f"Gs {cc['gs']:.2f} typical ({DAS}: {GS_NOTE[uscs]})"]
        if "e_min" in cc:
            notes.append(f"e_min/e_max typical for {cc['e_note']} ({DAS})")
        rules = []
        if uscs in GSSURGO_CLASSES:
            rho = float(g.loc[uscs, "bulk_density_g_cm3_median"])
            notes.append(f"rho_ref = gSSURGO median dry bulk density {rho:.2f} g/cm3 "
                         f"(p10 {g.loc[uscs, 'bulk_density_g_cm3_p10']}, p90 {g.loc[uscs, 'bulk_density_g_cm3_p90']})")
        elif uscs in ("GW", "GP", "GM", "GC", "SW"):
            # R13 (coarse classes absent from gSSURGO): medium-dense state Dr = 0.5, i.e.
            # e = (e_min + e_max)/2 and rho_ref = Gs rho_w / (1 + e), rounded to 0.01 g/cm3.
            e_mid = 0.5 * (cc["e_min"] + cc["e_max"])
            rho = round(cc["gs"] / (1.0 + e_mid), 2)
            notes.append(f"FLAG rho_ref {rho:.2f} g/cm3 typical, not from gSSURGO (class absent there): "
                         f"medium-dense Dr = 0.5, e = {e_mid:.3f} from the typical e limits")
            rules.append("R13")
        elif uscs == "OL":
            # R13: organic silt is lighter than inorganic silt: the low end (p10) of gSSURGO ML.
            rho = float(g.loc["ML", "bulk_density_g_cm3_p10"])
            notes.append(f"FLAG rho_ref {rho:.2f} g/cm3 typical, not from gSSURGO (class absent there): "
                         "the gSSURGO ML p10 dry bulk density (organic silt lighter than ML's median 1.20)")
            rules.append("R13")
        elif uscs == "OH":
            # R13: Das's typical natural state of a soft organic clay, dry unit weight 6-8 kN/m3.
            rho = 0.70
            notes.append(f"FLAG rho_ref {rho:.2f} g/cm3 typical, not from gSSURGO (class absent there): "
                         f"soft organic clay, dry unit weight 6-8 kN/m3 ({DAS})")
            rules.append("R13")
        else:  # PT
            # R13: typical dry density of peat 0.1-0.3 g/cm3 (mid-range).
            rho = 0.20
            notes.append(f"FLAG rho_ref {rho:.2f} g/cm3 typical, not from gSSURGO (class absent there): "
                         "peat dry density typically 0.1-0.3 g/cm3")
            rules.append("R13")
        e = float(void_ratio(rho, cc["gs"]))
        out[uscs] = dict(gs=cc["gs"], e_min=cc.get("e_min"), e_max=cc.get("e_max"), rho=rho, e=e,
                         w_sat=e / cc["gs"] * 100.0, notes=notes, rules=rules)
    return out


def set_class_constants(row, cls_info):
    info = cls_info[row["uscs"]]
    row["specific_gravity"] = info["gs"]
    row["e_min"] = info["e_min"]
    row["e_max"] = info["e_max"]
    row["dry_density_ref_g_cm3"] = info["rho"]


# --------------------------------------------------------------------------- CDT
def cdt_shear_means(cdt: pd.DataFrame) -> dict[str, dict]:
    """Mean and sample std of the CDT shear parameters per group (R05 source values)."""
    out = {}
    for grp, sets in CDT_SHEAR_GROUPS.items():
        sub = cdt[cdt["test_set"].isin(sets)]
        vals = {
            "c_ss_kPa": sub["grouser_c_kPa"], "phi_ss_deg": sub["grouser_phi_deg"],
            "K_ss_m": sub["grouser_K_mm"] * MM_TO_M, "c_rs_kPa": sub["rubber_c_kPa"],
            "phi_rs_deg": sub["rubber_phi_deg"], "K_rs_m": sub["rubber_K_mm"] * MM_TO_M,
        }
        out[grp] = {k: (float(v.mean()), float(v.std(ddof=1))) for k, v in vals.items()}
        out[grp]["label"] = f"CDT {grp}-grained mean (sets {';'.join(str(s) for s in sets)})"
    return out


def cdt_rows(cdt: pd.DataFrame, mr: pd.DataFrame, cls_info) -> list[dict]:
    rows = []
    for grp in CDT_GROUPS:
        sub = cdt[cdt["test_set"].isin(grp["sets"])].sort_values("test_set")
        if len(sub) != len(grp["sets"]):
            raise SystemExit(f"CDT test sets {grp['sets']} not all found in cdt_bevameter_2018.csv")
        row = blank_row(grp["uscs"])
        set_class_constants(row, cls_info)
        info = cls_info[grp["uscs"]]
        # R02: the CDT reports no moisture for the pits; S is assumed from the dry/wet label and
        # the moisture is back-computed at the class reference density.
        row["state_saturation"] = grp["S"]
        row["moisture_pct_ref"] = grp["S"] * info["w_sat"]
        add_rule(row, "R02")
        row["_notes"].append(f"FLAG state assumed: CDT reports no moisture; S = {grp['S']} for a "
                             f"{'dry' if grp['S'] == S_DRY_PIT else 'wet'} pit, moisture back-computed")
        negative = bool(((sub["kc_kN_m_n1"] < 0) | (sub["kphi_kN_m_n2"] < 0)).any())
        if negative:
            # R04: the two-plate (Bekker-Wong) fit gave a negative kc or kphi in at least one set;
            # every set of the group then uses Wong's equivalent-k columns (one method per mean):
            # n = n_keq, kc = 0, kphi = keq (a width-independent Bernstein k).
            ns, kcs, kphis = sub["n_keq"], np.zeros(len(sub)), sub["keq_kN_m_n2"]
            add_rule(row, "R04")
            bad = sub.loc[(sub["kc_kN_m_n1"] < 0) | (sub["kphi_kN_m_n2"] < 0), "test_set"].tolist()
            row["_notes"].append("p-z from Wong equivalent-k columns: two-plate fit negative in set(s) "
                                 + ";".join(str(int(s)) for s in bad))
        else:
            ns, kcs, kphis = sub["n"], sub["kc_kN_m_n1"], sub["kphi_kN_m_n2"]
        # R03: repeated sets of one site and state -> one row (mean, spread, n_sets).
        n, kc, kphi, n_std, kc_std, kphi_std = mean_power_law(ns, kcs, kphis)
        add_rule(row, "R03")
        row.update({"n": n, "kc_kN_m_n1": kc, "kphi_kN_m_n2": kphi, "n_std": n_std,
                    "kc_std_kN_m_n1": kc_std, "kphi_std_kN_m_n2": kphi_std, "n_sets": len(sub)})
        shear = {
            "c_ss_kPa": sub["grouser_c_kPa"], "phi_ss_deg": sub["grouser_phi_deg"],
            "K_ss_m": sub["grouser_K_mm"] * MM_TO_M, "c_rs_kPa": sub["rubber_c_kPa"],
            "phi_rs_deg": sub["rubber_phi_deg"], "K_rs_m": sub["rubber_K_mm"] * MM_TO_M,
        }
        for col, v in shear.items():
            row[col] = float(v.mean())
            row[STD_COL[col]] = float(v.std(ddof=1))
        if grp["pmax_location"]:
            # R10: pmax from the motion-resistance table of the same pit (both rut-depth
            # assumptions give the same pmax).
            pm = mr.loc[mr["location"] == grp["pmax_location"], "pmax_kPa"].unique()
            if len(pm) != 1:
                raise SystemExit(f"pmax for {grp['pmax_location']!r} not unique in the motion-resistance table")
            row["pmax_kPa"] = float(pm[0])
            add_rule(row, "R10")
            test = mr.loc[mr["location"] == grp["pmax_location"], "test_set"].iloc[0]
            row["_notes"].append(f"pmax from CDT motion-resistance test {test} ({grp['pmax_location']})")
        row["status"] = "measured"
        row["class_assignment"] = "assumed"
        row["source"] = CDT_SOURCE
        row["test_set"] = "CDT sets " + ";".join(str(s) for s in grp["sets"]) + f": {grp['label']}"
        row["_notes"].append(f"class assumed: {grp['reason']}")
        row["_sort"] = (0, grp["label"])
        rows.append(row)
    return rows


# --------------------------------------------------------------------------- Wong
def wong_rows(wong: pd.DataFrame, cls_info, shear_means) -> list[dict]:
    rows = []
    unknown = sorted(set(wong["terrain"]) - set(WONG_CLASS) - set(WONG_SKIPPED))
    if unknown:
        raise SystemExit(f"Wong terrain rows without a class rule: {unknown}")
    for i, rec in wong.reset_index(drop=True).iterrows():
        if rec["terrain"] in WONG_SKIPPED:
            continue
        uscs, assignment, reason = WONG_CLASS[rec["terrain"]]
        info = cls_info[uscs]
        row = blank_row(uscs)
        set_class_constants(row, cls_info)
        w = float(rec["moisture_pct"])
        # R01: S = w Gs / e with e = Gs / rho_ref - 1 (class reference density), clipped to [0, 1].
        s_raw = float(degree_of_saturation(w, info["rho"], info["gs"]))
        s = min(max(s_raw, 0.0), 1.0)
        row["_s_raw"] = s_raw
        add_rule(row, "R01")
        if s_raw > 1.0:
            row["_notes"].append(f"FLAG S clipped to 1 from {s_raw:.3f}: source moisture {w:g}% exceeds the "
                                 f"saturation moisture {info['w_sat']:.1f}% at the class reference density "
                                 "(the tested soil was looser than the reference)")
        row["state_saturation"] = s
        row["moisture_pct_ref"] = w
        row.update({"n": float(rec["n"]), "kc_kN_m_n1": float(rec["kc_kN_m_n1"]),
                    "kphi_kN_m_n2": float(rec["kphi_kN_m_n2"]), "c_ss_kPa": float(rec["c_kPa"]),
                    "phi_ss_deg": float(rec["phi_deg"]), "n_sets": 1})
        # R05: Wong gives no K and no rubber-soil values: borrow the CDT mean of the matching
        # group (coarse- or fine-grained), with the group's spread as std.
        grp = "coarse" if uscs in COARSE_GRAINED else "fine"
        sm = shear_means[grp]
        for col in ("K_ss_m",) + SHEAR_RS:
            row[col], row[STD_COL[col]] = sm[col]
            row["_borrowed_fields"].add(col)
        row["_borrowed"].append(f"K_ss, c_rs, phi_rs, K_rs: {sm['label']}")
        add_rule(row, "R05")
        cap_rubber(row)
        row["status"] = "measured"
        row["class_assignment"] = assignment
        row["source"] = WONG_SOURCE
        if "(" in str(rec["source"]):
            row["_notes"].append("source remark: " + str(rec["source"]).split("(", 1)[1].rstrip(")"))
        row["test_set"] = f"{rec['terrain']}, moisture {w:g}%"
        row["_notes"].append(f"class {assignment}: {reason}")
        row["_sort"] = (1, i)
        rows.append(row)
    return rows


def cap_rubber(row):
    """R06: a borrowed rubber-soil c or phi above the row's soil-soil value is capped at it."""
    for rs, ss in (("c_rs_kPa", "c_ss_kPa"), ("phi_rs_deg", "phi_ss_deg")):
        if row[rs] is not None and row[ss] is not None and row[rs] > row[ss]:
            row["_notes"].append(f"{rs} capped from {row[rs]:.4g} to the soil-soil value {row[ss]:.4g}")
            row[rs] = row[ss]
            add_rule(row, "R06")


# --------------------------------------------------------------------------- rules across rows
def resolve_collisions(rows: list[dict]) -> tuple[list[dict], list[str]]:
    """R12: one row per class and state. Rows of a class whose S agree to S_DECIMALS decimals
    are one state; the row needing the least clipping |S_raw - S| is kept (then source order),
    the others are recorded in its notes."""
    kept, dropped = [], []
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["uscs"], round(r["state_saturation"], S_DECIMALS)), []).append(r)
    for key, grp in groups.items():
        grp = sorted(grp, key=lambda r: (abs(r.get("_s_raw", r["state_saturation"]) - r["state_saturation"]),
                                         r["_sort"]))
        win = grp[0]
        for other in grp[1:]:
            msg = (f"{other['test_set']} (S {other.get('_s_raw', other['state_saturation']):.3f} before clipping) "
                   f"not used: same state as this row, which needs less clipping")
            win["_notes"].append(msg)
            add_rule(win, "R12")
            dropped.append(f"{other['uscs']}: {msg}")
        kept.append(win)
    return kept, dropped


def scale_from_neighbour(rows: list[dict], uscs: str, neighbour: str, cls_info) -> dict:
    """R08: the second state of a class with one measured state.

    The neighbour's measured rows nearest to and farthest from the class's S (S_from, S_to) give
    the trend; the new row is at S = S_c + (S_to - S_from), clipped to [0, 1], with
      p(z_ref) x p_to/p_from (each of the kc and kphi pressure contributions scaled alike),
      n + (n_to - n_from), phi + (phi_to - phi_from), c x c_to/c_from (c + delta if c_from = 0);
    a shear value the neighbour does not have measured at both states is carried over unchanged.
    """
    mine = [r for r in rows if r["uscs"] == uscs]
    nb = [r for r in rows if r["uscs"] == neighbour and r["status"] == "measured"]
    if len(mine) != 1 or len(nb) < 2:
        raise SystemExit(f"R08 needs one {uscs} row and two measured {neighbour} rows")
    base = mine[0]
    sc = base["state_saturation"]
    nb = sorted(nb, key=lambda r: (abs(r["state_saturation"] - sc), r["_sort"]))
    r_from, r_to = nb[0], nb[-1]
    s_new = min(max(sc + (r_to["state_saturation"] - r_from["state_saturation"]), 0.0), 1.0)
    ratio = (pressure_ref(r_to["n"], r_to["kc_kN_m_n1"], r_to["kphi_kN_m_n2"])
             / pressure_ref(r_from["n"], r_from["kc_kN_m_n1"], r_from["kphi_kN_m_n2"]))
    row = blank_row(uscs)
    set_class_constants(row, cls_info)
    row["state_saturation"] = s_new
    row["moisture_pct_ref"] = s_new * cls_info[uscs]["w_sat"]
    n_new = base["n"] + (r_to["n"] - r_from["n"])
    if n_new <= 0:
        raise SystemExit(f"R08 gives n <= 0 for {uscs}")
    row["n"] = n_new
    for col in ("kc_kN_m_n1", "kphi_kN_m_n2"):
        row[col] = base[col] * Z_REF_M ** base["n"] * ratio / Z_REF_M ** n_new
    carried = []
    for group in (SHEAR_SS, SHEAR_RS):
        for col in group:
            both = col not in r_to["_borrowed_fields"] and col not in r_from["_borrowed_fields"]
            if not both:
                row[col] = base[col]
                carried.append(col)
            elif col.startswith("phi"):
                row[col] = base[col] + (r_to[col] - r_from[col])
            elif col.startswith("c_") and r_from[col] == 0:
                row[col] = base[col] + (r_to[col] - r_from[col])
            else:  # c and K scale with the neighbour's ratio
                row[col] = base[col] * r_to[col] / r_from[col]
    row["status"] = "inferred"
    row["class_assignment"] = base["class_assignment"]
    row["source"] = f"scaled from the {uscs} measured row ({base['source']})"
    row["test_set"] = base["test_set"]
    row["borrowed_from"] = None
    row["_borrowed"].append(
        f"base: {uscs} row S={sc:.3f} ({base['test_set']}); trend: {neighbour} rows "
        f"S={r_from['state_saturation']:.3f} ({r_from['test_set']}) -> S={r_to['state_saturation']:.3f} "
        f"({r_to['test_set']})")
    add_rule(row, "R08")
    row["_notes"].append(
        f"scaled: p(z_ref) x {ratio:.4f}, n {r_to['n'] - r_from['n']:+.4f}, phi_ss "
        f"{r_to['phi_ss_deg'] - r_from['phi_ss_deg']:+.3f} deg, c_ss x {r_to['c_ss_kPa'] / r_from['c_ss_kPa']:.4f}; "
        f"carried over unchanged (neighbour value borrowed at a state): {', '.join(carried)}; "
        "std, n_sets and pmax not transferred (the scaled law was not measured)")
    if "FLAG" in " ".join(r_from["_notes"] + r_to["_notes"]) or r_from["source"] != r_to["source"]:
        row["_notes"].append(f"FLAG the {neighbour} trend is between two different sites, so it mixes "
                             "moisture and site effects")
    cap_rubber(row)
    row["_sort"] = (2, uscs)
    return row


def borrow_class(rows: list[dict], uscs: str, neighbour: str, reason: str, cls_info) -> list[dict]:
    """R07: every row of the neighbour copied at the same S (parameters unchanged); the class's
    own Gs, e limits and reference density; moisture recomputed as S e / Gs; CI recomputed."""
    out = []
    info = cls_info[uscs]
    for src in sorted((r for r in rows if r["uscs"] == neighbour), key=lambda r: r["state_saturation"]):
        row = blank_row(uscs)
        for col in REQUIRED_COLUMNS:
            row[col] = src[col]
        row["uscs"] = uscs
        set_class_constants(row, cls_info)
        row["moisture_pct_ref"] = src["state_saturation"] * info["w_sat"]
        row["ci_0_15_kPa"] = row["ci_15_30_kPa"] = None
        row["n2"] = row["kc2_kN_m_n1"] = row["kphi2_kN_m_n2"] = row["pmax2_kPa"] = None
        row["_borrowed_fields"] = set(src["_borrowed_fields"])
        row["_rules"] = ["R07"] + [r for r in src["_rules"] if r not in ("R07", "R09", "R11", "R13")]
        row["_borrowed"] = [f"all parameters: {neighbour} row S={src['state_saturation']:.3f} ({src['test_set']})"]
        row["_borrowed"] += [f"[{neighbour}] {b}" for b in src["_borrowed"]]
        row["_notes"] = [f"borrowed: {reason}"] + [f"[{neighbour}] {n}" for n in src["_notes"]]
        row["status"] = "inferred"
        row["class_assignment"] = "assumed"
        row["source"] = f"via {neighbour}: {src['source']}"
        row["_sort"] = (3, uscs)
        out.append(row)
    return out


def second_layer(rows: list[dict]) -> None:
    """R09: n2, kc2, kphi2, pmax2 of every row of a class = the class's strongest row, the one
    with the highest p at z_ref = 0.05 m for b = 0.22 m (a firmer subsoil below the strength
    layer). For the fine-grained classes this is the driest row; for SP, SW and SC it is not."""
    for uscs in USCS_CLASSES:
        mine = [r for r in rows if r["uscs"] == uscs]
        best = max(mine, key=lambda r: (pressure_ref(r["n"], r["kc_kN_m_n1"], r["kphi_kN_m_n2"]),
                                        -r["state_saturation"]))
        driest = min(mine, key=lambda r: r["state_saturation"])
        for r in mine:
            r["n2"], r["kc2_kN_m_n1"], r["kphi2_kN_m_n2"] = best["n"], best["kc_kN_m_n1"], best["kphi_kN_m_n2"]
            r["pmax2_kPa"] = best["pmax_kPa"]
            add_rule(r, "R09")
            p = pressure_ref(best["n"], best["kc_kN_m_n1"], best["kphi_kN_m_n2"])
            r["_borrowed"].append(f"n2, kc2, kphi2, pmax2: {uscs} row S={best['state_saturation']:.3f} "
                                  f"(strongest, p(0.05 m, b 0.22 m) = {p:.1f} kPa"
                                  + ("" if best is driest else "; not the driest row") + ")")


def cone_index(rows: list[dict], smsp: pd.DataFrame) -> None:
    """R11: CI [kPa] from the SMSP II relation ln CI = a + b ln MC [psi] at the row's
    moisture_pct_ref, capped at the class cap; GW, GP fixed 150 psi; PT (unfrozen) fixed 15 psi;
    GM, GC = the SM, SC relation x 1.1 (smsp2_strength_moisture.csv notes). The relation is
    undefined at MC = 0 (ln 0): left blank. Both depth columns take the same value."""
    t = smsp.set_index("uscs")
    for r in rows:
        rec = t.loc[r["uscs"]]
        cap = float(rec["cap_psi"])
        mc = r["moisture_pct_ref"]
        factor = 1.1 if r["uscs"] in ("GM", "GC") else 1.0
        if pd.isna(rec["ci_a"]):
            ci_psi, how = cap, f"fixed {cap:g} psi"
        elif mc is None or mc <= 0:
            r["_notes"].append("CI blank: the SMSP II relation is undefined at MC = 0")
            continue
        else:
            raw = factor * math.exp(float(rec["ci_a"]) + float(rec["ci_b"]) * math.log(mc))
            ci_psi = min(raw, cap)
            a, b = float(rec["ci_a"]), float(rec["ci_b"])
            how = (f"SMSP II {'1.1 x ' if factor != 1 else ''}exp({a:g} {'-' if b < 0 else '+'} {abs(b):g} ln {mc:.4g}) = "
                   f"{raw:.4g} psi" + (f", capped at {cap:g} psi" if raw > cap else ""))
        r["ci_0_15_kPa"] = r["ci_15_30_kPa"] = ci_psi * PSI_TO_KPA
        add_rule(r, "R11")
        r["_notes"].append(f"CI inferred ({how}); same value in both depth layers")


# --------------------------------------------------------------------------- build
def build(literature: Path, gssurgo: Path) -> tuple[list[dict], list[str]]:
    """All database rows in output order, and the list of literature rows not used."""
    cls_info = class_table(gssurgo)
    wong = pd.read_csv(literature / "wong_terrain_values.csv")
    cdt = pd.read_csv(literature / "cdt_bevameter_2018.csv")
    mr = pd.read_csv(literature / "cdt_motion_resistance_rut_2018.csv")
    smsp = pd.read_csv(literature / "smsp2_strength_moisture.csv")

    shear_means = cdt_shear_means(cdt)
    measured = cdt_rows(cdt, mr, cls_info) + wong_rows(wong, cls_info, shear_means)
    rows, dropped = resolve_collisions(measured)
    dropped = [f"Wong {name}: {why}" for name, why in WONG_SKIPPED.items()] + dropped
    for uscs, neighbour in SCALE:
        rows.append(scale_from_neighbour(rows, uscs, neighbour, cls_info))
    for uscs, neighbour, reason in BORROW:
        rows.extend(borrow_class(rows, uscs, neighbour, reason, cls_info))
    second_layer(rows)
    cone_index(rows, smsp)
    for r in rows:
        # Class-constant flags (R13 where the reference density is a typical value).
        for rid in cls_info[r["uscs"]]["rules"]:
            add_rule(r, rid)
        r["_notes"] = [n for n in r["_notes"] if not n.startswith("[")] + \
            [n for n in r["_notes"] if n.startswith("[")]
    order = {c: i for i, c in enumerate(USCS_CLASSES)}
    rows.sort(key=lambda r: (order[r["uscs"]], r["state_saturation"]))
    for r in rows:
        r["borrowed_from"] = " | ".join(r["_borrowed"]) or None
        r["inference_rule"] = "; ".join(f"{rid} {RULES[rid]}" for rid in sorted(r["_rules"]))
        r["notes"] = " | ".join(cls_info[r["uscs"]]["notes"] + r["_notes"])
    return rows, dropped


def write_csv(rows: list[dict], out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(REQUIRED_COLUMNS)
        for r in rows:
            w.writerow([fmt(r[c]) for c in REQUIRED_COLUMNS])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--literature", type=Path, default=DEFAULT_LITERATURE, help="literature tables folder")
    ap.add_argument("--gssurgo", type=Path, default=DEFAULT_GSSURGO, help="gssurgo_uscs_summary.csv")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output CSV")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for p in (args.literature, args.gssurgo):
        if not p.exists():
            ap.error(f"not found: {p}")
    rows, dropped = build(args.literature, args.gssurgo)
    write_csv(rows, args.out)
    log.info("wrote %d rows to %s", len(rows), args.out)
    for d in dropped:
        log.info("not used: %s", d)
    return 0


if __name__ == "__main__":
    sys.exit(main())
