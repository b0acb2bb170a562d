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
    Third form, inside every ball (:func:`within_certified`, section "Inside every
    ball" below): a control declaring ``decay_within = Within(R, rate)`` is certified
    when ``D_x + sqrt(2 N V) / rate <= R``.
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

Discrete time
-------------
The declarations are theorems about the ODE; the label at T is read from the RK4 run at
step ``dt``.  A declaration is used only where one RK4 step inherits it
(:func:`rk4_inherits`).  Freeze the weights over a step: ``dv/dt = -M v`` with
``M = L_a + U``, ``L_a`` the alignment term (pair weights ``a_ij / N``: zero row sums,
off-diagonal ``<= 0``, diagonal ``<= a(0)``, eigenvalues on the deviation space in
``[0, a(0)]``) and ``U`` the control's feedback (the same sign pattern for the convex
controls, diagonal at most the declared ``Guarantees.pull``).  With
``m = pull + a(0)``, one step is ``v <- R(-dt M) v``, ``R(w) = 1 + w + w^2/2 + w^3/6 +
w^4/24`` RK4's stability polynomial.  Write ``-dt M = -dt m I + dt P`` with ``P >= 0``
entrywise; then exactly ``R(-dt M) = sum_j R^(j)(-dt m) (dt P)^j / j!``, and on
``[-1, 0]`` every derivative of R is >= 0 (``R' = 1 + w + w^2/2 + w^3/6 > 0`` for
``w > -1.596``, ``R'' > 0``, ``R''' = 1 + w``, ``R'''' = 1``; ``R > 0`` everywhere).
So for

    ``z = dt (pull + a(0)) <= Z_LABELS = 1``   (RK4's radius of absolute monotonicity)

the step matrix is entrywise >= 0 with unit row sums: every new velocity is a convex
combination of the old ones (``convex`` is inherited, and with it the diameter rule),
and for symmetric ``M`` its eigenvalues ``R(-dt lambda)``, ``dt lambda in [0, 2z]``,
lie in ``[0.27, 1]`` (``v_nonincreasing`` is inherited).  A mode of rate ``r``
(``dt r <= z``) shrinks V by ``R(-dt r)^2`` per step; ``R(-s)`` decreases on
``[0, 1.596]`` and is at most ``1/3 < R(-1) = 3/8`` on ``[1.596, 2]``, so a declared
rate ``r`` (and the rate ``kappa`` of Theorem th:HaHaKimExtended) becomes the
discrete rate ``r_dt = -ln R(-dt r) / dt`` (:func:`discrete_rate`), which the certified
rules use.  It is at least ``0.9808 r`` in this region (``-ln R(-s)/s`` falls from 1
to 0.9808 on ``(0, 1]``; it is ``1 - 5e-8`` at ``dt r = 0.05``).  Beyond ``z = 1`` no
early label is used (every run goes to the horizon); beyond RK4's real stability limit
``Z_STABLE = 2.7853`` (the real root of ``z^3 - 4 z^2 + 12 z - 24``, where
``R(-z) = 1``) the run itself grows until ``simulate`` raises.  The weights move within
a step (positions by ``dt v``), which the linearisation leaves out:
:func:`~replication.engine.audit.check_guarantees` with ``dt`` checks the full nonlinear
step at its states.  A control that declares guarantees but no ``pull`` gets no early
label (its step cannot be bounded).

Inside every ball
-----------------
A control declaring ``Guarantees.decay_within = Within(R, rate)`` has ``dV/dt <= -2 rate V``
while the position diameter ``D_x`` is at most ``R``.  SDRE-local (``SDRE(nu, R)``) is the
case in point: while ``D_x <= R`` every ball holds the whole flock, every agent solves the
centralised problem and applies its row of it, so the control *is* centralised SDRE and
``dV/dt <= -2 sqrt(a(D_x)^2 + 1/nu) V``, rate ``1/sqrt(nu)`` for any kernel (``sdre.py``).
The rate holds only while the flock stays inside, which this section proves from the
current state.

Continuous time.  With ``w_i = v_i - vbar``, ``|w_i - w_j|^2 <= 2 |w_i|^2 + 2 |w_j|^2 <=
2 sum_k |w_k|^2 = 2 N V``: the velocity diameter is at most ``sqrt(2 N V)`` (equality for
two agents), and every distance ``r_ij`` grows at most at that speed.  (The velocity
diameter itself is not a Lyapunov function here: SDRE is not convex, it may grow; V is.)
While ``D_x <= R``, ``sqrt V(t) <= sqrt V e^{-rate (t - t0)}``, so
``D_x(t) <= D_x + sqrt(2 N V) (1 - e^{-rate (t - t0)}) / rate < D_x + sqrt(2 N V) / rate``.
If ``D_x + sqrt(2 N V) / rate <= R`` there is no first time at which ``D_x`` exceeds
``R`` (up to it the bound holds, and it is below ``R``): the flock stays inside every ball
for ever, and ``V(T) <= V exp(-2 rate t_left)``.

Discrete time.  Freeze the weights over a step, as above.  While every stage of a step
is inside every ball the control is the centralised one, ``dv/dt = -M v`` with ``M``
symmetric on the deviation space (SDRE: ``M = sqrt(L^2 + Pi/nu)``; the true local mean:
``L + gamma Pi``), eigenvalues ``m`` in ``[rate, 2 z / dt]`` (SDRE's are at most
``sqrt(a(0)^2 + 1/nu) <= z / dt``).  One RK4 step of the pair ``(x, v)`` is then exactly

    ``v <- R(-dt M) v``,   ``x <- x + dt Q(-dt M) v``,   ``Q(w) = (R(w) - 1)/w = 1 + w/2 + w^2/6 + w^3/24``

(the position update ``(v1 + 2 v2 + 2 v3 + v4) dt/6`` of the stage velocities
``v1 = v``, ``v2 = (1 - dt M/2) v``, ``v3 = (1 - dt M/2 + dt^2 M^2/4) v``,
``v4 = (1 - dt M + dt^2 M^2/2 - dt^3 M^3/4) v``).  ``Q' = 1/2 + w/3 + w^2/8 > 0``
(negative discriminant), and ``R(-s) < 1`` on ``(0, Z_STABLE)``, so ``Q(-s)`` decreases
from 1 and stays positive there.  The rule requires ``dt rate <= 1`` (the gate does not
imply it: ``lambda_min(M) <= N/(N-1) min_i M_ii``, up to ``2 z / dt``), and with
``rho = R(-dt rate)``
(:func:`rk4_factor`; ``R(-dt m) <= rho`` for every ``m``, as in the section above):

    ``V_{n+1} <= rho^2 V_n``,   every pair moves by at most ``dt Q(-dt rate) sqrt(2 N V_n)``

(``|(e_i - e_j)^T Q(-dt M) w| <= sqrt(2) max_m Q(-dt m) |w|``, ``|w|^2 = N V``;
:func:`rk4_drift`).  The geometric series sums exactly to the continuous bound, since
``dt Q(-dt rate) / (1 - rho) = 1 / rate``:

    ``D_x(n) <= D_x(0) + sqrt(2 N V_0) (1 - rho^n) / rate``.

The stages sit at ``x + c dt v_s``, ``c <= 1``, with stage-velocity factors ``1 - s/2``,
``1 - s/2 + s^2/4``, ``1 - s + s^2/2 - s^3/4`` of modulus at most 1 on ``[0, 2]``, so
every stage of step n lies within ``D_x(n) + dt sqrt(2 N V_n) <= D_x(0) + sqrt(2 N V_0)
(1/rate - rho^n (1/rate - dt)) <= D_x(0) + sqrt(2 N V_0) / rate`` (``dt rate <= 1``).
By induction on the steps, ``D_x + sqrt(2 N V) / rate <= R`` keeps every stage of every
later step inside every ball, and ``V(T) <= V rho^(2 t_left/dt) = V exp(-2 r_dt t_left)``
with the discrete rate of :func:`discrete_rate`: the same condition as in continuous
time and no slack for frozen weights.  The weights move within a step; ``check_guarantees``
with ``dt`` takes one RK4 step from states with ``D_x + dt sqrt(2 N V) <= R`` and checks
both per-step bounds.  ``R`` carries a relative margin of 1e-12 against the round-off of
the balls' test ``r_ij^2 <= R^2``.

No no-consensus rule reads ``decay_within``: the ``separated`` rule bounds the slowest
agent of the leading group, which needs convex forces inside each group, and SDRE-local
is not convex (its inner forces can slow that agent down).
"""
from __future__ import annotations

import math

import numpy as np

from . import portable
from .controls import Guarantees
from .observables import CHUNK_ELEMENTS, X as _X, V as _V, diameter
from .kernels import cs_tail as _cs_tail

UNDECIDED, CONSENSUS, NO_CONSENSUS = 0, 1, 2
#: runs of at least this many agents first try the linear-time shortcuts of
#: :func:`_diameter` and :func:`_connected_at` (the same labels, bit for bit)
PRUNE_AGENTS = 256


#: RK4's radius of absolute monotonicity: early labels need dt (pull + a(0)) <= this
Z_LABELS = 1.0
#: RK4's real stability limit, the real root of z^3 - 4 z^2 + 12 z - 24 (R(-z) = 1)
Z_STABLE = 2.785293563405282


def rk4_factor(z):
    """``R(-z)``: the factor by which one RK4 step of size ``dt`` multiplies a mode of
    ``y' = -(z / dt) y``."""
    z = np.asarray(z, float)
    z2 = z * z  # products, not numpy's power, which differs by CPU
    return 1.0 - z + z2 / 2.0 - z2 * z / 6.0 + z2 * z2 / 24.0


def rk4_drift(z):
    """``Q(-z) = (1 - R(-z)) / z``: one RK4 step of ``x' = v``, ``v' = -(z / dt) v`` moves
    ``x`` by ``dt Q(-z) v`` (section "Inside every ball")."""
    z = np.asarray(z, float)
    return 1.0 - z / 2.0 + z * z / 6.0 - z * z * z / 24.0


def step_z(control, kernel, dt) -> float:
    """``dt (pull + a(0))``, the largest diagonal of ``dt M`` of the module docstring
    (inf when the control declares no ``pull``)."""
    pull = Guarantees.of(control).pull
    if pull is None:
        return math.inf
    return float(dt) * (float(pull) + float(kernel(np.array(0.0))))


def rk4_inherits(control, kernel, dt) -> bool:
    """Whether one RK4 step of size ``dt`` inherits the control's declared guarantees
    (``step_z <= Z_LABELS``, module docstring); where not, no early label is used."""
    return step_z(control, kernel, dt) <= Z_LABELS


def discrete_rate(rate, dt):
    """The decay rate of V along RK4 steps of size ``dt`` for a mode of rate ``rate``:
    ``-ln R(-dt rate) / dt`` (module docstring; meant for ``dt rate <= 1``)."""
    with np.errstate(divide="ignore"):
        return -portable.log(rk4_factor(float(dt) * np.asarray(rate, float))) / float(dt)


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


def early_rules(control, kernel, dt=None) -> tuple:
    """Names of the early rules of :func:`decide` that can fire for this control and
    kernel, from their declarations, at step ``dt`` (none where RK4 does not inherit
    them, :func:`rk4_inherits`; ``dt=None``: from the declarations alone); empty means
    every run goes to the horizon."""
    g, delta, params = Guarantees.of(control), _cs_delta(kernel), _local_params(control)
    if dt is not None and not rk4_inherits(control, kernel, dt):
        return ()
    rules = []
    if g.convex:
        rules.append("diameter")
    if g.v_nonincreasing:
        rules.append("monotone")
    if g.decay_rate is not None or g.decay_within is not None or \
            (delta is not None and params is not None):
        rules.append("certified")
    if delta is not None and delta > 0.5 and params is not None and math.isfinite(params[1]):
        rules.append("separated")
    return tuple(rules)


def certified(control, kernel, N, X, V, t_left, threshold, *, dt):
    """Boolean array: Theorem HaHaKimExtended (or a decay rate) certifies ``V(T) <= threshold``
    along RK4 steps of size ``dt``, at the discrete rates of the module docstring."""
    X, V = np.asarray(X, float), np.asarray(V, float)
    if not rk4_inherits(control, kernel, dt):
        return np.zeros(X.shape, bool)
    rate = Guarantees.of(control).rate(N)
    if rate is not None:
        return V * portable.exp(-2.0 * discrete_rate(rate, dt) * t_left) <= threshold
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
    # bisection in u = c s / (1 + c s) maps [s0, inf) to a bounded interval, in + - * /
    # alone (numpy's arctan and tan differ by CPU)
    lo = c * s0 / (1.0 + c * s0)
    hi = np.ones_like(lo)
    with np.errstate(divide="ignore"):   # mid = 1 maps to s = inf
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = F(mid / (1.0 - mid) / c) < target
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        s_bar = hi / (1.0 - hi) / c
    ok = (F(s_bar) >= target) & (hi < 1.0 - 1e-12)
    r_bar = c * s_bar
    kappa = discrete_rate(kernel(r_bar) + gamma * (r_bar <= R), dt)
    if inside:
        ok &= r_bar <= R
    with np.errstate(under="ignore"):
        return ok & (V * portable.exp(-2.0 * kappa * t_left) <= threshold)


def within_certified(control, kernel, N, Dx, V, t_left, threshold, *, dt):
    """Boolean array: the flock provably stays inside every ball of the control's
    ``decay_within = Within(R, rate)`` and ``V(T) <= threshold`` along RK4 steps of size
    ``dt`` (module docstring, "Inside every ball"): ``D_x + sqrt(2 N V) / rate <= R`` and
    ``V R(-dt rate)^(2 t_left / dt) <= threshold``.  ``Dx``: position diameters."""
    Dx, V = np.broadcast_arrays(np.asarray(Dx, float), np.asarray(V, float))
    within = Guarantees.of(control).decay_within
    if within is None or not rk4_inherits(control, kernel, dt):
        return np.zeros(Dx.shape, bool)
    R, rate = float(within.R), float(within.rate)
    if not float(dt) * rate <= Z_LABELS:   # beyond it RK4's factor need not fall with the rate
        return np.zeros(Dx.shape, bool)
    with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
        stays = Dx + np.sqrt(2.0 * N * V) / rate <= R * (1.0 - 1e-12)
        steps = round(float(t_left) / float(dt))   # the steps the run has left
        bound = V * portable.exp(2.0 * steps * portable.log(float(rk4_factor(float(dt) * rate))))
    return stays & (bound <= threshold)


def _symmetric_pairs(control) -> bool:
    """Pair forces are antisymmetric (``w_ij = w_ji``), so a group's mean velocity moves only
    through forces from outside the group (``Guarantees.symmetric_pairs``)."""
    return Guarantees.of(control).symmetric_pairs


def _flock_certified(control, kernel, Dx, Dv, t_left, threshold, dt):
    """Boolean array: the diameter form of Theorem th:HaHaKimExtended certifies ``V(T) <= threshold``.

    ``Dx``, ``Dv``: position and velocity diameters (B,).  With ``k = a + gamma chi_[0,R]``,
    ``Dv' <= -k(Dx) Dv`` (the extreme pair along ``v_i - v_j`` is pulled together by every
    agent, at least at rate ``a(Dx)``, plus ``gamma`` while the flock fits in the ball,
    where both local controls are total feedback) and ``Dx' <= Dv``, so
    ``Dv + int_{Dx(0)}^{Dx} k`` never grows: ``Dx`` stays below ``r*`` with
    ``int_{Dx(0)}^{r*} k = Dv(0)`` and ``V(T) <= Dv(T)^2/2 <= Dv^2 exp(-2 k(r*) t_left)/2``.
    We test this for the largest ``r`` whose rate ``k(r)`` is still enough along RK4
    steps of size ``dt``: every rate here is at most ``pull + a(0) = z / dt``, and the
    discrete rate ``k q(dt k)`` (``q(s) = -ln R(-s) / s``, decreasing) is at least
    ``k q(z)``, so a continuous rate of ``need / q(z)`` suffices.
    """
    delta = _cs_delta(kernel)
    params = _local_params(control)
    if delta is None or params is None or not _convex(control) or t_left <= 0 \
            or not rk4_inherits(control, kernel, dt):
        return np.zeros(np.shape(Dv), bool)
    gamma, R, _ = params
    z = step_z(control, kernel, dt)
    q = float(discrete_rate(z / dt, dt)) / (z / dt) if z > 0 else 1.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        need = portable.log(Dv * Dv / (2.0 * threshold)) / (2.0 * t_left) / q  # rate that suffices

        def a_inv(kappa):  # largest r with a(r) >= kappa (-inf: none)
            r2 = np.where(kappa > 0, portable.power(kappa, -1.0 / delta) - 1.0, np.inf)
            return np.where(kappa > 1, -np.inf, np.sqrt(np.maximum(r2, 0.0)))

        r_max = a_inv(need)
        if gamma > 0 and R > 0:
            r_max = np.maximum(r_max, np.minimum(R, a_inv(need - gamma)))
        r = np.where(r_max >= Dx, r_max, Dx)
        gain = gamma * np.clip(np.minimum(r, R) - Dx, 0.0, None) if gamma > 0 else 0.0
        G = _cs_tail(Dx, delta) - _cs_tail(r, delta) + gain     # int_{Dx}^{r} k
        return (r_max >= Dx) & (G >= Dv)


def _separated(control, kernel, x, v, threshold, t_left=math.inf, prune=True):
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
    if prune and N >= PRUNE_AGENTS:   # only runs split by a gap wider than R can be hit
        split = np.array([not _connected_at(x[b], R) for b in range(B)], bool)
        hit = np.zeros(B, bool)
        if split.any():
            hit[split] = _separated(control, kernel, x[split], v[split], threshold, t_left,
                                    prune=False)
        return hit
    xc = x - x.mean(axis=1, keepdims=True)
    vc = v - v.mean(axis=1, keepdims=True)
    dirs = np.concatenate([vc, xc], axis=1)  # candidate directions e, (B, 2N, d)
    norms = np.sqrt((dirs * dirs).sum(axis=-1, keepdims=True))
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
            low = np.maximum(low, np.where(energy | linear, P * portable.exp(-J), 0.0))
    lower = size * (N - size) / N**2 * low**2
    return row[lower > threshold]


def _diameter(a):
    """:func:`observables.diameter`, the same bits, in O(N) for most states of many
    agents: the full pairwise scan runs only on the agents that can end the widest pair
    (:func:`_diameter_candidates`), and the widest computed pair is among them."""
    a = np.asarray(a, dtype=float)
    lead, (N, d) = a.shape[:-2], a.shape[-2:]
    if N < PRUNE_AGENTS:
        return diameter(a)
    flat = a.reshape((-1, N, d))
    return np.array([diameter(_diameter_candidates(run)) for run in flat]).reshape(lead)


def _diameter_candidates(a):
    """The rows of ``a`` (N, d) that can end the widest pair.  With ``c`` the centre of
    the bounding box, ``rho_i = |a_i - c|`` and ``L`` the length of one pair,
    ``|a_i - a_j| <= rho_i + rho_j <= rho_i + max rho``, so both ends of a pair at least
    ``L`` long have ``rho >= L - max rho`` (less a margin far above round-off)."""
    c = 0.5 * (a.min(axis=0) + a.max(axis=0))
    rho = np.sqrt(((a - c) ** 2).sum(axis=-1))
    far = a[int(np.argmax(rho))]
    L = float(np.sqrt(((a - far) ** 2).sum(axis=-1)).max())
    top = float(rho.max())
    return a[rho >= L - top - 1e-9 * (L + top)]


def _connected_at(x, R) -> bool:
    """Whether every split of the agents ``x`` (N, d) along every direction leaves a gap
    of at most ``R`` (then :func:`_separated` finds nothing), shown in O(N log N):
    cells of side ``s = R' / sqrt(d + 3)`` (``R'`` = R less a round-off margin) put two
    agents of one cell, or of two cells sharing a face, less than ``R'`` apart, so when
    the occupied cells are face-connected the agents are linked by steps shorter than
    ``R'`` and no slab wider than that separates them.  False when not shown."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    N, d = x.shape
    side = (R - 1e-12 * (float(np.abs(x).max()) + R)) / math.sqrt(d + 3)
    lo = x.min(axis=0)
    if not side > 0 or float(((x.max(axis=0) - lo) / side).max()) > 2**19:
        return False   # no margin, or too many cells to number in int64
    cells = np.floor((x - lo) / side).astype(np.int64)
    dims = cells.max(axis=0) + 2
    strides = np.concatenate([[1], np.cumprod(dims[:-1])])
    keys = np.unique((cells * strides).sum(axis=1))
    rows, cols = [], []
    for stride in strides:            # the neighbour one cell up along each axis
        at = np.minimum(np.searchsorted(keys, keys + stride), keys.size - 1)
        there = keys[at] == keys + stride
        rows.append(np.nonzero(there)[0])
        cols.append(at[there])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(keys.size, keys.size))
    return connected_components(graph, directed=False)[0] == 1


def decide(control, kernel, x, v, t_left, threshold, *, dt):
    """Label what can be decided now: returns (status, reason) arrays of shape (B,).

    ``status`` is ``UNDECIDED``, ``CONSENSUS`` or ``NO_CONSENSUS``; ``reason`` names
    the rule of the module docstring.  ``t_left = T - t`` (time units); ``dt``: the RK4
    step of the run (nothing is decided where RK4 does not inherit the declarations,
    :func:`rk4_inherits`).
    """
    x, v = np.asarray(x, float), np.asarray(v, float)
    B, N, _ = x.shape
    status = np.full(B, UNDECIDED)
    reason = np.full(B, "", dtype=object)
    if not rk4_inherits(control, kernel, dt):
        return status, reason
    V = _V(v)

    def mark(mask, value, why):
        new = mask & (status == UNDECIDED)
        status[new] = value
        reason[new] = why

    Dv = _diameter(v)
    if _convex(control):
        mark(Dv ** 2 / 2.0 <= threshold, CONSENSUS, "diameter")
    if _monotone(control):
        mark(V <= threshold, CONSENSUS, "monotone")
    mark(certified(control, kernel, N, _X(x), V, t_left, threshold, dt=dt), CONSENSUS,
         "certified")
    open_ = status == UNDECIDED
    if open_.any():
        Dx = _diameter(x[open_])
        flock = np.zeros(B, bool)
        flock[open_] = _flock_certified(control, kernel, Dx, Dv[open_], t_left, threshold, dt) \
            | within_certified(control, kernel, N, Dx, V[open_], t_left, threshold, dt=dt)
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
