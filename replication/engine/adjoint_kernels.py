"""Compiled forward RK4 and its exact discrete adjoint for the Cucker-Smale kernel.

One run at a time.  As in the engine's integrator (``rk4_template.py``) the
states are component-major, ``x[k, i]`` of shape ``(d, N)`` (the initial state,
the controls ``U`` and the gradient are agent-major, as the caller holds them, and
transposed inside), ``dim`` a tuple of length d (a compile-time constant), and the
pair loops run over partners ``j`` outside and agents ``i`` inside, so the inner
loop is elementwise over ``i`` and vectorises (the adjoint's pair terms are written
as sums over ``j`` for each ``i``, never scattered to ``j``).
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


import numpy as np
from numba import njit

from .cache import NUMBA_CACHES
from .rk4_steps import row_mean, spread  # shared with the integrator

_JIT = dict(cache=NUMBA_CACHES, boundscheck=False, error_model="numpy")
_A = (0.0, 0.5, 0.5, 1.0)
_B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)


@njit(inline="always", **_JIT)
def _kernel(r2, delta, form):
    """``(a, b)`` at ``s = r2``: ``a(s) = (1 + s)^-delta`` and ``b = a / (1 + s)``, so
    that ``da/ds = -delta b``; exact forms for delta = 1 (``form`` 1: ``b = a a``) and
    delta = 0 (``form`` 0: ``b = 0``, da/ds is 0), no libm pow; ``form`` 2: any delta.
    The factor ``-delta`` is applied once per agent (:func:`vjp`), not per pair."""
    if form == 1:
        a = 1.0 / (1.0 + r2)
        return a, a * a
    if form == 0:
        return 1.0, 0.0
    a = (1.0 + r2) ** (-delta)
    return a, a / (1.0 + r2)


@njit(inline="always", **_JIT)
def _partner(a, j, D):
    """Column j of a component-major ``(d, N)`` array as three scalars (zeros beyond d):
    a partner's values in locals, read once per pass over the agents."""
    a1 = a2 = 0.0
    if D > 1:
        a1 = a[1, j]
    if D > 2:
        a2 = a[2, j]
    return a[0, j], a1, a2


@njit(inline="always", **_JIT)
def _offset(x, i, xj0, xj1, xj2, D):
    """``(x_j - x_i)`` by component (zeros beyond d) and ``r_ij^2``, summed in
    component order as the integrator does."""
    e1 = e2 = 0.0
    e0 = xj0 - x[0, i]
    r2 = e0 * e0
    if D > 1:
        e1 = xj1 - x[1, i]
        r2 += e1 * e1
    if D > 2:
        e2 = xj2 - x[2, i]
        r2 += e2 * e2
    return e0, e1, e2, r2


@njit(**_JIT)
def accel(x, v, delta, inv_n, out, dim):
    """``out = f(x, v)``, the alignment term of eq. (cuckersmale).  Components
    unrolled and partner j's values in locals, as in :func:`vjp` (the same sums in
    the same order as the integrator's ``rk4_template._pairs_by_partner``)."""
    if delta == 1.0:
        _accel_pairs(x, v, delta, out, dim, 1)
    elif delta == 0.0:
        _accel_pairs(x, v, delta, out, dim, 0)
    else:
        _accel_pairs(x, v, delta, out, dim, 2)
    for k in range(len(dim)):
        for i in range(x.shape[1]):
            out[k, i] *= inv_n


@njit(inline="always", **_JIT)
def _accel_pairs(x, v, delta, out, dim, form):
    """The pair sums of :func:`accel` for one kernel ``form`` (``_kernel``), a
    constant once inlined: the kernel's branch is resolved outside the loop (LLVM does
    not always unswitch it, and a loop with the ``pow`` branch in it stays scalar)."""
    D, N = len(dim), x.shape[1]
    for k in range(D):
        for i in range(N):
            out[k, i] = 0.0
    for j in range(N):
        xj0, xj1, xj2 = _partner(x, j, D)
        vj0, vj1, vj2 = _partner(v, j, D)
        for i in range(N):
            r2 = _offset(x, i, xj0, xj1, xj2, D)[3]
            a = _kernel(r2, delta, form)[0]
            out[0, i] += a * (vj0 - v[0, i])
            if D > 1:
                out[1, i] += a * (vj1 - v[1, i])
            if D > 2:
                out[2, i] += a * (vj2 - v[2, i])


@njit(**_JIT)
def penalties(U, w, roots):
    """``(u2, u1)``: ``sum_{n,s} w_s (1/N) sum_i |u_{n,s,i}|^2`` and the same with
    ``|u|`` (only if ``roots``, else 0: the quadratic cost needs no square roots), for
    ``U`` of shape ``(K, S, N, d)`` (agent-major) and weights ``w`` (S,).
    Each step's terms are summed first (s, then i, in order; ``|u|^2`` component by
    component), then the steps in order: a fixed order, the same bits on every CPU."""
    K, S, N, D = U.shape
    u2 = u1 = 0.0
    for n in range(K):
        p2 = p1 = 0.0
        for s in range(S):
            q2 = q1 = 0.0
            for i in range(N):
                sq = 0.0
                for k in range(D):
                    sq += U[n, s, i, k] * U[n, s, i, k]
                q2 += sq
                if roots:
                    q1 += np.sqrt(sq)
            p2 += w[s] * q2
            p1 += w[s] * q1
        u2 += p2
        u1 += p1
    return u2 / N, u1 / N


@njit(**_JIT)
def forward(x0, v0, U, h, delta, inv_n, stages, states, Vs, dim):
    """Run ``K = U.shape[0]`` steps from ``(x0, v0)`` (agent-major ``(N, d)``) under
    ``U`` (agent-major ``(K, S, N, d)``).  Fills ``states[n] = (x_n, v_n)`` (K + 1
    entries, component-major), ``Vs[n] = V(v_n)``, and, if ``stages.shape[0] > 0``,
    the stage states ``stages[n, s] = (x_s, v_s)``.
    Returns ``sum_n h sum_s b_s V(v_{n,s})``."""
    K, S = U.shape[0], U.shape[1]
    N, D = x0.shape
    keep = stages.shape[0] > 0
    a_s = np.array(_A)
    b_s = np.array(_B)
    x, v = np.empty((D, N)), np.empty((D, N))
    for k in range(D):
        for i in range(N):
            x[k, i] = x0[i, k]
            v[k, i] = v0[i, k]
    xs, vs = x.copy(), v.copy()
    kv, u = np.empty_like(v), np.empty_like(v)
    sx, sv = np.empty_like(x), np.empty_like(v)
    total = 0.0
    states[0, 0], states[0, 1] = x, v
    Vs[0] = spread(v)
    for n in range(K):
        sx[:, :] = 0.0
        sv[:, :] = 0.0
        run = 0.0
        for s in range(4):
            if keep:
                stages[n, s, 0], stages[n, s, 1] = xs, vs
            accel(xs, vs, delta, inv_n, kv, dim)
            if s == 0 or S == 4:  # component-major, so the loop below vectorises
                for i in range(N):
                    for k in range(D):
                        u[k, i] = U[n, s, i, k]
            run += b_s[s] * spread(vs)
            c = h * a_s[s + 1] if s < 3 else 0.0
            for k in range(D):
                for i in range(N):
                    kvi = kv[k, i] + u[k, i]
                    sx[k, i] += b_s[s] * vs[k, i]
                    sv[k, i] += b_s[s] * kvi
                    xs[k, i] = x[k, i] + c * vs[k, i]
                    vs[k, i] = v[k, i] + c * kvi
        for k in range(D):
            for i in range(N):
                x[k, i] += h * sx[k, i]
                v[k, i] += h * sv[k, i]
        xs[:, :] = x
        vs[:, :] = v
        total += h * run
        states[n + 1, 0], states[n + 1, 1] = x, v
        Vs[n + 1] = spread(v)
    return total


@njit(**_JIT)
def vjp(x, v, mux, muv, delta, inv_n, g, dim):
    """``(gx, gv) = DF(x, v)^T (mux, muv)`` for ``F = (v, f(x, v) + u)``, into ``g``
    of shape ``(2 d, N)``: ``gx = g[:d]``, ``gv = g[d:]``, with
    ``gv_i = mux_i + inv_n sum_j a_ij (mu_j - mu_i)``,
    ``gx_i = -inv_n sum_j 2 a'_ij c_ij (x_j - x_i)`` and
    ``c_ij = <mu_i - mu_j, v_j - v_i>`` (the pair's two terms of <muv, f>).
    With ``a' = -delta b`` (``_kernel``) the pair loop sums ``b_ij c'_ij (x_j - x_i)``,
    ``c'_ij = -c_ij``, and each agent's sum is scaled by ``-2 delta inv_n`` once: for
    delta = 1 the same bits as scaling every pair (a factor 2 and a sign are exact),
    and two operations fewer per pair.
    Components unrolled and partner j's values in locals, as in ``rk4_template``:
    a loop over k here kept LLVM from vectorising (15x slower, ``make bench``), and so
    did the kernel's branch left in the loop at d = 3 (20x slower; ``_vjp_pairs``)."""
    if delta == 1.0:
        _vjp_pairs(x, v, muv, delta, g, dim, 1)
    elif delta == 0.0:
        _vjp_pairs(x, v, muv, delta, g, dim, 0)
    else:
        _vjp_pairs(x, v, muv, delta, g, dim, 2)
    D, N = len(dim), x.shape[1]
    scale = -2.0 * delta * inv_n
    for k in range(D):
        for i in range(N):
            g[k, i] *= scale
            g[D + k, i] = mux[k, i] + inv_n * g[D + k, i]


@njit(inline="always", **_JIT)
def _vjp_pairs(x, v, muv, delta, g, dim, form):
    """The pair sums of :func:`vjp` for one kernel ``form``, resolved outside the loop
    as in :func:`_accel_pairs` (left to LLVM, the loop stayed scalar at d = 3: 20x)."""
    D, N = len(dim), x.shape[1]
    for k in range(2 * D):
        for i in range(N):
            g[k, i] = 0.0
    for j in range(N):
        xj0, xj1, xj2 = _partner(x, j, D)
        vj0, vj1, vj2 = _partner(v, j, D)
        mj0, mj1, mj2 = _partner(muv, j, D)
        for i in range(N):
            e0, e1, e2, r2 = _offset(x, i, xj0, xj1, xj2, D)
            a, b = _kernel(r2, delta, form)
            dm0 = mj0 - muv[0, i]
            c = dm0 * (vj0 - v[0, i])
            g[D, i] += a * dm0
            if D > 1:
                dm1 = mj1 - muv[1, i]
                c += dm1 * (vj1 - v[1, i])
                g[D + 1, i] += a * dm1
            if D > 2:
                dm2 = mj2 - muv[2, i]
                c += dm2 * (vj2 - v[2, i])
                g[D + 2, i] += a * dm2
            c *= b
            g[0, i] += c * e0
            if D > 1:
                g[1, i] += c * e1
            if D > 2:
                g[2, i] += c * e2


@njit(**_JIT)
def _add_spread_grad(v, w, g, row):
    """``g[row + k] += w grad V(v) = w (2/N)(v_i - vbar)`` for each component k."""
    D, N = v.shape
    for k in range(D):
        m = row_mean(v, k)
        for i in range(N):
            g[row + k, i] += w * 2.0 / N * (v[k, i] - m)


@njit(**_JIT)
def backward(stages, U, pen, h, delta, inv_n, grad, dim):
    """Gradient with respect to ``U`` (agent-major ``(K, S, N, d)``) of the forward's
    return value plus ``sum_{n,s,i} (pen_s / 2) |u_{n,s,i}|^2`` (``pen``, shape (S,):
    the quadratic penalty's ``2 nu w_s / N``, or zeros), from the stage states the
    forward stored; written to ``grad`` (the shape of ``U``)."""
    K, S = U.shape[0], U.shape[1]
    D, N = stages.shape[3], stages.shape[4]
    a_s = np.array(_A)
    b_s = np.array(_B)
    lx, lv = np.zeros((D, N)), np.zeros((D, N))
    mux, muv = np.empty((D, N)), np.empty((D, N))
    xi = np.zeros((2 * D, N))  # (xi_x, xi_v) of the stage after, then of this one
    accx, accv = np.empty((D, N)), np.empty((D, N))
    g = np.empty((D, N))
    for n in range(K - 1, -1, -1):
        accx[:, :], accv[:, :] = lx, lv
        if S == 1:
            g[:, :] = 0.0
        for s in range(3, -1, -1):
            nxt = h * a_s[s + 1] if s < 3 else 0.0
            for k in range(D):
                for i in range(N):
                    mux[k, i] = h * b_s[s] * lx[k, i] + nxt * xi[k, i]
                    muv[k, i] = h * b_s[s] * lv[k, i] + nxt * xi[D + k, i]
            vjp(stages[n, s, 0], stages[n, s, 1], mux, muv, delta, inv_n, xi, dim)
            _add_spread_grad(stages[n, s, 1], h * b_s[s], xi, D)
            if S == 4:
                for i in range(N):
                    for k in range(D):
                        grad[n, s, i, k] = muv[k, i] + pen[s] * U[n, s, i, k]
            else:
                for k in range(D):
                    for i in range(N):
                        g[k, i] += muv[k, i]
            for k in range(D):
                for i in range(N):
                    accx[k, i] += xi[k, i]
                    accv[k, i] += xi[D + k, i]
        if S == 1:
            for i in range(N):
                for k in range(D):
                    grad[n, 0, i, k] = g[k, i] + pen[0] * U[n, 0, i, k]
        lx[:, :], lv[:, :] = accx, accv
    return lx, lv
