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
interpolant of ``g`` on the Gershgorin enclosure ``[0, 2 max_i L_ii]`` of the spectrum,
of the least degree whose truncation error the Bernstein-ellipse bound proves below
``1e-13`` relative, applied by Clenshaw's recurrence (``K`` products with ``L``).
Where every agent of a ball applies its row (centralised) the result is projected
again, so ``S 1 = 0`` holds exactly and ``sum_i u_i`` is round-off; where fewer agents
than spatial components own a ball, only their rows are formed (``r = p(L) e_i``,
then ``u_i = -r^T Pi v``).  The balls of one stage share their interpolants (the
enclosures are rounded up to a grid ``2^(j/4)``) and one set of work arrays; agents
whose balls hold the same members are solved once (as ``mpc._decide`` shares its
solves); the result does not depend on the sharing.  Where the degree would make
Clenshaw dearer than an eigendecomposition (weak controls, ``nu`` large against
``1/b^2``; tiny balls) the ball takes ``symeig``'s decomposition instead, with ``g``
computed as ``(1/nu) / (sqrt(l^2 + 1/nu) + l)`` (no cancellation).  Only ``+ - * /``
and ``sqrt`` run: the same bits on every x86-64 CPU and thread count.  Cost: ``K n^2
d`` per distinct ball and stage, ``K`` from 5 to 25 at ``nu = 1/4`` (``make bench``,
section "sdre"); ``gain_matrix`` (LAPACK) is the tests' oracle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numba import njit

from . import params as _params, validate as _validate
from .rk4_steps import squared_distance
from .controls import Control, Guarantees, Within
from . import sdre_chebyshev as _cheb
from .symeig import eigh_rows

_JIT = dict(cache=True)


@njit(**_JIT)
def _balls(x, R2):
    """``near[i, j] = r_ij^2 <= R2`` (``r_ij^2`` summed in the pair loops' order) and the
    representative ``rep[i]``: the first agent whose ball holds the same members."""
    N = x.shape[1]
    near = np.empty((N, N), np.bool_)
    size, s1, s2 = np.zeros(N, np.int64), np.zeros(N, np.int64), np.zeros(N, np.int64)
    for i in range(N):
        for j in range(N):
            near[i, j] = squared_distance(x, i, j) <= R2
            if near[i, j]:
                size[i] += 1
                s1[i] += j
                s2[i] += j * j
    rep = np.arange(N)
    for i in range(N):
        for j in range(i):
            if rep[j] != j or size[j] != size[i] or s1[j] != s1[i] or s2[j] != s2[i]:
                continue
            same = True
            for k in range(N):
                if near[i, k] != near[j, k]:
                    same = False
                    break
            if same:
                rep[i] = j
                break
    return near, rep


@njit(**_JIT)
def _workspace(N, D):
    """The arrays of one hook call, sized for the largest ball: the coefficient cache,
    a flat ``N^2`` buffer (the scaled matrix of a ball), the diagonal, and six flat
    ``D N`` buffers (``W``, ``y``, Clenshaw's three, and one more for ``_owner_rows``).  Flat, so that a ball's arrays
    are contiguous reshaped prefixes (the compiled loops then vectorise)."""
    return _cheb.new_cache(), np.empty(N * N), np.empty(N), np.empty((6, D * N))


@njit(**_JIT)
def _ball_feedback(v, A, members, owners, inv_n, inv_nu, acc, work):
    """Add ``u = -S v`` of the ball ``members`` to ``acc`` for the agents ``owners[a]``:
    ``y = g(L) Pi v`` by Chebyshev interpolation (``sdre_chebyshev``), or by the
    eigendecomposition where that costs fewer operations (weak controls, tiny balls)."""
    cache, flat, diag_all, vectors = work
    D = v.shape[0]
    n = members.shape[0]
    diag = diag_all[:n]
    W, y = vectors[0, :D * n].reshape((D, n)), vectors[1, :D * n].reshape((D, n))
    # the off-diagonal of -L (kernel values / N, L symmetric: stored as rows of L^T)
    # and its row sums, the diagonal of L, in one pass over the ball's kernel values
    M = flat[:n * n].reshape((n, n))
    top = 0.0
    for e in range(n):
        s = 0.0
        row = members[e]
        for a in range(n):
            w = A[members[a], row] * inv_n
            M[e, a] = w
            if a != e:
                s += w
        diag[e] = s
        top = max(top, s)
    for c in range(D):
        mean = 0.0
        for a in range(n):
            mean += v[c, members[a]]
        mean /= n
        for a in range(n):
            W[c, a] = v[c, members[a]] - mean
    if top == 0.0:   # L = 0 (every kernel value below the smallest normal): g(L) = g(0) I
        for c in range(D):
            for a in range(n):
                y[c, a] = _cheb.g_of(0.0, inv_nu) * W[c, a]
    else:
        b, K, coef = _cheb.lookup(cache, _cheb.widened(top), inv_nu)
        if _cheb.cheaper_than_eigh(K, n, D):
            # M becomes ((2/b) L - I)^T in place: L_ae = -A_ae / N off the diagonal
            scale = 2.0 / b
            for e in range(n):
                for a in range(n):
                    M[e, a] = scale * -M[e, a]
                M[e, e] = scale * diag[e] - 1.0
            owned = 0
            for a in range(n):
                owned += owners[a]
            if owned < D:   # one row of p(L) per owner: D times fewer products
                _owner_rows(M, W, coef, owners, members, acc, vectors)
                return
            _cheb.apply_scaled(M, W, coef, y, vectors[2, :D * n].reshape((D, n)),
                               vectors[3, :D * n].reshape((D, n)),
                               vectors[4, :D * n].reshape((D, n)))
        else:
            for a in range(n):   # M becomes L (symmetric)
                for e in range(n):
                    M[a, e] = -M[a, e]
                M[a, a] = diag[a]
            _eigh_apply(M, W, inv_nu, y)
    for c in range(D):
        ybar = 0.0
        for a in range(n):
            ybar += y[c, a]
        ybar /= n
        for a in range(n):
            if owners[a]:
                acc[c, members[a]] -= y[c, a] - ybar


@njit(**_JIT)
def _owner_rows(Tt, W, coef, owners, members, acc, vectors):
    """``u_a = -(p_K(L) W)_a`` for the owners ``a`` alone, each as ``r^T W`` with ``r =
    p_K(L) e_a`` (``L`` symmetric): one vector through Clenshaw's recurrence instead
    of ``D``.  The ball's mean of ``y`` is not subtracted: ``1^T p_K(L) W = p_K(0)
    1^T W = 0`` (``L 1 = 0``, ``W`` has mean 0), so it is round-off, and only the
    centralised control (every agent an owner) relies on the exact projection."""
    D, n = W.shape
    e, r = vectors[1, :n].reshape((1, n)), vectors[2, :n].reshape((1, n))
    b1, b2, tb = (vectors[3, :n].reshape((1, n)), vectors[4, :n].reshape((1, n)),
                  vectors[5, :n].reshape((1, n)))
    for a in range(n):
        if not owners[a]:
            continue
        e[:] = 0.0
        e[0, a] = 1.0
        _cheb.apply_scaled(Tt, e, coef, r, b1, b2, tb)
        for c in range(D):
            s = 0.0
            for k in range(n):
                s += r[0, k] * W[c, k]
            acc[c, members[a]] -= s


@njit(**_JIT)
def _eigh_apply(L, W, inv_nu, out):
    """``out = g(L) W`` through ``L = Z^T diag(lam) Z`` (``symeig``)."""
    D, n = W.shape
    lam, Z = eigh_rows(L)
    for c in range(D):
        for a in range(n):
            out[c, a] = 0.0
        for k in range(n):
            s = 0.0
            for a in range(n):
                s += Z[k, a] * W[c, a]
            s *= _cheb.g_of(lam[k], inv_nu)
            for a in range(n):
                out[c, a] += s * Z[k, a]


@njit(**_JIT)
def _sdre_apply(x, v, A, rows, acc, p):
    """``u_i = -(S_i v)_i`` of every agent (module docstring); ``A`` the kernel matrix."""
    D, N = v.shape
    work = _workspace(N, D)
    if p.R2 == math.inf:   # one ball of everyone: no distances needed
        _ball_feedback(v, A, np.arange(N), np.ones(N, np.bool_), 1.0 / N, 1.0 / p.nu, acc,
                       work)
        return
    near, rep = _balls(x, p.R2)
    owners = np.empty(N, np.bool_)
    for i in range(N):
        if rep[i] != i:
            continue
        members = np.flatnonzero(near[i])
        n = members.shape[0]
        if n < 2:
            continue  # alone: S_i = 0
        for a in range(n):
            owners[a] = rep[members[a]] == i
        _ball_feedback(v, A, members, owners[:n], 1.0 / N, 1.0 / p.nu, acc, work)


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
        return _params.named(nu=self.nu, R2=math.inf if self.R is None else self.R * self.R)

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
