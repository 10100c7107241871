"""Elementary functions that compiled loops can vectorise (no calls into libm).

numba turns ``math.exp`` and friends into calls of the C library, and a loop that calls
a function is not vectorised (there is no SVML on these machines). The batch kernel of
:mod:`fracdamp_env.kernel` evaluates the same functions for every row of a batch, so
here they are written out branch-free, with the exponent handled through the bits of
the float (two small LLVM intrinsics), and loops over rows become SIMD loops (AVX2:
four rows per instruction).

``vsinpi`` and ``vrgamma3`` give the two special functions of the order that a step
needs, sin(pi q) and 1/Gamma(3 - q) on [0, 1].

Accuracy (tests/kernel/test_vmath.py, against numpy or mpmath over their domains): ``vexp``,
``vlog``, ``vlog1p`` within 2 ulp, ``vsinpi`` 3 ulp, ``vrgamma3`` 4 ulp, ``vexpm1``
6 ulp. The polynomials are evaluated in
Estrin's form (short dependency chains). No fused multiply-adds are requested, so the
vector body and the scalar remainder of a loop give bit-identical results: a row's
result does not depend on where it sits in a batch.
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic


@intrinsic
def _f2i(typingctx, x):
    """The bits of a float64 as an int64 (LLVM bitcast)."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _i2f(typingctx, x):
    """An int64 reinterpreted as the bits of a float64 (LLVM bitcast)."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


_LN2_HI = 6.93147180369123816490e-01  # ln 2 split in two (Cody and Waite): hi has 32 bits
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.4426950408889634
_SHIFT = 6755399441055744.0  # 1.5 * 2^52: x + _SHIFT rounds x to an integer held in the low bits
_EXP_BIAS = 4503599627371519.0  # 2^52 + 1023
_SQRT2 = 1.4142135623730951


@njit(cache=True, forceinline=True, error_model="numpy")
def vexp(x):
    """exp(x), within 2 ulp for |x| < 708 (the argument is clamped to that range).

    x = k ln2 + r with |r| <= ln2/2, exp(r) by its Taylor polynomial of degree 13
    (truncation < 4e-18), 2^k assembled in the exponent bits.
    """
    x = min(max(x, -708.0), 708.0)
    kd = x * _INV_LN2 + _SHIFT
    kb = _f2i(kd)
    k = kd - _SHIFT
    r = (x - k * _LN2_HI) - k * _LN2_LO
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    p01 = 1.0 + r
    p23 = 0.5 + r * (1.0 / 6.0)
    p45 = 1.0 / 24.0 + r * (1.0 / 120.0)
    p67 = 1.0 / 720.0 + r * (1.0 / 5040.0)
    p89 = 1.0 / 40320.0 + r * (1.0 / 362880.0)
    p1011 = 1.0 / 3628800.0 + r * (1.0 / 39916800.0)
    p1213 = 1.0 / 479001600.0 + r * (1.0 / 6227020800.0)
    p = (p01 + r2 * p23) + r4 * (p45 + r2 * p67) + r8 * ((p89 + r2 * p1011) + r4 * p1213)
    return p * _i2f((kb + 1023) << 52)


@njit(cache=True, forceinline=True, error_model="numpy")
def vexpm1(x):
    """expm1(x) = exp(x) - 1, within 6 ulp for |x| <= 1.4 (the only range the kernel needs).

    The Taylor polynomial of degree 17 at y = x/2 (truncation < 3e-19), then
    expm1(2y) = expm1(y) (expm1(y) + 2), which has no cancellation.
    """
    y = 0.5 * x
    y2 = y * y
    y4 = y2 * y2
    y8 = y4 * y4
    y16 = y8 * y8
    a0 = 1.0 + y * 0.5
    a1 = 1.0 / 6.0 + y * (1.0 / 24.0)
    a2 = 1.0 / 120.0 + y * (1.0 / 720.0)
    a3 = 1.0 / 5040.0 + y * (1.0 / 40320.0)
    a4 = 1.0 / 362880.0 + y * (1.0 / 3628800.0)
    a5 = 1.0 / 39916800.0 + y * (1.0 / 479001600.0)
    a6 = 1.0 / 6227020800.0 + y * (1.0 / 87178291200.0)
    a7 = 1.0 / 1307674368000.0 + y * (1.0 / 20922789888000.0)
    a8 = 1.0 / 355687428096000.0
    e = y * (((a0 + y2 * a1) + y4 * (a2 + y2 * a3)) + y8 * ((a4 + y2 * a5) + y4 * (a6 + y2 * a7)) + y16 * a8)
    return e * (e + 2.0)


@njit(cache=True, forceinline=True, error_model="numpy")
def vlog(x):
    """log(x), within 2 ulp for normal x > 0 (meaningless elsewhere: callers select it away).

    x = 2^e m with m in [sqrt(1/2), sqrt(2)), log m = 2 atanh(s), s = (m-1)/(m+1),
    |s| < 0.172, by its odd series to s^23 (truncation < 1e-19).
    """
    b = _f2i(x)
    # the exponent as a float without an int64 -> float64 conversion (AVX2 has none)
    ef = _i2f(((b >> 52) & 0x7FF) | 0x4330000000000000) - _EXP_BIAS
    m = _i2f((b & 0xFFFFFFFFFFFFF) | 0x3FF0000000000000)  # mantissa in [1, 2)
    big = 1.0 if m > _SQRT2 else 0.0
    m = m * (1.0 - 0.5 * big)
    ef = ef + big
    s = (m - 1.0) / (m + 1.0)
    z = s * s
    z2 = z * z
    z4 = z2 * z2
    z8 = z4 * z4
    a = (1.0 / 3.0 + z * (1.0 / 5.0)) + z2 * (1.0 / 7.0 + z * (1.0 / 9.0))
    c = (1.0 / 11.0 + z * (1.0 / 13.0)) + z2 * (1.0 / 15.0 + z * (1.0 / 17.0))
    d = (1.0 / 19.0 + z * (1.0 / 21.0)) + z2 * (1.0 / 23.0)
    p = a + z4 * c + z8 * d
    lm = 2.0 * s + 2.0 * s * z * p
    return (ef * _LN2_HI + lm) + ef * _LN2_LO


@njit(cache=True, forceinline=True, error_model="numpy")
def vlog1p(y):
    """log1p(y) = log(1 + y), within 2 ulp for y > -1 (Goldberg's correction of log(1 + y))."""
    u = 1.0 + y
    d = u - 1.0
    return vlog(u) + (y - d) / u if d != 0.0 else y


# 1/Gamma(3 - q) on q in [0, 1] as a polynomial in w = 2q - 1, lowest degree first: the
# degree-15 Chebyshev fit of mpmath (``mpmath.chebyfit(lambda w: 1 / mpmath.gamma(3 - (w + 1) / 2),
# [-1, 1], 16)`` at 40 digits, fit error 2e-19; tests/kernel/test_vmath.py recomputes it).
RGAMMA3_COEFS = (
    0.7522527780636751, 0.26447576816965274, 0.0003828501356268017, -0.014464218791785607,
    -0.0026977870869402763, -2.1029667135715528e-05, 6.187446331345312e-05, 9.57934484200395e-06,
    3.0058825867249477e-07, -9.818623609559632e-08, -1.6221484875152805e-08, -8.834541530259144e-10,
    5.650092668392072e-11, 1.4109189651886693e-11, 1.050248241423449e-12, 7.661056488196823e-15,
)
_G = RGAMMA3_COEFS
# sin(x)/x = sum_k (-1)^k x^(2k) / (2k+1)!, k < 12 (truncation < 1e-18 for |x| <= pi/2)
_S = tuple((-1) ** k / math.factorial(2 * k + 1) for k in range(12))


@njit(cache=True, forceinline=True, error_model="numpy")
def vrgamma3(q):
    """1/Gamma(3 - q) for 0 <= q <= 1 (the last-interval weight of the product rule), within 4 ulp.

    A polynomial of degree 15 in w = 2q - 1 (:data:`RGAMMA3_COEFS`) in Estrin's form.
    """
    w = 2.0 * q - 1.0
    w2 = w * w
    w4 = w2 * w2
    w8 = w4 * w4
    lo = ((_G[0] + w * _G[1]) + w2 * (_G[2] + w * _G[3])) + w4 * ((_G[4] + w * _G[5]) + w2 * (_G[6] + w * _G[7]))
    hi = ((_G[8] + w * _G[9]) + w2 * (_G[10] + w * _G[11])) + w4 * ((_G[12] + w * _G[13]) + w2 * (_G[14] + w * _G[15]))
    return lo + w8 * hi


@njit(cache=True, forceinline=True, error_model="numpy")
def vsinpi(q):
    """sin(pi q) for 0 <= q <= 1, within 3 ulp (relative, also near q = 0 and q = 1).

    sin(pi q) = sin(pi u) with u = min(q, 1 - q) (1 - q exact for q >= 1/2), by the Taylor
    series of sin(x)/x to x^22 at x = pi u <= pi/2.
    """
    x = math.pi * min(q, 1.0 - q)
    z = x * x
    z2 = z * z
    z4 = z2 * z2
    z8 = z4 * z4
    lo = ((_S[0] + z * _S[1]) + z2 * (_S[2] + z * _S[3])) + z4 * ((_S[4] + z * _S[5]) + z2 * (_S[6] + z * _S[7]))
    hi = (_S[8] + z * _S[9]) + z2 * (_S[10] + z * _S[11])
    return x * (lo + z8 * hi)


# Bernoulli terms B_2k / (2k) of the digamma function's asymptotic series, k = 1..6
_B1, _B2, _B3, _B4, _B5, _B6 = 1.0 / 12, 1.0 / 120, 1.0 / 252, 1.0 / 240, 1.0 / 132, 691.0 / 32760


@njit(cache=True, forceinline=True, error_model="numpy")
def vdigamma(x):
    """psi(x) for 1 <= x <= 4, branch-free: psi(x) = psi(x + 8) - sum_{k<8} 1/(x + k), then the asymptotic
    series at z = x + 8 >= 9 to z^-12 (truncation < 4e-15; ``tests/kernel/test_vmath.py`` checks it against mpmath)."""
    s = 1.0 / x + 1.0 / (x + 1.0) + 1.0 / (x + 2.0) + 1.0 / (x + 3.0)
    s += 1.0 / (x + 4.0) + 1.0 / (x + 5.0) + 1.0 / (x + 6.0) + 1.0 / (x + 7.0)
    z = x + 8.0
    f = 1.0 / (z * z)
    ser = f * (_B1 - f * (_B2 - f * (_B3 - f * (_B4 - f * (_B5 - f * _B6)))))
    return vlog(z) - 0.5 / z - ser - s
