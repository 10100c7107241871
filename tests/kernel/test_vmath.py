"""Accuracy of the vectorisable elementary functions of the batch kernel (fracdamp_env.kernel.vmath)."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from fracdamp_env.kernel.vmath import RGAMMA3_COEFS, vexp, vexpm1, vlog, vlog1p, vrgamma3, vsinpi


@njit(cache=False)
def _apply(which, x):
    out = np.empty_like(x)
    for i in range(x.size):
        if which == 0:
            out[i] = vexp(x[i])
        elif which == 1:
            out[i] = vexpm1(x[i])
        elif which == 2:
            out[i] = vlog(x[i])
        elif which == 3:
            out[i] = vlog1p(x[i])
        elif which == 4:
            out[i] = vsinpi(x[i])
        else:
            out[i] = vrgamma3(x[i])
    return out


def _ulps(got, ref):
    return float(np.max(np.abs(got - ref) / np.spacing(np.abs(ref))))


_RNG = np.random.default_rng(20261216)
_EDGE = np.array([0.0, 1e-300, -1e-300, 0.5, 1.0, 2.0])


@pytest.mark.parametrize(
    ("which", "fn", "x", "ulps"),
    [
        (0, np.exp, np.r_[_RNG.uniform(-708, 708, 200_000), _RNG.uniform(-1, 1, 100_000), _EDGE, -708.0, 708.0], 2),
        (1, np.expm1, np.r_[_RNG.uniform(-1.4, 1.4, 300_000), 10.0 ** _RNG.uniform(-300, 0, 20_000),
                            -(10.0 ** _RNG.uniform(-300, 0, 20_000)), -1.4, 1.4], 6),
        (2, np.log, np.r_[10.0 ** _RNG.uniform(-307, 307, 200_000), _RNG.uniform(0.5, 2.0, 100_000),
                          2.0**-1022, 1.7e308, 1.0, 2.0, np.sqrt(2.0)], 2),
        (3, np.log1p, np.r_[10.0 ** _RNG.uniform(-300, 300, 100_000), -(10.0 ** _RNG.uniform(-300, -1e-9, 100_000)),
                            _RNG.uniform(-0.999, 1.0, 100_000), 1e-300], 2),
    ],
    ids=["exp", "expm1", "log", "log1p"],
)
def test_elementary_functions_within_their_stated_ulps(which, fn, x, ulps):
    """Each function is within its docstring's bound (units in the last place of numpy's value)."""
    got = _apply(which, x)
    ref = fn(x)
    nz = ref != 0.0
    assert np.all(got[~nz] == 0.0)
    assert _ulps(got[nz], ref[nz]) <= ulps


def test_exp_clamps_and_log1p_keeps_tiny_arguments():
    """vexp clamps its argument to |x| <= 708 (finite, no overflow); log1p(y) = y where 1 + y rounds to 1."""
    got = _apply(0, np.array([-1000.0, 1000.0]))
    assert np.all(np.isfinite(got))
    assert got[0] == pytest.approx(np.exp(-708.0)) and got[1] == pytest.approx(np.exp(708.0))
    tiny = np.array([1e-17, -1e-17, 5e-300])
    assert np.array_equal(_apply(3, tiny), tiny)


def _mp_values(fn, x):
    import mpmath as mp

    with mp.workdps(30):
        return np.array([float(fn(mp.mpf(v))) for v in x])


def test_sinpi_and_rgamma3_against_mpmath():
    """sin(pi q) within 3 ulp (relative, also at q -> 0 and q -> 1), 1/Gamma(3 - q) within 4 ulp, on [0, 1]."""
    import mpmath as mp

    q = np.r_[_RNG.uniform(0, 1, 3000), np.linspace(0, 1, 1001)[1:-1], 1e-300, 1e-12, 1 - 1e-12, 1 - 2**-53, 0.5]
    assert _ulps(_apply(4, q), _mp_values(lambda v: mp.sin(mp.pi * v), q)) <= 3
    assert np.array_equal(_apply(4, np.array([0.0, 1.0])), [0.0, 0.0])
    q = np.r_[q, 0.0, 1.0]
    assert _ulps(_apply(5, q), _mp_values(lambda v: 1 / mp.gamma(3 - v), q)) <= 4


def test_rgamma3_coefficients_are_the_documented_fit():
    """RGAMMA3_COEFS is what its comment says: mpmath's degree-15 Chebyshev fit at 40 digits."""
    import mpmath as mp

    with mp.workdps(40):
        fit = mp.chebyfit(lambda w: 1 / mp.gamma(3 - (w + 1) / 2), [-1, 1], 16)
    assert tuple(float(c) for c in fit[::-1]) == RGAMMA3_COEFS


def test_digamma_within_1e_14_of_mpmath_on_its_range():
    """``vdigamma`` on [1, 4] (the reverse mode's psi(3 - q), q in [0, 1], and am3's psi(2 - q)) is within 1e-14
    absolute of mpmath's digamma at 30 digits, on 20 000 random points and the ends and integers."""
    import mpmath

    from fracdamp_env.kernel.vmath import vdigamma

    @njit(cache=False)
    def apply(x):
        out = np.empty_like(x)
        for i in range(x.size):
            out[i] = vdigamma(x[i])
        return out

    x = np.r_[np.random.default_rng(20261225).uniform(1.0, 4.0, 20_000), 1.0, 2.0, 3.0, 4.0]
    with mpmath.workdps(30):
        ref = np.array([float(mpmath.digamma(mpmath.mpf(float(v)))) for v in x])
    assert float(np.max(np.abs(apply(x) - ref))) <= 1e-14
