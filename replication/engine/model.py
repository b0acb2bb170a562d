"""Right-hand side of the controlled Cucker-Smale model, eq. (cuckersmale), in numpy.

This is the reference implementation: written for one pair ``a(r_ij)(v_j - v_i)``
and lifted to the batch by broadcasting.  The compiled path in ``_fast.py`` must
agree with it (tests/test_fast.py).
"""
from __future__ import annotations

import numpy as np


def distances(x: np.ndarray) -> np.ndarray:
    """Pairwise distances ``r_ij = |x_i - x_j|``, shape ``(..., N, N)``."""
    diff = x[..., :, None, :] - x[..., None, :, :]
    return np.sqrt(np.einsum("...ijk,...ijk->...ij", diff, diff))


def alignment(kernel, x: np.ndarray, v: np.ndarray, r: np.ndarray | None = None) -> np.ndarray:
    """``(1/N) sum_j a(r_ij)(v_j - v_i)``: the interaction term of eq. (cuckersmale)."""
    r = distances(x) if r is None else r
    a = kernel(r)
    n = v.shape[-2]
    return (np.einsum("...ij,...jk->...ik", a, v) - a.sum(axis=-1)[..., None] * v) / n


def control_term(kernel, control, x: np.ndarray, v: np.ndarray,
                 r: np.ndarray | None = None) -> np.ndarray:
    """``u`` of ``control`` in a run with ``kernel``: ``control.u(x, v, r)``, or
    ``control.u(x, v, r, kernel(r))`` for a control that reads the kernel."""
    r = distances(x) if r is None else r
    if getattr(control, "reads_kernel", False):
        return control.u(x, v, r, kernel(r))
    return control.u(x, v, r)


def acceleration(kernel, control, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``dv_i/dt`` of eq. (cuckersmale) for a batch ``(B, N, d)``."""
    r = distances(x)
    return alignment(kernel, x, v, r) + control_term(kernel, control, x, v, r)
