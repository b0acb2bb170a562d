"""A local feedback with a distance-dependent pair weight: ``controls.PairwiseLocal``.

    u_i = (gain / N) sum_{j in Lambda_R(i)} phi(r_ij) (v_j - v_i),
    Lambda_R(i) = {j : r_ij <= R}  (section 5; the self pair adds nothing),

with ``phi`` piecewise linear on the uniform grid ``r_k = k R / (K - 1)``,
``k = 0, ..., K - 1``, of ``[0, R]``: ``phi(r_k) = c_k`` (hat functions; ``K = 1`` is the
constant ``c_0``), ``1 <= K <= 12`` coefficients.  Beyond ``R`` the agent senses
nothing.  The weights depend only on what agent i senses, the distances and velocities
in its ball; the factor ``1/N`` is the model's own (eq. cuckersmale), so with the kernel
the pair force is ``(1/N) (a(r_ij) + gain phi(r_ij)) (v_j - v_i)``, and ``phi`` keeps
its meaning (a rate, 1/time) whatever N.  (A division by the ball's size ``#Lambda_R(i)``
instead, as the local mean of eq. truncated_perturbation, would make ``w_ij != w_ji``
where two balls differ, and cost the symmetric pairs and the conserved mean below.)

Closed forms: ``phi = c`` constant is ``Local(R, gamma, "symmetric")`` with
``gamma / eta_R = gain c / N``, i.e. ``gamma = gain c eta_R / N``; for a flock inside
every ball (``eta_R = N``) it is ``Total(gain c)``.  ``R = 0`` is :class:`Uncontrolled`
(the grid of ``[0, 0]`` is one point, and the control is defined as zero there: the
ball then holds only agents at the same position).

Guarantees, by Lemma bigv_growth with eq. maintrick (``w_ij = a_ij + gain phi_ij``
symmetric):

* any coefficients: ``w_ij = w_ji`` (symmetric pairs), so ``sum_i u_i = 0`` (vbar
  conserved); the pull ``-du_i/dv_i = (gain/N) sum_{j != i in Lambda_R(i)} phi(r_ij)
  <= gain max(0, max_k c_k) (N - 1)/N``: hats attain their maximum at a node;
* every ``c_k >= 0`` (so ``phi >= 0``: a hat combination lies between its extreme
  coefficients): convex, ``dV/dt = -(1/N^2) sum_ij w_ij |v_i - v_j|^2 <= 0``, and
  Theorem th:HaHaKimExtended with ``gamma = gain min_k c_k``: while the position
  diameter ``D_x <= R`` every pair is in every ball, ``w_ij >= a(D_x) + gamma``, so
  ``dV/dt <= -2 (a(D_x) + gamma) V``; beyond, the control only adds ``<= 0`` and the
  kernel gives ``a(D_x)``.  Nothing crosses a gap wider than R (the ``separated`` label).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import params as _params, validate as _validate
from .controls import ChiBall, Control, Guarantees

_JIT = dict(cache=True)
#: the most coefficients ``phi`` may have
MAX_COEFFICIENTS = 12


@njit(**_JIT)
def _hat_weight(r2, p):
    """``phi(sqrt(r2))`` inside the ball, 0 outside (and everywhere for R = 0)."""
    if r2 > p.R2 or p.R2 == 0.0:
        return 0.0
    s = math.sqrt(r2) * p.inv_h
    k = int(s)
    if k >= p.last:
        return p.c[p.last]
    t = s - k
    return (1.0 - t) * p.c[k] + t * p.c[k + 1]


@njit(**_JIT)
def _pairwise_apply(x, v, W, cnt, acc, p):
    N = v.shape[1]
    for k in range(v.shape[0]):
        for i in range(N):
            acc[k, i] += p.gain * W[k, i] / N


def _coefficients(value) -> tuple:
    """A tuple of 1 to 12 finite floats from a sequence, a number, or a comma-separated
    string (the command line's ``--param coefficients=0.5,1,1.5``)."""
    if isinstance(value, str):
        try:
            value = [float(a) for a in value.split(",")]
        except ValueError:
            raise ValueError(f"coefficients must be numbers separated by commas, got "
                             f"{value!r}") from None
    elif np.ndim(value) == 0:
        value = [value]
    out = tuple(_validate.number(f"coefficients[{k}]", c) for k, c in enumerate(value))
    if not 1 <= len(out) <= MAX_COEFFICIENTS:
        raise ValueError(f"coefficients must hold 1 to {MAX_COEFFICIENTS} numbers (the "
                         f"values of phi on a uniform grid of [0, R]), got {len(out)}")
    return out


@dataclass(frozen=True)
class PairwiseLocal(Control):
    """``u_i = (gain/N) sum_{j: r_ij <= R} phi(r_ij) (v_j - v_i)``, ``phi`` piecewise linear
    through ``coefficients`` on a uniform grid of ``[0, R]`` (module docstring).

    ``R``: sensing radius (length), finite, ``>= 0``; ``coefficients``: ``phi`` at the
    ``K`` grid nodes (1/time, ``1 <= K <= 12``; a sequence, or on the command line a
    comma-separated list); ``gain >= 0`` multiplies ``phi`` (dimensionless).
    Guarantees: symmetric pairs, vbar conserved and a pull for any coefficients; with
    every coefficient ``>= 0`` also convex, V non-increasing and Theorem
    th:HaHaKimExtended at ``gamma = gain min_k c_k``.
    """

    R: float
    coefficients: tuple
    gain: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "R", _validate.number("R", self.R, low=0.0))
        object.__setattr__(self, "coefficients", _coefficients(self.coefficients))
        object.__setattr__(self, "gain", _validate.number("gain", self.gain, low=0.0))

    weight = _hat_weight
    apply = _pairwise_apply

    @property
    def nodes(self) -> np.ndarray:
        """The grid ``r_k`` of ``[0, R]`` where ``phi(r_k) = c_k`` (length)."""
        K = len(self.coefficients)
        return np.linspace(0.0, self.R, K) if K > 1 else np.zeros(1)

    def phi(self, r) -> np.ndarray:
        """``phi(r)`` for ``r <= R`` and 0 beyond (numpy, elementwise; R = 0: 0)."""
        r = np.asarray(r, dtype=float)
        c = np.asarray(self.coefficients)
        inside = (r <= self.R) & (self.R > 0)
        val = np.interp(r, self.nodes, c) if len(c) > 1 else np.full(r.shape, c[0])
        return np.where(inside, val, 0.0)

    @property
    def guarantees(self):
        c = self.coefficients
        pull = self.gain * max(0.0, max(c))
        if min(c) < 0:
            return Guarantees(mean_conserved=True, symmetric_pairs=True, pull=pull)
        return Guarantees(convex=True, v_nonincreasing=True, mean_conserved=True,
                          chi_ball=ChiBall(self.gain * min(c), self.R, False),
                          symmetric_pairs=True, pull=pull)

    def params(self):
        return _params.named(gain=self.gain)

    def weight_params(self):
        K = len(self.coefficients)
        return _params.named(R2=self.R * self.R, inv_h=(K - 1) / self.R if self.R > 0 else 0.0,
                             last=K - 1, c=self.coefficients)

    def u(self, x, v, r):
        w = self.phi(r)
        pulled = np.einsum("...ij,...jk->...ik", w, v) - w.sum(axis=-1)[..., None] * v
        return self.gain * pulled / v.shape[-2]

    def describe(self) -> dict:
        return {"name": "PairwiseLocal", "R": self.R, "coefficients": list(self.coefficients),
                "gain": self.gain}
