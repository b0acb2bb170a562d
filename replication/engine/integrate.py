"""``simulate``: fixed-step RK4 for the controlled Cucker-Smale model, eq. (cuckersmale).

The paper integrates with "a Runge-Kutta 4th-order scheme" (section 6) and a
fixed step; so do we.  Every kernel and control with compiled hooks (the
built-ins and any user subclass of ``kernels.Kernel`` / ``controls.Control``)
runs on one compiled batch integrator specialised for it (``compiled.py``,
``rk4_template.py``); numpy callables (``Custom(fn)``, ``delta_fn``, a numpy ``psi``)
and ``backend="numpy"`` run the numpy reference (``model.py``), the oracle
the compiled path is tested against.  Both give the same numbers to round-off.
"""
from __future__ import annotations

import os
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import controls as _controls, keys, kernels as _kernels, model, stability
from . import validate as _validate
from .cost import Cost
from .trajectory import Trajectory
from .observables import X as _X, V as _V, mean_velocity


class NonFiniteStateError(FloatingPointError):
    """The state, or X or V, became NaN or infinite: the step size is too large for the
    dynamics, or the kernel, the control or its ``delta_fn`` returned NaN/inf (the
    message says which, with ``dt`` and the control)."""


class UnstableRunError(NonFiniteStateError):
    """V grew past :data:`~replication.engine.stability.GROWTH_LIMIT` times its start in a
    run of a control that declares no pull: RK4 is unstable at this ``dt``, although the
    state is still finite (:func:`check_growth`)."""


def check_growth(control, scale, V, t, dt) -> None:
    """Raise :class:`replication.engine.integrate.UnstableRunError` for the growth ``stability.growth_problem`` finds in
    the saved V (B, S) at times ``t`` of runs starting at mean squared velocity ``scale``."""
    problem = stability.growth_problem(control, scale, V, t, dt)
    if problem is not None:
        raise UnstableRunError(problem)


def _overflowed(outs, status, save_every) -> bool:
    """Mark in ``status`` the runs whose saved X or V overflowed while their state stayed
    finite (entries beyond about 1e154), at the step of the first such save; whether any
    run was marked so."""
    bad = ~(np.isfinite(outs[2]) & np.isfinite(outs[3]))
    hit = bad.any(axis=1) & (status < 0)
    status[hit] = np.maximum(np.argmax(bad[hit], axis=1), 1) * save_every
    return bool(hit.any())


@dataclass(frozen=True)
class Result(Trajectory):
    """Output of :func:`simulate`: the arrays of the run
    (:class:`~replication.engine.trajectory.Trajectory`; ``cost`` when
    ``simulate(..., cost=True)``), and the control, kernel, step and saving stride
    that made them."""

    control: object = field(repr=False)
    kernel: object = field(repr=False)
    dt: float = 0.05
    save_every: int = 1

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    def params(self) -> dict:
        """Everything :func:`simulate` needs to rerun this, as JSON-able values."""
        n, d = self.x_final.shape[-2:]
        return {"control": self.control.describe(), "kernel": self.kernel.describe(),
                "dt": self.dt, "t_end": self.t_end, "save_every": self.save_every,
                "N": int(n), "d": int(d),
                "batch": int(self.X.shape[0]) if self.batched else None,
                "code": {"control": keys.provenance(self.control),
                         "kernel": keys.provenance(self.kernel)}}


def _compiled(kernel, control, cost=False):
    """(Integrator, kernel params, weight params, control params) of the compiled
    integrator specialised for this kernel and control, or None (numpy only)."""
    from .compiled import integrator
    from .hooks import hook
    pair = hook(kernel, "pair")
    if pair is None or not getattr(control, "compiled", False):
        return None
    weight, apply = hook(control, "weight"), hook(control, "apply")
    what = f"{type(kernel).__name__} + {type(control).__name__}"
    return (integrator(pair, weight, apply, cost=cost, what=what,
                       reads_kernel=getattr(control, "reads_kernel", False)),
            kernel.params(), control.weight_params(), control.run_params(kernel))


def _slope(kernel, control, x, v):
    """dv/dt and the running costs ``(V, (1/N) sum |u_i|^2, (1/N) sum |u_i|)``, (B, 3)."""
    r = model.distances(x)
    u = model.control_term(kernel, control, x, v, r)
    norm2 = np.einsum("...ik,...ik->...i", u, u)
    costs = np.stack([_V(v), norm2.mean(axis=-1), np.sqrt(norm2).mean(axis=-1)], axis=-1)
    return model.alignment(kernel, x, v, r) + u, costs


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
            r = model.distances(xx)
            a = kernel(r)
            if not np.all(np.isfinite(a)):
                k = np.flatnonzero(~np.isfinite(a))[0]
                return (f"the kernel {kernel.describe()['name']} returned {a.flat[k]} at "
                        f"r = {r.flat[k]:g}")
            delta_fn = getattr(control, "delta_fn", None)
            if delta_fn is not None:
                if not np.all(np.isfinite(np.asarray(delta_fn(xx, vv), dtype=float))):
                    return "delta_fn returned NaN or inf"
            u = model.control_term(kernel, control, xx, vv, r)
            if not np.all(np.isfinite(u)):
                return f"the control {control.describe()['name']} returned NaN or inf"
            a_prev = model.alignment(kernel, xx, vv, r) + u
    return None


def _advance(kernel, control, codes, x, v, dt, nsteps, save_every, outs, cost):
    """Advance (x, v) in place by ``nsteps``; fill ``outs`` = (xs, vs, X, V, M) views
    whose index 0 is the current state; add the steps' cost integrals to ``cost``
    (B, 3).  Returns the per-run failure step (-1 = ok)."""
    status = np.full(x.shape[0], -1, dtype=np.int64)
    if codes is not None:
        from .compiled import run_batch
        _interruptible(run_batch, *codes[:1], x, v, dt, nsteps, save_every, *codes[1:], outs,
                       status, cost)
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


#: wall time (s) aimed at by one compiled call
SLICE_SECONDS = 0.2
#: the main thread checks for Ctrl-C this often (s) while a compiled call runs
WAIT_SECONDS = 0.05


def _interruptible(fn, *args) -> None:
    """``fn(*args)`` (a compiled call, which releases the GIL) in a daemon thread, the
    main thread waiting in short joins: Ctrl-C raises ``KeyboardInterrupt`` within
    :data:`WAIT_SECONDS` even inside one long step (one SDRE step of many agents takes
    minutes).  The interrupted call then finishes in the background on the run's own
    arrays, whose contents are never returned.  Off the main thread (which alone gets
    signals) ``fn`` runs directly."""
    if threading.current_thread() is not threading.main_thread():
        fn(*args)
        return
    raised = []

    def run():
        try:
            fn(*args)
        except BaseException as e:  # noqa: BLE001 - re-raised in the caller's thread
            raised.append(e)

    worker = threading.Thread(target=run, name="replication-simulate", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(WAIT_SECONDS)
    if raised:
        raise raised[0]
#: pair interactions of the first call, before its speed is measured
FIRST_SLICE_WORK = 1e7


class HookError(ValueError):
    """A hook of a kernel or control (``pair``, ``weight``, ``apply`` or ``u``) raised an
    exception; the message names the kernel or control, the hook and the exception."""


def _hook_failure(kernel, control, x, v) -> Optional[str]:
    """Run each hook's Python source at the state ``(x, v)`` (B, N, d), kernel first: a
    phrase naming the first one that raises, with its exception, or None."""
    from .hooks import hook
    r = model.distances(x)
    checks = []
    pair = hook(kernel, "pair")
    if pair is not None:
        checks.append((f"kernel {type(kernel).__name__}", "pair",
                       lambda: [getattr(pair, "py_func", pair)(float(s * s), kernel.params())
                                for s in r.ravel()]))
    weight = hook(control, "weight")
    if weight is not None:
        checks.append((f"control {type(control).__name__}", "weight",
                       lambda: [getattr(weight, "py_func", weight)(float(s * s),
                                                                   control.weight_params())
                                for s in r.ravel()]))
    checks.append((f"control {type(control).__name__}",
                   "apply" if hook(control, "apply") is not None else "u",
                   lambda: model.control_term(kernel, control, x, v, r)))
    for who, name, run in checks:
        try:
            with np.errstate(all="ignore"):
                run()
        except Exception as e:  # noqa: BLE001 - a user's hook may raise anything
            return (f"the {who} raised {type(e).__name__} in its hook {name!r} "
                    f"({' '.join(str(e).split()) or 'no message'}); its parameters: "
                    f"{(kernel if 'kernel' in who else control).describe()}")
    return None


def _user_hooks(kernel, control) -> list:
    """``kernel K (pair)``, ``control C (apply)``, ...: the hooks of the run not defined
    in this package (a built-in hook does not raise), for messages."""
    from .hooks import hook
    found = []
    for who, obj, names in (("kernel", kernel, ("pair",)), ("control", control,
                                                             ("weight", "apply"))):
        for name in names:
            fn = hook(obj, name)
            module = getattr(getattr(fn, "py_func", fn), "__module__", None) or ""
            if fn is not None and not module.startswith("replication."):
                found.append(f"{who} {type(obj).__name__} (hook {name!r})")
    return found


def _raise_hook_error(kernel, control, x, v, exc, states=()):
    """Raise :class:`HookError` for the exception ``exc`` of a run from ``(x, v)``: the
    hook that raises when run in Python at that state or at the others in ``states``
    (e.g. where the compiled call stopped), else every hook that could have (a
    compiled hook raising at a stage state that is never saved)."""
    found = None
    for xs, vs in ((x, v), *states):
        found = found or _hook_failure(kernel, control, xs, vs)
    if found is None:
        where = _user_hooks(kernel, control) or [
            f"kernel {type(kernel).__name__} or control {type(control).__name__}"]
        found = (f"a hook of the {' or the '.join(where)} raised "
                 f"{type(exc).__name__} ({' '.join(str(exc).split()) or 'no message'}) "
                 f"inside the integrator; its parameters: control {control.describe()}, "
                 f"kernel {kernel.describe()}")
    raise HookError(found) from None


def available_memory() -> int:
    """Bytes of memory available to a new allocation (``MemAvailable`` on Linux,
    physical memory elsewhere)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return 2**63 - 1


def _size(nbytes: float) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if nbytes < 1024 or unit == "PiB":
            return f"{nbytes:.1f} {unit}" if unit != "bytes" else f"{int(nbytes)} bytes"
        nbytes /= 1024
    raise AssertionError("unreachable")


def check_memory(nbytes: float, what: str, advice: str = "use fewer agents (N) or runs") -> None:
    """Raise ``ValueError`` giving both numbers when ``nbytes`` exceed the available memory."""
    have = available_memory()
    if nbytes > have:
        raise ValueError(f"{what} would need about {_size(nbytes)} of memory, more than the "
                         f"{_size(have)} available: {advice}")


def result_bytes(B: int, N: int, d: int, kept: int, nsave: int,
                 reads_kernel: bool = False) -> float:
    """Peak bytes of :func:`simulate`: ``kept`` saved states of x and v, the observables
    at ``nsave`` saves, and about ten copies of the state (input, working state, the
    copy kept for error reports, the RK4 stages); for a control that reads the kernel
    (``Control.reads_kernel``, e.g. SDRE), the ``N x N`` kernel matrix it is handed and
    about three matrices of its own that size (SDRE: the balls, the Laplacian and its
    eigenvectors), for each run evaluated at once (one per thread)."""
    matrices = 4.0 * N * N * min(B, _threads()) if reads_kernel else 0.0
    return 8.0 * (B * (2 * kept * N * d + (2 + d) * nsave + 10 * N * d) + matrices)


def _threads() -> int:
    import numba
    return numba.get_num_threads()


def _slices(kernel, control, codes, x, v, dt, nsave, save_every, outs, cost, keep, pair_work):
    """Advance ``(x, v)`` in place over ``nsave - 1`` save intervals, filling ``outs``,
    in compiled calls of about :data:`SLICE_SECONDS` each (sized from the speed
    measured so far), so that Ctrl-C acts between two calls.  A save interval longer
    than a slice is run in pieces whose last save is copied to its place: the steps,
    and so every number, are the same as in one call.  Yields ``(calls, steps)``."""
    B, N, d = x.shape
    # record the initial state (a call of zero steps saves it): a first save interval run
    # in pieces would not
    _checked_advance(kernel, control, codes, x, v, dt, 0, save_every,
                     tuple(a[:, :1] for a in outs), cost, 0)
    scratch = (np.zeros((B, 2 if keep else 0, N, d)), np.zeros((B, 2 if keep else 0, N, d)),
               np.zeros((B, 2)), np.zeros((B, 2)), np.zeros((B, 2, d)))
    budget = max(1, int(FIRST_SLICE_WORK / pair_work))   # steps in the next call
    s = sub = 0                                          # saves done, steps into the next
    calls = 0
    while s < nsave - 1:
        t0 = time.perf_counter()
        step0 = s * save_every + sub
        if sub == 0 and budget >= save_every:
            k = min(budget // save_every, nsave - 1 - s)
            view = tuple(a[:, s:s + k + 1] for a in outs)  # xs, vs may be empty
            steps = k * save_every
            _checked_advance(kernel, control, codes, x, v, dt, steps, save_every, view, cost,
                             step0)
            s += k
        else:
            steps = min(budget, save_every - sub)
            _checked_advance(kernel, control, codes, x, v, dt, steps, steps, scratch, cost,
                             step0)
            sub += steps
            if sub == save_every:
                s, sub = s + 1, 0
                for full, piece in zip(outs, scratch):
                    if full.shape[1]:
                        full[:, s] = piece[:, 1]
        calls += 1
        elapsed = time.perf_counter() - t0
        rate = steps / max(elapsed, 1e-6)
        budget = max(1, min(int(rate * SLICE_SECONDS), 4 * budget))
        yield calls, steps


def _checked_advance(kernel, control, codes, x, v, dt, nsteps, save_every, outs, cost, step0):
    """:func:`_advance`, turning a non-finite state or an exception raised by a hook into
    an error that says what failed (``step0``: steps done before this call)."""
    x_start, v_start = x.copy(), v.copy()
    try:
        status = _advance(kernel, control, codes, x, v, dt, nsteps, save_every, outs, cost)
    except (KeyboardInterrupt, MemoryError, HookError, NonFiniteStateError):
        raise
    except Exception as e:  # noqa: BLE001 - raised inside a hook, a ValueError too
        # x, v: where the call stopped (the compiled steps update them in place)
        _raise_hook_error(kernel, control, x_start, v_start, e, ((x, v),))
    grew = _overflowed(outs, status, save_every)
    if not (status >= 0).any():
        return
    b = int(np.argmax(status >= 0))
    t_bad = (step0 + int(status[b])) * dt
    too_large = (f"state became non-finite at t = {t_bad:g} (run {b}) with dt = {dt:g} and "
                 f"control {stability.named(control)}: reduce the step size dt (RK4 needs dt times "
                 f"the largest rate of the dynamics below 2.785)")
    if grew:
        raise NonFiniteStateError(too_large)  # X or V overflowed: the run grew, no bad piece
    try:
        # replay run b (runs are independent) to the last finite state
        last = simulate(x_start[b], v_start[b], control, kernel=kernel, dt=dt,
                        t_end=(int(status[b]) - 1) * dt, store="observables",
                        backend="numpy" if codes is None else "numba", progress=False)
        culprit = _blame(kernel, control, last.x_final[None], last.v_final[None], dt)
    except UnstableRunError:  # the replay grew past the guard: the step, no faulty piece
        raise NonFiniteStateError(too_large) from None
    except (KeyboardInterrupt, MemoryError, ValueError, NonFiniteStateError):
        raise
    except Exception as e:  # noqa: BLE001 - the hooks' Python source raised
        _raise_hook_error(kernel, control, x_start[b:b + 1], v_start[b:b + 1], e)
    if culprit is not None:
        raise NonFiniteStateError(f"state became non-finite at t = {t_bad:g} (run {b}) with "
                                  f"dt = {dt:g} and control {stability.named(control)}: {culprit}")
    raise NonFiniteStateError(too_large)


def _outputs(B, N, d, nsave, keep, reads_kernel=False):
    """The zeroed output arrays ``(xs, vs, X, V, vbar)`` of :func:`simulate` (x and v only
    when ``keep``), refused first when they would not fit in memory."""
    check_memory(result_bytes(B, N, d, nsave if keep else 0, nsave, reads_kernel),
                 f"simulate of {B} run(s), N = {N}, {nsave} saves"
                 + (" (the control reads the N x N kernel matrix)" if reads_kernel else ""),
                 "use fewer runs or agents, a larger save_every, or store='observables'")
    xs = np.zeros((B, nsave if keep else 0, N, d))
    return xs, np.zeros_like(xs), np.zeros((B, nsave)), np.zeros((B, nsave)), \
        np.zeros((B, nsave, d))


def _run(slices, B, nsteps, progress) -> None:
    """Exhaust the generator ``_slices``, with a tqdm bar when ``progress``."""
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=B * nsteps, unit="step", desc="simulate", unit_scale=True)
    try:
        for _, steps in slices:
            if bar is not None:
                bar.update(B * steps)
    finally:
        if bar is not None:
            bar.close()


def simulate(x0, v0, control=None, *, kernel=None, dt: float = 0.05, t_end: float = 10.0,
             save_every: int = 1, store: str = "all", backend: str = "auto",
             progress: Optional[bool] = None, cost: bool = False) -> Result:
    """Integrate eq. (cuckersmale) with RK4 at fixed step ``dt`` up to ``t_end``.

    Every argument is checked, naming it, before any array is allocated or code
    compiled (``validate.model``, ``validate.run_options``, ``validate.state``); the
    integration itself is ``_slices``.

    Parameters
    ----------
    x0, v0 : array (N, d) or (B, N, d)
        Initial positions and velocities (float64), d = 1, 2 or 3, N >= 2.
    control : a control from :mod:`replication.engine.controls` (default Uncontrolled).
    kernel : a kernel from :mod:`replication.engine.kernels` (default CuckerSmale(1)).
    dt : step (time units), > 0.  ``t_end`` must be a multiple of it.
    save_every : save the state every this many steps (``t_end/dt`` must be a
        multiple of it).
    store : ``"all"`` keeps x and v at every saved step, ``"observables"`` only
        X, V and vbar (plus the final state), for long runs.
    backend : ``"auto"`` (compiled when available), ``"numba"`` or ``"numpy"``.
    progress : show a progress bar (default: only for long runs on a terminal).
    cost : also integrate the running costs ``V(t)``, ``(1/N) sum_i |u_i|^2`` and
        ``(1/N) sum_i |u_i|`` over [0, t_end] (``Result.cost``, a
        :class:`~replication.engine.cost.Cost`),
        inside the RK4 stages; ``u_i`` is the control's part of dv_i/dt.

    Runs in compiled slices of about :data:`~replication.engine.integrate.SLICE_SECONDS`
    (the same steps, the same bits), each waited for in short joins, so Ctrl-C raises
    ``KeyboardInterrupt`` within a tenth of a second, even inside one long step, and
    nothing is returned (``_interruptible``).

    No unstable run is returned (:mod:`~replication.engine.stability`): a control that
    declares its pull is refused, before anything runs, at a ``dt`` beyond RK4's
    stability limit ``dt (pull + a(0)) <= Z_STABLE``; for one that declares none, a run
    whose V at a saved step exceeds ``stability.GROWTH_LIMIT`` (1e12) times its start's
    mean squared velocity raises :class:`replication.engine.integrate.UnstableRunError`.

    Raises ``ValueError`` on bad input, at a ``dt`` beyond the stability limit (naming dt,
    the pull and the largest stable dt) or when the result would not fit in the
    available memory (giving both numbers), :class:`~replication.engine.integrate.HookError`
    (naming the kernel or control and the hook) when a hook raises, and
    :class:`NonFiniteStateError` (naming ``dt`` or the piece that returned NaN or inf) if
    the state blows up, or its subclass :class:`replication.engine.integrate.UnstableRunError` if V grows unbounded.
    """
    control = _controls.Uncontrolled() if control is None else control
    kernel = _kernels.CuckerSmale(1.0) if kernel is None else kernel
    _validate.model(control, kernel)
    dt, t_end, save_every, nsteps = _validate.run_options(dt, t_end, save_every, store=store,
                                                          backend=backend, cost=cost)
    stability.check_step(control, kernel, dt)
    x, v = _validate.state(x0, v0)
    batched = x.ndim == 3
    if not batched:
        x, v = x[None], v[None]
    B, N, d = x.shape
    if hasattr(control, "check_agents"):
        control.check_agents(N)
    codes = _compiled(kernel, control, cost=bool(cost))
    if backend == "numba" and codes is None:
        raise ValueError("backend='numba' needs a kernel with a compiled pair function and a "
                         "control with compiled hooks (not numpy callables such as Custom(fn), "
                         "delta_fn or a numpy psi); use backend='auto' or 'numpy'")
    if backend == "numpy":
        codes = None

    nsave = nsteps // save_every + 1
    keep = store == "all"
    outs = _outputs(B, N, d, nsave, keep, bool(getattr(control, "reads_kernel", False)))
    xs, vs, Xo, Vo, Mo = outs
    integrals = np.zeros((B, 3))
    if progress is None:
        progress = B * nsteps * N * N > 2e9 and sys.stderr.isatty()
    slices = _slices(kernel, control, codes, x, v, dt, nsave, save_every, outs, integrals,
                     keep, B * N * N)
    scale = stability.start_scale(v)
    _run(slices, B, nsteps, progress)

    t = np.arange(nsave) * (dt * save_every)
    check_growth(control, scale, Vo, t, dt)
    unbatch = (lambda a: a) if batched else (lambda a: a[0])
    return Result(t=t, x=unbatch(xs) if keep else None, v=unbatch(vs) if keep else None,
                  X=unbatch(Xo), V=unbatch(Vo), vbar=unbatch(Mo), x_final=unbatch(x),
                  v_final=unbatch(v), control=control, kernel=kernel, dt=dt,
                  save_every=save_every,
                  cost=Cost(*unbatch(integrals).T) if cost else None)
