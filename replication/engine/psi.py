"""The weight families ``psi`` of the :class:`~replication.engine.controls.Weighted`
control, eq. (cuckersmale_R) (section 5): each is a frozen dataclass, a numpy
``__call__`` of the distance and a compiled ``pair(r2, p)`` of the squared distance
that the integrator inlines as the control's weight hook.  ``controls`` re-exports
them (``controls.PsiEps``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import params as _params, validate as _validate
from .cache import NUMBA_CACHES

_JIT = dict(cache=NUMBA_CACHES)


@njit(**_JIT)
def _psi_eps(r2, p):
    if math.isinf(p.eps):
        return 1.0 if r2 == 0.0 else 0.0
    return (1.0 + r2) ** (-p.eps)


@dataclass(frozen=True)
class PsiEps:
    """``psi_eps(r) = 1/(1 + r^2)^eps``, the first family after Theorem HaHaKimExtended;
    ``eps = 0`` is uniform (total) feedback, ``eps = inf`` plain CS (NOTES: the
    paper swaps Omega_CS and Omega_U here)."""

    eps: float
    pair = _psi_eps

    def __post_init__(self):
        object.__setattr__(self, "eps", _validate.number("eps", self.eps, low=0.0,
                                                          allow_inf=True))

    def params(self):
        return _params.of(self)

    def __call__(self, r):
        r = np.asarray(r, dtype=float)
        if math.isinf(self.eps):
            return (r == 0).astype(float)
        return (1.0 + r * r) ** (-self.eps)

    def describe(self):
        return {"name": "PsiEps", "eps": self.eps}


@njit(**_JIT)
def _psi_r_theta(r2, p):
    R, theta = p.R, p.theta
    r = math.sqrt(r2)
    if r <= R:
        return 1.0
    if math.isinf(theta):
        return 0.0
    return (r - R + 1.0) ** (-theta)


@dataclass(frozen=True)
class PsiRTheta:
    """``psi_{R,theta}(r) = 1`` for ``r <= R`` and ``1/(r - R + 1)^theta`` beyond,
    ``R >= 0``, ``theta > 1`` (end of section 5)."""

    R: float
    theta: float
    pair = _psi_r_theta

    def __post_init__(self):
        object.__setattr__(self, "R", _validate.number("R", self.R, low=0.0, allow_inf=True))
        object.__setattr__(self, "theta", _validate.number("theta", self.theta, low=1.0,
                                                            low_open=True, allow_inf=True))

    def params(self):
        return _params.of(self)

    def __call__(self, r):
        r = np.asarray(r, dtype=float)
        if math.isinf(self.theta):
            return (r <= self.R).astype(float)
        tail = np.where(r > self.R, r - self.R + 1.0, 1.0) ** (-self.theta)
        return np.where(r <= self.R, 1.0, tail)

    def describe(self):
        return {"name": "PsiRTheta", "R": self.R, "theta": self.theta}
