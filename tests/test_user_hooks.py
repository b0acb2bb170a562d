"""User-written controls and kernels: the same kind of object, on the same compiled path,
as the built-ins; and errors that say which piece failed."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from numba import njit

from replication import NonFiniteStateError, controls as C, kernels as K, simulate
from replication.initial import initial_conditions
from replication.integrate import _compiled


# --- a topological control (the README example), defined in a module: cached path ---
@njit(cache=True)
def nearest_apply(x, v, W, cnt, acc, p):
    k, gamma = p.k, p.gamma
    D, N = x.shape
    r2 = np.empty(N)
    for i in range(N):
        for j in range(N):
            s = 0.0
            for c in range(D):
                s += (x[c, j] - x[c, i]) ** 2
            r2[j] = s
        r2[i] = np.inf
        nearest = np.argsort(r2, kind="mergesort")[:k]
        for c in range(D):
            pull = 0.0
            for j in nearest:
                pull += v[c, j] - v[c, i]
            acc[c, i] += gamma * pull / k


@dataclass(frozen=True)
class Nearest(C.Control):
    k: int = 3
    gamma: float = 1.0
    apply = nearest_apply

    @property
    def guarantees(self):
        return C.Guarantees(convex=True, pull=self.gamma)


def nearest_reference(x, v, k, gamma):
    """The topological feedback from its definition, one configuration (N, d)."""
    N = len(x)
    u = np.zeros_like(v)
    for i in range(N):
        r = np.linalg.norm(x - x[i], axis=1)
        r[i] = np.inf
        nb = np.argsort(r, kind="stable")[:k]
        u[i] = gamma * (v[nb] - v[i]).sum(axis=0) / k
    return u


# --- user rewrites of built-ins: must give the built-ins' bits -----------------------
@njit(cache=True)
def my_total_apply(x, v, W, cnt, acc, p):
    gamma = p.gamma
    for k in range(v.shape[0]):
        s = 0.0
        for j in range(v.shape[1]):
            s += v[k, j]
        vbar = s / v.shape[1]
        for i in range(v.shape[1]):
            acc[k, i] += gamma * (vbar - v[k, i])


@dataclass(frozen=True)
class MyTotal(C.Control):
    gamma: float = 1.0
    apply = my_total_apply


@njit(cache=True)
def my_cs1(r2, p):
    return 1.0 / (1.0 + r2)


@dataclass(frozen=True)
class MyCS1(K.Kernel):
    pair = my_cs1


@njit(cache=True)
def my_ball(r2, p):
    return 1.0 if r2 <= p[0] else 0.0


@njit(cache=True)
def my_local_mean(x, v, W, cnt, acc, p):
    # positional reads still work (fields in declaration order: R, gamma)
    for k in range(v.shape[0]):
        for i in range(v.shape[1]):
            acc[k, i] += p[1] * W[k, i] / cnt[i]


@dataclass(frozen=True)
class MyLocal(C.Control):
    R: float
    gamma: float = 1.0
    weight = my_ball
    apply = my_local_mean

    def weight_params(self):
        return (self.R * self.R,)


def test_user_hooks_run_compiled():
    for kernel, control in [(MyCS1(), C.Total(1.0)), (K.CuckerSmale(1.0), MyTotal(1.0)),
                            (K.CuckerSmale(1.0), Nearest())]:
        assert _compiled(kernel, control) is not None
    x0, v0 = initial_conditions(0, 2, 5, 2, 1.0, 1.0)
    simulate(x0, v0, Nearest(), backend="numba", t_end=0.5)


@pytest.mark.parametrize("d", [1, 2, 3])
def test_user_rewrites_are_bit_identical_to_builtins(d):
    """Rewrites of the built-ins give their bits: every hook a user's at once (kernel
    pair, control weight and apply) in every d, and the kernel alone and the control
    alone at d = 2, which tell which hook broke (each pair compiles its own integrator,
    seconds each on a fresh clone)."""
    x0, v0 = initial_conditions(4, 3, 7, d, 0.8, 0.6)
    kw = dict(dt=0.05, t_end=2.0)
    pairs = [((MyCS1(), MyLocal(0.9, 1.3)), (K.CuckerSmale(1.0), C.Local(0.9, 1.3)))]
    if d == 2:
        pairs += [((MyCS1(), C.Total(0.7)), (K.CuckerSmale(1.0), C.Total(0.7))),
                  ((K.CuckerSmale(1.0), MyTotal(0.7)), (K.CuckerSmale(1.0), C.Total(0.7)))]
    for (k1, c1), (k2, c2) in pairs:
        a = simulate(x0, v0, c1, kernel=k1, **kw)
        b = simulate(x0, v0, c2, kernel=k2, **kw)
        np.testing.assert_array_equal(a.x, b.x, err_msg=f"{c1} {k1}")
        np.testing.assert_array_equal(a.v, b.v, err_msg=f"{c1} {k1}")


@pytest.mark.parametrize("d", [1, 2, 3])
def test_topological_control_against_definition(d):
    x0, v0 = initial_conditions(2, 2, 7, d, 1.0, 0.5)
    ctl = Nearest(k=3, gamma=1.3)
    from replication import dynamics
    r = dynamics.distances(x0)
    u = ctl.u(x0, v0, r)          # the hooks' Python source, on numpy arrays
    for b in range(2):
        np.testing.assert_allclose(u[b], nearest_reference(x0[b], v0[b], 3, 1.3),
                                   rtol=0, atol=1e-14)
    fast = simulate(x0, v0, ctl, dt=0.05, t_end=1.0, backend="numba")
    slow = simulate(x0, v0, ctl, dt=0.05, t_end=1.0, backend="numpy")
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.v, slow.v, rtol=0, atol=1e-12)


def test_hooks_defined_in_a_function_compile_uncached_to_the_same_bits():
    @njit
    def local_total(x, v, W, cnt, acc, p):
        my_total_apply(x, v, W, cnt, acc, p)

    @dataclass(frozen=True)
    class LocalTotal(C.Control):
        gamma: float = 1.0
        apply = local_total

    x0, v0 = initial_conditions(5, 2, 6, 2, 0.8, 0.6)
    a = simulate(x0, v0, LocalTotal(0.9), dt=0.05, t_end=1.0)
    b = simulate(x0, v0, C.Total(0.9), dt=0.05, t_end=1.0)
    np.testing.assert_array_equal(a.x, b.x)


# --- NonFiniteStateError says which piece returned NaN/inf -------------------------
@njit(cache=True)
def far_nan(r2, p):
    return 1.0 / (1.0 + r2) if r2 < 150.0 ** 2 else np.nan


@dataclass(frozen=True)
class FarNaN(K.Kernel):
    pair = far_nan


def _far_apart():
    x = np.array([[0.0, 0.0], [200.0, 0.0], [0.5, 0.0]])
    v = np.array([[0.1, 0.0], [-0.1, 0.0], [0.0, 0.2]])
    return x, v


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_non_finite_blames_the_kernel(backend):
    x, v = _far_apart()
    with pytest.raises(NonFiniteStateError, match=r"kernel FarNaN returned nan at r = 200"):
        simulate(x, v, C.Total(1.0), kernel=FarNaN(), dt=0.05, t_end=1.0, backend=backend)


def test_non_finite_blames_delta_fn():
    x, v = _far_apart()
    bad = C.Perturbed(1.0, 1.0, delta_fn=lambda x, v: np.where(x > 0.25, np.inf, 0.0))
    with pytest.raises(NonFiniteStateError, match="delta_fn returned NaN or inf"):
        simulate(x, v, bad, dt=0.05, t_end=1.0)


def test_non_finite_still_blames_dt_when_every_piece_is_finite():
    x0, v0 = initial_conditions(0, None, 5, 2, 1.0, 1.0)
    with pytest.raises(NonFiniteStateError, match="reduce the step size dt"):
        simulate(x0, v0, C.Perturbed(1e6, beta=0.0), dt=0.5, t_end=50.0)


def test_delta_fn_wrong_shape_names_delta_fn_and_shape():
    x0, v0 = initial_conditions(0, None, 5, 2, 1.0, 1.0)
    bad = C.Perturbed(1.0, 1.0, delta_fn=lambda x, v: v[..., :1])
    with pytest.raises(ValueError, match=r"delta_fn must return an array of shape "
                                         r"\(B, N, d\) = \(1, 5, 2\).*\(1, 5, 1\)"):
        simulate(x0, v0, bad, dt=0.05, t_end=1.0)
