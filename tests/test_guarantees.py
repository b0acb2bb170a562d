"""Every control's declared guarantees hold, checked by the engine's audit
(``replication.check_guarantees``, from the numpy specification), and the checker
rejects false declarations (more in ``test_audit.py``).
"""
from __future__ import annotations

import inspect
import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, strategies as st
from numba import njit

from replication import check_guarantees, controls as C, dynamics, kernels as K, labels
from replication.initial import initial_conditions

# one or more instances of every control class in replication.controls
INSTANCES = [
    C.Uncontrolled(), C.Total(0.8), C.Leader(q=0.3, gamma=1.5, leader=1),
    C.Perturbed(alpha=0.5, beta=2.0, eps=0.3), C.Local(R=0.8, gamma=1.3),
    C.Local(R=0.8, gamma=1.3, form="symmetric"), C.Local(R=0.0), C.Local(R=math.inf),
    C.Weighted(C.PsiEps(0.7), gamma=1.2), C.Weighted(C.PsiRTheta(R=0.5, theta=2.0)),
    C.Farthest(gamma=1.7),
]


def test_every_control_class_is_checked():
    classes = {obj for _, obj in inspect.getmembers(C, inspect.isclass)
               if issubclass(obj, C.Control) and obj is not C.Control}
    assert classes == {type(c) for c in INSTANCES}


@given(seed=st.integers(0, 2**32 - 1), delta=st.sampled_from([0.0, 0.5, 1.0, 1.7]))
def test_declared_guarantees_hold(seed, delta):
    """The engine's audit (replication.engine.audit) at states drawn from ``seed``."""
    for control in INSTANCES:
        a = check_guarantees(control, K.CuckerSmale(delta), seed=seed, states=10)
        assert a.ok, [str(v) for v in a.violations]


@njit(cache=True)
def spring_apply(x, v, W, cnt, acc, p):
    # u_i = -k (x_i - xbar): a spring to the centre, not an alignment control
    for c in range(x.shape[0]):
        xbar = x[c].mean()
        for i in range(x.shape[1]):
            acc[c, i] -= p[0] * (x[c, i] - xbar)


@dataclass(frozen=True)
class Spring(C.Control):
    k: float = 1.0
    apply = spring_apply


@dataclass(frozen=True)
class SpringClaimingAll(Spring):
    guarantees = C.Guarantees(convex=True, v_nonincreasing=True, decay_rate=0.1)


def test_checker_rejects_false_declarations():
    """A spring to the centre declaring convexity and decay is caught on some state."""
    a = check_guarantees(SpringClaimingAll(3.0), K.CuckerSmale(1.0))
    assert {v.guarantee for v in a.violations} == {"convex", "v_nonincreasing", "decay_rate"}


def test_undeclared_control_gets_only_the_horizon():
    assert labels.early_rules(Spring(1.0), K.CuckerSmale(1.0)) == ()
    # a state every early rule would decide for a convex control
    x, v = initial_conditions(0, 4, 5, 2, 0.01, 1e-12)
    status, _ = labels.decide(Spring(1.0), K.CuckerSmale(1.0), x, v, 100.0, 1e-5, dt=0.05)
    assert (status == labels.UNDECIDED).all()
    status, reason = labels.decide(C.Total(1.0), K.CuckerSmale(1.0), x, v, 100.0, 1e-5, dt=0.05)
    assert (status == labels.CONSENSUS).all() and set(reason) == {"diameter"}


def test_early_rules_follow_declarations():
    cs = K.CuckerSmale(1.0)
    assert labels.early_rules(C.Local(1.0), cs) == ("diameter", "certified", "separated")
    assert labels.early_rules(C.Local(1.0, form="symmetric"), cs) == (
        "diameter", "monotone", "certified", "separated")
    assert labels.early_rules(C.Perturbed(1.0), cs) == ()
    assert labels.early_rules(C.Total(1.0), cs) == ("diameter", "monotone", "certified")
    assert labels.early_rules(C.Farthest(1.0), cs) == ("diameter", "monotone", "certified")
    # a kernel that is not declared Cucker-Smale gets no theorem of that family
    assert labels.early_rules(C.Local(1.0), K.Custom(lambda r: np.exp(-r))) == ("diameter",)


@pytest.mark.parametrize("d", [1, 2, 3])
def test_farthest_compiled_against_numpy_and_its_rate(d):
    from replication import simulate
    x0, v0 = initial_conditions(8, 4, 9, d, 1.0, 1.0)
    ctl = C.Farthest(gamma=2.0)
    fast = simulate(x0, v0, ctl, dt=0.02, t_end=2.0, backend="numba")
    slow = simulate(x0, v0, ctl, dt=0.02, t_end=2.0, backend="numpy")
    np.testing.assert_allclose(fast.v, slow.v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-12)
    # only the farthest agent is controlled: the others feel the kernel alone
    r = dynamics.distances(x0)
    u = ctl.u(x0, v0, r)
    assert ((np.abs(u).sum(-1) > 0).sum(-1) == 1).all()
    # V(t) <= V(0) exp(-2 (gamma/N) t) along the run, and vbar moves
    bound = fast.V[:, :1] * np.exp(-2.0 * ctl.guarantees.rate(9) * fast.t)
    assert (fast.V <= bound * (1 + 1e-9)).all()
    assert np.abs(fast.vbar[:, -1] - fast.vbar[:, 0]).max() > 1e-3
