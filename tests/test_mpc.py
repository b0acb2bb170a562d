"""Receding-horizon control (replication.engine.mpc): the one-step limits derived in
its docstring, consistency of the applied run, ensembles, bad input."""
import numpy as np
import pytest

from replication.engine import kernels as K, mpc as P, optimal as O
from replication.engine.controls import Local, Total
from replication.engine.initial import initial_conditions
from replication.engine.integrate import simulate


def _one_step(h, nu, delta, R=None, N=6, d=1, seed=1):
    x, v = initial_conditions(seed, None, N, d, 1.0, 1.0)
    m = P.RecedingHorizon(nu=nu, H=h, tau=h, dt=h, kernel=K.CuckerSmale(delta), R=R,
                          tol=1e-13, iterations=300)
    return x, v, P.receding_horizon(x, v, m, t_end=h).u[0]


def test_one_step_gain_formula_against_its_taylor_expansion():
    """gamma(h) = h/(2 nu) + O(h^2) (the module's leading-order derivation)."""
    nu = 0.3
    errs = [abs(P.one_step_gain(h, nu) - h / (2 * nu)) for h in (0.1, 0.05, 0.025)]
    assert errs[0] / errs[1] > 3.5 and errs[1] / errs[2] > 3.5


def test_one_step_centralised_is_total_feedback_exactly_for_constant_kernel():
    nu = 0.3
    for h in (0.1, 0.05):
        x, v, u = _one_step(h, nu, 0.0)
        np.testing.assert_allclose(u, -P.one_step_gain(h, nu) * (v - v.mean(axis=0)),
                                   rtol=0, atol=1e-12)


def test_one_step_centralised_tends_to_total_feedback_gain_h_over_2nu():
    """Cucker-Smale kernel: u = -(h/2nu)(v - vbar) (1 + O(h)), i.e. Total(h/2nu)."""
    nu, rel = 0.3, []
    for h in (0.1, 0.05, 0.025, 0.0125):
        x, v, u = _one_step(h, nu, 1.0, d=2)
        want = Total(h / (2 * nu)).u(x[None], v[None], None)[0]
        rel.append(np.abs(u - want).max() / np.abs(want).max())
    rel = np.array(rel)
    assert rel[-1] < 0.01 and np.all(rel[:-1] / rel[1:] > 1.8), rel


def test_one_step_decentralised_is_local_mean_feedback_exactly_for_constant_kernel():
    nu, h, R, N = 0.3, 0.05, 0.5, 6
    x, v, u = _one_step(h, nu, 0.0, R=R, N=N)
    ball = np.abs(x - x.T) <= R
    n = ball.sum(axis=1)
    assert 1 in n and n.max() > 2  # the test covers an agent alone and a ball of 3+
    local_mean = ball @ v / n[:, None]
    gain = np.array([P.one_step_gain(h, nu, c=k / N) for k in n])[:, None]
    np.testing.assert_allclose(u, -gain * (v - local_mean), rtol=0, atol=1e-12)


def test_one_step_decentralised_tends_to_local_feedback():
    """Cucker-Smale kernel: u -> Local(R, gamma = h/2nu, form="mean") to O(h) relative."""
    nu, R, rel = 0.3, 1.0, []
    for h in (0.1, 0.05, 0.025):
        x, v, u = _one_step(h, nu, 1.0, R=R, N=8, d=2, seed=3)
        want = Local(R=R, gamma=h / (2 * nu), form="mean").u(
            x[None], v[None], np.linalg.norm(x[:, None] - x[None], axis=-1)[None])[0]
        rel.append(np.abs(u - want).max() / np.abs(want).max())
    rel = np.array(rel)
    assert rel[-1] < 0.02 and np.all(rel[:-1] / rel[1:] > 1.8), rel


def test_applied_run_is_the_open_loop_run_of_the_applied_control():
    x, v = initial_conditions(4, 2, 6, 2, 1.0, 1.0)
    m = P.RecedingHorizon(nu=0.25, H=1.0, tau=0.3, dt=0.05, iterations=20)
    res = P.receding_horizon(x, v, m, t_end=2.0)  # 2.0 is not a multiple of tau
    assert res.u.shape == (2, 40, 6, 2) and res.V.shape == (2, 41)
    p = O.Problem(nu=0.25, t_end=2.0, dt=0.05)
    for b in range(2):
        tr = O.evaluate(p, x[b], v[b], res.u[b])
        np.testing.assert_allclose(res.v[b], tr.v, atol=1e-13)
        assert res.J[b] == pytest.approx(tr.JV + 0.25 * tr.u2, rel=1e-12)
    # it controls: it beats doing nothing, and the uncontrolled run is what u = 0 gives
    free = simulate(x, v, None, dt=0.05, t_end=2.0)
    assert np.all(res.V[:, -1] < 0.5 * free.V[:, -1])


def test_mpc_beats_the_total_feedback_it_approximates_over_a_long_horizon():
    """Not a tautology: the receding-horizon cost over [0, T] is compared with the
    feedback's, and MPC with H >> tau should do at least as well as Total(1)."""
    x, v = initial_conditions(5, None, 8, 2, 1.0, 1.0)
    m = P.RecedingHorizon(nu=0.25, H=2.0, tau=0.5, dt=0.05, iterations=40)
    res = P.receding_horizon(x, v, m, t_end=4.0)
    p = O.Problem(nu=0.25, t_end=4.0, dt=0.05, grid="stage")
    fb = O.evaluate(p, x, v, O.realised(p, x, v, Total(1.0)))
    assert res.J < fb.J


@pytest.mark.parametrize("kw, word", [
    (dict(nu=1.0, H=1.0, tau=2.0), "tau"), (dict(nu=1.0, H=1.0, tau=0.33), "tau"),
    (dict(nu=1.0, H=1.03, tau=0.5), "^H must"), (dict(nu=1.0, H=1.0, tau=0.5, R=-1.0), "R"),
    (dict(nu=-1.0, H=1.0, tau=0.5), "nu"), (dict(nu=1.0, H=1.0, tau=0.5, iterations=-2),
                                            "iterations")])
def test_bad_settings_are_refused_by_name(kw, word):
    with pytest.raises(ValueError, match=word):
        P.RecedingHorizon(**kw)


def test_receding_horizon_refuses_other_objects():
    x, v = initial_conditions(1, None, 3, 1, 1.0, 1.0)
    with pytest.raises(ValueError, match="mpc"):
        P.receding_horizon(x, v, Total(1.0), t_end=1.0)


@pytest.mark.parametrize("args, word", [((0.05, -1.0), "nu"), ((0.05, 0.0), "nu"),
                                        ((-0.05, 1.0), "h"), ((0.0, 1.0), "h"),
                                        ((0.05, 1.0, 0.0), "c"), ((0.05, 1.0, 1.5), "c"),
                                        ((0.05, float("nan")), "nu")])
def test_one_step_gain_refuses_bad_arguments_by_name(args, word):
    """Issue 21: one_step_gain(0.05, -1) returned a negative gain."""
    with pytest.raises(ValueError, match=rf"^{word} must"):
        P.one_step_gain(*args)
