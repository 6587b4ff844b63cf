"""Shear strength and thrust: Janosi-Hanamoto, integrated over a wheel's contact length.

Units: stresses [Pa], cohesion c [Pa], friction angle phi [rad], shear modulus K [m], shear
displacement j [m], contact length L [m], width b [m], normal load W [N]; slip i [-]
(i = 1 - v/(omega r) driving, i = omega r/v - 1 braking, Wong's convention).

References
----------
[1] Janosi, Z., Hanamoto, B. (1961). The analytical determination of drawbar pull as a
    function of slip for tracked vehicles in deformable soils. Proc. 1st ISTVS Conf., Turin.
[2] Wong, J.Y. (2008). Theory of Ground Vehicles, 4th ed., sec. 2.4-2.5 (thrust of a uniform
    contact patch: F = (A c + W tan phi)[1 - K/(i L)(1 - exp(-i L/K))]).
[3] McCullough et al. (seed): soil-soil (grouser ring) and rubber-soil (rubber ring) shear, the
    "lug entrained soil shear fraction".
"""

from __future__ import annotations

import numpy as np

_SMALL_X = 1e-6


def janosi_hanamoto_stress(j, p, c, phi, K):
    """Shear stress tau = (c + p tan phi)(1 - exp(-j/K)) [Pa] at shear displacement j [m].

    >>> round(float(janosi_hanamoto_stress(0.02, 10e3, 1e3, np.radians(30.0), 0.02)), 1)
    4281.7
    """
    j = np.abs(np.asarray(j, dtype=float))
    return (c + p * np.tan(phi)) * -np.expm1(-j / K)


def slip_factor(slip, contact_length, K):
    """Mean mobilisation of shear strength over the contact, 1 - (1 - e^-x)/x, x = |i| L / K.

    Tends to x/2 at small slip and to 1 - K/(|i| L) at large slip; signed like ``slip``
    (braking gives a negative factor, by symmetry).

    >>> round(float(slip_factor(0.2, 0.3, 0.025)), 6)
    0.621132
    """
    i = np.asarray(slip, dtype=float)
    x = np.abs(i) * contact_length / K
    xs = np.where(x < _SMALL_X, 1.0, x)
    f = np.where(x < _SMALL_X, 0.5 * x, 1.0 + np.expm1(-xs) / xs)
    return np.sign(i) * f


def wheel_thrust(slip, contact_length, width, normal_load, c, phi, K):
    """Gross thrust of a wheel [N]: F = (b L c + W tan phi) * slip_factor(i, L, K).

    The contact patch is taken as a uniform b x L rectangle carrying the normal load W [N]
    (the reduced-order wheel of the seed), with shear displacement j = i x at distance x from
    the front of the patch.

    >>> round(float(wheel_thrust(1.0, 0.3, 0.2, 3000.0, 0.0, np.radians(30.0), 0.003)), 2)
    1714.73
    """
    return (width * contact_length * c + normal_load * np.tan(phi)) * slip_factor(
        slip, contact_length, K)


def mix_shear_by_tread(lug_fraction, c_ss, phi_ss, K_ss, c_rs, phi_rs, K_rs):
    """Interface shear parameters for a tread: soil-soil on the lug fraction, rubber-soil elsewhere.

    c and tan(phi) and K are mixed linearly by the lug (soil-entraining) fraction f in [0, 1]:
    f = 1 is a fully lugged/grousered contact shearing soil on soil, f = 0 a smooth rubber tire.
    Angles in radians. Returns (c, phi, K).
    """
    f = np.clip(lug_fraction, 0.0, 1.0)
    c = f * c_ss + (1.0 - f) * c_rs
    tan_phi = f * np.tan(phi_ss) + (1.0 - f) * np.tan(phi_rs)
    K = f * K_ss + (1.0 - f) * K_rs
    return c, np.arctan(tan_phi), K


def firm_surface_traction_coef(slip, mu_peak, slip_ref):
    """Traction coefficient of a tire on a firm surface (paved, rock, frozen ground) [-].

    mu(i) = mu_peak (1 - exp(-|i|/slip_ref)), signed like i: a representative exponential
    slip curve (the form of Janosi-Hanamoto in slip, not in displacement).
    """
    i = np.asarray(slip, dtype=float)
    return np.sign(i) * mu_peak * -np.expm1(-np.abs(i) / slip_ref)
