"""Issue 21, part 1: a declared guarantee is used only where one RK4 step at the run's dt
inherits it, a run that blows up raises (naming dt and the control) instead of giving
V = inf, inputs that overflow X and V are refused, and an audit fails a NaN hook.

The independent answers are closed forms: RK4's stability polynomial
``R(-z) = 1 - z + z^2/2 - z^3/6 + z^4/24`` (written out here, not taken from the
package), which is exactly the per-step factor of total feedback when the kernel is
negligible (agents 1e8 apart: pair weights below 1e-16), and its real root
``z^3 - 4 z^2 + 12 z - 24 = 0``.
"""
from dataclasses import dataclass

import numpy as np
import pytest

from replication import NonFiniteStateError, controls as C, kernels as K, simulate
from replication.engine import labels, sweep
from replication.engine.audit import check_guarantees

CS = K.CuckerSmale(1.0)
DT = 0.05


def R(z):
    """RK4's stability polynomial at -z, from its definition (Taylor series of exp to 4)."""
    return 1.0 - z + z ** 2 / 2.0 - z ** 3 / 6.0 + z ** 4 / 24.0


def far_flock(N=4, d=2, seed=0):
    """Agents 1e8 apart along the first axis with small random velocities: the kernel
    (1 + r^2)^-1 <= 1e-16 is negligible, so total feedback is exactly linear."""
    rng = np.random.default_rng(seed)
    x = np.zeros((1, N, d))
    x[0, :, 0] = 1e8 * np.arange(N)
    return x, rng.normal(size=(1, N, d))


def V(v):
    return ((v - v.mean(axis=-2, keepdims=True)) ** 2).sum(-1).mean(-1)


def test_stability_limit_is_the_root_of_the_closed_form():
    roots = np.roots([1.0, -4.0, 12.0, -24.0])
    real = float(roots[np.abs(roots.imag) < 1e-12].real[0])
    assert labels.Z_STABLE == pytest.approx(real, rel=1e-12)
    assert R(labels.Z_STABLE) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("side", [-1, 1], ids=["below", "above"])
def test_total_feedback_per_step_factor_just_below_and_above_the_limit(side):
    """gamma dt = Z_STABLE (1 -+ 1e-3): V shrinks (grows) by exactly R(-gamma dt)^2 a step.
    Total feedback as Perturbed with beta = 0 (the same u, no declared pull): Total itself
    is refused at both, since dt (gamma + a(0)) > Z_STABLE (tests/test_stability.py)."""
    z = labels.Z_STABLE * (1 + side * 1e-3)
    x, v = far_flock()
    with pytest.raises(ValueError, match="largest stable dt"):
        simulate(x, v, C.Total(z / DT), kernel=CS, dt=DT, t_end=5 * DT)
    res = simulate(x, v, C.Perturbed(z / DT, beta=0.0), kernel=CS, dt=DT, t_end=5 * DT)
    ratio = res.V[0, 1:] / res.V[0, :-1]
    np.testing.assert_allclose(ratio, R(z) ** 2, rtol=1e-9)
    assert (ratio < 1).all() if side < 0 else (ratio > 1).all()


def test_the_label_gate_is_at_dt_pull_plus_kernel_max_equal_one():
    """Total(gamma) with the Cucker-Smale kernel (a(0) = 1): early labels just below
    dt (gamma + 1) = 1, none just above."""
    x, v = far_flock()
    v = 1.0 + 1e-6 * v                        # V ~ 1e-12: every rule would fire
    for gamma, fires in ((1 / DT - 1) * (1 - 1e-3), True), ((1 / DT - 1) * (1 + 1e-3), False):
        ctl = C.Total(gamma)
        assert labels.rk4_inherits(ctl, CS, DT) is fires
        status, reason = labels.decide(ctl, CS, x, v, 100.0, 1e-5, dt=DT)
        assert bool(status[0] == labels.CONSENSUS) is fires, (gamma, reason)
        assert bool(labels.early_rules(ctl, CS, DT)) is fires


def test_no_rule_certifies_at_an_unstable_dt():
    """Total(100) at dt = 0.05 (gamma dt = 5 > Z_STABLE): the run grows (closed form), so
    no label may say consensus, whatever V is now."""
    assert R(100 * DT) > 1
    x, v = far_flock()
    v = 1.0 + 1e-3 * v
    ctl = C.Total(100.0)
    status, _ = labels.decide(ctl, CS, x, v, 10.0, 1e-5, dt=DT)
    assert (status == labels.UNDECIDED).all()
    assert not labels.certified(ctl, CS, 4, np.array([1e-6]), V(v), 10.0, 1e-5, dt=DT).any()
    assert labels.early_rules(ctl, CS, DT) == ()
    assert labels.early_rules(ctl, CS) != ()   # the declarations themselves are still there


def test_certified_uses_the_discrete_rate():
    """gamma dt = 0.9 (inside the gate with a(0) = 1): over n steps V shrinks by R(-0.9)^(2n),
    less than exp(-2 gamma n dt).  A state between the two bounds is not certified, and
    the run ends above the threshold, as the closed form says."""
    gamma, n, thr = 0.9 / DT, 4, 1e-5
    x, v = far_flock()
    discrete, continuous = R(0.9) ** (2 * n), np.exp(-2 * 0.9 * n)
    assert continuous < discrete
    v *= np.sqrt(thr / np.sqrt(discrete * continuous) / V(v))[:, None, None]  # in between
    ctl = C.Total(gamma)
    assert not labels.certified(ctl, CS, 4, np.zeros(1), V(v), n * DT, thr, dt=DT).any()
    end = simulate(x, v, ctl, kernel=CS, dt=DT, t_end=n * DT).V[0, -1]
    assert end == pytest.approx(V(v)[0] * discrete, rel=1e-9) and end > thr
    # and certified just below the discrete bound
    assert labels.certified(ctl, CS, 4, np.zeros(1), V(v) * continuous / discrete * 0.99,
                            n * DT, thr, dt=DT).all()


def test_simulate_raises_naming_dt_and_control_when_the_run_blows_up():
    x, v = far_flock()
    x[0, :, 0] *= 1e-8                       # a flock 1 apart: the case
    # declared pull: refused before the run (issue 29, tests/test_stability.py)
    with pytest.raises(ValueError) as err:
        simulate(x, v, C.Total(100.0), kernel=CS, dt=DT, t_end=10.0)
    assert "dt = 0.05" in str(err.value) and "Total(gamma=100)" in str(err.value)
    assert "\n" not in str(err.value)
    # no declared pull (the same u as Perturbed with beta = 0): raised once it blows up
    with pytest.raises(NonFiniteStateError) as err:
        simulate(x, v, C.Perturbed(100.0, beta=0.0), kernel=CS, dt=DT, t_end=10.0)
    assert "dt = 0.05" in str(err.value) and "Perturbed(alpha=100" in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("early_stop", [True, False])
def test_sweep_at_an_unstable_dt_raises_instead_of_labelling(early_stop, recwarn):
    with pytest.raises(ValueError, match="dt = 0.05"):
        sweep.SweepSpec(C.Total(100.0), N=5, X0=[0.5], V0=[0.5], per_point=2, dt=DT,
                        t_end=10.0, early_stop=early_stop)
    spec = sweep.SweepSpec(C.Perturbed(100.0, beta=0.0), N=5, X0=[0.5], V0=[0.5],
                           per_point=2, dt=DT, t_end=10.0, early_stop=early_stop)
    with pytest.raises(NonFiniteStateError, match="dt = 0.05"):
        sweep.run_sweep(spec, progress=False)
    if early_stop:
        assert any(issubclass(w.category, sweep.NoEarlyLabels) for w in recwarn)


@pytest.mark.parametrize("which", ["x0", "v0"])
def test_inputs_that_overflow_X_and_V_are_refused(which):
    x, v = far_flock()
    x[0, :, 0] *= 1e-8
    big = {"x0": x * 1e300, "v0": v}, {"x0": x, "v0": v * 1e300}
    kw = big[0] if which == "x0" else big[1]
    with pytest.raises(ValueError, match=rf"{which} must have entries of magnitude at most"):
        simulate(kw["x0"], kw["v0"], C.Total(1.0), dt=DT, t_end=1.0)


def test_audit_fails_a_hook_returning_nan():
    @dataclass(frozen=True)
    class NaNControl(C.Control):
        """Declares convexity and V non-increasing, returns NaN."""
        guarantees = C.Guarantees(convex=True, v_nonincreasing=True)

        def u(self, x, v, r):
            return np.full_like(v, np.nan)

    a = check_guarantees(NaNControl(), CS, states=10)
    assert not a.ok and a.violations[0].guarantee == "finite"


def test_audit_checks_the_discrete_step_at_the_given_dt():
    """Total(100) is honest for the ODE, but one RK4 step at dt = 0.05 grows V (closed form
    R(-5)^2 > 1 on the feedback modes); at dt = 0.005 (gamma dt = 0.5) it passes."""
    assert check_guarantees(C.Total(100.0), CS, states=20).ok
    bad = check_guarantees(C.Total(100.0), CS, states=20, dt=DT)
    assert {"v_nonincreasing", "decay_rate"} <= {b.guarantee for b in bad.violations}
    assert check_guarantees(C.Total(100.0), CS, states=20, dt=0.005).ok


def test_audit_catches_an_understated_pull():
    @dataclass(frozen=True)
    class Understated(C.Total):
        @property
        def guarantees(self):
            return C.Guarantees(convex=True, pull=self.gamma / 10)

    bad = check_guarantees(Understated(2.0), CS, states=10)
    assert [b.guarantee for b in bad.violations] == ["pull"]
