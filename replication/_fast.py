"""Compiled batch RK4 for the built-in kernels and controls (numba).

One run is integrated per ``prange`` iteration with all its steps, so each
run's state stays in cache; runs are independent, which makes results
bit-identical whatever the thread count.  Inside a run the state is kept
component-major, ``(d, N)``, so the loop over partners ``j`` is a contiguous
reduction that the compiler vectorises.  The physics is that of
``dynamics.acceleration`` (eq. cuckersmale with the controls of
``controls.py``); tests/test_fast.py checks that the two agree.

Codes.  Kernel: 0 delta=1, 1 delta=1/2, 2 delta=0, 3 general delta.
Control: 0 none, 1 total(gamma), 2 leader(gamma, q, index),
3 perturbed(alpha, beta, eps), 4 local mean(gamma, R^2), 5 local symmetric(gamma, R^2).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

_FLAGS = dict(cache=True, boundscheck=False, error_model="numpy")


@njit(inline="always", **_FLAGS)
def _dist2(x, i, j, D):
    r2 = (x[0, j] - x[0, i]) ** 2
    if D > 1:
        r2 += (x[1, j] - x[1, i]) ** 2
    if D > 2:
        r2 += (x[2, j] - x[2, i]) ** 2
    return r2


@njit(inline="always", **_FLAGS)
def _kernel(r2, kcode, delta):
    if kcode == 1:
        return 1.0 / math.sqrt(1.0 + r2)
    if kcode == 2:
        return 1.0
    return (1.0 + r2) ** (-delta)


@njit(fastmath=True, **_FLAGS)
def _rows_fused(x, v, acc, S, cnt, R2, dim):
    """Kernel delta = 1 and a ball of radius^2 R2, sharing r_ij: the region-map hot path."""
    D = len(dim)
    N = x.shape[1]
    inv_n = 1.0 / N
    for i in range(N):
        asum = a0 = a1 = a2 = 0.0
        wsum = w0 = w1 = w2 = 0.0
        for j in range(N):
            r2 = _dist2(x, i, j, D)
            a = 1.0 / (1.0 + r2)
            w = 1.0 if r2 <= R2 else 0.0
            asum += a
            wsum += w
            a0 += a * v[0, j]
            w0 += w * v[0, j]
            a1 += a * v[1, j] if D > 1 else 0.0
            w1 += w * v[1, j] if D > 1 else 0.0
            a2 += a * v[2, j] if D > 2 else 0.0
            w2 += w * v[2, j] if D > 2 else 0.0
        _store(acc, S, cnt, v, i, inv_n, asum, a0, a1, a2, wsum, w0, w1, w2, D)


@njit(fastmath=True, **_FLAGS)
def _rows_kernel(x, v, acc, kcode, delta, dim):
    """The alignment term (1/N) sum_j a(r_ij)(v_j - v_i) of eq. (cuckersmale)."""
    D = len(dim)
    N = x.shape[1]
    inv_n = 1.0 / N
    for i in range(N):
        asum = a0 = a1 = a2 = 0.0
        if kcode == 0:  # delta = 1 gets its own loop: no branch inside, so it vectorises
            for j in range(N):
                a = 1.0 / (1.0 + _dist2(x, i, j, D))
                asum += a
                a0 += a * v[0, j]
                a1 += a * v[1, j] if D > 1 else 0.0
                a2 += a * v[2, j] if D > 2 else 0.0
        else:
            for j in range(N):
                a = _kernel(_dist2(x, i, j, D), kcode, delta)
                asum += a
                a0 += a * v[0, j]
                a1 += a * v[1, j] if D > 1 else 0.0
                a2 += a * v[2, j] if D > 2 else 0.0
        acc[0, i] = inv_n * (a0 - asum * v[0, i])
        if D > 1:
            acc[1, i] = inv_n * (a1 - asum * v[1, i])
        if D > 2:
            acc[2, i] = inv_n * (a2 - asum * v[2, i])


@njit(fastmath=True, **_FLAGS)
def _rows_weights(x, v, S, cnt, ccode, p1, p2, dim):
    """Control weights: chi(r_ij <= R) (R^2 = p1) or (1 + r_ij^2)^-eps (eps = p2)."""
    D = len(dim)
    N = x.shape[1]
    for i in range(N):
        wsum = w0 = w1 = w2 = 0.0
        for j in range(N):
            r2 = _dist2(x, i, j, D)
            w = (1.0 + r2) ** (-p2) if ccode == 3 else (1.0 if r2 <= p1 else 0.0)
            wsum += w
            w0 += w * v[0, j]
            w1 += w * v[1, j] if D > 1 else 0.0
            w2 += w * v[2, j] if D > 2 else 0.0
        S[0, i] = w0
        if D > 1:
            S[1, i] = w1
        if D > 2:
            S[2, i] = w2
        cnt[i] = wsum


@njit(inline="always", **_FLAGS)
def _store(acc, S, cnt, v, i, inv_n, asum, a0, a1, a2, wsum, w0, w1, w2, D):
    # the j = i terms cancel in (sum_j a_ij v_j - v_i sum_j a_ij)
    acc[0, i] = inv_n * (a0 - asum * v[0, i])
    S[0, i] = w0
    if D > 1:
        acc[1, i] = inv_n * (a1 - asum * v[1, i])
        S[1, i] = w1
    if D > 2:
        acc[2, i] = inv_n * (a2 - asum * v[2, i])
        S[2, i] = w2
    cnt[i] = wsum


@njit(fastmath=True, **_FLAGS)
def _accel(x, v, acc, kcode, delta, ccode, p0, p1, p2, S, cnt, dim):
    """dv/dt of all agents into ``acc``; ``x, v, acc`` are ``(d, N)``.

    ``dim`` is a tuple of length d: its length is a compile-time constant, so
    the component branches are resolved when compiling.  ``S`` (d, N) and
    ``cnt`` (N,) receive the control-weighted sums ``sum_j w_ij v_j`` and
    ``sum_j w_ij`` of each agent (self included, w_ii = 1).  Each case is a
    separate small function with one branch-free loop over partners j, so that
    the compiler optimises (vectorises) each on its own.
    """
    D = len(dim)
    N = x.shape[1]
    inv_n = 1.0 / N
    if kcode == 0 and ccode >= 4:
        _rows_fused(x, v, acc, S, cnt, p1, dim)
    else:
        _rows_kernel(x, v, acc, kcode, delta, dim)
        if ccode >= 3:
            _rows_weights(x, v, S, cnt, ccode, p1, p2, dim)
    if ccode == 0:
        return
    if ccode == 2:
        lead = int(p2)
        for k in range(D):
            for i in range(N):
                acc[k, i] += p0 * p1 * (v[k, lead] - v[k, i])
        return
    eta = 0.0
    if ccode == 5:
        for i in range(N):
            eta = max(eta, cnt[i])
    for k in range(D):
        vbar = 0.0
        for j in range(N):
            vbar += v[k, j]
        vbar *= inv_n
        for i in range(N):
            if ccode == 1:
                acc[k, i] += p0 * (vbar - v[k, i])
            elif ccode == 3:
                # Delta_i = (N / sum_j w_ij) sum_j w_ij (v_j - vbar), section 6
                pert = N * (S[k, i] - cnt[i] * vbar) / cnt[i]
                acc[k, i] += p0 * (vbar - v[k, i]) - p1 * pert
            else:
                norm = cnt[i] if ccode == 4 else eta
                acc[k, i] += p0 * (S[k, i] - cnt[i] * v[k, i]) / norm


@njit(**_FLAGS)
def _observe(x, v, b, s, out_X, out_V, out_M):
    D, N = x.shape
    sx = 0.0
    sv = 0.0
    for k in range(D):
        mx = 0.0
        mv = 0.0
        for i in range(N):
            mx += x[k, i]
            mv += v[k, i]
        mx /= N
        mv /= N
        out_M[b, s, k] = mv
        for i in range(N):
            sx += (x[k, i] - mx) ** 2
            sv += (v[k, i] - mv) ** 2
    out_X[b, s] = sx / N
    out_V[b, s] = sv / N


@njit(inline="always", **_FLAGS)
def _stage(xb, vb, xs, vs, a, ax, av, weight, c):
    """One RK4 stage: add ``weight`` times the stage slopes (vs, a) to (ax, av), then
    form the next stage state ``(xb + c vs, vb + c a)``."""
    D, N = xb.shape
    for k in range(D):
        for i in range(N):
            ax[k, i] += weight * vs[k, i]
            av[k, i] += weight * a[k, i]
            xs[k, i] = xb[k, i] + c * vs[k, i]
            vs[k, i] = vb[k, i] + c * a[k, i]


@njit(**_FLAGS)
def _run(b, x, v, h, nsteps, save_every, kcode, delta, ccode, p0, p1, p2,
         out_x, out_v, out_X, out_V, out_M, status, dim):
    """All steps of run b (a plain function, so it is optimised like a serial loop)."""
    _, N, D = x.shape
    store = out_x.shape[1] > 0
    xb = np.ascontiguousarray(x[b].T)
    vb = np.ascontiguousarray(v[b].T)
    xs = np.empty((D, N))
    vs = np.empty((D, N))
    a = np.empty((D, N))
    ax = np.empty((D, N))
    av = np.empty((D, N))
    S = np.empty((D, N))
    cnt = np.empty(N)
    _observe(xb, vb, b, 0, out_X, out_V, out_M)
    if store:
        out_x[b, 0] = xb.T
        out_v[b, 0] = vb.T
    for n in range(1, nsteps + 1):
        ax[:, :] = 0.0
        av[:, :] = 0.0
        vs[:, :] = vb
        _accel(xb, vb, a, kcode, delta, ccode, p0, p1, p2, S, cnt, dim)
        _stage(xb, vb, xs, vs, a, ax, av, 1.0, 0.5 * h)
        _accel(xs, vs, a, kcode, delta, ccode, p0, p1, p2, S, cnt, dim)
        _stage(xb, vb, xs, vs, a, ax, av, 2.0, 0.5 * h)
        _accel(xs, vs, a, kcode, delta, ccode, p0, p1, p2, S, cnt, dim)
        _stage(xb, vb, xs, vs, a, ax, av, 2.0, h)
        _accel(xs, vs, a, kcode, delta, ccode, p0, p1, p2, S, cnt, dim)
        total = 0.0
        for k in range(D):
            for i in range(N):
                xb[k, i] += h / 6.0 * (ax[k, i] + vs[k, i])
                vb[k, i] += h / 6.0 * (av[k, i] + a[k, i])
                total += xb[k, i] + vb[k, i]
        if not math.isfinite(total):
            status[b] = n
            break
        if n % save_every == 0:
            s = n // save_every
            _observe(xb, vb, b, s, out_X, out_V, out_M)
            if store:
                out_x[b, s] = xb.T
                out_v[b, s] = vb.T
    x[b] = xb.T
    v[b] = vb.T


@njit(parallel=True, **_FLAGS)
def _rk4_batch(x, v, dt, nsteps, save_every, kcode, delta, ccode, p0, p1, p2,
               out_x, out_v, out_X, out_V, out_M, status, dim):
    for b in prange(x.shape[0]):
        _run(b, x, v, dt, nsteps, save_every, kcode, delta, ccode, p0, p1, p2,
             out_x, out_v, out_X, out_V, out_M, status, dim)


def rk4_batch(x, v, dt, nsteps, save_every, kcode, delta, ccode, p0, p1, p2,
              out_x, out_v, out_X, out_V, out_M, status):
    """Advance every run ``nsteps`` RK4 steps in place, saving every ``save_every``.

    ``x, v`` are ``(B, N, d)``; ``out_*[b, 0]`` receives the initial state.
    ``status[b]`` is set to the step at which run b became non-finite (that
    run then stops), else left at -1.  Compiled (and cached) once per d.
    """
    _rk4_batch(x, v, dt, nsteps, save_every, kcode, delta, ccode, p0, p1, p2,
               out_x, out_v, out_X, out_V, out_M, status, (0,) * x.shape[-1])
