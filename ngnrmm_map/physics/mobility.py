"""Vehicle-level reduced-order relations: traction coefficient, max slopes, slip, speed, GO.

Coefficients are forces over the normal load (W cos(theta)); grade G = tan(theta) (slope in %
is 100 G). Speeds [m/s], power [W], weight [N].

Conventions (stated here and in the README):

* traction-limited max slope: G_t = mu_t(i_design) - mu_soil - mu_vehicle (seed:
  mu_slope = sum(mu_traction - MR_soil)); ``mu_vehicle`` is the running gear / powertrain
  rolling resistance measured on pavement;
* power-limited max slope at wheel speed v: G_p = eta P / (W v) - mu_soil - mu_vehicle (seed);
* on a cell of grade G the required coefficient is mu_req = mu_soil + mu_vehicle + G uphill and
  mu_soil + mu_vehicle - G downhill; the operating slip i* solves mu_t(i*) = mu_req; the wheel
  speed is min(v_max, eta P / (W cos(theta) mu_req)); ground speed = wheel speed (1 - i*);
* downhill with mu_req < 0 the vehicle brakes: it holds if -mu_req <= mu_t(i_design) and then
  runs at v_max;
* speed made good is the harmonic mean of the uphill and downhill ground speeds along the
  steepest slope, so a round trip across the cell takes the time the map implies.

References
----------
[1] McCullough et al. (seed): power- and traction-limited max slope, GO/NOGO, speed made good.
[2] Wong, J.Y. (2008). Theory of Ground Vehicles, 4th ed., ch. 3 (tractive performance).
"""

from __future__ import annotations

import numpy as np

from .shear import firm_surface_traction_coef, wheel_thrust

#: Bisection steps of the operating-slip solve over [0, design slip] (2^-40 of the bracket).
SLIP_ITERATIONS = 40


def traction_coef(slip, contact_length, width, normal_load, c, phi, K,
                  firm=False, firm_mu=0.75, firm_slip_ref=0.05):
    """Gross traction coefficient mu_t = F / W_w [-] of a wheel at slip i.

    Deformable soil: Janosi-Hanamoto thrust over the contact patch (``shear.wheel_thrust``);
    firm surfaces: ``shear.firm_surface_traction_coef``.
    """
    W = np.asarray(normal_load, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        soft = wheel_thrust(slip, contact_length, width, W, c, phi, K) / np.where(W > 0, W, np.nan)
    hard = firm_surface_traction_coef(slip, firm_mu, firm_slip_ref)
    return np.where(firm, hard, soft)


def traction_limited_slope_pct(mu_traction_design, mu_soil, mu_vehicle=0.0):
    """Traction-limited max slope 100 (mu_t(i_design) - mu_soil - mu_vehicle) [%]."""
    return 100.0 * (mu_traction_design - mu_soil - mu_vehicle)


def power_limited_slope_pct(power_W, efficiency, weight_N, speed_mps, mu_soil, mu_vehicle=0.0):
    """Power-limited max slope 100 (eta P / (W v) - mu_soil - mu_vehicle) [%] at speed v [m/s]."""
    return 100.0 * (efficiency * power_W / (weight_N * speed_mps) - mu_soil - mu_vehicle)


def power_limited_speed(power_W, efficiency, normal_weight_N, mu_required, max_speed_mps):
    """Wheel speed min(v_max, eta P / (W_n mu_req)) [m/s]; v_max where mu_req <= 0."""
    mu = np.asarray(mu_required, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = efficiency * power_W / (normal_weight_N * np.where(mu > 0, mu, np.nan))
    return np.where(mu > 0, np.minimum(v, max_speed_mps), max_speed_mps)


def solve_operating_slip(mu_required, design_slip, contact_length, width, normal_load, c, phi, K,
                         firm=False, firm_mu=0.75, firm_slip_ref=0.05, iterations=SLIP_ITERATIONS):
    """Slip i* in [0, i_design] at which mu_t(i*) = mu_req (mu_t is monotone in slip).

    Returns 0 where mu_req <= 0 and i_design where mu_req exceeds mu_t(i_design) (the caller
    marks those cells traction-limited).
    """
    shape = np.broadcast_shapes(np.shape(mu_required), np.shape(design_slip), np.shape(contact_length),
                                np.shape(normal_load), np.shape(c), np.shape(firm))
    lo = np.zeros(shape)
    hi = np.broadcast_to(np.asarray(design_slip, dtype=float), shape).copy()
    with np.errstate(invalid="ignore"):
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            mu = traction_coef(mid, contact_length, width, normal_load, c, phi, K, firm, firm_mu, firm_slip_ref)
            enough = mu >= mu_required
            hi = np.where(enough, mid, hi)
            lo = np.where(enough, lo, mid)
    i = 0.5 * (lo + hi)
    return np.where(np.asarray(mu_required) <= 0.0, 0.0, i)


def speed_made_good(v_up, v_down):
    """Harmonic mean 2 v_up v_down / (v_up + v_down) [m/s]; 0 if either is 0."""
    v_up = np.asarray(v_up, dtype=float)
    v_down = np.asarray(v_down, dtype=float)
    s = v_up + v_down
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s > 0, 2.0 * v_up * v_down / np.where(s > 0, s, 1.0), 0.0)
