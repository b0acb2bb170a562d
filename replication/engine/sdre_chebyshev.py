"""``g(L) w`` for the SDRE gain, ``g(l) = sqrt(l^2 + c) - l`` (``c = 1/nu``), by
Chebyshev interpolation on a proven enclosure of the spectrum: matrix-vector products
with ``L`` and ``+ - * / sqrt`` only, no eigendecomposition (issue 30).

Enclosure.  ``L`` is the kernel's graph Laplacian of a ball (``sdre.py``): symmetric,
``L_ii = sum_{j != i} |L_ij|``, so by Gershgorin every eigenvalue lies in
``[0, b]``, ``b = 2 max_i L_ii``, at most ``2 a(0) (n - 1)/N``.  For a positive
definite kernel (``Kernel.positive_definite``) half of that suffices: with ``A =
[a(r_ij)]`` (self included, positive semi-definite) ``L = (1/N) (diag(A 1) - A) <=
(1/N) diag(A 1)`` in the Loewner order, so ``b = max_i (1/N) (A 1)_i = max_i (L_ii +
a(0)/N)``, and the lesser of the two bounds is taken.  On the flocks of ``make bench``
it is within 1 % of ``lambda_max(L)``, and the degree falls by a fifth; where the
interactions are weak against ``a(0)`` (steep kernels, sparse balls) Gershgorin's is
the lesser.  Either bound is widened by ``1e-12`` relative for the
rounding of the computed sums and kernel values (``n eps`` relative, below it for
``n < 2000``; beyond, the interpolant is evaluated a few ulps outside ``[-1, 1]``,
where ``T_k`` grows by a factor ``1 + O(k^2 n eps)``).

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
deviation subspace ``g(L) >= g(b) I`` and ``||(q(L) - g(L)) w|| <= max_{[0, b]} |g -
q| ||w|| <= tau ||g(L) w||`` for any polynomial ``q`` with ``max_{[0, b]} |g - q| <=
tau g(b)``.  The budget ``tau g(b)``, ``tau = TOLERANCE = 1e-13``, is spent in two
halves.  :func:`degree` returns the least ``K`` with ``4 M rho^{-K} / (rho - 1) <=
(tau/2) g(b)``: the interpolant ``p_K`` is within half of it.  The bound is loose
(its ``M`` and ``rho`` are those of the worst point of the ellipse), and the
computed coefficients decay faster, so :func:`interpolant` then drops the trailing
terms: ``q = sum_{k <= K'} c_k T_k`` for the least ``K'`` with ``sum_{k > K'} |c_k|
<= (tau/2) g(b)``, and ``|p_K - q| <= sum_{k > K'} |c_k|`` on ``[-1, 1]`` since
``|T_k| <= 1`` there.  So ``|g - q| <= tau g(b)``: the truncation error of ``q(L) w``
is below ``1e-13`` relative, in the 2-norm of each spatial component, with ``K'``
products instead of ``K`` (at ``nu = 1/4``: 11 instead of 14 on ``[0, 0.8]``).
Rounding comes on top, that of the coefficients too (about ``K eps`` of ``max
|g|``, below ``1e-14``; Clenshaw's recurrence is stable on ``[-1, 1]``; measured
against the eigendecomposition in ``tests/test_sdre.py``: below ``1e-12``).

Sizes: at ``nu = 1/4`` the degree ``K'`` is 5 to 20 for the balls of ``make bench`` (``b``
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
#: widening of the spectrum bound for the rounding of the computed sums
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
    """The least ``K`` with ``4 M rho^{-K} / (rho - 1) <= (TOLERANCE / 2) g(b)`` for the
    spectrum enclosure ``[0, b]`` and ``c = 1/nu`` (module docstring), or
    ``MAX_DEGREE + 1`` if none up to ``MAX_DEGREE``; 0 for ``b = 0`` (``L = 0``)."""
    if b <= 0.0:
        return 0
    s = 2.0 * math.sqrt(c) / b
    A = 0.5 * (math.sqrt(4.0 + s * s) + s)
    rho = A + math.sqrt(A * A - 1.0)
    m = 0.5 * b * (1.0 + A)
    M = math.sqrt(m * m + c) + m
    target = 0.5 * TOLERANCE * g_of(b, c)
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
def interpolant(b, c):
    """``(K', q)``: the coefficients ``q = c_0 ... c_K'`` of the interpolant of degree
    :func:`degree` on ``[0, b]``, its trailing terms dropped while their absolute sum
    stays within ``(TOLERANCE / 2) g(b)`` (module docstring): ``sum_k q_k T_k`` is
    within ``TOLERANCE g(b)`` of ``g``."""
    coef = coefficients(b, c, degree(b, c))
    budget = 0.5 * TOLERANCE * g_of(b, c)
    K = coef.shape[0] - 1
    tail = 0.0   # sum_{k > K} |c_k|, from the top
    while K > 0 and tail + abs(coef[K]) <= budget:
        tail += abs(coef[K])
        K -= 1
    return K, coef[:K + 1].copy()


@njit(**_JIT)
def widened(bound):
    """The enclosure ``[0, b]`` from a bound of the spectrum, ``2 max_i L_ii`` or, for a
    positive definite kernel, ``max_i (L_ii + a(0)/N)``: widened (module docstring,
    "Enclosure")."""
    return bound * _WIDEN


def enclosure(L: np.ndarray, self_term: float = None) -> float:
    """:func:`widened` of a Laplacian's Gershgorin bound, or, given ``self_term =
    a(0)/N`` of a positive definite kernel, of ``max_i L_ii + a(0)/N``."""
    top = float(np.diag(L).max())
    return widened(2.0 * top if self_term is None else min(2.0 * top, top + self_term))


def apply(L: np.ndarray, W: np.ndarray, b: float, coef: np.ndarray, out: np.ndarray):
    """``out = p_K(L) W`` (``W`` of shape (D, n)) for a Laplacian ``L`` with spectrum
    in ``[0, b]``: :func:`apply_scaled` of ``((2/b) L - I)^T``."""
    n = len(L)
    T = np.ascontiguousarray(((2.0 / b) * L - np.eye(n)).T)
    work = np.empty((SLOTS,) + np.shape(W))
    work[0] = W
    coef = np.asarray(coef, float)
    apply_scaled(T, work, coef.reshape(1, -1), 0, len(coef) - 1, n, n)
    out[...] = work[1]


#: the enclosure grid ``2^(j/4)``: the mantissas of one octave, rounded up
_QUARTERS = (0.5946035575013605, 0.7071067811865476, 0.8408964152537145, 1.0)
#: the octaves ``2^e``, ``_E_LOW <= e < _E_HIGH``, of :func:`table`, and its largest degree
_E_LOW, _E_HIGH, _TABLED_DEGREE = -64, 8, 64


@njit(**_JIT)
def _grid(b):
    """``(q, e)`` of the least grid point ``_QUARTERS[q] 2^e >= b > 0``."""
    m, e = math.frexp(b)
    for q in range(3):
        if m <= _QUARTERS[q]:
            return q, e
    return 3, e


@njit(**_JIT)
def level(b):
    """The least point of the grid ``{q 2^e : q in _QUARTERS}`` that is ``>= b > 0``: the
    enclosure ``[0, level(b)]`` holds ``[0, b]``, and the balls of a run share a few
    levels, hence their coefficients (:func:`table`)."""
    q, e = _grid(b)
    return math.ldexp(_QUARTERS[q], e)


@njit(**_JIT)
def _table(c):
    rows = 4 * (_E_HIGH - _E_LOW)
    coef, degrees = np.zeros((rows, _TABLED_DEGREE + 1)), np.full(rows, -1, np.int64)
    for row in range(rows):
        top = math.ldexp(_QUARTERS[row % 4], _E_LOW + row // 4)
        if degree(top, c) <= _TABLED_DEGREE:
            K, q = interpolant(top, c)
            degrees[row] = K
            coef[row, :K + 1] = q
    return coef, degrees


_TABLES: dict = {}


def table(c: float):
    """``(coefficients, degrees)`` of the interpolants of ``g`` (``c = 1/nu``) on every
    grid level ``[0, q 2^e]`` with ``2^-64 <= 2^e < 2^8`` and degree at most 64 (the
    others: degree -1), computed once per price and process and handed to the hook in
    the control's parameters (``SDRE.run_params``): no coefficients are computed in a
    step.  Read-only, so the threads of a batch share it."""
    if c not in _TABLES:
        _TABLES[c] = _table(float(c))
    return _TABLES[c]


@njit(**_JIT)
def lookup(coef, degrees, b, c):
    """``(level, K, row)`` for a spectrum in ``[0, b]``, ``b > 0``: the truncated
    interpolant of degree ``K`` on ``[0, level(b)]`` is row ``row`` of the
    :func:`table` ``(coef, degrees)``, or, if ``row < 0``, not in it: ``K`` is then
    :func:`degree`, a bound of its degree (compute it with :func:`interpolant`; a
    degree beyond ``MAX_DEGREE`` means: take the eigendecomposition)."""
    q, e = _grid(b)
    top = math.ldexp(_QUARTERS[q], e)
    row = 4 * (e - _E_LOW) + q
    if 0 <= row < degrees.shape[0] and degrees[row] >= 0:
        return top, degrees[row], row
    return top, degree(top, c), -1


@njit(**_JIT)
def cheaper_than_eigh(K, n, D):
    """True if Clenshaw's ``K`` products of an ``(n, n)`` matrix with ``D`` vectors cost
    fewer operations than the eigendecomposition (about ``9 n^3``: Householder
    tridiagonalisation with accumulated transformations and implicit QL) and its two
    products with ``D`` vectors."""
    return K <= MAX_DEGREE and 2 * K * D * n * n + K * K <= 9 * n * n * n + 4 * D * n * n


#: the slots of the work array of :func:`apply_scaled` and :func:`apply_row`: ``W``, the
#: result, Clenshaw's ``B_{k+1}``, ``B_{k+2}`` and ``T B_{k+1}``
SLOTS = 5


@njit(**_JIT)
def apply_scaled(T, work, coef, row, K, n, m):
    """``work[1] = p_K(L) work[0]`` for ``work[0]`` (D, n) component-major, by Clenshaw's
    recurrence, given ``T = ((2/b) L - I)^T`` (the transpose: the products below then
    run over contiguous rows) and the coefficients ``coef[row, :K + 1]``: ``B_k = c_k W
    + 2 T B_{k+1} - B_{k+2}``, ``p_K(L) W = c_0 W + T B_1 - B_2``.  ``work`` is
    ``(SLOTS, D, m')``, ``m' >= m >= n``: columns ``n <= a < m`` are zero padding (zero
    rows of ``T`` too), which keeps the compiled loops in whole SIMD blocks and changes
    no bit (every sum runs over ``e < n``).  The slots, not the arrays, swap: no views,
    so no reference counting in the loop."""
    D = work.shape[1]
    p1, p2 = 2, 3   # the slots of B_{k+1} and B_{k+2}
    for c in range(D):
        for a in range(m):
            work[2, c, a] = 0.0
            work[3, c, a] = 0.0
    for k in range(K, 0, -1):
        _matvec(T, work, p1, 4, n, m)
        ck = coef[row, k]
        for c in range(D):   # B_k into the slot of B_{k+2}, then the slots swap
            for a in range(m):
                work[p2, c, a] = ck * work[0, c, a] + 2.0 * work[4, c, a] - work[p2, c, a]
        p1, p2 = p2, p1
    if K == 0:
        for c in range(D):
            for a in range(m):
                work[4, c, a] = 0.0
    else:
        _matvec(T, work, p1, 4, n, m)
    c0 = coef[row, 0]
    for c in range(D):
        for a in range(m):
            work[1, c, a] = c0 * work[0, c, a] + work[4, c, a] - work[p2, c, a]


@njit(**_JIT)
def apply_row(T, work, coef, row, K, a, n, m):
    """``work[1, 0] = p_K(L) e_a``: :func:`apply_scaled` for the one vector ``e_a``, in
    component 0 of the slots 1 to 4 (slot 0 is left alone), the products of
    ``_matvec1`` in the loop body (balls of a few agents: the calls and the unit
    vector's zeros cost as much as the arithmetic).  Away from ``a`` the recurrence is
    ``B_k = 2 T B_{k+1} - B_{k+2}``, at ``a`` it adds ``c_k`` first, as
    :func:`apply_scaled` does."""
    p1, p2 = 2, 3
    for i in range(m):
        work[2, 0, i] = 0.0
        work[3, 0, i] = 0.0
    for k in range(K, 0, -1):
        _matvec1(T, work, p1, n, m)
        at = (coef[row, k] + 2.0 * work[4, 0, a]) - work[p2, 0, a]
        for i in range(m):   # B_k into the slot of B_{k+2}, then the slots swap
            work[p2, 0, i] = 2.0 * work[4, 0, i] - work[p2, 0, i]
        work[p2, 0, a] = at
        p1, p2 = p2, p1
    if K == 0:
        for i in range(m):
            work[4, 0, i] = 0.0
    else:
        _matvec1(T, work, p1, n, m)
    for i in range(m):
        work[1, 0, i] = work[4, 0, i] - work[p2, 0, i]
    work[1, 0, a] = (coef[row, 0] + work[4, 0, a]) - work[p2, 0, a]


@njit(**_JIT)
def _matvec1(Tt, work, src, n, m):
    """``work[4, 0] = T work[src, 0]`` for one vector, as ``_matvec`` with ``D = 1``."""
    for a in range(m):
        work[4, 0, a] = 0.0
    e = 0
    while e + 4 <= n:
        x0, x1 = work[src, 0, e], work[src, 0, e + 1]
        x2, x3 = work[src, 0, e + 2], work[src, 0, e + 3]
        for a in range(m):
            work[4, 0, a] = (work[4, 0, a] + Tt[e, a] * x0 + Tt[e + 1, a] * x1
                             + Tt[e + 2, a] * x2 + Tt[e + 3, a] * x3)
        e += 4
    while e < n:
        x0 = work[src, 0, e]
        for a in range(m):
            work[4, 0, a] += Tt[e, a] * x0
        e += 1


@njit(**_JIT)
def _matvec(Tt, work, src, dst, n, m):
    """``work[dst, c] = T work[src, c]`` from ``Tt = T^T`` (rows ``e < n``, columns ``a <
    m``): for each ``e``, ``out[c] += Tt[e] X[c, e]``.  Every entry is summed over ``e``
    in index order, as a row-by-row dot product would be, but the innermost loop is
    elementwise, so the compiler's SIMD lanes each do the same IEEE operations: the
    same bits at every vector width.  The components go through one pass over each row
    of ``Tt`` (d = 1, 2, 3 written out), and consecutive rows are taken together (four
    for one component, two for more): one load and store of ``out`` per group instead
    of per row, the additions still in the order of ``e`` (left to right), so the same
    bits as one row at a time.  Balls of 10 to 20 agents are too short for the vector
    loop alone (``make bench``: 1.3 to 1.5x)."""
    D = work.shape[1]
    for c in range(D):
        for a in range(m):
            work[dst, c, a] = 0.0
    e = 0
    if D == 1:
        while e + 4 <= n:
            x0, x1 = work[src, 0, e], work[src, 0, e + 1]
            x2, x3 = work[src, 0, e + 2], work[src, 0, e + 3]
            for a in range(m):
                work[dst, 0, a] = (work[dst, 0, a] + Tt[e, a] * x0 + Tt[e + 1, a] * x1
                                   + Tt[e + 2, a] * x2 + Tt[e + 3, a] * x3)
            e += 4
        while e < n:
            x0 = work[src, 0, e]
            for a in range(m):
                work[dst, 0, a] += Tt[e, a] * x0
            e += 1
    elif D == 2:
        while e + 2 <= n:
            x0, x1 = work[src, 0, e], work[src, 0, e + 1]
            y0, y1 = work[src, 1, e], work[src, 1, e + 1]
            for a in range(m):
                t0, t1 = Tt[e, a], Tt[e + 1, a]
                work[dst, 0, a] = work[dst, 0, a] + t0 * x0 + t1 * x1
                work[dst, 1, a] = work[dst, 1, a] + t0 * y0 + t1 * y1
            e += 2
        if e < n:
            x0, y0 = work[src, 0, e], work[src, 1, e]
            for a in range(m):
                t = Tt[e, a]
                work[dst, 0, a] += t * x0
                work[dst, 1, a] += t * y0
    else:
        while e + 2 <= n:
            x0, x1 = work[src, 0, e], work[src, 0, e + 1]
            y0, y1 = work[src, 1, e], work[src, 1, e + 1]
            z0, z1 = work[src, 2, e], work[src, 2, e + 1]
            for a in range(m):
                t0, t1 = Tt[e, a], Tt[e + 1, a]
                work[dst, 0, a] = work[dst, 0, a] + t0 * x0 + t1 * x1
                work[dst, 1, a] = work[dst, 1, a] + t0 * y0 + t1 * y1
                work[dst, 2, a] = work[dst, 2, a] + t0 * z0 + t1 * z1
            e += 2
        if e < n:
            x0, y0, z0 = work[src, 0, e], work[src, 1, e], work[src, 2, e]
            for a in range(m):
                t = Tt[e, a]
                work[dst, 0, a] += t * x0
                work[dst, 1, a] += t * y0
                work[dst, 2, a] += t * z0
