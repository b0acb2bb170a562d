"""Two agents: the exact consensus criterion (the limit of V is known in closed
form), and its worst direction.
"""
from __future__ import annotations

import numpy as np

from ...engine import validate
from ...engine.kernels import cs_tail
from .arguments import array, decay_exponent, gain, gain_times, radius, scalar_or_array


# ----------------------------------------------------------------------------
# two agents: the exact criterion
# ----------------------------------------------------------------------------

def _pair(x_rel, v_rel):
    try:
        x = np.asarray(x_rel, dtype=float)
        v = np.asarray(v_rel, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("x_rel and v_rel must be real arrays of shape (..., d)") from None
    if x.ndim == 0:
        x = x[None]
    if v.ndim == 0:
        v = v[None]
    if x.shape[-1] != v.shape[-1] or x.shape[-1] < 1:
        raise ValueError(f"x_rel and v_rel must have the same last (spatial) dimension d >= 1, "
                         f"got shapes {x.shape} and {v.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
        raise ValueError("x_rel and v_rel must be finite")
    x, v = np.broadcast_arrays(x, v)
    return x, v


def two_agent_line_integral(x_rel, v_rel, kernel_delta=1.0, R=0.0, gamma=1.0):
    """``int_0^inf k(|x_rel + s e|) ds``, ``e = v_rel/|v_rel|``, ``k = a + gamma chi_[0,R]``.

    For ``N = 2`` the relative motion ``x = x1 - x2``, ``v = v1 - v2`` obeys
    ``x' = v``, ``v' = -k(|x|) v`` under the local feedback of
    eq. (truncated_perturbation) (the true local mean and the symmetrised
    eq. (cuckersmale_R) coincide for two agents), so ``v`` keeps its direction
    and ``|v|`` falls by ``k`` per unit of travelled length.  With ``s0 = <x, e>``
    and ``p`` the perpendicular distance, ``|x + s e|^2 = p^2 + (s + s0)^2``:

    * a-part, ``delta = 1``: ``arctan2(q, s0) / q`` with ``q = sqrt(1 + p^2)``;
      general ``delta > 1/2``: ``q^(1 - 2 delta) F(s0/q)`` with
      ``F(t) = int_t^inf (1+u^2)^-delta du`` (incomplete beta); ``inf`` for
      ``delta <= 1/2``;
    * chi-part: length of ``{s >= 0 : p^2 + (s+s0)^2 <= R^2}``.

    Last axis of ``x_rel``, ``v_rel`` is the spatial dimension ``d`` (batch over
    leading axes; a scalar is a 1-d vector).  For ``v_rel = 0`` the direction is
    undefined and the minimum over directions (the separating one,
    ``e = x/|x|``) is returned.  Units: velocity (rate x length).
    """
    x, v = _pair(x_rel, v_rel)
    delta = validate.number("kernel_delta", kernel_delta, low=0.0)
    R = radius(R)
    gamma = gain(gamma)
    speed = np.linalg.norm(v, axis=-1)
    xn = np.linalg.norm(x, axis=-1)
    e_default = np.zeros(x.shape)
    e_default[..., 0] = 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        e = np.where((speed > 0)[..., None], v / speed[..., None],
                     np.where((xn > 0)[..., None], x / xn[..., None], e_default))
    s0 = np.sum(x * e, axis=-1)
    p2 = np.sum(np.square(x - s0[..., None] * e), axis=-1)
    q = np.sqrt(1.0 + p2)
    if delta <= 0.5:
        a_part = np.full(s0.shape, np.inf)
    elif delta == 1.0:
        a_part = np.arctan2(q, s0) / q
    else:
        a_part = q ** (1.0 - 2.0 * delta) * cs_tail(s0 / q, delta)
    if gamma == 0.0 or R == 0.0:
        chi_len = np.zeros(s0.shape)
    elif np.isinf(R):
        chi_len = np.full(s0.shape, np.inf)
    else:
        h2 = R * R - p2
        h = np.sqrt(np.maximum(h2, 0.0))
        hi = -s0 + h
        lo = np.maximum(0.0, -s0 - h)
        chi_len = np.where(h2 > 0, np.maximum(0.0, hi - lo), 0.0)
    return scalar_or_array(a_part + gain_times(gamma, chi_len))


def two_agent_consensus(x_rel, v_rel, kernel_delta=1.0, R=0.0, gamma=1.0):
    """Exact two-agent criterion: consensus iff ``|v_rel| <= int_0^inf k(|x_rel + s e|) ds``.

    NOTES.md "Closed forms worth having"; ``k = a + gamma chi_[0,R]`` (local
    feedback of section 5 for ``N = 2``; ``R = 0`` is the uncontrolled model).
    ``x_rel = x1 - x2``, ``v_rel = v1 - v2`` of shape ``(..., d)``; returns a bool
    per pair.  In terms of the spreads, ``X0 = |x_rel|^2/4`` and ``V0 = |v_rel|^2/4``.
    """
    x, v = _pair(x_rel, v_rel)
    speed = np.linalg.norm(v, axis=-1)
    total = np.asarray(two_agent_line_integral(x, v, kernel_delta, R, gamma))
    return scalar_or_array((speed == 0) | (speed <= total))


def two_agent_v0_max_worst(X0, R=0.0, gamma=1.0, delta=1.0):
    """Worst-direction two-agent bound: ``((int_{2 sqrt X0}^inf k(u) du) / 2)^2``.

    The exact criterion with ``v_rel`` parallel to ``x_rel`` (separating), where
    ``|x_rel + s e| = |x_rel| + s`` is largest and the line integral smallest:
    ``2 sqrt(V0) <= int_{|x_rel|}^inf (a(u) + gamma chi_[0,R](u)) du``,
    ``|x_rel| = 2 sqrt(X0)``.  Equals :func:`~replication.paper.theory.regions.local_v0_max`
    with ``N = 2`` (Theorem th:HaHaKimExtended is sharp for two agents in this direction).
    Units: velocity^2.
    """
    X0 = array("X0", X0)
    R = radius(R)
    gamma = gain(gamma)
    delta = decay_exponent(delta)
    L = 2.0 * np.sqrt(X0)
    a_part = cs_tail(L, delta)
    chi = np.full(L.shape, np.inf) if np.isinf(R) else np.maximum(0.0, R - L)
    return scalar_or_array(np.square(0.5 * (a_part + gain_times(gamma, chi))))
