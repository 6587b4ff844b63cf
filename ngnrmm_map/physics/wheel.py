"""Reduced-order wheel on deformable soil: contact length, sinkage, compaction resistance.

Units: wheel radius R, width b, tire deflection delta, sinkage z [m]; loads [N]; the p-z law as
a two-layer Bernstein law (k [Pa/m^n], n [-], layer depth [m]; see ``pressure_sinkage``).

The wheel is the seed's reduced-order model: a contact patch of width b and length
L = sqrt(2 R D - D^2), D = z + delta (Hodges 1992, as given in the seed), carrying the wheel load
at the soil pressure p(z); the sinkage solves b L(z) p(z) = W_w. Compaction work per unit
distance is b * integral_0^z p dz, so the wheel's compaction resistance coefficient is
b I(z) / W_w, which for one Bernstein layer is z / (L (n + 1)).

References
----------
[1] McCullough et al. (seed): W = 2 N b L k z^n; mu_soil = z / (N L (n+1)); L = sqrt(2 R D - D^2).
[2] Bekker, M.G. (1969). Introduction to Terrain-Vehicle Systems (compaction resistance).
[3] Wong, J.Y. (2008). Theory of Ground Vehicles, 4th ed., ch. 5.
"""

from __future__ import annotations

import numpy as np

from .pressure_sinkage import two_layer_pressure, two_layer_pressure_integral

#: Bisection steps of the sinkage solve (on log z over [1e-9 m, R]: 2^-48 relative bracket).
SINKAGE_ITERATIONS = 48
_Z_FLOOR = 1e-9


def contact_length(z, radius, deflection=0.0):
    """Contact length L = sqrt(2 R D - D^2) [m], D = z + delta, held at R once D >= R.

    >>> round(float(contact_length(0.05, 0.33, 0.0)), 5)
    0.17464
    """
    D = np.minimum(np.maximum(np.asarray(z, dtype=float), 0.0) + deflection, radius)
    return np.sqrt(np.maximum(2.0 * radius * D - D * D, 0.0))


def _load_capacity(z, width, radius, deflection, k1, n1, k2, n2, depth):
    return width * contact_length(z, radius, deflection) * two_layer_pressure(z, k1, n1, k2, n2, depth)


def solve_sinkage(wheel_load, width, radius, deflection, k1, n1, k2=None, n2=None,
                  depth=np.inf, iterations=SINKAGE_ITERATIONS):
    """Static sinkage z [m] where b L(z) p(z) = W_w, and a flag where the wheel is buried.

    Solved by bisection on log z in [1e-9 m, R - delta] (the capacity b L p is monotone there).
    Where even z = R - delta cannot carry the load, z = R - delta and ``buried`` is True.

    Parameters
    ----------
    wheel_load : normal load per wheel W_w [N]
    width, radius, deflection : tire width b, radius R, tire deflection delta [m]
    k1, n1 : first-layer Bernstein modulus [Pa/m^n] and exponent [-]
    k2, n2 : second-layer law below ``depth`` [m] (defaults: the first layer, one deep layer)

    Returns
    -------
    (z, buried)

    Examples
    --------
    Rigid wheel, one layer, n = 1: 0.2 * sqrt(0.8 z - z^2) * 1e6 * z = 2000 N at z = 51.1 mm
    (0.2 * sqrt(0.8*0.051113 - 0.051113**2) * 1e6 * 0.051113 = 2000.0).

    >>> z, buried = solve_sinkage(2000.0, 0.2, 0.4, 0.0, 1.0e6, 1.0)
    >>> round(float(z), 6), bool(buried)
    (0.051113, False)
    """
    if k2 is None:
        k2 = k1
    if n2 is None:
        n2 = n1
    W = np.asarray(wheel_load, dtype=float)
    zmax = np.maximum(np.asarray(radius, dtype=float) - deflection, 2.0 * _Z_FLOOR)
    shape = np.broadcast_shapes(np.shape(W), np.shape(width), np.shape(radius), np.shape(deflection),
                                np.shape(k1), np.shape(n1), np.shape(k2), np.shape(n2), np.shape(depth))
    lo = np.full(shape, np.log(_Z_FLOOR))
    hi = np.broadcast_to(np.log(zmax), shape).copy()
    cap_max = _load_capacity(zmax, width, radius, deflection, k1, n1, k2, n2, depth)
    buried = np.broadcast_to(cap_max < W, shape)
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            ok = _load_capacity(np.exp(mid), width, radius, deflection, k1, n1, k2, n2, depth) >= W
            hi = np.where(ok, mid, hi)
            lo = np.where(ok, lo, mid)
    z = np.exp(0.5 * (lo + hi))
    z = np.where(W <= 0.0, 0.0, z)
    z = np.where(buried, np.broadcast_to(zmax, shape), z)
    nan = ~np.isfinite(np.broadcast_to(np.asarray(k1, dtype=float) * W, shape))
    z = np.where(nan, np.nan, z)
    return z, buried & ~nan


def compaction_resistance_coef(z, wheel_load, width, k1, n1, k2=None, n2=None, depth=np.inf):
    """Compaction motion-resistance coefficient of one wheel, b * integral_0^z p dz / W_w [-].

    For one Bernstein layer at equilibrium sinkage (W_w = b L k z^n) this is z / (L (n + 1)),
    the seed's identity for N = 1. A vehicle whose following axles run in the leading axle's
    rut has mu_soil = this / N_axles (seed: mu_soil = z / (N L (n+1))).
    """
    if k2 is None:
        k2 = k1
    if n2 is None:
        n2 = n1
    W = np.asarray(wheel_load, dtype=float)
    work = width * two_layer_pressure_integral(z, k1, n1, k2, n2, depth)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(W > 0, work / np.where(W > 0, W, 1.0), 0.0)
