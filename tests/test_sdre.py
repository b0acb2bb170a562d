"""SDRE feedback (issue 23): each consequence of the derivation in ``engine/sdre.py``
against an answer computed another way (closed forms, scipy's Riccati solver, the
uncontrolled run, the local mean feedback), and the compiled hook against the numpy
specification."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import scipy.linalg as sl

import replication as rp
from replication import controls as C, kernels as K
from replication.engine import model, sdre
from replication.engine.compiled import hook

CS = K.CuckerSmale(1.0)


def state(seed, N=7, d=2, spread=1.0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(N, d)) * spread, rng.normal(size=(N, d))


def compiled_u(control, kernel, x, v):
    """The compiled ``apply`` hook, called as the integrator calls it (component-major,
    the run's kernel matrix)."""
    a = kernel(model.distances(x))
    acc = np.zeros((x.shape[1], x.shape[0]))
    hook(control, "apply")(np.ascontiguousarray(x.T), np.ascontiguousarray(v.T),
                           np.ascontiguousarray(a), a.sum(axis=1), acc, control.params())
    return acc.T


def numpy_u(control, kernel, x, v):
    return model.control_term(kernel, control, x[None], v[None])[0]


def care_gain(a, nu):
    """S from scipy's continuous Riccati solver on the deviation subspace: A = -L, B = I,
    Q = Pi/N, R = (nu/N) I restricted to an orthonormal basis E of 1-perp; S = (N/nu) P."""
    N = len(a)
    off = a / N
    np.fill_diagonal(off, 0.0)
    L = np.diag(off.sum(axis=1)) - off
    E = sl.null_space(np.ones((1, N)))
    P = sl.solve_continuous_are(-E.T @ L @ E, np.eye(N - 1), np.eye(N - 1) / N,
                                nu / N * np.eye(N - 1))
    return (N / nu) * E @ P @ E.T


@pytest.mark.parametrize("seed", range(4))
def test_gain_against_scipy_riccati_on_the_deviation_subspace(seed):
    nu = [0.05, 0.25, 1.0, 7.0][seed]
    kernel = [CS, K.CuckerSmale(0.5), K.CuckerSmale(3.0), CS][seed]
    x, v = state(seed, spread=[0.3, 1.0, 2.0, 5.0][seed])
    S = care_gain(kernel(model.distances(x)), nu)
    want = -S @ v
    for u in (compiled_u(C.SDRE(nu=nu), kernel, x, v), numpy_u(C.SDRE(nu=nu), kernel, x, v)):
        np.testing.assert_allclose(u, want, rtol=0, atol=1e-10 * np.abs(want).max())


def test_gain_is_symmetric_with_zero_row_sums_and_conserves_the_mean():
    x, v = state(1, N=9, d=3)
    L = sdre.laplacian(CS(model.distances(x)), 9)
    S = sdre.gain_matrix(L, 0.25)
    assert np.abs(S - S.T).max() <= 1e-15 * np.abs(S).max()
    assert np.abs(S.sum(axis=1)).max() <= 1e-15 * np.abs(S).max()
    # S 1 = 0 exactly: a consensus state gets no control at all
    assert np.array_equal(compiled_u(C.SDRE(nu=0.25), CS, x, np.ones_like(v)),
                          np.zeros_like(v))
    u = compiled_u(C.SDRE(nu=0.25), CS, x, v)
    assert np.abs(u.sum(axis=0)).max() <= 1e-14 * np.abs(u).max()
    run = rp.simulate(x, v, C.SDRE(nu=0.25), dt=0.05, t_end=5.0)
    assert np.abs(run.vbar - v.mean(axis=0)).max() <= 1e-14


@pytest.mark.parametrize("nu", [0.25, 2.0])
def test_constant_kernel_gives_the_infinite_horizon_lq_gain(nu):
    """delta = 0: L = Pi, S = (sqrt(1 + 1/nu) - 1) Pi (the scalar Riccati equation
    p^2/nu + 2p - 1 = 0 of one deviation mode)."""
    x, v = state(2)
    gain = math.sqrt(1.0 + 1.0 / nu) - 1.0
    want = -gain * (v - v.mean(axis=0))
    np.testing.assert_allclose(compiled_u(C.SDRE(nu=nu), K.CuckerSmale(0.0), x, v), want,
                               atol=1e-14)
    # through the integrator with the run's kernel: V decays at the rate 2 sqrt(1 + 1/nu)
    run = rp.simulate(x, v, C.SDRE(nu=nu), kernel=K.CuckerSmale(0.0), dt=0.01, t_end=1.0)
    np.testing.assert_allclose(run.V, run.V[0] * np.exp(-2.0 * (1.0 + gain) * run.t),
                               rtol=1e-8)


def test_agents_far_apart_get_total_feedback_at_gain_one_over_sqrt_nu():
    x, v = state(3, spread=1e5)
    nu = 0.16
    want = -(v - v.mean(axis=0)) / math.sqrt(nu)
    np.testing.assert_allclose(compiled_u(C.SDRE(nu=nu), CS, x, v), want, rtol=0, atol=1e-7)


def test_spread_decays_at_least_like_exp_minus_two_t_over_sqrt_nu_and_the_audit_agrees():
    nu = 0.25
    x, v = state(4, N=12, spread=30.0)   # far apart: the bound is nearly an equality
    run = rp.simulate(x, v, C.SDRE(nu=nu), dt=0.02, t_end=3.0)
    bound = run.V[0] * np.exp(-2.0 * run.t / math.sqrt(nu))
    assert np.all(run.V <= bound * (1 + 1e-9))
    assert run.V[-1] >= 0.9 * bound[-1]          # and it is the rate, not a smaller one
    g = C.SDRE(nu=nu).guarantees
    assert g.rate(12) == pytest.approx(2.0) and g.mean_conserved and g.v_nonincreasing
    audit = rp.check_guarantees(C.SDRE(nu=nu))
    assert audit.ok and "decay_rate" in audit.checked and "mean_conserved" in audit.checked


@dataclass(frozen=True)
class Boasting(C.SDRE):
    """Claims a decay rate 20 % above the proven 1/sqrt(nu)."""

    @property
    def guarantees(self):
        return C.Guarantees(decay_rate=1.2 / math.sqrt(self.nu))


def test_the_audit_refuses_a_rate_above_one_over_sqrt_nu():
    audit = rp.check_guarantees(Boasting(nu=0.25))
    assert not audit.ok and audit.violations[0].guarantee == "decay_rate"


def test_a_radius_beyond_the_flock_is_the_centralised_control():
    x, v = state(5)
    diam = model.distances(x[None]).max()
    want = -care_gain(CS(model.distances(x)), 0.5) @ v
    for R in (1.001 * diam, math.inf):
        got = compiled_u(C.SDRE(nu=0.5, R=R), CS, x, v)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert C.SDRE(nu=0.5, R=math.inf) == C.SDRE(nu=0.5)


def test_radius_zero_is_the_uncontrolled_run_bit_for_bit():
    x0, v0 = rp.initial_conditions(seed=6, batch=3, N=8, d=2, X0=0.5, V0=0.5)
    a = rp.simulate(x0, v0, C.SDRE(nu=0.25, R=0.0), dt=0.05, t_end=2.0)
    b = rp.simulate(x0, v0, C.Uncontrolled(), dt=0.05, t_end=2.0)
    assert np.array_equal(a.v, b.v) and np.array_equal(a.x, b.x)


@pytest.mark.parametrize("R", [0.4, 1.0, 2.5])
def test_without_interaction_the_local_sdre_is_the_local_mean_at_gain_one_over_sqrt_nu(R):
    """L = 0: S_i = Pi_i / sqrt(nu) with the ball's own projector, so u_i is the true local
    mean feedback of eq. (truncated_perturbation), not the symmetrised one."""
    x, v = state(7, N=10, spread=1.0)
    nu = 0.36
    ctl = C.SDRE(nu=nu, R=R)
    acc = np.zeros((2, 10))
    hook(ctl, "apply")(np.ascontiguousarray(x.T), np.ascontiguousarray(v.T),
                       np.zeros((10, 10)), np.zeros(10), acc, ctl.params())
    r = model.distances(x[None])
    want = C.Local(R=R, gamma=1.0 / math.sqrt(nu), form="mean").u(x[None], v[None], r)[0]
    sizes = (r[0] <= R).sum(axis=1)
    assert sizes.max() > 1 and sizes.min() < 10      # the balls are neither all alone nor all
    np.testing.assert_allclose(acc.T, want, rtol=0, atol=1e-14)


def ball_reference(x, v, a, nu, R):
    """Each agent's own row of the Riccati gain of its ball, from scipy's solver."""
    N = len(x)
    r = model.distances(x)
    u = np.zeros_like(v)
    for i in range(N):
        ball = np.flatnonzero(r[i] <= R)
        if len(ball) < 2:
            continue
        # the ball's problem: the flock's 1/N in L, the ball's own mean in V
        n = len(ball)
        off = a[np.ix_(ball, ball)] / N
        np.fill_diagonal(off, 0.0)
        L = np.diag(off.sum(axis=1)) - off
        E = sl.null_space(np.ones((1, n)))
        P = sl.solve_continuous_are(-E.T @ L @ E, np.eye(n - 1), np.eye(n - 1),
                                    nu * np.eye(n - 1))
        S = E @ (P / nu) @ E.T
        u[i] = -S[np.searchsorted(ball, i)] @ v[ball]
    return u


@pytest.mark.parametrize("d", [1, 2, 3])
def test_compiled_hook_equals_the_numpy_specification_and_the_ball_riccati(d):
    rng = np.random.default_rng(d)
    # three tight clusters and loose agents: many agents share a ball, others do not
    centres = rng.normal(size=(3, d)) * 3.0
    x = np.concatenate([centres[k] + 0.05 * rng.normal(size=(4, d)) for k in range(3)]
                       + [rng.normal(size=(5, d)) * 3.0])
    v = rng.normal(size=x.shape)
    for R in (0.0, 0.3, 1.5, 4.0, None):
        ctl = C.SDRE(nu=0.3, R=R)
        got, spec = compiled_u(ctl, CS, x, v), numpy_u(ctl, CS, x, v)
        # issue 30: within 1e-12 relative (the truncation is proven below 1e-13 per ball)
        assert np.linalg.norm(got - spec) <= 1e-12 * np.linalg.norm(spec)
        ref = ball_reference(x, v, CS(model.distances(x)), 0.3, math.inf if R is None else R)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10)


def test_simulate_compiled_equals_the_numpy_integrator():
    x0, v0 = rp.initial_conditions(seed=8, batch=2, N=9, d=2, X0=0.8, V0=0.5)
    for ctl in (C.SDRE(nu=0.25), C.SDRE(nu=0.25, R=0.7)):
        a = rp.simulate(x0, v0, ctl, dt=0.05, t_end=1.0)
        b = rp.simulate(x0, v0, ctl, dt=0.05, t_end=1.0, backend="numpy")
        np.testing.assert_allclose(a.v, b.v, rtol=0, atol=1e-12)


def test_local_sdre_declares_only_its_rate_inside_the_balls_and_bad_parameters_are_named():
    g = C.SDRE(nu=1.0, R=1.0).guarantees
    assert g == C.Guarantees(decay_within=C.Within(1.0, 1.0), pull=1.0)
    assert rp.check_guarantees(C.SDRE(nu=1.0, R=1.0), states=40).ok
    for kw, name in (({"nu": 0.0}, "nu"), ({"nu": -1.0}, "nu"), ({"nu": math.inf}, "nu"),
                     ({"R": -0.1}, "R"), ({"R": "big"}, "R")):
        with pytest.raises(ValueError, match=name):
            C.SDRE(**kw)
    x, v = state(0)
    with pytest.raises(ValueError, match="kernel"):   # the numpy form needs the run's kernel
        C.SDRE().u(x[None], v[None], model.distances(x[None]))


@pytest.mark.parametrize("n", [1, 2, 5, 20, 64])
def test_symmetric_eigensolver_against_lapack(n):
    """``symeig.eigh_rows`` (IEEE arithmetic only) against numpy's LAPACK: eigenvalues,
    orthonormal rows, reconstruction; also for Laplacians with repeated and zero modes."""
    from replication.engine.symeig import eigh_rows
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n))
    cases = [A + A.T, np.eye(n) - 1.0 / n, np.zeros((n, n)),
             sdre.laplacian(CS(model.distances(rng.normal(size=(n, 2)) * 3.0)), n)]
    for M in cases:
        lam, Z = eigh_rows(M)
        scale = 1.0 + np.abs(M).max()
        assert np.abs(np.sort(lam) - np.linalg.eigvalsh(M)).max() <= 1e-13 * n * scale
        assert np.abs(Z @ Z.T - np.eye(n)).max() <= 1e-14 * n
        assert np.abs(Z.T @ (lam[:, None] * Z) - M).max() <= 1e-14 * n * scale
