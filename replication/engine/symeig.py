"""Eigendecomposition of a real symmetric matrix in IEEE arithmetic only, compiled.

Householder tridiagonalisation and the implicit QL algorithm with Wilkinson-type
shifts (``tred2`` / ``tql2`` of EISPACK, as in the public-domain JAMA library),
written with ``+ - * /`` and ``sqrt`` alone (no ``hypot``, no BLAS or LAPACK): the
bits are the same on every x86-64 CPU and for every thread count, like the rest of
the compiled integrator (``rk4_template.py``), where LAPACK's blocked and threaded
kernels are not (and their threads, started inside the integrator's own, made a
100 x 100 decomposition 17 times slower on a loaded 2-core machine).

The eigenvectors are stored as the rows of ``Z`` (``A = Z^T diag(lam) Z``), so every
inner loop runs over contiguous memory.  Eigenvalues are not sorted.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

_JIT = dict(cache=True, boundscheck=False, error_model="numpy")


@njit(**_JIT)
def _tridiagonalise(Z, d, e):
    """Householder reduction of the symmetric ``Z`` (n, n) in place (tred2 on the
    transpose): diagonal ``d``, sub-diagonal ``e[1:]``, ``Z`` the accumulated
    orthogonal transformation, one row per basis vector."""
    n = Z.shape[0]
    for j in range(n):
        d[j] = Z[j, n - 1]
    for i in range(n - 1, 0, -1):
        scale = 0.0
        h = 0.0
        for k in range(i):
            scale += abs(d[k])
        if scale == 0.0:
            e[i] = d[i - 1]
            for j in range(i):
                d[j] = Z[j, i - 1]
                Z[j, i] = 0.0
                Z[i, j] = 0.0
        else:
            for k in range(i):
                d[k] /= scale
                h += d[k] * d[k]
            f = d[i - 1]
            g = math.sqrt(h)
            if f > 0:
                g = -g
            e[i] = scale * g
            h = h - f * g
            d[i - 1] = f - g
            for j in range(i):
                e[j] = 0.0
            for j in range(i):
                f = d[j]
                Z[i, j] = f
                g = e[j] + Z[j, j] * f
                for k in range(j + 1, i):
                    g += Z[j, k] * d[k]
                    e[k] += Z[j, k] * f
                e[j] = g
            f = 0.0
            for j in range(i):
                e[j] /= h
                f += e[j] * d[j]
            hh = f / (h + h)
            for j in range(i):
                e[j] -= hh * d[j]
            for j in range(i):
                f = d[j]
                g = e[j]
                for k in range(j, i):
                    Z[j, k] -= f * e[k] + g * d[k]
                d[j] = Z[j, i - 1]
                Z[j, i] = 0.0
        d[i] = h
    for i in range(n - 1):
        Z[i, n - 1] = Z[i, i]
        Z[i, i] = 1.0
        h = d[i + 1]
        if h != 0.0:
            for k in range(i + 1):
                d[k] = Z[i + 1, k] / h
            for j in range(i + 1):
                g = 0.0
                for k in range(i + 1):
                    g += Z[i + 1, k] * Z[j, k]
                for k in range(i + 1):
                    Z[j, k] -= g * d[k]
        for k in range(i + 1):
            Z[i + 1, k] = 0.0
    for j in range(n):
        d[j] = Z[j, n - 1]
        Z[j, n - 1] = 0.0
    Z[n - 1, n - 1] = 1.0
    e[0] = 0.0


@njit(**_JIT)
def _ql(Z, d, e):
    """Implicit QL iterations on the tridiagonal ``(d, e)`` (tql2), rotating the rows
    of ``Z``: ``d`` becomes the eigenvalues, row k of ``Z`` the k-th eigenvector."""
    n = Z.shape[0]
    for i in range(1, n):
        e[i - 1] = e[i]
    e[n - 1] = 0.0
    f = 0.0
    tst1 = 0.0
    eps = 2.0 ** -52
    for l in range(n):  # noqa: E741 - the algorithm's name
        tst1 = max(tst1, abs(d[l]) + abs(e[l]))
        m = l
        while m < n - 1 and not abs(e[m]) <= eps * tst1:
            m += 1
        if m > l:
            for _ in range(60):  # converges in 1-3 iterations; the cap only stops a NaN
                g = d[l]
                p = (d[l + 1] - g) / (2.0 * e[l])
                r = math.sqrt(p * p + 1.0)
                if p < 0:
                    r = -r
                d[l] = e[l] / (p + r)
                d[l + 1] = e[l] * (p + r)
                dl1 = d[l + 1]
                h = g - d[l]
                for i in range(l + 2, n):
                    d[i] -= h
                f += h
                p = d[m]
                c = c2 = c3 = 1.0
                el1 = e[l + 1]
                s = s2 = 0.0
                for i in range(m - 1, l - 1, -1):
                    c3 = c2
                    c2 = c
                    s2 = s
                    g = c * e[i]
                    h = c * p
                    r = math.sqrt(p * p + e[i] * e[i])
                    e[i + 1] = s * r
                    s = e[i] / r
                    c = p / r
                    p = c * d[i] - s * g
                    d[i + 1] = h + s * (c * g + s * d[i])
                    for k in range(n):
                        h = Z[i + 1, k]
                        Z[i + 1, k] = s * Z[i, k] + c * h
                        Z[i, k] = c * Z[i, k] - s * h
                p = -s * s2 * c3 * el1 * e[l] / dl1
                e[l] = s * p
                d[l] = c * p
                if not abs(e[l]) > eps * tst1:
                    break
        d[l] = d[l] + f
        e[l] = 0.0


@njit(**_JIT)
def eigh_rows(A):
    """``(lam, Z)`` with ``A = Z^T diag(lam) Z`` for a symmetric ``A`` (n, n), of which
    one triangle is read; the eigenvectors are the rows of ``Z``."""
    n = A.shape[0]
    Z = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            Z[i, j] = A[i, j]
    d, e = np.empty(n), np.empty(n)
    if n == 1:
        d[0] = A[0, 0]
        Z[0, 0] = 1.0
        return d, Z
    _tridiagonalise(Z, d, e)
    _ql(Z, d, e)
    return d, Z
