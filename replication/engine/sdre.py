"""State-dependent Riccati feedback (SDRE): the frozen-coefficient LQ optimum of
eq. (cuckersmale), centralised or from the agents in a ball (issue 23, the paper's
concluding remark: "a decentralized control computed via an optimality-based approach").

Derivation (per spatial component; ``a`` the kernel of the run, eq. kernel).
Eq. (cuckersmale) is ``v' = -L(x) v + u`` with the graph Laplacian of the kernel and the
model's 1/N, ``L_ij = -(1/N) a(r_ij)`` (i != j), ``L_ii = (1/N) sum_{j != i} a(r_ij)``:
symmetric, positive semi-definite (eq. maintrick), ``L 1 = 0``.  With
``Pi = I - 1 1^T / N`` the spread is ``V = (1/N) v^T Pi v`` and the running cost of
``optimal.Problem`` is ``V + nu (1/N) sum_i |u_i|^2``, i.e. ``Q = Pi/N``, ``R = (nu/N) I``.
Freezing ``L`` at the current state, the algebraic Riccati equation
``-L P - P L - (N/nu) P^2 + Pi/N = 0`` has the stabilising solution ``P = (nu/N) S``,

    S = sqrt(L^2 + Pi/nu) - L,

since ``(S + L)^2 = L^2 + Pi/nu`` (``L`` and ``Pi`` commute, as ``L 1 = 0``), and the
feedback is ``u = -R^-1 P v = -S v``.  Consequences:

* ``S`` is symmetric with ``S 1 = 0``: ``sum_i u_i = 0``, vbar is conserved
  (Proposition prop:derivative_mean), and ``u_i = sum_j (-S_ij)(v_j - v_i)`` with
  symmetric (not necessarily non-negative) weights;
* by Lemma bigv_growth, ``dV/dt = -(2/N) v^T Pi (L + S) v`` and
  ``L + S = sqrt(L^2 + Pi/nu) >= Pi/sqrt(nu)``, so ``V(t) <= V(s) exp(-2 (t - s)/sqrt(nu))``
  from any state, for any kernel: unconditional consensus;
* delta = 0 (``a = 1``, ``L = Pi``): ``S = (sqrt(1 + 1/nu) - 1) Pi``, total feedback
  eq. (cuckersmale_uniform) at the infinite-horizon LQ gain (``optimal``, nu = 1/4: 1.236);
* agents far apart (``L -> 0``): ``S -> Pi/sqrt(nu)``, total feedback at gain
  ``1/sqrt(nu)``.  ``S`` is not an M-matrix in general, so ``u_i`` is not a convex
  combination of ``v_j - v_i``: the velocity diameter may grow.

Decentralised, ``R`` given: agent i forms the same matrices for its ball
``Lambda_R(i) = {j : r_ij <= R}`` (self included, section 5): the Laplacian of the
kernel restricted to the ball, with the flock's 1/N, and the ball's own projector
``Pi_i = I - 1 1^T / #Lambda_R(i)`` (the local mean of eq. truncated_perturbation),
and applies its own row: ``u_i = -(S_i v_{Lambda_R(i)})_i``.  So ``R`` beyond the
flock's diameter is the centralised control, ``R = 0`` (every agent alone, ``S_i = 0``)
the uncontrolled model, and with ``L = 0`` it is ``Local(R, 1/sqrt(nu), "mean")``
exactly: ``u_i = (1/sqrt(nu)) (vbar_i - v_i)``.  No global guarantee holds: the rows of
different balls do not cancel (vbar moves), and no sign of dV/dt holds in general.
While the whole flock fits in every ball (position diameter ``D_x <= R``) it is the
centralised control, so ``dV/dt <= -2 sqrt(a(D_x)^2 + 1/nu) V`` there: declared as
``Guarantees.decay_within = Within(R, 1/sqrt(nu))``, with the pull ``1/sqrt(nu)``
(``S_ii <= lambda_max(S_i) <= 1/sqrt(nu)`` on any ball), and used by the early label
"Inside every ball" of ``labels.py``.

Numerics.  ``S v = Pi g(L) Pi v`` exactly (``L`` commutes with ``Pi``), with ``g(l) =
sqrt(l^2 + 1/nu) - l``: one matrix function applied to the deviations ``Pi v``.  It is
evaluated without an eigendecomposition (issue 30, ``sdre_chebyshev``): a Chebyshev
interpolant of ``g`` on the Gershgorin enclosure ``[0, 2 max_i L_ii]`` of the spectrum
(or ``[0, max_i (L_ii + a(0)/N)]`` for a positive definite kernel if narrower,
``run_params``),
of the least degree whose truncation error the Bernstein-ellipse bound proves below
``1e-13`` relative, applied by Clenshaw's recurrence (``K`` products with ``L``).
Where every agent of a ball applies its row (centralised) the result is projected
again, so ``S 1 = 0`` holds exactly and ``sum_i u_i`` is round-off; where fewer agents
than spatial components own a ball, only their rows are formed (``r = p(L) e_i``,
then ``u_i = -r^T Pi v``).  The enclosures are rounded up to a grid ``2^(j/4)`` whose
interpolants are tabulated once per price (``sdre_chebyshev.table``, in the control's
parameters), and the balls of one stage share one set of work arrays; agents
whose balls hold the same members are solved once (as ``mpc._decide`` shares its
solves); the result does not depend on the sharing.  Where the degree would make
Clenshaw dearer than an eigendecomposition (weak controls, ``nu`` large against
``1/b^2``; tiny balls) the ball takes ``symeig``'s decomposition instead, with ``g``
computed as ``(1/nu) / (sqrt(l^2 + 1/nu) + l)`` (no cancellation).  Only ``+ - * /``
and ``sqrt`` run: the same bits on every x86-64 CPU and thread count.  Cost: ``K n^2
d`` per distinct ball and stage, ``K`` from 5 to 20 at ``nu = 1/4`` (``make bench``,
section "sdre"); ``gain_matrix`` (LAPACK) is the tests' oracle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numba import njit

from . import params as _params, validate as _validate
from .controls import Control, Guarantees, Within
from . import sdre_chebyshev as _cheb
from .symeig import eigh_rows

_JIT = dict(cache=True)


@njit(**_JIT)
def _balls(x, R2):
    """The balls as bit sets, ``mask[i, j >> 6]`` holding bit ``j & 63`` iff ``r_ij^2 <=
    R2``, and the representative ``rep[i]``: the first agent whose ball holds the same
    members (equal words).  ``r_ij^2`` is summed over the components in index order,
    as ``rk4_steps.squared_distance`` sums it (so ``r_ji^2 = r_ij^2`` bit for bit), but
    for all ``j > i`` at once (a vector loop)."""
    D, N = x.shape
    words = (N + 63) >> 6
    mask = np.zeros((N, words), np.uint64)
    r2 = np.empty(N)
    one = np.uint64(1)
    for i in range(N):
        bit_i = one << np.uint64(i & 63)
        mask[i, i >> 6] |= bit_i
        for j in range(i + 1, N):
            r2[j] = 0.0
        for k in range(D):
            xi = x[k, i]
            for j in range(i + 1, N):
                d = x[k, j] - xi
                r2[j] += d * d
        for j in range(i + 1, N):   # without branches: near or far is a coin toss
            near = np.uint64(r2[j] <= R2)
            mask[i, j >> 6] |= near << np.uint64(j & 63)
            mask[j, i >> 6] |= near * bit_i
    rep = np.arange(N)
    for i in range(N):
        for j in range(i):
            if rep[j] != j:
                continue
            same = True
            for w in range(words):
                if mask[i, w] != mask[j, w]:
                    same = False
                    break
            if same:
                rep[i] = j
                break
    return mask, rep


def ball_sizes(x, R):
    """The member counts of the distinct balls of radius ``R`` of positions ``x`` (N, d),
    in the order of their first agents (``make bench``'s note)."""
    mask, rep = _balls(np.ascontiguousarray(np.asarray(x, float).T), float(R) ** 2)
    bits = np.unpackbits(mask[rep == np.arange(len(rep))].view(np.uint8), axis=1)
    return bits.sum(axis=1)


@njit(**_JIT)
def _padded(n):
    """``n`` rounded up to a multiple of 8: the row length a ball's loops run over.  They
    then run in whole SIMD blocks, without the scalar remainder that made a ball of 13
    cost more than one of 16 (``make bench``)."""
    return (n + 7) & -8


@njit(**_JIT)
def _ball_feedback(v, A, members, owners, n, inv_n, inv_nu, psd, coef, degrees, acc,
                   M, diag, selfs, work):
    """Add ``u = -S v`` of the ball ``members[:n]`` to ``acc`` for the agents
    ``members[a]`` with ``owners[a]``: ``y = g(L) Pi v`` by Chebyshev interpolation
    (``sdre_chebyshev``), or by the eigendecomposition where that costs fewer
    operations (weak controls, tiny balls).  ``psd``: the kernel is positive definite
    (the narrower enclosure); ``(coef, degrees)``: the price's coefficient table
    (``sdre_chebyshev.table``).  The work arrays are the hook call's, sized for the
    whole flock and indexed, not sliced (a view per ball cost as much as its
    arithmetic): ``M`` (N, m) the ball's matrix, ``work`` the slots of
    ``sdre_chebyshev.apply_scaled`` (``W`` in slot 0, ``y`` in slot 1).  Rows are
    padded with zeros to ``m = _padded(n)``; the zeros stay zeros through every
    product, and every sum runs over the ``n`` members alone, so the padding changes
    no bit."""
    D = v.shape[0]
    m = _padded(n)
    # the ball's kernel values / N (symmetric, so M[a, e] = M[e, a]), the self terms set
    # aside and zeroed, and the diagonal of L, each row sum over a in index order as a
    # loop would give (adding the zeroed self term: s + 0 = s for s >= 0), but vectorised
    # over e, while row a is in cache
    for a in range(n):
        ra = members[a]
        for e in range(n):
            M[a, e] = A[ra, members[e]] * inv_n
        for e in range(n, m):
            M[a, e] = 0.0
        selfs[a] = M[a, a]
        M[a, a] = 0.0
        for e in range(n):
            diag[e] = (diag[e] if a else 0.0) + M[a, e]
    top = full = 0.0
    for e in range(n):
        top = max(top, diag[e])
        full = max(full, diag[e] + selfs[e])
    for c in range(D):
        mean = 0.0
        for a in range(n):
            mean += v[c, members[a]]
        mean /= n
        for a in range(n):
            work[0, c, a] = v[c, members[a]] - mean
        for a in range(n, m):
            work[0, c, a] = 0.0
    if top == 0.0:   # L = 0 (every kernel value below the smallest normal): g(L) = g(0) I
        for c in range(D):
            for a in range(n):
                work[1, c, a] = _cheb.g_of(0.0, inv_nu) * work[0, c, a]
    else:
        bound = min(full, 2.0 * top) if psd else 2.0 * top
        b, K, row = _cheb.lookup(coef, degrees, _cheb.widened(bound), inv_nu)
        if _cheb.cheaper_than_eigh(K, n, D):
            if row < 0:   # a level outside the table: computed
                K, q = _cheb.interpolant(b, inv_nu)
                coef = q.reshape((1, K + 1))
                row = 0
            # M becomes (2/b) L - I in place (symmetric): L_ae = -A_ae / N off the diagonal
            scale = 2.0 / b
            for a in range(n):
                for e in range(n):
                    M[a, e] = scale * -M[a, e]
                M[a, a] = scale * diag[a] - 1.0
            owned = 0
            for a in range(n):
                owned += owners[a]
            if owned < D:   # one row of p(L) per owner: D times fewer products
                _owner_rows(M, work, coef, row, K, owners, members, n, m, acc)
                return
            _cheb.apply_scaled(M, work, coef, row, K, n, m)
        else:
            L = np.empty((n, n))
            for a in range(n):
                for e in range(n):
                    L[a, e] = -M[a, e]
                L[a, a] = diag[a]
            _eigh_apply(L, work, inv_nu, n)
    for c in range(D):
        ybar = 0.0
        for a in range(n):
            ybar += work[1, c, a]
        ybar /= n
        for a in range(n):
            if owners[a]:
                acc[c, members[a]] -= work[1, c, a] - ybar


@njit(**_JIT)
def _owner_rows(Tt, work, coef, row, K, owners, members, n, m, acc):
    """``u_a = -(p_K(L) W)_a`` for the owners ``a`` alone, each as ``r^T W`` with ``r =
    p_K(L) e_a`` (``L`` symmetric): one vector through Clenshaw's recurrence instead
    of ``D``.  The ball's mean of ``y`` is not subtracted: ``1^T p_K(L) W = p_K(0)
    1^T W = 0`` (``L 1 = 0``, ``W`` has mean 0), so it is round-off, and only the
    centralised control (every agent an owner) relies on the exact projection."""
    D = work.shape[1]
    for a in range(n):
        if not owners[a]:
            continue
        _cheb.apply_row(Tt, work, coef, row, K, a, n, m)
        for c in range(D):
            s = 0.0
            for k in range(n):
                s += work[1, 0, k] * work[0, c, k]
            acc[c, members[a]] -= s


@njit(**_JIT)
def _eigh_apply(L, work, inv_nu, n):
    """``work[1, :, :n] = g(L) work[0, :, :n]`` through ``L = Z^T diag(lam) Z``
    (``symeig``)."""
    D = work.shape[1]
    lam, Z = eigh_rows(L)
    for c in range(D):
        for a in range(n):
            work[1, c, a] = 0.0
        for k in range(n):
            s = 0.0
            for a in range(n):
                s += Z[k, a] * work[0, c, a]
            s *= _cheb.g_of(lam[k], inv_nu)
            for a in range(n):
                work[1, c, a] += s * Z[k, a]


@njit(**_JIT)
def _sdre_apply(x, v, A, rows, acc, p):
    """``u_i = -(S_i v)_i`` of every agent (module docstring); ``A`` the kernel matrix.
    The work arrays of every ball, sized for the flock, are allocated once per call."""
    D, N = v.shape
    mp = _padded(N)
    M, diag, selfs = np.empty((N, mp)), np.empty(N), np.empty(N)
    work = np.empty((_cheb.SLOTS, D, mp))
    # the table is shared by the batch's threads: read from p once, not per ball (each
    # read counts a reference, an atomic add on a cache line the threads then contend for)
    coef, degrees, psd, inv_n, inv_nu = p.coef, p.degrees, p.psd, 1.0 / N, 1.0 / p.nu
    if p.R2 == math.inf:   # one ball of everyone: no distances needed
        _ball_feedback(v, A, np.arange(N), np.ones(N, np.bool_), N, inv_n, inv_nu, psd,
                       coef, degrees, acc, M, diag, selfs, work)
        return
    mask, rep = _balls(x, p.R2)
    owners, ball = np.empty(N, np.bool_), np.empty(N, np.int64)
    for i in range(N):
        if rep[i] != i:
            continue
        n = 0
        for j in range(N):   # the members in index order, into one buffer (no branch)
            ball[n] = j
            n += np.int64((mask[i, j >> 6] >> np.uint64(j & 63)) & np.uint64(1))
        if n < 2:
            continue  # alone: S_i = 0
        for a in range(n):
            owners[a] = rep[ball[a]] == i
        _ball_feedback(v, A, ball, owners, n, inv_n, inv_nu, psd, coef, degrees, acc, M,
                       diag, selfs, work)


def gain_matrix(L: np.ndarray, nu: float) -> np.ndarray:
    """``S = sqrt(L^2 + Pi/nu) - L`` of a symmetric Laplacian ``L`` (n, n), in numpy: the
    specification of the compiled hooks, ``Pi (V diag(g) V^T) Pi`` with ``L = V diag(l) V^T``
    and ``g(l) = sqrt(l^2 + 1/nu) - l`` (module docstring)."""
    lam, Q = np.linalg.eigh(L)
    g = (1.0 / nu) / (np.sqrt(lam * lam + 1.0 / nu) + lam)
    Pi = np.eye(len(L)) - 1.0 / len(L)
    return Pi @ (Q * g) @ Q.T @ Pi


def laplacian(a: np.ndarray, N: int) -> np.ndarray:
    """The graph Laplacian of the kernel values ``a`` (n, n) with the flock's 1/N."""
    off = a / N
    np.fill_diagonal(off, 0.0)
    return np.diag(off.sum(axis=1)) - off


@dataclass(frozen=True)
class SDRE(Control):
    """State-dependent Riccati feedback ``u = -S(x) v``, ``S = sqrt(L^2 + Pi/nu) - L``, the
    frozen-coefficient LQ optimum for the running cost ``V + nu (1/N) sum_i |u_i|^2``
    (derivation and numerics: module docstring).

    ``nu`` in [1e-12, 1e12]: the control's price (time^2: the gain far
    apart is ``1/sqrt(nu)``), bounded where float64 computes the gain.
    ``R``: ``None`` (or ``inf``) for the centralised control; a sensing radius ``>= 0``
    (length) for the decentralised one, each agent solving on its ball
    ``Lambda_R(i)``.  ``L`` is built from the kernel of the run (``reads_kernel``).

    Guarantees: centralised, V decays at least like ``exp(-2 t/sqrt(nu))`` (so V is
    non-increasing), vbar conserved, symmetric pair weights; both, the pull
    ``1/sqrt(nu)`` (so RK4's step limit is checked, ``stability.py``); decentralised,
    also the centralised rate while the flock fits in every ball (``decay_within``).
    """

    nu: float = 0.25
    R: Optional[float] = None
    apply = _sdre_apply
    reads_kernel = True

    def __post_init__(self):
        # g(l) = (1/nu) / (sqrt(l^2 + 1/nu) + l) holds in float64 for these nu: 1/nu is
        # normal, and sqrt(1/nu) >= 1e-6 dwarfs the round-off of a zero eigenvalue of L
        # (about 1e-16 a(0), of either sign); beyond, the sum cancels to 0 and u is inf
        object.__setattr__(self, "nu", _validate.number("nu", self.nu, low=1e-12,
                                                         high=1e12))
        if self.R is not None:
            R = _validate.number("R", self.R, low=0.0, allow_inf=True)
            object.__setattr__(self, "R", R if math.isfinite(R) else None)

    @property
    def guarantees(self):
        # pull: S_ii <= lambda_max(S) = max_l sqrt(l^2 + 1/nu) - l <= 1/sqrt(nu), for the
        # flock's S and for every ball's S_i alike (each is Pi g(L) Pi with L >= 0)
        pull = 1.0 / math.sqrt(self.nu)
        if self.R is not None:
            # while D_x <= R every ball holds the whole flock: every agent solves the
            # centralised problem and the control is centralised SDRE (below), rate
            # sqrt(a(D_x)^2 + 1/nu) >= 1/sqrt(nu) (labels.py, "Inside every ball")
            return Guarantees(decay_within=Within(self.R, pull), pull=pull)
        # with dt (pull + a(0)) <= 1 the spectrum of dt (L + S) lies in [dt/sqrt(nu), 2],
        # where RK4's factor R(-z) is at most R(-dt/sqrt(nu)) (labels.py, "Discrete time")
        return Guarantees(v_nonincreasing=True, mean_conserved=True, decay_rate=pull,
                          symmetric_pairs=True, pull=pull)

    def params(self):
        return self.run_params(None)

    def run_params(self, kernel):
        # psd: the kernel's matrices are positive semi-definite (Kernel.positive_definite),
        # so the spectrum enclosure of sdre_chebyshev may be halved; unknown (None): not.
        # coef, degrees: the interpolants of every enclosure level, once per price
        coef, degrees = _cheb.table(1.0 / self.nu)
        return _params.named(nu=self.nu, R2=math.inf if self.R is None else self.R * self.R,
                             psd=bool(getattr(kernel, "positive_definite", False)),
                             coef=coef, degrees=degrees)

    def u(self, x, v, r, a=None):
        if a is None:
            raise ValueError("SDRE reads the kernel of the run: call "
                             "model.control_term(kernel, control, x, v, r)")
        B, N, _ = v.shape
        out = np.zeros_like(v)
        for b in range(B):
            for i in range(N):
                ball = np.flatnonzero(r[b, i] <= (np.inf if self.R is None else self.R))
                S = gain_matrix(laplacian(a[b][np.ix_(ball, ball)], N), self.nu)
                out[b, i] = -S[int(np.searchsorted(ball, i))] @ v[b, ball]
        return out
