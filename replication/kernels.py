"""Interaction kernels ``a(r)`` of the Cucker-Smale model, eq. (kernel).

A kernel is a frozen object; calling it on an array of distances ``r >= 0``
returns ``a(r)``.  The theorems need ``a`` positive, bounded, continuous and
non-increasing (section 1); :class:`Custom` checks this on a grid when built.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import _validate


@dataclass(frozen=True)
class CuckerSmale:
    """``a(r) = 1 / (1 + r^2)^delta``, eq. (kernel); ``delta >= 0`` (dimensionless).

    ``delta <= 1/2`` gives unconditional consensus, ``delta > 1/2`` conditional
    (Theorem hhk).  The paper's numerics use ``delta = 1``.
    """

    delta: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "delta", _validate.number("delta", self.delta, low=0.0))

    def __call__(self, r):
        r = np.asarray(r, dtype=float)
        return (1.0 + r * r) ** (-self.delta)

    def describe(self) -> dict:
        return {"name": "CuckerSmale", "delta": self.delta}


@dataclass(frozen=True)
class Custom:
    """A user-supplied kernel ``fn(r) -> a(r)`` acting elementwise on numpy arrays.

    ``fn`` must be positive, bounded and non-increasing on ``[0, inf)``; this is
    checked on ``r in [0, check_up_to]`` when the kernel is built.  Runs with a
    custom kernel use the numpy integrator (no compiled fast path).
    """

    fn: Callable[[np.ndarray], np.ndarray]
    name: str = "custom"
    check_up_to: float = 100.0

    def __post_init__(self):
        if not callable(self.fn):
            raise ValueError(f"fn must be callable, got {self.fn!r}")
        r = np.linspace(0.0, _validate.number("check_up_to", self.check_up_to, low=0.0,
                                              low_open=True), 2001)
        a = np.asarray(self.fn(r), dtype=float)
        if a.shape != r.shape:
            raise ValueError("fn must act elementwise: fn(r).shape must equal r.shape")
        if not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise ValueError("kernel fn must be positive and finite on [0, check_up_to]")
        if np.any(np.diff(a) > 1e-12 * np.abs(a[:-1])):
            raise ValueError("kernel fn must be non-increasing on [0, check_up_to]")

    def __call__(self, r):
        return np.asarray(self.fn(np.asarray(r, dtype=float)), dtype=float)

    def describe(self) -> dict:
        return {"name": f"Custom:{self.name}"}
