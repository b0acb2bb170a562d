"""Two-cluster reduction and the worst-case cluster bound (replication.clusters, issue 9)."""
import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from replication import clusters, labels, simulate, theory
from replication.controls import Local, Total, Uncontrolled
from replication.kernels import CuckerSmale
from replication.observables import V, X

CONTROLS = st.sampled_from(["none", "total", "mean", "symmetric"])


def _control(kind, R, gamma):
    if kind == "none":
        return Uncontrolled()
    if kind == "total":
        return Total(gamma=gamma)
    return Local(R=R, gamma=gamma, form=kind)


@given(N=st.integers(2, 30), k_frac=st.floats(0, 1), R=st.floats(0.0, 3.0),
       gamma=st.floats(0.0, 3.0), kind=CONTROLS, d=st.integers(1, 3),
       seed=st.integers(0, 2**32 - 1))
def test_cluster_trajectory_is_the_two_agent_trajectory(N, k_frac, R, gamma, kind, d, seed):
    """N-agent run from two rigid clusters vs the two-agent run with the same (r, w): the
    clusters stay rigid and the relative motion agrees to round-off, every control form."""
    k = 1 + int(k_frac * (N - 2))
    rng = np.random.default_rng(seed)
    r, w = rng.normal(size=d), rng.normal(size=d)
    control = _control(kind, R, gamma)
    x, v = clusters.cluster_state(N, k, r, w)
    big = simulate(x, v, control, dt=0.05, t_end=20.0, save_every=40)
    x2, v2 = clusters.cluster_state(2, 1, r, w)
    two = simulate(x2, v2, control, dt=0.05, t_end=20.0, save_every=40)
    rel_x = big.x[:, 0] - big.x[:, -1]
    rel_v = big.v[:, 0] - big.v[:, -1]
    scale = 1.0 + np.abs(two.x).max() + np.abs(two.v).max()
    assert np.abs(rel_x - (two.x[:, 0] - two.x[:, 1])).max() <= 1e-11 * scale
    assert np.abs(rel_v - (two.v[:, 0] - two.v[:, 1])).max() <= 1e-11 * scale
    for group in (slice(0, k), slice(k, N)):  # rigid: every member equals the first
        assert np.abs(big.v[:, group] - big.v[:, group][:, :1]).max() <= 1e-12 * scale


def test_spreads_of_a_cluster_state():
    x, v = clusters.cluster_state(7, 3, np.array([1.0, 2.0]), np.array([-0.5, 0.25]))
    X0, V0 = clusters.cluster_spreads(7, 3, [1.0, 2.0], [-0.5, 0.25])
    assert X(x) == pytest.approx(X0, rel=1e-14) and V(v) == pytest.approx(V0, rel=1e-14)
    assert X0 == pytest.approx(3 * 4 / 49 * 5.0) and V0 == pytest.approx(12 / 49 * 0.3125)
    assert float(clusters.cluster_distance(X0, 7, 3)) == pytest.approx(math.sqrt(5.0))


def test_n2_cluster_bound_is_the_two_agent_worst_direction():
    X0 = np.linspace(0, 2, 9)
    for R in (0.0, 0.5, 2.0):
        assert np.allclose(clusters.cluster_bound(X0, 2, R), theory.two_agent_v0_max_worst(X0, R))
        # ... and the theorem is sharp for two agents
        assert np.allclose(clusters.cluster_bound(X0, 2, R), theory.local_v0_max(X0, 2, R))


def test_issue_example_point():
    """N = 20, X0 = 0.1 (issue 9): theorem 0.00537, one-outlier bound about 0.0173."""
    assert float(theory.hhk_v0_max(0.1, 20)) == pytest.approx(0.00537, abs=1e-5)
    # closed form: 19/400 (pi/2 - arctan(20 sqrt(0.1/19)))^2
    expect = 19 / 400 * (math.pi / 2 - math.atan(20 * math.sqrt(0.1 / 19))) ** 2
    assert float(clusters.cluster_bound(0.1, 20)) == pytest.approx(expect, rel=1e-13)
    assert 0.0172 < expect < 0.0174


def test_sharpness_factor_small_X0_limit():
    for N in (2, 5, 20, 1000):
        assert float(clusters.sharpness_factor(1e-20, N)) == pytest.approx(2 * (N - 1) / N, rel=1e-6)


def test_general_delta_matches_quadrature():
    X0, N, k, R, delta = 0.3, 9, 2, 1.5, 1.7
    p = k * (N - k) / N**2
    L = math.sqrt(X0 / p)
    a = theory.integral(lambda u: (1 + u * u) ** -delta, L / math.sqrt(2 * N), N)
    # integral() integrates k(sqrt(2N) r) dr; rescale back to du
    phi = a * math.sqrt(2 * N) + (R - L)
    assert float(clusters.cluster_v0_max(X0, N, k, R, 1.0, delta)) == pytest.approx(p * phi**2, rel=1e-9)


def test_infinite_cases():
    assert np.isinf(clusters.cluster_bound(0.3, 10, math.inf))
    assert np.isinf(clusters.cluster_bound(0.3, 10, 0.0, delta=0.5))
    assert np.isfinite(clusters.cluster_bound(0.3, 10, math.inf, gamma=0.0))


@pytest.mark.parametrize("call, match", [
    (lambda: clusters.cluster_v0_max(0.1, 10, 0), "k must be"),
    (lambda: clusters.cluster_v0_max(0.1, 10, 10), "k must be"),
    (lambda: clusters.cluster_v0_max(0.1, 10, 1.5), "k must be"),
    (lambda: clusters.cluster_v0_max(-0.1, 10, 1), "X0 must be"),
    (lambda: clusters.cluster_bound(0.1, 1), "N must be"),
    (lambda: clusters.cluster_bound(0.1, 10, R=-1), "R must be"),
    (lambda: clusters.cluster_state(5, 5, [1.0], [1.0]), "k must be"),
    (lambda: clusters.cluster_state(5, 2, 1.0, 1.0), "r and w"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@given(N=st.integers(2, 1000), X0=st.floats(0.0, 50.0), R=st.floats(0.0, 10.0),
       gamma=st.floats(0.0, 5.0), delta=st.floats(0.55, 3.0))
def test_cluster_bound_never_below_the_theorem(N, X0, R, gamma, delta):
    """A cluster bound below the certified V0 would be a counterexample to Theorem
    HaHaKimExtended (or a wrong formula)."""
    thm = float(theory.local_v0_max(X0, N, R, gamma, delta))
    assert float(clusters.cluster_bound(X0, N, R, gamma, delta)) >= thm * (1 - 1e-12)


@given(N=st.integers(3, 200), X0=st.floats(1e-6, 10.0), R=st.floats(0.0, 5.0),
       gamma=st.floats(0.0, 3.0))
def test_envelope_is_attained_at_one_outlier(N, X0, R, gamma):
    ks = np.arange(1, N)
    every = clusters.cluster_v0_max(X0, N, ks, R, gamma)
    assert float(np.min(every)) == pytest.approx(float(clusters.cluster_bound(X0, N, R, gamma)),
                                                 rel=1e-12)


@given(N=st.integers(2, 40), k_frac=st.floats(0, 1), X0=st.floats(1e-4, 2.0),
       frac=st.floats(0.0, 1.0), angle=st.floats(0.0, math.pi), R=st.floats(0.0, 2.0),
       gamma=st.floats(0.0, 2.0), kind=st.sampled_from(["mean", "symmetric"]))
def test_no_cluster_configuration_inside_the_certified_region_fails(N, k_frac, X0, frac, angle,
                                                                     R, gamma, kind):
    """Any two-cluster state (any k, any direction of w) with V0 <= the theorem's bound
    converges: by the exact criterion, and in simulation V decays at least at the rate
    the theorem certifies, ``V(T) <= V0 exp(-2 kappa T)``."""
    k = 1 + int(k_frac * (N - 2))
    V0 = frac * float(theory.local_v0_max(X0, N, R, gamma))
    r = np.array([float(clusters.cluster_distance(X0, N, k)), 0.0])
    speed = math.sqrt(V0 * N**2 / (k * (N - k)))
    w = speed * np.array([math.cos(angle), math.sin(angle)])
    assert bool(theory.two_agent_consensus(r, w, 1.0, R, gamma))
    x, v = clusters.cluster_state(N, k, r, w)
    # T short enough that V0 exp(-2 kappa T) >= V0 exp(-30) (kappa <= 1 + gamma) stays far
    # above the round-off floor of V (~1e-32 V0)
    control, kernel, T = Local(R=R, gamma=gamma, form=kind), CuckerSmale(1.0), 5.0
    res = simulate(x, v, control, kernel=kernel, dt=0.05, t_end=T, save_every=100)
    # labels.certified(..., T, threshold) holds iff the theorem applies and its bound
    # V0 exp(-2 kappa T) is <= threshold: it must not hold for a threshold below the
    # simulated V(T) (1 % allowance for the integration error)
    threshold = V(res.v_final) / 1.01 - 1e-300
    assert not bool(labels.certified(control, kernel, N, np.array([X(x)]), np.array([V(v)]),
                                     T, threshold, dt=0.05)[0])


def test_sharpness_factor_large_N_limit():
    """Fixed X0 > 0, N -> inf, delta = 1: tail(u) ~ 1/u gives cluster ~ 1/(N^2 X0) and
    theorem ~ 1/(4 N^2 X0), so the factor tends to 4."""
    for X0 in (0.1, 0.5):
        assert float(clusters.sharpness_factor(X0, 10**8)) == pytest.approx(4.0, rel=1e-6)


@given(N=st.integers(2, 10**6), X0=st.floats(0.0, 1e6))
def test_uncontrolled_sharpness_factor_bounds(N, X0):
    """2(N-1)/N <= factor <= 4((N-1)/N)^2 (concavity of arctan, clusters.sharpness_factor)."""
    f = float(clusters.sharpness_factor(X0, N))
    assert 2 * (N - 1) / N * (1 - 1e-12) <= f <= 4 * ((N - 1) / N) ** 2 * (1 + 1e-12)
