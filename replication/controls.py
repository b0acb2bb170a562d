"""Feedback controls ``u_i`` of the controlled Cucker-Smale model, eq. (cuckersmale).

Each control is a frozen object validated when built.  ``control.u(x, v, r)``
is the numpy reference implementation: ``x, v`` of shape ``(B, N, d)``,
``r`` the pairwise distances ``(B, N, N)``; it returns ``u`` of shape ``(B, N, d)``.
The compiled integrator (``_fast.py``) re-implements the built-in controls and
is tested against these definitions.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Callable, Optional

import numpy as np

from . import _validate


def _describe(obj) -> dict:
    out = {"name": type(obj).__name__}
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, (int, float, str)) or value is None:
            out[f.name] = value
        elif hasattr(value, "describe"):
            out[f.name] = value.describe()
        else:
            out[f.name] = getattr(value, "__name__", type(value).__name__)
    return out


class _Control:
    #: code of the compiled fast path, or None (numpy only)
    fast_code: Optional[int] = None

    def fast_params(self) -> tuple:
        return ()

    def describe(self) -> dict:
        return _describe(self)


@dataclass(frozen=True)
class Uncontrolled(_Control):
    """``u_i = 0``: the plain Cucker-Smale model, eq. (cuckersmale) with u = 0."""

    fast_code = 0

    def u(self, x, v, r):
        return np.zeros_like(v)


@dataclass(frozen=True)
class Total(_Control):
    """Total (centralised) feedback ``u_i = gamma (vbar - v_i)``, eq. (cuckersmale_uniform).

    ``gamma >= 0`` is a rate (1/time); V decays at least like ``exp(-2 gamma t)``.
    """

    gamma: float = 1.0
    fast_code = 1

    def __post_init__(self):
        object.__setattr__(self, "gamma", _validate.number("gamma", self.gamma, low=0.0))

    def fast_params(self):
        return (self.gamma,)

    def u(self, x, v, r):
        return self.gamma * (v.mean(axis=-2, keepdims=True) - v)


@dataclass(frozen=True)
class Leader(_Control):
    """Leader feedback of section 6: ``u_i = -gamma (v_i - mean_i)`` with
    ``mean_i = (1 - q) v_i + q v_leader``, i.e. ``u_i = gamma q (v_leader - v_i)``.

    ``0 < q <= 1`` is the leader's weight (the paper's section 6 q, which is
    1/q of section 4, see NOTES).  V(t) <= V0 exp(-2 gamma q t) and
    d vbar/dt = gamma q (v_leader - vbar).
    """

    q: float
    gamma: float = 1.0
    leader: int = 0
    fast_code = 2

    def __post_init__(self):
        object.__setattr__(self, "q", _validate.number("q", self.q, low=0.0, high=1.0,
                                                        low_open=True))
        object.__setattr__(self, "gamma", _validate.number("gamma", self.gamma, low=0.0))
        object.__setattr__(self, "leader", _validate.integer("leader", self.leader, low=0))

    def fast_params(self):
        return (self.gamma, self.q, float(self.leader))

    def u(self, x, v, r):
        if self.leader >= v.shape[-2]:
            raise ValueError(f"leader must be in [0, N-1] = [0, {v.shape[-2] - 1}], "
                             f"got {self.leader}")
        return self.gamma * self.q * (v[..., self.leader:self.leader + 1, :] - v)


@dataclass(frozen=True)
class Perturbed(_Control):
    """Total feedback under structured perturbation, section 6:
    ``u_i = -alpha (v_i - vbar) - beta Delta_i``.

    The structured perturbation is ``Delta_i = (1/eta_i) sum_j omega_ij (v_j - vbar)``
    with ``omega_ij = 1/(1 + r_ij^2)^eps`` and ``eta_i = (1/N) sum_j omega_ij``.
    A user may pass ``delta_fn(x, v) -> Delta`` (shape ``(B, N, d)``) instead; such
    runs use the numpy integrator.  Note the sign: section 6 subtracts
    ``beta Delta_i`` whereas eq. (cuckersmale_perturbed) adds it (NOTES).
    """

    alpha: float
    beta: float = 10.0
    eps: float = 1e-5
    delta_fn: Optional[Callable] = None

    def __post_init__(self):
        for name in ("alpha", "beta", "eps"):
            object.__setattr__(self, name, _validate.number(name, getattr(self, name), low=0.0))
        if self.delta_fn is not None and not callable(self.delta_fn):
            raise ValueError(f"delta_fn must be callable or None, got {self.delta_fn!r}")

    @property
    def fast_code(self):
        return 3 if self.delta_fn is None else None

    def fast_params(self):
        return (self.alpha, self.beta, self.eps)

    def perturbation(self, x, v, r):
        """Delta_i of section 6 (or of ``delta_fn``), shape ``(B, N, d)``."""
        if self.delta_fn is not None:
            return np.asarray(self.delta_fn(x, v), dtype=float)
        omega = (1.0 + r * r) ** (-self.eps)
        eta = omega.mean(axis=-1)
        vperp = v - v.mean(axis=-2, keepdims=True)
        return np.einsum("...ij,...jk->...ik", omega, vperp) / eta[..., None]

    def u(self, x, v, r):
        vbar = v.mean(axis=-2, keepdims=True)
        return -self.alpha * (v - vbar) - self.beta * self.perturbation(x, v, r)


@dataclass(frozen=True)
class Local(_Control):
    """Local feedback of radius ``R`` (length units), section 5.

    ``form="mean"``: the true local mean of eq. (truncated_perturbation),
    ``u_i = gamma (vbar_i - v_i)``, ``vbar_i`` the mean velocity over
    ``Lambda_R(i) = {j : r_ij <= R}`` (self included).  This is what the
    paper's figures simulate; it does not conserve vbar for N > 2.

    ``form="symmetric"``: the symmetrised control of eq. (cuckersmale_R) /
    (derivationR), ``u_i = (gamma/eta_R) sum_j chi_[0,R](r_ij) (v_j - v_i)`` with
    ``eta_R = max_i #Lambda_R(i)`` (eq. normalizingR).  This is what Theorem
    HaHaKimExtended covers; it conserves vbar.

    ``R = 0`` reduces to :class:`Uncontrolled`, ``R = inf`` to :class:`Total`.
    """

    R: float
    gamma: float = 1.0
    form: str = "mean"

    def __post_init__(self):
        object.__setattr__(self, "R", _validate.number("R", self.R, low=0.0, allow_inf=True))
        object.__setattr__(self, "gamma", _validate.number("gamma", self.gamma, low=0.0))
        if self.form not in ("mean", "symmetric"):
            raise ValueError(f"form must be 'mean' or 'symmetric', got {self.form!r}")

    @property
    def fast_code(self):
        return 4 if self.form == "mean" else 5

    def fast_params(self):
        return (self.gamma, self.R * self.R if math.isfinite(self.R) else math.inf)

    def u(self, x, v, r):
        chi = (r <= self.R).astype(float)
        if self.form == "mean":
            local_mean = np.einsum("...ij,...jk->...ik", chi, v) / chi.sum(axis=-1)[..., None]
            return self.gamma * (local_mean - v)
        return _symmetrised(chi, v, self.gamma)


def _symmetrised(w, v, gamma):
    """``(gamma/eta) sum_j w_ij (v_j - v_i)`` with ``eta = max_i sum_k w_ik``."""
    eta = w.sum(axis=-1).max(axis=-1)[..., None, None]
    pulled = np.einsum("...ij,...jk->...ik", w, v) - w.sum(axis=-1)[..., None] * v
    return gamma * pulled / eta


@dataclass(frozen=True)
class PsiEps:
    """``psi_eps(r) = 1/(1 + r^2)^eps``, the first family after Theorem HaHaKimExtended;
    ``eps = 0`` is uniform (total) feedback, ``eps = inf`` plain CS (NOTES: the
    paper swaps Omega_CS and Omega_U here)."""

    eps: float

    def __post_init__(self):
        object.__setattr__(self, "eps", _validate.number("eps", self.eps, low=0.0,
                                                          allow_inf=True))

    def __call__(self, r):
        r = np.asarray(r, dtype=float)
        if math.isinf(self.eps):
            return (r == 0).astype(float)
        return (1.0 + r * r) ** (-self.eps)

    def describe(self):
        return {"name": "PsiEps", "eps": self.eps}


@dataclass(frozen=True)
class PsiRTheta:
    """``psi_{R,theta}(r) = 1`` for ``r <= R`` and ``1/(r - R + 1)^theta`` beyond,
    ``R >= 0``, ``theta > 1`` (end of section 5)."""

    R: float
    theta: float

    def __post_init__(self):
        object.__setattr__(self, "R", _validate.number("R", self.R, low=0.0, allow_inf=True))
        object.__setattr__(self, "theta", _validate.number("theta", self.theta, low=1.0,
                                                            low_open=True, allow_inf=True))

    def __call__(self, r):
        r = np.asarray(r, dtype=float)
        if math.isinf(self.theta):
            return (r <= self.R).astype(float)
        tail = np.where(r > self.R, r - self.R + 1.0, 1.0) ** (-self.theta)
        return np.where(r <= self.R, 1.0, tail)

    def describe(self):
        return {"name": "PsiRTheta", "R": self.R, "theta": self.theta}


@dataclass(frozen=True)
class Weighted(_Control):
    """General symmetrised weight control of eq. (cuckersmale_R):
    ``u_i = (gamma/eta) sum_j psi(r_ij) (v_j - v_i)``, ``eta = max_i sum_k psi(r_ik)``.

    ``psi`` maps distances to ``[0, 1]``, non-increasing (requirement (i) of
    section 5), e.g. :class:`PsiEps` or :class:`PsiRTheta`.  Numpy integrator.
    """

    psi: Callable
    gamma: float = 1.0

    def __post_init__(self):
        if not callable(self.psi):
            raise ValueError(f"psi must be callable, got {self.psi!r}")
        r = np.linspace(0.0, 100.0, 2001)
        w = np.asarray(self.psi(r), dtype=float)
        if w.shape != r.shape or not np.all((w >= 0) & (w <= 1)):
            raise ValueError("psi must map distances elementwise into [0, 1] (section 5, (i))")
        if np.any(np.diff(w) > 1e-12):
            raise ValueError("psi must be non-increasing (section 5, requirement (i))")
        object.__setattr__(self, "gamma", _validate.number("gamma", self.gamma, low=0.0))

    def u(self, x, v, r):
        return _symmetrised(np.asarray(self.psi(r), dtype=float), v, self.gamma)
