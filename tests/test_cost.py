"""Running-cost integrals of ``simulate(..., cost=True)``: closed forms, order of
convergence, the two backends against each other, and the run log round trip."""
from __future__ import annotations

import numpy as np
import pytest

from replication import controls as C, kernels as K, simulate
from replication.engine.cost import Cost
from replication.engine.logs import load_run, write_run
from replication.initial import initial_conditions

from test_user_hooks import MyTotal, Nearest

CONST = K.CuckerSmale(0.0)  # a == 1


def _closed_form_total(v0, gamma, T):
    """Constant kernel a == 1 with Total(gamma): dv_i/dt = -(1 + gamma)(v_i - vbar), vbar
    constant, so v_i - vbar = (v_i(0) - vbar) e^{-(1+gamma)t}, V(t) = V0 e^{-2(1+gamma)t},
    u_i = -gamma (v_i - vbar): (1/N) sum |u_i|^2 = gamma^2 V(t) and
    (1/N) sum |u_i| = gamma S0 e^{-(1+gamma)t}, S0 = (1/N) sum |v_i(0) - vbar|."""
    dev = v0 - v0.mean(axis=-2, keepdims=True)
    V0 = (dev ** 2).sum(axis=(-2, -1)) / v0.shape[-2]
    S0 = np.linalg.norm(dev, axis=-1).mean(axis=-1)
    rate = 1.0 + gamma
    intV = V0 * (1 - np.exp(-2 * rate * T)) / (2 * rate)
    return intV, gamma ** 2 * intV, gamma * S0 * (1 - np.exp(-rate * T)) / rate


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_uncontrolled_has_zero_control_cost_exactly(backend):
    x, v = initial_conditions(1, 3, 8, 2, 1.0, 0.6)
    c = simulate(x, v, C.Uncontrolled(), dt=0.05, t_end=1.0, backend=backend, cost=True).cost
    assert c.u2.shape == c.u1.shape == c.V.shape == (3,)
    assert np.all(c.u2 == 0.0) and np.all(c.u1 == 0.0)
    assert np.all(c.V > 0)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("d", [1, 3])
def test_total_feedback_with_constant_kernel_matches_the_closed_form(backend, d):
    gamma, T = 0.7, 2.0
    x, v = initial_conditions(2, 2, 9, d, 1.0, 0.8)
    c = simulate(x, v, C.Total(gamma), kernel=CONST, dt=0.01, t_end=T, backend=backend,
                 cost=True).cost
    for got, want in zip((c.V, c.u2, c.u1), _closed_form_total(v, gamma, T)):
        np.testing.assert_allclose(got, want, rtol=1e-8)  # RK4: (3.4 dt)^4 / 120
    np.testing.assert_allclose(c.J(0.5), c.V + 0.5 * c.u2, rtol=0)
    np.testing.assert_allclose(c.J(0.5, kind="sparse"), c.V + 0.5 * c.u1, rtol=0)


def test_cost_integrals_converge_at_fourth_order():
    gamma, T = 1.5, 2.0
    x, v = initial_conditions(4, None, 7, 2, 1.0, 0.8)
    want = np.array(_closed_form_total(v, gamma, T))
    errs = []
    for dt in (0.2, 0.1, 0.05):
        c = simulate(x, v, C.Total(gamma), kernel=CONST, dt=dt, t_end=T, cost=True).cost
        errs.append(np.abs(np.array([c.V, c.u2, c.u1]) - want))
    errs = np.array(errs)
    ratios = errs[:-1] / errs[1:]
    assert np.all((ratios > 12) & (ratios < 20)), ratios  # 2^4 = 16


# a weight-and-apply control, an apply-only one, the halved pair layout, user controls
# (each costed integrator is one more compilation: kept to these)
CONTROLS = [C.Local(0.7, gamma=1.1), C.Leader(0.5, gamma=1.2, leader=1),
            C.Perturbed(1.0, 10.0, 1e-3), MyTotal(0.9), Nearest(2, 0.8)]


@pytest.mark.parametrize("control", CONTROLS, ids=lambda c: type(c).__name__)
def test_compiled_and_numpy_costs_agree_to_round_off(control):
    x, v = initial_conditions(5, 2, 10, 2, 1.0, 0.6)
    kw = dict(dt=0.05, t_end=1.0, store="observables", cost=True)
    a = simulate(x, v, control, backend="numba", **kw).cost
    b = simulate(x, v, control, backend="numpy", **kw).cost
    for name in ("V", "u2", "u1"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-15)
    assert np.all(a.u2 > 0) and np.all(a.u1 > 0)


def test_cost_changes_no_bit_of_the_trajectory_and_is_kept_across_chunks(monkeypatch):
    from replication.engine import integrate
    x, v = initial_conditions(6, 3, 12, 2, 1.0, 0.6)
    monkeypatch.setattr(integrate, "FIRST_SLICE_WORK", 1e30)  # one compiled call
    monkeypatch.setattr(integrate, "SLICE_SECONDS", 1e30)
    plain = simulate(x, v, C.Local(0.8), dt=0.05, t_end=2.0)
    costed = simulate(x, v, C.Local(0.8), dt=0.05, t_end=2.0, cost=True)
    monkeypatch.setattr(integrate, "FIRST_SLICE_WORK", 1.0)   # one step per call
    monkeypatch.setattr(integrate, "SLICE_SECONDS", 1e-12)
    chunked = simulate(x, v, C.Local(0.8), dt=0.05, t_end=2.0, cost=True)
    assert plain.cost is None
    np.testing.assert_array_equal(plain.x, costed.x)
    np.testing.assert_array_equal(plain.v, costed.v)
    for name in ("V", "u2", "u1"):
        np.testing.assert_array_equal(getattr(chunked.cost, name), getattr(costed.cost, name))


def test_unbatched_cost_is_zero_dimensional():
    x, v = initial_conditions(7, None, 6, 2, 1.0, 0.6)
    c = simulate(x, v, C.Total(1.0), dt=0.05, t_end=0.5, cost=True).cost
    assert c.V.shape == c.u2.shape == c.u1.shape == ()


def test_bad_cost_options_are_refused():
    x, v = initial_conditions(7, None, 6, 2, 1.0, 0.6)
    with pytest.raises(ValueError, match="cost must be True or False"):
        simulate(x, v, dt=0.05, t_end=0.5, cost="yes")
    c = Cost(1.0, 2.0, 3.0)
    with pytest.raises(ValueError, match="kind must be"):
        c.J(1.0, kind="cubic")
    with pytest.raises(ValueError, match=r"nu must be in \[0"):
        c.J(-1.0)
    with pytest.raises(ValueError, match="one common shape"):
        Cost(np.zeros(2), np.zeros(3), np.zeros(2))


@pytest.mark.parametrize("batch", [None, 3])
def test_log_round_trip_keeps_the_cost_integrals_exactly(tmp_path, batch):
    x, v = initial_conditions(8, batch, 6, 2, 1.0, 0.6)
    res = simulate(x, v, C.Leader(0.5), dt=0.05, t_end=0.5, cost=True)
    write_run(tmp_path / "c.mcap", res)
    run = load_run(tmp_path / "c.mcap")
    for name in ("V", "u2", "u1"):
        got, want = getattr(run.cost, name), getattr(res.cost, name)
        assert got.shape == want.shape
        assert got.tobytes() == want.tobytes()
    write_run(tmp_path / "plain.mcap", simulate(x, v, C.Leader(0.5), dt=0.05, t_end=0.5))
    assert load_run(tmp_path / "plain.mcap").cost is None
