"""The fused per-cell wheel kernel (numba): sinkage, resistance, traction, slips, speed, GO.

The same reduced-order model as the numpy reference in :func:`ngnrmm_map.model.evaluate_cells`
(which stays the specification and the slow reference the tests compare against), written as one
loop over cells that numba compiles and runs without the GIL, so dask's threaded scheduler uses
every core. Solves are seeded with closed forms and polished by safeguarded Newton steps:

* sinkage: for a rigid wheel at small sinkage b sqrt(2 R z) k z^n = W gives
  z = (W / (b k sqrt(2R)))^(1/(n+1/2)); with tire deflection L ~ sqrt(2 R delta) gives
  z = (W / (b k L))^(1/n). The smaller is an upper start (the true contact is longer than either
  approximation), Halley/Newton steps on ln z with a bisection bracket finish to ~1e-11 in ln z.
* operating slip: with uniform pressure the traction coefficient is A g(x), x = i L / K,
  g(x) = 1 - (1 - e^-x)/x, A = b L c / W + tan(phi); the slip inverts g by Newton from
  x0 = 2y(1 - 0.4y)/(1 - y) (within ~10 % over (0, 1)) by Halley steps; firm surfaces invert their
  exponential slip curve in closed form.

Units as in the reference: m, N, Pa, rad, m/s.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .codes import LIMITING_CODE, UINT8_NODATA

_LF_MAX_SPEED = LIMITING_CODE["max_speed"]
_LF_POWER = LIMITING_CODE["power"]
_LF_TRACTION = LIMITING_CODE["traction"]
_LF_SINKAGE = LIMITING_CODE["sinkage"]
_LF_MIN_SPEED = LIMITING_CODE["min_speed"]
_LF_NON_SOIL = LIMITING_CODE["non_soil"]
_LF_BRAKING = LIMITING_CODE["braking"]
_NODATA = UINT8_NODATA
_Z_FLOOR = 1e-9
_LN_Z_FLOOR = math.log(_Z_FLOOR)
_KPH = 1.0 / 3.6

#: Output columns of the kernel, in order.
KERNEL_OUTPUTS = ("sinkage_m", "buried", "pz_extrapolated", "motion_resistance_coef", "traction_coef",
                  "dp_coef", "drawbar_pull_N", "max_slope_traction_pct", "operating_slip",
                  "max_slope_power_pct", "speed_up_mps", "speed_down_mps", "speed_kph", "go")


@njit(nogil=True, cache=True)
def _pick(a, i):
    return a[0] if a.size == 1 else a[i]


@njit(nogil=True, cache=True)
def _contact(z, R, delta):
    D = z + delta
    if D > R:
        D = R
    v = 2.0 * R * D - D * D
    return math.sqrt(v) if v > 0.0 else 0.0


@njit(nogil=True, cache=True)
def _p_and_integral(z, k1, n1, k2, n2, d):
    """(p(z), integral_0^z p) of the two-layer law with one power per layer."""
    if z <= 0.0:
        return 0.0, 0.0
    if z > d:
        d1 = d ** n1
        d2 = d ** n2
        z2 = z ** n2
        p = k1 * d1 + k2 * (z2 - d2)
        return p, (k1 * d1 * d / (n1 + 1.0) + (k1 * d1 - k2 * d2) * (z - d)
                   + k2 * (z2 * z - d2 * d) / (n2 + 1.0))
    p = k1 * math.exp(n1 * math.log(z))
    return p, p * z / (n1 + 1.0)


@njit(nogil=True, cache=True)
def _lncap(u, b, R, delta, k1, n1, k2, n2, d, lnb_k1, lnb):
    """ln(b L p) at u = ln z and its derivative in u (no pow in the first layer)."""
    z = math.exp(u)
    D = z + delta
    if D > R:
        D = R
    L2 = 2.0 * R * D - D * D
    if L2 <= 0.0:
        return -1e300, 1.0, 0.0
    if D < R:
        a = R - D
        dl = z * a / L2                              # d ln L / du
        ddl = dl - z * z / L2 - 2.0 * dl * dl        # d^2 ln L / du^2
    else:
        dl = 0.0
        ddl = 0.0
    if z > d:
        zn2 = math.exp(n2 * u)
        dn2 = d ** n2
        p = k1 * d ** n1 + k2 * (zn2 - dn2)
        q = k2 * n2 * zn2 / p
        return lnb + 0.5 * math.log(L2) + math.log(p), dl + q, ddl + q * (n2 - q)
    return lnb_k1 + 0.5 * math.log(L2) + n1 * u, dl + n1, ddl


@njit(nogil=True, cache=True)
def gear_constants(W, b, R, delta):
    """Per-gear logarithms the sinkage solve needs (computed once per gear, not per cell)."""
    zmax = R - delta
    if zmax < 2.0 * _Z_FLOOR:
        zmax = 2.0 * _Z_FLOOR
    Ld2 = 2.0 * R * delta - delta * delta
    half_ld2 = 0.5 * math.log(Ld2) if Ld2 > 0.0 else np.nan
    lnW = math.log(W) if W > 0.0 else -np.inf
    return zmax, math.log(zmax), lnW, math.log(b), 0.5 * math.log(2.0 * R), half_ld2


@njit(nogil=True, cache=True)
def _sinkage(W, b, R, delta, k1, n1, k2, n2, d, zmax, lnzmax, lnW, lnb, half_l2r, half_ld2):
    """Safeguarded Newton on ln z (rtsafe, Numerical Recipes 9.4): a bisection step whenever Newton
    would leave the bracket or fails to halve the step (the layer interface is a kink)."""
    if W <= 0.0:
        return 0.0, False
    lo, hi = _LN_Z_FLOOR, lnzmax
    lnb_k1 = lnb + math.log(k1)
    # closed-form seeds: rigid (L ~ sqrt(2 R z)) and deflected (L ~ L(delta), one layer). The
    # deflected seed is an upper bound of the first-layer root (the true contact is longer), so
    # when it lies below z_max in the first layer the wheel cannot be buried and the check on
    # z_max is skipped.
    u = (lnW - lnb_k1 - half_l2r) / (n1 + 0.5)
    certain = False
    if half_ld2 == half_ld2:
        uf = (lnW - lnb_k1 - half_ld2) / n1
        certain = uf < lnzmax and math.exp(uf) <= d
        if uf < u:
            u = uf
    if not certain and _lncap(hi, b, R, delta, k1, n1, k2, n2, d, lnb_k1, lnb)[0] < lnW:
        return zmax, True
    # which layer holds the root: bracket on that side of the interface (a kink for Newton)
    if d < zmax and d > _Z_FLOOR:
        ud = math.log(d)
        if _lncap(ud, b, R, delta, k1, n1, k2, n2, d, lnb_k1, lnb)[0] < lnW:
            lo = ud
            u2 = (lnW - lnb - math.log(k2) - half_l2r) / (n2 + 0.5)
            u = u2 if lo < u2 < hi else 0.5 * (lo + hi)
        else:
            hi = ud
    if not (lo < u < hi):
        u = 0.5 * (lo + hi)
    dx_old = hi - lo
    for _ in range(80):
        f, df, ddf = _lncap(u, b, R, delta, k1, n1, k2, n2, d, lnb_k1, lnb)
        f -= lnW
        if abs(f) < 1e-13:
            break
        if f > 0.0:
            hi = u
        else:
            lo = u
        # Halley step (cubic convergence), Newton where its denominator is not safe
        den = 2.0 * df * df - f * ddf
        tol = 1e-4                                   # Halley: error ~ step^3
        if df > 0.0 and den > df * df:
            un = u - 2.0 * f * df / den
        else:
            un = u - f / df if df > 0.0 else lo - 1.0
            tol = 1e-6                               # Newton: error ~ step^2
        newton = True
        if not (lo < un < hi) or abs(2.0 * f) > abs(dx_old * df):
            un = 0.5 * (lo + hi)
            newton = False
        dx_old = abs(un - u)
        u = un
        # a step below tol leaves an error below ~1e-11: no need to evaluate again
        if (newton and dx_old < tol) or hi - lo < 1e-12:
            break
    return math.exp(u), False


@njit(nogil=True, cache=True)
def _g(x):
    if x < 1e-6:
        return 0.5 * x
    return 1.0 + math.expm1(-x) / x


@njit(nogil=True, cache=True)
def _mu_t(i, L, b, W, c, tphi, K, firm, fmu, fref):
    s = 1.0 if i > 0 else (-1.0 if i < 0 else 0.0)
    if firm:
        return s * fmu * -math.expm1(-abs(i) / fref)
    x = abs(i) * L / K
    return s * (b * L * c / W + tphi) * _g(x)


@njit(nogil=True, cache=True)
def _inverse_g(y):
    """x with g(x) = 1 - (1 - e^-x)/x = y, by Halley steps from x0 = 2y(1 - 0.4y)/(1 - y)."""
    if y <= 0.0:
        return 0.0
    x = 2.0 * y / (1.0 - y) * (1.0 - 0.4 * y)   # within ~10 % of the root for y in (0, 1)
    for _ in range(30):
        if x < 1e-4:
            # series: g = x/2 - x^2/6 + x^3/24
            f = x * (0.5 - x * (1.0 / 6.0 - x / 24.0)) - y
            d1 = 0.5 - x / 3.0 + x * x / 8.0
            d2 = -1.0 / 3.0 + x / 4.0
        else:
            e = math.exp(-x)
            om = -math.expm1(-x)
            ix = 1.0 / x
            f = 1.0 - om * ix - y
            d1 = om * ix * ix - e * ix
            d2 = e * ix + 2.0 * e * ix * ix - 2.0 * om * ix * ix * ix
        den = 2.0 * d1 * d1 - f * d2
        dx = 2.0 * f * d1 / den if den != 0.0 else f / d1
        xn = x - dx
        if xn <= 0.0:
            xn = 0.5 * x
        # Halley converges cubically: a relative step below 1e-5 leaves an error ~ 1e-15
        if abs(xn - x) <= 1e-5 * max(1.0, x):
            return xn
        x = xn
    return x


@njit(nogil=True, cache=True)
def _operating_slip(mu_req, i_d, L, b, W, c, tphi, K, firm, fmu, fref, mu_design):
    if mu_req <= 0.0:
        return 0.0
    if mu_req >= mu_design:
        return i_d
    if firm:
        return -fref * math.log(1.0 - mu_req / fmu)
    A = b * L * c / W + tphi
    return _inverse_g(mu_req / A) * K / L


@njit(nogil=True, cache=True)
def wheel_kernel(k1, n1, k2, n2, d, c, phi, K, pmax, firm, imp, valid, G, slip,
                 R, b, delta, Ww, N, clear, i_d, mu_v, fmu, fref, P, eta, vmax, vmin, has_power, bull_a,
                 out, lf):
    """Evaluate cells 0..len(k1)-1; per-cell inputs are 1-D arrays (gear arrays may have size 1).

    ``out`` is (len(KERNEL_OUTPUTS), n) float64, ``lf`` (n,) uint8.
    """
    n = k1.size
    nan = np.nan
    # no warm starts from neighbouring cells: each cell's result depends on that cell only, so
    # outputs do not depend on chunking or scheduler. Gear logarithms are cached while the gear
    # does not change (always, in a map).
    gW, gb, gR, gd = np.nan, np.nan, np.nan, np.nan
    zmax, lnzmax, lnW, lnb, half_l2r, half_ld2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for i in range(n):
        r_ = _pick(R, i)
        b_ = _pick(b, i)
        dl = _pick(delta, i)
        W = _pick(Ww, i)
        Na = _pick(N, i)
        idz = _pick(i_d, i)
        muv = _pick(mu_v, i)
        fm = _pick(fmu, i)
        fr = _pick(fref, i)
        g = abs(G[i])
        isfirm = firm[i]
        isimp = imp[i]
        z = 0.0
        buried = False
        if not (isfirm or isimp):
            if W != gW or b_ != gb or r_ != gR or dl != gd:
                gW, gb, gR, gd = W, b_, r_, dl
                zmax, lnzmax, lnW, lnb, half_l2r, half_ld2 = gear_constants(W, b_, r_, dl)
            z, buried = _sinkage(W, b_, r_, dl, k1[i], n1[i], k2[i], n2[i], d[i], zmax, lnzmax, lnW, lnb,
                                 half_l2r, half_ld2)
        ok = valid[i] and math.isfinite(z)
        if not ok:
            for j in range(out.shape[0]):
                out[j, i] = nan
            out[1, i] = 0.0
            out[2, i] = 0.0
            lf[i] = _NODATA
            continue
        L = _contact(z, r_, dl)
        pz, integ = _p_and_integral(z, k1[i], n1[i], k2[i], n2[i], d[i])
        mu_soil = 0.0
        if isimp:
            mu_soil = nan
        elif not isfirm:
            mu_soil = b_ * integ / W / Na
            if bull_a != 0.0:
                mu_soil += bull_a * (z / r_) ** 2 / Na
        pz_ex = (not isfirm) and math.isfinite(pmax[i]) and pz > pmax[i]
        tphi = math.tan(phi[i])
        ci = c[i]
        Ki = K[i]
        s_rep = slip[i] if slip.size > 1 else slip[0]
        mu_des = _mu_t(idz, L, b_, W, ci, tphi, Ki, isfirm, fm, fr)
        mu_rep = mu_des if s_rep == idz else _mu_t(s_rep, L, b_, W, ci, tphi, Ki, isfirm, fm, fr)
        dp = mu_rep - mu_soil - muv
        nwl = 2.0 * Na if has_power else 1.0
        out[0, i] = z
        out[1, i] = 1.0 if buried else 0.0
        out[2, i] = 1.0 if pz_ex else 0.0
        out[3, i] = mu_soil
        out[4, i] = mu_rep
        out[5, i] = dp
        out[6, i] = dp * W * nwl
        out[7, i] = 100.0 * (mu_des - mu_soil - muv)
        mu_up = mu_soil + muv + g
        mu_dn = mu_soil + muv - g
        s_up = _operating_slip(mu_up, idz, L, b_, W, ci, tphi, Ki, isfirm, fm, fr, mu_des)
        out[8, i] = nan if isimp else s_up
        if not has_power:
            for j in range(9, out.shape[0]):
                out[j, i] = nan
            lf[i] = 0
            continue
        if isimp:
            out[9, i] = nan
            out[10, i] = 0.0
            out[11, i] = 0.0
            out[12, i] = 0.0
            out[13, i] = 0.0
            lf[i] = _LF_NON_SOIL
            continue
        Pw = _pick(P, i)
        et = _pick(eta, i)
        vx = _pick(vmax, i)
        vn = _pick(vmin, i)
        weight = W * 2.0 * Na
        vref = vn if vn > 0.5 * _KPH else 0.5 * _KPH
        out[9, i] = 100.0 * (et * Pw / (weight * vref) - mu_soil - muv)
        cos_t = 1.0 / math.sqrt(1.0 + g * g)
        wn = weight * cos_t
        v_wu = min(et * Pw / (wn * mu_up), vx) if mu_up > 0.0 else vx
        v_up = v_wu * (1.0 - s_up)
        if mu_dn > 0.0:
            s_dn = _operating_slip(mu_dn, idz, L, b_, W, ci, tphi, Ki, isfirm, fm, fr, mu_des)
            v_dn = min(et * Pw / (wn * mu_dn), vx) * (1.0 - s_dn)
        else:
            v_dn = vx
        no_traction = mu_up > mu_des
        no_braking = (-mu_dn) > mu_des
        sinks = buried or z >= _pick(clear, i)
        too_slow = v_up < vn
        code = _LF_MAX_SPEED if v_wu >= vx else _LF_POWER
        if too_slow:
            code = _LF_MIN_SPEED
        if no_braking:
            code = _LF_BRAKING
        if no_traction:
            code = _LF_TRACTION
        if sinks:
            code = _LF_SINKAGE
        go = not (sinks or no_traction or no_braking or too_slow)
        lf[i] = code
        if go:
            s = v_up + v_dn
            smg = 2.0 * v_up * v_dn / s if s > 0.0 else 0.0
            out[10, i] = v_up
            out[11, i] = v_dn
            out[12, i] = smg / _KPH
            out[13, i] = 1.0
        else:
            out[10, i] = 0.0
            out[11, i] = 0.0
            out[12, i] = 0.0
            out[13, i] = 0.0


def _arr(x, dtype=np.float64):
    return np.ascontiguousarray(np.asarray(x, dtype=dtype).ravel())


def run_wheel_kernel(soil, gear, grade, slip, bulldozing_a=0.0) -> dict:
    """Broadcast the inputs, run :func:`wheel_kernel`, and return the reference's output dict."""
    shape = np.broadcast_shapes(*(np.shape(v) for v in (soil.k1, soil.n1, soil.k2, soil.n2, soil.layer_depth,
                                                        soil.c, soil.phi, soil.K, soil.pmax, soil.firm,
                                                        soil.impassable, soil.valid, grade)),
                                np.shape(slip), np.shape(gear.wheel_load), np.shape(gear.radius))

    def cell(v, dtype=np.float64):
        return _arr(np.broadcast_to(np.asarray(v, dtype=dtype), shape), dtype)

    def g(v):
        a = np.asarray(v, dtype=np.float64)
        return _arr(a) if a.size == 1 else cell(a)

    n = int(np.prod(shape)) if shape else 1
    out = np.empty((len(KERNEL_OUTPUTS), n))
    lf = np.empty(n, np.uint8)
    wheel_kernel(cell(soil.k1), cell(soil.n1), cell(soil.k2), cell(soil.n2), cell(soil.layer_depth),
                 cell(soil.c), cell(soil.phi), cell(soil.K), cell(soil.pmax), cell(soil.firm, np.bool_),
                 cell(soil.impassable, np.bool_), cell(soil.valid, np.bool_), cell(grade), g(slip),
                 g(gear.radius), g(gear.width), g(gear.deflection), g(gear.wheel_load), g(gear.n_axles),
                 g(gear.clearance), g(gear.design_slip), g(gear.mu_vehicle), g(gear.firm_mu), g(gear.firm_slip_ref),
                 g(gear.power_W), g(gear.efficiency), g(gear.max_speed), g(gear.min_speed),
                 bool(gear.has_powertrain), float(bulldozing_a), out, lf)
    res = {k: out[j].reshape(shape) for j, k in enumerate(KERNEL_OUTPUTS)}
    for k in ("buried", "pz_extrapolated"):
        res[k] = res[k] > 0.5
    res["limiting_factor"] = lf.reshape(shape)
    return res
