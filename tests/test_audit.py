"""Issue 15, item 2: ``check_guarantees`` audits each declaration, every built-in passes,
false declarations are caught with the state that breaks them, and a sweep refuses
(exit 2, one line) a control whose declarations fail before its early labels use them."""
import math
import textwrap
from dataclasses import dataclass

import numpy as np
import pytest
from numba import njit

import replication
from replication import cli, controls as C, kernels as K
from replication.engine import audit, sweep
from replication.engine.audit import GuaranteeError, check_guarantees

BUILT_INS = [
    C.Uncontrolled(), C.Total(0.8), C.Leader(q=0.3, gamma=1.5, leader=1),
    C.Perturbed(alpha=0.5, beta=2.0, eps=0.3), C.Local(R=0.8, gamma=1.3),
    C.Local(R=0.8, gamma=1.3, form="symmetric"), C.Local(R=0.0), C.Local(R=math.inf),
    C.Weighted(C.PsiEps(0.7), gamma=1.2), C.Weighted(C.PsiRTheta(R=0.5, theta=2.0)),
    C.Farthest(gamma=1.7),
]


def test_public_names():
    assert replication.check_guarantees is check_guarantees
    assert replication.engine.check_guarantees is check_guarantees


@pytest.mark.parametrize("delta", [0.0, 0.5, 1.0, 1.7])
@pytest.mark.parametrize("control", BUILT_INS, ids=lambda c: repr(c)[:40])
def test_every_built_in_passes(control, delta):
    a = check_guarantees(control, K.CuckerSmale(delta), seed=3)
    assert a.ok, [str(v) for v in a.violations]
    declared = control.guarantees
    assert set(a.checked) == {n for n in audit.GUARANTEES
                              if getattr(declared, n) is not None
                              and getattr(declared, n) is not False}
    if delta == 1.0:   # and one RK4 step at the data's dt
        a = check_guarantees(control, K.CuckerSmale(delta), seed=3, dt=0.05)
        assert a.ok, [str(v) for v in a.violations]


@njit(cache=True)
def _spring_apply(x, v, W, cnt, acc, p):
    for c in range(x.shape[0]):
        m = 0.0
        for i in range(x.shape[1]):
            m += x[c, i]
        m /= x.shape[1]
        for i in range(x.shape[1]):
            acc[c, i] += p[0] * (m - x[c, i])


@njit(cache=True)
def _anti_apply(x, v, W, cnt, acc, p):
    for c in range(x.shape[0]):
        m = 0.0
        for i in range(x.shape[1]):
            m += v[c, i]
        m /= x.shape[1]
        for i in range(x.shape[1]):
            acc[c, i] += p[0] * (v[c, i] - m)


@njit(cache=True)
def _push_apply(x, v, W, cnt, acc, p):
    for i in range(x.shape[1]):
        acc[0, i] += p[0]


@njit(cache=True)
def _nothing_apply(x, v, W, cnt, acc, p):
    pass


def _claiming(apply, **declared):
    @dataclass(frozen=True)
    class Claiming(C.Control):
        k: float = 1.0
    Claiming.apply = apply
    Claiming.guarantees = C.Guarantees(**declared)
    return Claiming(2.0)


# each false declaration alone, on a control that breaks exactly it
FALSE = {
    "convex": _claiming(_spring_apply, convex=True),
    "v_nonincreasing": _claiming(_anti_apply, v_nonincreasing=True),
    "mean_conserved": _claiming(_push_apply, mean_conserved=True),
    "decay_rate": _claiming(_nothing_apply, decay_rate=10.0),
    "chi_ball": _claiming(_nothing_apply, chi_ball=C.ChiBall(5.0, 1.0, True)),
    "decay_within": _claiming(_nothing_apply, decay_within=C.Within(1.0, 10.0)),
}


@pytest.mark.parametrize("name", sorted(FALSE))
def test_each_false_declaration_is_caught(name):
    a = check_guarantees(FALSE[name], K.CuckerSmale(1.0))
    assert [v.guarantee for v in a.violations] == [name]
    with pytest.raises(GuaranteeError, match=name):
        a.raise_if_failed()


def test_asymmetric_weights_declared_symmetric_are_caught():
    """The true local mean (weights 1/#Lambda_i, not symmetric) declaring symmetric pairs."""
    @dataclass(frozen=True)
    class MeanClaimingSymmetric(C.Local):
        pass
    MeanClaimingSymmetric.guarantees = C.Guarantees(symmetric_pairs=True)
    a = check_guarantees(MeanClaimingSymmetric(R=1.5, gamma=2.0), K.CuckerSmale(1.0))
    assert [v.guarantee for v in a.violations] == ["symmetric_pairs"]


def test_violation_names_the_state_and_it_really_breaks_the_claim():
    a = check_guarantees(FALSE["decay_rate"], K.CuckerSmale(1.0))
    bad = a.violations[0]
    assert "decay_rate" in str(bad) and "x = [" in str(bad) and "v = [" in str(bad)
    # the reported state: dV/dt of the plain (uncontrolled) dynamics, from a second
    # implementation (finite differences of V along a tiny RK4 step)
    res = replication.simulate(bad.x, bad.v, C.Uncontrolled(), dt=1e-6, t_end=1e-6)
    dV = (res.V[-1] - res.V[0]) / 1e-6
    V0 = res.V[0]
    assert dV > -2 * 10.0 * V0


def test_audit_is_seeded():
    a = check_guarantees(FALSE["convex"], seed=5)
    b = check_guarantees(FALSE["convex"], seed=5)
    assert str(a.violations[0]) == str(b.violations[0])


def test_audit_refuses_bad_input():
    with pytest.raises(ValueError, match="control"):
        check_guarantees(object())
    with pytest.raises(ValueError, match="states"):
        check_guarantees(C.Total(1.0), states=0)


MODULE = textwrap.dedent('''
    from dataclasses import dataclass
    from numba import njit
    from replication import controls

    @njit(cache=True)
    def _nothing(x, v, W, cnt, acc, p):
        pass

    @dataclass(frozen=True)
    class FalseDecay(controls.Control):
        """Does nothing, declares a decay rate of 10."""
        k: float = 1.0
        apply = _nothing
        guarantees = controls.Guarantees(decay_rate=10.0, pull=0.0)
''')


def test_sweep_refuses_a_false_declaration(tmp_path, monkeypatch, capsys):
    (tmp_path / "falsedecay.py").write_text(MODULE)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))

    def boom(*a, **k):
        raise AssertionError("a run was computed before the declarations were audited")
    monkeypatch.setattr(sweep, "run_points", boom)
    code = cli.main(["sweep", "--control", "falsedecay:FalseDecay", "--N", "4", "--X0", "0.1",
                     "--V0", "0.1", "--per-point", "2", "--t-end", "20",
                     "--out", str(tmp_path / "s.mcap")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert "decay_rate" in err and "FalseDecay" in err and "x = [" in err


def test_passing_verdict_is_cached(monkeypatch, tmp_path):
    monkeypatch.setenv("REPLICATION_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(audit, "_memo", {})
    calls = []
    real = audit.check_guarantees
    monkeypatch.setattr(audit, "check_guarantees", lambda *a, **k: calls.append(1) or real(*a, **k))
    ctl, ker = C.Total(0.7), K.CuckerSmale(1.0)
    assert audit.audit_once(ctl, ker).ok and audit.audit_once(ctl, ker).ok
    assert len(calls) == 1
    monkeypatch.setattr(audit, "_memo", {})        # a new process: read from disk
    assert audit.audit_once(ctl, ker).ok and len(calls) == 1
    assert audit.audit_once(C.Total(0.8), ker).ok and len(calls) == 2   # another key


def test_audit_refuses_a_class_or_a_control_as_kernel():
    """Issue 21.5: these were raw AttributeError / TypeError tracebacks."""
    with pytest.raises(ValueError, match="control must be an instance, got the class Total"):
        check_guarantees(C.Total)
    with pytest.raises(ValueError, match="kernel must be a kernel from replication.kernels.*"
                                         "got Total"):
        check_guarantees(C.Total(1.0), C.Total(1.0))
    with pytest.raises(ValueError, match="kernel must be an instance, got the class "
                                         "CuckerSmale"):
        check_guarantees(C.Total(1.0), K.CuckerSmale)
