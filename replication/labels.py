"""Consensus labels for sweeps, with early decisions that are proofs, not guesses.

The paper's operational label (section 6) is ``V(T) <= threshold`` (1e-5) at a
large horizon T.  Integrating every run to T is the expensive part of a
region map, so a run is labelled early when a sufficient condition already
fixes the label at T.  Each rule below is a theorem about the ODE (eq.
cuckersmale) started from the current state, which is legitimate because the
system is autonomous:

``diameter``  The velocity diameter ``D = max |v_i - v_j|`` never grows when
    every ``dv_i/dt`` is a non-negative combination of ``v_j - v_i`` (all
    controls here except :class:`~replication.controls.Perturbed`), and
    ``V <= D^2 / 2``.  So ``D^2/2 <= threshold`` gives ``V(T) <= threshold``.
``monotone``  V is non-increasing for the uncontrolled, total, leader,
    symmetrised local and weighted controls (Lemma bigv_growth with eq.
    maintrick), so ``V(t) <= threshold`` already gives the label.
``certified`` Theorem th:HaHaKimExtended (Theorem hhk when gamma = 0) from the
    current state: if ``sqrt V <= int_{sqrt X}^{s} k(sqrt(2N) r) dr`` for some
    ``s`` then ``X`` stays below ``s^2`` and ``V(T) <= V exp(-2 kappa (T - t))``
    with ``kappa = k(sqrt(2N) s)``; the run is certified when that bound is
    below the threshold.  For the true local mean the proof is only valid while
    the whole flock fits in the ball (then the control is total feedback), so
    we require ``sqrt(2N) s <= R``.  Total and leader feedback use their rates.
``separated`` Two groups A, B split by a gap ``g > R`` along a direction e, with
    the slowest of A ahead of the fastest of B by ``c > 0``.  Across the gap only
    the kernel acts; it changes ``c`` at rate at most ``a(g) D_e`` (``D_e`` the
    velocity spread along e), while ``g`` grows at rate ``>= c``.  If
    ``c^2 >= 4 D_e I(g)`` with ``I(g) = int_g^inf a``, a continuity argument gives
    ``c(t) >= c+ = (c + sqrt(c^2 - 4 D_e I(g)))/2`` forever, hence
    ``V(t) >= |A||B|/N^2 c+^2``; the run is labelled no-consensus when that is
    above the threshold.
``horizon``   Otherwise the run is integrated to T and labelled by ``V(T)``.
"""
from __future__ import annotations

import math

import numpy as np

from . import controls as C, kernels as K
from .observables import X as _X, V as _V, diameter
from .theory import _cs_tail

UNDECIDED, CONSENSUS, NO_CONSENSUS = 0, 1, 2


def _convex(control) -> bool:
    return not isinstance(control, C.Perturbed)


def _monotone(control) -> bool:
    if isinstance(control, C.Local):
        return control.form == "symmetric"
    return isinstance(control, (C.Uncontrolled, C.Total, C.Leader, C.Weighted))


def _cs_delta(kernel):
    return kernel.delta if type(kernel) is K.CuckerSmale else None


def _local_params(control):
    """(gamma, R, needs flock inside R) of the chi-family controls, or None."""
    if isinstance(control, C.Uncontrolled):
        return 0.0, 0.0, False
    if isinstance(control, C.Local):
        # the true local mean is only covered while the flock fits in the ball,
        # except for R = 0 where it vanishes (the uncontrolled model)
        return control.gamma, control.R, control.form == "mean" and control.R > 0
    return None


def certified(control, kernel, N, X, V, t_left, threshold):
    """Boolean array: Theorem HaHaKimExtended (or a decay rate) certifies ``V(T) <= threshold``."""
    X, V = np.asarray(X, float), np.asarray(V, float)
    if isinstance(control, (C.Total, C.Leader)):
        rate = control.gamma * (control.q if isinstance(control, C.Leader) else 1.0)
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
    through forces from outside the group: uncontrolled, symmetrised local (eq.
    cuckersmale_R), and the true local mean with R = 0 (whose balls are sets of
    coincident agents, each pulled to its set's mean)."""
    if isinstance(control, C.Uncontrolled):
        return True
    return isinstance(control, C.Local) and (control.form == "symmetric" or control.R == 0)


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
    sizes = np.arange(1, N)
    symmetric = _symmetric_pairs(control)
    if symmetric:
        cum = np.cumsum(pv, axis=-1)
        P = (cum[..., -1:] - cum[..., :-1]) / (N - sizes) - cum[..., :-1] / sizes
    else:
        P = spread_e
    ok = (gap > R) & (c > 0)                   # c > 0 implies P >= c > 0
    g = np.where(ok, gap, 0.0)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore", under="ignore"):
        drop = _cs_tail(g, delta)
        if math.isfinite(t_left):
            drop = drop - _cs_tail(g + spread_e * t_left, delta)
        disc = c * c - 2.0 * P * drop
        energy = ok & (disc > 0)
        lin = c - P * kernel(g) * t_left
        linear = ok & (lin > 0)
        c_T = np.maximum(np.where(energy, np.sqrt(np.where(energy, disc, 0.0)), 0.0),
                         np.where(linear, lin, 0.0))
        low = c_T
        if symmetric:
            J = np.minimum(np.where(energy, (c - c_T) / np.where(ok, P, 1.0), np.inf),
                           np.where(linear, kernel(g) * t_left, np.inf))
            low = np.maximum(low, np.where(energy | linear, P * np.exp(-J), 0.0))
    lower = sizes * (N - sizes) / N**2 * low**2
    return (ok & (lower > threshold)).any(axis=(1, 2))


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
