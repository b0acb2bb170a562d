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
``separated`` Two groups A, B split by a gap ``g > R`` along a direction e, with
    the slowest of A ahead of the fastest of B by ``c > 0``.  Across the gap only
    the kernel acts; it changes ``c`` at rate at most ``a(g) D_e`` (``D_e`` the
    velocity spread along e), while ``g`` grows at rate ``>= c``.  If
    ``c^2 >= 4 D_e I(g)`` with ``I(g) = int_g^inf a``, a continuity argument gives
    ``c(t) >= c+ = (c + sqrt(c^2 - 4 D_e I(g)))/2`` forever, hence
    ``V(t) >= |A||B|/N^2 c+^2``; the run is labelled no-consensus when that is
    above the threshold.
``horizon``   Otherwise the run is integrated to T and labelled by ``V(T)``.

Which rules apply is read from the control's :class:`~replication.controls.Guarantees`;
a control that declares nothing gets only ``horizon`` (:func:`early_rules`).
"""
from __future__ import annotations

import math

import numpy as np

from .controls import Guarantees
from .observables import X as _X, V as _V, diameter
from .theory import _cs_tail

UNDECIDED, CONSENSUS, NO_CONSENSUS = 0, 1, 2


def _declared(control) -> Guarantees:
    return getattr(control, "guarantees", None) or Guarantees()


def _convex(control) -> bool:
    return _declared(control).convex


def _monotone(control) -> bool:
    return _declared(control).v_nonincreasing


def _cs_delta(kernel):
    return getattr(kernel, "cucker_smale_delta", None)


def _local_params(control):
    """(gamma, R, needs flock inside R) of the chi-family controls, or None."""
    ball = _declared(control).chi_ball
    return None if ball is None else (ball.gamma, ball.R, ball.needs_inside)


def early_rules(control, kernel) -> tuple:
    """Names of the early rules of :func:`decide` that can fire for this control and
    kernel, from their declarations; empty means every run goes to the horizon."""
    g, delta, params = _declared(control), _cs_delta(kernel), _local_params(control)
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
    rate = _declared(control).rate(N)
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


def _separated(control, kernel, x, v, threshold):
    """Boolean array (B,): a proven split into two groups that never reach consensus."""
    delta = _cs_delta(kernel)
    params = _local_params(control)
    B, N, _ = x.shape
    if delta is None or delta <= 0.5 or params is None or not math.isfinite(params[1]):
        return np.zeros(B, bool)
    R = params[1]
    xc = x - x.mean(axis=1, keepdims=True)
    vc = v - v.mean(axis=1, keepdims=True)
    dirs = np.concatenate([vc, xc], axis=1)  # candidate directions e, (B, 2N, d)
    norms = np.linalg.norm(dirs, axis=-1, keepdims=True)
    dirs = np.where(norms > 0, dirs / np.where(norms > 0, norms, 1), 0.0)
    px = np.einsum("bmk,bnk->bmn", dirs, x)
    pv = np.einsum("bmk,bnk->bmn", dirs, v)
    order = np.argsort(px, axis=-1, kind="stable")
    px = np.take_along_axis(px, order, -1)
    pv = np.take_along_axis(pv, order, -1)
    gap = px[..., 1:] - px[..., :-1]                       # split after position s
    behind_max = np.maximum.accumulate(pv, axis=-1)[..., :-1]
    ahead_min = np.minimum.accumulate(pv[..., ::-1], axis=-1)[..., ::-1][..., 1:]
    c = ahead_min - behind_max
    spread_e = (pv.max(-1) - pv.min(-1))[..., None]
    tail = np.where(gap > R, _cs_tail(np.maximum(gap, 0.0), delta), np.inf)
    disc = c * c - 4.0 * spread_e * tail
    c_plus = np.where((c > 0) & (disc >= 0), 0.5 * (c + np.sqrt(np.clip(disc, 0, None))), 0.0)
    sizes = np.arange(1, N)
    lower = sizes * (N - sizes) / N**2 * c_plus**2
    return (lower > threshold).any(axis=(1, 2))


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

    if _convex(control):
        mark(diameter(v) ** 2 / 2.0 <= threshold, CONSENSUS, "diameter")
    if _monotone(control):
        mark(V <= threshold, CONSENSUS, "monotone")
    mark(certified(control, kernel, N, _X(x), V, t_left, threshold), CONSENSUS, "certified")
    if (status == UNDECIDED).any():
        open_ = status == UNDECIDED
        sep = np.zeros(B, bool)
        sep[open_] = _separated(control, kernel, x[open_], v[open_], threshold)
        mark(sep, NO_CONSENSUS, "separated")
    return status, reason


def final_label(V_T, threshold):
    """The paper's operational label at the horizon: ``V(T) <= threshold``."""
    return np.asarray(V_T) <= threshold
