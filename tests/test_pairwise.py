"""``controls.PairwiseLocal`` (engine/pairwise.py): the compiled hooks against a second
implementation written pair by pair, the closed forms of its module docstring (R = 0,
constant phi), the conserved mean, and the audit of what it declares (a planted false
declaration fails)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

import replication as rp
from replication import controls as C, kernels as K
from replication.engine import audit, model, pairwise
from replication.engine.compiled import hook
from replication.initial import initial_conditions

CS = K.CuckerSmale(1.0)


def state(seed, N=7, d=2, spread=1.0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(N, d)) * spread, rng.normal(size=(N, d))


def reference_u(R, coefficients, gain, x, v, normalise="flock"):
    """Pair by pair: phi from its definition (the hat through the two nearest nodes)."""
    N, d = x.shape
    c = list(coefficients)
    K_ = len(c)
    u = np.zeros((N, d))
    for i in range(N):
        n = N if normalise == "flock" else sum(
            math.sqrt(sum((x[j, k] - x[i, k]) ** 2 for k in range(d))) <= R for j in range(N))
        for j in range(N):
            r = math.sqrt(sum((x[j, k] - x[i, k]) ** 2 for k in range(d)))
            if R == 0 or r > R:
                continue
            if K_ == 1:
                phi = c[0]
            else:
                h = R / (K_ - 1)
                k = min(int(r // h), K_ - 2)
                t = (r - k * h) / h
                phi = (1 - t) * c[k] + t * c[k + 1]
            u[i] += gain / n * phi * (v[j] - v[i])
    return u


def compiled_u(control, x, v):
    """The compiled hooks as the integrator calls them: ``weight`` per ordered pair,
    summed over j in order, then ``apply``."""
    N, d = x.shape
    weight, wp = hook(control, "weight"), control.weight_params()
    xt, vt = np.ascontiguousarray(x.T), np.ascontiguousarray(v.T)
    W, cnt, acc = np.zeros((d, N)), np.zeros(N), np.zeros((d, N))
    for i in range(N):
        for j in range(N):
            w = weight(float(((x[j] - x[i]) ** 2).sum()), wp)
            cnt[i] += w
            W[:, i] += w * (vt[:, j] - vt[:, i])
    hook(control, "apply")(xt, vt, W, cnt, acc, control.params())
    return acc.T


def numpy_u(control, x, v):
    return model.control_term(CS, control, x[None], v[None])[0]


CASES = [(1.0, (1.0, 1.5, 2.0, 1.0), 1.0), (0.7, (0.3,), 2.0), (2.0, (2.0, -1.0, 0.5), 0.5),
         (1.3, tuple(np.linspace(3.0, 0.0, 12)), 1.0)]


@pytest.mark.parametrize("normalise", ["flock", "ball"])
@pytest.mark.parametrize("case", range(len(CASES)))
@pytest.mark.parametrize("d", [1, 2, 3])
def test_hooks_and_numpy_form_against_the_pairwise_reference(case, d, normalise):
    R, c, gain = CASES[case]
    ctl = C.PairwiseLocal(R, c, gain, normalise)
    for seed in range(3):
        x, v = state(10 * case + seed, N=8, d=d, spread=[0.3, 0.8, 2.0][seed])
        want = reference_u(R, c, gain, x, v, normalise)
        np.testing.assert_allclose(compiled_u(ctl, x, v), want, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(numpy_u(ctl, x, v), want, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("normalise", ["flock", "ball"])
def test_compiled_run_matches_the_numpy_integrator(normalise):
    x0, v0 = initial_conditions(3, 3, 12, 2, 0.5, 0.5)
    ctl = C.PairwiseLocal(1.0, (2.0, 0.5, 1.5, 1.0), 1.5, normalise)
    fast = rp.simulate(x0, v0, ctl, dt=0.05, t_end=2.0, backend="numba")
    slow = rp.simulate(x0, v0, ctl, dt=0.05, t_end=2.0, backend="numpy")
    np.testing.assert_allclose(fast.v, slow.v, rtol=0, atol=1e-12)
    assert ctl.compiled


@pytest.mark.parametrize("normalise", ["flock", "ball"])
def test_radius_zero_is_uncontrolled(normalise):
    x0, v0 = initial_conditions(4, 2, 9, 2, 1.0, 1.0)
    x0[:, 1] = x0[:, 0]  # coincident agents: the only ones a ball of radius 0 holds
    ctl = C.PairwiseLocal(0.0, (5.0, 1.0, 2.0), normalise=normalise)
    assert not np.abs(numpy_u(ctl, x0[0], v0[0])).any()
    assert not np.abs(compiled_u(ctl, x0[0], v0[0])).any()
    a = rp.simulate(x0, v0, ctl, dt=0.05, t_end=1.0)
    b = rp.simulate(x0, v0, C.Uncontrolled(), dt=0.05, t_end=1.0)
    assert np.array_equal(a.v, b.v) and np.array_equal(a.x, b.x)


@pytest.mark.parametrize("seed", range(4))
def test_constant_phi_is_the_symmetrised_local_feedback(seed):
    """phi = c: u_i = (gain c / N) sum_{Lambda_R(i)} (v_j - v_i), which is
    Local(R, gamma, "symmetric") = (gamma / eta_R) sum_{Lambda_R(i)} (v_j - v_i) with
    gamma = gain c eta_R / N; with the ball's size for N it is the local mean
    Local(R, gain c, "mean"); both are Total(gain c) when every ball holds the flock."""
    c, gain, R = 1.7, 0.6, 1.0
    x, v = state(seed, N=9, spread=0.8)
    sizes = (model.distances(x) <= R).sum(axis=1)
    assert sizes.min() < sizes.max()  # the balls differ: a real test of the normalisation
    eta = int(sizes.max())
    for K_ in (1, 3, 12):
        ctl = C.PairwiseLocal(R, (c,) * K_, gain)
        want = numpy_u(C.Local(R, gain * c * eta / 9, "symmetric"), x, v)
        np.testing.assert_allclose(compiled_u(ctl, x, v), want, rtol=1e-12, atol=1e-14)
        ball = C.PairwiseLocal(R, (c,) * K_, gain, "ball")
        np.testing.assert_allclose(compiled_u(ball, x, v),
                                   numpy_u(C.Local(R, gain * c, "mean"), x, v),
                                   rtol=1e-12, atol=1e-14)
    for normalise in ("flock", "ball"):
        big = C.PairwiseLocal(100.0, (c, c), gain, normalise)
        np.testing.assert_allclose(compiled_u(big, x, v), numpy_u(C.Total(gain * c), x, v),
                                   rtol=1e-12, atol=1e-14)


def test_mean_is_conserved_for_any_signs():
    x0, v0 = initial_conditions(5, 3, 10, 2, 0.5, 1.0)
    ctl = C.PairwiseLocal(1.5, (2.0, -1.0, 3.0, -0.5), 1.0)
    for b in range(3):
        assert np.abs(compiled_u(ctl, x0[b], v0[b]).sum(axis=0)).max() < 1e-13
    res = rp.simulate(x0, v0, ctl, dt=0.05, t_end=3.0)
    assert np.abs(res.vbar - res.vbar[:, :1]).max() < 1e-13


def test_declarations_follow_the_signs():
    pos = C.PairwiseLocal(1.0, (0.5, 2.0, 1.0), 2.0).guarantees
    assert pos.convex and pos.v_nonincreasing and pos.mean_conserved and pos.symmetric_pairs
    assert pos.chi_ball == C.ChiBall(1.0, 1.0, False) and pos.pull == 4.0
    mixed = C.PairwiseLocal(1.0, (-0.5, 2.0), 2.0).guarantees
    assert not (mixed.convex or mixed.v_nonincreasing) and mixed.chi_ball is None
    assert mixed.mean_conserved and mixed.symmetric_pairs and mixed.pull == 4.0
    assert C.PairwiseLocal(1.0, (-0.5, -2.0)).guarantees.pull == 0.0
    ball = C.PairwiseLocal(1.0, (0.5, 2.0, 1.0), 2.0, "ball").guarantees
    assert ball.convex and ball.chi_ball == C.ChiBall(1.0, 1.0, True) and ball.pull == 4.0
    assert not (ball.v_nonincreasing or ball.mean_conserved or ball.symmetric_pairs)
    assert C.PairwiseLocal(1.0, (-0.5, 2.0), normalise="ball").guarantees == C.Guarantees(
        pull=2.0)


@pytest.mark.parametrize("ctl", [C.PairwiseLocal(1.0, (0.5, 2.0, 1.0), 2.0),
                                 C.PairwiseLocal(0.6, (4.0, 3.0, 4.5, 2.0, 0.1)),
                                 C.PairwiseLocal(1.0, (-3.0, 1.0, 2.0)),
                                 C.PairwiseLocal(0.0, (1.0,)),
                                 C.PairwiseLocal(1.0, (0.5, 2.0, 1.0), 2.0, "ball"),
                                 C.PairwiseLocal(0.7, (1.0, -2.0, 3.0), 1.0, "ball")])
def test_audit_confirms_the_declarations(ctl):
    for kernel in (CS, K.CuckerSmale(0.5)):
        a = rp.check_guarantees(ctl, kernel, seed=3, states=60, dt=0.05)
        assert a.ok and "pull" in a.checked, [str(v) for v in a.violations]


@dataclass(frozen=True)
class ClaimsConvex(C.PairwiseLocal):
    @property
    def guarantees(self):  # the non-negative case's declarations, whatever the signs
        return C.Guarantees(convex=True, v_nonincreasing=True, mean_conserved=True,
                            symmetric_pairs=True, pull=self.gain * max(self.coefficients))


@dataclass(frozen=True)
class ClaimsLargestPhi(C.PairwiseLocal):
    @property
    def guarantees(self):  # Theorem th:HaHaKimExtended at the largest phi, not the smallest
        c = self.coefficients
        return C.Guarantees(chi_ball=C.ChiBall(self.gain * max(c), self.R, False),
                            pull=self.gain * max(c))


@dataclass(frozen=True)
class ClaimsSymmetric(C.PairwiseLocal):
    @property
    def guarantees(self):  # the flock form's declarations for any normalisation
        return C.PairwiseLocal(self.R, self.coefficients, self.gain).guarantees


@dataclass(frozen=True)
class ClaimsSmallPull(C.PairwiseLocal):
    @property
    def guarantees(self):
        return C.Guarantees(pull=self.gain * max(self.coefficients) / 10)


def test_planted_false_declarations_fail_the_audit():
    def failed(ctl):
        return {v.guarantee for v in rp.check_guarantees(ctl, seed=1).violations}
    assert {"convex", "v_nonincreasing"} <= failed(ClaimsConvex(1.0, (-3.0, 0.5, 0.5)))
    assert failed(ClaimsLargestPhi(1.0, (0.1, 5.0))) == {"chi_ball"}
    assert failed(ClaimsSmallPull(2.0, (1.0, 2.0))) == {"pull"}
    # the ball's normalisation breaks the symmetry: vbar moves
    assert "mean_conserved" in failed(ClaimsSymmetric(1.0, (1.0, 2.0, 0.5), normalise="ball"))
    with pytest.raises(audit.GuaranteeError, match="chi_ball"):
        rp.check_guarantees(ClaimsLargestPhi(1.0, (0.1, 5.0))).raise_if_failed()


def test_bad_parameters_are_named():
    for kwargs, match in [({"R": -1.0}, "R must be in"), ({"R": math.inf}, "R must be finite"),
                          ({"R": math.nan}, "R must be finite"),
                          ({"coefficients": ()}, "1 to 12"),
                          ({"coefficients": (1.0,) * 13}, "1 to 12"),
                          ({"coefficients": (1.0, math.nan)},
                           r"coefficients\[1\] must be finite"),
                          ({"coefficients": "1,x"}, "separated by commas"),
                          ({"coefficients": (1.0, "a")}, r"coefficients\[1\] must be a real"),
                          ({"gain": -0.5}, "gain must be in"), ({"gain": math.inf}, "gain"),
                          ({"normalise": "mean"}, "normalise must be 'flock' or 'ball'")]:
        args = {"R": 1.0, "coefficients": (1.0, 2.0), **kwargs}
        with pytest.raises(ValueError, match=match):
            C.PairwiseLocal(**args)


def test_coefficients_from_text_and_numbers_and_the_description():
    assert C.PairwiseLocal(1.0, "0.5,1,2").coefficients == (0.5, 1.0, 2.0)
    assert C.PairwiseLocal(1.0, 3).coefficients == (3.0,)
    assert C.PairwiseLocal(1.0, np.array([1, 2])).coefficients == (1.0, 2.0)
    assert C.PairwiseLocal is pairwise.PairwiseLocal
    a, b = C.PairwiseLocal(1.0, (1.0, 2.0)), C.PairwiseLocal(1.0, (1.0, 2.5))
    assert a.describe() != b.describe()  # the keys of logs and audits tell them apart
    assert a.describe()["coefficients"] == [1.0, 2.0]
