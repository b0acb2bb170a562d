"""Tests of replication.theory: closed forms vs quadrature, monotonicity, limits,
the psi_{R,theta} erratum, the exact two-agent criterion, decay rates, validation."""
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st
from scipy import integrate

from replication import theory

X0s = st.floats(0.0, 20.0)
Ns = st.integers(2, 500)
deltas = st.floats(0.55, 6.0)
Rs = st.floats(0.0, 30.0)
gammas = st.floats(0.0, 5.0)
thetas = st.floats(1.2, 8.0)


def close(a, b, rtol=1e-8, atol=1e-12):
    return np.allclose(a, b, rtol=rtol, atol=atol)


def cs(delta):
    return lambda u: (1.0 + u * u) ** (-delta)


def psi_R_theta_fn(R, theta):
    return lambda u: 1.0 if u <= R else (u - R + 1.0) ** (-theta)


def chi_fn(R):
    return lambda u: 1.0 if u <= R else 0.0


# --------------------------------------------------------------------------- HHK closed forms

@given(X0s, Ns)
def test_hhk_delta1_arctan_form_and_quadrature(X0, N):
    c = math.sqrt(2 * N)
    closed = (math.pi / 2 - math.atan(math.sqrt(2 * N * X0))) / c
    assert close(theory.hhk_integral(X0, N), closed, rtol=1e-12)
    assert close(theory.hhk_integral(X0, N), theory.integral(cs(1.0), math.sqrt(X0), N), rtol=1e-8)


@given(X0s, Ns, deltas)
def test_hhk_general_delta_incomplete_beta_vs_quadrature(X0, N, delta):
    q = theory.integral(cs(delta), math.sqrt(X0), N)
    assert close(theory.hhk_integral(X0, N, delta), q, rtol=1e-7, atol=1e-14)


@given(X0s, st.integers(2, 50))
def test_general_delta_branch_is_continuous_at_delta_1(X0, N):
    # the incomplete-beta branch just off delta = 1 agrees with the arctan branch
    assert close(theory.hhk_integral(X0, N, 1.0 + 1e-9), theory.hhk_integral(X0, N, 1.0), rtol=1e-6)


def test_hhk_large_X0_no_cancellation():
    X0, N = 1e10, 10
    u0 = math.sqrt(2 * N * X0)
    asym = (1 / u0 - 1 / (3 * u0 ** 3)) / math.sqrt(2 * N)
    assert close(theory.hhk_integral(X0, N), asym, rtol=1e-12)


@given(X0s, Ns, st.floats(0.0, 0.5))
def test_delta_at_most_half_diverges(X0, N, delta):
    assert theory.hhk_integral(X0, N, delta) == np.inf
    assert theory.hhk_v0_max(X0, N, delta) == np.inf
    assert theory.hhk_consensus(X0, 1e300, N, delta)
    # the line integral for two agents diverges too
    assert theory.two_agent_line_integral([1.0, 0.0], [3.0, 0.0], kernel_delta=delta) == np.inf


@given(X0s, Ns, st.floats(0.0, 2.0))
def test_hhk_v0_max_and_consensus(X0, N, frac):
    vmax = theory.hhk_v0_max(X0, N)
    assert close(vmax, theory.hhk_integral(X0, N) ** 2, rtol=1e-14)
    V0 = frac * vmax
    assert bool(theory.hhk_consensus(X0, V0, N)) == (frac <= 1.0) or abs(frac - 1.0) < 1e-12


def test_vectorisation_and_scalar_outputs():
    X0 = np.linspace(0, 3, 7)
    out = theory.hhk_integral(X0, 20)
    assert out.shape == (7,)
    assert close(out, [theory.hhk_integral(x, 20) for x in X0], rtol=1e-15)
    assert np.ndim(theory.hhk_integral(0.3, 20)) == 0
    V0 = np.array([[0.0], [1e-3], [1.0]])
    assert theory.hhk_consensus(X0, V0, 20).shape == (3, 7)
    for fn in (lambda x: theory.local_v0_max(x, 20, 2.0), lambda x: theory.psi_eps_v0_max(x, 20, 2.0),
               lambda x: theory.psi_R_theta_v0_max(x, 20, 2.0, 3.0),
               lambda x: theory.two_agent_v0_max_worst(x, 1.0)):
        assert fn(X0).shape == (7,)
        assert close(fn(X0), [fn(x) for x in X0], rtol=1e-14)


# --------------------------------------------------------------------------- generic quadrature

@given(X0s, st.floats(0.0, 10.0), Ns, deltas)
def test_integral_upper_limit_is_additive(X0, extra, N, delta):
    a = math.sqrt(X0)
    b = a + extra
    k = cs(delta)
    assert close(theory.integral(k, a, N, upper=b) + theory.integral(k, b, N), theory.integral(k, a, N),
                 rtol=1e-8, atol=1e-14)


def test_integral_arrays_and_breaks():
    lows = np.sqrt([0.0, 0.1, 1.0])
    assert close(theory.integral(cs(1.0), lows, 20), theory.hhk_integral(lows ** 2, 20), rtol=1e-9)
    # chi_[0,R] is discontinuous: with the break quad gets it exactly
    for R in (0.5, 2.0, 7.0):
        assert close(theory.integral(chi_fn(R), lows, 20, breaks=[R]),
                     theory.extended_integral_chi(lows ** 2, 20, R), rtol=1e-10, atol=1e-14)


# --------------------------------------------------------------------------- HaHaKimExtended

@given(X0s, Ns, Rs, gammas)
def test_chi_closed_form_vs_quadrature(X0, N, R, gamma):
    q = gamma * theory.integral(chi_fn(R), math.sqrt(X0), N, breaks=[R])
    assert close(theory.extended_integral_chi(X0, N, R, gamma), q, rtol=1e-9, atol=1e-12)


@given(X0s, Ns, st.floats(0.55, 6.0), gammas)
def test_psi_eps_closed_form_vs_quadrature(X0, N, eps, gamma):
    q = gamma * theory.integral(cs(eps), math.sqrt(X0), N)
    assert close(theory.extended_integral_psi_eps(X0, N, eps, gamma), q, rtol=1e-7, atol=1e-14)


@given(X0s, Ns, gammas)
def test_psi_eps_limits(X0, N, gamma):
    assert theory.extended_integral_psi_eps(X0, N, np.inf, gamma) == 0.0  # psi_inf = chi_{0}: plain CS
    assert theory.psi_eps_v0_max(X0, N, np.inf, gamma) == theory.hhk_v0_max(X0, N)
    expected = np.inf if gamma > 0 else 0.0  # eps = 0: psi = 1, uniform feedback
    for eps in (0.0, 0.25, 0.5):
        assert theory.extended_integral_psi_eps(X0, N, eps, gamma) == expected


@given(X0s, Ns, Rs, thetas, gammas)
def test_psi_R_theta_corrected_vs_quadrature(X0, N, R, theta, gamma):
    q = gamma * theory.integral(psi_R_theta_fn(R, theta), math.sqrt(X0), N, breaks=[R])
    assert close(theory.extended_integral_psi_R_theta(X0, N, R, theta, gamma), q,
                 rtol=1e-7, atol=1e-13)


@given(Ns, st.floats(0.1, 30.0), thetas, st.floats(0.0, 1.0), st.floats(1.0001, 10.0))
def test_psi_R_theta_both_cases_vs_quadrature(N, R, theta, inner_frac, outer_factor):
    c = math.sqrt(2 * N)
    x_in = (inner_frac * R / c) ** 2      # sqrt(2 N X0) <= R
    x_out = (outer_factor * R / c) ** 2   # sqrt(2 N X0) >  R
    k = psi_R_theta_fn(R, theta)
    inner = R / c - math.sqrt(x_in) + 1 / (c * (theta - 1))
    outer = 1 / (c * (theta - 1) * (math.sqrt(2 * N * x_out) - R + 1) ** (theta - 1))
    assert close(theory.extended_integral_psi_R_theta(x_in, N, R, theta), inner, rtol=1e-12)
    assert close(theory.extended_integral_psi_R_theta(x_out, N, R, theta), outer, rtol=1e-12)
    assert close(inner, theory.integral(k, math.sqrt(x_in), N, breaks=[R]), rtol=1e-7)
    assert close(outer, theory.integral(k, math.sqrt(x_out), N, breaks=[R]), rtol=1e-7)


@given(Ns, st.floats(0.0, 30.0), thetas)
def test_psi_R_theta_continuous_at_case_boundary(N, R, theta):
    x_edge = R * R / (2 * N)
    at = theory.extended_integral_psi_R_theta(x_edge, N, R, theta)
    just_out = theory.extended_integral_psi_R_theta(x_edge * (1 + 1e-10) + 1e-20, N, R, theta)
    assert close(at, just_out, rtol=1e-6)


@given(X0s, Ns, Rs, thetas, st.floats(0.01, 5.0))
def test_printed_psi_R_theta_formula_disagrees_with_quadrature(X0, N, R, theta, gamma):
    """The printed theta terms lack 1/sqrt(2N): they are exactly sqrt(2N) times too large."""
    c = math.sqrt(2 * N)
    printed = theory.paper_psi_R_theta_integral_as_printed(X0, N, R, theta, gamma)
    ours = theory.extended_integral_psi_R_theta(X0, N, R, theta, gamma)
    q = gamma * theory.integral(psi_R_theta_fn(R, theta), math.sqrt(X0), N, breaks=[R])
    assert close(ours, q, rtol=1e-7, atol=1e-13)
    assert printed > q * (1 + 1e-6)
    chi = theory.extended_integral_chi(X0, N, R, gamma)
    assert close(printed - chi, c * (ours - chi), rtol=1e-8, atol=1e-13)


def test_erratum_concrete_numbers_N20():
    N, X0, theta = 20, 0.1, 2.0       # sqrt(2 N X0) = 2
    c = math.sqrt(40)
    for R, paper, corrected in [(2.0, 1.0, 1 / c), (5.0, 5 / c - math.sqrt(0.1) + 1.0,
                                                     5 / c - math.sqrt(0.1) + 1 / c),
                                (1.0, 0.5, 0.5 / c)]:
        q = theory.integral(psi_R_theta_fn(R, theta), math.sqrt(X0), N, breaks=[R])
        assert close(theory.paper_psi_R_theta_integral_as_printed(X0, N, R, theta), paper, rtol=1e-12)
        assert close(theory.extended_integral_psi_R_theta(X0, N, R, theta), corrected, rtol=1e-12)
        assert close(q, corrected, rtol=1e-9)
        assert paper / corrected == pytest.approx(c, rel=1e-12) or R == 5.0
    # the V0 bound differs by a factor ~4.8 at R = 5
    assert theory.paper_psi_R_theta_v0_max_as_printed(X0, N, 5.0, theta) == pytest.approx(2.39522, 1e-5)
    assert theory.psi_R_theta_v0_max(X0, N, 5.0, theta) == pytest.approx(0.498104, 1e-5)


# --------------------------------------------------------------------------- monotonicity and limits

@given(X0s, Ns, Rs, st.floats(0.0, 10.0), gammas, st.floats(0.0, 5.0))
def test_bounds_nondecreasing_in_R_and_gamma(X0, N, R, dR, gamma, dg):
    for f in (lambda R_, g_: theory.local_v0_max(X0, N, R_, g_),
              lambda R_, g_: theory.psi_R_theta_v0_max(X0, N, R_, 2.5, g_)):
        base = f(R, gamma)
        assert f(R + dR, gamma) >= base * (1 - 1e-14)
        assert f(R, gamma + dg) >= base * (1 - 1e-14)
    assert theory.psi_eps_v0_max(X0, N, 1.5, gamma + dg) >= theory.psi_eps_v0_max(X0, N, 1.5, gamma)


@given(X0s, Ns, Rs, st.floats(0.01, 10.0), st.floats(0.01, 5.0), thetas)
def test_psi_R_theta_strictly_increasing_in_R_in_both_cases(X0, N, R, dR, gamma, theta):
    # includes sqrt(2 N X0) > R + dR: the paper's "in practice not modified by R" is false
    lo = theory.psi_R_theta_v0_max(X0, N, R, theta, gamma)
    hi = theory.psi_R_theta_v0_max(X0, N, R + dR, theta, gamma)
    assume(lo < 1e12)
    assert hi > lo


def test_psi_R_theta_outer_case_R_matters_substantially():
    N, X0, theta = 20, 1.0, 2.0  # sqrt(2 N X0) = 6.32 > R for all R below
    c = math.sqrt(2 * N)
    vals = [float(theory.extended_integral_psi_R_theta(X0, N, R, theta)) for R in (0.0, 2.0, 5.0, 6.0)]
    assert all(b > a for a, b in zip(vals, vals[1:]))
    assert vals[-1] / vals[0] == pytest.approx((c + 1) / (c - 5), rel=1e-12)  # about 5.5


@given(X0s, Ns, Rs, st.floats(1.1, 8.0), st.floats(0.01, 8.0), st.floats(0.01, 5.0))
def test_psi_R_theta_decreasing_in_theta(X0, N, R, theta, dtheta, gamma):
    a = theory.psi_R_theta_v0_max(X0, N, R, theta, gamma)
    b = theory.psi_R_theta_v0_max(X0, N, R, theta + dtheta, gamma)
    assert b < a
    assert b >= theory.local_v0_max(X0, N, R, gamma) * (1 - 1e-14)  # chi is the theta = inf floor


@given(X0s, Ns, Rs, gammas)
def test_theta_to_infinity_recovers_chi(X0, N, R, gamma):
    assert theory.psi_R_theta_v0_max(X0, N, R, np.inf, gamma) == theory.local_v0_max(X0, N, R, gamma)
    big = theory.extended_integral_psi_R_theta(X0, N, R, 1e8, gamma)
    assert close(big, theory.extended_integral_chi(X0, N, R, gamma), rtol=1e-6, atol=1e-7)


@given(X0s, Ns, deltas, gammas, Rs)
def test_R0_or_gamma0_recovers_hhk(X0, N, delta, gamma, R):
    h = theory.hhk_v0_max(X0, N, delta)
    assert theory.local_v0_max(X0, N, 0.0, gamma, delta) == h
    assert theory.psi_R_theta_v0_max(X0, N, 0.0, np.inf, gamma, delta) == h  # Omega_CS = {(0, inf)}
    assert theory.local_v0_max(X0, N, R, 0.0, delta) == h
    assert theory.psi_R_theta_v0_max(X0, N, R, 3.0, 0.0, delta) == h
    assert theory.psi_eps_v0_max(X0, N, 2.0, 0.0, delta) == h
    # chi bound is HHK as soon as sqrt(2 N X0) >= R
    x_far = max(X0, R * R / (2 * N))
    assert theory.local_v0_max(x_far, N, R, gamma, delta) == pytest.approx(
        theory.hhk_v0_max(x_far, N, delta), rel=1e-12)  # rounding at sqrt(2 N X0) = R
    assert theory.local_v0_max(x_far * 1.01 + 1e-9, N, R, gamma, delta) == theory.hhk_v0_max(
        x_far * 1.01 + 1e-9, N, delta)


@given(X0s, Ns, st.floats(0.01, 5.0))
def test_R_infinite_is_unconditional(X0, N, gamma):
    assert theory.local_v0_max(X0, N, np.inf, gamma) == np.inf
    assert theory.psi_R_theta_v0_max(X0, N, np.inf, 3.0, gamma) == np.inf
    assert theory.two_agent_v0_max_worst(X0, np.inf, gamma) == np.inf
    assert theory.local_v0_max(X0, N, np.inf, 0.0) == theory.hhk_v0_max(X0, N)  # 0 * inf = 0


def test_extended_dispatch_and_consensus():
    X0 = np.array([0.0, 0.1, 1.0])
    assert close(theory.extended_v0_max(X0, 20, R=2.0), theory.local_v0_max(X0, 20, 2.0), rtol=0)
    assert close(theory.extended_v0_max(X0, 20, psi="psi_eps", eps=1.5),
                 theory.psi_eps_v0_max(X0, 20, 1.5), rtol=0)
    assert close(theory.extended_v0_max(X0, 20, R=2.0, psi="psi_R_theta", theta=2.0),
                 theory.psi_R_theta_v0_max(X0, 20, 2.0, 2.0), rtol=0)
    vmax = theory.local_v0_max(X0, 20, 2.0)
    assert np.all(theory.extended_consensus(X0, vmax * (1 - 1e-12), 20, R=2.0))
    assert not np.any(theory.extended_consensus(X0, vmax * (1 + 1e-9), 20, R=2.0))
    for kwargs in ({}, {"psi": "psi_eps"}, {"psi": "psi_R_theta", "R": 1.0}, {"psi": "nope"}):
        with pytest.raises(ValueError):
            theory.extended_v0_max(X0, 20, **kwargs)


@given(X0s, st.integers(2, 100), Rs, gammas, st.floats(1.0, 1.0))
def test_extended_v0_max_quad_matches_closed_forms(X0, N, R, gamma, _):
    q = theory.extended_v0_max_quad(X0, N, cs(1.0), chi_fn(R), gamma, breaks=[R])
    assert close(q, theory.local_v0_max(X0, N, R, gamma), rtol=1e-8, atol=1e-14)
    # a smaller ||eta||_inf gives a larger control term (factor N/||eta||)
    q1 = theory.extended_v0_max_quad(X0, N, cs(1.0), chi_fn(R), gamma, eta_norm=1, breaks=[R])
    assert q1 >= q * (1 - 1e-12)


# --------------------------------------------------------------------------- boundary curves

def test_boundary_curve():
    g = np.linspace(0, 2, 11)
    assert close(theory.boundary_curve("hhk", g, 20), theory.hhk_v0_max(g, 20), rtol=0)
    assert close(theory.boundary_curve("chi", g, 20, R=3.0, gamma=2.0), theory.local_v0_max(g, 20, 3.0, 2.0),
                 rtol=0)
    assert close(theory.boundary_curve("psi_eps", g, 20, eps=0.8), theory.psi_eps_v0_max(g, 20, 0.8), rtol=0)
    assert close(theory.boundary_curve("psi_R_theta", g, 20, R=3.0, theta=2.0),
                 theory.psi_R_theta_v0_max(g, 20, 3.0, 2.0), rtol=0)
    assert close(theory.boundary_curve("two_agent_worst", g, 2, R=1.0), theory.local_v0_max(g, 2, 1.0),
                 rtol=1e-13)
    with pytest.raises(ValueError, match="kind"):
        theory.boundary_curve("bogus", g, 20)
    with pytest.raises(ValueError, match="N"):
        theory.boundary_curve("two_agent_worst", g, 20)


# --------------------------------------------------------------------------- two agents

def unit(rng_vec):
    v = np.asarray(rng_vec, dtype=float)
    n = np.linalg.norm(v)
    assume(n > 1e-3)
    return v / n


vec3 = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3)


@given(X0s, Rs, gammas, st.sampled_from([1.0, 0.7, 1.5, 3.0]))
def test_two_agent_worst_equals_local_v0_max_N2(X0, R, gamma, delta):
    w = theory.two_agent_v0_max_worst(X0, R, gamma, delta)
    assert close(w, theory.local_v0_max(X0, 2, R, gamma, delta), rtol=1e-12, atol=1e-15)
    # and it is the exact criterion in the separating direction (v parallel to x)
    x = np.array([2 * math.sqrt(X0), 0.0])
    line = theory.two_agent_line_integral(x, [1.0, 0.0], delta, R, gamma)
    assert close(w, (line / 2) ** 2, rtol=1e-10, atol=1e-15)


@settings(deadline=None)
@given(st.integers(1, 3), vec3, vec3, st.floats(0.0, 3.0), st.floats(0.0, 4.0),
       st.sampled_from([1.0, 0.8, 2.0]), gammas)
def test_two_agent_line_integral_vs_quadrature(d, xs, vs, scale, R, delta, gamma):
    x = np.array(xs[:d]) * scale
    e = unit(vs[:d])
    a_part = integrate.quad(lambda s: (1 + np.sum((x + s * e) ** 2)) ** (-delta), 0, np.inf,
                            epsabs=1e-13, epsrel=1e-11, limit=500)[0]
    # chi part: brute-force measure of {s >= 0 : |x + s e| <= R} on a fine grid
    L = np.linalg.norm(x) + R + 1.0
    s = (np.arange(200000) + 0.5) * (L / 200000)
    inside = np.linalg.norm(x[None, :] + s[:, None] * e[None, :], axis=1) <= R
    chi_len = inside.sum() * (L / 200000)
    got = theory.two_agent_line_integral(x, 2.5 * e, delta, R, gamma)
    assert got == pytest.approx(a_part + gamma * chi_len, rel=1e-7, abs=gamma * 3 * L / 200000 + 1e-12)
    if gamma == 0 or R == 0:
        assert got == pytest.approx(a_part, rel=1e-8, abs=1e-13)


@given(st.integers(1, 3), vec3, vec3, st.floats(0.0, 3.0), st.floats(0.0, 1.0), Rs, gammas,
       st.sampled_from([1.0, 0.8, 2.0]))
def test_exact_two_agent_criterion_certifies_what_bound_certifies(d, xs, vs, scale, frac, R,
                                                                  gamma, delta):
    x = np.array(xs[:d]) * scale
    e = unit(vs[:d])
    X0 = float(np.sum(x * x)) / 4
    V0 = frac * theory.two_agent_v0_max_worst(X0, R, gamma, delta) * (1 - 1e-12)
    v = 2 * math.sqrt(V0) * e
    assert theory.two_agent_consensus(x, v, delta, R, gamma)
    # separating direction is the minimum of the line integral over directions
    sep = theory.two_agent_line_integral(x, x if np.any(x) else e, delta, R, gamma)
    assert theory.two_agent_line_integral(x, e, delta, R, gamma) >= sep * (1 - 1e-12)


@given(st.floats(0.0, 5.0), Rs, gammas, st.floats(1e-6, 1.0))
def test_worst_bound_is_sharp_in_the_separating_direction(X0, R, gamma, excess):
    x = np.array([2 * math.sqrt(X0), 0.0, 0.0])
    vmax = theory.two_agent_v0_max_worst(X0, R, gamma)
    e = np.array([1.0, 0.0, 0.0])
    assert theory.two_agent_consensus(x, 2 * math.sqrt(vmax * (1 - 1e-12)) * e, 1.0, R, gamma)
    assert not theory.two_agent_consensus(x, 2 * math.sqrt(vmax * (1 + excess)) * e, 1.0, R, gamma)


def test_two_agent_batching_and_zero_velocity():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(6, 2))
    v = rng.normal(size=(6, 2))
    v[0] = 0.0
    batch = theory.two_agent_line_integral(x, v, 1.0, 1.5, 2.0)
    assert batch.shape == (6,)
    for i in range(1, 6):
        assert batch[i] == pytest.approx(theory.two_agent_line_integral(x[i], v[i], 1.0, 1.5, 2.0),
                                         rel=1e-14)
    # v = 0: separating direction (minimum) is reported, and consensus is trivially true
    assert batch[0] == pytest.approx(theory.two_agent_line_integral(x[0], x[0], 1.0, 1.5, 2.0))
    assert theory.two_agent_consensus(x, v, 1.0, 1.5, 2.0)[0]
    # d = 1 scalars
    assert theory.two_agent_line_integral(1.0, -1.0) == pytest.approx(math.pi / 2 + math.pi / 4)
    assert theory.two_agent_line_integral(1.0, 1.0) == pytest.approx(math.pi / 4)


def _rel_rhs(R, gamma):
    def rhs(t, y):
        d = y.size // 2
        x, v = y[:d], y[d:]
        k = 1.0 / (1.0 + x @ x) + (gamma if np.linalg.norm(x) <= R else 0.0)
        return np.concatenate([v, -k * v])
    return rhs


@pytest.mark.parametrize("x0,v0,R,gamma", [
    ([1.0, 0.5], [0.3, 1.8], 0.0, 1.0),    # uncontrolled, converges (|v| < integral)
    ([1.0, 0.5], [1.0, 3.0], 0.0, 1.0),    # uncontrolled, does not converge
    ([0.5, -1.0], [-2.0, 2.5], 2.0, 1.5),  # local feedback active on a segment
])
def test_relative_ode_speed_equals_speed_minus_line_integral(x0, v0, R, gamma):
    """x' = v, v' = -k(|x|) v: direction constant, |v(t)| = |v0| - int_0^{s(t)} k ds."""
    from scipy.integrate import solve_ivp
    y0 = np.array(x0 + v0)
    sol = solve_ivp(_rel_rhs(R, gamma), (0, 30.0), y0, rtol=1e-10, atol=1e-12, max_step=0.01)
    xT, vT = sol.y[:2, -1], sol.y[2:, -1]
    v0 = np.array(v0)
    e = v0 / np.linalg.norm(v0)
    assert np.allclose(vT / np.linalg.norm(vT), e, atol=1e-8)
    travelled = float((xT - np.array(x0)) @ e)
    full = theory.two_agent_line_integral(x0, v0, 1.0, R, gamma)
    rest = theory.two_agent_line_integral(xT, v0, 1.0, R, gamma)  # int_{s(T)}^inf
    assert travelled > 0
    assert np.linalg.norm(vT) == pytest.approx(np.linalg.norm(v0) - (full - rest), abs=1e-5)


def test_two_agent_local_mean_and_symmetrised_controls_coincide():
    """For N = 2 both local-feedback forms give u_1 - u_2 = -gamma chi(r) v_rel."""
    rng = np.random.default_rng(1)
    gamma = 1.7
    for R in (0.0, 0.5, 1.0, 3.0):
        for _ in range(20):
            x = rng.normal(size=(2, 2))
            v = rng.normal(size=(2, 2))
            r = np.linalg.norm(x[:, None] - x[None], axis=-1)
            chi = (r <= R).astype(float)
            local_mean = chi @ v / chi.sum(1, keepdims=True)
            u_true = gamma * (local_mean - v)
            eta = chi.sum(1).max()
            u_sym = gamma / eta * (chi[:, :, None] * (v[None] - v[:, None])).sum(1)
            assert np.allclose(u_true, u_sym)
            k = float(r[0, 1] <= R)
            assert np.allclose(u_true[0] - u_true[1], -gamma * k * (v[0] - v[1]))


# --------------------------------------------------------------------------- decay rates

@given(st.floats(0, 10), st.floats(0, 20), st.floats(0, 3), st.floats(0.01, 1.0))
def test_decay_bounds(V0, t, gamma, q):
    assert theory.total_decay_bound(V0, t, gamma) == pytest.approx(V0 * math.exp(-2 * gamma * t))
    assert theory.leader_decay_bound(V0, t, q, gamma) == pytest.approx(
        theory.total_decay_bound(V0, t, gamma * q), rel=1e-14)
    # section 4 conjugate exponent q_c corresponds to section 6 q = 1/q_c
    qc = 1.0 / q
    if qc > 1.0:
        assert theory.leader_decay_bound_conjugate(V0, t, qc, gamma) == pytest.approx(
            theory.leader_decay_bound(V0, t, q, gamma), rel=1e-12)


@given(st.floats(0, 20), st.floats(0.01, 20), st.floats(0, 5))
def test_perturbed_rate(alpha, beta, ell):
    rate = theory.perturbed_decay_rate(alpha, beta, ell)
    assert rate == pytest.approx(2 * beta * (alpha / beta - ell), rel=1e-12, abs=1e-12)
    if ell < theory.max_tolerable_ell(alpha, beta) * (1 - 1e-9):
        assert rate > 0
    if ell > theory.max_tolerable_ell(alpha, beta) * (1 + 1e-9):
        assert rate < 0
    assert theory.perturbed_decay_bound(2.0, 3.0, alpha, beta, ell, T=1.0) == pytest.approx(
        2.0 * math.exp(-2 * rate))
    # Theorem suff_cond_consensus is Theorem perpbound_convergence with ell = S - N I
    assert theory.omega_decay_rate(ell + 0.2, 0.1, 2, alpha, beta) == pytest.approx(rate, abs=1e-9)


def test_perturbed_beta_zero_and_corollaries():
    assert theory.perturbed_decay_rate(1.5, 0.0, 7.0) == 3.0
    assert theory.max_tolerable_ell(1.0, 0.0) == math.inf
    assert theory.stochastic_corollary_condition(0.05, 10, 0.6, 1.0)       # 0.05 > 0.04
    assert not theory.stochastic_corollary_condition(0.03, 10, 0.6, 1.0)
    assert theory.stochastic_corollary_condition(1e-9, 10, 1.0, 1.0)        # alpha >= beta: any vartheta
    assert theory.phi_corollary_condition(10, 1.0, 0.5, eta_min=5.0)        # 1 <= 5 <= 5
    assert not theory.phi_corollary_condition(10, 1.0, 0.5, eta_min=4.9)
    assert not theory.phi_corollary_condition(10, 20.0, 1.0, eta_min=np.inf)  # N beta / alpha < 1


# --------------------------------------------------------------------------- validation

@pytest.mark.parametrize("call,name", [
    (lambda: theory.hhk_integral(0.1, 1), "N"),
    (lambda: theory.hhk_integral(0.1, 2.5), "N"),
    (lambda: theory.hhk_integral(-0.1, 20), "X0"),
    (lambda: theory.hhk_integral([0.1, np.nan], 20), "X0"),
    (lambda: theory.hhk_integral(np.inf, 20), "X0"),
    (lambda: theory.hhk_integral("abc", 20), "X0"),
    (lambda: theory.hhk_integral(0.1, 20, -1.0), "delta"),
    (lambda: theory.hhk_consensus(0.1, -1.0, 20), "V0"),
    (lambda: theory.local_v0_max(0.1, 20, -1.0), "R"),
    (lambda: theory.local_v0_max(0.1, 20, 1.0, -0.5), "gamma"),
    (lambda: theory.psi_R_theta_v0_max(0.1, 20, 1.0, 1.0), "theta"),
    (lambda: theory.psi_R_theta_v0_max(0.1, 20, 1.0, 0.5), "theta"),
    (lambda: theory.extended_integral_psi_R_theta(0.1, 20, 1.0, np.nan), "theta"),
    (lambda: theory.psi_eps_v0_max(0.1, 20, -0.1), "eps"),
    (lambda: theory.two_agent_v0_max_worst(-1.0), "X0"),
    (lambda: theory.two_agent_v0_max_worst(1.0, R=-1.0), "R"),
    (lambda: theory.two_agent_consensus([1.0, 0.0], [1.0, 0.0], kernel_delta=-1), "kernel_delta"),
    (lambda: theory.two_agent_consensus([1.0, 0.0], [1.0, 0.0, 0.0]), "x_rel"),
    (lambda: theory.two_agent_consensus([1.0, 0.0], [1.0, 0.0], gamma=-1), "gamma"),
    (lambda: theory.total_decay_bound(-1.0, 1.0, 1.0), "V0"),
    (lambda: theory.total_decay_bound(1.0, -1.0, 1.0), "t"),
    (lambda: theory.leader_decay_bound(1.0, 1.0, 0.0), "q"),
    (lambda: theory.leader_decay_bound(1.0, 1.0, 1.5), "q"),
    (lambda: theory.leader_decay_bound_conjugate(1.0, 1.0, 1.0), "q"),
    (lambda: theory.perturbed_decay_rate(-1.0, 1.0, 0.1), "alpha"),
    (lambda: theory.perturbed_decay_rate(1.0, -1.0, 0.1), "beta"),
    (lambda: theory.perturbed_decay_rate(1.0, 1.0, -0.1), "ell"),
    (lambda: theory.integral(5.0, 0.0, 20), "kernel"),
    (lambda: theory.integral(cs(1.0), 1.0, 20, upper=0.5), "upper"),
    (lambda: theory.extended_v0_max_quad(0.1, 20, cs(1.0), eta_norm=30), "eta_norm"),
])
def test_bad_parameters_raise_value_error_naming_them(call, name):
    with pytest.raises(ValueError, match=name) as info:
        call()
    msg = str(info.value)
    assert "must" in msg
    # out-of-range numbers: the message states the allowed range
    if name not in ("kernel", "x_rel", "upper") and "real number" not in msg \
            and "finite" not in msg:
        assert any(ch in msg for ch in "[(>"), msg
