"""Two rigid clusters: an exact reduction to two agents and the worst-case bound it gives.

Engine layer (knows the model, not the paper's figures).  Conventions as in
``theory.py``: ``X0``, ``V0`` are the spreads of section 2 (length^2,
velocity^2), the kernel is ``a(u) = (1 + u^2)^-delta`` (eq. kernel, a rate) and
the local feedback has radius ``R`` (length) and gain ``gamma`` (1/time).

Reduction (derivation)
----------------------
Take ``N`` agents in two groups, ``A`` (``k`` agents, all at ``y_A`` with
velocity ``w_A``) and ``B`` (``N - k`` agents at ``y_B`` with ``w_B``), and write
``r = y_A - y_B``, ``w = w_A - w_B``.  If every agent of a group obeys the same
ODE the groups stay rigid (uniqueness of solutions), so it is enough to compute
``dw_A/dt`` and ``dw_B/dt`` on such a state.  Pairs inside a group have equal
velocities and contribute nothing; every cross pair is at distance ``|r|``.

* Uncontrolled, eq. (cuckersmale) with ``u = 0``: for ``i`` in A,
  ``dv_i/dt = (1/N) sum_{j in B} a(|r|)(w_B - w_A) = -((N-k)/N) a(|r|) w``, and in B
  ``+ (k/N) a(|r|) w``.  Hence ``dw/dt = -((N-k)/N + k/N) a(|r|) w = -a(|r|) w``: the
  ``1/N`` normalisation and the group sizes cancel exactly.
* Total feedback ``u_i = gamma (vbar - v_i)``, eq. (cuckersmale_uniform):
  ``vbar - w_A = -((N-k)/N) w``, ``vbar - w_B = (k/N) w``, so the control adds
  ``-gamma w``.
* True local mean over ``Lambda_R(i) = {j : |x_i - x_j| <= R}``, eq.
  (truncated_perturbation): if ``|r| <= R`` every ball holds everyone, the local mean
  is ``vbar`` and the control is total feedback (``-gamma w``); if ``|r| > R`` the ball
  of an agent is its own group, whose mean is its own velocity: ``u = 0``.
* Symmetrised ``u_i = (gamma/eta_R) sum_j chi_[0,R](r_ij)(v_j - v_i)``, eq.
  (cuckersmale_R) with eta_R = max_i #Lambda_R(i), eq. (normalizingR): if
  ``|r| <= R`` then ``#Lambda_R(i) = N`` for all i, ``eta_R = N`` and
  ``u_i = gamma ((N-k)/N)(w_B - w_A)`` in A, ``gamma (k/N)(w_A - w_B)`` in B: again
  ``-gamma w``.  If ``|r| > R``, ``eta_R = max(k, N - k)`` but every neighbour has the
  agent's own velocity, so ``u = 0``.  ``eta_R`` only matters when it multiplies a
  non-zero sum, and there it equals ``N``.

So for every form the relative motion is ``r' = w``, ``w' = -k(|r|) w`` with
``k(u) = a(u) + gamma chi_[0,R](u)``: exactly the two-agent system (NOTES.md,
"Closed forms"; ``theory.two_agent_line_integral``) with **the same gain gamma**,
for every ``N`` and ``k`` (``R = 0`` is uncontrolled, ``R = inf`` total feedback).
The direction of ``w`` never changes, so consensus holds iff
``|w0| <= int_0^inf k(|r0 + s w0/|w0||) ds`` (``theory.two_agent_consensus``).

Spreads: ``X = (1/N) sum_i |x_i - xbar|^2 = (k (N-k)/N^2) |r|^2`` and likewise
``V = (k (N-k)/N^2) |w|^2``.  With ``p = k (N - k)/N^2`` and the separating
(worst) direction, ``|r0| = sqrt(X0/p)``, consensus fails iff
``V0 > p Phi(sqrt(X0/p))^2`` where
``Phi(L) = int_L^inf (a(u) + gamma chi_[0,R](u)) du = tail(L) + gamma max(0, R - L)``
(velocity units; ``tail`` the closed form of ``theory.hhk_integral``).  That is
:func:`cluster_v0_max`.

Envelope over k.  ``Phi`` is non-increasing, so ``p -> p Phi(sqrt(X0/p))^2`` is
increasing in ``p``; ``p`` is smallest for ``k = 1`` (or ``N - 1``):
``p = (N-1)/N^2``.  The one-outlier family is the worst two-cluster family and
:func:`cluster_bound` is its boundary: above it some configuration with the
given ``(X0, V0)`` fails, so it is an upper bound on the unconditional region.

Comparison with Theorem th:HaHaKimExtended (chi family, ``||eta_R|| <= N``): its
largest certified ``V0`` is ``Phi(sqrt(2N X0))^2/(2N)`` (``theory.local_v0_max``).
Since ``(N-1)/N^2 >= 1/(2N)`` for ``N >= 2`` and ``Phi`` is non-increasing, the
cluster bound is never below it (equal for ``N = 2``: the theorem is sharp for two
agents).  Their ratio is :func:`sharpness_factor` (``-> 2 (N-1)/N`` as ``X0 -> 0``).
"""
from __future__ import annotations

import math

import numpy as np

from ..engine import validate
from ..engine.kernels import cs_tail
from .theory import local_v0_max
from .theory.arguments import array, gain_times, scalar_or_array

__all__ = ["cluster_state", "cluster_spreads", "cluster_distance", "cluster_v0_max",
           "cluster_bound", "sharpness_factor"]


def _k(k, N):
    try:
        arr = np.asarray(k)
        ok = arr.dtype.kind in "iu" or (arr.dtype.kind == "f" and np.all(arr == np.round(arr)))
    except (TypeError, ValueError):
        ok = False
    if not ok or np.any(arr < 1) or np.any(arr > N - 1):
        raise ValueError(f"k must be an integer (or integer array) in [1, N-1] = [1, {N - 1}], "
                         f"got {k!r}")
    return arr.astype(float)


def _phi(L, R, gamma, delta):
    """``int_L^inf (a(u) + gamma chi_[0,R](u)) du`` (velocity), ``L >= 0`` array."""
    chi = np.full(L.shape, np.inf) if math.isinf(R) else np.maximum(0.0, R - L)
    return cs_tail(L, delta) + gain_times(gamma, chi)


def cluster_state(N, k, r, w):
    """Positions and velocities ``(x, v)`` of shape ``(..., N, d)`` of two rigid clusters.

    Agents ``0 .. k-1`` (group A) sit at ``((N-k)/N) r`` with velocity ``((N-k)/N) w``,
    the others at ``-(k/N) r`` with ``-(k/N) w``: the centre of mass and the mean
    velocity are zero and ``x_A - x_B = r``, ``v_A - v_B = w``.  ``r``, ``w`` of shape
    ``(..., d)`` (length, velocity), broadcast together.
    """
    N = validate.integer("N", N, low=2)
    k = validate.integer("k", k, low=1)
    if k > N - 1:
        raise ValueError(f"k must be in [1, N-1] = [1, {N - 1}], got {k}")
    r, w = np.broadcast_arrays(np.asarray(r, float), np.asarray(w, float))
    if r.ndim == 0 or not (np.all(np.isfinite(r)) and np.all(np.isfinite(w))):
        raise ValueError("r and w must be finite arrays of shape (..., d)")
    weight = np.where(np.arange(N) < k, (N - k) / N, -k / N)[:, None]
    return weight * r[..., None, :], weight * w[..., None, :]


def cluster_spreads(N, k, r, w):
    """``(X0, V0) = (k (N-k)/N^2) (|r|^2, |w|^2)`` of :func:`cluster_state` (last axis = space)."""
    N = validate.integer("N", N, low=2)
    p = _k(k, N) * (N - _k(k, N)) / N**2
    r, w = np.asarray(r, float), np.asarray(w, float)
    return scalar_or_array(p * np.sum(r * r, axis=-1)), scalar_or_array(p * np.sum(w * w, axis=-1))


def cluster_distance(X0, N, k):
    """``|r| = N sqrt(X0 / (k (N-k)))``: cluster separation (length) with spread ``X0``."""
    X0 = array("X0", X0)
    N = validate.integer("N", N, low=2)
    kk = _k(k, N)
    return scalar_or_array(N * np.sqrt(X0 / (kk * (N - kk))))


def cluster_v0_max(X0, N, k, R=0.0, gamma=1.0, delta=1.0):
    """k-cluster boundary: ``p Phi(sqrt(X0/p))^2``, ``p = k(N-k)/N^2`` (velocity^2).

    Two rigid clusters of ``k`` and ``N - k`` agents, separating along their axis
    (the worst direction), with spreads ``(X0, V0)``: consensus iff ``V0`` is at most
    this value, for the uncontrolled model (``R = 0``), both local feedback forms of
    radius ``R`` and total feedback (``R = inf``), gain ``gamma``, kernel
    ``(1+u^2)^-delta`` (derivation in the module docstring; two-agent criterion of
    NOTES.md).  ``inf`` when ``R = inf`` and ``gamma > 0``, or ``delta <= 1/2``.
    ``X0`` and ``k`` broadcast.
    """
    X0 = array("X0", X0)
    N = validate.integer("N", N, low=2)
    kk = _k(k, N)
    R = validate.number("R", R, low=0.0, allow_inf=True)
    gamma = validate.number("gamma", gamma, low=0.0)
    delta = validate.number("delta", delta, low=0.0)
    p = kk * (N - kk) / N**2
    return scalar_or_array(p * np.square(_phi(np.sqrt(X0 / p), R, gamma, delta)))


def cluster_bound(X0, N, R=0.0, gamma=1.0, delta=1.0):
    """Envelope over ``k`` of :func:`cluster_v0_max`, attained at ``k = 1`` (velocity^2).

    ``(N-1)/N^2 Phi(N sqrt(X0/(N-1)))^2``: above it the one-outlier configuration
    (one agent leaving ``N - 1`` co-located ones) fails to reach consensus, so the
    unconditional consensus region at ``X0`` lies below it.  Never below the
    certified ``theory.local_v0_max(X0, N, R, gamma, delta)`` (module docstring).
    """
    return cluster_v0_max(X0, N, 1, R, gamma, delta)


def sharpness_factor(X0, N, R=0.0, gamma=1.0, delta=1.0):
    """``cluster_bound / theory.local_v0_max`` (dimensionless, >= 1).

    How much larger the worst-case-tested region is than the certified one of
    Theorem th:HaHaKimExtended (eq. HaHaKimLarge): the true unconditional
    boundary lies between them, so the theorem is sharp up to at most this factor.

    Uncontrolled, ``delta = 1`` (``R = 0`` or ``gamma = 0``): with
    ``c^2 = 2(N-1)/N`` and ``L = N sqrt(X0/(N-1))`` the factor is
    ``c^2 (arctan(1/L) / arctan(1/(c L)))^2``; ``arctan`` is concave on ``[0, inf)``
    and ``c >= 1``, so ``arctan(y/c) >= arctan(y)/c`` and
    ``2(N-1)/N <= factor <= 4 ((N-1)/N)^2 < 4``, the lower value as ``X0 -> 0``, the
    upper as ``X0 -> inf``.  With local feedback it can be larger, because the
    theorem drops the control term once ``sqrt(2N X0) >= R`` while the one-outlier
    separation ``N sqrt(X0/(N-1))`` is still below ``R``.
    """
    with np.errstate(invalid="ignore"):
        return scalar_or_array(np.asarray(cluster_bound(X0, N, R, gamma, delta))
                               / np.asarray(local_v0_max(X0, N, R, gamma, delta)))
