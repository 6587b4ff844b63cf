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
from .soil_kernel import soil_kernel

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


@njit(nogil=True, cache=True, error_model="numpy")
def _pick(a, i):
    return a[0] if a.size == 1 else a[i]


@njit(nogil=True, cache=True, error_model="numpy")
def _contact(z, R, delta):
    D = z + delta
    if D > R:
        D = R
    v = 2.0 * R * D - D * D
    return math.sqrt(v) if v > 0.0 else 0.0


@njit(nogil=True, cache=True, error_model="numpy")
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


@njit(nogil=True, cache=True, error_model="numpy")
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


@njit(nogil=True, cache=True, error_model="numpy")
def gear_constants(W, b, R, delta):
    """Per-gear logarithms the sinkage solve needs (computed once per gear, not per cell)."""
    zmax = R - delta
    if zmax < 2.0 * _Z_FLOOR:
        zmax = 2.0 * _Z_FLOOR
    Ld2 = 2.0 * R * delta - delta * delta
    half_ld2 = 0.5 * math.log(Ld2) if Ld2 > 0.0 else np.nan
    lnW = math.log(W) if W > 0.0 else -np.inf
    return zmax, math.log(zmax), lnW, math.log(b), 0.5 * math.log(2.0 * R), half_ld2


@njit(nogil=True, cache=True, error_model="numpy")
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


# ------------------------------------------------------------------ tabulated inverses
#: Cells per block of the wheel kernel's sinkage passes.
_BLOCK = 256
#: Nodes of the per-gear table of F(u) = ln L(e^u) (contact length at sinkage z = e^u).
_F_NODES = 2048
#: Nodes of the table of h(y) = x(y) (1 - y), the inverse of the slip factor g (module level).
_G_NODES = 1024
_G_TABLE_MAX_Y = 0.999          # above this, Halley from the closed-form seed


#: The per-gear seed table H(n, s) (see :func:`sinkage_table`): n nodes over [0.05, 4], s nodes over [0, 1].
_H_N, _H_S, _H_NLO, _H_NHI = 64, 512, 0.05, 4.0


def _first_layer_roots(x, n, R, delta, lo, hi):
    """u = ln z with F(u) + n u = x by bisection (numpy; for building the seed table)."""
    a = np.full(np.broadcast(x, n).shape, lo)
    b = np.full_like(a, hi)
    for _ in range(80):
        m = 0.5 * (a + b)
        z = np.exp(m)
        D = np.minimum(z + delta, R)
        below = 0.5 * np.log(2.0 * R * D - D * D) + n * m < x
        a = np.where(below, m, a)
        b = np.where(below, b, m)
    return 0.5 * (a + b)


def sinkage_table(R, delta):
    """Per-gear tables for the first-layer sinkage solve: F(u) = ln L(z), z = e^u, and a seed table.

    L(z) = sqrt(2 R D - D^2), D = z + delta (:func:`_contact`), so in the first layer the sinkage
    equation b L k1 z^n1 = W is G(u) = F(u) + n1 u = ln(W / (b k1)) = x: one unknown function of u
    per gear. F is tabulated over [ln 1e-9, ln(R - delta)] with its derivative
    F'(u) = z (R - D) / L^2 (2049 nodes, spacing ~0.01 in u) for cubic Hermite interpolation
    (error below ~1e-11 in F). The seed table holds H = F(u*) at the root u* on a grid of n and of
    s = (x - G(u_lo)) / (G(u_hi) - G(u_lo)) in [0, 1] (the root's place between the table's ends);
    H is smooth and bounded, so bilinear interpolation puts u* = (x - H) / n within ~1e-5 for most
    cells, and two Newton steps finish.

    Layout: [u0, h, 1/h, M, F_0..F_M, F'_0..F'_M, NN, NS, n_lo, NN / (n_hi - n_lo), H (NN+1 x NS+1)].
    """
    R, delta = float(R), float(delta)
    zmax = max(R - delta, 2.0 * _Z_FLOOR)
    M = _F_NODES
    u = np.linspace(_LN_Z_FLOOR, math.log(zmax), M + 1)
    z = np.exp(u)
    D = np.minimum(z + delta, R)
    L2 = 2.0 * R * D - D * D
    F = 0.5 * np.log(L2)
    dF = z * (R - D) / L2
    h = (u[-1] - u[0]) / M
    nk = np.linspace(_H_NLO, _H_NHI, _H_N + 1)[:, None]
    sk = np.linspace(0.0, 1.0, _H_S + 1)[None, :]
    glo, ghi = F[0] + nk * u[0], F[-1] + nk * u[-1]
    root = _first_layer_roots(glo + sk * (ghi - glo), nk, R, delta, u[0], u[-1])
    Dr = np.minimum(np.exp(root) + delta, R)
    H = 0.5 * np.log(2.0 * R * Dr - Dr * Dr)
    head = [u[0], h, 1.0 / h, float(M)]
    seed = [float(_H_N), float(_H_S), _H_NLO, _H_N / (_H_NHI - _H_NLO)]
    return np.concatenate((head, F, dF, seed, H.ravel()))


def _g_np(x):
    """g(x) = 1 - (1 - e^-x)/x (numpy, series below 1e-3)."""
    x = np.asarray(x, float)
    with np.errstate(all="ignore"):
        return np.where(x < 1e-3, x * (0.5 - x * (1.0 / 6.0 - x / 24.0)), 1.0 + np.expm1(-x) / np.maximum(x, 1e-300))


def _inverse_g_table():
    """Table of h(y) = x(y) (1 - y) and h'(y) at y = k/M, x = g^-1(y) by bisection (module import).

    h is smooth on [0, 1] (h ~ 2y at 0, h -> 1 - e^-x at 1), so cubic Hermite interpolation gives x
    to ~3e-11 relative for y <= 0.999 (measured against bisection; :mod:`tests.test_kernel`).
    """
    M = _G_NODES
    y = np.linspace(0.0, 1.0, M + 1)
    lo = np.full(M + 1, 1e-300)
    hi = np.full(M + 1, 1e14)
    for _ in range(400):
        m = 0.5 * (lo + hi)
        below = _g_np(m) < y
        lo = np.where(below, m, lo)
        hi = np.where(below, hi, m)
    x = 0.5 * (lo + hi)
    x[0] = 0.0
    e = np.exp(-x[1:-1])
    gp = (1.0 - e) / x[1:-1] ** 2 - e / x[1:-1]
    h = np.empty(M + 1)
    dh = np.empty(M + 1)
    h[0], dh[0] = 0.0, 2.0
    h[-1], dh[-1] = 1.0, 0.0
    h[1:-1] = x[1:-1] * (1.0 - y[1:-1])
    dh[1:-1] = (1.0 - y[1:-1]) / gp - x[1:-1]
    return np.concatenate((h, dh))


G_TABLE = _inverse_g_table()


@njit(nogil=True, cache=True, error_model="numpy")
def _hermite(tab, off, m, k, t, hstep):
    """Cubic Hermite value and derivative (per unit t) on interval k of values tab[off:], slopes tab[off+m+1:]."""
    f0 = tab[off + k]
    f1 = tab[off + k + 1]
    d0 = tab[off + m + 1 + k] * hstep
    d1 = tab[off + m + 2 + k] * hstep
    t2 = t * t
    t3 = t2 * t
    val = (2.0 * t3 - 3.0 * t2 + 1.0) * f0 + (t3 - 2.0 * t2 + t) * d0 + (3.0 * t2 - 2.0 * t3) * f1 + (t3 - t2) * d1
    der = (6.0 * t2 - 6.0 * t) * (f0 - f1) + (3.0 * t2 - 4.0 * t + 1.0) * d0 + (3.0 * t2 - 2.0 * t) * d1
    return val, der


@njit(nogil=True, cache=True, error_model="numpy")
def _F(ftab, u):
    """F(u) and F'(u) from the per-gear table (u within the table's range)."""
    u0, h, ih, m = ftab[0], ftab[1], ftab[2], int(ftab[3])
    s = (u - u0) * ih
    k = int(s)
    if k < 0:
        k = 0
    elif k > m - 1:
        k = m - 1
    val, der = _hermite(ftab, 4, m, k, s - k, h)
    return val, der * ih


@njit(nogil=True, cache=True, error_model="numpy")
def _seed_H(ftab, n1, sx):
    """Bilinear H(n1, s) from the seed table, or NaN where n1 is outside its range."""
    m = int(ftab[3])
    o = 4 + 2 * (m + 1)
    nn, ns, nlo, inv_dn = int(ftab[o]), int(ftab[o + 1]), ftab[o + 2], ftab[o + 3]
    fi = (n1 - nlo) * inv_dn
    if not (0.0 <= fi <= nn):
        return np.nan
    i = min(int(fi), nn - 1)
    ti = fi - i
    fj = sx * ns
    j = min(int(fj), ns - 1)
    tj = fj - j
    base = o + 4 + i * (ns + 1) + j
    h00 = ftab[base]
    h01 = ftab[base + 1]
    h10 = ftab[base + ns + 1]
    h11 = ftab[base + ns + 2]
    return (h00 * (1.0 - tj) + h01 * tj) * (1.0 - ti) + (h10 * (1.0 - tj) + h11 * tj) * ti


@njit(nogil=True, cache=True, error_model="numpy")
def _first_layer_seed(lnq, n1, ftab, lnzmax):
    """(status, u): 1 buried (u = ln z_max), 2 at the 1e-9 m floor (u = its log), 0 a root inside
    the table with seed u. G(u) = F(u) + n1 u is increasing (F' >= 0 below z_max), so the table's
    ends decide the first two. The seed comes from the seed table, else from contact lengths
    frozen at the table's ends (which bound the root)."""
    m = int(ftab[3])
    lo = ftab[0]
    Flo = ftab[4]
    Fhi = ftab[4 + m]
    glo = Flo + n1 * lo
    ghi = Fhi + n1 * lnzmax
    if ghi < lnq:
        return 1, lnzmax
    if glo >= lnq:
        return 2, lo
    H = _seed_H(ftab, n1, (lnq - glo) / (ghi - glo))
    if H == H:
        u = (lnq - H) / n1
    else:
        u = min((lnq - Fhi) / n1, (lnq - Flo) / n1)
    if not (lo < u < lnzmax):
        u = 0.5 * (lo + lnzmax)
    return 0, u


@njit(nogil=True, cache=True, error_model="numpy")
def _newton_F(ftab, u, n1, lnq, lo, hi):
    """One Newton step on G(u) = F(u) + n1 u - ln q with the tabulated F, kept in [lo, hi]."""
    Fu, dF = _F(ftab, u)
    un = u - (Fu + n1 * u - lnq) / (dF + n1)
    return min(max(un, lo), hi)


@njit(nogil=True, cache=True, error_model="numpy")
def _sinkage_first_layer(lnq, n1, ftab, lnzmax):
    """ln z of G(u) = F(u) + n1 u = ln q in the first layer, by safeguarded Newton on the tabulated F.

    Returns (u, buried). From :func:`_first_layer_seed`, Newton steps on the tabulated F (a
    look-up, no exp or log) are held in the bracket [ln 1e-9, ln z_max] by bisection, and stop
    once a step is below 1e-7 (the error is then ~1e-14).
    """
    status, u = _first_layer_seed(lnq, n1, ftab, lnzmax)
    if status != 0:
        return u, status == 1
    lo, hi = ftab[0], lnzmax
    for _ in range(60):
        Fu, dF = _F(ftab, u)
        f = Fu + n1 * u - lnq
        if f > 0.0:
            hi = u
        else:
            lo = u
        un = u - f / (dF + n1)
        if abs(un - u) < 1e-7:            # quadratic convergence: the error is now ~1e-14
            return un, False
        if not (lo < un < hi):
            un = 0.5 * (lo + hi)
            if hi - lo < 1e-12:
                return un, False
        u = un
    return u, False


@njit(nogil=True, cache=True, error_model="numpy")
def _g(x):
    if x < 1e-6:
        return 0.5 * x
    return 1.0 + math.expm1(-x) / x


@njit(nogil=True, cache=True, error_model="numpy")
def _mu_t(i, A, KL, firm, fmu, fref):
    """Gross traction coefficient at slip i: A g(|i| L / K) on soil (A = b L c / W + tan phi,
    ``KL`` = K / L), fmu (1 - e^(-|i|/i_ref)) on a firm surface; odd in i."""
    s = 1.0 if i > 0 else (-1.0 if i < 0 else 0.0)
    if firm:
        return s * fmu * -math.expm1(-abs(i) / fref)
    return s * A * _g(abs(i) / KL)


@njit(nogil=True, cache=True, error_model="numpy")
def _inverse_g(y, gtab):
    """x with g(x) = 1 - (1 - e^-x)/x = y: the Hermite table of x (1 - y) for y <= 0.999, else Halley
    steps from x0 = 2y(1 - 0.4y)/(1 - y)."""
    if y <= 0.0:
        return 0.0
    if y <= _G_TABLE_MAX_Y:
        m = (gtab.size // 2) - 1
        s = y * m
        k = int(s)
        if k > m - 1:
            k = m - 1
        hv, _ = _hermite(gtab, 0, m, k, s - k, 1.0 / m)
        return hv / (1.0 - y)
    x = 2.0 * y / (1.0 - y) * (1.0 - 0.4 * y)   # within ~10 % of the root for y in (0, 1)
    for _ in range(30):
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


@njit(nogil=True, cache=True, error_model="numpy")
def _operating_slip(mu_req, i_d, A, KL, firm, fmu, fref, mu_design, gtab):
    """Slip at which the traction coefficient reaches mu_req (0 below zero, i_d at or above the
    design traction): the inverse of :func:`_mu_t`."""
    if mu_req <= 0.0:
        return 0.0
    if mu_req >= mu_design:
        return i_d
    if firm:
        return -fref * math.log(1.0 - mu_req / fmu)
    return _inverse_g(mu_req / A, gtab) * KL


@njit(nogil=True, cache=True, error_model="numpy")
def wheel_kernel(k1, n1, k2, n2, d, c, phi, K, pmax, firm, imp, valid, G, slip,
                 R, b, delta, Ww, N, clear, i_d, mu_v, fmu, fref, P, eta, vmax, vmin, has_power, bull_a,
                 phi_is_tan, ftab, gtab, out, lf):
    """Evaluate cells 0..len(k1)-1; per-cell inputs are 1-D arrays (gear arrays may have size 1).

    ``out`` is (len(KERNEL_OUTPUTS), n) float64, ``lf`` (n,) uint8. ``phi`` holds tan(phi) if
    ``phi_is_tan`` (as the soil kernel writes it in a map), else phi [rad]. ``ftab`` is the gear's
    :func:`sinkage_table` when the gear is one (size-1 arrays), else an empty array; ``gtab`` is
    :data:`G_TABLE`.
    """
    n = k1.size
    nan = np.nan
    use_ftab = ftab.size > 0
    # no warm starts from neighbouring cells: each cell's result depends on that cell only, so
    # outputs do not depend on chunking or scheduler. Gear logarithms are cached while the gear
    # does not change (always, in a map).
    gW, gb, gR, gd = np.nan, np.nan, np.nan, np.nan
    zmax, lnzmax, lnW, lnb, half_l2r, half_ld2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    lo = ftab[0] if use_ftab else 0.0
    # Cells go in blocks of _BLOCK, the sinkage in passes over the block: seeds, then two Newton
    # steps on the tabulated F for every cell of the block, then the check. Within a pass the
    # cells are independent, so the CPU overlaps their look-ups and divisions instead of waiting
    # on one cell's chain of them.
    zb = np.zeros(_BLOCK)
    bb = np.zeros(_BLOCK, np.bool_)
    ub = np.zeros(_BLOCK)
    qb = np.zeros(_BLOCK)
    sb = np.zeros(_BLOCK)
    st = np.zeros(_BLOCK, np.int64)
    okb = np.zeros(_BLOCK, np.bool_)
    Ab = np.zeros(_BLOCK)
    KLb = np.zeros(_BLOCK)
    mdb = np.zeros(_BLOCK)
    msb = np.zeros(_BLOCK)
    for s0 in range(0, n, _BLOCK):
        mb = min(_BLOCK, n - s0)
        for j in range(mb):
            i = s0 + j
            r_ = _pick(R, i)
            b_ = _pick(b, i)
            dl = _pick(delta, i)
            W = _pick(Ww, i)
            if W != gW or b_ != gb or r_ != gR or dl != gd:
                gW, gb, gR, gd = W, b_, r_, dl
                zmax, lnzmax, lnW, lnb, half_l2r, half_ld2 = gear_constants(W, b_, r_, dl)
            st[j] = 4                                   # no sinkage (firm, impassable, no load)
            zb[j] = 0.0
            bb[j] = False
            if firm[i] or imp[i] or not W > 0.0:
                continue
            if use_ftab and d[i] >= zmax:
                lnq = lnW - lnb - math.log(k1[i])
                status, u = _first_layer_seed(lnq, n1[i], ftab, lnzmax)
                st[j] = status
                qb[j] = lnq
                ub[j] = u
                if status == 1:
                    zb[j] = zmax
                    bb[j] = True
                elif status == 2:
                    zb[j] = math.exp(u)
            else:
                st[j] = 3
                zb[j], bb[j] = _sinkage(W, b_, r_, dl, k1[i], n1[i], k2[i], n2[i], d[i], zmax, lnzmax, lnW, lnb,
                                        half_l2r, half_ld2)
        if use_ftab:
            for _ in range(2):
                for j in range(mb):
                    if st[j] == 0:
                        u = ub[j]
                        un = _newton_F(ftab, u, n1[s0 + j], qb[j], lo, lnzmax)
                        sb[j] = un - u
                        ub[j] = un
            for j in range(mb):
                if st[j] == 0:
                    u = ub[j]
                    if not abs(sb[j]) < 1e-7:          # not converged in two steps: safeguarded solve
                        u, _b = _sinkage_first_layer(qb[j], n1[s0 + j], ftab, lnzmax)
                    zb[j] = math.exp(u)
        for j in range(mb):
            i = s0 + j
            z = zb[j]
            buried = bb[j]
            okb[j] = False
            r_ = _pick(R, i)
            b_ = _pick(b, i)
            dl = _pick(delta, i)
            W = _pick(Ww, i)
            Na = _pick(N, i)
            idz = _pick(i_d, i)
            muv = _pick(mu_v, i)
            fm = _pick(fmu, i)
            fr = _pick(fref, i)
            isfirm = firm[i]
            isimp = imp[i]
            k1i, n1i, di = k1[i], n1[i], d[i]
            if not (valid[i] and math.isfinite(z)):
                for k in range(out.shape[0]):
                    out[k, i] = nan
                out[1, i] = 0.0
                out[2, i] = 0.0
                lf[i] = _NODATA
                continue
            L = _contact(z, r_, dl)
            if not buried and z <= di and L > 0.0 and z > 1.001 * _Z_FLOOR:
                # at a root inside the first layer b L p = W: no power of z needed (not at the
                # 1e-9 m floor, where the capacity exceeds the load)
                pz = W / (b_ * L)
                integ = pz * z / (n1i + 1.0)
            else:
                pz, integ = _p_and_integral(z, k1i, n1i, k2[i], n2[i], di)
            mu_soil = 0.0
            if isimp:
                mu_soil = nan
            elif not isfirm:
                mu_soil = b_ * integ / (W * Na)
                if bull_a != 0.0:
                    mu_soil += bull_a * (z / r_) ** 2 / Na
            pz_ex = (not isfirm) and math.isfinite(pmax[i]) and pz > pmax[i]
            tphi = phi[i] if phi_is_tan else math.tan(phi[i])
            A = b_ * L * c[i] / W + tphi                # traction coefficient's soil factor
            KL = K[i] / L
            s_rep = slip[i] if slip.size > 1 else slip[0]
            mu_des = _mu_t(idz, A, KL, isfirm, fm, fr)
            mu_rep = mu_des if s_rep == idz else _mu_t(s_rep, A, KL, isfirm, fm, fr)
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
            okb[j] = True
            Ab[j] = A
            KLb[j] = KL
            mdb[j] = mu_des
            msb[j] = mu_soil
        # second pass: slips, speeds, GO and the limiting factor (a shorter loop body, so the CPU
        # overlaps consecutive cells)
        for j in range(mb):
            if not okb[j]:
                continue
            i = s0 + j
            z = zb[j]
            buried = bb[j]
            W = _pick(Ww, i)
            Na = _pick(N, i)
            idz = _pick(i_d, i)
            muv = _pick(mu_v, i)
            fm = _pick(fmu, i)
            fr = _pick(fref, i)
            g = abs(G[i])
            isfirm = firm[i]
            isimp = imp[i]
            A = Ab[j]
            KL = KLb[j]
            mu_des = mdb[j]
            mu_soil = msb[j]
            mu_up = mu_soil + muv + g
            mu_dn = mu_soil + muv - g
            s_up = _operating_slip(mu_up, idz, A, KL, isfirm, fm, fr, mu_des, gtab)
            out[8, i] = nan if isimp else s_up
            if not has_power:
                for k in range(9, out.shape[0]):
                    out[k, i] = nan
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
                s_dn = _operating_slip(mu_dn, idz, A, KL, isfirm, fm, fr, mu_des, gtab)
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
                sm = v_up + v_dn
                smg = 2.0 * v_up * v_dn / sm if sm > 0.0 else 0.0
                out[10, i] = v_up
                out[11, i] = v_dn
                out[12, i] = smg * 3.6                 # m/s -> km/h
                out[13, i] = 1.0
            else:
                out[10, i] = 0.0
                out[11, i] = 0.0
                out[12, i] = 0.0
                out[13, i] = 0.0



#: Cells per block of :func:`map_kernel`: the soil and wheel kernels' scratch rows for one block
#: stay in the CPU cache, so a chunk makes one pass through memory.
MAP_BLOCK = 512

#: The map kernel's output rows (``stack``), in order (``pipeline.BLOCK_FIELDS``).
MAP_FIELDS = ("go", "speed_kph", "limiting_factor", "sinkage_m", "motion_resistance_coef",
              "max_slope_traction_pct", "max_slope_power_pct", "operating_slip", "grade_pct",
              "saturation", "db_extrapolated", "pz_extrapolated", "go_50_passes", "rci_psi")


@njit(nogil=True, cache=True, error_model="numpy")
def map_kernel(cls, w, rho, temp, depth, grade, soil_args, gear, has_power, bull_a, ftab, gtab, stack, extents):
    """Soil lookup and wheel model for the cells of one map chunk, block by block, into ``stack``.

    ``cls`` ... ``grade`` are 1-D views of the chunk's inputs (class codes, moisture %, dry
    density g/cm3, temperature degC, strength-layer depth m, tan of the slope). ``soil_args`` is
    :func:`ngnrmm_map.soil_kernel.soil_kernel`'s argument tuple after the inputs, ``gear`` the
    gear's size-1 arrays in :func:`wheel_kernel`'s order. ``stack`` is (len(MAP_FIELDS), n)
    float32. Calls the same two kernels as the table tools, on blocks of :data:`MAP_BLOCK` cells
    whose scratch stays in cache, and writes only the map's fields (no float64 temporaries the
    size of the chunk). ``extents`` (4, 2) receives the min and max (NaN ignored) of moisture,
    density, temperature and depth, for the range checks.
    """
    n = cls.size
    B = MAP_BLOCK
    out_f = np.empty((10, B))
    out_b = np.empty((4, B), np.bool_)
    out = np.empty((14, B))
    lf = np.empty(B, np.uint8)
    gf = np.empty(B)
    valid = np.empty(B, np.bool_)
    (rows, slot_of_code, start, count, smin, smax, gs, width, lug, bernstein, second_layer, frozen_below,
     beh_w, beh_r, beh_u, zref, s_tol) = soil_args
    (R, b, delta, Ww, N, clear, i_d, mu_v, fmu, fref, P, eta, vmax, vmin) = gear
    slip = i_d
    nan = np.nan
    for k in range(4):
        extents[k, 0] = np.inf
        extents[k, 1] = -np.inf
    for s0 in range(0, n, B):
        m = min(B, n - s0)
        wf, rf, tf, df = w[s0:s0 + m], rho[s0:s0 + m], temp[s0:s0 + m], depth[s0:s0 + m]
        for j in range(m):
            gf[j] = grade[s0 + j]
        for k, a in enumerate((wf, rf, tf, df)):
            lo, hi = extents[k, 0], extents[k, 1]
            for j in range(m):
                v = a[j]
                lo = min(lo, v) if v == v else lo
                hi = max(hi, v) if v == v else hi
            extents[k, 0], extents[k, 1] = lo, hi
        soil_kernel(cls[s0:s0 + m], wf, rf, tf, df, rows, slot_of_code, start, count, smin,
                    smax, gs, width, lug, bernstein, second_layer, frozen_below, beh_w, beh_r, beh_u, zref,
                    s_tol, True, out_f[:, :m], out_b[:, :m])
        for j in range(m):
            valid[j] = out_b[2, j] and math.isfinite(gf[j])
        wheel_kernel(out_f[0, :m], out_f[1, :m], out_f[2, :m], out_f[3, :m], out_f[4, :m], out_f[5, :m],
                     out_f[6, :m], out_f[7, :m], out_f[8, :m], out_b[0, :m], out_b[1, :m], valid[:m], gf[:m],
                     slip, R, b, delta, Ww, N, clear, i_d, mu_v, fmu, fref, P, eta, vmax, vmin, has_power,
                     bull_a, True, ftab, gtab, out[:, :m], lf[:m])
        for j in range(m):
            c = s0 + j
            ok = valid[j]
            stack[0, c] = out[13, j]
            stack[1, c] = out[12, j]
            stack[2, c] = lf[j]
            stack[3, c] = out[0, j]
            stack[4, c] = out[3, j]
            stack[5, c] = out[7, j]
            stack[6, c] = out[9, j]
            stack[7, c] = out[8, j]
            stack[8, c] = 100.0 * gf[j] if ok else nan
            stack[9, c] = out_f[9, j] if ok else nan
            stack[10, c] = 1.0 if (ok and out_b[3, j]) else 0.0
            stack[11, c] = out[2, j]
            stack[12, c] = nan
            stack[13, c] = nan


def run_map_kernel(db, cls, w, rho, temp, depth, grade, gear, options, bulldozing_a=0.0):
    """The map's output stack (``MAP_FIELDS`` x chunk shape, float32) for one chunk of inputs, and
    the (min, max) of moisture, density, temperature and depth (NaN where all NaN).

    The same model as ``soil_from_database`` + ``evaluate_cells`` (tested to agree), in one pass.
    ``gear`` is a :class:`ngnrmm_map.model.Gear` with scalar values; inputs are same-shape arrays.
    """
    from .soil.database import S_TOLERANCE, Z_REF_M
    from .soil_kernel import _BEHAVIOUR, tables

    shape = np.shape(cls)
    rows, slot_of_code, start, count, smin, smax, gs = tables(db)
    soil_args = (rows, slot_of_code, start, count, smin, smax, gs, float(gear.width), float(gear.lug_fraction),
                 options.pressure_sinkage == "bernstein", bool(options.second_layer), float(options.frozen_below_c),
                 _BEHAVIOUR[options.non_soil["water"]], _BEHAVIOUR[options.non_soil["rock_paved"]],
                 _BEHAVIOUR[options.non_soil["urban"]], Z_REF_M, S_TOLERANCE)
    g = tuple(_arr(v) for v in (gear.radius, gear.width, gear.deflection, gear.wheel_load, gear.n_axles,
                                gear.clearance, gear.design_slip, gear.mu_vehicle, gear.firm_mu,
                                gear.firm_slip_ref, gear.power_W, gear.efficiency, gear.max_speed, gear.min_speed))
    stack = np.empty((len(MAP_FIELDS),) + tuple(shape), np.float32)
    flat = [np.ascontiguousarray(a).reshape(-1) for a in (cls, w, rho, temp, depth, grade)]
    extents = np.empty((4, 2))
    map_kernel(*flat, soil_args, g, bool(gear.has_powertrain), float(bulldozing_a), gear_sinkage_table(gear),
               G_TABLE, stack.reshape(len(MAP_FIELDS), -1), extents)
    extents[extents[:, 0] > extents[:, 1]] = np.nan
    return stack, [tuple(e) for e in extents]


def _arr(x, dtype=np.float64):
    return np.ascontiguousarray(np.asarray(x, dtype=dtype).ravel())


_EMPTY = np.empty(0)


def gear_sinkage_table(gear):
    """:func:`sinkage_table` of a gear with one radius and deflection, else an empty array (cached)."""
    if np.size(gear.radius) != 1 or np.size(gear.deflection) != 1:
        return _EMPTY
    key = (float(np.ravel(gear.radius)[0]), float(np.ravel(gear.deflection)[0]))
    tab = _FTAB_CACHE.get(key)
    if tab is None:
        if len(_FTAB_CACHE) > 32:
            _FTAB_CACHE.clear()
        tab = _FTAB_CACHE[key] = sinkage_table(*key)
    return tab


_FTAB_CACHE: dict = {}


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
                 bool(gear.has_powertrain), float(bulldozing_a), False, gear_sinkage_table(gear), G_TABLE, out, lf)
    res = {k: out[j].reshape(shape) for j, k in enumerate(KERNEL_OUTPUTS)}
    for k in ("buried", "pz_extrapolated"):
        res[k] = res[k] > 0.5
    res["limiting_factor"] = lf.reshape(shape)
    return res
