"""Parameter checks shared by kernels, controls, the integrator and sweeps.

Every failure is a ``ValueError`` that names the parameter and the allowed range.
Booleans and strings are refused where a number is expected (``float(True)``
and ``float("1.5")`` would otherwise slip through as 1.0 and 1.5).
"""
from __future__ import annotations

import math

import numpy as np

#: refuse runs longer than this many steps (memory and time grow with it)
MAX_STEPS = 10**8
#: refuse initial states with entries beyond this magnitude: squared distances, X and V
#: of entries near 1.3e154 overflow float64, so a run would start from X = V = inf
MAX_STATE = 1e150


def _not_number(value) -> bool:
    return isinstance(value, (bool, np.bool_, str, bytes, complex, np.complexfloating))


def number(name: str, value, *, low=None, high=None, low_open=False, high_open=False,
           allow_inf=False) -> float:
    """Return ``value`` as float, or raise naming ``name`` and the allowed range."""
    try:
        if _not_number(value):
            raise TypeError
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
        ok = not _not_number(value) and int(value) == value and int(value) >= low
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def seed(name: str, value):
    """An integer >= 0, a ``numpy.random.SeedSequence`` or a ``Generator``, unchanged
    (an int comes back as a Python int)."""
    if isinstance(value, (np.random.SeedSequence, np.random.Generator)):
        return value
    try:
        return integer(name, value, low=0)
    except ValueError:
        raise ValueError(f"{name} must be an integer >= 0, a numpy SeedSequence or a "
                         f"Generator, got {value!r}") from None


def real_array(name: str, value) -> np.ndarray:
    """``value`` as a float64 array (a copy); refuses complex, boolean, string and
    object entries instead of converting them."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):
        a = None
    if a is None or a.dtype.kind not in "iuf":
        kind = "?" if a is None else {"c": "complex", "b": "boolean", "U": "string",
                                      "S": "bytes", "O": "object"}.get(a.dtype.kind,
                                                                        str(a.dtype))
        raise ValueError(f"{name} must be an array of real numbers, got {kind} entries")
    return np.array(a, dtype=float, copy=True)


def state(x0, v0):
    """Initial positions and velocities as float64 copies of shape (N, d) or (B, N, d)."""
    x = real_array("x0", x0)
    v = real_array("v0", v0)
    if x.shape != v.shape:
        raise ValueError(f"x0 and v0 must have the same shape, got {x.shape} and {v.shape}")
    if x.ndim not in (2, 3):
        raise ValueError(f"x0 must have shape (N, d) or (B, N, d), got {x.shape}")
    n, d = x.shape[-2:]
    if n < 2:
        raise ValueError(f"N (number of agents, axis -2 of x0) must be >= 2, got {n}")
    if d not in (1, 2, 3):
        raise ValueError(f"d (dimension, last axis of x0) must be 1, 2 or 3, got {d}")
    if x.ndim == 3 and x.shape[0] < 1:
        raise ValueError("batch size (axis 0 of x0) must be >= 1")
    for name, a in (("x0", x), ("v0", v)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite (no NaN or inf)")
        big = float(np.abs(a).max())
        if big > MAX_STATE:
            raise ValueError(f"{name} must have entries of magnitude at most {MAX_STATE:.0e} "
                             f"(beyond, squared distances, X and V overflow float64), got "
                             f"max |{name}| = {big:.3g}")
    return x, v


def steps(dt: float, t_end: float, *, limit: int = MAX_STEPS) -> int:
    """Number of steps ``t_end / dt``, refused (naming ``dt``) above ``limit``."""
    n = t_end / dt
    if not n <= limit:
        raise ValueError(f"dt must be >= t_end / {limit:.0e} = {t_end / limit:.3g} "
                         f"(t_end = {t_end:g}), got {dt:g}: that would be {n:.3g} steps")
    return round(n)


def model(control, kernel) -> None:
    """Refuse, naming it, a ``control`` without a numpy form ``u`` or a ``kernel`` that
    cannot be called (``integrate.simulate``)."""
    if not hasattr(control, "u"):
        raise ValueError(f"control must be a control object from replication.controls, "
                         f"got {control!r}")
    if not callable(kernel):
        raise ValueError(f"kernel must be callable, got {kernel!r}")


def run_options(dt, t_end, save_every, *, store, backend, cost):
    """The options of ``integrate.simulate``, checked: ``(dt, t_end, save_every, nsteps)``,
    with ``t_end`` a whole multiple of ``dt`` and ``t_end / dt`` one of ``save_every``."""
    dt = number("dt", dt, low=0.0, low_open=True)
    t_end = number("t_end", t_end, low=0.0)
    save_every = integer("save_every", save_every, low=1)
    if store not in ("all", "observables"):
        raise ValueError(f"store must be 'all' or 'observables', got {store!r}")
    if not isinstance(cost, (bool, np.bool_)):
        raise ValueError(f"cost must be True or False, got {cost!r}")
    if backend not in ("auto", "numba", "numpy"):
        raise ValueError(f"backend must be 'auto', 'numba' or 'numpy', got {backend!r}")
    nsteps = steps(dt, t_end)
    if abs(nsteps * dt - t_end) > 1e-9 * max(t_end, dt):
        raise ValueError(f"t_end must be a whole multiple of dt, got t_end={t_end}, dt={dt}")
    if nsteps % save_every:
        raise ValueError(f"save_every must divide t_end/dt = {nsteps}, got {save_every}")
    return dt, t_end, save_every, nsteps
