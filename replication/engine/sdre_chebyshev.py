"""``g(L) w`` for the SDRE gain, ``g(l) = sqrt(l^2 + c) - l`` (``c = 1/nu``), by
Chebyshev interpolation on a proven enclosure of the spectrum: matrix-vector products
with ``L`` and ``+ - * / sqrt`` only, no eigendecomposition (issue 30).

Enclosure.  ``L`` is the kernel's graph Laplacian of a ball (``sdre.py``): symmetric,
``L_ii = sum_{j != i} |L_ij|``, so by Gershgorin every eigenvalue lies in
``[0, b]``, ``b = 2 max_i L_ii`` (widened by ``1e-12`` relative for the rounding of the
computed diagonal).  ``b`` is at most ``2 a(0) (n - 1)/N``.

Interpolant.  With ``l = (b/2)(1 + t)``, ``p_K(t) = sum_{k=0}^K c_k T_k(t)``
interpolates ``f(t) = g(l)`` in the ``K + 1`` Chebyshev points of the second kind
``t_j = cos(j pi / K)`` (ATAP: L. N. Trefethen, *Approximation Theory and
Approximation Practice*, ch. 3-4), its coefficients from the discrete cosine sums
``c_k = (2/K) sum''_j f(t_j) cos(j k pi / K)`` (first and last terms halved, and
``c_0``, ``c_K`` halved).  ``p_K(L) w`` is evaluated by Clenshaw's recurrence: ``K``
products with ``(2/b) L - I``.

Degree (the proof).  ``g`` is analytic except on the cuts ``l = i y``, ``|y| >=
sqrt(c)``, where ``l^2 + c`` is real and ``<= 0`` (principal square root).  In ``t``
the branch points are ``t = -1 +- i s``, ``s = 2 sqrt(c) / b``, and the cuts run
vertically from them away from the real axis.  The Bernstein ellipse ``E_rho`` (foci
``+-1``) through the branch points has semi-major axis ``A = (|t - 1| + |t + 1|)/2 =
(sqrt(4 + s^2) + s)/2`` and ``rho = A + sqrt(A^2 - 1)``; being convex and symmetric
about the real axis, its interior meets the line ``Re t = -1`` only between the two
branch points, so ``f`` is analytic in the open ``E_rho``.  There ``|t| < A``, hence
``|l| < m = (b/2)(1 + A)`` and ``|f| <= sqrt(|l|^2 + c) + |l| < M = sqrt(m^2 + c) + m``.
ATAP Theorem 8.2 then bounds the interpolant:

    max_{[0, b]} |g - p_K| <= 4 M rho^{-K} / (rho - 1).

``g`` decreases on ``[0, inf)`` (``g' = l / sqrt(l^2 + c) - 1 < 0``), so on the
deviation subspace ``g(L) >= g(b) I`` and ``||(p_K(L) - g(L)) w|| <= (4 M rho^{-K} /
(rho - 1)) ||w|| <= tau ||g(L) w||`` once ``4 M rho^{-K} / (rho - 1) <= tau g(b)``.
:func:`degree` returns the least such ``K`` for ``tau = TOLERANCE = 1e-13``: the
truncation error is below ``1e-13`` relative, in the 2-norm of each spatial component.
Rounding comes on top (Clenshaw's recurrence is stable on ``[-1, 1]``; measured
against the eigendecomposition in ``tests/test_sdre.py``: below ``1e-12``).

Sizes: at ``nu = 1/4`` the degree is 5 to 25 for the balls of ``make bench`` (``b``
from 0.1 to 2); it grows like ``sqrt(nu b)`` for weak controls (``nu = 4``, ``b = 2``:
49; ``nu = 1e6``: about 1600), where the eigendecomposition is cheaper:
:func:`cheaper_than_eigh` decides, from operation counts.

The nodes come from ``_sin_half_pi``, a Taylor series in IEEE arithmetic, not from
libm: the same bits on every CPU (numba compiles without fused multiply-add).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

_JIT = dict(cache=True, boundscheck=False)

#: relative truncation error of ``p_K(L) w`` (module docstring)
TOLERANCE = 1e-13
#: widening of the Gershgorin bound for the rounding of the computed diagonal
_WIDEN = 1.0 + 1e-12
#: the degree beyond which the search stops (the eigendecomposition is then used)
MAX_DEGREE = 4096


#: ``1/(n (n - 1))`` for n = 25, 23, ..., 3: the Taylor factors of ``_sin_half_pi``
_SIN_FACTORS = tuple(1.0 / (n * (n - 1)) for n in range(25, 1, -2))


@njit(**_JIT)
def _sin_half_pi(q):
    """``sin(q pi / 2)`` for ``-1 <= q <= 1``: Taylor series to ``x^25`` (remainder below
    ``(pi/2)^27 / 27! < 2e-23``), in ``+ - *`` only."""
    x = q * (math.pi / 2.0)
    s = x * x
    p = 1.0
    for r in _SIN_FACTORS:  # x (1 - s/(2*3) (1 - s/(4*5) (...)))
        p = 1.0 - s * p * r
    return x * p


@njit(**_JIT)
def g_of(lam, c):
    """``g(l) = sqrt(l^2 + c) - l`` as ``c / (sqrt(l^2 + c) + l)``: no cancellation."""
    return c / (math.sqrt(lam * lam + c) + lam)


@njit(**_JIT)
def degree(b, c):
    """The least ``K`` with ``4 M rho^{-K} / (rho - 1) <= TOLERANCE g(b)`` for the
    spectrum enclosure ``[0, b]`` and ``c = 1/nu`` (module docstring), or
    ``MAX_DEGREE + 1`` if none up to ``MAX_DEGREE``; 0 for ``b = 0`` (``L = 0``)."""
    if b <= 0.0:
        return 0
    s = 2.0 * math.sqrt(c) / b
    A = 0.5 * (math.sqrt(4.0 + s * s) + s)
    rho = A + math.sqrt(A * A - 1.0)
    m = 0.5 * b * (1.0 + A)
    M = math.sqrt(m * m + c) + m
    target = TOLERANCE * g_of(b, c)
    bound = 4.0 * M / (rho - 1.0)
    for K in range(1, MAX_DEGREE + 1):
        bound /= rho
        if bound <= target:
            return K
    return MAX_DEGREE + 1


@njit(**_JIT)
def coefficients(b, c, K):
    """``c_0 ... c_K`` of the interpolant of ``g`` on ``[0, b]`` in ``K + 1`` Chebyshev
    points of the second kind (module docstring)."""
    out = np.zeros(K + 1)
    if K == 0:
        out[0] = g_of(0.0, c)
        return out
    # node t_m = cos(m pi / K) = sin((K - 2m) pi / (2K)): antisymmetric to the last bit
    t = np.empty(K + 1)
    for m in range(K + 1):
        t[m] = _sin_half_pi((K - 2 * m) / K)
    f = np.empty(K + 1)
    for j in range(K + 1):
        f[j] = g_of(0.5 * b * (1.0 + t[j]), c)
    for j in range(K + 1):
        fj = 0.5 * f[j] if j == 0 or j == K else f[j]
        idx = 0  # j k mod 2K: cos(j k pi / K) = t[idx], reflected past K
        for k in range(K + 1):
            out[k] += fj * (t[idx] if idx <= K else t[2 * K - idx])
            idx += j
            if idx >= 2 * K:
                idx -= 2 * K
    for k in range(K + 1):
        out[k] *= 2.0 / K
    out[0] *= 0.5
    out[K] *= 0.5
    return out


@njit(**_JIT)
def widened(top):
    """``b = 2 max_i L_ii`` from ``top = max_i L_ii``, widened (module docstring,
    "Enclosure")."""
    return 2.0 * top * _WIDEN


def enclosure(L: np.ndarray) -> float:
    """:func:`widened` of a Laplacian's largest diagonal entry."""
    return widened(float(np.diag(L).max()))


def apply(L: np.ndarray, W: np.ndarray, b: float, coef: np.ndarray, out: np.ndarray):
    """``out = p_K(L) W`` (``W`` of shape (D, n)) for a Laplacian ``L`` with spectrum
    in ``[0, b]``: :func:`apply_scaled` of ``((2/b) L - I)^T``."""
    T = np.ascontiguousarray(((2.0 / b) * L - np.eye(len(L))).T)
    W = np.ascontiguousarray(W)
    apply_scaled(T, W, np.asarray(coef, float), out, *(np.empty_like(W) for _ in range(3)))


#: the enclosure grid ``2^(j/4)``: the mantissas of one octave, rounded up
_QUARTERS = (0.5946035575013605, 0.7071067811865476, 0.8408964152537145, 1.0)
#: coefficient sets kept per hook call (distinct grid levels), and their largest degree
_SLOTS, _CACHED_DEGREE = 16, 64


@njit(**_JIT)
def level(b):
    """The least point of the grid ``{q 2^e : q in _QUARTERS}`` that is ``>= b > 0``: the
    enclosure ``[0, level(b)]`` holds ``[0, b]``, and the balls of one stage share a few
    levels, hence their coefficients (:func:`lookup`)."""
    m, e = math.frexp(b)
    for q in _QUARTERS:
        if m <= q:
            return math.ldexp(q, e)
    return math.ldexp(1.0, e)


@njit(**_JIT)
def new_cache():
    """Empty coefficient cache of one hook call: ``(table, levels, degrees, used)``."""
    return (np.zeros((_SLOTS, _CACHED_DEGREE + 1)), np.zeros(_SLOTS),
            np.zeros(_SLOTS, np.int64), np.zeros(1, np.int64))


@njit(**_JIT)
def lookup(cache, b, c):
    """``(level, K, coefficients)`` for a spectrum in ``[0, b]``, ``b > 0``: the
    interpolant on ``[0, level(b)]``, computed once per level and call where ``K <=
    _CACHED_DEGREE`` and a slot is free.  A degree beyond ``MAX_DEGREE`` comes with
    empty coefficients (the caller takes the eigendecomposition)."""
    table, levels, degrees, used = cache
    top = level(b)
    for s in range(used[0]):
        if levels[s] == top:
            return top, degrees[s], table[s, :degrees[s] + 1]
    K = degree(top, c)
    if K > MAX_DEGREE:
        return top, K, np.zeros(0)
    coef = coefficients(top, c, K)
    if K <= _CACHED_DEGREE and used[0] < _SLOTS:
        s = used[0]
        levels[s], degrees[s] = top, K
        table[s, :K + 1] = coef
        used[0] += 1
    return top, K, coef


@njit(**_JIT)
def cheaper_than_eigh(K, n, D):
    """True if Clenshaw's ``K`` products of an ``(n, n)`` matrix with ``D`` vectors cost
    fewer operations than the eigendecomposition (about ``9 n^3``: Householder
    tridiagonalisation with accumulated transformations and implicit QL) and its two
    products with ``D`` vectors."""
    return K <= MAX_DEGREE and 2 * K * D * n * n + K * K <= 9 * n * n * n + 4 * D * n * n


@njit(**_JIT)
def apply_scaled(T, W, coef, out, b1, b2, tb):
    """``out = p_K(L) W`` for ``W`` (D, n), component-major, by Clenshaw's recurrence,
    given ``T = ((2/b) L - I)^T`` (the transpose: the products below then run over
    contiguous rows): ``B_k = c_k W + 2 T B_{k+1} - B_{k+2}``, ``p_K(L) W = c_0 W +
    T B_1 - B_2``.  ``b1``, ``b2``, ``tb``: work arrays of ``W``'s shape."""
    D, n = W.shape
    K = coef.shape[0] - 1
    b1[:] = 0.0
    b2[:] = 0.0
    for k in range(K, 0, -1):
        _matvec(T, b1, tb)
        for c in range(D):
            for a in range(n):
                new = coef[k] * W[c, a] + 2.0 * tb[c, a] - b2[c, a]
                b2[c, a] = b1[c, a]
                b1[c, a] = new
    if K == 0:
        tb[:] = 0.0
    else:
        _matvec(T, b1, tb)
    for c in range(D):
        for a in range(n):
            out[c, a] = coef[0] * W[c, a] + tb[c, a] - b2[c, a]


@njit(**_JIT)
def _matvec(Tt, X, out):
    """``out[c] = T X[c]`` from ``Tt = T^T``: for each ``e``, ``out[c] += Tt[e] X[c, e]``.
    Every entry is summed over ``e`` in index order, as a row-by-row dot product would
    be, but the innermost loop is elementwise, so the compiler's SIMD lanes each do the
    same IEEE operations: the same bits at every vector width.  The components go
    through one pass over each row of ``Tt`` (d = 1, 2, 3 written out)."""
    D, n = X.shape
    out[:] = 0.0
    if D == 1:
        for e in range(n):
            x0 = X[0, e]
            for a in range(n):
                out[0, a] += Tt[e, a] * x0
    elif D == 2:
        for e in range(n):
            x0, x1 = X[0, e], X[1, e]
            for a in range(n):
                t = Tt[e, a]
                out[0, a] += t * x0
                out[1, a] += t * x1
    else:
        for e in range(n):
            x0, x1, x2 = X[0, e], X[1, e], X[2, e]
            for a in range(n):
                t = Tt[e, a]
                out[0, a] += t * x0
                out[1, a] += t * x1
                out[2, a] += t * x2
