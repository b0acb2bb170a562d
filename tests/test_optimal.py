"""Open-loop optimal control (replication.engine.optimal): the adjoint gradient, the
linear-quadratic closed form, monotone solvers, feedback starts, bad input."""
import numpy as np
import pytest
from hypothesis import given, strategies as st
from scipy.integrate import solve_ivp, trapezoid

from replication.engine import kernels as K, optimal as O
from replication.engine.controls import Farthest, Local, Total, Uncontrolled
from replication.engine.initial import initial_conditions
from replication.engine.integrate import simulate


def _state(N=6, d=2, seed=1, X0=1.0, V0=1.0):
    return initial_conditions(seed, None, N, d, X0, V0)


def _random_u(problem, N, d, seed=0, scale=0.3):
    return scale * np.random.default_rng(seed).normal(size=problem.shape(N, d))


@pytest.mark.parametrize("grid", ["step", "stage"])
@pytest.mark.parametrize("d, delta", [(2, 1.0), (2, 0.5), (2, 0.7), (1, 0.0), (1, 1.0),
                                      (3, 1.0), (3, 2.3)])
def test_taylor_remainder_falls_as_h_squared(grid, d, delta):
    """A wrong adjoint leaves an O(h) remainder; the exact one an O(h^2) one.  The
    adjoint's components are unrolled per d and its kernel has one form for delta = 1,
    one for delta = 0 (da/ds = 0) and one for any other delta: each is checked, with
    the quadratic penalty's gradient added inside the sweep."""
    x, v = _state(d=d)
    p = O.Problem(nu=0.25, t_end=1.5, dt=0.05, grid=grid, kernel=K.CuckerSmale(delta))
    u, du = _random_u(p, 6, d), _random_u(p, 6, d, seed=1, scale=1.0)
    F, g = O.smooth_gradient(p, x, v, u)
    slope = float((g * du).sum())
    rem = [abs(O.smooth_gradient(p, x, v, u + h * du)[0] - F - h * slope)
           for h in 1e-2 / 2.0 ** np.arange(5)]
    ratios = np.array(rem[:-1]) / np.array(rem[1:])
    assert np.all((ratios > 3.6) & (ratios < 4.4)), ratios


@pytest.mark.parametrize("grid", ["step", "stage"])
def test_penalties_are_the_weighted_sums_and_the_smooth_part_is_evaluates_cost(grid):
    """The compiled penalty sums against numpy's (another summation order: equal to
    round-off), and the smooth part of the quadratic cost is evaluate's J to the bit
    (one formula: JV + nu u2)."""
    x, v = _state(N=7, d=2, seed=6)
    p = O.Problem(nu=0.4, t_end=1.0, dt=0.05, grid=grid)
    u = _random_u(p, 7, 2, seed=3)
    u4 = u.reshape(p.steps, p.stages, 7, 2)
    norms = np.sqrt((u4 ** 2).sum(axis=-1))
    w = p.weights()[None, :, None]
    u2, u1 = O.penalties(p, u)
    assert u2 == pytest.approx(float((w * norms ** 2).sum()) / 7, rel=1e-13)
    assert u1 == pytest.approx(float((w * norms).sum()) / 7, rel=1e-13)
    F, _ = O.smooth_gradient(p, x, v, u)
    assert F == O.evaluate(p, x, v, u).J


def test_gradient_equals_central_differences_entrywise():
    x, v = _state(N=4, d=2, seed=3)
    p = O.Problem(nu=0.5, t_end=0.4, dt=0.1, kernel=K.CuckerSmale(1.0))
    u = _random_u(p, 4, 2)
    _, g = O.smooth_gradient(p, x, v, u)
    eps, fd = 1e-6, np.empty_like(u)
    for idx in np.ndindex(u.shape):
        e = np.zeros_like(u)
        e[idx] = eps
        fd[idx] = (O.smooth_gradient(p, x, v, u + e)[0]
                   - O.smooth_gradient(p, x, v, u - e)[0]) / (2 * eps)
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-10)


def test_forward_is_the_engines_rk4():
    """Zero control: the forward is simulate's uncontrolled run; its running cost is
    the RK4 quadrature of V, which converges to the trapezoid integral of V."""
    x, v = _state(N=8, seed=5)
    p = O.Problem(nu=1.0, t_end=3.0, dt=0.05)
    tr = O.evaluate(p, x, v, p.zeros(8, 2))
    ref = simulate(x, v, Uncontrolled(), dt=0.05, t_end=3.0)
    np.testing.assert_allclose(tr.x, ref.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.v, ref.v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.V, ref.V, rtol=1e-12)
    assert tr.JV == pytest.approx(trapezoid(ref.V, ref.t), rel=1e-3)


def _riccati(nu, T):
    """P(t) of the scalar LQ problem w' = -w + u, cost int w^2 + nu u^2 (P(T) = 0)."""
    sol = solve_ivp(lambda t, P: 2 * P - 1 + P * P / nu, (T, 0.0), [0.0], rtol=1e-12,
                    atol=1e-14, dense_output=True)
    return sol.sol


@pytest.mark.parametrize("grid", ["step", "stage"])
def test_linear_quadratic_case_matches_riccati(grid):
    """delta = 0: a == 1, each deviation mode w = v_i - vbar obeys w' = -w + u_i and
    the mean mode is uncontrolled; the continuous optimum is J* = V0 P(0) with
    u_i(t) = -(P(t)/nu) w_i(t).  The discrete optimum must approach it as dt -> 0."""
    nu, T, N = 0.5, 2.0, 5
    x, v = _state(N=N, d=1, seed=7)
    P = _riccati(nu, T)
    w0 = v - v.mean(axis=0)
    V0 = float((w0 ** 2).mean() * 1)
    J_star = V0 * P(0.0)[0]
    errs, uerrs = [], []
    for dt in (0.1, 0.05, 0.025):
        p = O.Problem(nu=nu, t_end=T, dt=dt, grid=grid, kernel=K.CuckerSmale(0.0))
        sol = O.solve(p, x, v, iterations=500, tol=1e-10)
        errs.append(abs(sol.J - J_star) / J_star)
        # the continuous optimal control along its own trajectory, at the step midpoints
        tm = (np.arange(p.steps) + 0.5) * dt
        gain = P(tm)[0] / nu
        wt = solve_ivp(lambda t, w: -(1 + P(t)[0] / nu) * w, (0, T), w0[:, 0], t_eval=tm,
                       rtol=1e-12, atol=1e-14).y.T
        u = sol.u if grid == "step" else sol.u.mean(axis=1)
        uerrs.append(np.abs(u[..., 0] + gain[:, None] * wt).max() / np.abs(w0).max())
        # the mean mode is uncontrolled: the optimum has sum_i u_i = 0
        assert np.abs(u.sum(axis=-2)).max() < 1e-6
    # measured: J to O(dt^2) on the step grid (about O(dt^4) on the stage grid, whose
    # four values per step resolve u(t) better), u at the midpoints to O(dt^2)
    assert errs[-1] < 1e-4 and uerrs[-1] < 2e-4, (errs, uerrs)
    assert errs[0] / errs[1] > 3.0 and errs[1] / errs[2] > 3.0, errs
    assert uerrs[0] / uerrs[1] > 3.0 and uerrs[1] / uerrs[2] > 3.0, uerrs


@pytest.mark.parametrize("kw", [dict(), dict(M=0.2), dict(cost="sparse"),
                                dict(cost="sparse", M=0.2), dict(grid="stage", M=0.2)])
def test_cost_never_increases_and_bound_holds(kw):
    x, v = _state(N=6, seed=2, V0=2.0)
    p = O.Problem(nu=0.25, t_end=2.0, dt=0.05, **kw)
    sol = O.solve(p, x, v, iterations=60)
    h = sol.history
    assert h.size > 3 and np.all(np.diff(h) <= 1e-15 * h[0])
    assert h[-1] < 0.8 * h[0]  # it did optimise
    assert sol.J == pytest.approx(h[-1], rel=1e-12)
    if p.M is not None:
        u4 = sol.u.reshape(p.steps, -1, 6, 2)
        assert np.sqrt((u4 ** 2).sum(axis=-1)).max() <= p.M * (1 + 1e-12)


def test_sparse_optimum_is_sparse_and_quadratic_is_not():
    x, v = _state(N=8, seed=4)
    q = O.solve(O.Problem(nu=0.25, t_end=2.0, dt=0.05), x, v)
    s = O.solve(O.Problem(nu=0.25, t_end=2.0, dt=0.05, cost="sparse"), x, v)
    frac_q = O.controlled(O.Problem(nu=0.25, t_end=2.0), q.u).mean()
    frac_s = O.controlled(O.Problem(nu=0.25, t_end=2.0, cost="sparse"), s.u).mean()
    assert frac_q > 0.99 and frac_s < 0.5


def test_huge_price_gives_no_control_and_the_uncontrolled_run():
    x, v = _state(N=6, seed=9)
    p = O.Problem(nu=1e9, t_end=2.0, dt=0.05)
    sol = O.solve(p, x, v, start=_random_u(p, 6, 2))
    assert np.abs(sol.u).max() < 1e-8
    ref = simulate(x, v, Uncontrolled(), dt=0.05, t_end=2.0)
    np.testing.assert_allclose(sol.trajectory.v, ref.v, atol=1e-8)
    assert sol.trajectory.JV == pytest.approx(O.evaluate(p, x, v, p.zeros(6, 2)).JV,
                                              rel=1e-8)


@pytest.mark.parametrize("control", [Total(1.0), Farthest(1.0), Local(R=1.0, form="mean")])
def test_stage_start_reproduces_the_feedback_and_the_optimum_beats_it(control):
    """On the stage grid a feedback's realised control replays its simulate() run to
    round-off, and the optimum started from it costs no more than it."""
    x, v = _state(N=6, seed=11)
    p = O.Problem(nu=0.25, t_end=2.0, dt=0.05, grid="stage")
    u = O.realised(p, x, v, control)
    tr = O.evaluate(p, x, v, u)
    ref = simulate(x, v, control, dt=0.05, t_end=2.0)
    np.testing.assert_allclose(tr.v, ref.v, atol=1e-12)
    np.testing.assert_allclose(tr.V, ref.V, rtol=1e-10, atol=1e-15)
    # the feedback's J from its own formula: u2 of Total is gamma^2 V at every stage
    if isinstance(control, Total):
        assert tr.u2 == pytest.approx(tr.JV, rel=1e-12)
    sol = O.solve(p, x, v, start=control, iterations=30)
    assert sol.history[0] == pytest.approx(tr.J, rel=1e-12)
    assert sol.J <= tr.J and sol.J < 0.99 * tr.J


def test_step_start_is_the_sample_and_hold_feedback():
    x, v = _state(N=5, seed=12)
    p = O.Problem(nu=0.25, t_end=1.0, dt=0.05)
    u = O.realised(p, x, v, Total(1.0))
    ref = simulate(x, v, Total(1.0), dt=0.05, t_end=1.0)
    np.testing.assert_allclose(u, (ref.v.mean(axis=1, keepdims=True) - ref.v)[:-1],
                               atol=1e-12)


@given(seed=st.integers(0, 2**31), delta=st.sampled_from([0.0, 0.5, 1.0, 2.3]),
       grid=st.sampled_from(["step", "stage"]), d=st.integers(1, 3))
def test_zero_sum_controls_conserve_the_mean_velocity(seed, delta, grid, d):
    x, v = _state(N=5, d=d, seed=seed % 1000)
    p = O.Problem(nu=1.0, t_end=1.0, dt=0.1, grid=grid, kernel=K.CuckerSmale(delta))
    u = _random_u(p, 5, d, seed=seed, scale=2.0)
    u -= u.mean(axis=-2, keepdims=True)
    tr = O.evaluate(p, x, v, u)
    np.testing.assert_allclose(tr.v.mean(axis=1), np.broadcast_to(v.mean(axis=0),
                               (p.steps + 1, d)), atol=1e-12)


@pytest.mark.parametrize("kw, word", [
    (dict(nu=0.0, t_end=1.0), "nu"), (dict(nu=1.0, t_end=1.03, dt=0.05), "t_end"),
    (dict(nu=1.0, t_end=1.0, cost="l2"), "cost"), (dict(nu=1.0, t_end=1.0, grid="x"), "grid"),
    (dict(nu=1.0, t_end=1.0, M=-1.0), "M"),
    (dict(nu=1.0, t_end=1.0, kernel=K.Custom(lambda r: 1 / (1 + r))), "kernel")])
def test_bad_problem_is_refused_by_name(kw, word):
    with pytest.raises(ValueError, match=word):
        O.Problem(**kw)


def test_bad_control_shape_and_values_are_refused():
    x, v = _state(N=4)
    p = O.Problem(nu=1.0, t_end=1.0, dt=0.1)
    with pytest.raises(ValueError, match="shape"):
        O.evaluate(p, x, v, np.zeros((10, 4, 3)))
    bad = p.zeros(4, 2)
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        O.solve(p, x, v, start=bad)
    with pytest.raises(ValueError, match="iterations"):
        O.solve(p, x, v, iterations=-1)


@pytest.mark.parametrize("control", [Total(1.0), Farthest(1.0), Local(R=1.0, form="symmetric")])
def test_feedback_cost_equals_simulates_own_cost_accumulation(control):
    """The engine's cost accumulated inside the RK4 stages (simulate(cost=True), branch
    `scale`) and the optimiser's forward of the feedback's realised stage control are
    two implementations of the same discrete J."""
    x, v = _state(N=6, seed=13)
    p = O.Problem(nu=0.25, t_end=2.0, dt=0.05, grid="stage")
    tr = O.evaluate(p, x, v, O.realised(p, x, v, control))
    cost = simulate(x, v, control, dt=0.05, t_end=2.0, cost=True).cost
    for got, want in ((cost.V, tr.JV), (cost.u2, tr.u2), (cost.u1, tr.u1),
                      (cost.J(0.25, kind="quadratic"), tr.JV + 0.25 * tr.u2),
                      (cost.J(0.25, kind="sparse"), tr.JV + 0.25 * tr.u1)):
        assert float(np.squeeze(got)) == pytest.approx(want, rel=1e-10)


@pytest.mark.parametrize("grid", ["step", "stage"])
@pytest.mark.parametrize("cost, M", [("quadratic", 0.3), ("sparse", 0.3), ("sparse", 0.01)])
def test_optimum_from_a_feedback_above_the_bound_stays_in_it(grid, cost, M):
    """Issue 21.3: Total(1) applies |u_i| up to about 1.5 here, far above M.  The
    optimum must lie in every ball |u_i| <= M, and history[0] must be the J of the
    start projected onto them (the J of a feasible control, not of the feedback)."""
    x, v = _state(N=6, seed=3)
    p = O.Problem(nu=0.1, t_end=1.0, dt=0.05, cost=cost, grid=grid, M=M)
    raw = O.realised(p, x, v, Total(1.0))
    u4 = raw.reshape(p.steps, p.stages, 6, 2)
    norms = np.sqrt((u4 ** 2).sum(axis=-1))
    assert norms.max() > 3 * M  # the start is infeasible
    # the projection by hand: each u_i scaled onto the sphere of radius M if outside
    projected = u4 * np.minimum(1.0, M / norms)[..., None]
    sol = O.solve(p, x, v, start=Total(1.0), iterations=20)
    out = np.sqrt((sol.u.reshape(u4.shape) ** 2).sum(axis=-1))
    assert out.max() <= M * (1 + 1e-12)
    assert sol.history[0] == pytest.approx(
        O.evaluate(p, x, v, projected.reshape(raw.shape)).J, rel=1e-12)
    assert sol.J <= sol.history[0]
