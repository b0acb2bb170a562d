"""``simulate``: fixed-step RK4 for the controlled Cucker-Smale model, eq. (cuckersmale).

The paper integrates with "a Runge-Kutta 4th-order scheme" (section 6) and a
fixed step; so do we.  Every kernel and control with compiled hooks (the
built-ins and any user subclass of ``kernels.Kernel`` / ``controls.Control``)
runs on one compiled batch integrator specialised for it (``_fast.py``,
``_rk4.py``); numpy callables (``Custom(fn)``, ``delta_fn``, a numpy ``psi``)
and ``backend="numpy"`` run the numpy reference (``dynamics.py``), the oracle
the compiled path is tested against.  Both give the same numbers to round-off.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import validate as _validate, controls as _controls, model as dynamics, kernels as _kernels
from .cost import Cost
from .observables import X as _X, V as _V, mean_velocity


class NonFiniteStateError(FloatingPointError):
    """The state became NaN or infinite: the step size is too large for the dynamics,
    or the kernel, the control or its ``delta_fn`` returned NaN/inf (the message says which)."""


@dataclass(frozen=True)
class Result:
    """Output of :func:`simulate`.  Batch axis first for batched input.

    ``t`` (T,) in time units; ``x``, ``v`` (B, T, N, d) or (T, N, d), or None when
    only observables were kept; ``X``, ``V`` (B, T) or (T,); ``vbar`` mean velocity
    (B, T, d) or (T, d); ``x_final``, ``v_final`` the state at ``t[-1]``;
    ``cost`` the running-cost integrals over [0, t_end] (:class:`Cost`) when
    ``simulate(..., cost=True)``, else None.
    """

    t: np.ndarray
    x: Optional[np.ndarray]
    v: Optional[np.ndarray]
    X: np.ndarray
    V: np.ndarray
    vbar: np.ndarray
    x_final: np.ndarray
    v_final: np.ndarray
    control: object = field(repr=False)
    kernel: object = field(repr=False)
    dt: float = 0.05
    save_every: int = 1
    cost: Optional[Cost] = None

    @property
    def batched(self) -> bool:
        return self.X.ndim == 2

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    def params(self) -> dict:
        """Everything :func:`simulate` needs to rerun this, as JSON-able values."""
        n, d = self.x_final.shape[-2:]
        return {"control": self.control.describe(), "kernel": self.kernel.describe(),
                "dt": self.dt, "t_end": self.t_end, "save_every": self.save_every,
                "N": int(n), "d": int(d),
                "batch": int(self.X.shape[0]) if self.batched else None}


def _compiled(kernel, control, cost=False):
    """(Integrator, kernel params, weight params, control params) of the compiled
    integrator specialised for this kernel and control, or None (numpy only)."""
    from .compiled import hook, integrator
    pair = hook(kernel, "pair")
    if pair is None or not getattr(control, "compiled", False):
        return None
    weight, apply = hook(control, "weight"), hook(control, "apply")
    floats = lambda p: tuple(float(a) for a in p)  # noqa: E731
    return (integrator(pair, weight, apply, cost=cost), floats(kernel.params()),
            floats(control.weight_params()), floats(control.params()))


def _slope(kernel, control, x, v):
    """dv/dt and the running costs ``(V, (1/N) sum |u_i|^2, (1/N) sum |u_i|)``, (B, 3)."""
    r = dynamics.distances(x)
    u = control.u(x, v, r)
    norm2 = np.einsum("...ik,...ik->...i", u, u)
    costs = np.stack([_V(v), norm2.mean(axis=-1), np.sqrt(norm2).mean(axis=-1)], axis=-1)
    return dynamics.alignment(kernel, x, v, r) + u, costs


def _rk4_numpy(kernel, control, x, v, dt):
    """One RK4 step and the step's increment of the cost integrals (B, 3)."""
    f = lambda xx, vv: _slope(kernel, control, xx, vv)  # noqa: E731
    a1, c1 = f(x, v)
    x2, v2 = x + 0.5 * dt * v, v + 0.5 * dt * a1
    a2, c2 = f(x2, v2)
    x3, v3 = x + 0.5 * dt * v2, v + 0.5 * dt * a2
    a3, c3 = f(x3, v3)
    x4, v4 = x + dt * v3, v + dt * a3
    a4, c4 = f(x4, v4)
    return (x + dt / 6.0 * (v + 2 * v2 + 2 * v3 + v4),
            v + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4),
            dt / 6.0 * (c1 + 2 * c2 + 2 * c3 + c4))


def _blame(kernel, control, x, v, dt):
    """What first returns a non-finite value along one RK4 step from the finite state
    ``(x, v)`` (batch of one): the kernel, ``delta_fn`` or the control (a phrase),
    or None when every piece stays finite at moderate states (then dt is too large)."""
    with np.errstate(all="ignore"):
        xx, vv, a_prev = x, v, None
        for c in (0.0, 0.5, 0.5, 1.0):
            if a_prev is not None:
                xx, vv = x + c * dt * vv, v + c * dt * a_prev
            if not np.all(np.abs(xx) < 1e100) or not np.all(np.abs(vv) < 1e100):
                return None  # the step has already exploded: overflow, not a faulty piece
            r = dynamics.distances(xx)
            a = kernel(r)
            if not np.all(np.isfinite(a)):
                k = np.flatnonzero(~np.isfinite(a))[0]
                return (f"the kernel {kernel.describe()['name']} returned {a.flat[k]} at "
                        f"r = {r.flat[k]:g}")
            delta_fn = getattr(control, "delta_fn", None)
            if delta_fn is not None:
                if not np.all(np.isfinite(np.asarray(delta_fn(xx, vv), dtype=float))):
                    return "delta_fn returned NaN or inf"
            u = control.u(xx, vv, r)
            if not np.all(np.isfinite(u)):
                return f"the control {control.describe()['name']} returned NaN or inf"
            a_prev = dynamics.alignment(kernel, xx, vv, r) + u
    return None


def _advance(kernel, control, codes, x, v, dt, nsteps, save_every, outs, cost):
    """Advance (x, v) in place by ``nsteps``; fill ``outs`` = (xs, vs, X, V, M) views
    whose index 0 is the current state; add the steps' cost integrals to ``cost``
    (B, 3).  Returns the per-run failure step (-1 = ok)."""
    status = np.full(x.shape[0], -1, dtype=np.int64)
    if codes is not None:
        from .compiled import run_batch
        run_batch(*codes[:1], x, v, dt, nsteps, save_every, *codes[1:], outs, status, cost)
        return status
    xs, vs, Xo, Vo, Mo = outs
    store = xs.shape[1] > 0

    def save(s):
        Xo[:, s], Vo[:, s], Mo[:, s] = _X(x), _V(v), mean_velocity(v)
        if store:
            xs[:, s], vs[:, s] = x, v

    save(0)
    with np.errstate(all="ignore"):
        for n in range(1, nsteps + 1):
            x[...], v[...], dc = _rk4_numpy(kernel, control, x, v, dt)
            cost += dc
            bad = ~np.isfinite(x.sum(axis=(1, 2)) + v.sum(axis=(1, 2)))
            if bad.any():
                status[bad & (status < 0)] = n
                return status
            if n % save_every == 0:
                save(n // save_every)
    return status


def simulate(x0, v0, control=None, *, kernel=None, dt: float = 0.05, t_end: float = 10.0,
             save_every: int = 1, store: str = "all", backend: str = "auto",
             progress: Optional[bool] = None, cost: bool = False) -> Result:
    """Integrate eq. (cuckersmale) with RK4 at fixed step ``dt`` up to ``t_end``.

    Parameters
    ----------
    x0, v0 : array (N, d) or (B, N, d)
        Initial positions and velocities (float64), d = 1, 2 or 3, N >= 2.
    control : a control from :mod:`replication.controls` (default Uncontrolled).
    kernel : a kernel from :mod:`replication.kernels` (default CuckerSmale(1)).
    dt : step (time units), > 0.  ``t_end`` must be a multiple of it.
    save_every : save the state every this many steps (``t_end/dt`` must be a
        multiple of it).
    store : ``"all"`` keeps x and v at every saved step, ``"observables"`` only
        X, V and vbar (plus the final state), for long runs.
    backend : ``"auto"`` (compiled when available), ``"numba"`` or ``"numpy"``.
    progress : show a progress bar (default: only for long runs on a terminal).
    cost : also integrate the running costs ``V(t)``, ``(1/N) sum_i |u_i|^2`` and
        ``(1/N) sum_i |u_i|`` over [0, t_end] (``Result.cost``, a :class:`Cost`),
        inside the RK4 stages; ``u_i`` is the control's part of dv_i/dt.

    Raises ``ValueError`` on bad input and :class:`NonFiniteStateError` (naming
    ``dt``) if the state blows up.
    """
    control = _controls.Uncontrolled() if control is None else control
    kernel = _kernels.CuckerSmale(1.0) if kernel is None else kernel
    if not hasattr(control, "u"):
        raise ValueError(f"control must be a control object from replication.controls, "
                         f"got {control!r}")
    if not callable(kernel):
        raise ValueError(f"kernel must be callable, got {kernel!r}")
    dt = _validate.number("dt", dt, low=0.0, low_open=True)
    t_end = _validate.number("t_end", t_end, low=0.0)
    save_every = _validate.integer("save_every", save_every, low=1)
    if store not in ("all", "observables"):
        raise ValueError(f"store must be 'all' or 'observables', got {store!r}")
    if backend not in ("auto", "numba", "numpy"):
        raise ValueError(f"backend must be 'auto', 'numba' or 'numpy', got {backend!r}")
    if not isinstance(cost, (bool, np.bool_)):
        raise ValueError(f"cost must be True or False, got {cost!r}")
    nsteps = _validate.steps(dt, t_end)
    if abs(nsteps * dt - t_end) > 1e-9 * max(t_end, dt):
        raise ValueError(f"t_end must be a whole multiple of dt, got t_end={t_end}, dt={dt}")
    if nsteps % save_every:
        raise ValueError(f"save_every must divide t_end/dt = {nsteps}, got {save_every}")
    x, v = _validate.state(x0, v0)
    batched = x.ndim == 3
    if not batched:
        x, v = x[None], v[None]
    B, N, d = x.shape
    if isinstance(control, _controls.Leader) and control.leader >= N:
        raise ValueError(f"leader must be in [0, N-1] = [0, {N - 1}], got {control.leader}")
    codes = _compiled(kernel, control, cost=bool(cost))
    if backend == "numba" and codes is None:
        raise ValueError("backend='numba' needs a kernel with a compiled pair function and a "
                         "control with compiled hooks (not numpy callables such as Custom(fn), "
                         "delta_fn or a numpy psi); use backend='auto' or 'numpy'")
    if backend == "numpy":
        codes = None

    nsave = nsteps // save_every + 1
    keep = store == "all"
    xs = np.zeros((B, nsave if keep else 0, N, d))
    vs = np.zeros_like(xs)
    Xo, Vo, Mo = np.zeros((B, nsave)), np.zeros((B, nsave)), np.zeros((B, nsave, d))
    integrals = np.zeros((B, 3))

    work = B * nsteps * N * N
    if progress is None:
        progress = work > 2e9 and sys.stderr.isatty()
    n_chunks = min(nsave - 1, 100) if progress else 1
    bounds = (np.linspace(0, nsave - 1, n_chunks + 1).round().astype(int) if nsave > 1
              else [0, 0])  # t_end = 0: one empty chunk still records the initial state
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=B * nsteps, unit="step", desc="simulate", unit_scale=True)
    try:
        for s0, s1 in zip(bounds[:-1], bounds[1:]):
            x_start, v_start = x.copy(), v.copy()
            outs = (xs[:, s0:s1 + 1] if keep else xs, vs[:, s0:s1 + 1] if keep else vs,
                    Xo[:, s0:s1 + 1], Vo[:, s0:s1 + 1], Mo[:, s0:s1 + 1])
            status = _advance(kernel, control, codes, x, v, dt, (s1 - s0) * save_every,
                              save_every, outs, integrals)
            if (status >= 0).any():
                b = int(np.argmax(status >= 0))
                t_bad = (s0 * save_every + int(status[b])) * dt
                # replay run b (runs are independent) to the last finite state
                last = simulate(x_start[b], v_start[b], control, kernel=kernel, dt=dt,
                                t_end=(int(status[b]) - 1) * dt, store="observables",
                                backend="numpy" if codes is None else "numba", progress=False)
                culprit = _blame(kernel, control, last.x_final[None], last.v_final[None], dt)
                if culprit is not None:
                    raise NonFiniteStateError(f"state became non-finite at t = {t_bad:g} "
                                              f"(run {b}): {culprit}")
                raise NonFiniteStateError(
                    f"state became non-finite at t = {t_bad:g} (run {b}) with dt = {dt:g}; "
                    f"reduce the step size dt")
            if bar is not None:
                bar.update(B * (s1 - s0) * save_every)
    finally:
        if bar is not None:
            bar.close()

    t = np.arange(nsave) * (dt * save_every)
    unbatch = (lambda a: a) if batched else (lambda a: a[0])
    return Result(t=t, x=unbatch(xs) if keep else None, v=unbatch(vs) if keep else None,
                  X=unbatch(Xo), V=unbatch(Vo), vbar=unbatch(Mo), x_final=unbatch(x),
                  v_final=unbatch(v), control=control, kernel=kernel, dt=dt,
                  save_every=save_every,
                  cost=Cost(*unbatch(integrals).T) if cost else None)
