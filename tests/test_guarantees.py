"""Every control's declared guarantees hold, checked from the numpy specification.

The declarations (``controls.Guarantees``) are what the early labels of sweeps
rely on, so each one is tested on random states: the exact identities
``dV/dt = (2/N) sum_i <dv_i/dt, v_i - vbar>`` (proof of Lemma bigv_growth) and
``d vbar/dt = (1/N) sum_i u_i``, and for ``convex`` the necessary condition that
the largest velocity difference does not grow.  The checker itself is shown to
reject false declarations.
"""
from __future__ import annotations

import inspect
import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, strategies as st
from numba import njit

from replication import controls as C, dynamics, kernels as K, labels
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


def violations(control, kernel, x, v):
    """The declared guarantees of ``control`` that fail at the state (x, v), (N, d)."""
    g = control.guarantees
    N = x.shape[0]
    r = dynamics.distances(x[None])
    u = control.u(x[None], v[None], r)[0]
    acc = dynamics.alignment(kernel, x[None], v[None], r)[0] + u
    vperp = v - v.mean(axis=0)
    V = float((vperp ** 2).sum()) / N
    dV = 2.0 / N * float((acc * vperp).sum())
    scale = 1e-12 * (1.0 + float(np.abs(v).max()) ** 2)
    bad = []
    if g.mean_conserved and np.abs(u.sum(axis=0)).max() > scale:
        bad.append("mean_conserved")
    if g.v_nonincreasing and dV > scale:
        bad.append("v_nonincreasing")
    rate = g.rate(N)
    if rate is not None and dV > -2.0 * rate * V + scale:
        bad.append("decay_rate")
    if g.convex:
        diff = v[:, None, :] - v[None, :, :]
        i, j = np.unravel_index(np.argmax((diff ** 2).sum(-1)), (N, N))
        if float((acc[i] - acc[j]) @ (v[i] - v[j])) > scale:
            bad.append("convex")
    return bad


@given(seed=st.integers(0, 2**32 - 1), N=st.integers(2, 8), d=st.integers(1, 3),
       delta=st.sampled_from([0.0, 0.5, 1.0, 1.7]), X0=st.floats(0.05, 3.0))
def test_declared_guarantees_hold(seed, N, d, delta, X0):
    x, v = initial_conditions(seed, None, N, d, X0, 1.0)
    for control in INSTANCES:
        if isinstance(control, C.Leader) and control.leader >= N:
            continue
        assert violations(control, K.CuckerSmale(delta), x, v) == [], control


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
    found = set()
    for seed in range(20):
        x, v = initial_conditions(seed, None, 5, 2, 1.0, 0.01)
        found.update(violations(SpringClaimingAll(3.0), K.CuckerSmale(1.0), x, v))
    assert found == {"convex", "v_nonincreasing", "decay_rate"}


def test_undeclared_control_gets_only_the_horizon():
    assert labels.early_rules(Spring(1.0), K.CuckerSmale(1.0)) == ()
    # a state every early rule would decide for a convex control
    x, v = initial_conditions(0, 4, 5, 2, 0.01, 1e-12)
    status, _ = labels.decide(Spring(1.0), K.CuckerSmale(1.0), x, v, 100.0, 1e-5)
    assert (status == labels.UNDECIDED).all()
    status, reason = labels.decide(C.Total(1.0), K.CuckerSmale(1.0), x, v, 100.0, 1e-5)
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
