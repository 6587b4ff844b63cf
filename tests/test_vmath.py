"""The SIMD exp and log (:mod:`ngnrmm_map.physics.vmath`) against the C library's, in units in
the last place (ulp), and that a loop calling them compiles to vector instructions."""

import math

import numpy as np
import pytest
from numba import njit

from ngnrmm_map.physics.vmath import vexp, vexpm1, vlog, vtan


@njit(nogil=True, error_model="numpy")
def _loop_exp(a, o):
    for i in range(a.size):
        o[i] = vexp(a[i])


@njit(nogil=True, error_model="numpy")
def _loop_log(a, o):
    for i in range(a.size):
        o[i] = vlog(a[i])


def _ulps(a, b):
    """Distance in representable doubles (both finite and of one sign)."""
    return np.abs(a.view(np.int64) - b.view(np.int64))


def _run(f, x):
    o = np.empty_like(x)
    f(x, o)
    return o


@pytest.mark.parametrize("lo, hi", [(-1.0, 1.0), (-30.0, 5.0), (-700.0, 700.0), (-745.0, -708.0)])
def test_exp_within_one_ulp_of_libm(lo, hi):
    x = np.random.default_rng(3).uniform(lo, hi, 200_000)
    got, ref = _run(_loop_exp, x), np.exp(x)
    ok = ref > 0.0
    assert _ulps(got[ok], ref[ok]).max() <= 1
    assert np.array_equal(got[~ok], ref[~ok])


@pytest.mark.parametrize("lo, hi", [(0.5, 2.0), (1e-9, 1.0), (1.0, 1e8), (1e-310, 1e-300), (1e300, 1.7e308)])
def test_log_within_one_ulp_of_libm(lo, hi):
    x = np.exp(np.random.default_rng(4).uniform(math.log(lo), math.log(hi), 200_000))
    assert _ulps(_run(_loop_log, x), np.log(x)).max() <= 1


def test_special_values_as_libm():
    """Zeros, subnormals, overflow, infinities and NaN exactly as the library (finite normal
    results are within 1 ulp, above)."""
    x = np.array([0.0, -0.0, 1e-320, 709.79, 710.0, -745.1, -745.2, -1e4, 1e4, np.nan, np.inf, -np.inf])
    with np.errstate(all="ignore"):
        np.testing.assert_array_equal(_run(_loop_exp, x), np.exp(x))
        x = np.array([0.0, -0.0, 1.0, 1e-320, 5e-324, 1.7e308, np.nan, np.inf])
        pos = x[~(x < 0.0)]                         # log of a negative: NaN in both (checked below)
        np.testing.assert_array_equal(_run(_loop_log, pos), np.log(pos))
    assert np.isnan(_run(_loop_log, np.array([-1.0, -np.inf, -1e-300]))).all()


def test_round_trip():
    x = np.random.default_rng(5).uniform(-20.0, 20.0, 10_000)
    np.testing.assert_allclose(_run(_loop_log, _run(_loop_exp, x)), x, rtol=0, atol=4e-15)


def test_a_loop_of_them_vectorises():
    """The reason they exist: a plain loop over them uses packed (SIMD) arithmetic. Packed
    instructions are checked by name in the loop's machine code (x86; elsewhere skipped)."""
    import platform
    if platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip("machine code checked on x86 only")
    x = np.linspace(0.5, 2.0, 64)
    for f in (_loop_exp, _loop_expm1, _loop_log, _loop_tan):
        _run(f, x)
        asm = next(iter(f.inspect_asm().values()))
        assert "mulpd" in asm, f.__name__


@njit(nogil=True, error_model="numpy")
def _loop_tan(a, o):
    for i in range(a.size):
        o[i] = vtan(a[i])


@pytest.mark.parametrize("lo, hi", [(0.0, math.radians(60.0)), (-1.6, 1.6), (-100.0, 100.0)])
def test_tan_within_three_ulp_of_libm(lo, hi):
    x = np.random.default_rng(6).uniform(lo, hi, 200_000)
    got, ref = _run(_loop_tan, x), np.tan(x)
    same_sign = np.sign(got) == np.sign(ref)
    assert same_sign.all()
    u = _ulps(np.abs(got), np.abs(ref))
    assert u.max() <= 3 and np.mean(u <= 1) > 0.97


def test_tan_by_hand():
    # tan 45 deg = 1, tan 30 deg = 1/sqrt(3), tan 60 deg = sqrt(3), tan 0 = 0 (to 3 ulp)
    x = np.radians([45.0, 30.0, 60.0, 0.0, -45.0])
    np.testing.assert_allclose(_run(_loop_tan, x), [1.0, 1 / math.sqrt(3), math.sqrt(3), 0.0, -1.0], rtol=7e-16)
    assert np.isnan(_run(_loop_tan, np.array([np.nan, np.inf]))).all()


@njit(nogil=True, error_model="numpy")
def _loop_expm1(a, o):
    for i in range(a.size):
        o[i] = vexpm1(a[i])


@pytest.mark.parametrize("lo, hi", [(-1e-6, 1e-6), (-0.4, 0.4), (-40.0, 3.0), (-700.0, 700.0)])
def test_expm1_within_two_ulp_of_libm(lo, hi):
    x = np.random.default_rng(7).uniform(lo, hi, 200_000)
    got, ref = _run(_loop_expm1, x), np.expm1(x)
    assert (np.sign(got) == np.sign(ref)).all()
    assert _ulps(np.abs(got), np.abs(ref)).max() <= 2


def test_expm1_special_values():
    x = np.array([0.0, 1e-300, -1e-300, 5e-324, -800.0, 710.0, np.inf, -np.inf, np.nan])
    with np.errstate(all="ignore"):
        np.testing.assert_array_equal(_run(_loop_expm1, x), np.expm1(x))


def test_the_kernels_block_passes_vectorise():
    """The block passes that call them (the sinkage's Halley steps, the parameter draws) compile
    to packed divisions: an edit that made a pass scalar again (a short-circuit `and`, a loop that
    reads what it writes, a nested call not inlined) would fail here, not only in `make bench`.
    The functions are compiled afresh (the cached machine code cannot be inspected)."""
    import platform
    if platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip("machine code checked on x86 only")
    from ngnrmm_map.models import st_kernel, stochastic
    B = 256
    roots = njit(nogil=True, error_model="numpy")(st_kernel._block_roots.py_func)
    ftab = np.zeros(4 + 2 * 2049 + 4 + 65 * 513)
    ftab[3] = 2048
    z = np.zeros(B)
    roots(0, B, np.ones(16), ftab, z, np.zeros(B, np.bool_), z.copy(), z.copy(), z.copy(), np.zeros(B, np.int64),
          z.copy(), z.copy(), z.copy(), np.zeros((6, B)), np.zeros(10))
    draws = njit(nogil=True, error_model="numpy")(stochastic._draw_parameters.py_func)
    draws(np.ones((15, B)), B, np.ones(B, np.bool_), np.zeros((5, B)), np.zeros((9, B)), 0,
          np.arange(B, dtype=np.uint64), 0, 0, np.zeros(B))
    # the Halley steps' divisions, the log-normals' square roots: packed only where the loop is
    assert "divpd" in next(iter(roots.inspect_asm().values()))
    assert "sqrtpd" in next(iter(draws.inspect_asm().values()))
