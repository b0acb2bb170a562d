"""Template of the compiled batch RK4: ``_fast.py`` specialises it per (kernel, control).

This file is never imported as is.  ``_fast.integrator`` replaces the block
between the ``hooks`` markers by imports of one kernel's ``pair`` and one
control's ``weight`` / ``apply`` functions (see ``kernels.Kernel`` and
``controls.Control``), writes the result to a cache folder under a name that
hashes every source it depends on, and imports it, so numba compiles (and
caches on disk) one integrator per (kernel, control, d) with the hooks
inlined into the pair loop.

Numerics.  One run per ``prange`` iteration, so results do not depend on the
thread count.  The state is component-major, ``(d, N)``; ``dim`` is a tuple
of length d, a compile-time constant that resolves the component branches.
The pair loop runs over partners ``j`` outside and agents ``i`` inside, so the
inner loop is elementwise over ``i`` (no reduction): it vectorises without
reassociation and every sum is accumulated in the order j = 0, 1, ..., N-1 on
every CPU.  No fastmath flag is set: reassociation and FMA contraction (chosen
per host CPU) and ``arcp`` (``x / y`` as ``x * (1/y)``, two roundings) change
results, and ``nnan``/``ninf``/``nsz`` measured no faster in this loop (``make
bench`` compares with ``fastmath=True``).  So the bits are those of IEEE double
arithmetic in source order (tests/test_bitwise.py replays them in numpy).  Calls into libm (``pow``,
``exp``: the general-delta kernel, ``Perturbed``, ``PsiEps``, ``PsiRTheta``)
are the exception: their last bit may differ between libm builds.
"""
import math

from numba import njit

from replication.engine.compiled import fresh as _fresh, save as _save, stage as _stage, \
    start as _start, finish as _finish, store as _store, spread as _spread

# hooks:start
from replication.engine.kernels import _cs_delta1 as kernel_pair
from replication.engine.controls import _no_weight as control_weight, _no_apply as control_apply
HAS_WEIGHT = False
HAS_APPLY = False
COST = False
CACHE = True
# hooks:end

FASTMATH = False
_FLAGS = dict(cache=CACHE, boundscheck=False, error_model="numpy")


@njit(fastmath=FASTMATH, **_FLAGS)
def _accel(x, v, acc, W, U, kp, wp, cp, dim):
    """dv/dt of all agents into ``acc``; ``x, v, acc, W, U`` are ``(d, N)``.

    ``acc_i = (1/N) sum_j a(r_ij^2) (v_j - v_i)`` (eq. cuckersmale), then the
    control adds ``u_i``.  A control with a ``weight`` gets
    ``W_i = sum_j w_ij (v_j - v_i)`` and ``cnt_i = sum_j w_ij`` (self included),
    rows ``0..d-1`` and ``d`` of one array ``W``: with fewer arrays written, LLVM's
    runtime overlap checks stay within budget and the loop is vectorised.

    Returns the running costs of this state, ``(V, (1/N) sum_i |u_i|^2,
    (1/N) sum_i |u_i|)``, with ``u_i`` the control's part of ``acc`` (kept in ``U``
    before ``apply``), when ``COST``; zeros otherwise (compiled out).
    """
    D = len(dim)
    N = x.shape[1]
    for i in range(N):
        for k in range(D):
            acc[k, i] = 0.0
        if HAS_WEIGHT:
            for k in range(D + 1):
                W[k, i] = 0.0
    xj1 = xj2 = vj1 = vj2 = 0.0
    for j in range(N):
        # partner j's state in locals: the loop over i then only reads x, v at i
        xj0, vj0 = x[0, j], v[0, j]
        if D > 1:
            xj1, vj1 = x[1, j], v[1, j]
        if D > 2:
            xj2, vj2 = x[2, j], v[2, j]
        for i in range(N):
            d0 = xj0 - x[0, i]
            r2 = d0 * d0
            if D > 1:
                d1 = xj1 - x[1, i]
                r2 += d1 * d1
            if D > 2:
                d2 = xj2 - x[2, i]
                r2 += d2 * d2
            a = kernel_pair(r2, kp)
            e0 = vj0 - v[0, i]
            acc[0, i] += a * e0
            if D > 1:
                e1 = vj1 - v[1, i]
                acc[1, i] += a * e1
            if D > 2:
                e2 = vj2 - v[2, i]
                acc[2, i] += a * e2
            if HAS_WEIGHT:
                w = control_weight(r2, wp)
                W[D, i] += w
                W[0, i] += w * e0
                if D > 1:
                    W[1, i] += w * e1
                if D > 2:
                    W[2, i] += w * e2
    inv_n = 1.0 / N
    for k in range(D):
        for i in range(N):
            acc[k, i] *= inv_n
    if COST:
        for k in range(D):
            for i in range(N):
                U[k, i] = acc[k, i]
    if HAS_APPLY:
        control_apply(x, v, W[:D], W[D], acc, cp)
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
def rk4_batch(x, v, h, nsteps, save_every, kp, wp, cp,
              out_x, out_v, out_X, out_V, out_M, out_C, status, dim, lo, hi):
    """All steps of runs ``lo <= b < hi``, one run after the other (each run's state
    stays in cache); ``_fast.run_batch`` spreads the batch over threads.

    With ``COST``, ``out_C[b]`` accumulates the integrals over the steps of the three
    running costs of ``_accel``, as three more ODE states with the RK4 weights."""
    for b in range(lo, hi):
        xb, vb, xs, vs, a, ax, av, W, U = _fresh(x, v, b)
        _save(xb, vb, b, 0, out_x, out_v, out_X, out_V, out_M)
        for n in range(1, nsteps + 1):
            _start(xb, vb, vs, ax, av)
            c1 = _accel(xb, vb, a, W, U, kp, wp, cp, dim)
            _stage(xb, vb, xs, vs, a, ax, av, 1.0, 0.5 * h)
            c2 = _accel(xs, vs, a, W, U, kp, wp, cp, dim)
            _stage(xb, vb, xs, vs, a, ax, av, 2.0, 0.5 * h)
            c3 = _accel(xs, vs, a, W, U, kp, wp, cp, dim)
            _stage(xb, vb, xs, vs, a, ax, av, 2.0, h)
            c4 = _accel(xs, vs, a, W, U, kp, wp, cp, dim)
            if COST:
                for m in range(3):
                    out_C[b, m] += h / 6.0 * (c1[m] + 2.0 * c2[m] + 2.0 * c3[m] + c4[m])
            if not _finish(xb, vb, vs, a, ax, av, h):
                status[b] = n
                break
            if n % save_every == 0:
                _save(xb, vb, b, n // save_every, out_x, out_v, out_X, out_V, out_M)
        _store(x, v, b, xb, vb)
