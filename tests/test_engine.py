"""The integrator against the paper's lemmas, theorems and closed forms.

Every expected value below is a closed form, an invariant of eq. (cuckersmale) or
an independent computation inside the test; nothing is copied from the package's
own output.  Section 6 sign convention for the perturbed feedback:
``u_i = -alpha (v_i - vbar) - beta Delta_i`` (NOTES), so Lemma bigv_growth and
Proposition prop:derivative_mean carry ``-beta`` where the paper has ``+beta``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from replication import controls as C, dynamics, kernels as K, simulate
from replication.initial import initial_conditions

INF = math.inf
seeds = st.integers(0, 2**32 - 1)


# ---------------------------------------------------------------------------
# independent helpers (pairwise definitions of section 2, not observables.spread)
# ---------------------------------------------------------------------------
def spread_pairwise(a):
    """X or V of section 2: (1/(2N^2)) sum_{i,j} |a_i - a_j|^2, over the last two axes."""
    a = np.asarray(a, dtype=float)
    n = a.shape[-2]
    diff = a[..., :, None, :] - a[..., None, :, :]
    return (diff ** 2).sum(axis=(-3, -2, -1)) / (2 * n * n)


def dists(x):
    diff = x[:, None, :] - x[None, :, :]
    return np.sqrt((diff ** 2).sum(-1))


def structured_delta(x, v, eps):
    """Delta_i of section 6, computed here from the definition (one configuration)."""
    n = x.shape[0]
    om = (1.0 + dists(x) ** 2) ** (-eps)
    eta = om.sum(1) / n
    vperp = v - v.mean(0)
    return (om @ vperp) / eta[:, None]


def dVdt_from_rhs(kernel, control, x, v):
    """Exact identity dV/dt = (2/N) sum_i <dv_i/dt, v_i^perp> (proof of Lemma bigv_growth)."""
    acc = dynamics.acceleration(kernel, control, x[None], v[None])[0]
    vperp = v - v.mean(0)
    return 2.0 / x.shape[0] * float((acc * vperp).sum())


def rk4_amplification(z):
    """Stability function of classical RK4 on y' = z y (per step)."""
    return 1 + z + z * z / 2 + z ** 3 / 6 + z ** 4 / 24


def random_config(seed, N, d, X0=1.0, V0=1.0):
    return initial_conditions(seed, None, N, d, X0, V0)


# ---------------------------------------------------------------------------
# RK4 order on problems with exact solutions
# ---------------------------------------------------------------------------
def _exact_total_const_kernel(x0, v0, gamma, t):
    """Total feedback with a(r) = 1 (delta = 0): dv_i/dt = (1 + gamma)(vbar - v_i),
    vbar constant, so v_i^perp = v_i^perp(0) e^{-k t} and x_i by integration."""
    k = 1.0 + gamma
    vbar = v0.mean(0)
    vp = v0 - vbar
    x = x0 + vbar * t + vp * (1.0 - math.exp(-k * t)) / k
    v = vbar + vp * math.exp(-k * t)
    return x, v


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_rk4_fourth_order_exact_solution(backend):
    x0, v0 = random_config(11, 5, 2)
    gamma, T = 1.5, 2.0
    xe, ve = _exact_total_const_kernel(x0, v0, gamma, T)
    dts = [0.2, 0.1, 0.05, 0.025]
    errs = []
    for dt in dts:
        r = simulate(x0, v0, C.Total(gamma), kernel=K.CuckerSmale(0.0), dt=dt, t_end=T,
                     store="observables", backend=backend)
        errs.append(max(np.abs(r.x_final - xe).max(), np.abs(r.v_final - ve).max()))
    errs = np.array(errs)
    assert np.all(errs > 1e-13), f"errors at round-off, order not measurable: {errs}"
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - 4.0) < 0.3, f"RK4 convergence order {slope:.3f}, errors {errs}"
    # whole trajectory at the finest step, not just the end point
    dt = dts[-1]
    r = simulate(x0, v0, C.Total(gamma), kernel=K.CuckerSmale(0.0), dt=dt, t_end=T,
                 backend=backend)
    for n in range(0, len(r.t), 10):
        xe, ve = _exact_total_const_kernel(x0, v0, gamma, r.t[n])
        np.testing.assert_allclose(r.x[n], xe, atol=1e-7)
        np.testing.assert_allclose(r.v[n], ve, atol=1e-7)


def test_rk4_fourth_order_nonlinear_self_convergence():
    """Nonlinear kernel + perturbed feedback (smooth RHS): successive differences
    of the final state under step halving shrink by 2^4."""
    x0, v0 = random_config(5, 6, 2, X0=1.0, V0=2.0)
    ctl = C.Perturbed(alpha=0.7, beta=1.5, eps=0.5)
    finals = []
    for dt in [0.2, 0.1, 0.05, 0.025, 0.0125]:
        r = simulate(x0, v0, ctl, kernel=K.CuckerSmale(1.7), dt=dt, t_end=2.0,
                     store="observables")
        finals.append(np.concatenate([r.x_final.ravel(), r.v_final.ravel()]))
    diffs = np.array([np.abs(finals[i] - finals[i + 1]).max() for i in range(len(finals) - 1)])
    dts = np.array([0.2, 0.1, 0.05, 0.025])
    slope = np.polyfit(np.log(dts), np.log(diffs), 1)[0]
    assert abs(slope - 4.0) < 0.3, f"self-convergence order {slope:.3f}, diffs {diffs}"


# ---------------------------------------------------------------------------
# the Result is internally consistent and starts at the initial datum
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_result_observables_match_state(backend):
    x0, v0 = random_config(2, 5, 3)
    r = simulate(x0, v0, C.Local(R=1.0), dt=0.05, t_end=1.0, backend=backend)
    np.testing.assert_array_equal(r.x[0], x0)
    np.testing.assert_array_equal(r.v[0], v0)
    np.testing.assert_allclose(r.t, 0.05 * np.arange(21), rtol=0, atol=1e-14)
    np.testing.assert_allclose(r.X, spread_pairwise(r.x), rtol=1e-12, atol=0)
    np.testing.assert_allclose(r.V, spread_pairwise(r.v), rtol=1e-12, atol=0)
    np.testing.assert_allclose(r.vbar, r.v.mean(axis=-2), rtol=0, atol=1e-14)
    np.testing.assert_array_equal(r.x_final, r.x[-1])
    np.testing.assert_array_equal(r.v_final, r.v[-1])
    # x0 and v0 are not modified in place
    x1, v1 = random_config(2, 5, 3)
    np.testing.assert_array_equal(x0, x1)
    np.testing.assert_array_equal(v0, v1)
    # save_every subsamples the same trajectory; store="observables" keeps the same numbers
    s = simulate(x0, v0, C.Local(R=1.0), dt=0.05, t_end=1.0, save_every=4, backend=backend)
    np.testing.assert_array_equal(s.x, r.x[::4])
    np.testing.assert_array_equal(s.t, r.t[::4])
    o = simulate(x0, v0, C.Local(R=1.0), dt=0.05, t_end=1.0, store="observables",
                 backend=backend)
    assert o.x is None and o.v is None
    np.testing.assert_array_equal(o.X, r.X)
    np.testing.assert_array_equal(o.V, r.V)
    np.testing.assert_array_equal(o.x_final, r.x_final)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_zero_horizon_returns_initial_state(backend):
    """t_end = 0 is accepted (t_end in [0, inf)); the only saved state is the datum."""
    x0, v0 = random_config(4, 3, 2, X0=2.0, V0=0.5)
    r = simulate(x0, v0, C.Total(1.0), dt=0.1, t_end=0.0, backend=backend)
    assert r.t.shape == (1,)
    np.testing.assert_array_equal(r.x_final, x0)
    np.testing.assert_array_equal(
        r.x[0], x0, err_msg="BUG: simulate(t_end=0) returns a zero-filled x[0] instead of x0 "
                            "(integrate.simulate skips saving step 0 when nsave == 1)")
    np.testing.assert_allclose(r.X[0], 2.0, rtol=1e-12,
                               err_msg="BUG: simulate(t_end=0) reports X(0) = 0, not X0")
    np.testing.assert_allclose(r.V[0], 0.5, rtol=1e-12,
                               err_msg="BUG: simulate(t_end=0) reports V(0) = 0, not V0")


# ---------------------------------------------------------------------------
# mean velocity: conserved (Remark rem:derivative_mean) or moving as predicted
# ---------------------------------------------------------------------------
CONSERVING = {
    "uncontrolled": C.Uncontrolled(),
    "total": C.Total(2.0),
    "local_sym": C.Local(R=0.9, gamma=1.5, form="symmetric"),
    "weighted_psieps": C.Weighted(C.PsiEps(0.8), gamma=1.5),
    "weighted_psirtheta": C.Weighted(C.PsiRTheta(R=0.5, theta=2.0), gamma=1.5),
}


@pytest.mark.parametrize("name", list(CONSERVING))
@given(seed=seeds, N=st.integers(2, 6), d=st.integers(1, 3), delta=st.sampled_from([0.0, 1.0, 1.7]))
def test_mean_velocity_conserved(name, seed, N, d, delta):
    x0, v0 = random_config(seed, N, d, X0=1.0, V0=1.5)
    v0 = v0 + np.linspace(-1.0, 2.0, d)  # a non-zero mean
    r = simulate(x0, v0, CONSERVING[name], kernel=K.CuckerSmale(delta), dt=0.05, t_end=1.5)
    drift = np.abs(r.v.mean(axis=-2) - v0.mean(0)).max()
    assert drift < 1e-12, f"{name}: vbar drifted by {drift:.3e}"
    assert np.abs(r.vbar - v0.mean(0)).max() < 1e-12
    # then x-bar moves on a straight line
    np.testing.assert_allclose(r.x.mean(axis=-2), x0.mean(0) + r.t[:, None] * v0.mean(0),
                               rtol=0, atol=1e-11)


def _simpson_cumulative_even(f, dt):
    """int_0^{t_{2m}} f for every even index 2m, composite Simpson (f: (T, ...))."""
    out = [np.zeros_like(f[0])]
    for m in range(1, (len(f) - 1) // 2 + 1):
        out.append(out[-1] + dt / 3.0 * (f[2 * m - 2] + 4 * f[2 * m - 1] + f[2 * m]))
    return np.array(out)


def test_leader_mean_velocity_closed_form():
    """Constant kernel: d v_L/dt = vbar - v_L, d vbar/dt = gamma q (v_L - vbar), so
    w = v_L - vbar decays like e^{-(1 + gamma q) t} and
    vbar(t) = vbar0 + gamma q w0 (1 - e^{-(1+gamma q) t}) / (1 + gamma q)."""
    x0, v0 = random_config(21, 6, 2)
    gamma, q, lead = 1.3, 0.4, 4
    r = simulate(x0, v0, C.Leader(q=q, gamma=gamma, leader=lead), kernel=K.CuckerSmale(0.0),
                 dt=0.01, t_end=3.0)
    g = gamma * q
    w0 = v0[lead] - v0.mean(0)
    assert np.linalg.norm(w0) > 0.1
    expect = v0.mean(0) + g * w0 * (1 - np.exp(-(1 + g) * r.t))[:, None] / (1 + g)
    np.testing.assert_allclose(r.vbar, expect, rtol=0, atol=1e-9)


@pytest.mark.parametrize("lead", [0, 3])
def test_leader_mean_velocity_identity(lead):
    """d vbar/dt = gamma q (v_leader - vbar), integrated along the saved trajectory."""
    x0, v0 = random_config(8, 5, 2, X0=2.0, V0=1.0)
    gamma, q, dt = 1.0, 0.6, 0.01
    r = simulate(x0, v0, C.Leader(q=q, gamma=gamma, leader=lead), dt=dt, t_end=2.0)
    rate = gamma * q * (r.v[:, lead] - r.v.mean(axis=-2))
    integral = _simpson_cumulative_even(rate, dt)
    moved = r.vbar[::2] - r.vbar[0]
    assert np.abs(moved[-1]).max() > 1e-2
    np.testing.assert_allclose(moved, integral, rtol=0, atol=1e-8)


def test_perturbed_mean_velocity_drift():
    """Proposition prop:derivative_mean with the section 6 sign: d vbar/dt = -beta mean(Delta)."""
    x0, v0 = random_config(9, 5, 2, X0=3.0, V0=1.0)
    alpha, beta, eps, dt = 0.5, 3.0, 0.8, 0.005
    r = simulate(x0, v0, C.Perturbed(alpha=alpha, beta=beta, eps=eps), dt=dt, t_end=1.0)
    rate = np.array([-beta * structured_delta(x, v, eps).mean(0) for x, v in zip(r.x, r.v)])
    integral = _simpson_cumulative_even(rate, dt)
    moved = r.vbar[::2] - r.vbar[0]
    assert np.abs(moved[-1]).max() > 1e-2, "mean velocity should not be conserved here"
    np.testing.assert_allclose(moved, integral, rtol=0, atol=1e-8)


def test_deviated_uniform_control():
    """Remark after Corollary cor:noperp_convergence: the same deviation c for every
    agent.  Then vbar(t) = vbar0 - beta c t exactly and V decays at least like
    e^{-2 alpha t} (Theorem th:perpbound_convergence with phi = 0)."""
    x0, v0 = random_config(13, 5, 2, X0=4.0, V0=1.0)
    c = np.array([0.3, -0.2])
    alpha, beta = 0.8, 2.0
    ctl = C.Perturbed(alpha=alpha, beta=beta, delta_fn=lambda x, v: np.broadcast_to(c, v.shape))
    r = simulate(x0, v0, ctl, dt=0.05, t_end=3.0)
    np.testing.assert_allclose(r.vbar, v0.mean(0) - beta * c * r.t[:, None], rtol=0, atol=1e-12)
    assert np.all(r.V <= r.V[0] * np.exp(-2 * alpha * r.t) * (1 + 1e-9))


# ---------------------------------------------------------------------------
# decay of V
# ---------------------------------------------------------------------------
@given(seed=seeds, N=st.integers(2, 6), d=st.integers(1, 3), delta=st.sampled_from([0.5, 1.0, 1.7]),
       X0=st.floats(0.01, 20.0), V0=st.floats(0.01, 5.0))
def test_uncontrolled_V_non_increasing(seed, N, d, delta, X0, V0):
    x0, v0 = random_config(seed, N, d, X0, V0)
    r = simulate(x0, v0, kernel=K.CuckerSmale(delta), dt=0.05, t_end=2.0)
    assert np.all(np.diff(r.V) <= 1e-13 * V0), np.diff(r.V).max()


def _rk4_slack(rate, dt, n):
    """RK4 damps y' = -rate y slightly less than the flow (R(z) > e^z for z < 0):
    relative excess of the discrete decay after n steps, per V (squared)."""
    z = -rate * dt
    return (rk4_amplification(z) / math.exp(z)) ** (2 * n) - 1.0


@given(seed=seeds, N=st.integers(2, 6), d=st.integers(1, 3), gamma=st.floats(0.1, 3.0),
       X0=st.floats(0.01, 400.0), V0=st.floats(0.01, 5.0))
def test_total_feedback_V_bound(seed, N, d, gamma, X0, V0):
    """Corollary cor:noperp_convergence / Lemma bigv_growth with beta = 0: V(t) <= V0 e^{-2 gamma t}."""
    x0, v0 = random_config(seed, N, d, X0, V0)
    dt, T = 0.05, 3.0
    r = simulate(x0, v0, C.Total(gamma), dt=dt, t_end=T)
    n = np.arange(len(r.t))
    bound = V0 * np.exp(-2 * gamma * r.t) * (1 + _rk4_slack(gamma, dt, n) + 1e-12)
    assert np.all(r.V <= bound), (r.V / bound).max()


@given(seed=seeds, N=st.integers(2, 6), d=st.integers(1, 3), gamma=st.floats(0.1, 3.0),
       q=st.floats(0.05, 1.0), lead=st.integers(0, 5), X0=st.floats(0.01, 400.0))
def test_leader_V_bound(seed, N, d, gamma, q, lead, X0):
    """Section 4 leader estimate in section 6 units: V(t) <= V0 e^{-2 gamma q t}."""
    lead = lead % N
    x0, v0 = random_config(seed, N, d, X0, 1.0)
    dt, T = 0.05, 3.0
    r = simulate(x0, v0, C.Leader(q=q, gamma=gamma, leader=lead), dt=dt, t_end=T)
    n = np.arange(len(r.t))
    g = gamma * q
    bound = np.exp(-2 * g * r.t) * (1 + _rk4_slack(g, dt, n) + 1e-12)
    assert np.all(r.V <= bound), (r.V / bound).max()


def test_leader_V_bound_is_sharp_for_far_agents():
    """With agents so far apart that a(r) ~ 0, only the leader term acts and the rate
    2 gamma q is attained (V(t) / (V0 e^{-2 gamma q t}) stays near 1)."""
    x0, v0 = random_config(3, 4, 2, X0=1e10, V0=1.0)
    gamma, q = 1.0, 0.5
    r = simulate(x0, v0, C.Leader(q=q, gamma=gamma, leader=1), dt=0.01, t_end=2.0)
    ratio = r.V / np.exp(-2 * gamma * q * r.t)
    assert np.all(ratio <= 1 + 1e-9) and ratio[-1] > 0.99


# ---------------------------------------------------------------------------
# Lemma bigv_growth: exact identity and the inequality eq. maintool
# ---------------------------------------------------------------------------
@given(seed=seeds, N=st.integers(2, 7), d=st.integers(1, 3), delta=st.sampled_from([0.0, 0.5, 1.0, 1.7]),
       alpha=st.floats(0.0, 3.0), beta=st.floats(0.0, 10.0), eps=st.floats(0.0, 2.0),
       X0=st.floats(0.01, 50.0))
def test_bigv_growth_identity_and_maintool(seed, N, d, delta, alpha, beta, eps, X0):
    x, v = random_config(seed, N, d, X0, 1.0)
    kern, ctl = K.CuckerSmale(delta), C.Perturbed(alpha=alpha, beta=beta, eps=eps)
    dV = dVdt_from_rhs(kern, ctl, x, v)
    # decomposition eq. derivative_bigv / controlterm with the section 6 sign
    r = dists(x)
    a = (1.0 + r * r) ** (-delta)
    vperp = v - v.mean(0)
    V = (vperp ** 2).sum() / N
    Delta = structured_delta(x, v, eps)
    pair = ((v[:, None, :] - v[None, :, :]) ** 2).sum(-1)
    pert = 2 * beta / N * float((Delta * vperp).sum())
    decomp = -(a * pair).sum() / N ** 2 - 2 * alpha * V - pert
    scale = 1.0 + abs(pert) + 2 * alpha * V + (a * pair).sum() / N ** 2
    assert abs(dV - decomp) <= 1e-12 * scale, (dV, decomp)
    # eq. maintool (sign adapted): a(sqrt(2 N X)) bounds every a(r_ij) from below
    Xnow = (((x - x.mean(0)) ** 2).sum()) / N
    bound = -2 * (1.0 + 2 * N * Xnow) ** (-delta) * V - 2 * alpha * V - pert
    assert dV <= bound + 1e-12 * scale, (dV, bound)


def test_dVdt_identity_matches_integrator():
    """The identity above against a one-sided second-order difference of V from simulate."""
    x0, v0 = random_config(17, 5, 2, X0=1.0, V0=1.0)
    ctl = C.Perturbed(alpha=0.5, beta=2.0, eps=0.4)
    h = 1e-3
    r = simulate(x0, v0, ctl, dt=h, t_end=2 * h)
    fd = (-3 * r.V[0] + 4 * r.V[1] - r.V[2]) / (2 * h)
    exact = dVdt_from_rhs(K.CuckerSmale(1.0), ctl, x0, v0)
    assert abs(fd - exact) < 1e-5 * (1 + abs(exact)), (fd, exact)


# ---------------------------------------------------------------------------
# Theorem HaHaKimExtended: the Lyapunov functional of its (corrected) proof
# ---------------------------------------------------------------------------
def lyapunov_local_delta1(X, V, N, gamma, R):
    """L = sqrt(V) + int_{sqrt X(0)}^{sqrt X} (a(sqrt(2N) r) + gamma chi(sqrt(2N) r <= R)) dr
    for a(r) = 1/(1 + r^2), in closed form; gamma N/eta >= gamma since eta <= N."""
    c = math.sqrt(2 * N)
    s = np.sqrt(X)
    s0 = s[0]
    kern = (np.arctan(c * s) - np.arctan(c * s0)) / c
    cap = R / c
    ctrl = gamma * (np.minimum(s, cap) - min(s0, cap))
    return np.sqrt(V) + kern + ctrl


@given(seed=seeds, N=st.integers(3, 6), d=st.integers(1, 3), gamma=st.floats(0.0, 3.0),
       R=st.floats(0.0, 4.0), X0=st.floats(0.01, 4.0), V0=st.floats(0.01, 4.0))
def test_hahakim_extended_lyapunov_non_increasing(seed, N, d, gamma, R, X0, V0):
    x0, v0 = random_config(seed, N, d, X0, V0)
    r = simulate(x0, v0, C.Local(R=R, gamma=gamma, form="symmetric"), dt=0.01, t_end=3.0)
    L = lyapunov_local_delta1(r.X, r.V, N, gamma, R)
    assert np.all(np.diff(L) <= 1e-9 * (1 + L[0])), np.diff(L).max()


@pytest.mark.parametrize("form", ["mean", "symmetric"])
@pytest.mark.parametrize("R", [0.0, 0.6, 50.0])
def test_two_agents_lyapunov_constant_when_separating(form, R):
    """N = 2, v_1 - v_2 parallel to x_1 - x_2 and separating: every inequality of the
    proof is an equality (NOTES: the bound is sharp there), so L is conserved.
    R = 0.6 makes the pair leave the control radius during the run."""
    x0 = np.array([[0.1, 0.2], [-0.1, 0.0]])          # |x1 - x2| = 0.2828 < 0.6
    e = (x0[0] - x0[1]) / np.linalg.norm(x0[0] - x0[1])
    v0 = np.array([0.3 + 0.4 * e, 0.3 - 0.4 * e])     # relative speed 0.8, separating
    gamma, dt = 0.7, 0.001
    r = simulate(x0, v0, C.Local(R=R, gamma=gamma, form=form), dt=dt, t_end=3.0)
    L = lyapunov_local_delta1(r.X, r.V, 2, gamma, R)
    # a discontinuous control (the pair crossing R) costs O(dt) once, otherwise O(dt^4)
    tol = 1e-3 if R == 0.6 else 1e-9
    sep = np.linalg.norm(r.x[:, 0] - r.x[:, 1], axis=-1)
    if R == 0.6:
        assert sep[0] < R < sep[-1]
    assert np.all(np.diff(sep) > 0)
    np.testing.assert_allclose(L, L[0], rtol=0, atol=tol)


@given(R=st.floats(0.0, 3.0), gamma=st.floats(0.0, 3.0), seed=seeds, d=st.integers(1, 3))
def test_two_agents_mean_equals_symmetric(R, gamma, seed, d):
    """For N = 2 the true local mean and the symmetrised control coincide."""
    x0, v0 = random_config(seed, 2, d, 0.5, 1.0)
    a = simulate(x0, v0, C.Local(R=R, gamma=gamma, form="mean"), dt=0.05, t_end=2.0)
    b = simulate(x0, v0, C.Local(R=R, gamma=gamma, form="symmetric"), dt=0.05, t_end=2.0)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-14)
    np.testing.assert_allclose(a.v, b.v, rtol=0, atol=1e-14)


# ---------------------------------------------------------------------------
# true local mean versus the symmetrised control (NOTES, "Local radius R")
# ---------------------------------------------------------------------------
def _star_configuration(k=5, R=1.0):
    """errata.star_configuration (the local-mean erratum's counterexample): a centre
    with k leaves at 0.95 R (leaf-leaf distance 2 (0.95 R) sin(pi/k) > R for k = 5) plus two far agents balancing the mean velocity;
    velocities along e1, 1 at the centre and c* = 1/(k+1) + 1/2 (the maximiser of f(c)
    below) at the leaves."""
    from replication.claims.errata import star_configuration
    x, v = star_configuration(k, R)
    return x, v, 1.0 / (k + 1) + 0.5


def test_true_local_mean_can_increase_V():
    k, R, gamma = 5, 1.0, 1.0
    x, v, cstar = _star_configuration(k, R)
    N = x.shape[0]
    r = dists(x)
    off = r[~np.eye(N, dtype=bool)]
    assert np.isclose(r[0, 1:k + 1], 0.95 * R).all() and (r[1:k + 1, 1:k + 1][~np.eye(k, dtype=bool)] > R).all()
    assert np.allclose(v.mean(0), 0.0) and (off > 0).all()
    # control part of dV/dt: (2 gamma / N) (w^T P w - |w|^2), w = v_perp, P the local-mean
    # matrix; on the star with w = (1, c, ..., c), f(c*) = 1/(k+1) - 1 + k c*^2 / 2 > 0
    f = 1.0 / (k + 1) - 1.0 + k * cstar ** 2 / 2
    assert f > 0
    ctl = C.Local(R=R, gamma=gamma, form="mean")
    u = ctl.u(x[None], v[None], r[None])[0]
    ctrl_part = 2.0 / N * float((u * (v - v.mean(0))).sum())
    np.testing.assert_allclose(ctrl_part, 2 * gamma / N * f, rtol=1e-12)
    kern = K.CuckerSmale(1.0)
    assert dVdt_from_rhs(kern, ctl, x, v) > 0, "the true local mean should increase V here"
    sym = C.Local(R=R, gamma=gamma, form="symmetric")
    assert dVdt_from_rhs(kern, sym, x, v) < 0
    # and along the integrated flow
    res = simulate(x, v, ctl, dt=0.01, t_end=0.1)
    assert res.V[-1] > res.V[0] and np.all(np.diff(res.V) > 0)
    res_s = simulate(x, v, sym, dt=0.01, t_end=0.1)
    assert np.all(np.diff(res_s.V) < 0)
    # the true local mean does not conserve vbar either (NOTES), the symmetric form does
    assert np.abs(res.vbar[-1] - res.vbar[0]).max() > 1e-3
    assert np.abs(res_s.vbar[-1] - res_s.vbar[0]).max() < 1e-13


@given(seed=seeds, N=st.integers(2, 8), d=st.integers(1, 3), R=st.floats(0.0, 3.0),
       gamma=st.floats(0.0, 5.0), delta=st.sampled_from([0.0, 1.0, 1.7]), X0=st.floats(0.01, 10.0))
def test_symmetric_local_never_increases_V(seed, N, d, R, gamma, delta, X0):
    """eq. maintrick: the symmetrised control is a symmetric weight matrix, so its
    contribution -(gamma/(eta N)) sum chi_ij |v_i - v_j|^2 <= 0."""
    x, v = random_config(seed, N, d, X0, 1.0)
    dV = dVdt_from_rhs(K.CuckerSmale(delta), C.Local(R=R, gamma=gamma, form="symmetric"), x, v)
    assert dV <= 1e-14
    r = dists(x)
    chi = (r <= R).astype(float)
    eta = chi.sum(1).max()
    pair = ((v[:, None, :] - v[None, :, :]) ** 2).sum(-1)
    a = (1 + r * r) ** (-delta)
    expect = -(a * pair).sum() / N ** 2 - gamma / (eta * N) * (chi * pair).sum()
    assert abs(dV - expect) <= 1e-12 * (1 + abs(expect))


# ---------------------------------------------------------------------------
# limits R = 0 and R = inf (end of section 5, Omega_CS = {0}, Omega_U = {inf})
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("form", ["mean", "symmetric"])
def test_local_radius_limits(form, backend):
    x0, v0 = random_config(31, 6, 2, X0=1.0, V0=1.0)
    kw = dict(dt=0.05, t_end=2.0, backend=backend)
    zero = simulate(x0, v0, C.Local(R=0.0, gamma=2.0, form=form), **kw)
    none = simulate(x0, v0, C.Uncontrolled(), **kw)
    # numpy: chi = identity, so u = v_i - v_i = 0 bit for bit; the compiled path folds
    # the control sums into the kernel loop (fastmath), which costs an ulp or so
    tol = 0.0 if backend == "numpy" else 1e-13
    np.testing.assert_allclose(zero.x, none.x, rtol=0, atol=tol)
    np.testing.assert_allclose(zero.v, none.v, rtol=0, atol=tol)
    inf = simulate(x0, v0, C.Local(R=INF, gamma=2.0, form=form), **kw)
    tot = simulate(x0, v0, C.Total(2.0), **kw)
    np.testing.assert_allclose(inf.x, tot.x, rtol=0, atol=1e-13)
    np.testing.assert_allclose(inf.v, tot.v, rtol=0, atol=1e-13)


def test_weighted_family_limits():
    """psi_eps: eps = 0 is uniform (total) feedback, eps = inf plain CS (NOTES: the
    paper swaps Omega_CS and Omega_U); psi_{R, inf} = chi_[0, R] is the symmetric local
    control (a numpy path against the compiled one)."""
    x0, v0 = random_config(32, 5, 2, X0=1.0, V0=1.0)
    kw = dict(dt=0.05, t_end=2.0)
    np.testing.assert_allclose(simulate(x0, v0, C.Weighted(C.PsiEps(0.0), 1.5), **kw).x,
                               simulate(x0, v0, C.Total(1.5), **kw).x, rtol=0, atol=1e-13)
    np.testing.assert_allclose(simulate(x0, v0, C.Weighted(C.PsiEps(INF), 1.5), **kw).x,
                               simulate(x0, v0, C.Uncontrolled(), **kw).x, rtol=0, atol=1e-13)
    np.testing.assert_allclose(
        simulate(x0, v0, C.Weighted(C.PsiRTheta(R=1.0, theta=INF), 1.5), **kw).x,
        simulate(x0, v0, C.Local(R=1.0, gamma=1.5, form="symmetric"), **kw).x,
        rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------
# symmetries of eq. (cuckersmale): relabelling, translation, Galilean shift
# ---------------------------------------------------------------------------
SYMMETRY_CONTROLS = {
    "uncontrolled": lambda N: C.Uncontrolled(),
    "total": lambda N: C.Total(1.2),
    "leader": lambda N: C.Leader(q=0.4, gamma=1.1, leader=N - 1),
    "perturbed": lambda N: C.Perturbed(alpha=0.6, beta=2.0, eps=0.5),
    "local_mean": lambda N: C.Local(R=1.0137, gamma=1.4, form="mean"),
    "local_sym": lambda N: C.Local(R=1.0137, gamma=1.4, form="symmetric"),
    "weighted": lambda N: C.Weighted(C.PsiRTheta(R=0.7311, theta=2.0), gamma=1.0),
}


@given(name=st.sampled_from(sorted(SYMMETRY_CONTROLS)), seed=seeds, N=st.integers(2, 6),
       d=st.integers(1, 3), perm_seed=seeds)
def test_relabelling_invariance(name, seed, N, d, perm_seed):
    x0, v0 = random_config(seed, N, d, 1.0, 1.0)
    perm = np.random.default_rng(perm_seed).permutation(N)
    ctl = SYMMETRY_CONTROLS[name](N)
    if isinstance(ctl, C.Leader):
        # new agent i is old agent perm[i]: the old leader is now at argwhere(perm == leader)
        ctl_p = C.Leader(q=ctl.q, gamma=ctl.gamma, leader=int(np.argmax(perm == ctl.leader)))
    else:
        ctl_p = ctl
    a = simulate(x0, v0, ctl, dt=0.05, t_end=1.0)
    b = simulate(x0[perm], v0[perm], ctl_p, dt=0.05, t_end=1.0)
    np.testing.assert_allclose(b.x, a.x[:, perm], rtol=0, atol=1e-11)
    np.testing.assert_allclose(b.v, a.v[:, perm], rtol=0, atol=1e-11)


@given(name=st.sampled_from(sorted(SYMMETRY_CONTROLS)), seed=seeds, N=st.integers(2, 6),
       d=st.integers(1, 3), shift=st.floats(-5.0, 5.0), vshift=st.floats(-3.0, 3.0))
def test_translation_and_galilean_invariance(name, seed, N, d, shift, vshift):
    x0, v0 = random_config(seed, N, d, 1.0, 1.0)
    c = shift * np.linspace(1.0, -0.5, d)
    w = vshift * np.linspace(-0.3, 1.0, d)
    ctl = SYMMETRY_CONTROLS[name](N)
    a = simulate(x0, v0, ctl, dt=0.05, t_end=1.0)
    b = simulate(x0 + c, v0, ctl, dt=0.05, t_end=1.0)
    np.testing.assert_allclose(b.x, a.x + c, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.v, a.v, rtol=0, atol=1e-10)
    g = simulate(x0, v0 + w, ctl, dt=0.05, t_end=1.0)
    np.testing.assert_allclose(g.v, a.v + w, rtol=0, atol=1e-10)
    np.testing.assert_allclose(g.x, a.x + a.t[:, None, None] * w, rtol=0, atol=1e-10)
    np.testing.assert_allclose(g.V, a.V, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(g.X, a.X, rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------------------
# initial conditions (section 6, first display)
# ---------------------------------------------------------------------------
@given(seed=seeds, N=st.integers(2, 30), d=st.integers(1, 3), batch=st.one_of(st.none(), st.integers(1, 5)),
       X0=st.floats(1e-6, 1e6), V0=st.floats(1e-6, 1e6))
def test_initial_conditions_hit_targets(seed, N, d, batch, X0, V0):
    x, v = initial_conditions(seed, batch, N, d, X0, V0)
    shape = (N, d) if batch is None else (batch, N, d)
    assert x.shape == shape and v.shape == shape
    np.testing.assert_allclose(spread_pairwise(x), X0, rtol=1e-12)
    np.testing.assert_allclose(spread_pairwise(v), V0, rtol=1e-12)
    # same seed, other targets: the same draw rescaled, x(X0) = sqrt(X0) x(1)
    x1, v1 = initial_conditions(seed, batch, N, d, 1.0, 1.0)
    np.testing.assert_allclose(x, math.sqrt(X0) * x1, rtol=1e-12, atol=0)
    np.testing.assert_allclose(v, math.sqrt(V0) * v1, rtol=1e-12, atol=0)


def test_initial_conditions_determinism_and_per_run_targets():
    a = initial_conditions(5, 4, 3, 2, 1.0, 2.0)
    b = initial_conditions(5, 4, 3, 2, 1.0, 2.0)
    c = initial_conditions(6, 4, 3, 2, 1.0, 2.0)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.allclose(a[0], c[0])
    g1 = initial_conditions(np.random.default_rng(5), 4, 3, 2, 1.0, 2.0)
    g2 = initial_conditions(np.random.SeedSequence(5), 4, 3, 2, 1.0, 2.0)
    np.testing.assert_array_equal(g1[0], a[0])
    np.testing.assert_array_equal(g2[0], a[0])
    X0 = np.array([0.1, 1.0, 10.0, 1e-4])
    V0 = np.array([3.0, 0.2, 1.0, 7.0])
    x, v = initial_conditions(5, 4, 3, 2, X0, V0)
    np.testing.assert_allclose(spread_pairwise(x), X0, rtol=1e-12)
    np.testing.assert_allclose(spread_pairwise(v), V0, rtol=1e-12)
    single = initial_conditions(5, None, 3, 2, 1.0, 2.0)
    assert single[0].shape == (3, 2)
    np.testing.assert_array_equal(single[0], a[0][0])


def test_initial_conditions_zero_targets():
    x, v = initial_conditions(1, 2, 4, 2, 0.0, 0.0)
    assert np.all(x == 0) and np.all(v == 0)


# ---------------------------------------------------------------------------
# the decay step of the proof of Theorem HaHaKimExtended, and its conclusion
# ---------------------------------------------------------------------------
WEIGHT_CONTROLS = {
    "local_sym": (lambda R, g: C.Local(R=R, gamma=g, form="symmetric"),
                  lambda R: (lambda r: (r <= R).astype(float))),
    "psi_eps": (lambda R, g: C.Weighted(C.PsiEps(R), gamma=g),
                lambda R: (lambda r: (1.0 + r * r) ** (-R))),
    "psi_r_theta": (lambda R, g: C.Weighted(C.PsiRTheta(R=R, theta=2.5), gamma=g),
                    lambda R: (lambda r: np.where(r <= R, 1.0, 1.0 / (np.maximum(r - R, 0) + 1.0) ** 2.5))),
}


@given(name=st.sampled_from(sorted(WEIGHT_CONTROLS)), seed=seeds, N=st.integers(2, 7),
       d=st.integers(1, 3), R=st.floats(0.0, 3.0), gamma=st.floats(0.0, 3.0),
       delta=st.sampled_from([0.0, 0.5, 1.0, 1.7]), X0=st.floats(0.01, 5.0))
def test_hahakim_extended_decay_inequality(name, seed, N, d, R, gamma, delta, X0):
    """dV/dt <= -2 (a(sqrt(2NX)) + gamma N/eta psi(sqrt(2NX))) V, with eta = max_i sum_k psi(r_ik)."""
    make, psi_of = WEIGHT_CONTROLS[name]
    psi = psi_of(R)
    x, v = random_config(seed, N, d, X0, 1.0)
    dV = dVdt_from_rhs(K.CuckerSmale(delta), make(R, gamma), x, v)
    r = dists(x)
    eta = psi(r).sum(1).max()
    rmax = math.sqrt(2 * N * (((x - x.mean(0)) ** 2).sum() / N))
    assert r.max() <= rmax * (1 + 1e-12)          # eq. distance_est
    V = ((v - v.mean(0)) ** 2).sum() / N
    bound = -2 * ((1 + rmax ** 2) ** (-delta) + gamma * N / eta * float(psi(np.array(rmax)))) * V
    assert dV <= bound + 1e-12 * (1 + abs(bound)), (dV, bound)


def _G(s, N, gamma, R):
    """Antiderivative of a(sqrt(2N) s) + gamma chi(sqrt(2N) s <= R) for delta = 1."""
    c = math.sqrt(2 * N)
    return math.atan(c * s) / c + gamma * min(s, R / c)


@given(seed=seeds, N=st.integers(2, 6), d=st.integers(1, 3), gamma=st.floats(0.0, 2.0),
       R=st.floats(0.0, 5.0), X0=st.floats(0.005, 2.0), frac=st.floats(0.05, 0.95))
def test_hahakim_extended_conclusion(seed, N, d, gamma, R, X0, frac):
    """Under eq. HaHaKimLarge (with gamma N/||eta|| >= gamma): X(t) <= Xbar for all t,
    where sqrt(V0) = int_{sqrt X0}^{sqrt Xbar} (a + gamma chi), and then
    V(t) <= V0 exp(-2 (a(sqrt(2N Xbar)) + gamma chi(sqrt(2N Xbar) <= R)) t)."""
    c = math.sqrt(2 * N)
    s0 = math.sqrt(X0)
    total = (math.pi / 2 - math.atan(c * s0)) / c + gamma * max(0.0, R / c - s0)
    V0 = (frac * total) ** 2
    lo, hi = s0, s0 + 1.0
    while _G(hi, N, gamma, R) - _G(s0, N, gamma, R) < math.sqrt(V0):
        hi = 2 * hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _G(mid, N, gamma, R) - _G(s0, N, gamma, R) < math.sqrt(V0) else (lo, mid)
    Xbar = hi * hi
    x0, v0 = random_config(seed, N, d, X0, V0)
    dt, T = 0.02, 4.0
    res = simulate(x0, v0, C.Local(R=R, gamma=gamma, form="symmetric"), dt=dt, t_end=T)
    assert res.X.max() <= Xbar * (1 + 1e-9), (res.X.max(), Xbar)
    rate = 1.0 / (1.0 + 2 * N * Xbar) + (gamma if c * hi <= R else 0.0)
    slack = _rk4_slack(1.0 + gamma, dt, np.arange(len(res.t)))
    assert np.all(res.V <= V0 * np.exp(-2 * rate * res.t) * (1 + slack + 1e-12))


# ---------------------------------------------------------------------------
# section 4 with the paper's own sign (+ beta Delta) through a user delta_fn
# ---------------------------------------------------------------------------
@given(seed=seeds, N=st.integers(2, 7), d=st.integers(1, 3), alpha=st.floats(0.0, 3.0),
       beta=st.floats(0.0, 3.0), eps=st.floats(0.0, 2.0), X0=st.floats(0.01, 5.0))
def test_suff_cond_consensus_estimate(seed, N, d, alpha, beta, eps, X0):
    """Theorem th:suff_cond_consensus, eq. decayperp, for Delta_i = sum_j omega_ij v_j^perp
    with a symmetric omega (Remark re:corollary_phi: omega = phi(r)/eta, eta = max row sum).
    The package subtracts beta Delta, so the paper's +beta Delta is delta_fn = -Delta."""

    def omega(x):
        r = np.sqrt(((x[..., :, None, :] - x[..., None, :, :]) ** 2).sum(-1))
        phi = (1.0 + r * r) ** (-eps)
        return phi / phi.sum(-1).max(-1)[..., None, None]

    def minus_delta(x, v):
        return -np.einsum("...ij,...jk->...ik", omega(x), v - v.mean(-2, keepdims=True))

    x, v = random_config(seed, N, d, X0, 1.0)
    ctl = C.Perturbed(alpha=alpha, beta=beta, delta_fn=minus_delta)
    dV = dVdt_from_rhs(K.CuckerSmale(1.0), ctl, x, v)
    w = omega(x)
    I, S = w.min(), w.sum(1).max()
    V = ((v - v.mean(0)) ** 2).sum() / N
    Xn = ((x - x.mean(0)) ** 2).sum() / N
    bound = -2 / (1 + 2 * N * Xn) * V + 2 * (beta * (S - N * I) - alpha) * V
    assert dV <= bound + 1e-12 * (1 + abs(bound) + beta * V), (dV, bound)


def test_perturbed_limits_in_eps():
    """eps = 0: omega = 1, eta_i = 1, Delta_i = sum_j v_j^perp = 0, i.e. total feedback
    with gain alpha.  eps large and agents apart: omega -> identity, eta_i -> 1/N,
    Delta_i -> N v_i^perp, i.e. total feedback with gain alpha + N beta."""
    x0, v0 = random_config(40, 5, 2, X0=4.0, V0=1.0)
    r = dists(x0)
    assert r[~np.eye(5, dtype=bool)].min() > 0.5
    kw = dict(dt=0.01, t_end=1.0)
    np.testing.assert_allclose(simulate(x0, v0, C.Perturbed(alpha=0.7, beta=3.0, eps=0.0), **kw).v,
                               simulate(x0, v0, C.Total(0.7), **kw).v, rtol=0, atol=1e-12)
    big = simulate(x0, v0, C.Perturbed(alpha=0.7, beta=0.3, eps=400.0), **kw)
    ref = simulate(x0, v0, C.Total(0.7 + 5 * 0.3), **kw)
    np.testing.assert_allclose(big.v, ref.v, rtol=0, atol=1e-9)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_progress_chunking_and_repeats_do_not_change_results(backend):
    """progress=True integrates in chunks; the numbers must be those of one sweep,
    and a rerun must reproduce them bit for bit."""
    x0, v0 = initial_conditions(0, 3, 4, 2, 1.0, 1.0)
    kw = dict(dt=0.05, t_end=15.0, save_every=3, backend=backend)
    a = simulate(x0, v0, C.Local(R=1.0), **kw)
    b = simulate(x0, v0, C.Local(R=1.0), progress=True, **kw)
    c = simulate(x0, v0, C.Local(R=1.0), progress=True, store="observables", **kw)
    again = simulate(x0, v0, C.Local(R=1.0), **kw)
    for attr in ("x", "v", "X", "V", "vbar", "x_final"):
        np.testing.assert_array_equal(getattr(b, attr), getattr(a, attr), err_msg=attr)
        np.testing.assert_array_equal(getattr(again, attr), getattr(a, attr), err_msg=attr)
    for attr in ("X", "V", "vbar", "x_final", "v_final"):
        np.testing.assert_array_equal(getattr(c, attr), getattr(a, attr), err_msg=attr)
