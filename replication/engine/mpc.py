"""Receding-horizon (model-predictive) control of eq. (cuckersmale), issue 17.

At every decision time ``t_k = k tau`` the open-loop problem of :mod:`replication.engine.optimal`
(cost ``int [V + nu L(u)]`` on ``[t_k, t_k + H]``, step grid) is solved from the
current state, warm-started from the previous plan shifted by ``tau``, and its
first ``tau`` is applied.  The applied control is piecewise constant on the RK4
steps, so the run and its cost are exactly the open-loop run of the applied
control (``optimal.evaluate``).

Decentralised variant (``R`` given): at ``t_k`` agent i sees only the agents in
its ball ``Lambda_R(i) = {j : |x_i - x_j| <= R}`` (self included, as in the
paper's local feedback); it solves the problem of that sub-flock alone (its
spread ``V`` and penalty with the sub-flock's ``1/n_i``, the interaction with the
flock's ``1/N``, so its model of its neighbours is exact but for the unseen
agents' pull) and applies only its own first control.  An agent alone in its
ball has ``V = 0`` for its problem and applies ``u_i = 0``.

One-step limit (derived here, tested in tests/test_mpc.py)
----------------------------------------------------------
Take ``H = tau = h`` (one RK4 step) and the quadratic cost.  With ``u`` held on
the step, the stage velocities are ``v_s = v + h c_s (f + u) + O(h^2)`` with
``c = (0, 1/2, 1/2, 1)``, so ``dV(v_s)/du_i = (2/N) h c_s w_i + O(h^2)``,
``w_i = v_i - vbar``.  The step's cost is ``h sum_s b_s V(v_s) + h nu (1/N) sum |u_i|^2``
and its stationarity condition, with ``sum_s b_s c_s = 1/2``, is
``(h^2/N) w_i + (2 h nu/N) u_i = O(h^3)``, i.e.

    u_i = -(h / (2 nu)) (v_i - vbar) + O(h^2):

the total feedback of eq. (cuckersmale_uniform) with gain ``gamma = h/(2 nu)``
(a finite gain as ``h -> 0`` needs ``nu = h/(2 gamma)``).  For the constant
kernel (``delta = 0``) the step is linear and the constant is exact: in the
deviation mode ``w' = -c w + u`` (``c = 1`` for the whole flock) RK4 gives
``w_s = alpha_s w + beta_s u`` with ``alpha = (1, 1 - ch/2, 1 - (ch/2) alpha_2,
1 - ch alpha_3)``, ``beta = (0, h/2, (h/2)(1 - c beta_2), h (1 - c beta_3))``, and

    gamma(h) = sum_s b'_s alpha_s beta_s / (sum_s b'_s beta_s^2 + 6 nu),   b' = (1, 2, 2, 1)

(:func:`one_step_gain`).  Decentralised, the same computation on agent i's
sub-flock gives ``u_i = -gamma (v_i - vbar_{Lambda_R(i)})``: the paper's local
feedback (form "mean", the true local mean) with the same gain, and, for
``delta = 0``, the exact gain ``gamma(h)`` with ``c = n_i / N``.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Optional

import numpy as np

from . import kernels as _kernels, model as _model, validate as _validate
from . import optimal as _opt


@dataclass(frozen=True)
class RecedingHorizon:
    """Settings of a receding-horizon control.

    nu, cost, M, kernel  as in :class:`~replication.engine.optimal.Problem`; H horizon and tau
    decision period (time units, whole multiples of dt, tau <= H); R: None for
    the centralised controller, else the sensing radius (length units) of the
    decentralised one; iterations, tol: per solve (see :func:`~replication.engine.optimal.solve`).
    """

    nu: float
    H: float
    tau: float
    dt: float = 0.05
    cost: str = "quadratic"
    M: Optional[float] = None
    R: Optional[float] = None
    iterations: int = 50
    tol: float = 1e-6
    kernel: object = field(default_factory=lambda: _kernels.CuckerSmale(1.0))

    def __post_init__(self):
        dt = _validate.number("dt", self.dt, low=0.0, low_open=True)
        H = _validate.number("H", self.H, low=0.0, low_open=True)
        if not H / dt <= _validate.MAX_STEPS:
            raise ValueError(f"H must be at most {_validate.MAX_STEPS:.0e} steps of dt = "
                             f"{dt:g}, i.e. <= {dt * _validate.MAX_STEPS:g}, got {self.H!r}")
        if abs(round(H / dt) * dt - H) > 1e-9 * H:
            raise ValueError(f"H must be a whole multiple of dt = {dt:g}, got {self.H!r}")
        self.problem(1.0)  # validates nu, cost, M and kernel
        tau = _validate.number("tau", self.tau, low=0.0, low_open=True)
        if tau > self.H + 1e-12:
            raise ValueError(f"tau must be in (0, H] = (0, {self.H:g}], got {tau!r}")
        if abs(round(tau / self.dt) * self.dt - tau) > 1e-9 * tau:
            raise ValueError(f"tau must be a whole multiple of dt = {self.dt:g}, got {tau!r}")
        object.__setattr__(self, "tau", tau)
        if self.R is not None:
            object.__setattr__(self, "R", _validate.number("R", self.R, low=0.0))
        _validate.integer("iterations", self.iterations, low=0)
        _validate.number("tol", self.tol, low=0.0)

    def problem(self, inv_n: float) -> _opt.Problem:
        """The open-loop problem solved at each decision time."""
        return _opt.Problem(nu=self.nu, t_end=self.H, dt=self.dt, cost=self.cost, M=self.M,
                            kernel=self.kernel, inv_n=inv_n)

    def describe(self) -> dict:
        return {"name": "RecedingHorizon", "nu": self.nu, "H": self.H, "tau": self.tau,
                "dt": self.dt, "cost": self.cost, "M": self.M, "R": self.R,
                "iterations": self.iterations, "tol": self.tol,
                "kernel": self.kernel.describe()}


@dataclass(frozen=True)
class MPCResult:
    """A receding-horizon run.  Batch axis first for batched input.  ``t`` (K + 1,);
    ``x``, ``v`` (B, K + 1, N, d); ``V`` (B, K + 1); ``u`` the applied control
    (B, K, N, d); ``JV``, ``u2``, ``u1``, ``J`` (B,) as in
    :class:`~replication.engine.optimal.Trajectory`."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    V: np.ndarray
    u: np.ndarray
    JV: np.ndarray
    u2: np.ndarray
    u1: np.ndarray
    J: np.ndarray


def one_step_gain(h: float, nu: float, c: float = 1.0) -> float:
    """The exact one-step MPC gain ``gamma(h)`` for the constant kernel (module
    docstring): ``h`` > 0 the step (time units), ``nu`` > 0 the control price, ``c``
    in (0, 1] the share ``n_i / N`` of the flock in the ball."""
    h = _validate.number("h", h, low=0.0, low_open=True)
    nu = _validate.number("nu", nu, low=0.0, low_open=True)
    c = _validate.number("c", c, low=0.0, high=1.0, low_open=True)
    a2, b2 = 1.0 - c * h / 2.0, h / 2.0
    a3, b3 = 1.0 - c * h / 2.0 * a2, h / 2.0 * (1.0 - c * b2)
    a4, b4 = 1.0 - c * h * a3, h * (1.0 - c * b3)
    alpha, beta, w = np.array([1.0, a2, a3, a4]), np.array([0.0, b2, b3, b4]), np.array(
        [1.0, 2.0, 2.0, 1.0])
    return float((w * alpha * beta).sum() / ((w * beta * beta).sum() + 6.0 * nu))


def _shift(plan: np.ndarray, m: int) -> np.ndarray:
    """The plan after applying its first m steps, padded with zeros."""
    out = np.zeros_like(plan)
    out[: plan.shape[0] - m] = plan[m:]
    return out


def _decide(mpc, x, v, plan):
    """The new plan (H/dt, N, d) at state (x, v): centralised solve, or each agent's own
    row of the solve of its ball's sub-flock (warm-started from its members' rows)."""
    N = x.shape[0]
    if mpc.R is None:
        return _opt.solve(mpc.problem(1.0 / N), x, v, plan, iterations=mpc.iterations,
                          tol=mpc.tol).u
    new = np.zeros_like(plan)
    near = _model.distances(x) <= mpc.R
    problem = mpc.problem(1.0 / N)
    solved = {}  # agents with the same ball solve the same problem (same warm start)
    for i in range(N):
        ball = np.flatnonzero(near[i])
        if ball.size < 2:
            continue  # alone: V of its problem is 0, the optimum is u_i = 0
        key = ball.tobytes()
        if key not in solved:
            solved[key] = _opt.solve(problem, x[ball], v[ball], plan[:, ball],
                                     iterations=mpc.iterations, tol=mpc.tol).u
        new[:, i] = solved[key][:, int(np.searchsorted(ball, i))]
    return new


def _one(mpc, x0, v0, t_end):
    K, m = _validate.steps(mpc.dt, t_end), round(mpc.tau / mpc.dt)
    N, d = x0.shape
    full = _opt.Problem(nu=mpc.nu, t_end=t_end, dt=mpc.dt, cost=mpc.cost, M=mpc.M,
                        kernel=mpc.kernel)
    u = np.zeros((K, N, d))
    plan = np.zeros((round(mpc.H / mpc.dt), N, d))
    x, v = x0, v0
    for k0 in range(0, K, m):
        plan = _decide(mpc, x, v, plan)
        n = min(m, K - k0)
        u[k0:k0 + n] = plan[:n]
        piece = _opt.evaluate(replace(full, t_end=n * mpc.dt), x, v, plan[:n])
        x, v = piece.x[-1], piece.v[-1]
        plan = _shift(plan, n)
    return _opt.evaluate(full, x0, v0, u), u


def receding_horizon(x0, v0, mpc: RecedingHorizon, *, t_end: float) -> MPCResult:
    """Run the receding-horizon control ``mpc`` from ``(x0, v0)`` ((N, d) or (B, N, d))
    up to ``t_end`` (a whole multiple of dt).  The cost parts of the applied run are
    those of its open-loop evaluation (exact, same RK4 steps)."""
    if not isinstance(mpc, RecedingHorizon):
        raise ValueError(f"mpc must be a RecedingHorizon, got {mpc!r}")
    t_end = _validate.number("t_end", t_end, low=0.0, low_open=True)
    _opt.Problem(nu=mpc.nu, t_end=t_end, dt=mpc.dt)  # t_end a whole multiple of dt
    x, v = _validate.state(x0, v0)
    single = x.ndim == 2
    x, v = (x[None], v[None]) if single else (x, v)
    runs = [_one(mpc, x[b], v[b], t_end) for b in range(x.shape[0])]
    pick = (lambda a: a[0]) if single else (lambda a: a)
    stack = lambda f: pick(np.array([f(tr, u) for tr, u in runs]))  # noqa: E731
    return MPCResult(t=runs[0][0].t, x=stack(lambda tr, u: tr.x), v=stack(lambda tr, u: tr.v),
                     V=stack(lambda tr, u: tr.V), u=stack(lambda tr, u: u),
                     JV=stack(lambda tr, u: tr.JV), u2=stack(lambda tr, u: tr.u2),
                     u1=stack(lambda tr, u: tr.u1), J=stack(lambda tr, u: tr.J))
