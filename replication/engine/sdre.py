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
exactly: ``u_i = (1/sqrt(nu)) (vbar_i - v_i)``.  Nothing is declared for it: the rows of
different balls do not cancel (vbar moves), and no sign of dV/dt holds in general.
(While the whole flock fits in every ball it is the centralised control, so
``dV/dt <= -2 sqrt(a(D_x)^2 + 1/nu) V`` there; the guarantees have no field for a rate
that holds only inside the ball.)

Numerics.  ``S v = Pi (sqrt(L^2 + I/nu) - L) Pi v`` exactly (``L`` commutes with ``Pi``):
one symmetric eigendecomposition of ``L`` (``symeig``), ``g(l) = sqrt(l^2 + 1/nu) - l``
computed as ``(1/nu) / (sqrt(l^2 + 1/nu) + l)`` (no cancellation), between two
subtractions of a mean.  The zero mode is removed by the projections, not by an
eigenvalue threshold: ``S 1`` is exactly 0 and ``sum_i u_i`` is round-off, with no
``sqrtm`` noise.  Agents whose balls hold the same members share one decomposition
(as ``mpc._decide`` shares its solves); the result does not depend on the sharing.
Only ``+ - * /`` and ``sqrt`` run (``symeig`` is not LAPACK): the same bits on every
x86-64 CPU and thread count.  Cost: one O(n^3) decomposition per distinct ball and
stage (``make bench``, section "sdre").
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numba import njit

from . import params as _params, validate as _validate
from .rk4_steps import squared_distance
from .controls import Control, Guarantees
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
def _ball_feedback(v, A, members, owners, inv_n, inv_nu, acc):
    """Add ``u = -S v`` of the ball ``members`` to ``acc`` for the agents ``owners[a]``."""
    D = v.shape[0]
    n = members.shape[0]
    L = np.empty((n, n))
    for a in range(n):
        diag = 0.0
        for b in range(n):
            if b != a:
                w = A[members[a], members[b]] * inv_n
                L[a, b] = -w
                diag += w
        L[a, a] = diag
    lam, Z = eigh_rows(L)   # L = Z^T diag(lam) Z
    w, y = np.empty(n), np.empty(n)
    for c in range(D):
        mean = 0.0
        for a in range(n):
            mean += v[c, members[a]]
        mean /= n
        for a in range(n):
            w[a] = v[c, members[a]] - mean
            y[a] = 0.0
        for k in range(n):
            s = 0.0
            for a in range(n):
                s += Z[k, a] * w[a]
            s *= inv_nu / (math.sqrt(lam[k] * lam[k] + inv_nu) + lam[k])
            for a in range(n):
                y[a] += s * Z[k, a]
        ybar = 0.0
        for a in range(n):
            ybar += y[a]
        ybar /= n
        for a in range(n):
            if owners[a]:
                acc[c, members[a]] -= y[a] - ybar


@njit(**_JIT)
def _sdre_apply(x, v, A, rows, acc, p):
    """``u_i = -(S_i v)_i`` of every agent (module docstring); ``A`` the kernel matrix."""
    N = v.shape[1]
    near, rep = _balls(x, p.R2)
    for i in range(N):
        if rep[i] != i:
            continue
        members = np.flatnonzero(near[i])
        if members.shape[0] < 2:
            continue  # alone: S_i = 0
        owners = np.empty(members.shape[0], np.bool_)
        for a in range(members.shape[0]):
            owners[a] = rep[members[a]] == i
        _ball_feedback(v, A, members, owners, 1.0 / N, 1.0 / p.nu, acc)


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
    nothing else (no early label).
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
            # only the step bound: the rows of different balls do not cancel, and no sign
            # of dV/dt holds, so nothing an early label reads is declared
            return Guarantees(pull=pull)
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
