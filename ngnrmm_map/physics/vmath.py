"""exp and log in plain arithmetic, so that a loop calling them compiles to SIMD lanes.

numba compiles ``math.exp``/``math.log`` to calls of the C library, one value at a time, and the
compiler cannot put a call in a vector lane (this numba's LLVM has no vector math library). These
two are written from arithmetic, comparisons and bit moves only, so a branch-free loop over a
block of cells that calls them is vectorised (AVX-512: 8 cells per instruction). Measured on this
machine (2026-12-24, a loop over 4096 values): exp 0.86 ns a value against the library's 2.8,
log 1.06 against 2.3; called from a loop that does not vectorise they are no faster than the
library's.

Accuracy (``tests/test_vmath.py``, 10^6 values per range): within 1 unit in the last place of
the C library's result everywhere (exp: ~11 % of values differ by one unit; log: under 1 % away
from 1, ~8 % on [0.5, 2]); special values as the library (NaN, +-inf, 0, subnormals, overflow).

Methods (textbook argument reductions):
* exp(x) = 2^k e^r, k = round(x / ln 2), r = x - k ln 2 with ln 2 split in a high part exact
  in k x ln2_hi and a low part (Cody and Waite), |r| <= ln 2 / 2; e^r - 1 by its Taylor series to
  r^13 (truncation below 4e-18), written r + r^2 p(r); 2^k built from its exponent bits in two
  factors so that subnormal results and k = 1024 are exact.
* log(x) = e ln 2 + log m, x = m 2^e with m in [sqrt(1/2), sqrt(2)); log m = 2 atanh(s),
  s = f / (2 + f), f = m - 1, |s| <= 0.1716; 2 atanh(s) = 2 s + s R(s^2), R by its Taylor series
  to s^22 (truncation below 1e-18 relative), and f - (f^2/2 - s (f^2/2 + R)) to keep the low bits
  of f (the form of Sun's fdlibm, which this derives from the series rather than a minimax fit).
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ._law import jit_inline


@intrinsic
def _bits(typingctx, x):
    """The IEEE-754 bits of a float64, as an int64 (no conversion: a register move)."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def _from_bits(typingctx, x):
    """The float64 whose IEEE-754 bits are the int64 ``x``."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


_LN2_HI = 6.93147180369123816490e-01      # ln 2 to 32 bits: k x _LN2_HI is exact for |k| < 2^20
_LN2_LO = 1.90821492927058770002e-10      # ln 2 - _LN2_HI
_INV_LN2 = 1.0 / math.log(2.0)
_SQRT2 = math.sqrt(2.0)
_TWO54 = 2.0 ** 54
_TINY = 2.2250738585072014e-308           # the smallest normal float64
_MANT = (1 << 52) - 1
_ONE_BITS = 0x3FF0000000000000


@jit_inline
def vexp(x):
    """e^x [-], within 1 ulp of ``math.exp``; vectorises in a branch-free loop (module docstring)."""
    xc = min(max(x, -746.0), 710.0)            # beyond these e^x is 0 or inf
    k = math.floor(xc * _INV_LN2 + 0.5)
    r = (xc - k * _LN2_HI) - k * _LN2_LO
    p = 1.0 / 6227020800.0                     # 1/13!
    p = p * r + 1.0 / 479001600.0
    p = p * r + 1.0 / 39916800.0
    p = p * r + 1.0 / 3628800.0
    p = p * r + 1.0 / 362880.0
    p = p * r + 1.0 / 40320.0
    p = p * r + 1.0 / 5040.0
    p = p * r + 1.0 / 720.0
    p = p * r + 1.0 / 120.0
    p = p * r + 1.0 / 24.0
    p = p * r + 1.0 / 6.0
    p = p * r + 0.5
    em1 = r + r * r * p                        # e^r - 1
    ki = int(k)
    k1 = ki >> 1
    y = (1.0 + em1) * _from_bits((k1 + 1023) << 52) * _from_bits((ki - k1 + 1023) << 52)
    return y if x == x else x


@jit_inline
def vlog(x):
    """ln x [-], within 1 ulp of ``math.log``; NaN below 0, -inf at 0; vectorises in a branch-free
    loop (module docstring)."""
    sub = x < _TINY
    xs = x * _TWO54 if sub else x
    b = _bits(xs)
    e = ((b >> 52) & 0x7FF) - 1023
    m = _from_bits((b & _MANT) | _ONE_BITS)    # in [1, 2)
    big = m > _SQRT2
    m = m * 0.5 if big else m
    e = e + 1 if big else e
    e = e - 54 if sub else e
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    p = 2.0 / 23.0
    p = p * z + 2.0 / 21.0
    p = p * z + 2.0 / 19.0
    p = p * z + 2.0 / 17.0
    p = p * z + 2.0 / 15.0
    p = p * z + 2.0 / 13.0
    p = p * z + 2.0 / 11.0
    p = p * z + 2.0 / 9.0
    p = p * z + 2.0 / 7.0
    p = p * z + 2.0 / 5.0
    p = p * z + 2.0 / 3.0
    R = z * p                                  # 2 atanh(s) = 2 s + s R
    hfsq = 0.5 * f * f
    ef = float(e)
    y = ef * _LN2_HI + (f - (hfsq - (s * (hfsq + R) + ef * _LN2_LO)))
    if x != x or x == math.inf:
        y = x
    elif x == 0.0:
        y = -math.inf
    elif x < 0.0:
        y = math.nan
    return y
