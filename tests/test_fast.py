"""The compiled integrator against the numpy reference, and both against a
hand-written per-pair implementation of eq. (cuckersmale) with its controls.

Three implementations of the same right-hand side:

* ``replication.engine.compiled`` (numba, batch RK4) -- ``backend="numba"``;
* ``replication.dynamics`` + ``controls.*.u`` (numpy broadcasting) -- ``backend="numpy"``;
* ``_ref_accel`` below: plain Python loops over agents and pairs, written from the
  paper's formulas (eq. cuckersmale, eq. truncated_perturbation, eq. normalizingR /
  cuckersmale_R, the section 6 leader and perturbed feedbacks), integrated by the
  tiny classical RK4 ``_ref_rk4``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from replication import controls as C, kernels as K, simulate
from replication.initial import initial_conditions
from replication.integrate import _compiled

INF = math.inf

# ---------------------------------------------------------------------------
# built-in controls that have a compiled fast path
# ---------------------------------------------------------------------------
BUILTIN = {
    "uncontrolled": C.Uncontrolled(),
    "total": C.Total(gamma=0.8),
    "leader0": C.Leader(q=0.3, gamma=1.5, leader=0),
    "leader3": C.Leader(q=0.7, gamma=0.9, leader=3),
    "perturbed": C.Perturbed(alpha=0.5, beta=2.0, eps=0.3),
    "perturbed_paper": C.Perturbed(alpha=1.0, beta=10.0, eps=1e-5),
    "local_mean_R": C.Local(R=1.1, gamma=1.3, form="mean"),
    "local_sym_R": C.Local(R=1.1, gamma=1.3, form="symmetric"),
    "local_mean_R0": C.Local(R=0.0, gamma=1.3, form="mean"),
    "local_sym_R0": C.Local(R=0.0, gamma=1.3, form="symmetric"),
    "local_mean_Rinf": C.Local(R=INF, gamma=1.3, form="mean"),
    "local_sym_Rinf": C.Local(R=INF, gamma=1.3, form="symmetric"),
}
DELTAS = [0.0, 0.5, 1.0, 1.7]
DIMS = [1, 2, 3]


def _config(N, d, seed=12345, X0=0.8, V0=0.6, batch=None):
    return initial_conditions(seed, batch, N, d, X0, V0)


def _pair_dist(x):
    n = x.shape[0]
    return np.array([[math.sqrt(sum((x[i, k] - x[j, k]) ** 2 for k in range(x.shape[1])))
                      for j in range(n)] for i in range(n)])


def test_local_radius_is_informative():
    """The finite radius used below really splits the neighbourhoods for every d
    (some pairs inside R, some outside), so the local controls are exercised."""
    for d in DIMS:
        r = _pair_dist(_config(5, d)[0])
        off = r[~np.eye(5, dtype=bool)]
        assert (off <= 1.1).any() and (off > 1.1).any(), (d, np.sort(off))


# ---------------------------------------------------------------------------
# compiled == numpy
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("d", DIMS)
@pytest.mark.parametrize("delta", DELTAS)
@pytest.mark.parametrize("name", list(BUILTIN))
def test_numba_equals_numpy(name, delta, d):
    control = BUILTIN[name]
    x0, v0 = _config(5, d)
    kern = K.CuckerSmale(delta)
    kw = dict(kernel=kern, dt=0.05, t_end=1.0)
    fast = simulate(x0, v0, control, backend="numba", **kw)
    ref = simulate(x0, v0, control, backend="numpy", **kw)
    for attr in ("x", "v", "X", "V", "vbar", "x_final", "v_final"):
        np.testing.assert_allclose(getattr(fast, attr), getattr(ref, attr), rtol=0, atol=1e-12,
                                   err_msg=f"{attr} differs between numba and numpy "
                                           f"({name}, delta={delta}, d={d})")
    np.testing.assert_array_equal(fast.t, ref.t)
    # "auto" picks the compiled path for built-ins and must give the same numbers
    auto = simulate(x0, v0, control, **kw)
    np.testing.assert_array_equal(auto.x, fast.x)


@pytest.mark.parametrize("name", ["uncontrolled", "total", "leader3", "perturbed",
                                  "local_mean_R", "local_sym_R"])
def test_batched_equals_per_run(name):
    control = BUILTIN[name]
    B, N, d = 4, 5, 2
    x0, v0 = _config(N, d, seed=7, batch=B)
    kw = dict(kernel=K.CuckerSmale(1.0), dt=0.05, t_end=1.0)
    for backend, tol in (("numba", 0.0), ("numpy", 1e-13)):
        batch = simulate(x0, v0, control, backend=backend, **kw)
        assert batch.batched and batch.x.shape == (B, 21, N, d)
        assert batch.X.shape == (B, 21) and batch.vbar.shape == (B, 21, d)
        for b in range(B):
            one = simulate(x0[b], v0[b], control, backend=backend, **kw)
            assert not one.batched and one.x.shape == (21, N, d)
            for attr in ("x", "v", "X", "V", "vbar", "x_final", "v_final"):
                np.testing.assert_allclose(getattr(batch, attr)[b], getattr(one, attr),
                                           rtol=0, atol=tol,
                                           err_msg=f"{backend}: run {b} {attr} batched != alone")
    # and the two batched backends agree with each other
    f = simulate(x0, v0, control, backend="numba", **kw)
    p = simulate(x0, v0, control, backend="numpy", **kw)
    np.testing.assert_allclose(f.x, p.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(f.v, p.v, rtol=0, atol=1e-12)


def test_batch_runs_are_independent():
    """Changing one run of a batch leaves the other runs bit-identical."""
    x0, v0 = _config(4, 2, seed=3, batch=3)
    ctl = C.Local(R=1.0, gamma=1.0)
    a = simulate(x0, v0, ctl, dt=0.05, t_end=1.0)
    x1 = x0.copy()
    x1[1] *= 3.0
    b = simulate(x1, v0, ctl, dt=0.05, t_end=1.0)
    np.testing.assert_array_equal(a.x[[0, 2]], b.x[[0, 2]])
    assert not np.allclose(a.x[1], b.x[1])


# ---------------------------------------------------------------------------
# hand-written per-pair reference
# ---------------------------------------------------------------------------
def _ref_accel(x, v, a, ctrl):
    """dv_i/dt of eq. (cuckersmale) with per-pair loops; ``a`` scalar kernel,
    ``ctrl(x, v, r, vbar) -> list of u_i`` (each a list of d floats)."""
    N, d = len(x), len(x[0])
    r = [[math.sqrt(sum((x[i][k] - x[j][k]) ** 2 for k in range(d))) for j in range(N)]
         for i in range(N)]
    vbar = [sum(v[j][k] for j in range(N)) / N for k in range(d)]
    u = ctrl(x, v, r, vbar)
    out = []
    for i in range(N):
        row = []
        for k in range(d):
            s = 0.0
            for j in range(N):
                s += a(r[i][j]) * (v[j][k] - v[i][k])
            row.append(s / N + u[i][k])
        out.append(row)
    return out


def _ref_rk4(x, v, a, ctrl, dt, nsteps):
    """Classical RK4 for (x' = v, v' = _ref_accel); returns the trajectory (nsteps+1, N, d)."""
    x = np.array(x, dtype=float)
    v = np.array(v, dtype=float)

    def f(xx, vv):
        return np.array(_ref_accel(xx.tolist(), vv.tolist(), a, ctrl))

    xs, vs = [x.copy()], [v.copy()]
    for _ in range(nsteps):
        k1x, k1v = v, f(x, v)
        k2x, k2v = v + dt / 2 * k1v, f(x + dt / 2 * k1x, v + dt / 2 * k1v)
        k3x, k3v = v + dt / 2 * k2v, f(x + dt / 2 * k2x, v + dt / 2 * k2v)
        k4x, k4v = v + dt * k3v, f(x + dt * k3x, v + dt * k3v)
        x = x + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        xs.append(x)
        vs.append(v)
    return np.array(xs), np.array(vs)


# --- reference controls, each straight from the paper's formula -------------------
def ref_none():
    return lambda x, v, r, vbar: [[0.0] * len(v[0]) for _ in v]


def ref_total(gamma):
    # eq. cuckersmale_uniform: gamma (vbar - v_i)
    return lambda x, v, r, vbar: [[gamma * (vbar[k] - vi[k]) for k in range(len(vi))] for vi in v]


def ref_leader(q, gamma, lead):
    # section 6: u_i = -gamma (v_i - vbar_i), vbar_i = (1 - q) v_i + q v_leader
    def u(x, v, r, vbar):
        return [[-gamma * (vi[k] - ((1 - q) * vi[k] + q * v[lead][k])) for k in range(len(vi))]
                for vi in v]
    return u


def ref_perturbed(alpha, beta, delta_of):
    # section 6: u_i = -alpha (v_i - vbar) - beta Delta_i
    def u(x, v, r, vbar):
        D = delta_of(x, v, r, vbar)
        return [[-alpha * (v[i][k] - vbar[k]) - beta * D[i][k] for k in range(len(v[i]))]
                for i in range(len(v))]
    return u


def ref_structured_delta(eps):
    # section 6: Delta_i = (1/eta_i) sum_j omega_ij (v_j - vbar), omega_ij = (1 + r^2)^-eps,
    # eta_i = (1/N) sum_j omega_ij
    def D(x, v, r, vbar):
        N, d = len(v), len(v[0])
        out = []
        for i in range(N):
            om = [(1.0 + r[i][j] ** 2) ** (-eps) for j in range(N)]
            eta = sum(om) / N
            out.append([sum(om[j] * (v[j][k] - vbar[k]) for j in range(N)) / eta
                        for k in range(d)])
        return out
    return D


def ref_local_mean(R, gamma):
    # eq. truncated_perturbation: mean over Lambda_R(i) = {j : r_ij <= R}, self included
    def u(x, v, r, vbar):
        N, d = len(v), len(v[0])
        out = []
        for i in range(N):
            nb = [j for j in range(N) if r[i][j] <= R]
            out.append([gamma * (sum(v[j][k] for j in nb) / len(nb) - v[i][k]) for k in range(d)])
        return out
    return u


def ref_weighted(psi, gamma):
    # eq. cuckersmale_R / derivationR: (gamma/eta) sum_j psi(r_ij)(v_j - v_i),
    # eta = max_i sum_k psi(r_ik) (eq. normalizingR)
    def u(x, v, r, vbar):
        N, d = len(v), len(v[0])
        eta = max(sum(psi(r[i][j]) for j in range(N)) for i in range(N))
        return [[gamma / eta * sum(psi(r[i][j]) * (v[j][k] - v[i][k]) for j in range(N))
                 for k in range(d)] for i in range(N)]
    return u


def chi(R):
    return lambda s: 1.0 if s <= R else 0.0


def psi_eps(eps):
    return lambda s: (1.0 if s == 0 else 0.0) if math.isinf(eps) else (1.0 + s * s) ** (-eps)


def psi_r_theta(R, theta):
    if math.isinf(theta):
        return chi(R)
    return lambda s: 1.0 if s <= R else (s - R + 1.0) ** (-theta)


def cs(delta):
    return lambda s: (1.0 + s * s) ** (-delta)


def _custom_fn(r):
    r = np.asarray(r, dtype=float)
    return 0.5 * np.exp(-r) + 0.5 / (1.0 + r) ** 1.5


def _custom_scalar(s):
    return 0.5 * math.exp(-s) + 0.5 / (1.0 + s) ** 1.5


def _user_delta(x, v):
    """A user perturbation: Delta_i = 0.3 sin(x_i) + 0.5 v_i^perp (componentwise)."""
    return 0.3 * np.sin(x) + 0.5 * (v - v.mean(axis=-2, keepdims=True))


def _user_delta_ref(x, v, r, vbar):
    return [[0.3 * math.sin(x[i][k]) + 0.5 * (v[i][k] - vbar[k]) for k in range(len(v[i]))]
            for i in range(len(v))]


# (package kernel, reference kernel, package control, reference control)
CASES = {
    # the user-callable cases, which run on the numpy integrator
    "custom_kernel_uncontrolled": (K.Custom(_custom_fn), _custom_scalar, C.Uncontrolled(), ref_none()),
    "custom_kernel_total": (K.Custom(_custom_fn), _custom_scalar, C.Total(0.7), ref_total(0.7)),
    "weighted_psieps": (K.CuckerSmale(1.0), cs(1.0), C.Weighted(C.PsiEps(0.7), gamma=1.2),
                        ref_weighted(psi_eps(0.7), 1.2)),
    "weighted_psieps_inf": (K.CuckerSmale(1.0), cs(1.0), C.Weighted(C.PsiEps(INF), gamma=1.2),
                            ref_weighted(psi_eps(INF), 1.2)),
    "weighted_psirtheta": (K.CuckerSmale(1.0), cs(1.0),
                           C.Weighted(C.PsiRTheta(R=0.6, theta=2.5), gamma=0.9),
                           ref_weighted(psi_r_theta(0.6, 2.5), 0.9)),
    "weighted_psirtheta_inf": (K.CuckerSmale(1.0), cs(1.0),
                               C.Weighted(C.PsiRTheta(R=0.9, theta=INF), gamma=0.9),
                               ref_weighted(psi_r_theta(0.9, INF), 0.9)),
    "weighted_custom_kernel": (K.Custom(_custom_fn), _custom_scalar,
                               C.Weighted(C.PsiRTheta(R=0.6, theta=1.5), gamma=2.0),
                               ref_weighted(psi_r_theta(0.6, 1.5), 2.0)),
    "perturbed_delta_fn": (K.CuckerSmale(1.0), cs(1.0),
                           C.Perturbed(alpha=1.0, beta=0.7, delta_fn=_user_delta),
                           ref_perturbed(1.0, 0.7, _user_delta_ref)),
    # the built-ins too: the reference is independent of both package implementations
    "cs17_total": (K.CuckerSmale(1.7), cs(1.7), C.Total(0.8), ref_total(0.8)),
    "cs05_leader": (K.CuckerSmale(0.5), cs(0.5), C.Leader(q=0.4, gamma=1.5, leader=2),
                    ref_leader(0.4, 1.5, 2)),
    "cs1_perturbed": (K.CuckerSmale(1.0), cs(1.0), C.Perturbed(alpha=0.5, beta=2.0, eps=0.3),
                      ref_perturbed(0.5, 2.0, ref_structured_delta(0.3))),
    "cs0_local_mean": (K.CuckerSmale(0.0), cs(0.0), C.Local(R=0.9, gamma=1.3, form="mean"),
                       ref_local_mean(0.9, 1.3)),
    "cs1_local_sym": (K.CuckerSmale(1.0), cs(1.0), C.Local(R=0.9, gamma=1.3, form="symmetric"),
                      ref_weighted(chi(0.9), 1.3)),
}


def _ref_config(d):
    # N = 3 with one pair inside 0.9 and the others outside it (distances 0.5, ~1.3, ~1.6)
    x = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [-0.3, 1.3, 0.4]])[:, :d]
    v = np.array([[0.4, -0.2, 0.1], [-0.6, 0.3, 0.5], [0.2, 0.5, -0.7]])[:, :d]
    if d == 1:
        x = np.array([[0.0], [0.5], [-1.3]])
    return x, v


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("name", list(CASES))
def test_against_handwritten_reference(name, d):
    kern, a_ref, control, u_ref = CASES[name]
    x0, v0 = _ref_config(d)
    dt, n = 0.05, 12
    res = simulate(x0, v0, control, kernel=kern, dt=dt, t_end=dt * n)
    xs, vs = _ref_rk4(x0, v0, a_ref, u_ref, dt, n)
    np.testing.assert_allclose(res.x, xs, rtol=0, atol=1e-12, err_msg=f"x, {name}, d={d}")
    np.testing.assert_allclose(res.v, vs, rtol=0, atol=1e-12, err_msg=f"v, {name}, d={d}")
    if _compiled(kern, control) is None:
        # numpy callables have no compiled path and say so when forced
        with pytest.raises(ValueError, match="backend"):
            simulate(x0, v0, control, kernel=kern, dt=dt, t_end=dt * n, backend="numba")


@pytest.mark.parametrize("name", list(CASES))
def test_rhs_matches_handwritten_reference(name):
    """The acceleration itself (not just the integrated path) on a batch of one."""
    from replication import dynamics
    kern, a_ref, control, u_ref = CASES[name]
    x0, v0 = _ref_config(2)
    acc = dynamics.acceleration(kern, control, x0[None], v0[None])[0]
    np.testing.assert_allclose(acc, _ref_accel(x0.tolist(), v0.tolist(), a_ref, u_ref),
                               rtol=0, atol=1e-14, err_msg=name)


def test_thread_count_does_not_change_results():
    """_fast.py: runs are independent, so the numbers do not depend on the thread count."""
    import numba
    x0, v0 = _config(6, 2, seed=99, batch=5)
    ctl = C.Perturbed(alpha=0.5, beta=2.0, eps=0.3)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = simulate(x0, v0, ctl, dt=0.05, t_end=1.0)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = simulate(x0, v0, ctl, dt=0.05, t_end=1.0)
    finally:
        numba.set_num_threads(old)
    np.testing.assert_array_equal(one.x, many.x)
    np.testing.assert_array_equal(one.v, many.v)
