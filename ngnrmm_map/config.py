"""Typed, validated configuration: vehicles, model options and runs (YAML in, clear errors out).

Relative paths in a run configuration resolve against its ``base_dir``, which is itself relative
to the folder of the configuration file (default: that folder).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, Optional, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .codes import DEFAULT_USCS_CODES, canonical_class, known_class_names
from .errors import ConfigError

GRAVITY = 9.80665  # m/s^2


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# --------------------------------------------------------------------------- vehicle
class Wheel(_Strict):
    radius_m: float = Field(gt=0, le=3.0, description="unloaded tire radius [m]")
    width_m: float = Field(gt=0, le=2.0, description="tire section width b [m]")
    tire_deflection_m: float = Field(0.0, ge=0, description="tire deflection delta on soil [m]; 0 = rigid")
    lug_fraction: float = Field(0.3, ge=0, le=1, description="fraction of the contact shearing soil on soil (lugs)")
    section_height_m: Optional[float] = Field(None, gt=0, description="tire section height h [m]")


class Powertrain(_Strict):
    engine_power_kW: float = Field(gt=0, description="net engine power [kW]")
    drivetrain_efficiency: float = Field(0.8, gt=0, le=1, description="engine-to-wheel efficiency eta [-]")


class FirmSurface(_Strict):
    traction_coef: float = Field(0.75, gt=0, le=1.5, description="peak tire traction coefficient on a firm surface [-]")
    slip_ref: float = Field(0.05, gt=0, le=1, description="slip scale of the firm-surface slip curve [-]")


class Provenance(_Strict):
    status: Literal["sourced", "representative"] = "representative"
    sources: list[str] = Field(default_factory=list)
    notes: str = ""


class Track(_Strict):
    """Track geometry for the tracked mobility index of the cone-index model."""

    length_in_contact_m: float = Field(gt=0, description="track length in contact with the ground [m]")
    width_m: float = Field(gt=0, description="track (shoe) width [m]")
    bogies_in_contact: int = Field(ge=1, description="road wheels (bogies) in contact, both tracks")
    shoe_area_m2: float = Field(gt=0, description="area of one track shoe [m2]")
    grouser_height_m: float = Field(0.0, ge=0, description="grouser height [m]")


class ConeIndexVehicle(_Strict):
    """What the legacy NRMM mobility index needs beyond the wheel section (all optional).

    Absent values derive from the rest of the vehicle: section width = ``wheel.width_m``,
    outside diameter = 2 ``wheel.radius_m``, section height = ``wheel.section_height_m``,
    deflection ratio = ``wheel.tire_deflection_m`` / section height, clearance =
    ``ground_clearance_m``, hp per short ton from ``powertrain.engine_power_kW`` and ``mass_kg``.
    """

    tracked: bool = False
    tire_section_width_m: Optional[float] = Field(None, gt=0, le=2.0)
    tire_diameter_m: Optional[float] = Field(None, gt=0, le=6.0, description="tire outside diameter [m]")
    tire_section_height_m: Optional[float] = Field(None, gt=0, le=2.0)
    deflection_ratio: Optional[float] = Field(None, gt=0, lt=1, description="tire deflection / section height [-]")
    clearance_m: Optional[float] = Field(None, gt=0)
    chains: bool = False
    transmission: Literal["automatic", "manual"] = "automatic"
    hp_per_ton: Optional[float] = Field(None, gt=0, description="engine hp per short ton of gross weight")
    track: Optional[Track] = None

    @model_validator(mode="after")
    def _track_if_tracked(self):
        if self.tracked and self.track is None:
            raise ValueError("a tracked vehicle needs a 'track' section (length_in_contact_m, width_m, "
                             "bogies_in_contact, shoe_area_m2)")
        return self


class VehicleConfig(_Strict):
    """A wheeled vehicle (all axles driven)."""

    name: str
    description: str = ""
    provenance: Provenance = Provenance()
    mass_kg: float = Field(gt=0, description="gross vehicle mass [kg]")
    n_axles: int = Field(ge=1, le=8)
    wheelbase_m: Optional[float] = Field(None, gt=0)
    wheel: Wheel
    ground_clearance_m: float = Field(gt=0, description="belly clearance [m]")
    powertrain: Powertrain
    max_speed_kph: float = Field(gt=0, le=200)
    min_speed_kph: float = Field(2.0, ge=0, description="below this the cell is NOGO [km/h]")
    design_slip: float = Field(0.2, gt=0, le=1, description="slip at which traction capability is rated [-]")
    vehicle_resistance_coef: float = Field(0.02, ge=0, le=0.5, description="running gear / powertrain rolling resistance mu_vehicle (pavement coast-down) [-]")
    firm_surface: FirmSurface = FirmSurface()
    cone_index: Optional[ConeIndexVehicle] = Field(None, description="legacy NRMM cone-index model inputs")

    @property
    def weight_N(self) -> float:
        return self.mass_kg * GRAVITY

    @property
    def n_wheels(self) -> int:
        return 2 * self.n_axles

    @property
    def wheel_load_N(self) -> float:
        """Static load per wheel on level ground, W / (2 N) [N]."""
        return self.weight_N / self.n_wheels


# --------------------------------------------------------------------------- model options
NonSoilBehaviour = Literal["nogo", "firm"]


ModelName = Literal["simple_terramechanics", "cone_index"]


class ModelOptions(_Strict):
    """Options of the Simple Terramechanics model (a model config file holds these keys).

    ``name`` selects the soil model: Simple Terramechanics (default) or the legacy NRMM
    cone-index model (``ngnrmm_map.cone_index_model``), which uses ``frozen_below_c`` and
    ``non_soil`` the same way and ignores the ST-specific options.
    """

    name: ModelName = "simple_terramechanics"
    pressure_sinkage: Literal["bekker", "bernstein"] = "bekker"
    second_layer: bool = True
    frozen_below_c: float = Field(-1.0, description="soil colder than this behaves as a firm surface [degC]")
    non_soil: dict[str, NonSoilBehaviour] = Field(
        default_factory=lambda: {"water": "nogo", "rock_paved": "firm", "urban": "firm"})
    extensions: list[dict[str, Any]] = Field(default_factory=list, description="named model terms (validate)")
    pass_number: int = Field(1, ge=1, description="pass of the mapped vehicle in a column (1 = first vehicle)")

    @field_validator("non_soil")
    @classmethod
    def _check_non_soil(cls, v):
        for k in v:
            if k not in ("water", "rock_paved", "urban"):
                raise ValueError(f"unknown non-soil class '{k}' (known: water, rock_paved, urban)")
        return {**{"water": "nogo", "rock_paved": "firm", "urban": "firm"}, **v}


# --------------------------------------------------------------------------- run
class VectorClasses(_Strict):
    path: str
    field: str = "USCS"
    layer: Optional[str] = None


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


class Inputs(_Strict):
    dem: str
    uscs: Union[str, VectorClasses, RasterClasses]
    moisture: Union[str, float]
    density: Union[str, float]
    temperature: Union[str, float]
    layer_depth: Union[str, float]


class GridSpec(_Strict):
    like: Optional[str] = None
    crs: Optional[str] = None
    resolution: Optional[float] = Field(None, gt=0)
    bounds: Optional[tuple[float, float, float, float]] = None

    @model_validator(mode="after")
    def _one_way(self):
        if self.like is None and (self.crs is None or self.resolution is None or self.bounds is None):
            raise ValueError("give either 'like: <input name>' or all of crs, resolution and bounds")
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            if not (x1 > x0 and y1 > y0):
                raise ValueError("bounds must be [xmin, ymin, xmax, ymax] with xmax > xmin and ymax > ymin")
        return self


class Outputs(_Strict):
    dir: str = "out"
    intermediates: bool = False
    quicklook: bool = True


class RunConfig(_Strict):
    name: str
    base_dir: Optional[str] = None
    grid: GridSpec = GridSpec(like="dem")
    inputs: Inputs
    vehicle: str
    database: str
    model: ModelOptions = ModelOptions()
    model_config_path: Optional[str] = Field(None, alias="model_config")
    outputs: Outputs = Outputs()
    chunks: int = Field(512, ge=16, le=8192)

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    @field_validator("model", mode="before")
    @classmethod
    def _model_by_name(cls, v):
        return {"name": v} if isinstance(v, str) else v


# --------------------------------------------------------------------------- loading
def _format_validation(err: ValidationError, path, model_cls) -> str:
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "(top level)"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            parent = model_cls
            for p in e["loc"][:-1]:
                f = getattr(parent, "model_fields", {}).get(p)
                ann = getattr(f, "annotation", None) if f else None
                parent = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
                if parent is None:
                    break
            valid = sorted(parent.model_fields) if parent is not None else []
            msg = f"unknown key (valid keys: {', '.join(valid)})" if valid else "unknown key"
        lines.append(f"  {loc}: {msg}")
    return f"{path}: invalid configuration\n" + "\n".join(lines)


def read_yaml(path) -> dict:
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{p}: configuration file not found")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping of keys at the top level")
    return data


def _validate(cls, data, path):
    try:
        return cls.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_validation(exc, path, cls)) from None


def load_vehicle(path) -> VehicleConfig:
    return _validate(VehicleConfig, read_yaml(path), path)


def load_model_options(path) -> ModelOptions:
    data = read_yaml(path)
    data = data.get("model", data)
    data = {"name": data} if isinstance(data, str) else data
    return _validate(ModelOptions, data, path)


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
        self.vehicle_path = self.resolve(config.vehicle)
        self.vehicle = load_vehicle(self.vehicle_path)
        self.database_path = self.resolve(config.database)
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
        if isinstance(v, (int, float)):
            return None
        if isinstance(v, str):
            return self.resolve(v)
        return self.resolve(v.path)


def load_run(path, model_override=None, model_name=None) -> ResolvedRun:
    """Load a run; ``model_override`` is a model config file, ``model_name`` a model by name."""
    cfg = _validate(RunConfig, read_yaml(path), path)
    return ResolvedRun(path, cfg, model_override, model_name)


__all__ = ["VehicleConfig", "ModelOptions", "RunConfig", "ResolvedRun", "load_run", "load_vehicle",
           "load_model_options", "GRAVITY", "DEFAULT_USCS_CODES"]
