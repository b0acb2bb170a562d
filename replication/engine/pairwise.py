"""A local feedback with a distance-dependent pair weight: ``controls.PairwiseLocal``.

    u_i = (gain / n_i) sum_{j in Lambda_R(i)} phi(r_ij) (v_j - v_i),
    Lambda_R(i) = {j : r_ij <= R}  (section 5; the self pair adds nothing),

with ``phi`` piecewise linear on the uniform grid ``r_k = k R / (K - 1)``,
``k = 0, ..., K - 1``, of ``[0, R]``: ``phi(r_k) = c_k`` (hat functions; ``K = 1`` is the
constant ``c_0``), ``1 <= K <= 12`` coefficients.  Beyond ``R`` the agent senses
nothing.  ``phi`` is a rate (1/time).  Two normalisations ``n_i``:

* ``normalise="flock"``: ``n_i = N``, the model's own factor (eq. cuckersmale): with the
  kernel the pair force is ``(1/N) (a(r_ij) + gain phi(r_ij)) (v_j - v_i)``, the weights
  are symmetric, and ``phi`` keeps its meaning whatever N;
* ``normalise="ball"``: ``n_i = #Lambda_R(i)`` (self included), the local mean's factor of
  eq. truncated_perturbation: an agent that senses few others is pulled as hard toward
  their mean as one in a crowd.  This is the ball-size dependence the centralised
  optimum has: far apart (kernel negligible) SDRE pulls every agent toward the mean at
  the same rate ``1/sqrt(nu)``, however many agents are near it (``engine/sdre.py``),
  which the ``flock`` form can only imitate by a phi that grows as balls shrink.  The
  price: ``w_ij = phi_ij / n_i != w_ji`` where two balls differ.

Closed forms: ``phi = c`` constant is, with ``flock``, ``Local(R, gamma, "symmetric")``
with ``gamma / eta_R = gain c / N``, i.e. ``gamma = gain c eta_R / N``, and with
``ball`` ``Local(R, gain c, "mean")``; for a flock inside every ball both are
``Total(gain c)``.  ``R = 0`` is :class:`~replication.engine.controls.Uncontrolled` (the
grid of ``[0, 0]`` is one point, and the control is defined as zero there: the ball then
holds only agents at the same position).

Guarantees (Lemma bigv_growth with eq. maintrick).  Any coefficients: the pull
``-du_i/dv_i = (gain/n_i) sum_{j != i in Lambda_R(i)} phi(r_ij) <= gain max(0, max_k c_k)``
(hats attain their maximum at a node, and at most ``n_i - 1`` terms).  Every ``c_k >= 0``
(so ``phi >= 0``: a hat combination lies between its extreme coefficients): convex, and
Theorem th:HaHaKimExtended with ``gamma = gain min_k c_k``: while the position diameter
``D_x <= R`` every pair is in every ball (``n_i = N``), the pair weights are
``w_ij >= a(D_x) + gamma``, so ``dV/dt <= -2 (a(D_x) + gamma) V``.  With ``flock``, also
at any coefficients symmetric pairs and vbar conserved, and with ``c_k >= 0`` V
non-increasing (``dV/dt = -(1/N^2) sum_ij w_ij |v_i - v_j|^2``) and the theorem at every
state (beyond the ball the control only adds ``<= 0``); with ``ball`` the theorem only
while the flock fits in the ball, as for the local mean.  Nothing crosses a gap wider
than R (the ``separated`` label).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import params as _params, validate as _validate
from .cache import NUMBA_CACHES
from .controls import ChiBall, Control, Guarantees
from .rk4_steps import squared_distance

_JIT = dict(cache=NUMBA_CACHES)
#: the most coefficients ``phi`` may have
MAX_COEFFICIENTS = 12
#: the values of ``PairwiseLocal.normalise``
NORMALISATIONS = ("flock", "ball")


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
def _flock_apply(x, v, W, cnt, acc, p):
    N = v.shape[1]
    for k in range(v.shape[0]):
        for i in range(N):
            acc[k, i] += p.gain * W[k, i] / N


@njit(**_JIT)
def _ball_apply(x, v, W, cnt, acc, p):
    N = v.shape[1]
    for i in range(N):
        n = 0
        for j in range(N):  # the pair loop's r_ij^2, so the same ball as the weights
            if squared_distance(x, i, j) <= p.R2:
                n += 1
        for k in range(v.shape[0]):
            acc[k, i] += p.gain * W[k, i] / n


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
    """``u_i = (gain/n_i) sum_{j: r_ij <= R} phi(r_ij) (v_j - v_i)``, ``phi`` piecewise
    linear through ``coefficients`` on a uniform grid of ``[0, R]`` (module docstring).

    ``R``: sensing radius (length), finite, ``>= 0``; ``coefficients``: ``phi`` at the
    ``K`` grid nodes (1/time, ``1 <= K <= 12``; a sequence, or on the command line a
    comma-separated list); ``gain >= 0`` multiplies ``phi`` (dimensionless);
    ``normalise``: ``"flock"`` (``n_i = N``) or ``"ball"`` (``n_i = #Lambda_R(i)``).
    Guarantees: a pull for any coefficients, with ``flock`` also symmetric pairs and vbar
    conserved; with every coefficient ``>= 0`` also convex and Theorem
    th:HaHaKimExtended at ``gamma = gain min_k c_k`` (``flock``: at every state, and V
    non-increasing; ``ball``: while the flock fits in the ball).
    """

    R: float
    coefficients: tuple
    gain: float = 1.0
    normalise: str = "flock"

    def __post_init__(self):
        object.__setattr__(self, "R", _validate.number("R", self.R, low=0.0))
        object.__setattr__(self, "coefficients", _coefficients(self.coefficients))
        object.__setattr__(self, "gain", _validate.number("gain", self.gain, low=0.0))
        if self.normalise not in NORMALISATIONS:
            raise ValueError(f"normalise must be 'flock' or 'ball', got {self.normalise!r}")

    weight = _hat_weight

    @property
    def apply(self):
        return _flock_apply if self.normalise == "flock" else _ball_apply

    @property
    def nodes(self) -> np.ndarray:
        """The grid ``r_k`` of ``[0, R]`` where ``phi(r_k) = c_k`` (length)."""
        K = len(self.coefficients)
        return np.linspace(0.0, self.R, K) if K > 1 else np.zeros(1)

    def phi(self, r) -> np.ndarray:
        """``phi(r)`` for ``r <= R`` and 0 beyond (numpy, elementwise; R = 0: 0)."""
        r = np.asarray(r, dtype=float)
        c = np.asarray(self.coefficients)
        inside = (r <= self.R) & (self.R * self.R > 0)  # the hook's test of R2
        val = np.interp(r, self.nodes, c) if len(c) > 1 else np.full(r.shape, c[0])
        return np.where(inside, val, 0.0)

    @property
    def guarantees(self):
        c, flock = self.coefficients, self.normalise == "flock"
        pull = self.gain * max(0.0, max(c))
        if min(c) < 0:
            return Guarantees(mean_conserved=flock, symmetric_pairs=flock, pull=pull)
        return Guarantees(convex=True, v_nonincreasing=flock, mean_conserved=flock,
                          chi_ball=ChiBall(self.gain * min(c), self.R, not flock),
                          symmetric_pairs=flock, pull=pull)

    def params(self):
        return _params.named(gain=self.gain, R2=self.R * self.R)

    def weight_params(self):
        # padded to MAX_COEFFICIENTS: one numba type, so one compiled integrator, for any K
        K = len(self.coefficients)
        return _params.named(R2=self.R * self.R, inv_h=(K - 1) / self.R if self.R > 0 else 0.0,
                             last=K - 1, c=self.coefficients + (0.0,) * (MAX_COEFFICIENTS - K))

    def u(self, x, v, r):
        w = self.phi(r)
        pulled = np.einsum("...ij,...jk->...ik", w, v) - w.sum(axis=-1)[..., None] * v
        if self.normalise == "flock":
            return self.gain * pulled / v.shape[-2]
        return self.gain * pulled / (r <= self.R).sum(axis=-1)[..., None]

    def describe(self) -> dict:
        return {"name": "PairwiseLocal", "R": self.R, "coefficients": list(self.coefficients),
                "gain": self.gain, "normalise": self.normalise}
