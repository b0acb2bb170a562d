"""The arrays of a run or a batch of runs, one list of fields shared by
:class:`~replication.engine.integrate.Result` (a simulation) and
:class:`~replication.engine.logs.RunLog` (a log read back)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .cost import Cost


@dataclass(frozen=True)
class Trajectory:
    """Batch axis first for batched runs.

    ``t`` (T,) in time units; ``x``, ``v`` (B, T, N, d) or (T, N, d), or None when
    only observables were kept; ``X``, ``V`` (B, T) or (T,); ``vbar`` mean velocity
    (B, T, d) or (T, d); ``x_final``, ``v_final`` the state at ``t[-1]``; ``cost``
    the running-cost integrals over [0, t_end] (:class:`~replication.engine.cost.Cost`) when the run
    accumulated them, else None (keyword-only, so subclasses add fields before it).
    """

    t: np.ndarray
    x: Optional[np.ndarray]
    v: Optional[np.ndarray]
    X: np.ndarray
    V: np.ndarray
    vbar: np.ndarray
    x_final: np.ndarray
    v_final: np.ndarray
    cost: Optional[Cost] = field(default=None, kw_only=True)

    @property
    def batched(self) -> bool:
        return self.X.ndim == 2
