"""The Simple Terramechanics cell, compiled: sinkage, resistance, traction, slips, speed, GO.

:func:`st_cells` is the one implementation of the ST wheel model; maps (through
:func:`ngnrmm_map.models.simple_terramechanics.map_cells`), tables, ``validate`` and the tests all
run it. It composes the laws of :mod:`ngnrmm_map.physics` (each written once, as a scalar) and the
solvers of :mod:`ngnrmm_map.physics.solvers`, with the extension terms of
:mod:`ngnrmm_map.models.terms` applied inside the cell. It runs without the GIL, so dask's
threaded scheduler uses every core.

Cells go in blocks of :data:`BLOCK`; within a block the work goes in passes over its cells: the
sinkage (placing each root, then Halley steps for all the block's roots at once), the forces, the
soil's traction at the design slip, then the slips, speeds and GO. Within a pass the cells are
independent: the branch-free passes (sinkage steps, traction) compile to SIMD lanes (8 cells per
AVX-512 instruction, with the exp, log and expm1 of :mod:`ngnrmm_map.physics.vmath`), and in
the others the CPU overlaps the cells' look-ups and divisions instead of waiting on one cell's
chain. No warm start crosses cells and each cell stops iterating at its own converged step: a
cell's result depends on that cell only, so outputs do not depend on chunking or scheduler.

Array layout (float64 unless said): ``soil`` (9, n or more columns: cells 0..n-1) rows
:data:`SOIL_ROWS` (tan(phi), not phi); ``flags`` (3, n) bool rows firm, impassable, valid;
``gear`` (len(GEAR_ROWS),) one gear, or (len(GEAR_ROWS), n) one per cell;
``cov`` (len(terms.COVARIATES), n); ``out`` (len(OUTPUTS), n); ``lf`` (n,) uint8; ``aspect`` (n,) the
upslope azimuth [rad clockwise from grid north] and ``hs`` (8, n) the ground speed in each heading of
:data:`HEADINGS_DEG` [m/s], or both empty (no per-heading speeds).
Units: m, N, Pa, m/s.
"""

from __future__ import annotations

import math

import numpy as np

from ..codes import HEADINGS_DEG, LIMITING_CODE, UINT8_NODATA  # noqa: F401 (HEADINGS_DEG: the hs rows)
from ..physics._law import jit
from ..physics.mobility import heading_speed, vehicle_motion
from ..physics.pressure_sinkage import pressure_and_work
from ..physics.shear import firm_surface_traction_coef, soil_traction_coef
from ..physics.solvers import first_layer_halley, first_layer_start, gear_constants, operating_slip, \
    second_layer_halley, sinkage, sinkage_first_layer
from ..physics.mobility import traction_limited_slope_pct
from ..physics.track import track_sinkage
from ..physics.vmath import vexp, vlog
from ..physics.wheel import contact_length
from .terms import soil_modifiers

#: rows of the soil array
SOIL_ROWS = ("k1", "n1", "k2", "n2", "layer_depth", "c", "tan_phi", "K", "pmax")
#: rows of the gear array (wheel load per wheel [N], speeds [m/s], power [W])
GEAR_ROWS = ("radius", "width", "deflection", "wheel_load", "n_axles", "clearance", "design_slip", "mu_vehicle",
             "firm_mu", "firm_slip_ref", "power_W", "efficiency", "max_speed", "min_speed", "track_length", "kind")
#: rows of ``out``, in order
OUTPUTS = ("sinkage_m", "buried", "pz_extrapolated", "motion_resistance_coef", "traction_coef",
           "dp_coef", "drawbar_pull_N", "max_slope_traction_pct", "operating_slip",
           "max_slope_power_pct", "speed_up_mps", "speed_down_mps", "speed_kph", "go")
#: cells per block
BLOCK = 256

_NON_SOIL = LIMITING_CODE["non_soil"]
_Z_FLOOR = 1e-9
_contact = contact_length.scalar
_firm_mu = firm_surface_traction_coef.scalar
_slope_t = traction_limited_slope_pct.scalar
_track_z = track_sinkage.scalar
_UNIFORM, _ROAD_WHEELS = 1.0, 2.0
# cos and sin of the headings k 45 deg, exact where they are 0 or +-1 and equal where they are
# equal (so the speeds are symmetric about the fall line, and level across it, bit for bit)
_HEAD_COS = np.array([1.0, math.sqrt(0.5), 0.0, -math.sqrt(0.5), -1.0, -math.sqrt(0.5), 0.0, math.sqrt(0.5)])
_HEAD_SIN = np.array([0.0, math.sqrt(0.5), 1.0, math.sqrt(0.5), 0.0, -math.sqrt(0.5), -1.0, -math.sqrt(0.5)])


@jit
def _g(gear, row, i):
    """Gear value ``row`` for cell i: ``gear`` 1-D is one gear for every cell (numba compiles
    that case apart, without a per-read branch), 2-D holds a column per cell."""
    if gear.ndim == 1:
        return gear[row]
    return gear[row, i]


@jit
def _mu_t(i, A, KL, firm, fmu, fref):
    """Gross traction coefficient at slip i: on soil A g(|i| L / K), on a firm surface its slip curve."""
    if firm:
        return _firm_mu(i, fmu, fref)
    return soil_traction_coef(i, A, KL)


#: Halley passes over a block before its cells still iterating go to the safeguarded solves
_HALLEY_PASSES = 12
#: a Halley step below this leaves an error ~ step^3, below 1e-15 in ln z
_HALLEY_TOL = 1e-5
# block sinkage status (st): a first-layer root below z_max (0) or below a layer interface (7), a
# second-layer root (6), buried (1), at the 1e-9 m floor (2), the general solve (3), none (4),
# two layers, not yet placed (5)
_FIRST, _BURIED, _FLOOR, _GENERAL, _NONE, _TWO, _SECOND, _FIRST_D = 0, 1, 2, 3, 4, 5, 6, 7


@jit
def _sinkage_block(s0, mb, soil, flags, gear, mods, ftab, zb, bb, ub, qb, sb, st, kb, nb, hb, lay, consts):
    """Sinkage of cells s0 .. s0+mb-1 into ``zb`` (z) and ``bb`` (buried), in passes.

    ``consts`` caches the gear's logarithms (:func:`gear_constants`) while the gear does not
    change (always, in a map). With the per-gear table ``ftab`` (one radius and deflection) the
    wheel cells are solved with the block (:func:`_block_roots`); otherwise (a radius or
    deflection per cell) they take the general safeguarded solve
    (:func:`ngnrmm_map.physics.solvers.sinkage`), as do layer interfaces at or above 1e-9 m.
    """
    use_ftab = ftab.size > 0
    for j in range(mb):
        i = s0 + j
        r_, b_, dl, W = _g(gear, 0, i), _g(gear, 1, i), _g(gear, 2, i), _g(gear, 3, i)
        if W != consts[0] or b_ != consts[1] or r_ != consts[2] or dl != consts[3]:
            consts[0], consts[1], consts[2], consts[3] = W, b_, r_, dl
            c6 = gear_constants(W, b_, r_, dl)
            for k in range(6):
                consts[4 + k] = c6[k]
        zmax, lnzmax, lnW, lnb, half_l2r, half_ld2 = consts[4], consts[5], consts[6], consts[7], consts[8], consts[9]
        st[j] = _NONE                               # no sinkage (firm, impassable, no load)
        zb[j] = 0.0
        bb[j] = False
        if flags[0, i] or flags[1, i] or not W > 0.0:
            continue
        k1, n1, k2, n2, d = soil[0, i], soil[1, i], soil[2, i], soil[3, i], soil[4, i]
        if mods.shape[1] > 0:
            k1, k2, n1, n2 = k1 * mods[0, j], k2 * mods[0, j], n1 + mods[1, j], n2 + mods[1, j]
        if _g(gear, 15, i) == _UNIFORM:             # a track on b x L: the plate's closed form
            zb[j] = _track_z(W / (b_ * _g(gear, 14, i)), k1, n1, k2, n2, d)
            continue
        if use_ftab and (d >= zmax or d > _Z_FLOOR):
            st[j] = _FIRST if d >= zmax else _TWO   # solved with the block
            kb[j] = k1
            nb[j] = n1
            qb[j] = lnW - lnb
            lay[0, j] = k2
            lay[1, j] = n2
            lay[4, j] = d
        else:
            st[j] = _GENERAL
            zb[j], bb[j] = sinkage(W, b_, r_, dl, k1, n1, k2, n2, d, zmax, lnzmax, lnW, lnb, half_l2r, half_ld2)
    if use_ftab:
        _block_roots(s0, mb, gear, ftab, zb, bb, ub, qb, sb, st, kb, nb, hb, lay, consts)


@jit
def _block_roots(s0, mb, gear, ftab, zb, bb, ub, qb, sb, st, kb, nb, hb, lay, consts):
    """The sinkage of the block's cells placed by :func:`_sinkage_block` (k1 in ``kb``, n1 in
    ``nb``, ln W - ln b in ``qb`` (kept there for second-layer roots, ln q for first-layer ones);
    ``lay`` rows k2, n2, then k1 d^n1, d^n2, d, z),
    in branch-free passes over the block that compile to SIMD lanes (``hb``: each cell's upper
    bound of ln z in the first layer).

    The table's ends decide a buried wheel (z_max) and a root at the 1e-9 m floor
    (:func:`~ngnrmm_map.physics.solvers.first_layer_seed`'s test). Below a layer interface
    (d < z_max) the capacity at d decides the layer: the root is in the first layer (bracket up to
    ln d) when the wheel's capacity there carries the load, else in the second, where the
    capacity at z_max decides a buried wheel. Roots start from closed-form seeds and take
    Halley steps on the exact contact length
    (:func:`~ngnrmm_map.physics.solvers.first_layer_halley`,
    :func:`~ngnrmm_map.physics.solvers.second_layer_halley`) until the step is below
    :data:`_HALLEY_TOL` (a step cut at the bracket's end does not count). A cell stops at its own
    first such step, so its result does not depend
    on the other cells of its block. A cell not there after :data:`_HALLEY_PASSES` passes (none
    in the bench theatres), or with a NaN, takes the safeguarded solve: on the tabulated contact
    length (:func:`~ngnrmm_map.physics.solvers.sinkage_first_layer`) for one layer, the general
    one (:func:`~ngnrmm_map.physics.solvers.sinkage`) for two.
    """
    R, dl, zmax, lnzmax, half_l2r, half_ld2 = consts[2], consts[3], consts[4], consts[5], consts[8], consts[9]
    m = int(ftab[3])
    lo, Flo, Fhi = ftab[0], ftab[4], ftab[4 + m]
    k2b, n2b, pdb, dn2b, db, zr = lay[0], lay[1], lay[2], lay[3], lay[4], lay[5]
    n_two = 0
    for j in range(mb):
        n_two += 1 if st[j] == _TWO else 0
    if n_two > 0:                                   # which layer holds the root (SIMD lanes)
        for j in range(mb):
            s = st[j]
            n1, n2, k2, c = nb[j], n2b[j], k2b[j], qb[j]
            ud = vlog(db[j])
            lnk1 = vlog(kb[j])
            q1 = c - lnk1
            D = db[j] + dl
            D = D if D < R else R
            first = 0.5 * vlog(2.0 * R * D - D * D) + n1 * ud >= q1       # the capacity at d carries W
            pd = vexp(lnk1 + n1 * ud)                                     # k1 d^n1
            dn2 = vexp(n2 * ud)
            buried = Fhi + vlog(pd + k2 * (vexp(n2 * lnzmax) - dn2)) < c
            u2 = (c - vlog(k2) - half_l2r) / (n2 + 0.5)
            u2 = u2 if (ud < u2 and u2 < lnzmax) else 0.5 * (ud + lnzmax)
            two = s == _TWO
            st[j] = (_FIRST_D if first else (_BURIED if buried else _SECOND)) if two else s
            hb[j] = ud if two else lnzmax           # the first layer's upper bound, ln d or ln z_max
            pdb[j] = pd
            dn2b[j] = dn2
            ub[j] = u2
    else:
        for j in range(mb):
            hb[j] = lnzmax
    n_second = 0
    if n_two > 0:
        for j in range(mb):
            n_second += 1 if st[j] == _SECOND else 0
    for j in range(mb):                             # first-layer start and the table's ends
        n1 = nb[j]
        s = st[j]
        hi = hb[j]
        q, u = first_layer_start(qb[j], kb[j], n1, half_l2r, half_ld2, lo, hi)
        one = s == _FIRST or s == _FIRST_D
        buried = s == _FIRST and Fhi + n1 * lnzmax < q
        floor = one and Flo + n1 * lo >= q
        qb[j] = q if one else qb[j]
        ub[j] = u if one else ub[j]
        st[j] = _BURIED if buried else (_FLOOR if floor else s)
        root = (one and not buried and not floor) or s == _SECOND
        sb[j] = math.inf if root else 0.0           # |sb| >= tolerance: still stepping
    for _ in range(_HALLEY_PASSES):
        live = 0
        for j in range(mb):                         # (the exps apart: two shorter chains, more cells in flight)
            zr[j] = vexp(ub[j])
        for j in range(mb):
            u = ub[j]
            step = abs(sb[j]) >= _HALLEY_TOL and st[j] != _SECOND
            un, cut = first_layer_halley(u, zr[j], nb[j], qb[j], R, dl, lo, hb[j])
            d = math.inf if cut else un - u
            ub[j] = un if step else u
            sb[j] = d if step else sb[j]
            live += 1 if (step and abs(d) >= _HALLEY_TOL) else 0
        if n_second > 0:
            for j in range(mb):
                u = ub[j]
                step = abs(sb[j]) >= _HALLEY_TOL and st[j] == _SECOND
                un, cut = second_layer_halley(u, n2b[j], k2b[j], pdb[j], dn2b[j], qb[j], R, dl, hb[j], lnzmax)
                d = math.inf if cut else un - u
                ub[j] = un if step else u
                sb[j] = d if step else sb[j]
                live += 1 if (step and abs(d) >= _HALLEY_TOL) else 0
        if live == 0:
            break
    for j in range(mb):
        zr[j] = vexp(ub[j])
    for j in range(mb):
        s = st[j]
        if s == _FIRST or s == _FIRST_D or s == _SECOND:
            if abs(sb[j]) < _HALLEY_TOL:
                zb[j] = zr[j]
            elif s == _FIRST:
                u, _b = sinkage_first_layer(qb[j], nb[j], ftab, lnzmax)
                zb[j] = math.exp(u)
            else:                                   # the general solve, with the cell's load and width
                W, b_ = _g(gear, 3, s0 + j), _g(gear, 1, s0 + j)
                zm, lzm, lnW, lnb, h2r, hd2 = gear_constants(W, b_, R, dl)
                zb[j], bb[j] = sinkage(W, b_, R, dl, kb[j], nb[j], k2b[j], n2b[j], db[j], zm, lzm, lnW, lnb, h2r, hd2)
        elif s == _BURIED:
            zb[j] = zmax
            bb[j] = True
        elif s == _FLOOR:
            zb[j] = math.exp(lo)


@jit
def st_scratch():
    """The cell's per-block scratch (:func:`st_cells_with`): a caller that evaluates many
    blocks makes it once."""
    B = BLOCK
    return (np.zeros(B), np.zeros(B, np.bool_), np.zeros(B), np.zeros(B), np.zeros(B), np.zeros(B, np.int64),
            np.zeros(B, np.bool_), np.zeros(B), np.zeros(B), np.zeros(B), np.zeros(B), np.full(10, np.nan),
            np.empty((5, B)), np.empty((5, 0)), np.zeros(B), np.zeros(B), np.zeros(B), np.zeros((6, B)))


@jit
def st_cells(soil, flags, grade, slip, gear, has_power, codes, params, cov, ftab, gtab, out, lf, aspect, hs):
    """Evaluate the ST model on cells 0..n-1 (layout in the module docstring).

    ``grade`` is tan(theta) of the steepest slope, ``slip`` the slip (size 1 or n) at which
    traction, drawbar pull and dp are reported; ``codes``/``params``/``cov`` the compiled
    extension terms and their covariates (:mod:`ngnrmm_map.models.terms`); ``ftab`` the gear's
    :func:`~ngnrmm_map.physics.solvers.sinkage_table` when the gear has one radius and deflection,
    else empty; ``gtab`` :data:`~ngnrmm_map.physics.solvers.G_TABLE`. Invalid cells get NaN
    (0 for the two flags) and limiting factor 255; without a powertrain (``has_power`` False)
    speeds, power-limited slope and GO are NaN and the limiting factor 0. With ``hs`` (8, n), each
    heading's speed (:func:`~ngnrmm_map.physics.mobility.heading_speed`) at the grade
    G cos(aspect - heading): 0 where NOGO in that heading, NaN where the cell is invalid.
    """
    st_cells_with(st_scratch(), soil, flags, grade, slip, gear, has_power, codes, params, cov, ftab, gtab, out, lf,
                  aspect, hs)


@jit
def st_cells_with(scratch, soil, flags, grade, slip, gear, has_power, codes, params, cov, ftab, gtab, out, lf, aspect,
                  hs):
    """:func:`st_cells` with the scratch of :func:`st_scratch` (the same results whatever it
    held: every value is written before it is read; the cached gear constants are checked
    against the gear)."""
    n = grade.size
    nan = np.nan
    B = BLOCK
    zb, bb, ub, qb, sb, st, okb, Ab, KLb, mdb, msb, consts, mods_b, no_mods, kb, nb, hb, lay = scratch
    with_terms = codes.size > 0
    mods = mods_b if with_terms else no_mods
    for s0 in range(0, n, B):
        mb = min(B, n - s0)
        if with_terms:
            for j in range(mb):
                km, na, cm, tm, bull = soil_modifiers(codes, params, cov, s0 + j)
                mods[0, j], mods[1, j], mods[2, j], mods[3, j], mods[4, j] = km, na, cm, tm, bull
        _sinkage_block(s0, mb, soil, flags, gear, mods, ftab, zb, bb, ub, qb, sb, st, kb, nb, hb, lay, consts)
        # forces: pressure, resistance, the traction's patch constants (the design slip in ub)
        for j in range(mb):
            i = s0 + j
            z = zb[j]
            okb[j] = False
            if not (flags[2, i] and math.isfinite(z)):
                for k in range(out.shape[0]):
                    out[k, i] = nan
                out[1, i] = 0.0
                out[2, i] = 0.0
                lf[i] = UINT8_NODATA
                continue
            r_, b_, dl, W, Na = _g(gear, 0, i), _g(gear, 1, i), _g(gear, 2, i), _g(gear, 3, i), _g(gear, 4, i)
            isfirm = flags[0, i]
            k1, n1, k2, n2, di = soil[0, i], soil[1, i], soil[2, i], soil[3, i], soil[4, i]
            c, tphi = soil[5, i], soil[6, i]
            bull_a = 0.0
            if with_terms:
                k1, k2, n1, n2 = k1 * mods[0, j], k2 * mods[0, j], n1 + mods[1, j], n2 + mods[1, j]
                c, tphi, bull_a = c * mods[2, j], tphi * mods[3, j], mods[4, j]
            kind = _g(gear, 15, i)
            L = _g(gear, 14, i) if kind == _UNIFORM else _contact(z, r_, dl)
            if not bb[j] and z <= di and L > 0.0 and z > 1.001 * _Z_FLOOR:
                # at a root inside the first layer b L p = W: no power of z needed (not at the
                # 1e-9 m floor, where the capacity exceeds the load)
                pz = W / (b_ * L)
                integ = pz * z / (n1 + 1.0)
            else:
                pz, integ = pressure_and_work(z, k1, n1, k2, n2, di)
            mu_soil = 0.0
            if flags[1, i]:
                mu_soil = nan
            elif not isfirm:
                mu_soil = b_ * integ / (W * Na)
                if bull_a != 0.0:
                    mu_soil += bull_a * (z / r_) ** 2 / Na
            pmax = soil[8, i]
            if kind == 0.0:
                A = b_ * L * c / W + tphi                  # traction coefficient's soil factor
                KL = soil[7, i] / L
            else:                                          # a track: thrust over b x L at W_t
                Lt = _g(gear, 14, i)
                A = b_ * Lt * c / (W * Na) + tphi
                KL = soil[7, i] / Lt
            out[0, i] = z
            out[1, i] = 1.0 if bb[j] else 0.0
            out[2, i] = 1.0 if ((not isfirm) and math.isfinite(pmax) and pz > pmax) else 0.0
            out[3, i] = mu_soil
            okb[j] = True
            Ab[j] = A
            KLb[j] = KL
            msb[j] = mu_soil
            ub[j] = _g(gear, 6, i)
        for j in range(mb):                                # SIMD lanes: the soil's traction at the design slip
            mdb[j] = soil_traction_coef(ub[j], Ab[j], KLb[j])
        for j in range(mb):
            if not okb[j]:
                continue
            i = s0 + j
            W, Na, idz, muv = _g(gear, 3, i), _g(gear, 4, i), ub[j], _g(gear, 7, i)
            fm, fr = _g(gear, 8, i), _g(gear, 9, i)
            isfirm = flags[0, i]
            A, KL, mu_soil = Ab[j], KLb[j], msb[j]
            s_rep = slip[i] if slip.size > 1 else slip[0]
            mu_des = _firm_mu(idz, fm, fr) if isfirm else mdb[j]
            mu_rep = mu_des if s_rep == idz else _mu_t(s_rep, A, KL, isfirm, fm, fr)
            dp = mu_rep - mu_soil - muv
            kind = _g(gear, 15, i)
            out[4, i] = mu_rep
            out[5, i] = dp
            # the vehicle's normal load; without powertrain one wheel's, or one track's (n road wheels)
            out[6, i] = dp * W * (2.0 * Na if has_power else (1.0 if kind == 0.0 else Na))
            out[7, i] = _slope_t(mu_des, mu_soil, muv)
            mdb[j] = mu_des
        _motion_block(s0, mb, flags, grade, gear, has_power, gtab, zb, bb, okb, Ab, KLb, mdb, msb, out, lf, aspect, hs)


@jit
def _motion_block(s0, mb, flags, grade, gear, has_power, gtab, zb, bb, okb, Ab, KLb, mdb, msb, out, lf, aspect, hs):
    """Operating slips, speeds, GO and the limiting factor of a block's valid cells (and the
    per-heading speeds when ``hs`` has columns)."""
    nan = np.nan
    headings = hs.shape[1] > 0
    for j in range(mb):
        if not okb[j]:
            if headings:
                for k in range(8):
                    hs[k, s0 + j] = nan
            continue
        i = s0 + j
        W, Na, idz, muv = _g(gear, 3, i), _g(gear, 4, i), _g(gear, 6, i), _g(gear, 7, i)
        fm, fr = _g(gear, 8, i), _g(gear, 9, i)
        g = abs(grade[i])
        isfirm = flags[0, i]
        isimp = flags[1, i]
        A, KL, mu_des, mu_soil = Ab[j], KLb[j], mdb[j], msb[j]
        mu_up = mu_soil + muv + g
        s_up = operating_slip(mu_up, idz, A, KL, isfirm, fm, fr, mu_des, gtab)   # (NaN on impassable soil)
        out[8, i] = nan if isimp else s_up
        if not has_power:
            for k in range(9, out.shape[0]):
                out[k, i] = nan
            lf[i] = 0
            if headings:
                for k in range(8):
                    hs[k, i] = nan
            continue
        if isimp:
            out[9, i] = nan
            for k in range(10, 14):
                out[k, i] = 0.0
            lf[i] = _NON_SOIL
            if headings:
                for k in range(8):
                    hs[k, i] = 0.0
            continue
        mu_dn = mu_soil + muv - g
        s_dn = operating_slip(mu_dn, idz, A, KL, isfirm, fm, fr, mu_des, gtab) if mu_dn > 0.0 else 0.0
        sinks = bb[j] or zb[j] >= _g(gear, 5, i)
        v_up, v_dn, smg, go, code, slope_p = vehicle_motion(
            mu_soil, muv, g, mu_des, s_up, s_dn, sinks, False, _g(gear, 10, i), _g(gear, 11, i), W * 2.0 * Na,
            _g(gear, 12, i), _g(gear, 13, i))
        out[9, i] = slope_p
        out[10, i] = v_up
        out[11, i] = v_dn
        out[12, i] = smg
        out[13, i] = 1.0 if go else 0.0
        lf[i] = code
        if headings:
            P, eta, weight, vx, vn = _g(gear, 10, i), _g(gear, 11, i), W * 2.0 * Na, _g(gear, 12, i), _g(gear, 13, i)
            ca, sa = math.cos(aspect[i]), math.sin(aspect[i])
            for k in range(8):                      # G cos(aspect - k 45 deg), by the angle difference
                gk = g * (ca * _HEAD_COS[k] + sa * _HEAD_SIN[k])
                sk = operating_slip(mu_soil + muv + gk, idz, A, KL, isfirm, fm, fr, mu_des, gtab)
                hs[k, i] = heading_speed(mu_soil, muv, gk, mu_des, sk, sinks, P, eta, weight, vx, vn)
