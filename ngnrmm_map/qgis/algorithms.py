"""The algorithms of the ``ngnrmm`` provider: map, route, travel-time, compare, predict."""

from __future__ import annotations

import json
import os

from qgis.core import (QgsCoordinateTransform, QgsProcessing, QgsProcessingException, QgsProcessingOutputFile,
                       QgsProcessingOutputRasterLayer, QgsProcessingOutputVectorLayer, QgsProcessingParameterBoolean,
                       QgsProcessingParameterEnum, QgsProcessingParameterFeatureSource, QgsProcessingParameterField,
                       QgsProcessingParameterFile, QgsProcessingParameterFileDestination,
                       QgsProcessingParameterFolderDestination, QgsProcessingParameterNumber,
                       QgsProcessingParameterPoint, QgsProcessingParameterRasterDestination,
                       QgsProcessingParameterRasterLayer, QgsProcessingParameterString,
                       QgsProcessingParameterVectorLayer, QgsProcessingUtils)

from . import commands, configs
from .algorithm import CliAlgorithm, load_on_completion

FOLDER = QgsProcessingParameterFile.Folder
#: the map outputs returned as results of their own (every .tif of the run is added to the project)
MAP_RESULTS = {"GO_NOGO": "go_nogo.tif", "SPEED_MADE_GOOD": "speed_made_good_kph.tif",
               "LIMITING_FACTOR": "limiting_factor.tif"}


def _overwrite(alg):
    alg.addParameter(QgsProcessingParameterBoolean("OVERWRITE", "Replace existing outputs", defaultValue=True))


class MapAlgorithm(CliAlgorithm):
    COMMAND, CLI, TITLE = "map", "run", "Mobility map (run)"
    HELP = ("GO/NOGO, speed made good and the limiting factor of a vehicle on a theatre: from a run configuration "
            "YAML, or from the layers given here (DEM, soil polygons with their USCS field or a USCS class raster, "
            "moisture [%] and dry density [g/cm3] as rasters or constants). The run folder's maps are added to the "
            "project with their styles.")
    CHOICE_CONFIG = "(the configuration's)"

    def initAlgorithm(self, config=None):  # noqa: N802
        p = self.addParameter
        p(QgsProcessingParameterFile("CONFIG", "Run configuration (YAML; leave empty to map the layers below)",
                                     fileFilter="YAML (*.yaml *.yml)", optional=True))
        p(QgsProcessingParameterRasterLayer("DEM", "DEM (the grid of the map)", optional=True))
        p(QgsProcessingParameterVectorLayer("SOIL", "Soil polygons", [QgsProcessing.TypeVectorPolygon],
                                            optional=True))
        p(QgsProcessingParameterField("SOIL_FIELD", "USCS class field of the soil polygons", "USCS", "SOIL",
                                      optional=True))
        p(QgsProcessingParameterRasterLayer("USCS", "USCS class raster (instead of soil polygons)", optional=True))
        p(QgsProcessingParameterRasterLayer("MOISTURE", "Moisture raster [gravimetric %]", optional=True))
        p(QgsProcessingParameterNumber("MOISTURE_VALUE", "Moisture where no raster is given [%]",
                                       QgsProcessingParameterNumber.Double, 15.0, minValue=0.0, maxValue=200.0))
        p(QgsProcessingParameterRasterLayer("DENSITY", "Dry density raster [g/cm3]", optional=True))
        p(QgsProcessingParameterNumber("DENSITY_VALUE", "Dry density where no raster is given [g/cm3]",
                                       QgsProcessingParameterNumber.Double, 1.5, minValue=0.1, maxValue=3.0))
        p(QgsProcessingParameterRasterLayer("TEMPERATURE", "Soil temperature raster [degC] (default 20)",
                                            optional=True))
        p(QgsProcessingParameterRasterLayer("LAYER_DEPTH", "Strength-layer depth raster [m] (default none)",
                                            optional=True))
        p(QgsProcessingParameterEnum("VEHICLE", "Vehicle (packaged)", [self.CHOICE_CONFIG, *configs.VEHICLES],
                                     defaultValue=0))
        p(QgsProcessingParameterEnum("MODEL", "Soil model", [self.CHOICE_CONFIG, *configs.MODELS], defaultValue=0))
        p(QgsProcessingParameterBoolean("INTERMEDIATES", "Also write the intermediate maps (sinkage, slip, ...)",
                                        defaultValue=False))
        p(QgsProcessingParameterBoolean("QUICKLOOK", "Draw quicklook.png", defaultValue=True))
        p(QgsProcessingParameterBoolean("BY_HEADING", "Also write the speeds by heading (for a folder routed many "
                                        "times; without, each route computes them)", defaultValue=False))
        _overwrite(self)
        p(QgsProcessingParameterFolderDestination("OUTPUT_FOLDER", "Run folder"))
        for key, name in MAP_RESULTS.items():
            self.addOutput(QgsProcessingOutputRasterLayer(key, name))
        self.addOutput(QgsProcessingOutputFile("MANIFEST", "manifest.json"))

    def _choice(self, parameters, name, options, context):
        i = self.parameterAsEnum(parameters, name, context)
        return options[i - 1] if i > 0 else None

    def _layers_config(self, parameters, context, out, vehicle, model):
        def raster(name):
            lyr = self.parameterAsRasterLayer(parameters, name, context)
            return None if lyr is None else lyr.source()

        dem = raster("DEM")
        soil = self.parameterAsVectorLayer(parameters, "SOIL", context)
        if dem is None or (soil is None and raster("USCS") is None):
            raise QgsProcessingException("give a run configuration, or a DEM and a soil layer (polygons with a "
                                         "USCS field, or a USCS class raster)")
        try:
            cfg = configs.map_config(
                dem, out, raster("MOISTURE") or self.parameterAsDouble(parameters, "MOISTURE_VALUE", context),
                raster("DENSITY") or self.parameterAsDouble(parameters, "DENSITY_VALUE", context),
                vehicle or configs.VEHICLES[0], soil=None if soil is None else soil.source(),
                soil_field=self.parameterAsString(parameters, "SOIL_FIELD", context) or "USCS",
                uscs_raster=None if soil is not None else raster("USCS"), temperature=raster("TEMPERATURE"),
                layer_depth=raster("LAYER_DEPTH"), model=model,
                intermediates=self.parameterAsBoolean(parameters, "INTERMEDIATES", context))
        except ValueError as exc:
            raise QgsProcessingException(str(exc)) from None
        return str(configs.write_config(cfg, QgsProcessingUtils.tempFolder()))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        out = self.parameterAsFileOutput(parameters, "OUTPUT_FOLDER", context)
        vehicle = self._choice(parameters, "VEHICLE", configs.VEHICLES, context)
        model = self._choice(parameters, "MODEL", configs.MODELS, context)
        config = self.parameterAsFile(parameters, "CONFIG", context)
        if config:
            if self.parameterAsRasterLayer(parameters, "DEM", context) is not None:
                feedback.pushWarning("a run configuration is given: the layers chosen are not used")
        else:
            config = self._layers_config(parameters, context, out, vehicle, model)
            feedback.pushInfo(f"run configuration: {config}")
        args = commands.run_args(config, out, overwrite=self.parameterAsBoolean(parameters, "OVERWRITE", context),
                                 vehicle=vehicle, model=model,
                                 intermediates=True if self.parameterAsBoolean(parameters, "INTERMEDIATES",
                                                                               context) else None,
                                 quicklook=self.parameterAsBoolean(parameters, "QUICKLOOK", context),
                                 by_heading=True if self.parameterAsBoolean(parameters, "BY_HEADING", context)
                                 else None)
        result = self.run_command(args, feedback)
        folder = result.outputs[0] if result.outputs else out
        manifest = os.path.join(folder, "manifest.json")
        with open(manifest, encoding="utf-8") as fh:
            names = json.load(fh).get("outputs", [])
        for name in names:
            if name.endswith(".tif"):
                load_on_completion(context, os.path.join(folder, name), os.path.splitext(name)[0])
        results = {"OUTPUT_FOLDER": folder, "MANIFEST": manifest}
        results.update({k: os.path.join(folder, n) for k, n in MAP_RESULTS.items() if n in names})
        return results


def _gpkg(path: str) -> str:
    return path if path.lower().endswith(".gpkg") else path + ".gpkg"


class _PointsAlgorithm(CliAlgorithm):
    """route and travel-time: a run folder and points (in the points' CRS, the command's --crs)."""

    def _run_dir(self, extra=()):
        self.addParameter(QgsProcessingParameterFile("RUN_DIR", "Run folder (of ngnrmm-map run)",
                                                     behavior=FOLDER))
        for key, title in extra:
            self.addParameter(QgsProcessingParameterPoint(key, title))
        self.addParameter(QgsProcessingParameterFeatureSource(
            "AVOID", "Areas to avoid (polygons: every cell they touch is closed)",
            [QgsProcessing.TypeVectorPolygon], optional=True))
        _overwrite(self)

    def _points(self, parameters, context, keys):
        crs = self.parameterAsPointCrs(parameters, keys[0], context)
        pts = [self.parameterAsPoint(parameters, k, context, crs) for k in keys]
        return [(p.x(), p.y()) for p in pts], (crs.authid() if crs.isValid() and crs.authid() else None)

    def _avoid(self, parameters, context, feedback):
        """The areas to avoid as a file the command reads (exported to a GeoPackage when the layer is
        not one, e.g. a memory layer, a selection or a layer of a multi-layer file), or None."""
        if self.parameterAsSource(parameters, "AVOID", context) is None:
            return None
        return self.parameterAsCompatibleSourceLayerPath(parameters, "AVOID", context, ["gpkg", "shp", "geojson"],
                                                         "gpkg", feedback)


class RouteAlgorithm(_PointsAlgorithm):
    COMMAND, TITLE = "route", "Least-time route"
    HELP = ("The least-time route between two points over a run's direction-dependent speeds (a GeoPackage line), "
            "through via points in the order of their features, around areas to avoid. On a stochastic run: a "
            "least P(GO) per move and the mean or 10th-percentile speeds of the samples; a column of vehicles "
            "through the run's multi-pass term.")

    def initAlgorithm(self, config=None):  # noqa: N802
        self._run_dir((("FROM", "Start"), ("TO", "End")))
        self.addParameter(QgsProcessingParameterFeatureSource(
            "VIA", "Via points (visited in the order of their features)", [QgsProcessing.TypeVectorPoint],
            optional=True))
        self.addParameter(QgsProcessingParameterNumber(
            "MIN_P_GO", "Stochastic run: least fraction of samples GO in every cell of a move (0: none)",
            QgsProcessingParameterNumber.Double, defaultValue=0.0, minValue=0.0, maxValue=1.0))
        self.addParameter(QgsProcessingParameterEnum(
            "OBJECTIVE", "Speeds searched", ["the run's speeds by heading", "stochastic run: mean over the samples",
                                             "stochastic run: 10th percentile over the samples"], defaultValue=0))
        self.addParameter(QgsProcessingParameterNumber(
            "VEHICLES", "Vehicles in a column in one track (1: a single vehicle)",
            QgsProcessingParameterNumber.Integer, defaultValue=1, minValue=1))
        self.addParameter(QgsProcessingParameterFileDestination("OUTPUT", "Route", "GeoPackage (*.gpkg)"))

    def _via(self, parameters, context, crs_id):
        """The via points' coordinates in the start point's CRS, in the order of the features."""
        source = self.parameterAsSource(parameters, "VIA", context)
        if source is None:
            return []
        crs = self.parameterAsPointCrs(parameters, "FROM", context)
        if not crs_id:
            raise QgsProcessingException("via points need a start point with a known CRS")
        to_points = QgsCoordinateTransform(source.sourceCrs(), crs, context.transformContext())
        out = []
        for feature in source.getFeatures():
            geom = feature.geometry()
            if geom.isNull() or geom.isEmpty():
                continue
            geom.transform(to_points)
            parts = geom.asMultiPoint() if geom.isMultipart() else [geom.asPoint()]
            out += [(p.x(), p.y()) for p in parts]
        return out

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        (start, end), crs = self._points(parameters, context, ("FROM", "TO"))
        out = _gpkg(self.parameterAsFileOutput(parameters, "OUTPUT", context))
        run_dir = self.parameterAsFile(parameters, "RUN_DIR", context)
        objective = self.parameterAsEnum(parameters, "OBJECTIVE", context)
        min_p_go = self.parameterAsDouble(parameters, "MIN_P_GO", context)
        vehicles = self.parameterAsInt(parameters, "VEHICLES", context)
        args = commands.route_args(run_dir, start, end, out, crs=crs, overwrite=self.parameterAsBoolean(
            parameters, "OVERWRITE", context), via=self._via(parameters, context, crs),
            avoid=self._avoid(parameters, context, feedback), min_p_go=min_p_go if min_p_go > 0 else None,
            objective=configs.OBJECTIVES[objective - 1] if objective > 0 else None,
            vehicles=vehicles if vehicles > 1 else None)
        result = self.run_command(args, feedback)
        out = result.outputs[0] if result.outputs else out
        load_on_completion(context, out, "route", vector=True)
        return {"OUTPUT": out}


class TravelTimeAlgorithm(_PointsAlgorithm):
    COMMAND, TITLE = "travel-time", "Travel time from a point"
    HELP = ("Least travel time [s] from one point to every cell of a run (a GeoTIFF; -9999 where unreachable), "
            "around areas to avoid; optionally the isochrones, the areas reachable within given times, as "
            "polygons (a GeoPackage, layer isochrones, attribute time_s).")

    def initAlgorithm(self, config=None):  # noqa: N802
        self._run_dir((("FROM", "Origin"),))
        self.addParameter(QgsProcessingParameterString(
            "ISOCHRONES", "Isochrone times [s], e.g. 300,600,900 (empty: none)", defaultValue="", optional=True))
        self.addParameter(QgsProcessingParameterRasterDestination("OUTPUT", "Travel time [s]"))
        self.addParameter(QgsProcessingParameterFileDestination(
            "ISOCHRONES_OUTPUT", "Isochrones", "GeoPackage (*.gpkg)", optional=True, createByDefault=False))
        self.addOutput(QgsProcessingOutputVectorLayer("ISOCHRONES_LAYER", "Isochrones"))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        (origin,), crs = self._points(parameters, context, ("FROM",))
        out = self.parameterAsOutputLayer(parameters, "OUTPUT", context)
        run_dir = self.parameterAsFile(parameters, "RUN_DIR", context)
        times = (self.parameterAsString(parameters, "ISOCHRONES", context) or "").strip()
        iso = self.parameterAsFileOutput(parameters, "ISOCHRONES_OUTPUT", context) if times else ""
        if times and not iso:
            iso = os.path.join(QgsProcessingUtils.tempFolder(), "isochrones.gpkg")
        iso = _gpkg(iso) if iso else None
        self.run_command(commands.travel_time_args(
            run_dir, origin, out, crs=crs, overwrite=self.parameterAsBoolean(parameters, "OVERWRITE", context),
            avoid=self._avoid(parameters, context, feedback), isochrones=times or None, isochrones_out=iso), feedback)
        results = {"OUTPUT": out}              # Processing adds it to the project (a destination parameter)
        if iso:
            load_on_completion(context, iso, "isochrones", vector=True)
            results.update(ISOCHRONES_OUTPUT=iso, ISOCHRONES_LAYER=iso)
        return results


class CompareAlgorithm(CliAlgorithm):
    COMMAND, TITLE = "compare", "Compare two runs"
    HELP = ("GO agreement (both GO, both NOGO, A-only GO, B-only GO) and the speed difference A - B of two run "
            "folders on one grid, with summary.csv and compare.json.")

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFile("RUN_A", "Run folder A", behavior=FOLDER))
        self.addParameter(QgsProcessingParameterFile("RUN_B", "Run folder B", behavior=FOLDER))
        self.addParameter(QgsProcessingParameterBoolean("QUICKLOOK", "Draw quicklook.png", defaultValue=True))
        _overwrite(self)
        self.addParameter(QgsProcessingParameterFolderDestination("OUTPUT_FOLDER", "Comparison folder"))
        self.addOutput(QgsProcessingOutputRasterLayer("GO_AGREEMENT", "go_agreement.tif"))
        self.addOutput(QgsProcessingOutputRasterLayer("SMG_DIFFERENCE", "smg_difference_kph.tif"))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        out = self.parameterAsFileOutput(parameters, "OUTPUT_FOLDER", context)
        self.run_command(commands.compare_args(
            self.parameterAsFile(parameters, "RUN_A", context), self.parameterAsFile(parameters, "RUN_B", context),
            out, overwrite=self.parameterAsBoolean(parameters, "OVERWRITE", context),
            quicklook=self.parameterAsBoolean(parameters, "QUICKLOOK", context)), feedback)
        results = {"OUTPUT_FOLDER": out}
        for key, name in (("GO_AGREEMENT", "go_agreement.tif"), ("SMG_DIFFERENCE", "smg_difference_kph.tif")):
            path = os.path.join(out, name)
            if os.path.isfile(path):
                load_on_completion(context, path, os.path.splitext(name)[0])
                results[key] = path
        return results


class PredictAlgorithm(CliAlgorithm):
    COMMAND, TITLE = "predict", "Predict a table of conditions"
    HELP = ("The model on each row of a conditions CSV (uscs, moisture_pct, dry_density_g_cm3, vehicle or wheel, "
            "slope_pct, ...): a predictions CSV; with samples, P(GO) and speed percentiles.")

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFile("CONDITIONS", "Conditions table", fileFilter="CSV (*.csv)"))
        self.addParameter(QgsProcessingParameterEnum("MODEL", "Soil model", ["(the default)", *configs.MODELS],
                                                     defaultValue=0))
        self.addParameter(QgsProcessingParameterNumber("SAMPLES", "Monte Carlo samples per row (0: none)",
                                                       QgsProcessingParameterNumber.Integer, 0, minValue=0,
                                                       maxValue=100000))
        self.addParameter(QgsProcessingParameterNumber("SEED", "Seed of the draws",
                                                       QgsProcessingParameterNumber.Integer, 0, minValue=0))
        _overwrite(self)
        self.addParameter(QgsProcessingParameterFileDestination("OUTPUT", "Predictions", "CSV (*.csv)"))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        i = self.parameterAsEnum(parameters, "MODEL", context)
        out = self.parameterAsFileOutput(parameters, "OUTPUT", context)
        self.run_command(commands.predict_args(
            self.parameterAsFile(parameters, "CONDITIONS", context), out,
            model=configs.MODELS[i - 1] if i > 0 else None,
            samples=self.parameterAsInt(parameters, "SAMPLES", context),
            seed=self.parameterAsInt(parameters, "SEED", context),
            overwrite=self.parameterAsBoolean(parameters, "OVERWRITE", context)), feedback)
        load_on_completion(context, out, "predictions", vector=True)
        return {"OUTPUT": out}


ALGORITHMS = (MapAlgorithm, RouteAlgorithm, TravelTimeAlgorithm, CompareAlgorithm, PredictAlgorithm)
