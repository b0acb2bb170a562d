"""Early labels pinned at the edge of each rule: every label ``decide`` gives must be
the label plain RK4 (``replication.simulate``, no early stop) gives at ``T = t + t_left``.

The rules are statements about ``V(T) <= threshold`` given ``t_left``, so small states,
short horizons and thresholds placed at the edge of a rule make each rule's margin
visible: a rule made looser, or applied where its proof does not hold, labels some of
these states against RK4.
"""
import math

import numpy as np
from hypothesis import given, strategies as st

from replication import controls as C, kernels as K, labels, simulate, theory
from replication.observables import X, V

CS = K.CuckerSmale(1.0)
DT = 0.05


def rk4_label(control, x, v, t_left, threshold):
    res = simulate(x, v, control, kernel=CS, dt=DT, t_end=t_left,
                   save_every=round(t_left / DT), store="observables", progress=False)
    return res.V[:, -1] <= threshold, res.V[:, -1]


def assert_agrees(control, x, v, t_left, threshold):
    """decide() on (x, v) with T = t_left; every decided run must match plain RK4 at T."""
    status, reason = labels.decide(control, CS, x, v, t_left, threshold, dt=DT)
    truth, V_T = rk4_label(control, x, v, t_left, threshold)
    done = status != labels.UNDECIDED
    wrong = done & ((status == labels.CONSENSUS) != truth)
    assert not wrong.any(), (control, [(reason[i], float(V_T[i]), threshold)
                                       for i in np.nonzero(wrong)[0]])
    return status, reason, truth


def two_agents(gap, speed, d=2):
    """Two agents ``gap`` apart along e1, flying apart at relative speed ``speed``
    (arrays broadcast to a batch)."""
    gap, speed = np.broadcast_arrays(np.asarray(gap, float), np.asarray(speed, float))
    x = np.zeros(gap.shape + (2, d))
    v = np.zeros_like(x)
    x[..., 1, 0] = gap
    v[..., 0, 0], v[..., 1, 0] = -speed / 2, speed / 2
    return x.reshape(-1, 2, d), v.reshape(-1, 2, d)


def test_diameter_rule_at_its_edge():
    """``D^2/2 <= threshold`` and nothing looser: two far-apart agents whose V stays put
    over a short horizon.  D^2/2 just below the threshold is consensus; from 3 to 9
    thresholds V(T) ~ D^2/4 is above it (a 10x looser rule calls them consensus)."""
    thr = 1e-5
    ratio = np.array([0.5, 0.99, 1.01, 3.0, 5.0, 9.0])        # D^2 / (2 thr)
    x, v = two_agents(1000.0, np.sqrt(2 * thr * ratio))
    for control in (C.Uncontrolled(), C.Local(0.5), C.Local(0.5, form="symmetric")):
        status, reason, truth = assert_agrees(control, x, v, 10.0, thr)
        assert list(truth) == [True, True, True, False, False, False]
        assert (reason[:2] == "diameter").all()
        assert (status[3:] == labels.NO_CONSENSUS).all()


def test_separated_rule_at_its_edge():
    """Two agents 3 apart (beyond R), separating at speed 1: V tends to
    ``(1 - I(3))^2/4`` (the exact two-agent law), above the rule's lower bound but
    within 10x of it.  Thresholds just above V(T) are consensus at T (a 10x looser rule
    calls them separated); just below, the proven bound must not claim more than RK4."""
    x, v = two_agents(3.0, 1.0)
    for control in (C.Uncontrolled(), C.Local(0.5), C.Local(0.5, form="symmetric")):
        for t_left in (20.0, 200.0):
            _, V_T = rk4_label(control, x, v, t_left, 1.0)
            v_inf = 1.0 - K.cs_tail(3.0, 1.0)          # exact limit of |v_rel|
            assert V_T[0] > v_inf ** 2 / 4
            for factor in (1.02, 1.5, 3.0):
                status, _, truth = assert_agrees(control, x, v, t_left, factor * V_T[0])
                assert truth[0] and status[0] != labels.NO_CONSENSUS
            # far enough below V(T) the rule must fire (and be right)
            status, reason, _ = assert_agrees(control, x, v, t_left, 0.3 * V_T[0])
            assert status[0] == labels.NO_CONSENSUS and reason[0] == "separated"


def test_separated_groups_of_unequal_size():
    """A cluster of three and a single agent flying apart: the group weights
    |A||B|/N^2 of the lower bound, checked on both sides of V(T)."""
    x = np.array([[[0.0, 0.0], [0.1, 0.05], [-0.1, 0.02], [4.0, 0.0]]])
    v = np.array([[[0.0, 0.0], [0.01, 0.0], [-0.01, 0.0], [1.0, 0.0]]])
    for control in (C.Uncontrolled(), C.Local(0.5), C.Local(0.5, form="symmetric")):
        _, V_T = rk4_label(control, x, v, 100.0, 1.0)
        for factor in (0.2, 0.5, 1.05, 2.0, 5.0):
            assert_agrees(control, x, v, 100.0, factor * V_T[0])
        status, _, _ = assert_agrees(control, x, v, 100.0, 0.2 * V_T[0])
        assert status[0] == labels.NO_CONSENSUS
        status, _, _ = assert_agrees(control, x, v, 100.0, 1.05 * V_T[0])
        assert status[0] == labels.UNDECIDED


def test_certified_true_local_mean_only_inside_the_ball():
    """Theorem HaHaKimExtended covers the symmetrised control; the true local mean is
    total feedback only while the flock fits in the ball, so its certificate must
    require the theorem's bound ``sqrt(2N) s_bar <= R``.  Between the two conditions
    the symmetrised control is certified and the true local mean is not."""
    N, R = 3, 1.0
    X0 = np.full(5, 0.02)
    vmax = theory.local_v0_max(X0, N, R)
    V0 = vmax * np.array([0.2, 0.5, 0.9, 0.99, 0.999])
    sym = labels.certified(C.Local(R, form="symmetric"), CS, N, X0, V0, 0.0, np.inf, dt=DT)
    mean = labels.certified(C.Local(R), CS, N, X0, V0, 0.0, np.inf, dt=DT)
    assert sym.all()
    assert mean[0] and not mean[-1]
    # where the true local mean is certified, the flock indeed stays in the ball
    x = np.array([[[-1.0], [0.0], [1.0]]]) * math.sqrt(1.5 * X0[0])
    for Vk, ok in zip(V0, mean):
        v = np.array([[[-1.0], [0.0], [1.0]]]) * math.sqrt(1.5 * Vk)
        assert np.isclose(X(x)[0], X0[0]) and np.isclose(V(v)[0], Vk)
        res = simulate(x, v, C.Local(R), dt=DT, t_end=40.0, store="all", progress=False)
        Dx = np.abs(res.x[0, :, 2, 0] - res.x[0, :, 0, 0]).max()
        if ok:
            assert Dx <= R


def test_certificate_bound_is_respected_at_short_horizons():
    """Thresholds placed at the certified bound ``V exp(-2 kappa t_left)``: RK4 agrees."""
    rng = np.random.default_rng(5)
    x = rng.uniform(-1, 1, (40, 4, 2)) * 0.1
    v = rng.uniform(-1, 1, (40, 4, 2)) * 0.05
    for control in (C.Uncontrolled(), C.Local(1.0), C.Local(1.0, form="symmetric")):
        for t_left in (2.0, 10.0):
            for thr in (1e-4, 3e-4, 1e-3):
                assert_agrees(control, x, v, t_left, thr)


@st.composite
def edge_states(draw):
    """Small batches of states near the edges of the rules: two groups flying apart
    (or together) at a gap around the kernel's range, or compact flocks; thresholds
    drawn around each state's V."""
    seed = draw(st.integers(0, 2**32 - 1))
    N = draw(st.integers(2, 5))
    d = draw(st.integers(1, 2))
    t_left = draw(st.sampled_from([5.0, 20.0, 60.0]))
    control = draw(st.sampled_from([C.Uncontrolled(), C.Local(0.5), C.Local(1.5),
                                    C.Local(0.5, form="symmetric"),
                                    C.Local(1.5, form="symmetric")]))
    rng = np.random.default_rng(seed)
    B = 24
    split = rng.integers(1, N, B)
    e = rng.normal(size=(B, 1, d))
    e /= np.linalg.norm(e, axis=-1, keepdims=True)
    side = (np.arange(N)[None, :] >= split[:, None])[..., None]
    gap = 10 ** rng.uniform(-0.5, 1.5, (B, 1, 1))
    speed = 10 ** rng.uniform(-1.5, 0.5, (B, 1, 1)) * rng.choice([-1.0, 1.0, 1.0], (B, 1, 1))
    x = side * gap * e + 0.2 * rng.uniform(-1, 1, (B, N, d)) * rng.uniform(0, 1, (B, 1, 1))
    v = side * speed * e + 0.05 * rng.normal(size=(B, N, d)) * rng.uniform(0, 1, (B, 1, 1))
    thr = V(v) * 10 ** rng.uniform(-1.5, 0.7, B)
    return control, x, v, t_left, thr


@given(edge_states())
def test_no_rule_fires_against_plain_rk4(case):
    """Hypothesis: every label decide() gives matches plain RK4 at T (threshold per run)."""
    control, x, v, t_left, thr = case
    truth_V = rk4_label(control, x, v, t_left, 1.0)[1]
    for b in range(x.shape[0]):
        status, reason = labels.decide(control, CS, x[b:b + 1], v[b:b + 1], t_left, thr[b], dt=DT)
        if status[0] != labels.UNDECIDED:
            assert (status[0] == labels.CONSENSUS) == (truth_V[b] <= thr[b]), (
                reason[0], truth_V[b], thr[b], x[b].tolist(), v[b].tolist())
