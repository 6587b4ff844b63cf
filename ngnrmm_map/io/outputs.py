"""What a run writes: the output GeoTIFFs (field, dtype, nodata, units, overview resampling,
classes), their tags, and the run folder's file names."""

from __future__ import annotations

import json

from .. import codes, quality
from .._version import __version__
from .styles import GO_CLASSES, LIMITING_CLASSES, USCS_CLASSES
from ..codes import HEADING_SPEED_FIELDS, HEADINGS_DEG
from .writers import FLOAT_NODATA, OutputSpec, cast_for

ST, CI = "simple_terramechanics", "cone_index"
#: the per-heading speeds' step [km/h] and nodata: uint16 whole multiples of the step, to 655.34
#: km/h. A step of 0.01 km/h moves a 2 km/h cell's crossing time by at most 0.25 % and a route's
#: total far less (docs/scaling.md, "The per-heading speeds")
HEADING_STEP_KPH = 0.01
HEADING_NODATA = 65535
#: the per-heading P(GO)'s step and nodata: uint8 whole multiples of 1/250 (0 .. 250), within
#: 0.002 of the fraction of samples
P_GO_STEP = 0.004
P_GO_NODATA = 255


OUTPUTS = (
    OutputSpec("go_nogo.tif", "go", "uint8", codes.UINT8_NODATA, "GO/NOGO (1 GO, 0 NOGO)", "class", "NEAREST",
               classes=GO_CLASSES),
    OutputSpec("speed_made_good_kph.tif", "speed_kph", "float32", FLOAT_NODATA,
               "speed made good (harmonic mean of up- and downhill speed on the steepest slope; 0 where NOGO)", "km/h", "AVERAGE"),
    OutputSpec("limiting_factor.tif", "limiting_factor", "uint8", codes.UINT8_NODATA,
               "limiting factor of speed or cause of NOGO", "class", "NEAREST", classes=LIMITING_CLASSES),
    OutputSpec("go_50_passes.tif", "go_50_passes", "uint8", codes.UINT8_NODATA,
               "GO for 50 passes (1: RCI >= VCI50 and GO, 0 otherwise)", "class", "NEAREST", models=(CI,),
               classes=GO_CLASSES),
    OutputSpec("uscs_class.tif", "uscs_class", "uint8", codes.NODATA_CODE,
               "USCS soil class the model read (derived from texture, soil polygons or a code table: 1 GW ... 15 PT, "
               "20 water, 21 rock_paved, 22 urban; 0 nodata)", "class", "NEAREST", classes=USCS_CLASSES),
    OutputSpec("data_quality.tif", "data_quality", "uint8", quality.NODATA,
               "data quality flags (bit sum: 1 no soil coverage, 2 database extrapolated, 4 pressure beyond the p-z "
               "law's pmax, 8 database row inferred, 16 soil state nodata; 0 none)", "class", "NEAREST",
               classes=quality.CLASSES),
    OutputSpec("sinkage_m.tif", "sinkage_m", "float32", FLOAT_NODATA, "static wheel sinkage", "m", "AVERAGE", True,
               models=(ST,), display=(0.0, 0.3)),
    OutputSpec("rci_psi.tif", "rci_psi", "float32", FLOAT_NODATA,
               "soil strength from SMSP II: rating cone index (cone index for clean sands and gravels)", "psi",
               "AVERAGE", True, models=(CI,), display=(0.0, 300.0)),
    OutputSpec("motion_resistance_coef.tif", "motion_resistance_coef", "float32", FLOAT_NODATA,
               "soil compaction motion-resistance coefficient mu_soil", "1", "AVERAGE", True, display=(0.0, 0.3)),
    OutputSpec("max_slope_traction_pct.tif", "max_slope_traction_pct", "float32", FLOAT_NODATA,
               "traction-limited max slope at design slip", "%", "AVERAGE", True, display=(0.0, 100.0)),
    OutputSpec("max_slope_power_pct.tif", "max_slope_power_pct", "float32", FLOAT_NODATA,
               "power-limited max slope at the minimum speed", "%", "AVERAGE", True, display=(0.0, 100.0)),
    OutputSpec("operating_slip.tif", "operating_slip", "float32", FLOAT_NODATA,
               "operating slip uphill on the cell's steepest slope", "1", "AVERAGE", True, display=(0.0, 1.0)),
    OutputSpec("slope_pct.tif", "grade_pct", "float32", FLOAT_NODATA, "steepest slope (Horn)", "%", "AVERAGE", True,
               display=(0.0, 60.0)),
    OutputSpec("saturation.tif", "saturation", "float32", FLOAT_NODATA, "degree of saturation", "1", "AVERAGE", True,
               display=(0.0, 1.0)),
    OutputSpec("speed_by_heading_kph.tif", "speed_by_heading", "uint16", HEADING_NODATA,
               "ground speed crossing the cell in each heading (clockwise from grid north; 0 where NOGO in that "
               f"heading), stored in steps of {HEADING_STEP_KPH} km/h (GDAL band scale)", "km/h", "AVERAGE", models=(ST,),
               band_fields=HEADING_SPEED_FIELDS,
               band_names=tuple(f"heading_{h:03d}" for h in HEADINGS_DEG), overviews=False, scale=HEADING_STEP_KPH),
)
#: the per-heading output's file name (``outputs: {by_heading: false}`` leaves it out)
BY_HEADING = "speed_by_heading_kph.tif"


def heading_cast():
    """The cast of the per-heading speeds [km/h, NaN nodata] into the uint16 codes
    ``speed_by_heading_kph.tif`` stores (``io.writers.cast_for`` of that output): what a run
    writes, and what a route on a run without the raster computes (``routes.speeds``)."""
    return cast_for(next(o for o in OUTPUTS if o.name == BY_HEADING))
#: the outputs of a stochastic run (``uncertainty:``), beside the deterministic ones
STOCHASTIC_OUTPUTS = (
    OutputSpec("p_go.tif", "p_go", "float32", FLOAT_NODATA, "probability of GO (fraction of Monte Carlo samples GO)",
               "1", "AVERAGE", models=(ST,)),
    OutputSpec("speed_made_good_p10_kph.tif", "speed_p10_kph", "float32", FLOAT_NODATA,
               "speed made good, 10th percentile over samples (a NOGO sample counts as 0 km/h)", "km/h", "AVERAGE",
               models=(ST,)),
    OutputSpec("speed_made_good_p50_kph.tif", "speed_p50_kph", "float32", FLOAT_NODATA,
               "speed made good, median over samples (a NOGO sample counts as 0 km/h)", "km/h", "AVERAGE",
               models=(ST,)),
    OutputSpec("speed_made_good_p90_kph.tif", "speed_p90_kph", "float32", FLOAT_NODATA,
               "speed made good, 90th percentile over samples (a NOGO sample counts as 0 km/h)", "km/h", "AVERAGE",
               models=(ST,)),
    OutputSpec("p_go_by_heading.tif", "p_go_by_heading", "uint8", P_GO_NODATA,
               "probability of GO crossing the cell in each heading (clockwise from grid north: the fraction of "
               f"Monte Carlo samples GO in that heading), stored in steps of {P_GO_STEP} (GDAL band scale)", "1",
               "AVERAGE", models=(ST,), band_fields=tuple(f"p_go_h{h:03d}" for h in HEADINGS_DEG),
               band_names=tuple(f"heading_{h:03d}" for h in HEADINGS_DEG), overviews=False, scale=P_GO_STEP),
)
#: the per-heading P(GO)'s file name (a stochastic run with the per-heading speeds writes it)
P_GO_BY_HEADING = "p_go_by_heading.tif"


#: the soil-class output's file name (a run whose soil classes are derived writes it)
SOIL_CLASSES = "uscs_class.tif"


def output_specs(intermediates: bool, model: str = ST, by_heading: bool = True, stochastic: bool = False,
                 soil_classes: bool = False) -> list:
    """The outputs a run of ``model`` writes (main ones, intermediates, the per-heading speeds, the
    stochastic outputs and the soil classes derived from texture, polygons or codes on request)."""
    specs = [o for o in OUTPUTS if (intermediates or not o.intermediate) and model in o.models
             and (by_heading or o.name != BY_HEADING) and (soil_classes or o.name != SOIL_CLASSES)]
    return specs + [o for o in STOCHASTIC_OUTPUTS if stochastic and model in o.models
                    and (by_heading or o.name != P_GO_BY_HEADING)]


#: Every file name a run of any model writes (to recognise a run folder that has no manifest).
RUN_FILES = tuple(o.name for o in OUTPUTS + STOCHASTIC_OUTPUTS) + tuple(
    o.style_name for o in OUTPUTS + STOCHASTIC_OUTPUTS if o.style_name) + tuple(
        o.categories_name for o in OUTPUTS if o.categories_name) + ("manifest.json", "quicklook.png", "stac-item.json")


def output_names(specs, quicklook: bool) -> list:
    """The files a run with ``specs`` writes (GeoTIFFs, their QGIS styles and category sidecars),
    manifest last."""
    styles = [s.style_name for s in specs if s.style_name] + [s.categories_name for s in specs if s.categories_name]
    return [s.name for s in specs] + styles + ["stac-item.json"] + (["quicklook.png"] if quicklook else []) + [
        "manifest.json"]


def tags(spec: OutputSpec, run) -> dict:
    """The GDAL metadata of an output of ``run`` (units, model, vehicle, software, code tables)."""
    t = {"units": spec.units, "model": run.model.name, "vehicle": run.vehicle.name,
         "software": f"ngnrmm-map {__version__}", "run_name": run.config.name}
    if spec.field == "limiting_factor":
        t["code_table"] = json.dumps(codes.LIMITING_FACTORS)
        for k, v in codes.LIMITING_FACTORS.items():
            t[f"CODE_{k}"] = v
        t["CODE_255"] = "nodata"
    if spec.field in ("go", "go_50_passes"):
        t["code_table"] = json.dumps({1: "GO", 0: "NOGO", 255: "nodata"})
        t.update(CODE_0="NOGO", CODE_1="GO", CODE_255="nodata")
    return t
