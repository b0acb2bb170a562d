"""Bad input raises ValueError naming the parameter; a blow-up raises
NonFiniteStateError naming the step size instead of returning NaNs."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

import replication
from replication import NonFiniteStateError, controls as C, kernels as K, simulate
from replication.initial import initial_conditions

X0, V0 = initial_conditions(0, None, 3, 2, 1.0, 1.0)
NAN, INF = math.nan, math.inf


def _names(param, exc):
    msg = str(exc.value)
    assert re.search(rf"(?<![A-Za-z0-9_]){re.escape(param)}(?![A-Za-z0-9_])", msg), \
        f"message does not name {param!r}: {msg!r}"


def _sim(**kw):
    args = dict(x0=X0, v0=V0, control=C.Uncontrolled(), dt=0.1, t_end=1.0)
    args.update(kw)
    rest = {k: a for k, a in args.items() if k not in ("x0", "v0", "control")}
    return lambda: simulate(args["x0"], args["v0"], args["control"], **rest)


def _increasing(r):
    return 1.0 + 0.01 * np.asarray(r)


def _negative(r):
    return -1.0 / (1.0 + np.asarray(r) ** 2)


def _zero_somewhere(r):
    return np.maximum(1.0 - np.asarray(r), 0.0)


BAD = [
    # controls
    ("gamma", lambda: C.Total(gamma=-1.0)),
    ("gamma", lambda: C.Total(gamma=NAN)),
    ("gamma", lambda: C.Total(gamma=INF)),
    ("q", lambda: C.Leader(q=0.0)),
    ("q", lambda: C.Leader(q=-0.1)),
    ("q", lambda: C.Leader(q=1.5)),
    ("q", lambda: C.Leader(q=NAN)),
    ("gamma", lambda: C.Leader(q=0.5, gamma=-0.5)),
    ("leader", lambda: C.Leader(q=0.5, leader=-1)),
    ("leader", lambda: C.Leader(q=0.5, leader=1.5)),
    ("alpha", lambda: C.Perturbed(alpha=-1.0)),
    ("beta", lambda: C.Perturbed(alpha=1.0, beta=-1.0)),
    ("eps", lambda: C.Perturbed(alpha=1.0, eps=-1e-5)),
    ("delta_fn", lambda: C.Perturbed(alpha=1.0, delta_fn=3.0)),
    ("R", lambda: C.Local(R=-0.5)),
    ("R", lambda: C.Local(R=NAN)),
    ("gamma", lambda: C.Local(R=1.0, gamma=-1.0)),
    ("form", lambda: C.Local(R=1.0, form="median")),
    ("theta", lambda: C.PsiRTheta(R=1.0, theta=1.0)),
    ("theta", lambda: C.PsiRTheta(R=1.0, theta=0.5)),
    ("theta", lambda: C.PsiRTheta(R=1.0, theta=-2.0)),
    ("R", lambda: C.PsiRTheta(R=-1.0, theta=2.0)),
    ("eps", lambda: C.PsiEps(eps=-0.1)),
    ("psi", lambda: C.Weighted(psi=2.0)),
    ("gamma", lambda: C.Weighted(psi=C.PsiEps(1.0), gamma=-1.0)),
    # kernels
    ("delta", lambda: K.CuckerSmale(-0.5)),
    ("delta", lambda: K.CuckerSmale(NAN)),
    ("fn", lambda: K.Custom(_increasing)),
    ("fn", lambda: K.Custom(_negative)),
    ("fn", lambda: K.Custom(_zero_somewhere)),
    ("fn", lambda: K.Custom(42)),
    # simulate: step, horizon, saving
    ("dt", _sim(dt=0.0)),
    ("dt", _sim(dt=-0.1)),
    ("dt", _sim(dt=NAN)),
    ("dt", _sim(dt=INF)),
    ("t_end", _sim(dt=0.1, t_end=1.03)),
    ("t_end", _sim(dt=0.3, t_end=1.0)),
    ("t_end", _sim(t_end=-1.0)),
    ("t_end", _sim(t_end=NAN)),
    ("save_every", _sim(save_every=0)),
    ("save_every", _sim(save_every=3)),
    ("store", _sim(store="some")),
    ("backend", _sim(backend="gpu")),
    ("backend", _sim(kernel=K.Custom(lambda r: 1.0 / (1.0 + np.asarray(r))), backend="numba")),
    ("backend", _sim(control=C.Weighted(lambda r: 1.0 / (1.0 + np.asarray(r))), backend="numba")),
    ("control", _sim(control="total")),
    ("kernel", _sim(kernel=1.0)),
    # simulate: the state
    ("N", _sim(x0=np.zeros((1, 2)), v0=np.zeros((1, 2)))),
    ("N", _sim(x0=np.zeros((4, 1, 2)), v0=np.zeros((4, 1, 2)))),
    ("d", _sim(x0=np.zeros((3, 4)), v0=np.zeros((3, 4)))),
    ("d", _sim(x0=np.zeros((2, 3, 4)), v0=np.zeros((2, 3, 4)))),
    ("x0", _sim(v0=np.zeros((4, 2)))),
    ("v0", _sim(v0=np.zeros((3, 3)))),
    ("x0", _sim(x0=np.zeros(6), v0=np.zeros(6))),
    ("x0", _sim(x0=np.where(np.arange(6).reshape(3, 2) == 4, NAN, X0))),
    ("x0", _sim(x0=np.where(np.arange(6).reshape(3, 2) == 1, INF, X0))),
    ("v0", _sim(v0=np.where(np.arange(6).reshape(3, 2) == 2, NAN, V0))),
    ("v0", _sim(v0=np.where(np.arange(6).reshape(3, 2) == 0, -INF, V0))),
    ("leader", _sim(control=C.Leader(q=0.5, leader=3))),
    ("leader", _sim(control=C.Leader(q=0.5, leader=3), backend="numpy")),
    ("leader", _sim(control=C.Leader(q=0.5, leader=7), x0=np.zeros((2, 3, 2)),
                    v0=np.zeros((2, 3, 2)))),
    # initial conditions
    ("X0", lambda: initial_conditions(0, 2, 3, 2, -1.0, 1.0)),
    ("X0", lambda: initial_conditions(0, 2, 3, 2, np.array([1.0, -0.1]), 1.0)),
    ("X0", lambda: initial_conditions(0, 2, 3, 2, NAN, 1.0)),
    ("V0", lambda: initial_conditions(0, 2, 3, 2, 1.0, -1e-9)),
    ("V0", lambda: initial_conditions(0, None, 3, 2, 1.0, INF)),
    ("N", lambda: initial_conditions(0, 2, 1, 2, 1.0, 1.0)),
    ("N", lambda: initial_conditions(0, 2, 2.5, 2, 1.0, 1.0)),
    ("d", lambda: initial_conditions(0, 2, 3, 4, 1.0, 1.0)),
    ("d", lambda: initial_conditions(0, 2, 3, 0, 1.0, 1.0)),
    ("batch", lambda: initial_conditions(0, 0, 3, 2, 1.0, 1.0)),
]


@pytest.mark.parametrize("param, call", BAD, ids=[f"{p}-{i}" for i, (p, _) in enumerate(BAD)])
def test_bad_input_raises_value_error_naming_parameter(param, call):
    with pytest.raises(ValueError) as exc:
        call()
    _names(param, exc)


def test_leader_index_checked_in_reference_rhs():
    """The numpy reference control itself refuses an index outside [0, N-1]."""
    from replication import dynamics
    with pytest.raises(ValueError) as exc:
        dynamics.acceleration(K.CuckerSmale(1.0), C.Leader(q=0.5, leader=3), X0[None], V0[None])
    _names("leader", exc)


def test_good_edge_values_are_accepted():
    """The closed ends of the allowed ranges are accepted (the theorems allow them)."""
    C.Leader(q=1.0)                      # 0 < q <= 1
    C.Total(gamma=0.0)
    C.Local(R=0.0)
    C.Local(R=INF)
    C.PsiEps(INF)
    C.PsiRTheta(R=0.0, theta=1.0000001)
    C.PsiRTheta(R=INF, theta=INF)
    K.CuckerSmale(0.0)
    K.Custom(lambda r: np.ones_like(np.asarray(r, dtype=float)))   # constant is non-increasing
    simulate(X0, V0, C.Leader(q=0.5, leader=2), dt=0.1, t_end=0.2)
    simulate(X0, V0, dt=0.1, t_end=0.3)   # 0.3 / 0.1 is 2.9999999999999996 in floating point
    initial_conditions(0, 2, 2, 3, np.array([0.0, 1.0]), np.array([1.0, 0.0]))


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_blow_up_raises_non_finite_state_error(backend):
    """RK4 on total feedback with gamma dt = 5e5 amplifies v_perp by ~(gamma dt)^4/24
    per step: the state overflows in a few steps and simulate must say so (total
    feedback as Perturbed with beta = 0, which declares no pull: Total itself is refused
    before the run, tests/test_stability.py)."""
    x0, v0 = initial_conditions(1, None, 4, 2, 1.0, 1.0)
    with pytest.raises(NonFiniteStateError) as exc:
        simulate(x0, v0, C.Perturbed(1e6, beta=0.0), dt=0.5, t_end=50.0, backend=backend)
    msg = str(exc.value)
    assert "dt" in msg and "0.5" in msg, msg
    assert issubclass(NonFiniteStateError, FloatingPointError)
    assert replication.NonFiniteStateError is NonFiniteStateError


def test_blow_up_in_one_run_of_a_batch_is_reported():
    x0, v0 = initial_conditions(1, 3, 4, 2, 1.0, 1.0)
    v0 = v0.copy()
    # gamma dt = 10: |R(-10)| = 291 a step, so run 1 (from 1e149, the largest accepted
    # magnitude being 1e150) overflows within a few steps, run 0 reaches only ~1e123
    v0[1] *= 1e149
    with pytest.raises(NonFiniteStateError) as exc:
        simulate(x0, v0, C.Perturbed(100.0, beta=0.0), dt=0.1, t_end=5.0)
    msg = str(exc.value)
    assert "dt" in msg and "0.1" in msg and "run 1" in msg, msg


def test_stable_large_gain_does_not_raise():
    """gamma dt = 2 is inside the RK4 stability interval (|R(-2)| = 1/3 < 1)."""
    x0, v0 = initial_conditions(1, None, 4, 2, 1.0, 1.0)
    r = simulate(x0, v0, C.Total(gamma=40.0), dt=0.05, t_end=5.0)
    assert np.all(np.isfinite(r.x)) and r.V[-1] < 1e-20


# Malformed (non-numeric or mis-shaped) values: _validate's contract is "every failure is
# a ValueError that names the parameter".
MALFORMED = [
    ("save_every", _sim(save_every=None),
     "_validate.integer calls int(value) before any check, so None raises TypeError"),
    ("save_every", _sim(save_every="two"),
     "_validate.integer lets int('two') raise its own ValueError, which does not name the parameter"),
    ("leader", lambda: C.Leader(q=0.5, leader=None), "_validate.integer: int(None) -> TypeError"),
    ("N", lambda: initial_conditions(0, 2, None, 2, 1.0, 1.0), "_validate.integer: int(None) -> TypeError"),
    ("X0", lambda: initial_conditions(0, 3, 4, 2, np.array([1.0, 2.0]), 1.0),
     "initial_conditions: np.broadcast_to of a per-run X0 of the wrong length raises numpy's "
     "own message"),
    ("V0", lambda: initial_conditions(0, 3, 4, 2, 1.0, np.ones((3, 1))),
     "initial_conditions: np.broadcast_to of a (B, 1) V0 raises numpy's own message"),
]


@pytest.mark.parametrize("param, call, why", MALFORMED,
                         ids=[f"{p}-{i}" for i, (p, _, _) in enumerate(MALFORMED)])
def test_malformed_values_raise_value_error_naming_parameter(param, call, why):
    try:
        call()
    except ValueError as e:
        assert re.search(rf"(?<![A-Za-z0-9_]){re.escape(param)}(?![A-Za-z0-9_])", str(e)), \
            f"BUG: ValueError does not name {param!r}: {str(e)!r} ({why})"
    except Exception as e:  # noqa: BLE001
        pytest.fail(f"BUG: malformed {param!r} raised {type(e).__name__}: {e} instead of a "
                    f"ValueError naming {param!r} ({why})")
    else:
        pytest.fail(f"malformed {param!r} was accepted")


# Issue 11, item 9: values that numpy or float() would silently convert are refused,
# and every message names the parameter.
SILENT = [
    ("x0", _sim(x0=X0 + 1j)),                                   # imaginary part dropped
    ("v0", _sim(v0=V0.astype(complex))),
    ("x0", _sim(x0=X0 > 0)),                                    # booleans as positions
    ("x0", _sim(x0=X0.astype(str))),                            # numeric strings
    ("v0", _sim(v0=[["1", "2"], ["3", "4"], ["5", "6"]])),
    ("dt", _sim(dt=True)),
    ("dt", _sim(dt="0.1")),
    ("t_end", _sim(t_end="1.0")),
    ("gamma", lambda: C.Total(gamma=True)),
    ("gamma", lambda: C.Total(gamma="1.0")),
    ("delta", lambda: K.CuckerSmale(delta=False)),
    ("R", lambda: C.Local(R="2")),
    ("X0", lambda: initial_conditions(0, 2, 4, 2, "1.0", 1.0)),
    ("V0", lambda: initial_conditions(0, 2, 4, 2, 1.0, True)),
    ("seed", lambda: initial_conditions("x", 2, 4, 2, 1.0, 1.0)),
    ("seed", lambda: initial_conditions(1.5, 2, 4, 2, 1.0, 1.0)),
    ("seed", lambda: initial_conditions(-1, 2, 4, 2, 1.0, 1.0)),
    ("seed", lambda: initial_conditions(True, 2, 4, 2, 1.0, 1.0)),
]


@pytest.mark.parametrize("param, call", SILENT, ids=[f"{p}-{i}" for i, (p, _) in enumerate(SILENT)])
def test_silently_converted_values_are_refused(param, call):
    with pytest.raises(ValueError) as e:
        with np.errstate(all="raise"):
            call()
    _names(param, e)


def test_seeds_that_are_valid_still_work():
    a = initial_conditions(np.int64(3), 2, 4, 2, 1.0, 1.0)
    b = initial_conditions(np.random.SeedSequence(3), 2, 4, 2, 1.0, 1.0)
    c = initial_conditions(np.random.default_rng(3), 2, 4, 2, 1.0, 1.0)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[0], c[0])
    x = initial_conditions(0, None, 3, 2, np.float32(0.5), 2)  # numpy and int scalars
    assert x[0].shape == (3, 2)


def test_integer_state_is_accepted_as_real():
    res = simulate(np.array([[0, 0], [1, 0]]), np.array([[0, 1], [1, 0]]), dt=0.1, t_end=0.2)
    assert res.x.dtype == np.float64


def test_initial_conditions_too_large_for_memory_are_refused_before_allocating(monkeypatch):
    """Issue 21.5: 10^9 runs was a raw MemoryError.  x, v and the deviations spread()
    takes: 3 arrays of 10^9 x 20 x 2 float64 = 9.6e11 bytes = 894.1 GiB."""
    from replication.engine import integrate
    monkeypatch.setattr(integrate, "available_memory", lambda: 16 * 2**30)
    with pytest.raises(ValueError, match=r"batch = 1,000,000,000 runs.*about 894\.1 GiB.*"
                                         r"16\.0 GiB available"):
        initial_conditions(seed=0, batch=10**9, N=20, d=2, X0=1.0, V0=1.0)
    # the limit is the estimate: 3 x 8 x B x N x d bytes fit in exactly that much memory
    monkeypatch.setattr(integrate, "available_memory", lambda: 3 * 8 * 1000 * 20 * 2)
    assert initial_conditions(seed=0, batch=1000, N=20, d=2, X0=1.0, V0=1.0)[0].shape == \
        (1000, 20, 2)
    with pytest.raises(ValueError, match="batch = 1,001 runs"):
        initial_conditions(seed=0, batch=1001, N=20, d=2, X0=1.0, V0=1.0)
