"""Terrain beyond soil in a map run: land cover, surface roughness, water depth and roads.

Each optional layer limits the vehicle per cell (:mod:`ngnrmm_map.physics.surface_limits`):

* land cover (:mod:`ngnrmm_map.landcover`): permanent water is NOGO; a stand of stems the
  vehicle cannot push over is NOGO where they stand closer than its width, else caps its speed
  (weaving between them); a class given by a speed factor caps the speed at factor x max speed,
  and a factor of 0 (no cross-country movement, e.g. built-up) is NOGO;
* roughness: the ride-limited speed at the cell's RMS elevation caps the speed;
* water depth: deeper than the vehicle's fording depth is NOGO;
* roads: a road cell is a firm surface (the soil is not evaluated; grade and power still limit),
  its speed capped at the vehicle's speed on that road class; a road over water is a bridge and
  clears vegetation and roughness.

A cap is the cell's maximum speed in the model (both ways, every heading, every sample), so the
power and grade limits and the speed made good (the harmonic mean of the up- and downhill
speeds) are those of the capped vehicle. The limiting factor is the binding one: ``ride`` (9),
``vegetation`` (10) or ``road`` (12) where a cap is below the vehicle's maximum speed and the
model ran at it (or where the cap alone is below the minimum speed: NOGO). NOGO precedence, first
that applies: ``water`` (11), ``vegetation`` (10, a stand too dense or a factor of 0), then the
model's own codes, then a cap below the minimum speed (9, 10, 12 in place of ``min_speed``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import codes
from .errors import ConfigError, InputError
from .landcover import LandCoverTable
from .physics.surface_limits import fording_nogo, ride_limited_speed_kph, stand_limits
from .ranges import TERRAIN_BY_COLUMN
from .roads import ROAD_CODE

#: the optional layers, in the order a chunk receives them
LAYERS = ("land_cover", "roughness", "water_depth", "roads")
_LF = codes.LIMITING_CODE
#: the rows a factor's NOGO sets to 0 (GO, speeds, P(GO), percentiles, per-heading speeds)
NOGO_ZERO_ROWS = ("go", "speed_kph", "p_go", "speed_p10_kph", "speed_p50_kph", "speed_p90_kph",
                  *codes.HEADING_SPEED_FIELDS)


class CellLimits(NamedTuple):
    """One chunk's limits: ``cap_kph`` (inf: none), ``cap_code`` (the binding cap's limiting
    factor, 0 none), ``nogo_code`` (11 water, 10 vegetation, 0 none) and ``road`` (a road cell)."""

    cap_kph: np.ndarray
    cap_code: np.ndarray
    nogo_code: np.ndarray
    road: np.ndarray


@dataclass(frozen=True)
class TerrainFactors:
    """A run's terrain factors for its vehicle, built once (:func:`terrain_factors`).

    Per land-cover table row: ``row_cap_kph`` (NaN none), ``row_nogo`` (a stand too dense) and
    ``row_water``; ``ride`` the vehicle's 6 W curve (rms m, speed km/h); ``fording_m``;
    ``road_kph`` by road code (index 0 unused); ``layers`` the layers present; ``paths`` by layer.
    """

    layers: tuple
    vmax_kph: float
    vmin_kph: float
    table: LandCoverTable | None = None
    row_cap_kph: np.ndarray | None = None
    row_nogo: np.ndarray | None = None
    row_water: np.ndarray | None = None
    ride: tuple | None = None
    fording_m: float | None = None
    road_kph: np.ndarray | None = None
    paths: tuple = ()

    def limits(self, opt: dict, grade, block_info=None) -> CellLimits:
        """The limits of one chunk from its factor layers in ``opt`` (removed from it)."""
        shape = np.shape(grade)
        paths = dict(self.paths)
        cap = np.full(shape, np.inf)
        cap_code = np.zeros(shape, np.uint8)
        veg_nogo = np.zeros(shape, bool)
        water = np.zeros(shape, bool)

        def lower(v, code):
            v = np.where(np.isnan(v), np.inf, v)
            take = v < cap
            cap[take] = v[take]
            cap_code[take] = code

        if "land_cover" in self.layers:
            assert self.table is not None and self.row_cap_kph is not None
            assert self.row_nogo is not None and self.row_water is not None
            row = self.table.lookup(opt.pop("land_cover"), paths.get("land_cover"))
            lower(self.row_cap_kph[row], _LF["vegetation"])
            veg_nogo = self.row_nogo[row]
            water = self.row_water[row]
        if "roughness" in self.layers:
            assert self.ride is not None
            rms = _checked(opt.pop("roughness"), TERRAIN_BY_COLUMN["roughness_m"], paths, block_info)
            lower(ride_limited_speed_kph(rms, *self.ride), _LF["ride"])
        if "water_depth" in self.layers:
            depth = _checked(opt.pop("water_depth"), TERRAIN_BY_COLUMN["water_depth_m"], paths, block_info)
            with np.errstate(invalid="ignore"):
                fords = depth <= self.fording_m
            water = (water & ~fords) | fording_nogo(depth, self.fording_m)
        road = np.zeros(shape, bool)
        if "roads" in self.layers:
            assert self.road_kph is not None
            rc = np.asarray(opt.pop("roads"))
            road = rc > 0
            cap[road] = self.road_kph[rc[road]]
            cap_code[road] = _LF["road"]
            veg_nogo, water = veg_nogo & ~road, water & ~road
        binding = (cap < self.vmax_kph) | road        # a road cell runs at its road speed, even the top speed
        cap_code[~binding] = 0
        nogo = np.where(water, _LF["water"], np.where(veg_nogo, _LF["vegetation"], 0)).astype(np.uint8)
        return CellLimits(np.where(binding, cap, np.inf), cap_code, nogo, road)

    def surface(self, cls, lim: CellLimits):
        """The class layer the model reads: road cells a firm surface (rock or paved)."""
        if not lim.road.any():
            return cls
        return np.where(lim.road, codes.CODE_ROCK, cls).astype(np.asarray(cls).dtype)

    def vmax_mps(self, lim: CellLimits):
        """Each cell's maximum speed [m/s] (the vehicle's, or its cap), or None where nothing
        binds in the chunk."""
        if not np.isfinite(lim.cap_kph).any():
            return None
        from .models.gear import KPH

        return np.minimum(lim.cap_kph, self.vmax_kph) * KPH

    def apply(self, stack, fields, lim: CellLimits, grade):
        """Set the limiting factor of the capped cells and the NOGO of water and dense stands in
        the chunk's output ``stack`` (rows ``fields``; a stack without the limiting factor, e.g.
        the speeds by heading alone, gets the NOGO), in place."""
        at = {f: q for q, f in enumerate(fields)}
        lf = stack[at["limiting_factor"]] if "limiting_factor" in at else None
        if lf is not None:
            capped = lim.cap_code > 0
            at_cap = capped & (lf == _LF["max_speed"])
            below_min = capped & (lf == _LF["min_speed"]) & (lim.cap_kph < self.vmin_kph)
            lf[at_cap | below_min] = lim.cap_code[at_cap | below_min]
        nogo = (lim.nogo_code > 0) & np.isfinite(grade)
        if not nogo.any():
            return stack
        if lf is not None:
            lf[nogo] = lim.nogo_code[nogo]
        for f in NOGO_ZERO_ROWS:
            if f in at:
                stack[at[f]][nogo] = 0.0
        return stack


def _checked(a, rng, paths, block_info):
    """A chunk of a length layer [m] (NaN nodata); InputError naming the first cell out of the
    layer's range ``rng`` (:data:`ngnrmm_map.ranges.TERRAIN_RANGES`)."""
    a = np.asarray(a, dtype=np.float64)
    bad = rng.outside(a) | np.isinf(a)
    if bad.any():
        r, c = (int(v) for v in np.argwhere(bad)[0])
        from .chunk import chunk_origin

        r0, c0 = chunk_origin(block_info)
        raise InputError(f"values out of physical range: expected {rng.text()} ({rng.reason}); {int(bad.sum())} cells "
                         f"in a chunk, the first at row {r0 + r}, column {c0 + c} ({a[r, c]:.6g})",
                         path=paths.get(rng.layer), layer=rng.layer)
    return a


def _need(vehicle, vehicle_path, field, layer):
    v = getattr(vehicle, field)
    if v is None:
        raise ConfigError(f"inputs.{layer} needs the vehicle's '{field}' ({vehicle_path}: add it; "
                          "docs/terrain-factors.md)")
    return v


def terrain_factors(run, grid, chunks):
    """(TerrainFactors or None, dask layers by name, paths by name) of a run's optional terrain
    layers; ConfigError where the vehicle lacks a figure a layer needs (before any chunk)."""
    from .landcover import table_path
    from .terrain import raster_layer

    cfg = run.config.inputs
    v, vp = run.vehicle, run.vehicle_path
    layers, paths, kw = {}, {}, {}
    if cfg.land_cover is not None:
        table = LandCoverTable.read(table_path(cfg.land_cover.table, run.base_dir))
        p = run.resolve(cfg.land_cover.path)
        layers["land_cover"] = raster_layer(p, grid, "land_cover", chunks, categorical=True)
        paths["land_cover"] = str(p)
        closed = table.speed_factor == 0                   # no cross-country movement (e.g. built-up)
        cap = np.where(np.isnan(table.speed_factor) | closed, np.nan, table.speed_factor * v.max_speed_kph)
        nogo = closed.copy()
        if table.has_stems:
            width = _need(v, vp, "overall_width_m", "land_cover")
            over = _need(v, vp, "override_stem_diameter_m", "land_cover")
            stand_cap, dense = stand_limits(table.stem_spacing_m, table.stem_diameter_m, over, width)
            cap, nogo = np.fmin(cap, stand_cap), nogo | dense
        kw.update(table=table, row_cap_kph=cap, row_nogo=nogo, row_water=table.water)
    r = cfg.roughness
    if r is not None:
        kw["ride"] = (np.array(_need(v, vp, "ride", "roughness").rms_m), np.array(v.ride.speed_kph))
        if r.path is not None:
            p = run.resolve(r.path)
            layers["roughness"] = raster_layer(p, grid, "roughness", chunks)
        else:
            import dask.array as da

            from .roughness import FineDemRoughness

            p = run.resolve(r.from_dem.path)
            src = FineDemRoughness(p, grid)
            layers["roughness"] = da.from_array(src, chunks=(chunks, chunks), lock=False, asarray=True, fancy=False,
                                                name=f"roughness-{abs(hash((str(p), grid)))}")
        paths["roughness"] = str(p)
    if cfg.water_depth is not None:
        kw["fording_m"] = float(_need(v, vp, "max_fording_depth_m", "water_depth"))
        p = run.resolve(cfg.water_depth)
        layers["water_depth"] = raster_layer(p, grid, "water_depth", chunks)
        paths["water_depth"] = str(p)
    if cfg.roads is not None:
        from .roads import road_layer

        on_road = _need(v, vp, "on_road_kph", "roads").model_dump()
        if run.model.non_soil.get("rock_paved") != "firm":
            raise ConfigError("inputs.roads makes road cells a firm surface (the class rock_paved): the model's "
                              f"non_soil.rock_paved is '{run.model.non_soil.get('rock_paved')}'; set it to firm")
        kph = np.full(len(ROAD_CODE) + 1, np.nan)
        for name, code in ROAD_CODE.items():
            kph[code] = on_road[name]          # at most max_speed_kph (the vehicle model's relation)
        p = run.resolve(cfg.roads.path)
        layers["roads"] = road_layer(cfg.roads, p, grid, chunks, on_road)
        paths["roads"] = str(p)
        kw["road_kph"] = kph
    if not layers:
        return None, {}, {}
    names = tuple(n for n in LAYERS if n in layers)
    tf = TerrainFactors(layers=names, vmax_kph=float(v.max_speed_kph), vmin_kph=float(v.min_speed_kph),
                        paths=tuple(paths.items()), **kw)
    return tf, {n: layers[n] for n in names}, paths
