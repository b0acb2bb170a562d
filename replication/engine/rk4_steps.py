"""The hook-independent pieces of the compiled RK4 step (``rk4_template.py``), compiled
and cached once: fresh state, a stage, the final combination, saving, the spread V.

Their own module, not the compiler's, so the template imports them without
importing the compiler that imports the template (no import circle, issue 22).
"""
import math

import numpy as np
from numba import njit

from .cache import NUMBA_CACHES

_FLAGS = dict(cache=NUMBA_CACHES, boundscheck=False, error_model="numpy")


@njit(**_FLAGS)
def row_mean(a, k):
    """The mean of row ``k`` of a component-major ``(d, N)`` array, summed in order."""
    m = 0.0
    for i in range(a.shape[1]):
        m += a[k, i]
    return m / a.shape[1]


@njit(**_FLAGS)
def spread(v):
    """``V`` of a component-major ``(d, N)`` velocity array (observables.V); of the
    positions, ``X``."""
    D, N = v.shape
    s = 0.0
    for k in range(D):
        m = row_mean(v, k)
        for i in range(N):
            s += (v[k, i] - m) ** 2
    return s / N


@njit(**_FLAGS)
def squared_distance(x, i, j):
    """``r_ij^2`` of a component-major ``(d, N)`` position array, summed over the
    components in the order of the template's pair loops (so ``r_ji^2 = r_ij^2``)."""
    r2 = 0.0
    for k in range(x.shape[0]):
        d = x[k, j] - x[k, i]
        r2 += d * d
    return r2


@njit(**_FLAGS)
def observe(x, v, b, s, out_X, out_V, out_M):
    """X, V and the mean velocity of a component-major state into save ``s`` of run ``b``."""
    out_X[b, s] = spread(x)
    out_V[b, s] = spread(v)
    for k in range(v.shape[0]):
        out_M[b, s, k] = row_mean(v, k)


# The hook-independent pieces of the RK4 step of ``_rk4.py``, compiled (and cached) once.

@njit(**_FLAGS)
def fresh(x, v, b):
    """Run b's state as component-major copies, plus the RK4 work arrays."""
    _, N, D = x.shape
    xb, vb = np.empty((D, N)), np.empty((D, N))
    _transpose_into(x[b], xb)
    _transpose_into(v[b], vb)
    return (xb, vb, np.empty((D, N)), np.empty((D, N)), np.empty((D, N)), np.empty((D, N)),
            np.empty((D, N)), np.empty((D + 1, N)), np.empty((D, N)))


# Copies are explicit loops: an array assignment compiles numba's shape-mismatch error
# message (string formatting), 20 s of a cold first run for nothing.
@njit(**_FLAGS)
def _transpose_into(a, out):
    """``out[k, i] = a[i, k]``."""
    for i in range(a.shape[0]):
        for k in range(a.shape[1]):
            out[k, i] = a[i, k]


@njit(**_FLAGS)
def save(xb, vb, b, s, out_x, out_v, out_X, out_V, out_M):
    observe(xb, vb, b, s, out_X, out_V, out_M)
    if out_x.shape[1] > 0:
        _transpose_into(xb, out_x[b, s])
        _transpose_into(vb, out_v[b, s])


@njit(**_FLAGS)
def store(x, v, b, xb, vb):
    _transpose_into(xb, x[b])
    _transpose_into(vb, v[b])


@njit(**_FLAGS)
def start(xb, vb, vs, ax, av):
    D, N = xb.shape
    for k in range(D):
        for i in range(N):
            ax[k, i] = 0.0
            av[k, i] = 0.0
            vs[k, i] = vb[k, i]


@njit(**_FLAGS)
def stage(xb, vb, xs, vs, a, ax, av, weight, c):
    """One RK4 stage: add ``weight`` times the stage slopes (vs, a) to (ax, av), then
    form the next stage state ``(xb + c vs, vb + c a)``."""
    D, N = xb.shape
    for k in range(D):
        for i in range(N):
            ax[k, i] += weight * vs[k, i]
            av[k, i] += weight * a[k, i]
            xs[k, i] = xb[k, i] + c * vs[k, i]
            vs[k, i] = vb[k, i] + c * a[k, i]


@njit(**_FLAGS)
def finish(xb, vb, vs, a, ax, av, h):
    """Complete the RK4 step in place; False if the new state is not finite."""
    D, N = xb.shape
    total = 0.0
    for k in range(D):
        for i in range(N):
            xb[k, i] += h / 6.0 * (ax[k, i] + vs[k, i])
            vb[k, i] += h / 6.0 * (av[k, i] + a[k, i])
            total += xb[k, i] + vb[k, i]
    return math.isfinite(total)
