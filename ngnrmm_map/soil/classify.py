"""USCS class from texture and Atterberg limits (ASTM D2487-17, as far as these inputs allow).

Soil surveys and global grids (gSSURGO, SoilGrids) give sand, silt and clay percentages of the
< 2 mm fraction, the liquid limit and the plasticity index, often organic matter, sometimes the
gravel fraction, but rarely a USCS class. :func:`uscs_from_texture` applies the rules of ASTM
D2487-17 (Standard Practice for Classification of Soils for Engineering Purposes, Unified Soil
Classification System) to them. Where the standard needs a quantity these data do not have, the
rule used instead is stated here and in :data:`RULES`:

* **Fines** (ASTM: passing the No. 200 sieve, 0.075 mm) are taken as silt + clay of the < 2 mm
  fraction. USDA texture puts the sand/silt boundary at 0.05 mm, so the very fine sand of
  0.05-0.075 mm, which is fines for ASTM, counts as sand here: the fines are underestimated,
  most for silty very fine sands (a soil near 50 % fines may be called coarse-grained).
* **Gravel** (ASTM: retained on the No. 4 sieve, 4.75 mm) is ``gravel_pct``, % by weight of the
  whole soil coarser than 2 mm (the USDA rock-fragment boundary). Without it the soil is taken
  as having no gravel: a coarse-grained soil is then a sand (S), never a gravel (G).
* **Grading** (SW/GW need Cu >= 6 (4 for gravel) and 1 <= Cc <= 3 from the grain-size curve) is
  unavailable: clean coarse soils are poorly graded (SP, GP), the weaker class for mobility
  (:data:`ngnrmm_map.codes.MOBILITY_ORDER`); SW and GW are never returned.
* **Organic** soils (ASTM: liquid limit after oven drying < 0.75 of the undried liquid limit, a
  ratio these data lack) are fine-grained soils with organic matter >= :data:`ORGANIC_OM_PCT`
  (10 %): OL if LL < 50, OH if LL >= 50. The threshold is a choice, not a standard's figure:
  soils with more than about 5-10 % organic matter behave as organic in engineering practice,
  and below 10 % the gSSURGO horizons recorded as mineral silts (ML organic matter p90 6 %, MH
  p90 9 %) stay mineral.
* **Peat** (PT; ASTM: primarily organic matter, identified by eye and odour) is organic matter
  >= :data:`PEAT_OM_PCT` (30 %), about USDA Soil Taxonomy's organic soil material (organic
  carbon >= 12-18 % depending on clay, times 1.724 for organic matter: 21-31 %); ASTM D4427
  keeps "peat" proper for > 75 % organic content, so the 30-75 % mucks are PT here too.
* **Dual symbols** (5-12 % fines: SP-SM, SP-SC, ...; the CL-ML zone of the plasticity chart,
  4 <= PI <= 7 on or above the A-line; SC-SM, GC-GM) map to the weaker of their classes by the
  package's rule (:func:`ngnrmm_map.codes.weaker_class`): CL-ML -> ML, SP-SM -> SM,
  SP-SC -> SC, SC-SM -> SM, GP-GM -> GM, GP-GC -> GC, GC-GM -> GM.

Fine-grained (fines >= 50 %), by the plasticity chart (ASTM D2487-17 Fig. 4): A-line
PI = 0.73 (LL - 20); LL < 50: CL if PI > 7 and on or above the A-line, CL-ML if 4 <= PI <= 7 and
on or above it, else ML; LL >= 50: CH on or above the A-line, MH below. The U-line
PI = 0.9 (LL - 8) is the upper bound of natural soils, not a class boundary: points above it
(suspect data) are classified as the chart places them; :func:`above_u_line` finds them.

Coarse-grained (fines < 50 %): gravel if the gravel fraction exceeds the sand fraction, else
sand; fines < 5 %: SP / GP; 5-12 %: dual (SP-SM or SP-SC by the fines' plasticity, as for
> 12 %) -> the weaker; > 12 %: SM / GM if the fines plot as ML or MH (below the A-line or
PI < 4), SC / GC if as CL or CH (PI > 7 on or above it), SC-SM / GC-GM -> SM / GM in the hatched
zone. A coarse soil with organic fines keeps its coarse class (ASTM adds "with organic fines").
"""

from __future__ import annotations

import numpy as np

from ..codes import CLASS_INDEX, NODATA_CODE, weaker_class

#: organic matter (% by weight) from which a fine-grained soil is organic (OL, OH)
ORGANIC_OM_PCT = 10.0
#: organic matter (% by weight) from which a soil is peat (PT)
PEAT_OM_PCT = 30.0
#: fines (%) from which a soil is fine-grained; below 5 % clean, 5-12 % dual (ASTM D2487)
FINE_GRAINED_FINES_PCT = 50.0
CLEAN_FINES_PCT = 5.0
DUAL_FINES_PCT = 12.0

#: The rules where the inputs fall short of ASTM D2487-17, as the accuracy report states them.
RULES = {
    "fines": "silt + clay of the < 2 mm fraction (USDA sand/silt boundary 0.05 mm, ASTM No. 200 sieve "
             "0.075 mm: very fine sand 0.05-0.075 mm counts as sand, fines underestimated)",
    "gravel": "gravel_pct (% of the whole soil > 2 mm; ASTM: > 4.75 mm) when given; without it no gravel: "
              "coarse-grained soils are sands",
    "grading": "Cu and Cc unavailable: clean coarse soils are SP / GP (never SW / GW)",
    "organic": f"fine-grained with organic matter >= {ORGANIC_OM_PCT:g} % -> OL (LL < 50) / OH (ASTM: oven-dried "
               "LL ratio < 0.75, unavailable)",
    "peat": f"organic matter >= {PEAT_OM_PCT:g} % -> PT (about USDA organic soil material)",
    "dual": "dual symbols (CL-ML, SP-SM, SP-SC, SC-SM, ...) -> the weaker class (codes.weaker_class)",
}

_M = {"CL-ML": weaker_class(["CL", "ML"])}


def a_line(liquid_limit_pct):
    """PI of the plasticity chart's A-line, 0.73 (LL - 20) [%]."""
    return 0.73 * (np.asarray(liquid_limit_pct, float) - 20.0)


def u_line(liquid_limit_pct):
    """PI of the plasticity chart's U-line, 0.9 (LL - 8) [%]: the upper bound of natural soils."""
    return 0.9 * (np.asarray(liquid_limit_pct, float) - 8.0)


def above_u_line(liquid_limit_pct, plasticity_index_pct) -> np.ndarray:
    """Mask of (LL, PI) points above the U-line (not natural soils: suspect limits)."""
    with np.errstate(invalid="ignore"):
        return np.asarray(plasticity_index_pct, float) > u_line(liquid_limit_pct)


def texture_sum_bad(sand_pct, silt_pct, clay_pct, tolerance_pct: float = 5.0) -> np.ndarray:
    """Mask of finite cells where sand + silt + clay is more than ``tolerance_pct`` from 100 %
    (percent of the < 2 mm fraction: g/kg or fractions of 1 give 1000 or 1)."""
    s = np.asarray(sand_pct, float) + np.asarray(silt_pct, float) + np.asarray(clay_pct, float)
    with np.errstate(invalid="ignore"):
        return np.isfinite(s) & (np.abs(s - 100.0) > tolerance_pct)


def _fines_kind(ll, pi):
    """Plasticity of the fines on the chart: 'C' (CL/CH), 'CM' (the CL-ML zone) or 'M' (ML/MH)."""
    with np.errstate(invalid="ignore"):
        on_above = pi >= a_line(ll) - 1e-9      # on the line is above (1e-9: the float product 0.73 x)
        clay = on_above & ((ll >= 50.0) | (pi > 7.0))
        hatched = on_above & (ll < 50.0) & (pi >= 4.0) & (pi <= 7.0)
    return clay, hatched


def uscs_from_texture(sand_pct, silt_pct, clay_pct, liquid_limit_pct, plasticity_index_pct,
                      organic_matter_pct=None, gravel_pct=None, as_index: bool = False):
    """USCS class of each cell from its texture and Atterberg limits (ASTM D2487-17, module notes).

    Parameters (numpy arrays or scalars, broadcast together):

    * ``sand_pct, silt_pct, clay_pct``: % by weight of the < 2 mm fraction (USDA: sand
      2-0.05 mm, silt 0.05-0.002 mm, clay < 0.002 mm); rescaled to sum to 100.
    * ``liquid_limit_pct``: liquid limit LL, % water content; ``plasticity_index_pct``: PI, %
      (0: non-plastic). Not needed (may be NaN) where the fines are < 5 %.
    * ``organic_matter_pct``: organic matter, % by weight (optional: without it no soil is
      organic or peat).
    * ``gravel_pct``: % by weight of the whole soil coarser than 2 mm (optional: without it
      coarse-grained soils are sands).

    Returns an array of class names (``""`` where a needed input is NaN), or with ``as_index``
    the internal class indices (:data:`ngnrmm_map.codes.CLASS_INDEX`, 0 = nodata) as uint8.
    Dual symbols are resolved to the weaker class; SW and GW are never returned.

    >>> uscs_from_texture([10, 70, 96], [55, 20, 2], [35, 10, 2], [42, 22, 15], [22, 3, 0]).tolist()
    ['CL', 'SM', 'SP']
    """
    arrays = [np.asarray(a, float) for a in (sand_pct, silt_pct, clay_pct, liquid_limit_pct, plasticity_index_pct)]
    om = None if organic_matter_pct is None else np.asarray(organic_matter_pct, float)
    gr = None if gravel_pct is None else np.asarray(gravel_pct, float)
    shape = np.broadcast_shapes(*(a.shape for a in arrays), *(() if om is None else om.shape,),
                                *(() if gr is None else gr.shape,))
    sand, silt, clay, ll, pi = (np.broadcast_to(a, shape) for a in arrays)
    total = sand + silt + clay
    with np.errstate(invalid="ignore", divide="ignore"):
        fines_lt2 = np.where(total > 0, 100.0 * (silt + clay) / total, np.nan)
        sand_lt2 = 100.0 - fines_lt2
        g = np.zeros(shape) if gr is None else np.broadcast_to(np.nan_to_num(gr, nan=0.0), shape)
        fines = fines_lt2 * (100.0 - g) / 100.0          # % of the whole soil
        sand_w = sand_lt2 * (100.0 - g) / 100.0
        gravelly = g > sand_w
        fine_grained = fines >= FINE_GRAINED_FINES_PCT
        clean = fines < CLEAN_FINES_PCT
        dual = (fines >= CLEAN_FINES_PCT) & (fines <= DUAL_FINES_PCT)
        clay_fines, hatched = _fines_kind(ll, pi)
        limits_ok = np.isfinite(ll) & np.isfinite(pi)

    idx = np.zeros(shape, np.uint8)
    I = CLASS_INDEX  # noqa: E741
    # fine-grained: the plasticity chart
    low = ll < 50.0
    fg = np.where(low, np.where(clay_fines, I["CL"], np.where(hatched, I[_M["CL-ML"]], I["ML"])),
                  np.where(clay_fines, I["CH"], I["MH"]))
    # coarse-grained: the fines' plasticity decides M or C (the hatched zone: the dual SC-SM -> weaker)
    for letter in ("S", "G"):
        sel = ~fine_grained & (gravelly if letter == "G" else ~gravelly)
        c_cls = I[letter + "C"]
        cm_cls = I[weaker_class([letter + "C", letter + "M"])]
        m_cls = I[letter + "M"]
        fines_cls = np.where(clay_fines, c_cls, np.where(hatched, cm_cls, m_cls))
        # 5-12 %: XP-XM / XP-XC -> the weaker of the two (the M or C class)
        dual_cls = np.where(clay_fines, I[weaker_class([letter + "P", letter + "C"])],
                            I[weaker_class([letter + "P", letter + "M"])])
        cls = np.where(clean, I[letter + "P"], np.where(dual, dual_cls, fines_cls))
        ok = np.isfinite(fines) & (clean | limits_ok)
        idx = np.where(sel & ok, cls, idx)
    idx = np.where(fine_grained & limits_ok, fg, idx)
    if om is not None:
        omb = np.broadcast_to(om, shape)
        with np.errstate(invalid="ignore"):
            organic = fine_grained & limits_ok & (omb >= ORGANIC_OM_PCT)
            peat = np.isfinite(total) & (omb >= PEAT_OM_PCT)
        idx = np.where(organic, np.where(low, I["OL"], I["OH"]), idx)
        idx = np.where(peat, I["PT"], idx)
    idx = np.where(np.isfinite(total) & (total > 0), idx, NODATA_CODE).astype(np.uint8)
    if as_index:
        return idx
    names = np.array([""] * (max(CLASS_INDEX.values()) + 1), dtype=object)
    for name, i in CLASS_INDEX.items():
        names[i] = name
    return names[idx.ravel()].reshape(shape)
