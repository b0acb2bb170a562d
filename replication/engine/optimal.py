"""Open-loop optimal control of eq. (cuckersmale), discretise-then-optimise.

The cost (issue 17) is ``J = int_0^T [V(t) + nu L(u(t))] dt`` with
``L = (1/N) sum_i |u_i|^2`` (``cost="quadratic"``) or ``L = (1/N) sum_i |u_i|``
(``cost="sparse"``, the group-l1 penalty of CFPT's "sparse is better").  The
running cost is integrated by the same RK4 as the state (augmented state,
``adjoint_kernels``), so the discrete ``J`` is an exact function of the
discrete controls and the discrete adjoint gives its exact gradient.

Control grid
------------
``grid="step"``: ``u[n, i]`` is constant on ``[t_n, t_{n+1})`` (the issue's
setting), the array has shape ``(K, N, d)``.  ``grid="stage"``: one value per
RK4 stage, shape ``(K, 4, N, d)``; stages 2 and 3 share the time
``t_n + h/2`` but are separate unknowns.  Why both: a feedback's realised
control is evaluated at the stage states, so it is exactly representable only
on the stage grid; there :func:`realised` reproduces the feedback's discrete
run to round-off, its ``J`` is the feedback's ``J``, and since every solver
below is monotone, the optimum started from it satisfies ``J_opt <= J_feedback``
exactly.  On the step grid the start (the feedback sampled at the step starts
of its own trajectory, a sample-and-hold control) has a ``J`` that differs from
the feedback's by the O(h) hold error, so ``J_opt <= J_feedback`` holds only up
to that; the experiment uses the stage grid for this reason.  The control part
of the stage grid is weighted ``h b_s`` (RK4 weights ``b = (1, 2, 2, 1)/6``).

Solvers (all monotone: the returned ``history`` never increases)
-----------------------------------------------------------------
* quadratic, no bound: L-BFGS (:mod:`~replication.engine.lbfgs`, fixed-order arithmetic), in the variables
  ``sqrt(w) u`` (``w`` the quadrature weight of each value) so the metric is the
  L2(0, T) one and the iteration count does not grow as ``h -> 0``;
* quadratic with ``|u_i| <= M``: projected gradient onto the Euclidean ball of
  each agent, step and stage (L-BFGS-B's box bounds would bound each component,
  a different set), Barzilai-Borwein steps with Armijo backtracking;
* sparse: proximal gradient (ISTA) with the same steps: group soft-thresholding
  of each ``u_{n,s,i}`` then projection onto the ball of radius M (the prox of
  ``l1 + ball indicator``, both radial).  Backtracking accepts a step only if
  the composite cost decreases, so ``J`` never increases.

Every inner product and sum of the solvers is :mod:`~replication.engine.portable`'s fixed-order one
and the compiled sweeps add in a fixed order, so a solve gives the same bits on
every CPU (no BLAS, no SIMD-dispatched libm call for delta in {0, 1}).

Cost of one gradient (issue 17's target: at most 3 forward runs, on both grids)
-------------------------------------------------------------------------------
:func:`smooth_gradient` is one compiled forward that keeps the stage states and one
compiled backward sweep; the penalty, its gradient and the agent-major control are
handled inside them, so nothing else scales with the ``K S N d`` control values.
Per ordered pair and stage the forward's loop (``adjoint_kernels.accel``, the same
loop as the integrator's) does 12 additions and multiplications and one division;
the backward's (``adjoint_kernels.vjp``) the same division and 23, so the gradient
costs at most about ``1 + 23/12 = 2.9`` forward runs where the pair loops dominate
(N of about 100 and up; the shared division makes it less: at N = 100, 2.5 to 2.6
``simulate`` runs measured for d = 2, 2.7 to 3.0 for d = 3), and less at small N,
where the integrator's per-step overhead counts.
``make bench`` (section adjoint) measures it against ``simulate`` and against
:func:`evaluate`, on both grids.

Kernel: :class:`~replication.engine.kernels.CuckerSmale` only (``da/ds`` in
closed form); other kernels raise ``ValueError``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import adjoint_kernels as _ak, kernels as _kernels, lbfgs as _lbfgs_mod, \
    model as _model, validate as _validate
from .portable import dot as _dot

#: an agent counts as controlled when |u_i| exceeds this (speed/time units); the
#: prox sets the others to exactly 0, feedbacks' zeros are exact too
CONTROLLED = 1e-8
_B = np.array(_ak._B)
_A = np.array(_ak._A)


@dataclass(frozen=True)
class Problem:
    """The discrete optimal-control problem on ``[0, t_end]``.

    nu     control price (> 0), dimension of V over that of L;
    t_end  horizon (time units), a whole multiple of ``dt`` (> 0);
    cost   ``"quadratic"`` or ``"sparse"``; grid ``"step"`` or ``"stage"``;
    M      optional bound on each ``|u_i|`` (speed/time), None: unbounded;
    kernel a CuckerSmale kernel (default delta = 1, the paper's numerics);
    inv_n  interaction normalisation (default None: 1/N of the arrays; a sub-flock
           seen by one agent of a larger flock passes the flock's 1/N).
    """

    nu: float
    t_end: float
    dt: float = 0.05
    cost: str = "quadratic"
    grid: str = "step"
    M: Optional[float] = None
    kernel: object = field(default_factory=lambda: _kernels.CuckerSmale(1.0))
    inv_n: Optional[float] = None

    def __post_init__(self):
        object.__setattr__(self, "nu", _validate.number("nu", self.nu, low=0.0, low_open=True))
        object.__setattr__(self, "dt", _validate.number("dt", self.dt, low=0.0, low_open=True))
        object.__setattr__(self, "t_end", _validate.number("t_end", self.t_end, low=0.0,
                                                            low_open=True))
        if self.cost not in ("quadratic", "sparse"):
            raise ValueError(f"cost must be 'quadratic' or 'sparse', got {self.cost!r}")
        if self.grid not in ("step", "stage"):
            raise ValueError(f"grid must be 'step' or 'stage', got {self.grid!r}")
        if self.M is not None:
            object.__setattr__(self, "M", _validate.number("M", self.M, low=0.0, low_open=True))
        if self.inv_n is not None:
            object.__setattr__(self, "inv_n", _validate.number("inv_n", self.inv_n, low=0.0,
                                                                low_open=True))
        if not isinstance(self.kernel, _kernels.CuckerSmale):
            raise ValueError("kernel must be a CuckerSmale kernel (the adjoint needs da/dr^2 "
                             f"in closed form), got {self.kernel!r}")
        steps = _validate.steps(self.dt, self.t_end)
        if abs(steps * self.dt - self.t_end) > 1e-9 * self.t_end:
            raise ValueError(f"t_end must be a whole multiple of dt, got t_end={self.t_end}, "
                             f"dt={self.dt}")

    @property
    def steps(self) -> int:
        return _validate.steps(self.dt, self.t_end)

    @property
    def stages(self) -> int:
        """Control values per step: 1 (step grid) or 4 (stage grid)."""
        return 4 if self.grid == "stage" else 1

    def shape(self, N: int, d: int) -> tuple:
        """Shape of a control array for N agents in d dimensions."""
        return (self.steps, N, d) if self.grid == "step" else (self.steps, 4, N, d)

    def weights(self) -> np.ndarray:
        """Quadrature weight (time units) of each control value: ``h`` per step, or
        ``h b_s`` per stage; shape ``(1 or 4,)``."""
        return np.array([self.dt]) if self.grid == "step" else self.dt * _B

    def zeros(self, N: int, d: int) -> np.ndarray:
        return np.zeros(self.shape(N, d))


@dataclass(frozen=True)
class Trajectory:
    """A discrete run under a given control.  ``x``, ``v`` (K + 1, N, d) at the step
    times ``t``; ``V`` (K + 1,); the three cost integrals ``JV = int V``,
    ``u2 = int (1/N) sum |u_i|^2``, ``u1 = int (1/N) sum |u_i|`` (RK4 quadrature,
    exact for the piecewise-constant control) and ``J`` for the problem's cost."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    V: np.ndarray
    JV: float
    u2: float
    u1: float
    J: float


def _inv_n(problem: Problem, N: int) -> float:
    return 1.0 / N if problem.inv_n is None else problem.inv_n


def _check(problem: Problem, x0, v0, u) -> tuple:
    x0, v0 = _validate.state(x0, v0)
    if x0.ndim != 2:
        raise ValueError(f"x0, v0 must have shape (N, d) (one run), got {x0.shape}")
    u = np.asarray(u, dtype=float)
    want = problem.shape(*x0.shape)
    if u.shape != want:
        raise ValueError(f"u must have shape {want} for this problem, got {u.shape}")
    if not np.all(np.isfinite(u)):
        raise ValueError("u must be finite")
    return np.ascontiguousarray(x0), np.ascontiguousarray(v0), u


def _as4(problem: Problem, u: np.ndarray) -> np.ndarray:
    """u as (K, S, N, d), S = 1 or 4 (a view)."""
    return u[:, None] if problem.grid == "step" else u


def penalties(problem: Problem, u) -> tuple:
    """``(u2, u1)``: the quadratures of ``(1/N) sum |u_i|^2`` and ``(1/N) sum |u_i|``
    (compiled, in a fixed order: ``adjoint_kernels.penalties``)."""
    return _penalties4(problem, _as4(problem, np.asarray(u, dtype=float)))


def _squares(u4: np.ndarray) -> np.ndarray:
    """``|u_{n,s,i}|^2`` (K, S, N), component by component (elementwise, so the same
    bits on every CPU)."""
    out = u4[..., 0] * u4[..., 0]
    for k in range(1, u4.shape[-1]):
        out = out + u4[..., k] * u4[..., k]
    return out


def _penalties4(problem: Problem, u4: np.ndarray, roots: bool = True) -> tuple:
    return _ak.penalties(np.ascontiguousarray(u4), problem.weights(), roots)


def _forward(problem, x0, v0, u4, keep_stages):
    """The compiled forward (``adjoint_kernels``); returns (int V, stage states
    (K, 4, 2, d, N) or empty, states (K + 1, 2, N, d), V_n)."""
    K, N, d = problem.steps, x0.shape[0], x0.shape[1]
    stages = np.empty((K, 4, 2, d, N) if keep_stages else (0, 4, 2, d, N))
    states, Vs = np.empty((K + 1, 2, d, N)), np.empty(K + 1)
    JV = _ak.forward(x0, v0, np.ascontiguousarray(u4), problem.dt, problem.kernel.delta,
                     _inv_n(problem, N), stages, states, Vs, (0,) * d)
    if not np.isfinite(JV) or not np.all(np.isfinite(states)):
        raise FloatingPointError(f"the state became non-finite; reduce dt (= {problem.dt:g}) "
                                 "or the control")
    return JV, stages, states.transpose(0, 1, 3, 2), Vs


def evaluate(problem: Problem, x0, v0, u) -> Trajectory:
    """The discrete run from ``(x0, v0)`` under control ``u`` and its cost parts."""
    x0, v0, u = _check(problem, x0, v0, u)
    JV, _, states, Vs = _forward(problem, x0, v0, _as4(problem, u), False)
    u2, u1 = penalties(problem, u)
    J = JV + problem.nu * (u2 if problem.cost == "quadratic" else u1)
    return Trajectory(t=np.arange(problem.steps + 1) * problem.dt, x=states[:, 0],
                      v=states[:, 1], V=Vs, JV=JV, u2=u2, u1=u1, J=float(J))


def smooth_gradient(problem: Problem, x0, v0, u) -> tuple:
    """``(F, dF/du)`` of the smooth part ``F``: ``int V`` plus, for the quadratic cost,
    ``nu u2``.  The gradient is the exact discrete adjoint (``adjoint_kernels``)."""
    x0, v0, u = _check(problem, x0, v0, u)
    u4 = _as4(problem, u)
    F, stages = _smooth_value(problem, x0, v0, u4)
    return F, _smooth_grad(problem, u4, stages).reshape(u.shape)


def _smooth_value(problem, x0, v0, u4):
    """(F, the stage states its gradient needs): the forward sweep only."""
    F, stages, _, _ = _forward(problem, x0, v0, u4, True)
    if problem.cost == "quadratic":
        F += problem.nu * _penalties4(problem, u4, roots=False)[0]
    return F, stages


def _smooth_grad(problem, u4, stages):
    """dF/du4 from the stage states of :func:`_smooth_value`: the backward sweep, with
    the quadratic penalty's gradient ``2 nu (w_s / N) u`` added in it."""
    N, d = u4.shape[2:]
    pen = 2.0 * problem.nu * (problem.weights() / N) if problem.cost == "quadratic" else \
        np.zeros(u4.shape[1])
    grad = np.empty(u4.shape)
    _ak.backward(stages, np.ascontiguousarray(u4), pen, problem.dt, problem.kernel.delta,
                 _inv_n(problem, N), grad, (0,) * d)
    return grad


def realised(problem: Problem, x0, v0, control) -> np.ndarray:
    """The control a feedback ``control`` (with ``u(x, v, r)``) applies along its own RK4
    run from ``(x0, v0)`` (the run :func:`~replication.engine.integrate.simulate` makes),
    on the problem's grid: the four stage values (stage grid, exact), or the value at
    each step's start (step grid, sample-and-hold).  Batched: ``x0`` (B, N, d) gives
    (B, *shape)."""
    x, v = _validate.state(x0, v0)
    single = x.ndim == 2
    x, v = (x[None], v[None]) if single else (x, v)
    kernel, h = problem.kernel, problem.dt
    out = np.empty((x.shape[0], problem.steps, 4) + x.shape[1:])
    for n in range(problem.steps):
        xs, vs, kx, kv = x, v, None, None
        sx, sv = np.zeros_like(x), np.zeros_like(v)
        for s in range(4):
            if s:
                xs, vs = x + h * _A[s] * kx, v + h * _A[s] * kv
            r = _model.distances(xs)
            out[:, n, s] = _model.control_term(kernel, control, xs, vs, r)
            kx, kv = vs, _model.alignment(kernel, xs, vs, r) + out[:, n, s]
            sx, sv = sx + _B[s] * kx, sv + _B[s] * kv
        x, v = x + h * sx, v + h * sv
    if problem.grid == "step":
        out = out[:, :, 0]
    return out[0] if single else out


def controlled(problem: Problem, u, threshold: float = CONTROLLED) -> np.ndarray:
    """Boolean (K, N): agent i controlled during step n (``|u_i| > threshold`` at
    any of the step's stages)."""
    u4 = _as4(problem, np.asarray(u, dtype=float))
    return (np.sqrt(_squares(u4)) > threshold).any(axis=1)


@dataclass(frozen=True)
class Solution:
    """Output of :func:`solve`: the control ``u``, its :class:`Trajectory`, ``history``
    (the cost after every accepted iteration, ``history[0]`` the start's; never
    increasing), ``iterations`` and ``converged`` (the stopping test was met)."""

    u: np.ndarray
    trajectory: Trajectory
    history: np.ndarray
    iterations: int
    converged: bool

    @property
    def J(self) -> float:
        return self.trajectory.J


def _composite(problem, x0, v0, u4):
    """(smooth part F, composite J, stage states) at u4: the forward sweep only, so a
    rejected backtracking trial costs no backward sweep."""
    F, stages = _smooth_value(problem, x0, v0, u4)
    J = F + (problem.nu * _penalties4(problem, u4)[1] if problem.cost == "sparse" else 0.0)
    return F, J, stages


def _metric_grad(problem, u4, stages):
    """The gradient of F in the L2(0, T) metric of the quadrature weights."""
    return _smooth_grad(problem, u4, stages) / problem.weights()[None, :, None, None]


def _ball(problem, u4, radius):
    """Project every ``u_{n,s,i}`` onto the ball of ``radius`` (in place safe copy)."""
    if radius is None:
        return u4
    norm = np.sqrt(_squares(u4))[..., None]
    return u4 * np.minimum(1.0, radius / np.maximum(norm, 1e-300))


#: relative slack of the bound check: the projection ``u M / |u|`` rounds |u| to M
#: within a few ulps
_BOUND_SLACK = 1e-12


def _assert_feasible(problem, u):
    """Raise if a control a solver returns leaves the ball |u_i| <= M (a bug, never
    an input error: every solver projects its start and its iterates)."""
    if problem.M is None:
        return
    u4 = _as4(problem, u)
    worst = float(np.sqrt(_squares(u4)).max(initial=0.0))
    if not worst <= problem.M * (1.0 + _BOUND_SLACK):
        raise RuntimeError(f"internal error: the solver returned max |u_i| = {worst:.6g} "
                           f"above M = {problem.M:g}")


def _prox(problem, u4, step):
    """Prox of ``step`` times the nonsmooth part in the metric of the weights: group
    soft-thresholding (sparse cost) by ``step nu / N``, then the ball of radius M."""
    if problem.cost == "sparse":
        tau = step * problem.nu / u4.shape[2]
        norm = np.sqrt(_squares(u4))[..., None]
        u4 = u4 * np.maximum(0.0, 1.0 - tau / np.maximum(norm, 1e-300))
    return _ball(problem, u4, problem.M)


def _lbfgs(problem, x0, v0, u, iterations, tol):
    """Unbounded quadratic cost: L-BFGS in the variables ``z = sqrt(w) u``."""
    u4 = _as4(problem, u)
    w = np.sqrt(np.broadcast_to(problem.weights()[None, :, None, None], u4.shape))
    w = w.reshape(u.shape)

    def fun(z):
        F, g = smooth_gradient(problem, x0, v0, (z / w.ravel()).reshape(u.shape))
        return F, (g / w).ravel()

    z, history, converged = _lbfgs_mod.minimize(fun, (u * w).ravel(), iterations=iterations,
                                                gtol=tol)
    return (z / w.ravel()).reshape(u.shape), history, converged


def _proximal(problem, x0, v0, u, iterations, tol):
    """Monotone proximal gradient with Barzilai-Borwein steps and backtracking in the
    metric of the quadrature weights (mesh independent)."""
    w = problem.weights()[None, :, None, None]
    u4 = _prox(problem, _as4(problem, u).copy(), 0.0)
    F, J, stages = _composite(problem, x0, v0, u4)
    g4 = _metric_grad(problem, u4, stages)
    step, history, converged = 1.0, [], False
    for _ in range(iterations):
        while True:
            trial = _prox(problem, u4 - step * g4, step)
            d = trial - u4
            dd = _dot(w * d, d)
            Ft, Jt, stages = _composite(problem, x0, v0, trial)
            # the standard ISTA backtracking test (F below its quadratic model) makes
            # the composite cost decrease; the second test makes it explicit
            if Ft <= F + _dot(w * g4, d) + dd / (2.0 * step) and Jt <= J:
                break
            step *= 0.5
            if step < 1e-14:
                return u4.reshape(u.shape), history, True
        gt4 = _metric_grad(problem, trial, stages)  # accepted: now its gradient
        sy = _dot(w * d, gt4 - g4)
        u4, g4, F, J = trial, gt4, Ft, Jt
        history.append(J)
        if np.sqrt(dd) / step <= tol:
            converged = True
            break
        step = dd / sy if sy > 0 else 2.0 * step  # BB1 step for the next iteration
    return u4.reshape(u.shape), history, converged


def solve(problem: Problem, x0, v0, start=None, *, iterations: int = 200,
          tol: float = 1e-8) -> Solution:
    """Minimise the problem's J from ``(x0, v0)``.

    ``start``: None (u = 0), a control array of the problem's shape, or a feedback
    control (its :func:`realised` control on the problem's grid); with a bound M the
    start is first projected onto every ball ``|u_i| <= M`` (``history[0]`` is the
    projected start's J) and the result is checked to lie in them.  ``iterations``:
    at most this many iterations; ``tol``: stop when the gradient in the L2(0, T)
    metric falls below it (its largest entry for L-BFGS; the L2 norm of the
    projected / proximal step over the step size for the others).  The returned J is never above
    the start's (every solver is monotone; see the module docstring).
    """
    iterations = _validate.integer("iterations", iterations, low=0)
    tol = _validate.number("tol", tol, low=0.0)
    x0a, v0a = _validate.state(x0, v0)
    N, d = x0a.shape[-2:]
    if start is None:
        u = problem.zeros(N, d)
    elif hasattr(start, "u") and not isinstance(start, np.ndarray):
        u = realised(problem, x0a, v0a, start)
    else:
        try:
            u = _validate.real_array("start", start)
        except ValueError:
            raise ValueError(f"start must be None (u = 0), a control array of shape "
                             f"{problem.zeros(N, d).shape} (steps, N, d) or a feedback "
                             f"control (e.g. controls.Total(1.0)), got {start!r}") from None
    x0a, v0a, u = _check(problem, x0a, v0a, u)
    # the start itself must be admissible: a feedback above M is projected onto the
    # ball, so history[0] and the fallback below are those of a feasible control
    u = _ball(problem, _as4(problem, u), problem.M).reshape(u.shape)
    first = evaluate(problem, x0a, v0a, u)
    if problem.cost == "quadratic" and problem.M is None:
        out, history, conv = _lbfgs(problem, x0a, v0a, u, iterations, tol)
    else:
        out, history, conv = _proximal(problem, x0a, v0a, u, iterations, tol)
    traj = evaluate(problem, x0a, v0a, out)
    if traj.J > first.J:  # cannot happen for a monotone solver; never return worse
        out, traj = u, first
    _assert_feasible(problem, out)
    history = np.minimum.accumulate(np.array([first.J] + history))
    return Solution(u=out, trajectory=traj, history=history, iterations=len(history) - 1,
                    converged=conv)
