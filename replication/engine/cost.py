"""The running costs of a run, integrated over [0, t_end] by ``simulate(..., cost=True)``.

The functionals of the paper's optimal-control discussion weigh the consensus
error against the control effort: ``J = int_0^T V(t) dt + nu int_0^T (1/N) sum_i
|u_i|^2 dt`` (quadratic) or with ``|u_i|`` (the l1-l2, sparsity promoting cost).
The integrals are accumulated inside the RK4 stages as extra ODE states, so they
are fourth-order accurate in ``dt`` like the trajectory.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import validate as _validate


@dataclass(frozen=True)
class Cost:
    """``V = int V(t) dt`` (velocity spread, squared velocity x time), ``u2 = int (1/N)
    sum_i |u_i|^2 dt`` (squared acceleration x time), ``u1 = int (1/N) sum_i |u_i| dt``
    (acceleration x time); ``u_i`` is the control's part of dv_i/dt, eq. (cuckersmale).
    Arrays of shape (B,) for a batch, 0-d for one run."""

    V: np.ndarray
    u2: np.ndarray
    u1: np.ndarray

    def __post_init__(self):
        arrays = [np.asarray(getattr(self, name), dtype=float) for name in ("V", "u2", "u1")]
        if len({a.shape for a in arrays}) != 1 or arrays[0].ndim > 1:
            raise ValueError(f"V, u2 and u1 must have one common shape () or (B,), got "
                             f"{[a.shape for a in arrays]}")
        for name, a in zip(("V", "u2", "u1"), arrays):
            object.__setattr__(self, name, a)

    def J(self, nu: float, kind: str = "quadratic") -> np.ndarray:
        """``V + nu u2`` (``kind="quadratic"``) or ``V + nu u1`` (``kind="sparse"``); nu >= 0."""
        nu = _validate.number("nu", nu, low=0.0)
        if kind == "quadratic":
            return self.V + nu * self.u2
        if kind == "sparse":
            return self.V + nu * self.u1
        raise ValueError(f"kind must be 'quadratic' or 'sparse', got {kind!r}")
