"""The per-cell Simple Terramechanics model: soil state -> ST parameters -> mobility.

One model, two callers: the raster pipeline calls :func:`evaluate_cells` on dask chunks, the table
tools (``predict``, ``validate``) call it on the rows of a table. Inputs are plain arrays (or
scalars) that broadcast together; nothing here knows about rasters or tables.

Units inside: m, N, Pa, rad, m/s. Database values (kPa-based) are converted here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import codes
from .config import ModelOptions, VehicleConfig
from .physics.mobility import (
    power_limited_slope_pct, power_limited_speed, solve_operating_slip, speed_made_good,
    traction_coef, traction_limited_slope_pct,
)
from .physics.pressure_sinkage import bekker_k, two_layer_pressure
from .physics.extensions import apply_empirical, empirical_corrections, post_resistance, pre_modifiers
from .physics.shear import mix_shear_by_tread
from .physics.wheel import compaction_resistance_coef, contact_length, solve_sinkage
from .soil.state import degree_of_saturation, is_frozen

KPA = 1.0e3
KPH = 1.0 / 3.6  # m/s per km/h


@dataclass
class SoilCells:
    """Soil as the wheel model sees it, per cell (arrays broadcastable together).

    k1, k2 [Pa/m^n] Bernstein moduli of the first and second layer for the running gear's width;
    n1, n2 [-]; layer_depth [m] (inf: one deep layer); c [Pa], phi [rad], K [m] the interface
    shear parameters; pmax [Pa] the pressure range of the p-z law (NaN unknown); ``firm`` cells
    behave as a firm surface (rock, paved, frozen); ``impassable`` cells are NOGO by class;
    ``valid`` is False where an input is nodata; ``extrapolated`` marks database extrapolation.
    """

    k1: np.ndarray
    n1: np.ndarray
    k2: np.ndarray
    n2: np.ndarray
    layer_depth: np.ndarray
    c: np.ndarray
    phi: np.ndarray
    K: np.ndarray
    pmax: np.ndarray
    firm: np.ndarray
    impassable: np.ndarray
    valid: np.ndarray
    extrapolated: np.ndarray
    saturation: Optional[np.ndarray] = None


@dataclass
class Gear:
    """Running gear and (optionally) powertrain, as scalars or arrays.

    ``wheel_load`` is the static load per wheel on level ground [N]. Without a powertrain
    (``power_W`` NaN) speed, power-limited slope and GO are NaN: a single wheel.
    """

    radius: float
    width: float
    deflection: float
    wheel_load: float
    n_axles: float = 1.0
    lug_fraction: float = 0.3
    clearance: float = np.nan
    design_slip: float = 0.2
    mu_vehicle: float = 0.0
    firm_mu: float = 0.75
    firm_slip_ref: float = 0.05
    power_W: float = np.nan
    efficiency: float = 0.8
    max_speed: float = np.nan      # m/s
    min_speed: float = 0.0         # m/s

    @classmethod
    def from_vehicle(cls, v: VehicleConfig) -> "Gear":
        return cls(
            radius=v.wheel.radius_m, width=v.wheel.width_m, deflection=v.wheel.tire_deflection_m,
            wheel_load=v.wheel_load_N, n_axles=float(v.n_axles), lug_fraction=v.wheel.lug_fraction,
            clearance=v.ground_clearance_m, design_slip=v.design_slip,
            mu_vehicle=v.vehicle_resistance_coef, firm_mu=v.firm_surface.traction_coef,
            firm_slip_ref=v.firm_surface.slip_ref, power_W=v.powertrain.engine_power_kW * 1e3,
            efficiency=v.powertrain.drivetrain_efficiency, max_speed=v.max_speed_kph * KPH,
            min_speed=v.min_speed_kph * KPH)

    @property
    def has_powertrain(self) -> bool:
        return bool(np.all(np.isfinite(self.power_W)))


# --------------------------------------------------------------------------- soil
def soil_from_database(db, class_index, moisture_pct, dry_density_g_cm3, temperature_c,
                       layer_depth_m, width, lug_fraction, options: ModelOptions = ModelOptions(),
                       backend: str = "numba"):
    """Soil cells from USCS class codes and soil state via the ST database.

    class_index uses the default code table (:data:`ngnrmm_map.codes.DEFAULT_USCS_CODES`), 0 =
    nodata. Saturation S = w Gs / e from moisture [%] and dry density [g/cm3]; frozen soil
    (temperature below ``options.frozen_below_c``) and non-soil classes set to ``firm`` are firm
    surfaces; non-soil classes set to ``nogo`` are impassable. ``backend="numba"`` (default, for
    a scalar width and lug fraction) runs :mod:`ngnrmm_map.soil_kernel`; ``"numpy"`` runs the
    array code below, the reference the kernel is tested against.
    """
    if backend == "numba" and np.ndim(width) == 0 and np.ndim(lug_fraction) == 0:
        from .soil_kernel import run_soil_kernel

        return SoilCells(**run_soil_kernel(db, class_index, moisture_pct, dry_density_g_cm3, temperature_c,
                                           layer_depth_m, width, lug_fraction, options))
    cls = np.asarray(class_index).astype(np.int64)
    w = np.asarray(moisture_pct, dtype=float)
    rho = np.asarray(dry_density_g_cm3, dtype=float)
    temp = np.asarray(temperature_c, dtype=float)
    depth = np.asarray(layer_depth_m, dtype=float)
    shape = np.broadcast_shapes(cls.shape, w.shape, rho.shape, temp.shape, depth.shape)
    cls = np.broadcast_to(cls, shape)

    soil = (cls >= 1) & (cls <= len(codes.USCS_CLASSES))
    const = db.class_constants(np.where(soil, cls, 0))
    gs = const["specific_gravity"]
    sat = degree_of_saturation(w, rho, gs)
    sat = np.where(soil, sat, np.nan)
    p = db.lookup(np.where(soil, cls, 0), np.where(soil, np.clip(np.nan_to_num(sat, nan=0.0), 0.0, None), 0.0))

    k1 = _k_for_width(p["kc"], p["kphi"], width, options)
    k2 = _k_for_width(p["kc2"], p["kphi2"], width, options)
    n2 = p["n2"]
    two = options.second_layer & np.isfinite(k2) & np.isfinite(n2) & (k2 > 0)
    k2 = np.where(two, k2, k1)
    n2 = np.where(two, n2, p["n"])
    depth_eff = np.where(two, np.where(np.isfinite(depth), np.maximum(depth, 0.0), np.inf), np.inf)

    c, phi, K = mix_shear_by_tread(lug_fraction, p["c_ss"] * KPA, np.radians(p["phi_ss"]), p["K_ss"],
                                   p["c_rs"] * KPA, np.radians(p["phi_rs"]), p["K_rs"])

    firm_nonsoil, impassable = surface_classes(cls, options)
    frozen = soil & is_frozen(temp, options.frozen_below_c)
    known = soil | firm_nonsoil | impassable
    finite_state = np.isfinite(w) & np.isfinite(rho) & np.isfinite(temp) & ~np.isnan(depth)
    valid = known & np.where(soil, finite_state, True)
    return SoilCells(
        k1=k1, n1=p["n"], k2=k2, n2=n2, layer_depth=depth_eff, c=c, phi=phi, K=K,
        pmax=p["pmax"] * KPA, firm=firm_nonsoil | frozen, impassable=impassable, valid=valid,
        extrapolated=np.asarray(p["extrapolated"], bool) & soil & ~frozen & valid, saturation=sat)


def surface_classes(cls, options: ModelOptions):
    """Masks of the non-soil classes that are firm surfaces and of those that are impassable."""
    cls = np.asarray(cls)
    firm = np.zeros(cls.shape, bool)
    impassable = np.zeros(cls.shape, bool)
    for name, behaviour in options.non_soil.items():
        m = cls == codes.CLASS_INDEX[name]
        if behaviour == "firm":
            firm |= m
        else:
            impassable |= m
    return firm, impassable


def _k_for_width(kc, kphi, width, options):
    """Bernstein modulus [Pa/m^n] for the running gear width from database kc, kphi (kN-based)."""
    if options.pressure_sinkage == "bernstein":
        return np.asarray(kphi, dtype=float) * KPA
    return bekker_k(np.asarray(kc, dtype=float) * KPA, np.asarray(kphi, dtype=float) * KPA, width)


def soil_from_parameters(n, kc_kN_m_n1, kphi_kN_m_n2, c_kPa, phi_deg, K_m, width, pmax_kPa=np.nan,
                         layer_depth_m=np.inf, n2=None, kc2_kN_m_n1=None, kphi2_kN_m_n2=None):
    """Soil cells from explicit Bekker and interface shear parameters (the table-mode form).

    The shear values are the interface's: no tread mixing is applied.
    """
    n = np.asarray(n, dtype=float)
    k1 = bekker_k(np.asarray(kc_kN_m_n1, dtype=float) * KPA, np.asarray(kphi_kN_m_n2, dtype=float) * KPA, width)
    if n2 is None or kc2_kN_m_n1 is None or kphi2_kN_m_n2 is None:
        k2, nn2, depth = k1, n, np.full(np.shape(k1), np.inf)
    else:
        k2 = bekker_k(np.asarray(kc2_kN_m_n1, float) * KPA, np.asarray(kphi2_kN_m_n2, float) * KPA, width)
        nn2 = np.asarray(n2, dtype=float)
        depth = np.asarray(layer_depth_m, dtype=float)
        depth = np.where(np.isfinite(depth), depth, np.inf)
    shape = np.broadcast_shapes(np.shape(k1), np.shape(c_kPa), np.shape(phi_deg), np.shape(K_m))
    false = np.zeros(shape, bool)
    valid = np.isfinite(k1) & np.isfinite(n) & np.isfinite(np.asarray(c_kPa, float)) \
        & np.isfinite(np.asarray(phi_deg, float)) & np.isfinite(np.asarray(K_m, float))
    return SoilCells(k1=k1, n1=n, k2=k2, n2=nn2, layer_depth=depth, c=np.asarray(c_kPa, float) * KPA,
                     phi=np.radians(np.asarray(phi_deg, float)), K=np.asarray(K_m, float),
                     pmax=np.asarray(pmax_kPa, float) * KPA, firm=false, impassable=false,
                     valid=np.broadcast_to(valid, shape), extrapolated=false)


# --------------------------------------------------------------------------- mobility
def evaluate_cells(soil: SoilCells, gear: Gear, grade, slip=None, extensions=(), covariates=None,
                   backend: str = "numba") -> dict:
    """Evaluate the reduced-order model per cell.

    Parameters
    ----------
    soil : SoilCells
    gear : Gear
    grade : tan(theta) of the steepest slope of the cell [-] (slope % / 100)
    slip : slip at which ``traction_coef``, ``dp_coef`` and ``drawbar_pull_N`` are reported
        (default: the gear's design slip)
    extensions : model terms (``physics.extensions``), e.g. from a model config fitted by
        ``validate``; slip-driven terms use ``slip`` (the design slip in a map)
    covariates : arrays of covariates the extensions need (pass_number, saturation, ...);
        slip and slope_pct are supplied here
    backend : ``"numba"`` (default) runs the fused kernel of :mod:`ngnrmm_map.kernel`;
        ``"numpy"`` runs this function's own array code, the reference the kernel is tested
        against (same results to about 1e-9 relative)

    Returns
    -------
    dict of arrays: ``sinkage_m``, ``buried``, ``pz_extrapolated``, ``motion_resistance_coef``
    (mu_soil of the vehicle, = the wheel's for N = 1), ``traction_coef`` (gross, at ``slip``),
    ``dp_coef`` (traction - mu_soil - mu_vehicle at ``slip``), ``drawbar_pull_N`` (dp_coef x
    normal load of the gear: the wheel's for N = 1 without powertrain, else the vehicle's),
    ``max_slope_traction_pct``, ``max_slope_power_pct`` (at the minimum speed, or NaN),
    ``operating_slip`` (uphill), ``speed_up_mps``, ``speed_down_mps``, ``speed_kph`` (speed
    made good; 0 where NOGO), ``go`` (1/0, NaN where nodata or no powertrain),
    ``limiting_factor`` (codes of :data:`ngnrmm_map.codes.LIMITING_FACTORS`, 0 where not
    applicable, 255 nodata).
    """
    G = np.abs(np.asarray(grade, dtype=float))
    covariates = dict(covariates or {})
    if extensions:
        soil = _apply_soil_extensions(soil, gear, G, slip, extensions, covariates)
    if backend == "numba":
        from .kernel import run_wheel_kernel

        report = gear.design_slip if slip is None else slip
        bull = sum(e.get("parameters", {}).get("a", 0.0) for e in extensions or () if e["name"] == "bulldozing")
        res = run_wheel_kernel(soil, gear, G, report, bull)   # already NaN / 255 where invalid
        return _empirical(res, extensions, covariates, res["sinkage_m"], gear)
    theta = np.arctan(G)
    cos_t = np.cos(theta)
    # Sinkage and the shear/resistance coefficients use the static wheel load W/(2N). On a slope
    # the normal load falls by cos(theta), but load transfers to the rear axle; with forces
    # proportional to normal load the transfer cancels for the vehicle (seed, after Priddy 2013),
    # and the static load keeps sinkage, and so GO, monotone in grade. Power uses W cos(theta).
    W_w = gear.wheel_load * np.ones_like(cos_t)       # load per wheel [N]
    firm = np.asarray(soil.firm, bool)

    z_soft, buried = solve_sinkage(W_w, gear.width, gear.radius, gear.deflection,
                                   soil.k1, soil.n1, soil.k2, soil.n2, soil.layer_depth)
    impassable = np.asarray(soil.impassable, bool)
    z = np.where(firm | impassable, 0.0, z_soft)
    buried = buried & ~firm & ~impassable
    L = contact_length(z, gear.radius, gear.deflection)
    mu_wheel = compaction_resistance_coef(z, W_w, gear.width, soil.k1, soil.n1, soil.k2, soil.n2, soil.layer_depth)
    mu_soil = np.where(firm, 0.0, mu_wheel / gear.n_axles)
    if extensions:
        mu_soil = mu_soil + np.where(firm, 0.0, post_resistance(extensions, z / gear.radius) / gear.n_axles)
    p_z = two_layer_pressure(z, soil.k1, soil.n1, soil.k2, soil.n2, soil.layer_depth)
    pz_extrap = np.isfinite(soil.pmax) & (p_z > soil.pmax) & ~firm

    def mu_t(i):
        return traction_coef(i, L, gear.width, W_w, soil.c, soil.phi, soil.K, firm,
                             gear.firm_mu, gear.firm_slip_ref)

    report_slip = gear.design_slip if slip is None else slip
    mu_t_report = mu_t(report_slip)
    mu_t_design = mu_t(gear.design_slip)
    dp = mu_t_report - mu_soil - gear.mu_vehicle
    n_wheels_loaded = 2.0 * gear.n_axles if gear.has_powertrain else 1.0
    out = {
        "sinkage_m": z,
        "buried": buried,
        "pz_extrapolated": pz_extrap,
        "motion_resistance_coef": mu_soil,
        "traction_coef": mu_t_report,
        "dp_coef": dp,
        "drawbar_pull_N": dp * W_w * n_wheels_loaded,
        "max_slope_traction_pct": traction_limited_slope_pct(mu_t_design, mu_soil, gear.mu_vehicle),
    }

    mu_up = mu_soil + gear.mu_vehicle + G
    mu_dn = mu_soil + gear.mu_vehicle - G
    slip_up = solve_operating_slip(mu_up, gear.design_slip, L, gear.width, W_w, soil.c, soil.phi,
                                   soil.K, firm, gear.firm_mu, gear.firm_slip_ref)
    out["operating_slip"] = np.where(impassable, np.nan, slip_up)
    valid = np.asarray(soil.valid, bool) & np.isfinite(z)
    mu_soil = np.where(impassable, np.nan, mu_soil)

    if not gear.has_powertrain:
        nan = np.full(np.shape(z), np.nan)
        out.update(max_slope_power_pct=nan, speed_up_mps=nan, speed_down_mps=nan, speed_kph=nan,
                   go=nan, limiting_factor=np.where(valid, 0, codes.UINT8_NODATA).astype(np.uint8))
        return _mask_invalid(_empirical(out, extensions, covariates, z, gear), valid)

    slip_dn = solve_operating_slip(mu_dn, gear.design_slip, L, gear.width, W_w, soil.c, soil.phi,
                                   soil.K, firm, gear.firm_mu, gear.firm_slip_ref)
    sinks = buried | (z >= gear.clearance)
    out.update(vehicle_speed_and_go(gear, cos_t, mu_soil, mu_up, mu_dn, mu_t_design, slip_up, slip_dn,
                                    sinks, soil.impassable, valid))
    return _mask_invalid(_empirical(out, extensions, covariates, z, gear), valid)


def vehicle_speed_and_go(gear: Gear, cos_t, mu_soil, mu_up, mu_dn, mu_t_design, slip_up, slip_dn, sinks,
                         impassable, valid, soil_limited=None) -> dict:
    """Speeds, power-limited slope, GO and limiting factor from the soil's coefficients.

    The rules shared by every soil model (Simple Terramechanics and the legacy cone-index
    model), so that two maps differ only in how the soil gives traction and resistance.
    ``mu_soil`` is the vehicle's soil motion-resistance coefficient (NaN where impassable),
    ``mu_up``/``mu_dn`` the required coefficients up- and downhill, ``mu_t_design`` the traction
    coefficient at the design slip, ``slip_up``/``slip_dn`` the operating slips; ``sinks``,
    ``impassable`` and the optional ``soil_limited`` (RCI below VCI1) are NOGO masks.
    """
    weight = gear.wheel_load * 2.0 * gear.n_axles
    out = {"max_slope_power_pct": power_limited_slope_pct(
        gear.power_W, gear.efficiency, weight, max(gear.min_speed, 0.5 * KPH), mu_soil, gear.mu_vehicle)}

    v_wheel_up = power_limited_speed(gear.power_W, gear.efficiency, weight * cos_t, mu_up, gear.max_speed)
    v_up = v_wheel_up * (1.0 - slip_up)
    v_wheel_dn = power_limited_speed(gear.power_W, gear.efficiency, weight * cos_t, mu_dn, gear.max_speed)
    v_dn = np.where(mu_dn > 0, v_wheel_dn * (1.0 - slip_dn), gear.max_speed)

    # NOGO rules, in order of precedence (the first that applies names the limiting factor).
    lf = codes.LIMITING_CODE
    no_traction = mu_up > mu_t_design
    no_braking = (-mu_dn) > mu_t_design
    too_slow = v_up < gear.min_speed
    limiting = np.where(v_wheel_up >= gear.max_speed, lf["max_speed"], lf["power"])
    limiting = np.where(too_slow, lf["min_speed"], limiting)
    limiting = np.where(no_braking, lf["braking"], limiting)
    limiting = np.where(no_traction, lf["traction"], limiting)
    limiting = np.where(sinks, lf["sinkage"], limiting)
    nogo = impassable | sinks | no_traction | no_braking | too_slow
    if soil_limited is not None:
        limiting = np.where(soil_limited, lf["soil_strength"], limiting)
        nogo = nogo | soil_limited
    limiting = np.where(impassable, lf["non_soil"], limiting)
    go = ~nogo

    smg = np.where(go, speed_made_good(v_up, v_dn), 0.0)
    out.update(speed_up_mps=np.where(go, v_up, 0.0), speed_down_mps=np.where(go, v_dn, 0.0),
               speed_kph=smg / KPH, go=go.astype(float),
               limiting_factor=np.where(valid, limiting, codes.UINT8_NODATA).astype(np.uint8))
    return out


def _apply_soil_extensions(soil, gear, G, slip, extensions, covariates):
    """Soil after the 'pre' extension terms (stiffness, exponent, strength multipliers)."""
    import dataclasses

    covariates.setdefault("slip", gear.design_slip if slip is None else slip)
    covariates.setdefault("slope_pct", 100.0 * G)
    if soil.saturation is not None:
        covariates.setdefault("saturation", soil.saturation)
    m = pre_modifiers(extensions, covariates)
    tanphi = np.tan(soil.phi) * m.tanphi_mult
    return dataclasses.replace(soil, k1=soil.k1 * m.k_mult, k2=soil.k2 * m.k_mult, n1=soil.n1 + m.n_add,
                               n2=soil.n2 + m.n_add, c=soil.c * m.c_mult, phi=np.arctan(tanphi))


def _empirical(out, extensions, covariates, z, gear):
    if not any(e["name"] == "empirical" for e in extensions or ()):
        return out
    covariates.setdefault("sinkage_ratio", z / gear.radius)
    for q, corr, eps in empirical_corrections(extensions, covariates):
        if q in out:
            out[q] = apply_empirical(out[q], corr, eps)
    return out


def _mask_invalid(out: dict, valid) -> dict:
    for k, v in out.items():
        if k == "limiting_factor":
            continue
        a = np.asarray(v)
        if a.dtype == bool:
            out[k] = np.where(valid, a, False)
        else:
            out[k] = np.where(valid, a.astype(float), np.nan)
    return out

