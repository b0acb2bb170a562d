"""The compiled integrator is IEEE double arithmetic in source order, bit for bit.

``rk4_template.py`` allows no reassociation, no FMA contraction and no reciprocal
approximation, so its results cannot depend on the CPU it was compiled for
(vector width, FMA units).  This test replays the exact same operations, in the
same order, with numpy elementwise arithmetic (each operation correctly
rounded, vectorised over agents i exactly as the compiled inner loop is) and
requires identical bits.  Only kernels and controls without libm calls are
replayed (delta = 1 and 0 kernels; total, leader, local controls): ``pow`` and
``exp`` may differ in the last bit between libm builds.
"""
from __future__ import annotations

import numpy as np
import pytest

from replication import controls as C, kernels as K, simulate
from replication.initial import initial_conditions


def _accel(x, v, kernel, control):
    """dv/dt in the operation order of ``rk4_template._pairs_by_partner`` and ``_accel``
    (x, v component-major (d, N))."""
    D, N = x.shape
    acc = np.zeros((D, N))
    W = np.zeros((D + 1, N))
    for j in range(N):
        d = [x[k, j] - x[k] for k in range(D)]
        r2 = d[0] * d[0]
        for k in range(1, D):
            r2 = r2 + d[k] * d[k]
        a = 1.0 / (1.0 + r2) if kernel.delta == 1.0 else np.ones(N)
        e = [v[k, j] - v[k] for k in range(D)]
        for k in range(D):
            acc[k] = acc[k] + a * e[k]
        if isinstance(control, C.Local):
            R2 = control.R * control.R if np.isfinite(control.R) else np.inf
            w = np.where(r2 <= R2, 1.0, 0.0)
            W[D] = W[D] + w
            for k in range(D):
                W[k] = W[k] + w * e[k]
    acc = acc * (1.0 / N)
    if isinstance(control, C.Total):
        for k in range(D):
            vbar = 0.0
            for j in range(N):
                vbar += v[k, j]
            vbar = vbar / N
            acc[k] = acc[k] + control.gamma * (vbar - v[k])
    elif isinstance(control, C.Leader):
        gain = control.gamma * control.q
        for k in range(D):
            acc[k] = acc[k] + gain * (v[k, control.leader] - v[k])
    elif isinstance(control, C.Local):
        if control.form == "mean":
            for k in range(D):
                acc[k] = acc[k] + control.gamma * W[k] / W[D]
        else:
            eta = 0.0
            for i in range(N):
                eta = max(eta, W[D, i])
            for k in range(D):
                acc[k] = acc[k] + control.gamma * W[k] / eta
    return acc


def _rk4(x, v, kernel, control, h, nsteps):
    """The RK4 step of ``rk4_template.rk4_batch`` / ``rk4_steps.stage`` / ``rk4_steps.finish``."""
    xb, vb = x.T.copy(), v.T.copy()
    for _ in range(nsteps):
        ax, av, vs = np.zeros_like(xb), np.zeros_like(xb), vb.copy()
        xs = xb
        for weight, c in ((1.0, 0.5 * h), (2.0, 0.5 * h), (2.0, h)):
            a = _accel(xs, vs, kernel, control)
            ax = ax + weight * vs
            av = av + weight * a
            xs = xb + c * vs
            vs = vb + c * a
        a = _accel(xs, vs, kernel, control)
        xb = xb + h / 6.0 * (ax + vs)
        vb = vb + h / 6.0 * (av + a)
    return xb.T, vb.T


CASES = [
    (K.CuckerSmale(1.0), C.Local(R=0.9, gamma=1.3, form="mean"), 2),
    (K.CuckerSmale(1.0), C.Local(R=0.9, gamma=1.3, form="symmetric"), 3),
    (K.CuckerSmale(1.0), C.Total(0.8), 1),
    (K.CuckerSmale(0.0), C.Leader(q=0.4, gamma=1.5, leader=2), 2),
    (K.CuckerSmale(1.0), C.Uncontrolled(), 2),
]


@pytest.mark.parametrize("kernel, control, d", CASES,
                         ids=[f"{type(c).__name__}-{k.delta}-{d}" for k, c, d in CASES])
def test_compiled_run_is_bit_identical_to_numpy_replay(kernel, control, d):
    x0, v0 = initial_conditions(3, 3, 6, d, 0.8, 0.6)
    h, n = 0.05, 10
    res = simulate(x0, v0, control, kernel=kernel, dt=h, t_end=h * n, backend="numba",
                   store="observables")
    for b in range(x0.shape[0]):
        x, v = _rk4(x0[b], v0[b], kernel, control, h, n)
        np.testing.assert_array_equal(res.x_final[b], x)
        np.testing.assert_array_equal(res.v_final[b], v)
