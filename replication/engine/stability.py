"""No unstable run returned as data: RK4's step limit, checked before a run, and a
growth guard after it (issue 29).

A control that declares its ``pull`` (:class:`~replication.engine.controls.Guarantees`)
bounds the diagonal of the frozen step matrix ``dt M`` by ``z = dt (pull + a(0))``
(``labels.py``, "Discrete time").  Beyond ``Z_STABLE = 2.7853``, where RK4's factor
``R(-z)`` on the real axis exceeds 1, a mode of that rate grows at every step: an RK4
artefact, not the ODE (``Total(10)`` at ``dt = 5`` takes V from 1 to 1e107).
:func:`check_step` refuses such a step, naming dt, the pull and the largest stable dt;
``simulate`` and ``SweepSpec`` (so sweeps and the CLI) call it before anything runs.
The refusal is conservative: the pull is the largest rate the control may reach, and a
run that never reaches it (the local feedbacks, whose balls may be small) could be
stable beyond the limit; it is refused all the same, as only below it does the bound
hold at every state.

A control that declares no pull cannot be bounded before the run.  For it,
:func:`growth_problem` refuses (``integrate.check_growth`` raises
``integrate.UnstableRunError``, a ``NonFiniteStateError``) a run whose V at a saved step
exceeds :data:`GROWTH_LIMIT` times the agents' mean squared velocity
``(1/N) sum_i |v_i|^2`` at its start (which is at least V(0)): a refusal, not a mark, so that no growth of this size is ever recorded
as data.  No declaration of ``Guarantees`` allows growth (each one bounds V from above),
and for the paper's controls V never grows at all; a factor of 1e12 (1e6 in velocity)
is far above any transient of a stable run and far below where float64 overflows, so
the refusal comes with a message instead of NaN.  A run starting at rest
(every ``v_i = 0``) has no scale and is not guarded.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from .labels import Z_STABLE, step_z

#: a run of a control without a declared pull is refused once V exceeds this factor
#: of its start's mean squared velocity
GROWTH_LIMIT = 1e12


def named(obj) -> str:
    """``Total(gamma=100)``: a kernel or control with its parameters, for messages."""
    d = obj.describe()
    args = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in d.items() if k != "name")
    return f"{d.get('name', type(obj).__name__)}({args})"


def largest_stable_dt(control, kernel) -> float:
    """``Z_STABLE / (pull + a(0))``: the largest step RK4 is stable at for every state,
    from the control's declared pull (inf without one, or with nothing to pull)."""
    z = step_z(control, kernel, 1.0)
    return Z_STABLE / z if math.isfinite(z) and z > 0 else math.inf


def check_step(control, kernel, dt) -> None:
    """Raise ``ValueError`` when ``dt (pull + a(0)) > Z_STABLE`` (module docstring),
    naming dt, the pull, a(0) and the largest stable dt (rounded down)."""
    limit = largest_stable_dt(control, kernel)
    if not float(dt) > limit:
        return
    from .controls import Guarantees
    pull = float(Guarantees.of(control).pull)
    a0 = float(kernel(np.array(0.0)))
    shown = float(f"{limit:.3e}")
    if shown > limit:   # rounded up past the limit: step down by one unit of the 4th digit
        shown = float(f"{shown - 10 ** (math.floor(math.log10(limit)) - 3):.3e}")
    raise ValueError(
        f"dt = {float(dt):g} is beyond RK4's stability limit for control {named(control)} "
        f"(pull = {pull:g}, kernel a(0) = {a0:g}): dt (pull + a(0)) = "
        f"{float(dt) * (pull + a0):.4g} > Z_STABLE = {Z_STABLE:.4f}, where one RK4 step "
        f"amplifies instead of damping; the largest stable dt is {shown:g}")


def start_scale(v) -> np.ndarray:
    """``(1/N) sum_i |v_i|^2`` per run of ``v`` (B, N, d)."""
    return np.einsum("bik,bik->b", v, v) / v.shape[1]


def growth_problem(control, scale, V, t, dt) -> Optional[str]:
    """Why the run is refused, or None: a saved V (B, S) at times ``t`` (S,) beyond
    :data:`GROWTH_LIMIT` times ``scale`` (B,), the runs' starting mean squared velocity,
    for a control without a declared pull (module docstring), naming the run, the time,
    V, the factor and dt.  Runs with ``scale == 0`` are not guarded.  Raised as
    ``integrate.UnstableRunError`` by ``integrate.check_growth``."""
    from .controls import Guarantees
    if Guarantees.of(control).pull is not None:
        return None
    V = np.asarray(V, float)
    scale = np.asarray(scale, float)
    with np.errstate(invalid="ignore", over="ignore"):
        over = (scale[:, None] > 0) & (V > GROWTH_LIMIT * scale[:, None])
    if not over.any():
        return None
    b, s = np.unravel_index(int(np.argmax(over.ravel())), over.shape)
    return (f"V grew to {V[b, s]:.3g} at t = {float(t[s]):g} (run {b}), more than "
            f"{GROWTH_LIMIT:.0e} times the starting mean squared velocity {scale[b]:.3g}, "
            f"with dt = {float(dt):g} and control {named(control)}, which declares no pull "
            f"(Guarantees.pull) to check dt against: the RK4 step is unstable for these "
            f"dynamics; reduce the step size dt (refused rather than returned as data)")
