"""Packaged data and the resolution of vehicle and database names.

The package ships the soil database (``ngnrmm_map/data/st_database.csv``) and the vehicles
(``ngnrmm_map/data/vehicles/<name>.yaml``); they are read through :mod:`importlib.resources`,
so an installed wheel finds them from any working folder. In a source checkout
``configs/st_database.csv`` and ``configs/vehicles`` are links to the same files.

A ``vehicle`` or ``database`` value (run configuration, table column, command option) is either
a *name* or a *path*:

* a name is a bare word (letters, digits, ``_`` and ``-``; no folder, no ``.yaml``/``.csv``
  suffix). A vehicle name is the stem of a YAML in the vehicles folder (the packaged one unless a
  folder is given, e.g. ``predict --vehicles-dir``); the database names are ``default`` (the
  packaged database; also what an omitted value means);
* anything else is a path, relative to ``base_dir`` (a run configuration's base folder) or to
  the working folder. A bare word that is not a known name but names an existing file is taken
  as that path.

An unknown name is a :class:`~ngnrmm_map.errors.ConfigError` that lists the known names.
"""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

from .errors import ConfigError

#: the database name that means the packaged database
DEFAULT_DATABASE = "default"
DATABASE_FILE = "st_database.csv"
VEHICLES_FOLDER = "vehicles"

_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_\-]*")


def _data():
    return resources.files("ngnrmm_map").joinpath("data")


def _as_path(traversable) -> Path:
    # wheels install unpacked, so the package's files are files on disk
    return traversable if isinstance(traversable, Path) else Path(str(traversable))


def data_path(name: str) -> Path:
    """The packaged file or folder ``name`` (``st_database.csv``, ``vehicles``)."""
    return _as_path(_data().joinpath(name))


def packaged_database() -> Path:
    """The packaged soil database."""
    return data_path(DATABASE_FILE)


def packaged_vehicles_dir() -> Path:
    """The folder of the packaged vehicle YAMLs."""
    return data_path(VEHICLES_FOLDER)


def vehicle_names(folder=None) -> list[str]:
    """The vehicle names of ``folder`` (default: the packaged vehicles), sorted."""
    d = Path(folder) if folder is not None else packaged_vehicles_dir()
    return sorted(p.stem for p in d.glob("*.yaml")) if d.is_dir() else []


def is_name(value) -> bool:
    """True if ``value`` is a bare name rather than a path."""
    return bool(_NAME.fullmatch(str(value).strip()))


def _path(value: str, base_dir) -> Path:
    p = Path(value).expanduser()
    return p if p.is_absolute() or base_dir is None else Path(base_dir) / p


def resolve_vehicle(value, *, base_dir=None, vehicles_dir=None) -> Path:
    """The vehicle YAML that ``value`` (a name or a path) means.

    A name is looked up in ``vehicles_dir`` (default: the packaged vehicles); a path resolves
    against ``base_dir`` (default: the working folder) and is returned whether or not it exists
    (the loader reports a missing file). ConfigError for an unknown name, listing the known ones.
    """
    s = str(value).strip()
    if not s:
        raise ConfigError(f"vehicle: empty (give a packaged vehicle name: {', '.join(vehicle_names())}; "
                          "or the path of a vehicle YAML)")
    folder = Path(vehicles_dir) if vehicles_dir is not None else packaged_vehicles_dir()
    if is_name(s):
        p = folder / f"{s}.yaml"
        if p.is_file():
            return p
    p = _path(s, base_dir)
    if is_name(s) and not p.is_file():
        where = "packaged vehicles" if vehicles_dir is None else f"vehicles in {folder}"
        raise ConfigError(f"unknown vehicle '{s}' ({where}: {', '.join(vehicle_names(folder)) or 'none'}; "
                          "or give the path of a vehicle YAML)")
    return p


def resolve_database(value=None, *, base_dir=None) -> Path:
    """The soil database CSV that ``value`` means: None, empty or ``default`` is the packaged
    database; another bare name that is not an existing file is a ConfigError; else a path against
    ``base_dir`` (default: the working folder), returned whether or not it exists."""
    s = "" if value is None else str(value).strip()
    if s in ("", DEFAULT_DATABASE):
        return packaged_database()
    p = _path(s, base_dir)
    if is_name(s) and not p.is_file():
        raise ConfigError(f"unknown database '{s}' (packaged: {DEFAULT_DATABASE}; or give the path of a "
                          "soil database CSV)")
    return p


__all__ = ["DEFAULT_DATABASE", "data_path", "packaged_database", "packaged_vehicles_dir", "vehicle_names",
           "is_name", "resolve_vehicle", "resolve_database"]
