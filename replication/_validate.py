"""Parameter checks shared by kernels, controls and the integrator.

Every failure is a ``ValueError`` that names the parameter and the allowed range.
"""
from __future__ import annotations

import math


def number(name: str, value, *, low=None, high=None, low_open=False, high_open=False,
           allow_inf=False) -> float:
    """Return ``value`` as float, or raise naming ``name`` and the allowed range."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if math.isnan(out) or (math.isinf(out) and not allow_inf):
        raise ValueError(f"{name} must be finite, got {value!r}")
    bad = (low is not None and (out < low or (low_open and out == low))) or (
        high is not None and (out > high or (high_open and out == high)))
    if bad:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        brackets = ("(" if low_open or low is None else "[") + f"{lo}, {hi}" + (
            ")" if high_open or high is None else "]")
        raise ValueError(f"{name} must be in {brackets}, got {value!r}")
    return out


def integer(name: str, value, *, low: int) -> int:
    """Return ``value`` as int, or raise naming ``name`` and the allowed range."""
    try:
        ok = not isinstance(value, bool) and int(value) == value and int(value) >= low
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)
