"""Template of the compiled batch RK4: ``compiled.py`` specialises it per (kernel, control).

This file is never imported as is.  ``compiled.integrator`` replaces the block
between the ``hooks`` markers by imports of one kernel's ``pair`` and one
control's ``weight`` / ``apply`` functions (see ``kernels.Kernel`` and
``controls.Control``) and by the compile-time flags (``COST``: accumulate the
running costs; ``HALVED``: the pair layout; ``SPLIT``: agents over threads;
``READS_KERNEL``: hand ``apply`` the run's kernel matrix, ``Control.reads_kernel``),
writes the result to a cache folder under a name that hashes every source it
depends on, and imports it, so numba compiles (and caches on disk) one
integrator per (kernel, control, flags, d) with the hooks inlined into the pair loop.

Numerics.  The state is component-major, ``(d, N)``; ``dim`` is a tuple of
length d, a compile-time constant that resolves the component branches.  Every
agent's pair sum is accumulated in the order j = 0, 1, ..., N-1 in each layout
(``_pairs_by_partner``, ``_pairs_halved``) and whichever threads own
which agents (``_pairs_split``), so results depend neither on the thread
count nor on whether a run is alone or in a batch.  No fastmath flag is set:
reassociation and FMA contraction (chosen per host CPU) and ``arcp`` (``x / y``
as ``x * (1/y)``, two roundings) change results, and ``nnan``/``ninf``/``nsz``
measured no faster in this loop (``make bench`` compares with ``fastmath=True``).
So the bits are those of IEEE double arithmetic in source order
(tests/test_bitwise.py replays them in numpy, tests/test_threads.py compares the
layouts and thread counts).  Calls into libm (``pow``, ``exp``: the general-delta
kernel, ``Perturbed``, ``PsiEps``, ``PsiRTheta``) are the exception: their last
bit may differ between libm builds.
"""
import math

import numpy as np
from numba import njit, prange

from replication.engine.cache import NUMBA_CACHES
from replication.engine.rk4_steps import fresh as _fresh, save as _save, stage as _stage, \
    start as _start, finish as _finish, store as _store, spread as _spread, \
    squared_distance as _squared_distance

# hooks:start
from replication.engine.kernels import _cs_delta1 as kernel_pair
from replication.engine.controls import _no_weight as control_weight, _no_apply as control_apply
HAS_WEIGHT = False
HAS_APPLY = False
READS_KERNEL = False
COST = False
HALVED = False
SPLIT = False
CACHE = True
# hooks:end

FASTMATH = False
_FLAGS = dict(cache=CACHE and NUMBA_CACHES, boundscheck=False, error_model="numpy")


@njit(fastmath=FASTMATH, **_FLAGS)
def _pairs_by_partner(x, v, xa, va, acc, W, kernel_params, weight_params, dim):
    """Pair sums of the agents ``xa, va`` (``(d, n)``, all N agents or a block of them)
    with the partners ``x, v`` (``(d, N)``) into ``acc`` (and ``W``), both ``(d, n)``:
    ``acc_i = sum_j a(r_ij^2) (v_j - v_i)`` (eq. cuckersmale before the 1/N),
    ``W_i = sum_j w_ij (v_j - v_i)``, ``W[d, i] = sum_j w_ij`` (self included).

    Partners ``j`` outside, agents ``i`` inside: the inner loop is elementwise over
    ``i`` (no reduction), so it vectorises without reassociation and each agent's
    sum runs j = 0, 1, ..., N-1 whichever block it is in.  The agents' arrays start
    at index 0 (a block is a copy, not an offset range: with a runtime start LLVM
    keeps the loop scalar, 3x slower).  ``W`` is one array of d + 1 rows: with
    fewer arrays written, LLVM's runtime overlap checks stay within budget.
    """
    D = len(dim)
    N, n = x.shape[1], xa.shape[1]
    _zero(acc, W, dim)
    xj1 = xj2 = vj1 = vj2 = 0.0
    for j in range(N):
        # partner j's state in locals: the loop over i then only reads xa, va at i
        xj0, vj0 = x[0, j], v[0, j]
        if D > 1:
            xj1, vj1 = x[1, j], v[1, j]
        if D > 2:
            xj2, vj2 = x[2, j], v[2, j]
        for i in range(n):
            d0 = xj0 - xa[0, i]
            r2 = d0 * d0
            if D > 1:
                d1 = xj1 - xa[1, i]
                r2 += d1 * d1
            if D > 2:
                d2 = xj2 - xa[2, i]
                r2 += d2 * d2
            a = kernel_pair(r2, kernel_params)
            e0 = vj0 - va[0, i]
            acc[0, i] += a * e0
            if D > 1:
                e1 = vj1 - va[1, i]
                acc[1, i] += a * e1
            if D > 2:
                e2 = vj2 - va[2, i]
                acc[2, i] += a * e2
            if HAS_WEIGHT:
                w = control_weight(r2, weight_params)
                W[D, i] += w
                W[0, i] += w * e0
                if D > 1:
                    W[1, i] += w * e1
                if D > 2:
                    W[2, i] += w * e2


@njit(inline="always", **_FLAGS)
def _zero(acc, W, dim):
    """Clear the sums ``acc`` (and ``W``) of all their agents."""
    for i in range(acc.shape[1]):
        for k in range(len(dim)):
            acc[k, i] = 0.0
        if HAS_WEIGHT:
            for k in range(len(dim) + 1):
                W[k, i] = 0.0


@njit(fastmath=FASTMATH, **_FLAGS)
def _pairs_halved(x, v, acc, W, kernel_params, weight_params, dim):
    """The sums of :func:`_pairs_by_partner` for all agents with each unordered pair's
    kernel and weight evaluated once (``a_ij = a_ji``: both are functions of r_ij^2).

    Row i adds pair (i, j), j > i, to agent i's running sum and its negation (exact
    in IEEE arithmetic) to agent j's.  Agent i so receives j < i from the earlier
    rows, in order, then itself (:func:`_self_pair`), then j > i: the order of
    :func:`_pairs_by_partner`, bit for bit.  The row sum is a serial reduction, so
    this pays only when the pair hooks are scalar calls (``pow``, ``exp``) that cost
    more than the lost vectors.

    The loop over j stays in this body: the d = 1, 2, 3 branches are resolved at
    compile time, and the row's running sums must stay in registers within one loop
    (split into calls, numba no longer keeps them there).  The pieces before and after
    it are inlined helpers (numba ``inline="always"``: the same IR as written here).
    """
    D = len(dim)
    N = x.shape[1]
    _zero(acc, W, dim)
    xi1 = xi2 = vi1 = vi2 = 0.0
    for i in range(N):
        xi0, vi0 = x[0, i], v[0, i]
        if D > 1:
            xi1, vi1 = x[1, i], v[1, i]
        if D > 2:
            xi2, vi2 = x[2, i], v[2, i]
        s0, s1, s2, cnt, q0, q1, q2 = _self_pair(acc, W, i, vi0, vi1, vi2, kernel_params,
                                                 weight_params, dim)
        for j in range(i + 1, N):
            d0 = x[0, j] - xi0
            r2 = d0 * d0
            if D > 1:
                d1 = x[1, j] - xi1
                r2 += d1 * d1
            if D > 2:
                d2 = x[2, j] - xi2
                r2 += d2 * d2
            a = kernel_pair(r2, kernel_params)
            t0 = a * (v[0, j] - vi0)
            s0 += t0
            acc[0, j] -= t0
            if D > 1:
                t1 = a * (v[1, j] - vi1)
                s1 += t1
                acc[1, j] -= t1
            if D > 2:
                t2 = a * (v[2, j] - vi2)
                s2 += t2
                acc[2, j] -= t2
            if HAS_WEIGHT:
                w = control_weight(r2, weight_params)
                cnt += w
                W[D, j] += w
                t0 = w * (v[0, j] - vi0)
                q0 += t0
                W[0, j] -= t0
                if D > 1:
                    t1 = w * (v[1, j] - vi1)
                    q1 += t1
                    W[1, j] -= t1
                if D > 2:
                    t2 = w * (v[2, j] - vi2)
                    q2 += t2
                    W[2, j] -= t2
        _put_row(acc, W, i, (s0, s1, s2), cnt, (q0, q1, q2), dim)


@njit(inline="always", **_FLAGS)
def _self_pair(acc, W, i, vi0, vi1, vi2, kernel_params, weight_params, dim):
    """Agent i's sums from the earlier rows plus its self pair, as
    :func:`_pairs_by_partner` adds it (a NaN of a singular kernel included):
    ``(s0, s1, s2, count, q0, q1, q2)``, zeros in the components beyond d."""
    D = len(dim)
    s1 = s2 = cnt = q0 = q1 = q2 = 0.0
    a = kernel_pair(0.0, kernel_params)
    s0 = acc[0, i] + a * (vi0 - vi0)
    if D > 1:
        s1 = acc[1, i] + a * (vi1 - vi1)
    if D > 2:
        s2 = acc[2, i] + a * (vi2 - vi2)
    if HAS_WEIGHT:
        w = control_weight(0.0, weight_params)
        cnt = W[D, i] + w
        q0 = W[0, i] + w * (vi0 - vi0)
        if D > 1:
            q1 = W[1, i] + w * (vi1 - vi1)
        if D > 2:
            q2 = W[2, i] + w * (vi2 - vi2)
    return s0, s1, s2, cnt, q0, q1, q2


@njit(inline="always", **_FLAGS)
def _put_row(acc, W, i, s, cnt, q, dim):
    """Store agent i's finished sums ``s`` (and count, ``q``) in its column."""
    D = len(dim)
    for k in range(D):
        acc[k, i] = s[k]
    if HAS_WEIGHT:
        W[D, i] = cnt
        for k in range(D):
            W[k, i] = q[k]


@njit(parallel=SPLIT, **_FLAGS)
def _pairs_split(x, v, acc, W, kernel_params, weight_params, dim, blocks):
    """:func:`_pairs_by_partner` over ``blocks`` contiguous blocks of agents, one per
    thread: the same sums in the same order, so the bits do not depend on ``blocks``."""
    D = len(dim)
    N = x.shape[1]
    for blk in prange(blocks):
        lo, hi = N * blk // blocks, N * (blk + 1) // blocks
        n = hi - lo
        xa, va = np.empty((D, n)), np.empty((D, n))
        acc_b, W_b = np.empty((D, n)), np.empty((D + 1, n))
        for k in range(D):
            for i in range(n):
                xa[k, i] = x[k, lo + i]
                va[k, i] = v[k, lo + i]
        _pairs_by_partner(x, v, xa, va, acc_b, W_b, kernel_params, weight_params, dim)
        # explicit loops: slice assignment would compile numba's shape-error formatting
        for i in range(n):
            for k in range(D):
                acc[k, lo + i] = acc_b[k, i]
            if HAS_WEIGHT:
                for k in range(D + 1):
                    W[k, lo + i] = W_b[k, i]


@njit(**_FLAGS)
def _kernel_matrix(x, kernel_params):
    """The run's kernel values ``K[i, j] = a(r_ij)`` (self included) and their row sums,
    for a control that reads the kernel (``Control.reads_kernel``); ``K`` is exactly
    symmetric."""
    N = x.shape[1]
    K, rows = np.empty((N, N)), np.zeros(N)
    for i in range(N):   # each pair once: r_ji^2 = r_ij^2 bit for bit ((-d)^2 = d^2)
        K[i, i] = kernel_pair(_squared_distance(x, i, i), kernel_params)
        for j in range(i + 1, N):
            a = kernel_pair(_squared_distance(x, i, j), kernel_params)
            K[i, j] = a
            K[j, i] = a
    for j in range(N):   # rows[i] summed over j in order, elementwise over i (vectorised)
        for i in range(N):
            rows[i] += K[j, i]
    return K, rows


@njit(**_FLAGS)
def _accel(x, v, acc, W, U, kernel_params, weight_params, control_params, dim, blocks):
    """dv/dt of all agents into ``acc``, eq. (cuckersmale): the pair sums (over
    ``blocks`` threads in the split integrator), times 1/N, then the control adds
    ``u_i`` through ``apply`` (given the kernel matrix instead of the weight sums when
    ``READS_KERNEL``).

    Returns the running costs of this state, ``(V, (1/N) sum_i |u_i|^2,
    (1/N) sum_i |u_i|)``, with ``u_i`` the control's part of ``acc`` (kept in ``U``
    before ``apply``), when ``COST``; zeros otherwise (compiled out).
    """
    D = len(dim)
    N = x.shape[1]
    if SPLIT:
        _pairs_split(x, v, acc, W, kernel_params, weight_params, dim, blocks)
    elif HALVED:
        _pairs_halved(x, v, acc, W, kernel_params, weight_params, dim)
    else:
        _pairs_by_partner(x, v, x, v, acc, W, kernel_params, weight_params, dim)
    inv_n = 1.0 / N
    for k in range(D):
        for i in range(N):
            acc[k, i] *= inv_n
    if COST:
        for k in range(D):
            for i in range(N):
                U[k, i] = acc[k, i]
    if READS_KERNEL:
        K, rows = _kernel_matrix(x, kernel_params)
        control_apply(x, v, K, rows, acc, control_params)
    elif HAS_APPLY:
        control_apply(x, v, W[:D], W[D], acc, control_params)
    u2 = u1 = 0.0
    if COST:
        for i in range(N):
            s = 0.0
            for k in range(D):
                s += (acc[k, i] - U[k, i]) ** 2
            u2 += s
            u1 += math.sqrt(s)
        return _spread(v), u2 * inv_n, u1 * inv_n
    return 0.0, u2, u1


@njit(nogil=True, **_FLAGS)
def rk4_batch(x, v, h, nsteps, save_every, kernel_params, weight_params, control_params,
              out_x, out_v, out_X, out_V, out_M, out_C, status, dim, lo, hi, blocks):
    """All steps of runs ``lo <= b < hi``, one run after the other (each run's state
    stays in cache); ``compiled.run_batch`` spreads the batch over threads, or, in
    the ``SPLIT`` integrator, each run's agents over ``blocks`` threads.

    With ``COST``, ``out_C[b]`` accumulates the integrals over the steps of the three
    running costs of ``_accel``, as three more ODE states with the RK4 weights."""
    params = (kernel_params, weight_params, control_params, dim, blocks)
    for b in range(lo, hi):
        xb, vb, xs, vs, a, ax, av, W, U = _fresh(x, v, b)
        _save(xb, vb, b, 0, out_x, out_v, out_X, out_V, out_M)
        for n in range(1, nsteps + 1):
            _start(xb, vb, vs, ax, av)
            c1 = _accel(xb, vb, a, W, U, *params)
            _stage(xb, vb, xs, vs, a, ax, av, 1.0, 0.5 * h)
            c2 = _accel(xs, vs, a, W, U, *params)
            _stage(xb, vb, xs, vs, a, ax, av, 2.0, 0.5 * h)
            c3 = _accel(xs, vs, a, W, U, *params)
            _stage(xb, vb, xs, vs, a, ax, av, 2.0, h)
            c4 = _accel(xs, vs, a, W, U, *params)
            if COST:
                for m in range(3):
                    out_C[b, m] += h / 6.0 * (c1[m] + 2.0 * c2[m] + 2.0 * c3[m] + c4[m])
            if not _finish(xb, vb, vs, a, ax, av, h):
                status[b] = n
                break
            if n % save_every == 0:
                _save(xb, vb, b, n // save_every, out_x, out_v, out_X, out_V, out_M)
        _store(x, v, b, xb, vb)
