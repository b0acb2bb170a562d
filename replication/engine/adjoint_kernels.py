"""Compiled forward RK4 and its exact discrete adjoint for the Cucker-Smale kernel.

One run at a time, state arrays ``x[i, k]``, ``v[i, k]`` of shape ``(N, d)``.
The step is the classical RK4 of eq. (cuckersmale) augmented with the running
cost ``c' = V(v)`` (section 2's velocity spread), with the stage controls held
in ``U[n, s]`` (``S = U.shape[1]`` is 1: one value per step, or 4: one per
stage).  Stage ``s`` of step ``n`` is ``Y_s = Y_n + h a_s K_{s-1}`` with
``a = (0, 1/2, 1/2, 1)``, ``K_s = F(Y_s, u_s) = (v_s, f(x_s, v_s) + u_s)``,
``Y_{n+1} = Y_n + h sum_s b_s K_s`` and ``c_{n+1} = c_n + h sum_s b_s V(v_s)``,
``b = (1, 2, 2, 1)/6``.

The backward sweep differentiates exactly these formulas (discretise, then
optimise), so its gradient is the gradient of the discrete cost to round-off:
with ``lam = dJ/dY_{n+1}`` and ``xi_5 = 0``,
``mu_s = h b_s lam + h a_{s+1} xi_{s+1}``, ``xi_s = DF(Y_s)^T mu_s + h b_s grad V(v_s)``,
``dJ/du_s = mu_s`` (velocity part), ``dJ/dY_n = lam + sum_s xi_s``.

The interaction is ``f_i = inv_n sum_j a(|x_i - x_j|^2)(v_j - v_i)`` with
``a(s) = (1 + s)^-delta`` (the CuckerSmale kernel, eq. (kernel)); ``inv_n`` is
``1/N`` of the whole flock (a sub-flock seen by one agent keeps the flock's
normalisation).  ``V`` of the arrays passed (``1/len`` normalisation).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

_JIT = dict(cache=True, error_model="numpy")
_A = (0.0, 0.5, 0.5, 1.0)
_B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)


@njit(**_JIT)
def _kernel(r2, delta):
    """(a, da/ds) at s = r2; exact forms for delta = 1, 1/2 and 0 (no libm pow)."""
    if delta == 1.0:
        a = 1.0 / (1.0 + r2)
        return a, -a * a
    if delta == 0.0:
        return 1.0, 0.0
    if delta == 0.5:
        a = 1.0 / math.sqrt(1.0 + r2)
        return a, -0.5 * a / (1.0 + r2)
    a = (1.0 + r2) ** (-delta)
    return a, -delta * a / (1.0 + r2)


@njit(**_JIT)
def accel(x, v, delta, inv_n, out):
    """``out = f(x, v)``, the alignment term of eq. (cuckersmale)."""
    N, D = x.shape
    out[:, :] = 0.0
    for i in range(N):
        for j in range(i + 1, N):
            r2 = 0.0
            for k in range(D):
                r2 += (x[i, k] - x[j, k]) ** 2
            a = _kernel(r2, delta)[0] * inv_n
            for k in range(D):
                dv = a * (v[j, k] - v[i, k])
                out[i, k] += dv
                out[j, k] -= dv


@njit(**_JIT)
def spread(v):
    """``V = (1/N) sum_i |v_i - vbar|^2``."""
    N, D = v.shape
    s = 0.0
    for k in range(D):
        m = 0.0
        for i in range(N):
            m += v[i, k]
        m /= N
        for i in range(N):
            s += (v[i, k] - m) ** 2
    return s / N


@njit(**_JIT)
def forward(x0, v0, U, h, delta, inv_n, stages, states, Vs):
    """Run ``K = U.shape[0]`` steps from ``(x0, v0)``.  Fills ``states[n] = (x_n, v_n)``
    (K + 1 entries), ``Vs[n] = V(v_n)``, and, if ``stages.shape[0] > 0``, the stage
    states ``stages[n, s] = (x_s, v_s)``.  Returns ``sum_n h sum_s b_s V(v_{n,s})``."""
    K, S = U.shape[0], U.shape[1]
    N, D = x0.shape
    keep = stages.shape[0] > 0
    a_s = np.array(_A)
    b_s = np.array(_B)
    x, v = x0.copy(), v0.copy()
    xs, vs = np.empty_like(x), np.empty_like(v)
    kx, kv = np.empty_like(x), np.empty_like(v)
    sx, sv = np.empty_like(x), np.empty_like(v)
    f = np.empty_like(v)
    total = 0.0
    states[0, 0], states[0, 1] = x, v
    Vs[0] = spread(v)
    for n in range(K):
        sx[:, :] = 0.0
        sv[:, :] = 0.0
        run = 0.0
        for s in range(4):
            if s == 0:
                xs[:, :], vs[:, :] = x, v
            else:
                for i in range(N):
                    for k in range(D):
                        xs[i, k] = x[i, k] + h * a_s[s] * kx[i, k]
                        vs[i, k] = v[i, k] + h * a_s[s] * kv[i, k]
            if keep:
                stages[n, s, 0], stages[n, s, 1] = xs, vs
            accel(xs, vs, delta, inv_n, f)
            u = U[n, s if S == 4 else 0]
            for i in range(N):
                for k in range(D):
                    kx[i, k] = vs[i, k]
                    kv[i, k] = f[i, k] + u[i, k]
                    sx[i, k] += b_s[s] * kx[i, k]
                    sv[i, k] += b_s[s] * kv[i, k]
            run += b_s[s] * spread(vs)
        for i in range(N):
            for k in range(D):
                x[i, k] += h * sx[i, k]
                v[i, k] += h * sv[i, k]
        total += h * run
        states[n + 1, 0], states[n + 1, 1] = x, v
        Vs[n + 1] = spread(v)
    return total


@njit(**_JIT)
def vjp(x, v, mux, muv, delta, inv_n, gx, gv):
    """``(gx, gv) = DF(x, v)^T (mux, muv)`` for ``F = (v, f(x, v) + u)``."""
    N, D = x.shape
    gx[:, :] = 0.0
    gv[:, :] = mux
    for i in range(N):
        for j in range(i + 1, N):
            r2 = 0.0
            for k in range(D):
                r2 += (x[i, k] - x[j, k]) ** 2
            a, da = _kernel(r2, delta)
            a *= inv_n
            c = 0.0  # <mu_i, v_j - v_i> + <mu_j, v_i - v_j>
            for k in range(D):
                dm = muv[j, k] - muv[i, k]
                c -= dm * (v[j, k] - v[i, k])
                gv[i, k] += a * dm
                gv[j, k] -= a * dm
            c *= 2.0 * da * inv_n
            for k in range(D):
                g = c * (x[i, k] - x[j, k])
                gx[i, k] += g
                gx[j, k] -= g


@njit(**_JIT)
def _add_spread_grad(v, w, gv):
    """``gv += w grad V(v) = w (2/N)(v_i - vbar)``."""
    N, D = v.shape
    for k in range(D):
        m = 0.0
        for i in range(N):
            m += v[i, k]
        m /= N
        for i in range(N):
            gv[i, k] += w * 2.0 / N * (v[i, k] - m)


@njit(**_JIT)
def backward(stages, S, h, delta, inv_n, grad):
    """Gradient of the forward's return value with respect to ``U`` (shape
    ``(K, S, N, d)``), from the stage states the forward stored."""
    K = stages.shape[0]
    N, D = stages.shape[3], stages.shape[4]
    a_s = np.array(_A)
    b_s = np.array(_B)
    lx, lv = np.zeros((N, D)), np.zeros((N, D))
    mux, muv = np.empty((N, D)), np.empty((N, D))
    xix, xiv = np.zeros((N, D)), np.zeros((N, D))
    accx, accv = np.empty((N, D)), np.empty((N, D))
    grad[:] = 0.0
    for n in range(K - 1, -1, -1):
        accx[:, :], accv[:, :] = lx, lv
        for s in range(3, -1, -1):
            nxt = a_s[s + 1] if s < 3 else 0.0
            for i in range(N):
                for k in range(D):
                    mux[i, k] = h * b_s[s] * lx[i, k] + h * nxt * xix[i, k]
                    muv[i, k] = h * b_s[s] * lv[i, k] + h * nxt * xiv[i, k]
            vjp(stages[n, s, 0], stages[n, s, 1], mux, muv, delta, inv_n, xix, xiv)
            _add_spread_grad(stages[n, s, 1], h * b_s[s], xiv)
            g = grad[n, s if S == 4 else 0]
            for i in range(N):
                for k in range(D):
                    g[i, k] += muv[i, k]
                    accx[i, k] += xix[i, k]
                    accv[i, k] += xiv[i, k]
        lx[:, :], lv[:, :] = accx, accv
    return lx, lv
