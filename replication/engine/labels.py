"""Consensus labels for sweeps, with early decisions that are proofs, not guesses.

The paper's operational label (section 6) is ``V(T) <= threshold`` (1e-5) at a
large horizon T.  Integrating every run to T is the expensive part of a
region map, so a run is labelled early when a sufficient condition already
fixes the label at T.  Each rule below is a theorem about the ODE (eq.
cuckersmale) started from the current state, which is legitimate because the
system is autonomous:

``diameter``  The velocity diameter ``D = max |v_i - v_j|`` never grows when
    every ``dv_i/dt`` is a non-negative combination of ``v_j - v_i`` (controls
    declaring ``Guarantees(convex=True)``), and
    ``V <= D^2 / 2``.  So ``D^2/2 <= threshold`` gives ``V(T) <= threshold``.
``monotone``  V is non-increasing for controls declaring ``v_nonincreasing``
    (Lemma bigv_growth with eq. maintrick), so ``V(t) <= threshold`` already
    gives the label.
``certified`` Theorem th:HaHaKimExtended (Theorem hhk when gamma = 0) from the
    current state: if ``sqrt V <= int_{sqrt X}^{s} k(sqrt(2N) r) dr`` for some
    ``s`` then ``X`` stays below ``s^2`` and ``V(T) <= V exp(-2 kappa (T - t))``
    with ``kappa = k(sqrt(2N) s)``; the run is certified when that bound is
    below the threshold.  For the true local mean the proof is only valid while
    the whole flock fits in the ball (then the control is total feedback), so
    we require ``sqrt(2N) s <= R``.  Controls declaring a ``decay_rate`` (total,
    leader, farthest-agent feedback) use it instead.  The theorem is read from
    the control's ``chi_ball`` declaration and the kernel's ``cucker_smale_delta``.
    Second form, in diameters (``_flock_certified``): ``D_v + int_{D_x(t)}^{D_x} k``
    never grows, so ``D_v(T) <= D_v exp(-k(r*) (T - t))`` with ``int_{D_x}^{r*} k = D_v``;
    it needs no ball condition (``k`` counts the control only while ``D_x <= R``).
``separated`` Two groups A (behind), B (ahead) split by a gap ``g > R`` along a
    direction e, the slowest of B ahead of the fastest of A by ``c > 0``.  Across
    the gap only the kernel acts, so ``c' >= -a(g) P`` and ``g' >= c``, with ``P`` the
    difference of the group means along e for symmetric pair forces and the velocity
    spread along e otherwise.  Then ``c^2 - 2 P int_{g(t)}^{g} a`` never decreases,
    which bounds ``c(T)`` (and ``P(T)``) from below (``_separated``); the run is
    labelled no-consensus when ``V(T) >= |A||B|/N^2 P(T)^2`` is above the threshold.
``horizon``   Otherwise the run is integrated to T and labelled by ``V(T)``.

Which rules apply is read from the control's :class:`~replication.engine.controls.Guarantees`;
a control that declares nothing gets only ``horizon`` (:func:`early_rules`).
"""
from __future__ import annotations

import math

import numpy as np

from .controls import Guarantees
from .observables import CHUNK_ELEMENTS, X as _X, V as _V, diameter
from .kernels import cs_tail as _cs_tail

UNDECIDED, CONSENSUS, NO_CONSENSUS = 0, 1, 2


def _convex(control) -> bool:
    return Guarantees.of(control).convex


def _monotone(control) -> bool:
    return Guarantees.of(control).v_nonincreasing


def _cs_delta(kernel):
    return getattr(kernel, "cucker_smale_delta", None)


def _local_params(control):
    """(gamma, R, needs flock inside R) of the chi-family controls, or None."""
    ball = Guarantees.of(control).chi_ball
    return None if ball is None else (ball.gamma, ball.R, ball.needs_inside)


def early_rules(control, kernel) -> tuple:
    """Names of the early rules of :func:`decide` that can fire for this control and
    kernel, from their declarations; empty means every run goes to the horizon."""
    g, delta, params = Guarantees.of(control), _cs_delta(kernel), _local_params(control)
    rules = []
    if g.convex:
        rules.append("diameter")
    if g.v_nonincreasing:
        rules.append("monotone")
    if g.decay_rate is not None or (delta is not None and params is not None):
        rules.append("certified")
    if delta is not None and delta > 0.5 and params is not None and math.isfinite(params[1]):
        rules.append("separated")
    return tuple(rules)


def certified(control, kernel, N, X, V, t_left, threshold):
    """Boolean array: Theorem HaHaKimExtended (or a decay rate) certifies ``V(T) <= threshold``."""
    X, V = np.asarray(X, float), np.asarray(V, float)
    rate = Guarantees.of(control).rate(N)
    if rate is not None:
        return V * np.exp(-2.0 * rate * t_left) <= threshold
    delta = _cs_delta(kernel)
    params = _local_params(control)
    if delta is None or params is None:
        return np.zeros(X.shape, bool)
    gamma, R, inside = params
    c = math.sqrt(2.0 * N)
    rho = R / c if math.isfinite(R) else np.inf
    s0 = np.sqrt(X)
    head = _cs_tail(c * s0, delta) / c  # int_{s0}^inf a(c r) dr

    def F(s):  # int_{s0}^{s} (a(c r) + gamma chi(c r <= R)) dr, non-decreasing in s
        return head - _cs_tail(c * s, delta) / c + gamma * np.clip(np.minimum(s, rho) - s0, 0, None)

    target = np.sqrt(V)
    # bisection in u = arctan(c s) maps [s0, inf) to a bounded interval
    lo = np.arctan(c * s0)
    hi = np.full_like(lo, math.pi / 2)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = F(np.tan(mid) / c) < target
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    s_bar = np.tan(hi) / c
    ok = (F(s_bar) >= target) & (hi < math.pi / 2 * (1 - 1e-12))
    r_bar = c * s_bar
    kappa = kernel(r_bar) + gamma * (r_bar <= R)
    if inside:
        ok &= r_bar <= R
    with np.errstate(under="ignore"):
        return ok & (V * np.exp(-2.0 * kappa * t_left) <= threshold)


def _symmetric_pairs(control) -> bool:
    """Pair forces are antisymmetric (``w_ij = w_ji``), so a group's mean velocity moves only
    through forces from outside the group (``Guarantees.symmetric_pairs``)."""
    return Guarantees.of(control).symmetric_pairs


def _flock_certified(control, kernel, Dx, Dv, t_left, threshold):
    """Boolean array: the diameter form of Theorem th:HaHaKimExtended certifies ``V(T) <= threshold``.

    ``Dx``, ``Dv``: position and velocity diameters (B,).  With ``k = a + gamma chi_[0,R]``,
    ``Dv' <= -k(Dx) Dv`` (the extreme pair along ``v_i - v_j`` is pulled together by every
    agent, at least at rate ``a(Dx)``, plus ``gamma`` while the flock fits in the ball,
    where both local controls are total feedback) and ``Dx' <= Dv``, so
    ``Dv + int_{Dx(0)}^{Dx} k`` never grows: ``Dx`` stays below ``r*`` with
    ``int_{Dx(0)}^{r*} k = Dv(0)`` and ``V(T) <= Dv(T)^2/2 <= Dv^2 exp(-2 k(r*) t_left)/2``.
    We test this for the largest ``r`` whose rate ``k(r)`` is still enough.
    """
    delta = _cs_delta(kernel)
    params = _local_params(control)
    if delta is None or params is None or not _convex(control) or t_left <= 0:
        return np.zeros(np.shape(Dv), bool)
    gamma, R, _ = params
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        need = np.log(Dv * Dv / (2.0 * threshold)) / (2.0 * t_left)   # rate that suffices

        def a_inv(kappa):  # largest r with a(r) >= kappa (-inf: none)
            r2 = np.where(kappa > 0, kappa ** (-1.0 / delta) - 1.0, np.inf)
            return np.where(kappa > 1, -np.inf, np.sqrt(np.maximum(r2, 0.0)))

        r_max = a_inv(need)
        if gamma > 0 and R > 0:
            r_max = np.maximum(r_max, np.minimum(R, a_inv(need - gamma)))
        r = np.where(r_max >= Dx, r_max, Dx)
        gain = gamma * np.clip(np.minimum(r, R) - Dx, 0.0, None) if gamma > 0 else 0.0
        G = _cs_tail(Dx, delta) - _cs_tail(r, delta) + gain     # int_{Dx}^{r} k
        return (r_max >= Dx) & (G >= Dv)


def _separated(control, kernel, x, v, threshold, t_left=math.inf):
    """Boolean array (B,): a proven split into two groups with ``V(T) > threshold``.

    Groups A (behind) and B (ahead) along a direction e, gap ``g > R`` between them,
    ``c`` = slowest of B minus fastest of A along e, ``D`` the velocity spread along e
    (never grows), ``P`` = mean of B minus mean of A along e.  Across the gap only the
    kernel acts, so ``c' >= -a(g) P`` (each cross pull is at most ``a(g)`` times a
    difference whose average is at most ``P``) and ``g' >= c``; for the true local
    mean ``P`` is only bounded by ``D``.  Then ``c^2 - 2 P int_{g0}^{g} a`` never
    decreases (the comparison argument of the energy), and the gap grows by at most
    ``D t_left``: ``c(T)^2 >= c^2 - 2 P (I(g) - I(g + D t_left))``, ``I(g) = int_g^inf a``;
    or directly ``c(T) >= c - P a(g) t_left``.  While ``c > 0`` for symmetric pair
    forces, ``P' >= -a(g) P`` as well, and ``int a(g(t)) dt <= (c - c(T)) / P`` by the
    same substitution, so ``P(T) >= P exp(-(c - c(T))/P)`` (or ``P exp(-a(g) t_left)``).
    The run is labelled no-consensus when ``|A||B|/N^2 max(c(T), P(T))^2 > threshold``
    (``V >= |A||B|/N^2 |vbar_B - vbar_A|^2``).
    """
    delta = _cs_delta(kernel)
    params = _local_params(control)
    B, N, d = x.shape
    if delta is None or delta <= 0.5 or params is None or not math.isfinite(params[1]):
        return np.zeros(B, bool)
    R = params[1]
    xc = x - x.mean(axis=1, keepdims=True)
    vc = v - v.mean(axis=1, keepdims=True)
    dirs = np.concatenate([vc, xc], axis=1)  # candidate directions e, (B, 2N, d)
    norms = np.linalg.norm(dirs, axis=-1, keepdims=True)
    dirs = np.where(norms > 0, dirs / np.where(norms > 0, norms, 1), 0.0).reshape(-1, d)
    run = np.repeat(np.arange(B), 2 * N)     # the run of each direction
    hit = np.zeros(B, bool)
    # the directions are independent: in blocks of CHUNK_ELEMENTS / 8 projections (about
    # ten arrays of that size are alive at once), memory stays O(B N d) plus a block,
    # and the result does not depend on the block size
    step = max(1, CHUNK_ELEMENTS // (8 * N))
    for lo in range(0, dirs.shape[0], step):
        e, b = dirs[lo:lo + step], run[lo:lo + step]
        # projections as explicit products and sums (fixed order, no BLAS): the same bits
        # on every CPU
        px = sum(e[:, None, k] * x[b, :, k] for k in range(d))
        pv = sum(e[:, None, k] * v[b, :, k] for k in range(d))
        hit[b[_separated_rows(control, kernel, px, pv, R, delta, threshold, t_left)]] = True
    return hit


def _separated_rows(control, kernel, px, pv, R, delta, threshold, t_left):
    """Indices of the rows (one direction e each) of the projections ``px, pv``
    (rows, N) along which ``_separated`` proves no consensus."""
    N = px.shape[1]
    order = np.argsort(px, axis=-1)
    # agents on the leading axis: the scans below then run over contiguous rows
    px = np.take_along_axis(px, order, -1).T
    pv = np.ascontiguousarray(np.take_along_axis(pv, order, -1).T)
    gap = px[1:] - px[:-1]                                 # split after position s
    c = np.minimum.accumulate(pv[::-1], axis=0)[::-1][1:] - np.maximum.accumulate(pv, axis=0)[:-1]
    ok = (gap > R) & (c > 0)                   # c > 0 implies P >= c > 0
    s, row = np.nonzero(ok)                    # only these splits need the bounds
    if not s.size:
        return row
    c, g = c[s, row], gap[s, row]
    spread_e = pv.max(axis=0)[row] - pv.min(axis=0)[row]
    size = s + 1.0                             # |A|
    symmetric = _symmetric_pairs(control)
    if symmetric:
        cum = np.cumsum(pv, axis=0)
        P = (cum[-1, row] - cum[s, row]) / (N - size) - cum[s, row] / size
    else:
        P = spread_e
    with np.errstate(invalid="ignore", divide="ignore", over="ignore", under="ignore"):
        drop = _cs_tail(g, delta)
        if math.isfinite(t_left):
            drop = drop - _cs_tail(g + spread_e * t_left, delta)
        disc = c * c - 2.0 * P * drop
        energy = disc > 0
        c_energy = np.sqrt(np.where(energy, disc, 0.0))
        pull = kernel(g) * t_left              # bounds int_t^T a(g) while g >= g(t)
        lin = c - P * pull
        linear = lin > 0
        low = np.maximum(c_energy, np.where(linear, lin, 0.0))
        if symmetric:
            J = np.minimum(np.where(energy, (c - c_energy) / P, np.inf),
                           np.where(linear, pull, np.inf))
            low = np.maximum(low, np.where(energy | linear, P * np.exp(-J), 0.0))
    lower = size * (N - size) / N**2 * low**2
    return row[lower > threshold]


def decide(control, kernel, x, v, t_left, threshold):
    """Label what can be decided now: returns (status, reason) arrays of shape (B,).

    ``status`` is ``UNDECIDED``, ``CONSENSUS`` or ``NO_CONSENSUS``; ``reason`` names
    the rule of the module docstring.  ``t_left = T - t`` (time units).
    """
    x, v = np.asarray(x, float), np.asarray(v, float)
    B, N, _ = x.shape
    status = np.full(B, UNDECIDED)
    reason = np.full(B, "", dtype=object)
    V = _V(v)

    def mark(mask, value, why):
        new = mask & (status == UNDECIDED)
        status[new] = value
        reason[new] = why

    Dv = diameter(v)
    if _convex(control):
        mark(Dv ** 2 / 2.0 <= threshold, CONSENSUS, "diameter")
    if _monotone(control):
        mark(V <= threshold, CONSENSUS, "monotone")
    mark(certified(control, kernel, N, _X(x), V, t_left, threshold), CONSENSUS, "certified")
    open_ = status == UNDECIDED
    if open_.any():
        flock = np.zeros(B, bool)
        flock[open_] = _flock_certified(control, kernel, diameter(x[open_]), Dv[open_], t_left,
                                        threshold)
        mark(flock, CONSENSUS, "certified")
    if (status == UNDECIDED).any():
        open_ = status == UNDECIDED
        sep = np.zeros(B, bool)
        sep[open_] = _separated(control, kernel, x[open_], v[open_], threshold, t_left)
        mark(sep, NO_CONSENSUS, "separated")
    return status, reason


def final_label(V_T, threshold):
    """The paper's operational label at the horizon: ``V(T) <= threshold``."""
    return np.asarray(V_T) <= threshold
