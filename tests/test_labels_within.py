"""Issue 28, item 2: the early label of a control that is its centralised form while the
flock fits in every ball (``Guarantees.decay_within``, SDRE-local), pinned at the edges of
its rule against plain RK4 to the horizon.

The independent answers: two agents 1000 apart feel the kernel at 1e-6, so inside the
ball SDRE-local is total feedback at gain ``k = sqrt(a^2 + 1/nu) = 2 (1 + 1e-13)``, whose
RK4 step is the closed form ``R(-dt k)`` (written out here, not taken from the package),
and outside it each agent is alone (no control).  So the exact future of the pair is
known: the distance tends to ``D_x + c / k`` (``c`` the relative speed, the sum of the
geometric series of the steps), and a pair that leaves the ball keeps a relative speed
of ``c - k (R - D_x)``.  Each mutation of the rule (no growth bound, a smaller one, the
wrong N, the wrong rate, the continuous rate, a step too many or too few, no dt gate)
labels one of these states against RK4 or fails to label one that RK4 confirms.
"""
from dataclasses import dataclass, replace

import numpy as np
import pytest

from replication import check_guarantees, controls as C, kernels as K, simulate, sweep
from replication.engine import labels

CS = K.CuckerSmale(1.0)
DT, NU, THR = 0.05, 0.25, 1e-5
FAR = 1000.0                       # a ball this wide holds a pair that barely interacts


def R4(z):
    """RK4's stability polynomial at -z (Taylor series of exp to order 4)."""
    return 1.0 - z + z ** 2 / 2.0 - z ** 3 / 6.0 + z ** 4 / 24.0


def rk4_V(control, x, v, t_left):
    res = simulate(x, v, control, kernel=CS, dt=DT, t_end=t_left,
                   save_every=round(t_left / DT), store="observables", progress=False)
    return res.V[:, -1]


def pair(gap, speed):
    """Two agents ``gap`` apart along e1, flying apart at relative speed ``speed``."""
    gap, speed = np.broadcast_arrays(np.asarray(gap, float), np.asarray(speed, float))
    x = np.zeros(gap.shape + (2, 2))
    v = np.zeros_like(x)
    x[..., 1, 0] = gap
    v[..., 0, 0], v[..., 1, 0] = -speed / 2, speed / 2
    return x.reshape(-1, 2, 2), v.reshape(-1, 2, 2)


def assert_agrees(control, x, v, t_left, thr):
    """Every run ``decide`` labels gets the label of plain RK4 at ``T = t_left``."""
    status, reason = labels.decide(control, CS, x, v, t_left, thr, dt=DT)
    V_T = rk4_V(control, x, v, t_left)
    done = status != labels.UNDECIDED
    wrong = done & ((status == labels.CONSENSUS) != (V_T <= thr))
    assert not wrong.any(), [(reason[i], float(V_T[i])) for i in np.nonzero(wrong)[0]]
    return status, reason, V_T


def test_sdre_local_declares_the_centralised_rate_inside_its_balls():
    g = C.SDRE(nu=NU, R=1.5).guarantees
    assert g.decay_within == C.Within(1.5, 2.0) and g.pull == 2.0
    assert labels.early_rules(C.SDRE(nu=NU, R=1.5), CS, DT) == ("certified",)
    # everything else stays undeclared: the rows of different balls do not cancel
    assert replace(g, decay_within=None, pull=None) == C.Guarantees()


@pytest.mark.parametrize("R", [0.5, 1.0, 2.0])
def test_the_audit_confirms_sdre_local_and_refuses_its_false_claims(R):
    a = check_guarantees(C.SDRE(nu=NU, R=R), CS, dt=DT, states=60)   # ODE and RK4 step
    assert a.ok and "decay_within" in a.checked, [str(b) for b in a.violations]

    def claiming(within):
        cls = dataclass(frozen=True)(type("SDREClaiming", (C.SDRE,), {
            "guarantees": property(lambda self: replace(C.SDRE.guarantees.fget(self),
                                                        decay_within=within))}))
        return cls(nu=NU, R=R)
    # faster than sqrt(a(0)^2 + 1/nu) = 2.236; balls wider than the control's
    for within in (C.Within(R, 2.3), C.Within(3 * R, 2.0)):
        caught = {b.guarantee for b in check_guarantees(claiming(within), CS,
                                                        states=40).violations}
        assert caught == {"decay_within"}, within


def test_the_audit_checks_the_rk4_step_of_the_declaration():
    """Total(50) does decay at rate 15 (the ODE claim is true), but one RK4 step at
    dt = 0.05 (dt gamma = 2.5, past RK4's monotone range) shrinks V by R(-2.5)^2, less
    than R(-0.75)^2: only the audit of the step refuses it."""
    assert R4(2.5) > R4(0.75)

    @dataclass(frozen=True)
    class Fast(C.Total):
        guarantees = C.Guarantees(decay_within=C.Within(np.inf, 15.0), pull=50.0)
    assert check_guarantees(Fast(50.0), CS).ok
    caught = check_guarantees(Fast(50.0), CS, dt=DT).violations
    assert {b.guarantee for b in caught} == {"decay_within"}


def test_the_true_local_mean_would_pass_the_same_declaration():
    """Local(R, gamma, "mean") with everyone in every ball is total feedback plus the
    kernel: Within(R, gamma) holds (so the field is not SDRE's alone)."""
    @dataclass(frozen=True)
    class Mean(C.Local):
        @property
        def guarantees(self):
            return replace(C.Local.guarantees.fget(self), decay_within=C.Within(self.R, self.gamma))
    for R, gamma in ((0.5, 2.0), (1.0, 1.0)):
        a = check_guarantees(Mean(R, gamma), CS, dt=DT)
        assert a.ok and "decay_within" in a.checked, [str(b) for b in a.violations]


@pytest.mark.parametrize("eps", [3e-3, 1e-3, -1e-3, -3e-3])
def test_the_growth_bound_is_the_edge(eps):
    """Relative speed c = 20 at distance D_x = R - (c/k)(1 + eps), k = 2: the pair tends
    to R - (c/k) eps.  eps > 0: it stays inside, V(T) = V R(-dt k)^(2n), certified.
    eps < 0: it leaves after some 70 steps at relative speed about c |eps|, so V(T) ~
    100 eps^2 >= 1e-4 > threshold: no consensus, and nothing may certify it (a rule
    without the growth bound, or with 0.99 of it, or with sqrt(2 V) for sqrt(2 N V))."""
    c, k, t_left = 20.0, 2.0, 20.0
    x, v = pair(FAR - c / k * (1 + eps), c)
    control = C.SDRE(nu=NU, R=FAR)
    status, reason, V_T = assert_agrees(control, x, v, t_left, THR)
    if eps > 0:
        assert V_T[0] == pytest.approx(c * c / 4 * R4(DT * k) ** (2 * round(t_left / DT)),
                                       rel=1e-9)
        assert status[0] == labels.CONSENSUS and reason[0] == "certified"
    else:
        assert V_T[0] == pytest.approx((c * eps) ** 2 / 4, rel=0.2)
        assert status[0] == labels.UNDECIDED


@pytest.mark.parametrize("t_left", [5.0, 10.0])
def test_the_decay_bound_is_exact_in_steps(t_left):
    """Deep inside the ball: V(T) = V R(-dt k)^(2 n) to 1e-9.  A threshold 1e-6 above it
    is certified; 1e-6 below it is not (the continuous rate exp(-2 k t), 2e-5 smaller
    after 100 steps, a step too many, or a rate 1e-6 too fast would certify it)."""
    k, n = 2.0, round(t_left / DT)
    x, v = pair(FAR / 2, 0.2)
    closed = 0.01 * R4(DT * k) ** (2 * n)
    assert 0.01 * np.exp(-2 * k * t_left) < closed * (1 - 1e-5)
    control = C.SDRE(nu=NU, R=FAR)
    for factor, certified in ((1 + 1e-6, True), (1 - 1e-6, False)):
        status, reason, V_T = assert_agrees(control, x, v, t_left, factor * closed)
        assert V_T[0] == pytest.approx(closed, rel=1e-9)
        assert bool(status[0] == labels.CONSENSUS) is certified, (factor, reason[0])


def test_no_label_beyond_the_dt_gate():
    """nu = 1/400: pull 20, dt (pull + a(0)) = 1.05 > 1: nothing is labelled early (a
    state the rule would certify at nu = 1/361, dt (19 + 1) = 1, is labelled)."""
    x, v = pair(1.0, 1e-3)
    assert labels.decide(C.SDRE(nu=1 / 361, R=FAR), CS, x, v, 10.0, THR, dt=DT)[0][0] \
        == labels.CONSENSUS
    status, _ = labels.decide(C.SDRE(nu=1 / 400, R=FAR), CS, x, v, 10.0, THR, dt=DT)
    assert status[0] == labels.UNDECIDED
    assert not labels.within_certified(C.SDRE(nu=1 / 400, R=FAR), CS, 2, np.ones(1),
                                       np.full(1, 1e-12), 10.0, THR, dt=DT).any()


def test_no_label_where_dt_times_the_rate_exceeds_one():
    """Two far agents under Total(38) declaring Within(inf, 34) (true: V decays at 38)
    and its two-agent pull 19 (-du_i/dv_i = 38 (1 - 1/2); the gate dt (19 + 1) = 1 holds): RK4's
    factor at the true rate, R(-1.9) = 0.305, exceeds R(-dt 34) = R(-1.7) = 0.274, so a
    rule without ``dt rate <= 1`` certifies a threshold between the two bounds."""
    @dataclass(frozen=True)
    class Fast(C.Total):
        guarantees = C.Guarantees(decay_within=C.Within(np.inf, 34.0), pull=19.0)
    assert R4(1.9) > R4(1.7) and labels.rk4_inherits(Fast(38.0), CS, DT)
    x, v = pair(FAR, 1.0)
    n = 20
    thr = 0.25 * (R4(1.9) * R4(1.7)) ** n          # between the two bounds
    status, _, V_T = assert_agrees(Fast(38.0), x, v, n * DT, thr)
    assert V_T[0] == pytest.approx(0.25 * R4(1.9) ** (2 * n), rel=1e-4)
    assert status[0] == labels.UNDECIDED


def boundary_flocks(N, R, seed):
    """Flocks whose diameter is near R and whose velocities put D_x + sqrt(2 N V)/k around
    R (from 0.6 R to 1.6 R), at the figure's kernel."""
    rng = np.random.default_rng(seed)
    B = 40
    x = rng.normal(size=(B, N, 2))
    x *= (R * rng.uniform(0.3, 0.95, B) / labels._diameter(x))[:, None, None]
    v = rng.normal(size=(B, N, 2))
    Dx, Vv = labels._diameter(x), ((v - v.mean(1, keepdims=True)) ** 2).sum(-1).mean(-1)
    room = R * rng.uniform(0.6, 1.6, B) - Dx             # the wanted sqrt(2 N V) / k
    v *= (np.clip(room, 1e-3, None) * 2.0 / np.sqrt(2 * N * Vv))[:, None, None]
    return x, v


@pytest.mark.parametrize("N, R", [(3, 1.0), (6, 0.5), (6, 2.0)])
def test_labels_agree_with_rk4_on_flocks_near_the_boundary(N, R):
    """SDRE-local flocks around the rule's boundary: every label decide() gives at several
    horizons and thresholds is the label of plain RK4 at T, and the rule does fire."""
    x, v = boundary_flocks(N, R, seed=N)
    control = C.SDRE(nu=NU, R=R)
    fired = 0
    for t_left in (2.0, 10.0):
        V_T = rk4_V(control, x, v, t_left)
        for thr in (1e-5, 1e-3, float(np.median(V_T))):
            status, _ = labels.decide(control, CS, x, v, t_left, thr, dt=DT)
            done = status != labels.UNDECIDED
            assert ((status == labels.CONSENSUS) == (V_T <= thr))[done].all()
            fired += int(done.sum())
    assert fired > 0


def test_a_sweep_decides_early_and_agrees_with_the_plain_sweep():
    """A small SDRE-local sweep around figure 13's consensus boundary at R = 1: the early
    labels are those of the plain sweep to T, and some runs end before T."""
    spec = sweep.SweepSpec(C.SDRE(nu=NU, R=1.0), N=6, X0=[0.01, 0.05], V0=[0.05, 0.3],
                           per_point=3, seed=4, dt=DT, t_end=25.0)
    early = sweep.run_sweep(spec, progress=False)
    plain = sweep.run_sweep(replace(spec, early_stop=False), progress=False)
    assert (early.consensus == plain.consensus).all()
    assert (early.reason == "certified").any() and (early.t_decided < spec.t_end).any()
