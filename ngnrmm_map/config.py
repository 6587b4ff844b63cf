"""Typed, validated configuration: vehicles, model options and runs (YAML in, clear errors out).

Relative paths in a run configuration resolve against its ``base_dir``, which is itself relative
to the folder of the configuration file (default: that folder).
"""

from __future__ import annotations

import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import yaml
from pydantic import (AfterValidator, BaseModel, ConfigDict, Field, PlainSerializer, ValidationError, create_model,
                      field_validator, model_validator)
from pydantic_core import PydanticCustomError

from .codes import DEFAULT_USCS_CODES, canonical_class, known_class_names
from .errors import ConfigError
from .resources import DEFAULT_DATABASE, resolve_database, resolve_vehicle
from .physics.extensions import CATALOGUE, WHEEL_QUANTITIES

GRAVITY = 9.80665  # m/s^2

#: default of a run's ``max_cells``: the largest target grid it accepts
DEFAULT_MAX_CELLS = 2e9

#: a configuration file larger than this is refused [bytes]
MAX_CONFIG_BYTES = 1 << 20
#: alias uses (``*name``, including merge keys) a configuration file may hold
MAX_YAML_ALIASES = 100
#: nodes a configuration may hold once every alias is expanded
MAX_YAML_NODES = 100_000
#: nesting depth of mappings and lists a configuration may reach
MAX_YAML_DEPTH = 64


class _Strict(BaseModel):
    # unknown keys are errors; every float must be finite (.nan / .inf are refused, naming the key)
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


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


# --------------------------------------------------------------------------- model extensions
def _mechanism_entry(m) -> type:
    """Typed model of one catalogue mechanism's entry: ``{name, parameters: {<its parameters>}}``.

    Parameters may be omitted (the term then uses its neutral default); unknown ones are errors
    that list the mechanism's parameters.
    """
    camel = "".join(w.title() for w in m.name.split("_"))
    params = create_model(f"{camel}Parameters", __base__=_Strict, __doc__=f"Parameters of '{m.name}': {m.doc}.",
                          **{p: (float, Field(None, description=f"bounds {b}")) for p, b in zip(m.parameters, m.bounds)})
    return create_model(f"{camel}Extension", __base__=_Strict, __doc__=f"Extension '{m.name}' ({m.reference}).",
                        name=(Literal[m.name], ...), parameters=(params, Field(None)))


class EmpiricalExtension(_Strict):
    """A fitted, labelled correction of one output quantity against one covariate (``validate``).

    The correction is the hinge function ``physics.extensions.hinge_eval`` of the standardised
    covariate; relative to (|value| + relative_eps) when ``relative_eps`` is given.
    """

    name: Literal["empirical"]
    quantity: Literal[WHEEL_QUANTITIES]  # type: ignore[valid-type]
    covariate: str = Field(min_length=1)
    relative_eps: Optional[float] = Field(None, ge=0)
    x_mean: float
    x_scale: float = Field(gt=0)
    knots: list[float]
    coefficients: list[float]

    @model_validator(mode="after")
    def _sizes(self):
        if len(self.coefficients) != len(self.knots) + 2:
            raise ValueError(f"an empirical correction with {len(self.knots)} knots needs {len(self.knots) + 2} "
                             f"coefficients, got {len(self.coefficients)}")
        return self


#: the typed entry of each extension name (the catalogue of ``physics.extensions`` plus 'empirical')
EXTENSION_ENTRIES: dict[str, type] = {**{n: _mechanism_entry(m) for n, m in CATALOGUE.items()},
                                      "empirical": EmpiricalExtension}


def _as_plain_dict(entry: BaseModel) -> dict:
    # consumers read entries as dicts (e["name"], e.get("parameters", {})): keep what was written
    return entry.model_dump(exclude_unset=True)


#: one validated extension entry, stored as the plain dict that was written
ExtensionSpec = Annotated[
    Union[tuple(EXTENSION_ENTRIES.values())],  # type: ignore[valid-type]
    Field(discriminator="name"),
    AfterValidator(_as_plain_dict),
    PlainSerializer(lambda d: dict(d), return_type=dict[str, Any]),
]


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
    extensions: list[ExtensionSpec] = Field(default_factory=list, description="named model terms (validate)")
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


class Inputs(_Strict):
    dem: str
    uscs: Union[str, VectorClasses, RasterClasses, TextureClasses]
    moisture: Union[str, float]
    density: Union[str, float]
    temperature: Union[str, float]
    layer_depth: Union[str, float]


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

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False)

    @field_validator("model", mode="before")
    @classmethod
    def _model_by_name(cls, v):
        return {"name": v} if isinstance(v, str) else v


# --------------------------------------------------------------------------- loading
def _members(t) -> list:
    """The alternatives of an annotation (Optional / Union / Annotated unwrapped)."""
    origin = typing.get_origin(t)
    if origin is Annotated:
        return _members(typing.get_args(t)[0])
    if origin is Union:
        return [m for a in typing.get_args(t) for m in _members(a)]
    return [t]


def _is_model(t) -> bool:
    return isinstance(t, type) and issubclass(t, BaseModel)


def _tag_of(model) -> Optional[str]:
    f = model.model_fields.get("name")
    args = typing.get_args(f.annotation) if f is not None and typing.get_origin(f.annotation) is Literal else ()
    return args[0] if len(args) == 1 else None


def _walk(model_cls, loc):
    """Follow a pydantic error location through the configuration models.

    Returns (display location, model class at the end of ``loc`` or None, union choices). List
    indices show as ``[i]``, fields as the keys users write (aliases); the tags of tagged unions
    (an extension's name) and the alternatives of plain unions (``str``, ``float``, a model's
    name) are not shown, but each plain-union alternative taken is listed in the choices as
    (position in ``loc``, alternative).
    """
    parts, cur, choices = [], [model_cls], []
    for i, p in enumerate(loc):
        members = [m for t in cur for m in _members(t)]
        models = [m for m in members if _is_model(m)]
        if isinstance(p, int):
            parts.append(f"[{p}]")
            cur = [a for m in members if typing.get_origin(m) in (list, tuple) for a in typing.get_args(m)[:1]]
            continue
        if len(members) > 1:
            tagged = [m for m in models if _tag_of(m) == p]
            if tagged:                                   # tagged union: the tag is the entry's name
                cur = tagged
                continue
            named = [m for m in models if m.__name__ == p]
            choices.append((i, p))
            if named:                                    # plain union: the model alternative taken
                cur = named
                continue
            if not any(p in m.model_fields for m in models):
                cur = []                                 # plain union: a scalar alternative (str, float)
                continue
        field = next((f for m in models for n, f in m.model_fields.items() if p in (n, f.alias)), None)
        if field is not None:
            parts.append(("." if parts else "") + (field.alias or p))
            cur = [field.annotation]
            continue
        dicts = [m for m in members if typing.get_origin(m) is dict]
        parts.append(("." if parts else "") + str(p))
        cur = [typing.get_args(d)[1] for d in dicts]
    models = [m for t in cur for m in _members(t) if _is_model(m)]
    return "".join(parts) or "(top level)", (models[0] if len(models) == 1 else None), choices


def _valid_keys(model) -> list:
    return sorted((f.alias or n) for n, f in model.model_fields.items())


def _is_type_error(e) -> bool:
    return e["type"].endswith("_type") or e["type"] in ("model_attributes_type", "literal_error")


def _prune_union_alternatives(errors, model_cls) -> list:
    """Of the errors of a plain union's alternatives, keep those of the alternatives that fit best.

    A value fails every alternative of ``Union[str, float]`` or ``Union[str, VectorClasses,
    RasterClasses]``; alternatives of the wrong kind (a type error at their root) are dropped
    when another gets further, and alternatives whose keys all exist beat those with unknown or
    missing keys.
    """
    first_choice = []
    for e in errors:
        _, _, choices = _walk(model_cls, e["loc"])
        first_choice.append(choices[0] if choices else None)
    groups: dict = {}
    for e, c in zip(errors, first_choice):
        if c is not None:
            groups.setdefault(tuple(e["loc"][:c[0]]), {}).setdefault(c[1], []).append(e)
    drop = set()
    for prefix, alts in groups.items():
        if len(alts) < 2:
            continue
        depth = len(prefix) + 1
        wrong_kind = {a for a, es in alts.items() if all(_is_type_error(x) and len(x["loc"]) == depth for x in es)}
        if len(wrong_kind) < len(alts):
            drop |= {(prefix, a) for a in wrong_kind}
        left = [a for a in alts if (prefix, a) not in drop]
        fitting = [a for a in left if not any(x["type"] in ("extra_forbidden", "missing") for x in alts[a])]
        if fitting and len(fitting) < len(left):
            drop |= {(prefix, a) for a in left if a not in fitting}
    return [e for e, c in zip(errors, first_choice)
            if c is None or (tuple(e["loc"][:c[0]]), c[1]) not in drop]


def _format_validation(err: ValidationError, path, model_cls) -> str:
    lines, unknown, type_lines = [], {}, set()
    for e in _prune_union_alternatives(err.errors(), model_cls):
        loc = tuple(e["loc"])
        where, _, _ = _walk(model_cls, loc)
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            _, parent, _ = _walk(model_cls, loc[:-1])
            if loc[-2:-1] == ("parameters",) and parent is not None:
                # a misspelled parameter of a catalogue mechanism (its tag comes before 'parameters')
                of = f" of '{loc[-3]}'" if len(loc) >= 3 and isinstance(loc[-3], str) else ""
                msg = f"unknown parameter{of} (valid parameters: {', '.join(parent.model_fields)})"
            else:
                # one line per key, with the keys valid there (of every alternative that fits)
                if where not in unknown:
                    unknown[where] = set()
                    lines.append((where, None))
                unknown[where] |= set(_valid_keys(parent)) if parent is not None else set()
                continue
        elif e["type"] == "finite_number":
            msg = f"must be a finite number, got {e.get('input')!r}"
        elif e["type"] in ("union_tag_invalid", "union_tag_not_found"):
            got = e.get("ctx", {}).get("tag")
            msg = (f"unknown extension {got!r}" if e["type"] == "union_tag_invalid" else "no extension 'name'") + \
                  f" (known: {', '.join(EXTENSION_ENTRIES)})"
        elif e["type"] == "value_error":
            msg = msg.removeprefix("Value error, ")
        elif _is_type_error(e) and lines and lines[-1][0] == where and len(lines) - 1 in type_lines:
            # every alternative of a union is of the wrong kind: one line listing them
            lines[-1] = (where, f"{lines[-1][1]}, or {msg.removeprefix('Input should be ')}")
            continue
        if (where, msg) not in lines:
            if _is_type_error(e) and msg.startswith("Input should be"):
                type_lines.add(len(lines))
            lines.append((where, msg))
    out = []
    for where, msg in lines:
        if msg is None:
            valid = sorted(unknown[where])
            msg = f"unknown key (valid keys: {', '.join(valid)})" if valid else "unknown key"
        out.append(f"  {where}: {msg}")
    return f"{path}: invalid configuration\n" + "\n".join(out)


class _TooBig(Exception):
    pass


def _check_yaml_graph(root):
    """Refuse a node graph with too many aliases, expanded nodes or levels (alias bombs, cycles)."""
    sizes, active, aliases = {}, set(), [0]

    def size(node, depth):
        key = id(node)
        if key in sizes:
            aliases[0] += 1
            if aliases[0] > MAX_YAML_ALIASES:
                raise _TooBig(f"more than {MAX_YAML_ALIASES} alias uses (*name); a configuration needs only a few")
            return sizes[key]
        if key in active:
            raise _TooBig("an alias refers to a node that contains it (a recursive structure)")
        if depth > MAX_YAML_DEPTH:
            raise _TooBig(f"nested more than {MAX_YAML_DEPTH} levels deep")
        active.add(key)
        n = 1
        if isinstance(node, yaml.SequenceNode):
            n += sum(size(c, depth + 1) for c in node.value)
        elif isinstance(node, yaml.MappingNode):
            n += sum(size(k, depth + 1) + size(v, depth + 1) for k, v in node.value)
        active.discard(key)
        sizes[key] = n
        if n > MAX_YAML_NODES:
            raise _TooBig(f"more than {MAX_YAML_NODES:,} values once its aliases are expanded")
        return n

    if root is not None:
        size(root, 0)


def read_yaml(path) -> dict:
    """A YAML mapping from a configuration file, read safely.

    Refused with a ConfigError naming the file: a missing file or a folder, a file larger than
    ``MAX_CONFIG_BYTES``, text that is not UTF-8, invalid YAML, and documents whose aliases would
    expand beyond ``MAX_YAML_ALIASES`` uses or ``MAX_YAML_NODES`` values (or recurse).
    """
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{p}: configuration file not found")
    if p.is_dir():
        raise ConfigError(f"{p}: is a folder, not a configuration file")
    try:
        n = p.stat().st_size
        if n > MAX_CONFIG_BYTES:
            raise ConfigError(f"{p}: {n:,} bytes is too large for a configuration file "
                              f"(at most {MAX_CONFIG_BYTES:,} bytes)")
        raw = p.read_bytes()[:MAX_CONFIG_BYTES + 1]
    except OSError as exc:
        raise ConfigError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{p}: too large for a configuration file (at most {MAX_CONFIG_BYTES:,} bytes)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not a text configuration file (not UTF-8: byte 0x{raw[exc.start]:02x} at "
                          f"offset {exc.start})") from None
    loader = yaml.SafeLoader(text)
    try:
        root = loader.get_single_node()
        _check_yaml_graph(root)
        data = loader.construct_document(root) if root is not None else None
    except _TooBig as exc:
        raise ConfigError(f"{p}: refused: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{p}: refused: nested too deeply") from None
    finally:
        loader.dispose()
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping of keys at the top level")
    return data


def _validate(cls, data, path):
    try:
        return cls.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_validation(exc, path, cls)) from None


def load_vehicle(path) -> VehicleConfig:
    """A vehicle from a YAML path or a packaged vehicle name (:func:`ngnrmm_map.resources.resolve_vehicle`)."""
    p = resolve_vehicle(path)
    return _validate(VehicleConfig, read_yaml(p), p)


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
