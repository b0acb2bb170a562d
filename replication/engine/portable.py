"""Arithmetic whose result does not depend on the CPU (issue 21.4).

The same seed must give the same bytes on every x86-64 machine.  Elementwise
``+ - * /`` and ``sqrt`` are correctly rounded by IEEE 754, so numpy gives the
same bits on every SIMD path.  Three kinds of operation do not:

* numpy's ``exp``, ``log`` and ``power`` on float64 take SVML code on CPUs with
  AVX512_SKX and libm elsewhere (and glibc's libm has FMA variants selected by
  the CPU), which differ in the last bit of some results;
* BLAS reductions (``@``, ``np.dot``, scipy's L-BFGS-B inside) add in an order
  chosen by OpenBLAS's kernel for the CPU;
* reductions whose order a library is free to change.

Here: :func:`exp`, :func:`log` and :func:`arctan` written out in elementwise IEEE arithmetic
(no libm, no fused multiply-add: numpy never contracts two ufuncs), accurate to
about 1 ulp, and :func:`total` / :func:`dot`, sums in one fixed pairwise order
written out as elementwise additions of halves.  Use them wherever a result is
logged or decides a branch.
"""
from __future__ import annotations

import numpy as np

# ln 2 split so that k * _LN2_HI is exact for |k| < 2**11 (Cody and Waite)
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00
#: Taylor coefficients 1/n! of exp on |r| <= ln2 / 2 (error below 2e-18 at n = 14)
_EXP_TAYLOR = tuple(1.0 / np.prod(np.arange(1.0, n + 1.0)) for n in range(15))


def exp(a):
    """``e**a`` elementwise, the same bits on every CPU (within 1 ulp of glibc's on
    2e5 samples)."""
    a = np.asarray(a, dtype=float)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        k = np.rint(a * _INV_LN2)
        r = (a - k * _LN2_HI) - k * _LN2_LO
        p = np.full_like(r, _EXP_TAYLOR[-1])
        for c in _EXP_TAYLOR[-2::-1]:
            p = p * r + c
        out = np.ldexp(p, np.clip(np.nan_to_num(k), -2000, 2000).astype(np.int64))
    out = np.where(np.isnan(a), np.nan, np.where(a == np.inf, np.inf,
                                                 np.where(a == -np.inf, 0.0, out)))
    return out[()] if out.ndim == 0 else out


def log(a):
    """Natural log elementwise, the same bits on every CPU (within 3 ulp of glibc's);
    ``log(0) = -inf``, ``log(inf) = inf``, NaN below 0."""
    a = np.asarray(a, dtype=float)
    m, e = np.frexp(np.where(np.isfinite(a) & (a > 0), a, 1.0))
    low = m < np.sqrt(0.5)
    m, e = np.where(low, 2.0 * m, m), np.where(low, e - 1, e).astype(float)
    f = (m - 1.0) / (m + 1.0)  # log m = 2 atanh f, |f| <= 0.1716
    s = f * f
    p = np.full_like(s, 1.0 / 25.0)
    for n in range(23, 0, -2):  # 1 + s/3 + s^2/5 + ... + s^12/25 (error < 1e-20)
        p = p * s + 1.0 / n
    out = e * _LN2_HI + (e * _LN2_LO + 2.0 * f * p)
    with np.errstate(invalid="ignore"):
        out = np.where(a == 0, -np.inf, np.where(a == np.inf, np.inf,
                                                 np.where((a < 0) | np.isnan(a), np.nan, out)))
    return out[()] if out.ndim == 0 else out


def geomspace(start: float, stop: float, num: int) -> np.ndarray:
    """``num`` points from ``start`` to ``stop`` (both > 0, both kept exactly) with
    equal ratios, as ``numpy.geomspace`` but through :func:`exp` and :func:`log`."""
    out = exp(np.linspace(log(start), log(stop), num))
    out = np.atleast_1d(out)
    if num > 0:
        out[0], out[-1] = start, stop
    return out


_SQRT3 = 1.7320508075688772
_TAN_PI_12 = 0.2679491924311227


def arctan(a):
    """``arctan a`` elementwise, the same bits on every CPU (within a few ulp): the
    argument reduced to ``[0, tan(pi/12)]`` (``1/a`` above 1, then the addition
    formula with ``tan(pi/6)``) and the Taylor series there (series error below
    1e-19; within 3 ulp of glibc's on 2e5 samples)."""
    a = np.asarray(a, dtype=float)
    x = np.abs(a)
    big = x > 1.0
    with np.errstate(divide="ignore"):
        y = np.where(big, 1.0 / np.where(big, x, 1.0), x)
    mid = y > _TAN_PI_12
    y = np.where(mid, (y * _SQRT3 - 1.0) / (y + _SQRT3), y)
    s = y * y
    p = np.full_like(s, 1.0 / 31.0)
    for n in range(29, 0, -2):  # y (1 - s/3 + s^2/5 - ... - s^15/31)
        p = 1.0 / n - s * p
    r = y * p + np.where(mid, np.pi / 6.0, 0.0)
    r = np.where(big, np.pi / 2.0 - r, r)
    out = np.where(np.isnan(a), np.nan, np.copysign(r, a))
    return out[()] if out.ndim == 0 else out


def arctan2_one(t):
    """``arctan2(1, t)`` = ``pi/2 - arctan t`` in (0, pi), written without cancellation
    (``arctan(1/t)`` for t > 0), the same bits on every CPU."""
    t = np.asarray(t, dtype=float)
    pos = t > 0.0
    with np.errstate(divide="ignore"):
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
