"""Observables of a configuration: pure functions of the state.

All functions act on the last two axes ``(..., N, d)`` and broadcast over any
leading (batch, time) axes.  Notation follows section 2 of the paper.
"""
from __future__ import annotations

import numpy as np


def mean(a: np.ndarray) -> np.ndarray:
    """Mean over agents, ``abar = (1/N) sum_i a_i`` (shape ``(..., d)``)."""
    return np.asarray(a).mean(axis=-2)


def spread(a: np.ndarray) -> np.ndarray:
    """``B(a, a) = (1/(2 N^2)) sum_{i,j} |a_i - a_j|^2 = (1/N) sum_i |a_i - abar|^2``.

    This is the paper's X (for positions) and V (for velocities), section 2; the
    second form (via eq. vertequalzero) is used because it costs O(N) not O(N^2).
    """
    a = np.asarray(a, dtype=float)
    dev = a - a.mean(axis=-2, keepdims=True)
    return np.einsum("...ik,...ik->...", dev, dev) / a.shape[-2]


def X(x: np.ndarray) -> np.ndarray:
    """Position spread X(t) (section 2), in squared length units."""
    return spread(x)


def V(v: np.ndarray) -> np.ndarray:
    """Velocity spread V(t) (section 2); consensus iff V -> 0 (Proposition 1)."""
    return spread(v)


def mean_velocity(v: np.ndarray) -> np.ndarray:
    """Mean velocity vbar (eq. before Definition consensus)."""
    return mean(v)


#: elements of the largest temporary array of the pairwise functions (64 MB of
#: float64): they work in blocks of agents, so their memory is O(B N d) plus this
CHUNK_ELEMENTS = 2**23


def diameter(a: np.ndarray) -> np.ndarray:
    """``max_{i,j} |a_i - a_j|``; for velocities it never grows under any control
    whose velocity update is a non-negative combination of ``v_j - v_i``.

    Works on blocks of agents i (at most :data:`CHUNK_ELEMENTS` pair components at
    a time), takes the largest squared distance and one square root at the end
    (``sqrt`` is correctly rounded and monotone, so this is the max of the
    distances, bit for bit)."""
    a = np.asarray(a, dtype=float)
    lead, (N, d) = a.shape[:-2], a.shape[-2:]
    flat = a.reshape((-1, N, d))
    best = np.zeros(flat.shape[0])
    step = max(1, CHUNK_ELEMENTS // max(1, flat.shape[0] * N * d))
    for lo in range(0, N, step):
        diff = flat[:, lo:lo + step, None, :] - flat[:, None, :, :]
        r2 = np.einsum("bijk,bijk->bij", diff, diff)
        np.maximum(best, r2.max(axis=(-2, -1)), out=best)
    return np.sqrt(best).reshape(lead)
