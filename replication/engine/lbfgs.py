"""A limited-memory BFGS minimiser in fixed-order arithmetic (issue 21.4).

scipy's L-BFGS-B takes its inner products from BLAS, whose order of summation
OpenBLAS chooses by CPU, and an unconverged optimum amplifies that last bit
(1e-3 in a logged cost between two machines).  Here every inner product is
:func:`~replication.engine.portable.dot` and every update elementwise, so the iterates are the same
bits on every CPU.

The method is the textbook one (Nocedal and Wright, Algorithms 7.4 and 7.5):
the two-loop recursion over the last ``memory`` pairs ``(s, y)`` with the
initial scaling ``s.y / y.y``, and a line search for the weak Wolfe conditions
(``c1 = 1e-4``, ``c2 = 0.9``) by bisection and doubling.  A pair with
``s.y <= 0`` is not stored.  Only trial points with a sufficient decrease are
accepted, so the returned ``history`` decreases strictly.
"""
from __future__ import annotations

import math

import numpy as np

from .portable import dot

_C1, _C2 = 1e-4, 0.9
#: trial steps per line search before giving up (each halves or doubles the bracket)
_TRIALS = 40


def _direction(g, pairs):
    """``-H g`` by the two-loop recursion over ``pairs`` (oldest first)."""
    q = g.copy()
    alphas = []
    for s, y, rho in reversed(pairs):
        a = rho * dot(s, q)
        q = q - a * y
        alphas.append(a)
    if pairs:
        s, y, _ = pairs[-1]
        q = q * (dot(s, y) / dot(y, y))
    for (s, y, rho), a in zip(pairs, reversed(alphas)):
        q = q + s * (a - rho * dot(y, q))
    return -q


class _Objective:
    """``fun`` with a budget of calls; a non-finite state (FloatingPointError) is
    ``+inf``, a call beyond the budget is ``None``."""

    def __init__(self, fun, budget):
        self.fun, self.left = fun, budget

    def __call__(self, z):
        if self.left is not None:
            if self.left <= 0:
                return None
            self.left -= 1
        try:
            f, g = self.fun(z)
        except FloatingPointError:
            return math.inf, None
        return float(f), np.asarray(g, dtype=float)


def _line_search(fun, z, f, g, d, t):
    """(t, f, g) at a step meeting the weak Wolfe conditions along ``d``, or at the
    last step with a sufficient decrease when none is found (or the budget ends);
    None if there is no such step."""
    gd = dot(g, d)
    lo, hi, best = 0.0, math.inf, None
    for _ in range(_TRIALS):
        trial = fun(z + t * d)
        if trial is None:
            break
        ft, gt = trial
        if not ft <= f + _C1 * t * gd:
            hi = t
        else:
            best = (t, ft, gt)
            if dot(gt, d) >= _C2 * gd:
                return best
            lo = t
        t = 0.5 * (lo + hi) if hi < math.inf else 2.0 * lo
    return best


def minimize(fun, z0, *, iterations: int, gtol: float, memory: int = 10,
             evaluations: int | None = None):
    """Minimise ``fun`` (returning ``(f, gradient)`` of a flat array) from ``z0``.

    Stops when ``max |gradient| <= gtol`` (``converged``), after ``iterations``
    iterations or ``evaluations`` calls of ``fun`` (None: no limit), or when no
    step along the search direction decreases ``f`` (its precision is exhausted).
    Returns ``(z, history, converged)``, ``history`` the value after every
    accepted iteration (the start's not included).
    """
    fun = _Objective(fun, evaluations)
    z = np.array(z0, dtype=float)
    f, g = fun(z) or (math.inf, None)
    if g is None:
        raise FloatingPointError("the start gives a non-finite state")
    pairs, history = [], []
    for _ in range(iterations):
        if float(np.max(np.abs(g), initial=0.0)) <= gtol:
            return z, history, True
        d = _direction(g, pairs)
        if not dot(g, d) < 0.0:  # round-off broke the curvature memory: restart
            pairs, d = [], -g
        t0 = 1.0 if pairs else min(1.0, 1.0 / math.sqrt(dot(g, g)))
        found = _line_search(fun, z, f, g, d, t0)
        if found is None:
            return z, history, False
        t, f_new, g_new = found
        s, y = t * d, g_new - g
        sy = dot(s, y)
        if sy > 0.0:
            pairs = (pairs + [(s, y, 1.0 / sy)])[-memory:]
        z, f, g = z + s, f_new, g_new
        history.append(f)
        if fun.left == 0:
            break
    return z, history, float(np.max(np.abs(g), initial=0.0)) <= gtol
