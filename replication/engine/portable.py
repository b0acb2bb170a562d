"""Arithmetic whose result does not depend on the CPU (issues 21.4 and 29).

The same seed must give the same bytes on every x86-64 machine.  Elementwise
``+ - * /`` and ``sqrt`` are correctly rounded by IEEE 754, so numpy gives the
same bits on every SIMD path.  Three kinds of operation do not:

* numpy's ``exp``, ``log``, ``sin``, ``power``, ``arctan``, ... on float64 have loops
  for AVX2 + FMA and for AVX-512 (SVML) besides libm ones
  (``numpy.lib.introspect.opt_func_info``), and glibc's libm itself (numpy's baseline
  loops, Python's ``math``, numba's calls) picks FMA variants by the CPU; they differ in
  the last bit of some results;
* BLAS reductions (``@``, ``np.dot``, scipy's L-BFGS-B inside) add in an order
  chosen by OpenBLAS's kernel for the CPU;
* reductions whose order a library is free to change.

Here: :func:`exp`, :func:`log`, :func:`arctan` and :func:`cos_sin` written out in
elementwise IEEE arithmetic (no libm, no fused multiply-add: numpy never contracts two
ufuncs), each within 1 ulp of the exact value (fdlibm's reductions and splittings of
the last additions, with Taylor series in place of its minimax polynomials;
``tests/test_portable.py`` checks the bounds against 50-digit mpmath), :func:`power`,
:func:`geomspace` and :func:`arctan2_one` built on them, and :func:`total` /
:func:`dot`, sums in one fixed pairwise order written out as elementwise additions of
halves.  Use them wherever a result is logged or decides a branch
(``tests/test_portable_static.py`` checks the engine and the experiments for the rest).
"""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

# ln 2 split so that k * _LN2_HI is exact for |k| < 2**11 (Cody and Waite)
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00
#: ``r coth(r/2) = 2 + sum_n 2 B_2n r^2n / (2n)!`` (Bernoulli numbers B_2 .. B_16), the
#: series in place of fdlibm's minimax polynomial (|r| <= ln2 / 2: remainder below 2**-70)
_BERNOULLI = (Fraction(1, 6), Fraction(-1, 30), Fraction(1, 42), Fraction(-1, 30),
              Fraction(5, 66), Fraction(-691, 2730), Fraction(7, 6), Fraction(-3617, 510))
_EXP_SERIES = tuple(float(2 * b / math.factorial(2 * n)) for n, b in enumerate(_BERNOULLI, 1))


def exp(a):
    """``e**a`` elementwise, the same bits on every CPU, within 1 ulp: ``a = k ln 2 + r``
    (Cody and Waite, ``r`` as ``hi - lo``) and fdlibm's ``e**r = 1 + r + r c / (2 - c)``,
    ``c = r - r^2 (1/6 - r^2/360 + ...)``, the small terms added before 1 and ``hi``."""
    a = np.asarray(a, dtype=float)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        k = np.rint(a * _INV_LN2)
        hi = a - k * _LN2_HI
        lo = k * _LN2_LO
        r = hi - lo
        t = r * r
        p = np.full_like(t, _EXP_SERIES[-1])
        for c in _EXP_SERIES[-2::-1]:
            p = p * t + c
        c = r - t * p
        y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
        out = np.ldexp(y, np.clip(np.nan_to_num(k), -2000, 2000).astype(np.int64))
    out = np.where(np.isnan(a), np.nan, np.where(a == np.inf, np.inf,
                                                 np.where(a == -np.inf, 0.0, out)))
    return out[()] if out.ndim == 0 else out


#: ln(1 + f) = 2 atanh s, s = f / (2 + f): the series of ``R`` in ``2 s + s R``,
#: ``R = sum_{n>=1} 2 s^(2n) / (2n + 1)``, to n = 13 (|s| <= 0.1716: remainder below 2**-70)
_LOG_SERIES = tuple(2.0 / (2 * n + 1) for n in range(1, 14))


def log(a):
    """Natural log elementwise, the same bits on every CPU, within 1 ulp (fdlibm's
    splitting of the last additions, with the series of atanh in place of its minimax
    polynomial); ``log(0) = -inf``, ``log(inf) = inf``, NaN below 0.

    ``a = 2**k m`` with ``m`` in ``[sqrt(1/2), sqrt 2)``; ``f = m - 1`` is exact, and
    ``ln(1 + f) = f - (f^2/2 - s (f^2/2 + R))`` with ``s = f / (2 + f)`` keeps the
    rounded terms small next to ``f`` and ``k ln 2``."""
    a = np.asarray(a, dtype=float)
    m, e = np.frexp(np.where(np.isfinite(a) & (a > 0), a, 1.0))
    low = m < np.sqrt(0.5)
    m, k = np.where(low, 2.0 * m, m), np.where(low, e - 1, e).astype(float)
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    R = np.full_like(z, _LOG_SERIES[-1])
    for c in _LOG_SERIES[-2::-1]:
        R = R * z + c
    R = R * z
    hfsq = 0.5 * f * f
    out = k * _LN2_HI - ((hfsq - (s * (hfsq + R) + k * _LN2_LO)) - f)
    with np.errstate(invalid="ignore"):
        out = np.where(a == 0, -np.inf, np.where(a == np.inf, np.inf,
                                                 np.where((a < 0) | np.isnan(a), np.nan, out)))
    return out[()] if out.ndim == 0 else out


_EXACT_POWERS = {1.0: lambda a: a + 0.0, -1.0: lambda a: 1.0 / a, 2.0: lambda a: a * a,
                 0.5: np.sqrt, -0.5: lambda a: 1.0 / np.sqrt(a), 0.0: np.ones_like}


def power(a, b):
    """``a**b`` elementwise for ``a > 0`` (``0`` and ``inf`` as ``exp(b ln a)`` gives), the
    same bits on every CPU: ``exp(b * log(a))``, so the error grows with the exponent,
    within ``1 + 3 |b ln a|`` ulp (``b ln a`` carries the relative error of one product
    and of :func:`log`); a scalar ``b`` of 1, -1, 2, 1/2 or 0 is correctly rounded
    (``a``, ``1/a``, ``a*a``, ``sqrt a``, 1: numpy's own fast paths) and -1/2 is
    ``1 / sqrt a`` (two roundings: within 1.5 ulp; the compiled kernel's form).
    NaN for ``a < 0``."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if b.ndim == 0 and float(b) in _EXACT_POWERS:  # correctly rounded, as numpy's fast paths
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            out = np.asarray(_EXACT_POWERS[float(b)](a))
        return out[()] if out.ndim == 0 else out
    with np.errstate(invalid="ignore", over="ignore"):
        out = exp(b * log(a))
    out = np.where((b == 0) | (a == 1), 1.0, out)  # also 0**0, inf**0 and 1**inf
    return out[()] if out.ndim == 0 else out


def geomspace(start: float, stop: float, num: int) -> np.ndarray:
    """``num`` points from ``start`` to ``stop`` (both > 0, both kept exactly) with
    equal ratios, as ``numpy.geomspace`` but through :func:`exp` and :func:`log`."""
    out = exp(np.linspace(log(start), log(stop), num))
    out = np.atleast_1d(out)
    if num > 0:
        out[0], out[-1] = start, stop
    return out


#: arctan at the centres of fdlibm's reduction, each as a sum hi + lo (hi the double
#: nearest, lo the double nearest the rest; tests/test_portable.py checks them with mpmath)
_ATAN_HI = (4.63647609000806093515e-01, 7.85398163397448278999e-01,
            9.82793723247329054082e-01, 1.57079632679489655800e+00)
_ATAN_LO = (2.26987774529616870924e-17, 3.06161699786838301793e-17,
            1.39033110312309984516e-17, 6.12323399573676603587e-17)
#: Taylor series of (x - arctan x) / x^3 = 1/3 - x^2/5 + ... to x^50 (|x| <= 7/16:
#: remainder below 2**-75)
_ATAN_SERIES = tuple((-1.0 if n % 2 else 1.0) / (2 * n + 3) for n in range(26))


def arctan(a):
    """``arctan a`` elementwise, the same bits on every CPU, within 1 ulp: fdlibm's
    reduction (``|a|`` below 7/16 directly; else to ``t`` with ``|t| < 7/16`` around
    ``c`` = 1/2, 1, 3/2 or inf, with ``arctan c`` as a sum hi + lo) and the Taylor
    series, the small terms added before ``hi``."""
    a = np.asarray(a, dtype=float)
    x = np.abs(a)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        region = np.searchsorted(np.array([7 / 16, 11 / 16, 19 / 16, 39 / 16]), x, side="right")
        t = np.select([region == 1, region == 2, region == 3, region == 4],
                      [(2.0 * x - 1.0) / (2.0 + x), (x - 1.0) / (x + 1.0),
                       (x - 1.5) / (1.0 + 1.5 * x), -1.0 / x], x)
    z = t * t
    q = np.full_like(z, _ATAN_SERIES[-1])
    for c in _ATAN_SERIES[-2::-1]:
        q = q * z + c
    q = t * (z * q)  # t - arctan t
    i = np.maximum(region - 1, 0)
    hi, lo = np.take(_ATAN_HI, i), np.take(_ATAN_LO, i)
    r = np.where(region == 0, t - q, hi - ((q - lo) - t))
    out = np.where(np.isnan(a), np.nan, np.copysign(r, a))
    return out[()] if out.ndim == 0 else out


#: pi/2 in three pieces (fdlibm's pio2_1, pio2_2 of 33 bits each, so ``k`` times them is
#: exact for ``|k| < 2**20``, and the rest pio2_2t)
_PIO2 = (1.57079632673412561417e+00, 6.07710050630396597660e-11, 2.02226624879595063154e-21)
#: the largest ``|a|`` :func:`cos_sin` reduces exactly
COS_SIN_MAX = 2.0 ** 19 * np.pi
#: Taylor coefficients of sin (x^3 on: -1/3!, 1/5!, ...) and cos (x^4 on: 1/4!, -1/6!, ...)
_SIN_SERIES = tuple(float(Fraction(-1 if n % 2 else 1, math.factorial(2 * n + 1)))
                    for n in range(1, 11))
_COS_SERIES = tuple(float(Fraction(-1 if n % 2 else 1, math.factorial(2 * n)))
                    for n in range(2, 12))


def cos_sin(a):
    """``(cos a, sin a)`` elementwise for ``|a| <= COS_SIN_MAX``, the same bits on every
    CPU: ``a = k pi/2 + y`` with ``y`` as a sum hi + lo (fdlibm's two-step Cody-Waite
    reduction), then fdlibm's kernels with Taylor series on ``|y| <= pi/4``."""
    a = np.asarray(a, dtype=float)
    finite = np.isfinite(a)
    if np.any(np.abs(a[finite]) > COS_SIN_MAX):
        raise ValueError(f"a must lie in [-{COS_SIN_MAX:.6g}, {COS_SIN_MAX:.6g}] "
                         f"(cos_sin reduces by pi/2 exactly only there)")
    x = np.where(finite, a, 0.0)
    k = np.rint(x * (2.0 / np.pi))
    t = x - k * _PIO2[0]
    w = k * _PIO2[1]
    r = t - w
    w = k * _PIO2[2] - ((t - r) - w)
    hi = r - w
    lo = (r - hi) - w
    z = hi * hi
    ps = np.full_like(z, _SIN_SERIES[-1])
    for c in _SIN_SERIES[-2:0:-1]:
        ps = ps * z + c
    v = z * hi
    sin = hi - ((z * (0.5 * lo - v * ps) - lo) - v * _SIN_SERIES[0])
    pc = np.full_like(z, _COS_SERIES[-1])
    for c in _COS_SERIES[-2::-1]:
        pc = pc * z + c
    hz = 0.5 * z
    one = 1.0 - hz
    cos = one + (((1.0 - one) - hz) + (z * (z * pc) - hi * lo))
    n = np.mod(k, 4.0)
    c_out = np.select([n == 0, n == 1, n == 2], [cos, -sin, -cos], sin)
    s_out = np.select([n == 0, n == 1, n == 2], [sin, cos, -sin], -cos)
    c_out, s_out = np.where(finite, c_out, np.nan), np.where(finite, s_out, np.nan)
    if c_out.ndim == 0:
        return c_out[()], s_out[()]
    return c_out, s_out


def arctan2_one(t):
    """``arctan2(1, t)`` = ``pi/2 - arctan t`` in (0, pi), written without cancellation
    (``arctan(1/t)`` for t > 0), the same bits on every CPU, within 2 ulp."""
    t = np.asarray(t, dtype=float)
    pos = t > 0.0
    with np.errstate(divide="ignore", over="ignore"):
        out = np.where(pos, arctan(1.0 / np.where(pos, t, 1.0)), np.pi / 2.0 - arctan(t))
    return out[()] if out.ndim == 0 else out


def total(a) -> float:
    """The sum of every entry of ``a`` in a fixed pairwise order: zeros pad it to a
    power of two, then the second half is added to the first until one is left."""
    a = np.array(a, dtype=float).ravel()
    size = 1 << max(0, (a.size - 1).bit_length())
    if size != a.size:
        a = np.concatenate([a, np.zeros(size - a.size)])
    while a.size > 1:
        half = a.size // 2
        a = a[:half] + a[half:]
    return float(a[0]) if a.size else 0.0


def dot(a, b) -> float:
    """``sum(a * b)`` over every entry, in :func:`total`'s fixed order."""
    return total(np.multiply(a, b))
