"""``check_guarantees``: a seeded numerical audit of what a control declares.

The early labels of sweeps (``labels.py``) trust a control's
:class:`~replication.engine.controls.Guarantees`; a false declaration gives
proven-looking labels that integration contradicts.  Each declaration is
checked here at random and adversarial states (two groups far apart, a flock
inside the control's ball, one outlier, near consensus), from the numpy form
``control.u`` and the kernel, with the exact identities of the proof of Lemma
bigv_growth:

* ``dV/dt = (2/N) sum_i <dv_i/dt, v_i - vbar>`` for ``v_nonincreasing``
  (``dV/dt <= 0``) and ``decay_rate`` (``dV/dt <= -2 rate V``);
* ``d vbar/dt = (1/N) sum_i u_i`` for ``mean_conserved`` (``sum_i u_i = 0``);
* ``convex``: the necessary condition that the largest velocity difference does
  not grow, ``<a_i - a_j, v_i - v_j> <= 0`` for the pair realising it;
* ``chi_ball`` (Theorem th:HaHaKimExtended): with ``k(r) = a(r) + gamma chi_[0,R](r)``,
  ``dV/dt <= -2 k(D_x) V`` (``D_x`` the position diameter), at every state, or
  only where the flock fits in the ball (``D_x <= R``) when ``needs_inside``;
* ``decay_within`` (``Within(R, rate)``): ``dV/dt <= -2 rate V`` at the states with
  ``D_x <= R``;
* ``symmetric_pairs``: ``u_i = sum_j w_ij (v_j - v_i)`` with ``w_ij = w_ji``, so the
  Jacobian blocks ``du_i/dv_j`` (central differences, exact for such ``u``) are
  symmetric and ``sum_i u_i = 0``;
* ``pull``: ``-du_i/dv_i`` (each component, central differences) is at most ``pull``;
* ``finite``: at these finite states the control (and with it dV/dt) is finite: a hook
  returning NaN would pass every comparison above, so it fails here.

Given ``dt``, the audit also takes one RK4 step (the numpy reference) from each state
and checks what the early labels use at that step (``labels.py``, "Discrete time"): V
does not grow (``v_nonincreasing``), shrinks at least by ``R(-dt rate)^2``
(``decay_rate``) or by ``R(-dt k)^2``, ``k`` at the larger position diameter of the
two states (``chi_ball``), from states with ``D_x + dt sqrt(2 N V) <= R`` (every stage
inside every ball) V shrinks by ``R(-dt rate)^2`` and no pair moves by more than
``dt Q(-dt rate) sqrt(2 N V)`` (``decay_within``, ``labels.py``, "Inside every ball"),
the velocity diameter does not grow (``convex``), vbar does
not move (``mean_conserved``), and the new state is finite.

A pass is evidence at these states, not a proof; a failure is a counterexample,
reported with the state.  :func:`audit_once` caches verdicts per process and on
disk under a key of the control, the kernel and the code that defines them.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import model as _model, kernels as _kernels
from .controls import Control, Guarantees

__all__ = ["check_guarantees", "Audit", "Violation", "GuaranteeError", "audit_once"]

GUARANTEES = ("convex", "v_nonincreasing", "mean_conserved", "decay_rate", "chi_ball",
              "decay_within", "symmetric_pairs", "pull")
#: the order of the failures reported: a non-finite control first (it breaks every check)
REPORTED = ("finite",) + GUARANTEES
#: kinds of states audited, cycled through
KINDS = ("random", "two groups", "inside ball", "outlier", "near consensus")


class GuaranteeError(ValueError):
    """A control declares a guarantee that fails at some state (the message gives it)."""


@dataclass(frozen=True)
class Violation:
    """A declared guarantee that fails at the state ``x``, ``v`` (N, d):
    ``measured`` exceeds ``bound`` (the quantity is named in ``what``)."""

    guarantee: str
    kind: str
    x: np.ndarray
    v: np.ndarray
    what: str
    measured: float
    bound: float

    def __str__(self) -> str:
        N, d = self.x.shape
        fmt = lambda a: np.array2string(a, precision=4, separator=",").replace("\n", "")  # noqa: E731
        return (f"{self.guarantee} fails at a {self.kind} state (N={N}, d={d}): {self.what} "
                f"= {self.measured:.6g} > {self.bound:.6g} at x = {fmt(self.x)}, v = {fmt(self.v)}")


@dataclass(frozen=True)
class Audit:
    """The verdict of :func:`check_guarantees`: which declarations were checked, at how
    many states, and the first violation of each one that failed."""

    control: str
    checked: tuple
    states: int
    violations: tuple

    @property
    def ok(self) -> bool:
        return not self.violations

    def raise_if_failed(self) -> None:
        """Raise :class:`GuaranteeError` naming the first failed guarantee and its state."""
        if self.violations:
            raise GuaranteeError(f"{self.control} declares guarantees that do not hold, so "
                                 f"its early labels would be wrong: {self.violations[0]}")


def _state(rng, kind, N, d, ball_R):
    e = rng.normal(size=d)
    e /= np.linalg.norm(e)
    if kind == "random":
        x = rng.uniform(-1, 1, (N, d)) * 10 ** rng.uniform(-1.5, 1)
        v = rng.uniform(-1, 1, (N, d)) * 10 ** rng.uniform(-2, 0.5)
    elif kind == "two groups":
        side = (np.arange(N) >= rng.integers(1, N))[:, None]
        x = side * 10 ** rng.uniform(0.3, 1.7) * e + 0.3 * rng.uniform(-1, 1, (N, d))
        v = side * rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-1, 0.3) * e \
            + 0.1 * rng.normal(size=(N, d))
    elif kind == "inside ball":
        # a flock whose position diameter is below the ball radius (or small without one)
        R = ball_R if ball_R is not None and 0 < ball_R < math.inf else 1.0
        x = rng.normal(size=(N, d))
        x *= 0.999 * R * rng.uniform(0.2, 1.0) / max(_diam(x), 1e-300)
        v = rng.normal(size=(N, d)) * 10 ** rng.uniform(-2, 0)
    elif kind == "outlier":
        x = 0.1 * rng.normal(size=(N, d))
        v = 0.1 * rng.normal(size=(N, d))
        x[-1] += 10 ** rng.uniform(0, 1.5) * e
        v[-1] += rng.uniform(0.5, 2) * e
    else:  # near consensus
        x = rng.normal(size=(N, d))
        v = np.ones((N, d)) + 1e-4 * rng.normal(size=(N, d))
    return x, v


def _diam(a) -> float:
    diff = a[:, None, :] - a[None, :, :]
    return float(np.sqrt((diff ** 2).sum(-1).max()))


def _u(control, kernel, x, v):
    return _model.control_term(kernel, control, x[None], v[None])[0]


def _violations(control, kernel, g: Guarantees, x, v, kind, dt=None):
    """The declared guarantees that fail at (x, v), as Violations (and at one RK4 step
    of size ``dt`` from it, when given)."""
    N = x.shape[0]
    r = _model.distances(x[None])
    u = _model.control_term(kernel, control, x[None], v[None], r)[0]
    acc = _model.alignment(kernel, x[None], v[None], r)[0] + u
    vperp = v - v.mean(axis=0)
    V = float((vperp ** 2).sum()) / N
    dV = 2.0 / N * float((acc * vperp).sum())
    # round-off of the sums above, relative to their terms
    tol = 1e-9 * (1e-300 + float(np.abs(acc).max() * np.abs(vperp).max()) + V)
    out = []

    def fail(name, what, measured, bound):
        out.append(Violation(name, kind, x.copy(), v.copy(), what, float(measured), float(bound)))

    if not np.all(np.isfinite(acc)):
        fail("finite", "max |u_i| (NaN or inf at a finite state)", np.abs(u).max(), np.inf)
        return out
    if g.mean_conserved or g.symmetric_pairs:
        s = float(np.abs(u.sum(axis=0)).max())
        if s > 1e-9 * (1e-300 + float(np.abs(u).max())) * N:
            fail("mean_conserved" if g.mean_conserved else "symmetric_pairs",
                 "|sum_i u_i|", s, 0.0)
    if g.v_nonincreasing and dV > tol:
        fail("v_nonincreasing", "dV/dt", dV, 0.0)
    rate = g.rate(N)
    if rate is not None and dV > -2.0 * rate * V + tol:
        fail("decay_rate", "dV/dt", dV, -2.0 * rate * V)
    if g.convex:
        diff = v[:, None, :] - v[None, :, :]
        i, j = np.unravel_index(np.argmax((diff ** 2).sum(-1)), (N, N))
        grow = float((acc[i] - acc[j]) @ (v[i] - v[j]))
        if grow > tol:
            fail("convex", "d/dt |v_i - v_j|^2 / 2 of the widest pair", grow, 0.0)
    if g.chi_ball is not None:
        gamma, R, inside = g.chi_ball
        Dx = _diam(x)
        if Dx <= R or not inside:
            k = float(kernel(np.array(Dx))) + (gamma if Dx <= R else 0.0)
            if dV > -2.0 * k * V + tol:
                fail("chi_ball", "dV/dt", dV, -2.0 * k * V)
    if g.decay_within is not None and _diam(x) <= g.decay_within.R:
        bound = -2.0 * g.decay_within.rate * V
        if dV > bound + tol:
            fail("decay_within", "dV/dt with the flock inside the ball", dV, bound)
    if g.symmetric_pairs and not out:
        h = 1e-6 * (1.0 + float(np.abs(v).max()))
        d = x.shape[1]
        J = np.zeros((N, d, N, d))
        for j in range(N):
            for c in range(d):
                vp, vm = v.copy(), v.copy()
                vp[j, c] += h
                vm[j, c] -= h
                J[:, :, j, c] = (_u(control, kernel, x, vp)
                                 - _u(control, kernel, x, vm)) / (2 * h)
        asym = float(np.abs(J - J.transpose(2, 3, 0, 1)).max())
        if asym > 1e-6 * (1.0 + float(np.abs(J).max())):
            fail("symmetric_pairs", "max |du_i/dv_j - du_j/dv_i|", asym, 0.0)
    if g.pull is not None:
        pull = _pull(control, kernel, x, v)
        if pull > g.pull + 1e-6 * (1.0 + g.pull):
            fail("pull", "max_i -du_i/dv_i", pull, g.pull)
    if dt is not None:
        out += _step_violations(control, kernel, g, x, v, kind, dt)
    return out


def _pull(control, kernel, x, v) -> float:
    """``max_i -du_i/dv_i`` over agents and components (central differences, exact for
    a ``u`` linear in v).  A control that switches (the farthest agent, ties at N = 2)
    jumps inside the difference: its quotient doubles when the step is halved, and such
    a component is skipped (a derivative gives the same quotient at both steps)."""
    h = 1e-6 * (1.0 + float(np.abs(v).max()))
    best = -math.inf
    for i in range(x.shape[0]):
        for c in range(x.shape[1]):
            q = []
            for step in (h, h / 2):
                vp, vm = v.copy(), v.copy()
                vp[i, c] += step
                vm[i, c] -= step
                q.append(-(_u(control, kernel, x, vp)[i, c] - _u(control, kernel, x, vm)[i, c])
                          / (2 * step))
            if abs(q[0] - q[1]) <= 1e-4 * (1.0 + abs(q[0])):
                best = max(best, q[0], q[1])
    return best


def _step_violations(control, kernel, g: Guarantees, x, v, kind, dt):
    """The declared guarantees that one RK4 step of size ``dt`` from (x, v) breaks, in the
    discrete form the early labels use (module docstring), as Violations."""
    from .integrate import _rk4_numpy
    from .labels import rk4_factor
    N = x.shape[0]
    x1, v1, _ = _rk4_numpy(kernel, control, x[None], v[None], dt)
    x1, v1 = x1[0], v1[0]
    out = []

    def fail(name, what, measured, bound):
        out.append(Violation(name, f"{kind} (one RK4 step, dt = {dt:g})", x.copy(), v.copy(),
                             what, float(measured), float(bound)))

    if not (np.all(np.isfinite(x1)) and np.all(np.isfinite(v1))):
        fail("finite", "max |v| after the step", np.abs(v1).max(), np.inf)
        return out
    V0 = float(((v - v.mean(axis=0)) ** 2).sum()) / N
    V1 = float(((v1 - v1.mean(axis=0)) ** 2).sum()) / N
    tol = 1e-9 * (1e-300 + V0 + float(np.abs(v).max()) ** 2 * 1e-3)
    if g.v_nonincreasing and V1 > V0 + tol:
        fail("v_nonincreasing", "V after / before the step", V1 / V0, 1.0)
    rate = g.rate(N)
    # a mode of that rate shrinks by R(-dt rate)^2; beyond RK4's stability limit, where
    # R > 1, a decay claim still forbids growth
    shrink = lambda r: min(float(rk4_factor(dt * r)) ** 2, 1.0)  # noqa: E731
    if rate is not None and V1 > V0 * shrink(rate) + tol:
        fail("decay_rate", "V after / before the step", V1 / V0, shrink(rate))
    if g.convex and _diam(v1) > _diam(v) * (1 + 1e-9) + 1e-300:
        fail("convex", "velocity diameter after the step", _diam(v1), _diam(v))
    if g.mean_conserved:
        moved = float(np.abs(v1.mean(axis=0) - v.mean(axis=0)).max())
        if moved > 1e-9 * (1e-300 + float(np.abs(v).max())):
            fail("mean_conserved", "|vbar after - vbar before|", moved, 0.0)
    if g.chi_ball is not None:
        gamma, R, inside = g.chi_ball
        Dx = max(_diam(x), _diam(x1))
        if Dx <= R or not inside:
            k = float(kernel(np.array(Dx))) + (gamma if Dx <= R else 0.0)
            if V1 > V0 * shrink(k) + tol:
                fail("chi_ball", "V after / before the step", V1 / V0, shrink(k))
    if g.decay_within is not None:
        _within_step(g.decay_within, x, x1, V0, V1, tol, dt, fail)
    return out


def _within_step(within, x, x1, V0, V1, tol, dt, fail):
    """``decay_within`` at one RK4 step from a state whose stages stay inside the ball
    (``D_x + dt sqrt(2 N V) <= R``): the two per-step bounds of ``labels.py`` ("Inside
    every ball"), failures reported through ``fail``."""
    from .labels import rk4_drift, rk4_factor
    R, rate = within
    reach = dt * math.sqrt(2.0 * x.shape[0] * V0)
    if not (_diam(x) + reach <= R and dt * rate <= 1.0):   # where the label uses them
        return
    shrink = float(rk4_factor(dt * rate)) ** 2
    if V1 > V0 * shrink + tol:
        fail("decay_within", "V after / before the step, inside the ball", V1 / V0, shrink)
    move, drift = _diam(x1 - x), float(rk4_drift(dt * rate)) * reach
    if move > drift * (1 + 1e-9) + 1e-300:
        fail("decay_within", "largest change of a distance x_i - x_j in the step", move, drift)


def _instance(name: str, value, base, where: str):
    """``value`` if it is an instance of ``base``; a ``ValueError`` naming ``name``
    otherwise: a class given without calling it, or the wrong kind of object (a
    control given as the kernel)."""
    if isinstance(value, base):
        return value
    if isinstance(value, type) and issubclass(value, base):
        raise ValueError(f"{name} must be an instance, got the class {value.__name__} "
                         f"itself: call it, e.g. {value.__name__}(...)")
    raise ValueError(f"{name} must be a {base.__name__.lower()} from {where} (an instance "
                     f"of a {base.__name__} subclass), got {type(value).__name__}: {value!r}")


def check_guarantees(control, kernel=None, *, seed: int = 0, states: int = 120,
                     dt: Optional[float] = None) -> Audit:
    """Audit every guarantee ``control`` declares (module docstring) at ``states`` seeded
    states, N from 2 to 7 and d from 1 to 3, with ``kernel`` (default CuckerSmale(1)),
    and, given ``dt``, one RK4 step of that size from each state.

    Returns an :class:`~replication.engine.audit.Audit`; ``audit.raise_if_failed()`` raises
    :class:`~replication.engine.audit.GuaranteeError` naming the failed guarantee and the
    state that broke it.
    A hook that raises (``--param k=0`` dividing by ``k``) is a
    :class:`~replication.engine.integrate.HookError` naming the hook and the parameters,
    as in :func:`~replication.engine.integrate.simulate`; a control or kernel that is
    not an instance (a class, or a control given as the kernel) is a ``ValueError``, and
    so is a claim that is not a number >= 0 (``decay_rate=nan``, or a rate function
    returning NaN for some N): ``Guarantees`` refuses it, naming the field.
    """
    from . import validate as _validate
    control = _instance("control", control, Control, "replication.controls")
    kernel = _kernels.CuckerSmale(1.0) if kernel is None else \
        _instance("kernel", kernel, _kernels.Kernel, "replication.kernels")
    seed = _validate.integer("seed", seed, low=0)
    states = _validate.integer("states", states, low=1)
    if dt is not None:
        dt = _validate.number("dt", dt, low=0.0, low_open=True)
    g = Guarantees.of(control)
    checked = tuple(n for n in GUARANTEES if getattr(g, n) is not None and getattr(g, n) is not False)
    name = control.describe().get("name", type(control).__name__)
    if not checked:
        return Audit(name, (), 0, ())
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    n_min = max(2, int(getattr(control, "leader", 0)) + 1)
    for N in range(n_min, n_min + 6):  # a rate function's NaN or negative claim: refused
        g.rate(N)                       # here, as Guarantees refuses such a number
    ball_R = g.chi_ball.R if g.chi_ball is not None else (
        g.decay_within.R if g.decay_within is not None else None)
    found = {}
    with np.errstate(all="ignore"):
        for s in range(states):
            kind = KINDS[s % len(KINDS)]
            N = int(rng.integers(n_min, n_min + 6))
            d = int(rng.integers(1, 4))
            x, v = _state(rng, kind, N, d, ball_R)
            try:
                bad = _violations(control, kernel, g, x, v, kind, dt)
            except Exception as e:  # noqa: BLE001 - a user's hook may raise anything
                # the HookError simulate raises, naming the hook, its exception, parameters
                from .integrate import _raise_hook_error
                _raise_hook_error(kernel, control, x[None], v[None], e)
            for b in bad:
                found.setdefault(b.guarantee, b)
    return Audit(name, checked, states, tuple(found[n] for n in REPORTED if n in found))


_memo: dict = {}


def _key(control, kernel, seed, states, dt) -> Optional[str]:
    """The cache key of a verdict (:func:`~replication.engine.keys.numbers_key`): the control and kernel, the
    audit's settings, and the code of all that runs (their modules and this audit,
    transitively, as loaded); None for code without a source file (a notebook, an
    ``exec``) or changed on disk since it was imported."""
    from . import keys
    params = {"control": control.describe(), "kernel": kernel.describe(),
              "classes": [type(control).__qualname__, type(kernel).__qualname__],
              "seed": seed, "states": states, "dt": dt}
    try:
        return keys.numbers_key(params, __name__, control, kernel, vouch=True)
    except keys.NoKeyError:
        return None


def _cache_file(key: str):
    """Where the verdict of ``key`` is kept, or None without a writable cache folder."""
    from .cache import writable
    folder = writable()
    return None if folder is None else os.path.join(folder, "audit", f"{key}.json")


def audit_once(control, kernel, *, seed: int = 0, states: int = 120,
               dt: Optional[float] = None) -> Audit:
    """:func:`check_guarantees`, with passing verdicts cached under ``_key`` (a
    failure is recomputed, so its message always carries the state)."""
    key = _key(control, kernel, seed, states, dt)
    if key is not None and key in _memo:
        return _memo[key]
    path = None if key is None else _cache_file(key)
    if path is not None:
        try:
            with open(path) as f:
                got = json.load(f)
            if got.get("ok") is True:
                audit = Audit(got["control"], tuple(got["checked"]), got["states"], ())
                _memo[key] = audit
                return audit
        except (OSError, ValueError, KeyError, TypeError):
            pass
    audit = check_guarantees(control, kernel, seed=seed, states=states, dt=dt)
    if key is not None and audit.ok:
        _memo[key] = audit
    if path is not None and audit.ok:
        try:
            from .files import write_json
            os.makedirs(os.path.dirname(path), exist_ok=True)
            write_json(path, {"ok": True, "control": audit.control,
                              "checked": list(audit.checked), "states": audit.states})
        except (OSError, ValueError):
            pass  # a cache that cannot be written only costs the audit again
    return audit
