"""Run configuration (inputs, grid, outputs) and the resolved run with its vehicle and model loaded."""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional, Union

from pydantic import ConfigDict, Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from ..codes import canonical_class, known_class_names
from ..errors import ConfigError
from ..resources import DEFAULT_DATABASE, resolve_database, resolve_vehicle
from .base import _Strict
from .loading import _validate, load_model_options, load_vehicle
from .model import ModelOptions
from .yaml_io import read_yaml

#: default of a run's ``max_cells``: the largest target grid it accepts
DEFAULT_MAX_CELLS = 2e9


#: file suffixes of a soil map given as vector polygons (``inputs.uscs: soils.gpkg``)
VECTOR_SUFFIXES = (".gpkg", ".shp", ".geojson", ".json", ".fgb")


class VectorClasses(_Strict):
    path: str
    field: str = "USCS"
    layer: Optional[str] = None

    @model_validator(mode="before")
    @classmethod
    def _a_vector(cls, v):
        # {path: classes.tif} names a class raster (RasterClasses), not polygons with a default field
        if isinstance(v, dict) and not {"field", "layer"} & set(v) and \
                Path(str(v.get("path", ""))).suffix.lower() not in VECTOR_SUFFIXES:
            raise PydanticCustomError("vector_form_type", "Input should be {path: soils.gpkg, field: F}")
        return v


class RasterClasses(_Strict):
    path: str
    codes: Optional[dict[int, str]] = None

    @field_validator("codes")
    @classmethod
    def _check_codes(cls, v):
        if v is None:
            return v
        out = {}
        for code, name in v.items():
            c = canonical_class(name)
            if c is None:
                raise ValueError(f"code {code}: unknown class '{name}' (known: {', '.join(known_class_names())})")
            out[int(code)] = c
        return out


class TextureLayers(_Strict):
    """Rasters from which the USCS class is derived per cell (``ngnrmm_map.soil.classify``):
    sand, silt and clay [% of the < 2 mm fraction], liquid limit and plasticity index [%], and
    optionally organic matter [% by weight] and gravel [% of the whole soil > 2 mm]."""

    sand: str
    silt: str
    clay: str
    liquid_limit: str
    plasticity_index: str
    organic_matter: Optional[str] = None
    gravel: Optional[str] = None


class TextureClasses(_Strict):
    """``{from_texture: {sand: PATH, silt: PATH, clay: PATH, liquid_limit: PATH, plasticity_index:
    PATH, organic_matter: PATH, gravel: PATH}}`` (the last two optional)."""

    from_texture: TextureLayers

    @model_validator(mode="before")
    @classmethod
    def _this_form(cls, v):
        # a mapping without 'from_texture' is another form of 'uscs' (a path with a field or codes):
        # a wrong-kind error here leaves the messages to the form that fits
        if isinstance(v, dict) and "from_texture" not in v:
            raise PydanticCustomError("texture_form_type", "Input should be {from_texture: {sand: ..., ...}}")
        return v

    @property
    def path(self) -> str:
        """The sand layer: the file that stands for the class layer (``grid: {like: uscs}``)."""
        return self.from_texture.sand


class LandCover(_Strict):
    """A land-cover class raster and its table: ``worldcover`` (ESA WorldCover codes), ``nlcd``
    (NLCD codes) or the path of a CSV with the same columns (docs/terrain-factors.md)."""

    path: str
    table: str = "worldcover"


class FineDem(_Strict):
    path: str


class Roughness(_Strict):
    """``{path: rms.tif}`` (RMS elevation [m] per cell) or ``{from_dem: {path: fine_dem.tif}}``
    (the detrended RMS of a finer DEM's cells within each cell)."""

    path: Optional[str] = None
    from_dem: Optional[FineDem] = None

    @model_validator(mode="after")
    def _one_source(self):
        if (self.path is None) == (self.from_dem is None):
            raise ValueError("give either 'path' (an RMS roughness raster [m]) or 'from_dem: {path: FINE_DEM}'")
        return self


#: the road classes a vehicle has an on-road speed for
ROAD_CLASSES = ("primary", "secondary", "track")


class Roads(_Strict):
    """Road lines (or polygons) burned onto the grid: ``class_field`` holds each feature's value,
    ``classes`` maps a value to a road class (features with another value are left out)."""

    path: str
    layer: Optional[str] = None
    class_field: str
    classes: dict[str, Literal["primary", "secondary", "track"]] = Field(min_length=1)

    @field_validator("classes", mode="before")
    @classmethod
    def _keys_as_text(cls, v):
        return {str(k): val for k, val in v.items()} if isinstance(v, dict) else v


class Inputs(_Strict):
    dem: str
    uscs: Union[str, VectorClasses, RasterClasses, TextureClasses]
    moisture: Union[str, float]
    density: Union[str, float]
    temperature: Union[str, float] = Field(20.0, description="soil temperature [degC]: a raster or a constant "
                                                               "(default 20, as predict's)")
    layer_depth: Optional[Union[str, float]] = Field(None, description="depth of the first significant strength "
                                                                       "layer [m]: a raster or a constant; null or "
                                                                       "omitted: no strength layer")
    # terrain beyond soil (optional; docs/terrain-factors.md)
    land_cover: Optional[LandCover] = None
    roughness: Optional[Roughness] = None
    water_depth: Optional[str] = Field(None, description="water depth raster [m]")
    roads: Optional[Roads] = None

    @field_validator("land_cover", mode="before")
    @classmethod
    def _land_cover_path(cls, v):
        return {"path": v} if isinstance(v, str) else v

    @field_validator("roughness", mode="before")
    @classmethod
    def _roughness_path(cls, v):
        return {"path": v} if isinstance(v, str) else v


class GridSpec(_Strict):
    """``{like: <layer>}``, ``{crs: utm}`` (optionally with ``like`` and ``resolution``), or explicit
    ``{crs, resolution, bounds}``."""

    like: Optional[str] = None
    crs: Optional[str] = None
    resolution: Optional[float] = Field(None, gt=0)
    bounds: Optional[tuple[float, float, float, float]] = None

    @property
    def is_utm(self) -> bool:
        return self.crs is not None and self.crs.strip().lower() == "utm"

    @model_validator(mode="after")
    def _one_way(self):
        if self.is_utm:
            if self.bounds is not None:
                raise ValueError("crs: utm takes the theatre from a layer's footprint; drop 'bounds' (or give an "
                                 "explicit crs such as EPSG:32616 with resolution and bounds)")
            return self
        if self.like is not None and (self.crs, self.resolution, self.bounds) != (None, None, None):
            raise ValueError("'like: <input name>' takes that layer's grid as it is; crs, resolution and bounds go "
                             "with an explicit grid (or use crs: utm with like and resolution)")
        if self.like is None and (self.crs is None or self.resolution is None or self.bounds is None):
            raise ValueError("give either 'like: <input name>', 'crs: utm', or all of crs, resolution and bounds")
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            if not (x1 > x0 and y1 > y0):
                raise ValueError("bounds must be [xmin, ymin, xmax, ymax] with xmax > xmin and ymax > ymin")
        return self


class Outputs(_Strict):
    dir: str = "out"
    intermediates: bool = False
    quicklook: bool = True
    by_heading: bool = Field(False, description="write speed_by_heading_kph.tif (8 headings; ST model); without "
                                                "it, route and travel-time compute the speeds from the run's inputs")


class TileCorrelation(_Strict):
    length_m: float = Field(gt=0, le=1e7, description="side of the square tiles that share one draw [m] (at most "
                                                      "10,000 km: larger than any theatre)")


class UncertaintySpec(_Strict):
    """Monte Carlo samples of the soil state and parameters (``ngnrmm_map.models.stochastic``)."""

    samples: int = Field(100, ge=1, le=100000, description="Monte Carlo samples per cell")
    seed: int = Field(0, ge=0, lt=2**63, description="seed of the counter-based draws")
    database: bool = Field(True, description="draw ST parameters from each database row's mean and std")
    moisture_sd_pct: Union[float, str] = Field(4.0, description="moisture standard deviation [%]: a number in "
                                                                "[0, 100] or a raster path")
    density_sd_g_cm3: Union[float, str] = Field(0.05, description="dry-density standard deviation [g/cm3]: a "
                                                                  "number in [0, 1] or a raster path")
    moisture_draws: Optional[str] = Field(
        None, description="a NetCDF of each sample's moisture deviation [%] per soil class on a lattice "
                          "(written by assimilate: a conditional simulation); where it has a class, it replaces "
                          "moisture_sd_pct's draws")
    correlation: Union[Literal["cell", "polygon", "class"], TileCorrelation] = Field(
        "polygon", description="the unit that shares one draw: cell | polygon (soil polygon; a raster soil map's "
                               "class) | class | {length_m: L} (square tiles)")

    @field_validator("moisture_sd_pct", "density_sd_g_cm3")
    @classmethod
    def _non_negative(cls, v, info):
        if isinstance(v, (int, float)):
            if not v >= 0:
                raise ValueError("a standard deviation must be >= 0")
            top = 100.0 if info.field_name == "moisture_sd_pct" else 1.0
            if v > top:
                raise ValueError(f"a standard deviation of {v:g} is beyond any soil's spread (at most {top:g}: "
                                 + ("100 %-points of moisture" if top == 100.0 else "1 g/cm3 of dry density, "
                                    "the whole physical range's width") + ")")
        return v

    def settings(self, samples=None, seed=None):
        """The kernel's :class:`~ngnrmm_map.models.stochastic.Uncertainty` (``samples``, ``seed``: CLI overrides)."""
        from ..models.stochastic import Uncertainty

        corr = self.correlation
        return Uncertainty(samples=int(samples or self.samples), seed=int(self.seed if seed is None else seed),
                           database=self.database, moisture_sd_pct=self.moisture_sd_pct,
                           density_sd_g_cm3=self.density_sd_g_cm3,
                           correlation=corr if isinstance(corr, str) else "tile",
                           length_m=0.0 if isinstance(corr, str) else corr.length_m,
                           moisture_draws=self.moisture_draws)


class RunConfig(_Strict):
    name: str
    base_dir: Optional[str] = None
    grid: GridSpec = GridSpec(like="dem")
    inputs: Inputs
    vehicle: str = Field(description="a packaged vehicle name (light_utility_4x4, hmmwv_m1097, wheeled_8x8) or "
                                     "the path of a vehicle YAML")
    database: str = Field(DEFAULT_DATABASE, description="'default' (the packaged soil database) or the path of "
                                                        "a database CSV")
    model: ModelOptions = ModelOptions()
    model_config_path: Optional[str] = Field(None, alias="model_config")
    outputs: Outputs = Outputs()
    chunks: int = Field(512, ge=16, le=8192)
    max_cells: float = Field(DEFAULT_MAX_CELLS, gt=0, description="largest target grid accepted [cells]")
    uncertainty: Optional[UncertaintySpec] = Field(None, description="stochastic maps: P(GO) and speed percentiles")

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False)

    @field_validator("model", mode="before")
    @classmethod
    def _model_by_name(cls, v):
        return {"name": v} if isinstance(v, str) else v


class ResolvedRun:
    """A validated run configuration with its paths resolved and vehicle / model loaded."""

    def __init__(self, path, config: RunConfig, model_override: Optional[str] = None,
                 model_name: Optional[str] = None):
        self.path = Path(path)
        self.config = config
        base = self.path.parent
        if config.base_dir:
            base = (base / config.base_dir)
        self.base_dir = base.resolve()
        # a packaged name or a path against base_dir (ngnrmm_map.resources)
        try:
            self.vehicle_path = resolve_vehicle(config.vehicle, base_dir=self.base_dir)
            self.database_path = resolve_database(config.database, base_dir=self.base_dir)
        except ConfigError as exc:
            raise ConfigError(f"{self.path}: {exc}") from None
        self.vehicle = load_vehicle(self.vehicle_path)
        mc = model_override or config.model_config_path
        self.model_config_path = None
        self.model = config.model
        if mc:
            self.model_config_path = Path(mc) if model_override else self.resolve(mc)
            self.model = load_model_options(self.model_config_path)
        if model_name:
            self.model = _validate(ModelOptions, {**self.model.model_dump(), "name": model_name}, "--model")

    def resolve(self, p) -> Path:
        q = Path(p).expanduser()
        return q if q.is_absolute() else (self.base_dir / q)

    def input_path(self, name) -> Optional[Path]:
        v = getattr(self.config.inputs, name)
        if v is None or isinstance(v, (int, float)):
            return None
        if isinstance(v, str):
            return self.resolve(v)
        return self.resolve(v.path)


def load_run(path, model_override=None, model_name=None, vehicle=None) -> ResolvedRun:
    """Load a run; ``model_override`` is a model config file, ``model_name`` a model by name,
    ``vehicle`` a packaged vehicle name or a vehicle YAML path in place of the config's."""
    data = read_yaml(path)
    if vehicle is not None and isinstance(data, dict):
        data = {**data, "vehicle": str(vehicle)}
    cfg = _validate(RunConfig, data, path)
    return ResolvedRun(path, cfg, model_override, model_name)
