"""Argument checks of the closed forms: every bad parameter raises ``ValueError``
naming the parameter and its allowed range; results are numpy scalars for scalar inputs.
"""
from __future__ import annotations

import numpy as np

from ...engine import validate


def array(name: str, value, *, low: float = 0.0, allow_inf: bool = False) -> np.ndarray:
    """``value`` as a float array with every entry in ``[low, inf)`` (``[low, inf]``)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number or an array of real numbers, "
                         f"got {value!r}") from None
    hi = "inf]" if allow_inf else "inf)"
    if np.any(np.isnan(arr)):
        raise ValueError(f"{name} must be in [{low:g}, {hi}, got NaN")
    if not allow_inf and np.any(np.isinf(arr)):
        raise ValueError(f"{name} must be finite, in [{low:g}, {hi}, got an infinite entry")
    if np.any(arr < low):
        raise ValueError(f"{name} must be in [{low:g}, {hi}, got minimum {arr.min()!r}")
    return arr


def n_agents(N) -> int:
    return validate.integer("N", N, low=2)


def gain(gamma) -> float:
    return validate.number("gamma", gamma, low=0.0)


def radius(R) -> float:
    return validate.number("R", R, low=0.0, allow_inf=True)


def decay_exponent(delta) -> float:
    return validate.number("delta", delta, low=0.0)


def theta_exponent(theta) -> float:
    return validate.number("theta", theta, low=1.0, low_open=True, allow_inf=True)


def eps_exponent(eps) -> float:
    return validate.number("eps", eps, low=0.0, allow_inf=True)


def scalar_or_array(arr):
    """numpy scalar for 0-d results, array otherwise."""
    arr = np.asarray(arr)
    return arr[()] if arr.ndim == 0 else arr


def gain_times(gamma: float, integral_value: np.ndarray) -> np.ndarray:
    """``gamma * integral`` with ``0 * inf = 0`` (no control means no control term)."""
    if gamma == 0.0:
        return np.zeros_like(integral_value)
    return gamma * integral_value
