"""Issue 15, item 10: every declaration a label rule reads is pinned.

For each of ``convex``, ``v_nonincreasing``, ``decay_rate``, ``chi_ball``,
``decay_within`` and ``symmetric_pairs`` there is a control that honestly does not claim
it and a state where the rule reading it, run as if it were claimed, gives a label that
plain RK4 to the horizon contradicts.  The honest control must get no wrong label there, so a rule
that stops reading its declaration (treats it as claimed) fails this suite, and the
toggled control must get the wrong one, so the state really is a witness.
"""
from dataclasses import dataclass, replace

import numpy as np
import pytest

from replication import controls as C, kernels as K, labels, simulate

CS = K.CuckerSmale(1.0)
T_LEFT, THR, DT = 20.0, 1e-5, 0.05


@dataclass(frozen=True)
class AntiAlign(C.Control):
    """u_i = k (v_i - vbar): pushes velocities apart, V grows like exp(2 k t)."""
    k: float = 1.0
    guarantees = C.Guarantees(pull=0.0)   # -du_i/dv_i = -k (1 - 1/N) <= 0

    def u(self, x, v, r):
        return self.k * (v - v.mean(axis=1, keepdims=True))


@dataclass(frozen=True)
class Nothing(C.Control):
    """u = 0, declaring nothing but its pull (0)."""
    guarantees = C.Guarantees(pull=0.0)

    def u(self, x, v, r):
        return np.zeros_like(v)


@dataclass(frozen=True)
class FollowLeader(C.Control):
    """u_i = gamma chi(|x_i - x_0| <= R) (v_0 - v_i): agent 0's neighbours align with it.
    Convex, acting only within R of agent 0, but not symmetric: the leader is not pulled,
    so a group's mean velocity moves toward the leader's by forces inside the group."""
    gamma: float = 2.0
    R: float = 50.0
    guarantees = C.Guarantees(convex=True, chi_ball=C.ChiBall(2.0, 50.0, True), pull=2.0)

    def u(self, x, v, r):
        near = (r[:, :, :1] <= self.R)
        return self.gamma * near * (v[:, :1, :] - v)


def toggled(control, **claims):
    """The same dynamics, declaring ``claims`` on top of its honest guarantees."""
    cls = type(f"{type(control).__name__}Claiming", (type(control),), {})
    cls.guarantees = replace(control.guarantees, **claims)
    return dataclass(frozen=True)(cls)(**{f: getattr(control, f)
                                         for f in control.__dataclass_fields__})


def rk4_consensus(control, x, v):
    res = simulate(x, v, control, kernel=CS, dt=DT, t_end=T_LEFT, save_every=round(T_LEFT / DT),
                   store="observables", backend="numpy", progress=False)
    return bool(res.V[0, -1] <= THR), float(res.V[0, -1])


def far_pair(speed):
    """Two agents 1000 apart (the kernel is ~1e-6 there), relative speed ``speed``."""
    x = np.array([[[0.0, 0.0], [1000.0, 0.0]]])
    v = np.array([[[-speed / 2, 0.0], [speed / 2, 0.0]]])
    return x, v


def leader_groups():
    """Group A: the leader (agent 0, at 1 - eps) and two slow neighbours within R (30 away,
    where the kernel barely slows the leader); group B: one agent 1000 ahead at speed 1.
    The neighbours align with the leader, so all end near 1 - eps: V(T) ~ (3/16) eps^2,
    consensus, while the group means differ by 2/3 now."""
    eps = 1e-3
    x = np.array([[[0.0, 0.0], [-30.0, 5.0], [-30.0, -5.0], [1000.0, 0.0]]])
    v = np.array([[[1.0 - eps, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]])
    return x, v


CASES = {
    # the diameter rule: D^2/2 <= threshold, but V grows without convexity
    "convex": (AntiAlign(1.0), dict(convex=True), far_pair(np.sqrt(THR)), labels.CONSENSUS),
    # the monotone rule: V <= threshold now, but V grows
    "v_nonincreasing": (AntiAlign(1.0), dict(v_nonincreasing=True), far_pair(np.sqrt(2 * THR)),
                        labels.CONSENSUS),
    # the certified rule with a rate: nothing makes V decay between agents 1000 apart
    "decay_rate": (Nothing(), dict(decay_rate=10.0), far_pair(0.1), labels.CONSENSUS),
    # Theorem HaHaKimExtended with a gain the control does not have
    "chi_ball": (Nothing(), dict(chi_ball=C.ChiBall(5.0, 1e4, False)), far_pair(0.1),
                 labels.CONSENSUS),
    # a rate inside a ball of radius 1e4 that nothing gives (the pair stays inside)
    "decay_within": (Nothing(), dict(decay_within=C.Within(1e4, 10.0)), far_pair(0.1),
                     labels.CONSENSUS),
    # the separated rule's bound on the group means, which move here by inner forces
    "symmetric_pairs": (FollowLeader(), dict(symmetric_pairs=True), leader_groups(),
                        labels.NO_CONSENSUS),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_declaration_is_read_by_its_rule(name):
    honest, claims, (x, v), wrong = CASES[name]
    truth, V_T = rk4_consensus(honest, x, v)
    assert truth == (wrong == labels.NO_CONSENSUS), (name, V_T)
    # honest: no wrong label (a rule that ignored the missing claim would give one)
    status, reason = labels.decide(honest, CS, x, v, T_LEFT, THR, dt=DT)
    assert status[0] != wrong, (name, reason[0])
    # toggled: the rule reading the claim fires, against RK4
    liar = toggled(honest, **claims)
    assert getattr(liar.guarantees, name) == claims[name]
    status, reason = labels.decide(liar, CS, x, v, T_LEFT, THR, dt=DT)
    assert status[0] == wrong, (name, reason[0], V_T)


def test_the_audit_catches_every_toggled_declaration():
    """The same false claims are refused by check_guarantees before a sweep uses them."""
    from replication import check_guarantees
    for name, (honest, claims, _, _) in CASES.items():
        assert check_guarantees(honest, CS).ok, name
        caught = {v.guarantee for v in check_guarantees(toggled(honest, **claims), CS).violations}
        assert name in caught, (name, caught)
