"""Feedback controls ``u_i`` of the controlled Cucker-Smale model, eq. (cuckersmale).

A control is a frozen dataclass deriving from :class:`Control`, defined once by
up to two numba-compiled hooks that the integrator inlines (``_rk4.py``):

``weight(r2, p) -> w_ij``  optional pair weight of the squared distance; the
    integrator accumulates ``W_i = sum_j w_ij (v_j - v_i)`` and
    ``cnt_i = sum_j w_ij`` (self included) in its loop over pairs, p =
    ``self.weight_params()``;
``apply(x, v, W, cnt, acc, p)``  adds ``u_i`` to ``acc``; all arrays are
    component-major, ``x[k, i]`` is component k of agent i, p = ``self.params()``;
    with ``reads_kernel = True`` (and no weight), ``W[i, j] = a(r_ij)`` is the run's
    kernel matrix and ``cnt`` its row sums (and ``u(x, v, r, a)`` gets ``kernel(r)``).

and by what it guarantees, :class:`Guarantees`, declared next to the equation:
the early labels of ``labels.py``, the property tests and the docs read it.

``control.u(x, v, r)`` is the numpy form, ``x, v`` of shape ``(B, N, d)``,
``r`` the pairwise distances ``(B, N, N)``, returning ``u`` ``(B, N, d)``.  The
built-ins override it with the paper's formula, the specification the compiled
hooks are tested against; for other controls it runs the hooks' Python source.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Callable, NamedTuple, Optional

import numpy as np
from numba import njit

from . import params as _params, portable, validate as _validate
from .cache import NUMBA_CACHES
from .psi import PsiEps, PsiRTheta  # noqa: F401 - the Weighted control's families, public here

_JIT = dict(cache=NUMBA_CACHES)


class ChiBall(NamedTuple):
    """Theorem th:HaHaKimExtended with ``psi = chi_[0,R]`` and gain ``gamma`` covers the
    control; ``needs_inside``: only while the whole flock fits in the ball (the true
    local mean, which is total feedback there)."""

    gamma: float
    R: float
    needs_inside: bool


class Within(NamedTuple):
    """A decay rate that holds only while the flock fits in a ball: whenever the position
    diameter ``D_x = max |x_i - x_j|`` is at most ``R`` (length), ``dV/dt <= -2 rate V``
    (``rate``: 1/time).  For a local control that is its centralised form when every
    ball holds the whole flock (SDRE-local, the true local mean); the ``certified``
    label adds a bound on the diameter's future growth (``labels.py``, "Inside every ball")."""

    R: float
    rate: float


@dataclass(frozen=True)
class Guarantees:
    """What a control provably guarantees for eq. (cuckersmale) with any positive
    non-increasing kernel.  Every field defaults to "nothing claimed".

    convex          every ``u_i`` is a non-negative combination of ``v_j - v_i``, so the
                    velocity diameter ``max |v_i - v_j|`` never grows;
    v_nonincreasing V(t) never increases (Lemma bigv_growth);
    mean_conserved  ``sum_i u_i = 0``: vbar is constant;
    decay_rate      ``V(t) <= V(s) exp(-2 rate (t - s))`` (1/time), a number or a
                    function of N;
    chi_ball        the :class:`~replication.engine.controls.ChiBall` of Theorem th:HaHaKimExtended that certifies it;
    decay_within    a :class:`~replication.engine.controls.Within`: a decay rate that holds
                    while the position diameter is at most its ``R``;
    symmetric_pairs ``u_i = sum_j w_ij (v_j - v_i)`` with ``w_ij = w_ji``: the pair forces
                    cancel inside any group, so a group's mean velocity moves only through
                    forces from outside it (used by the ``separated`` label);
    pull            the largest rate (1/time) at which the control pulls one agent's
                    velocity, ``max_i -d u_i / d v_i`` (the diagonal of its velocity
                    Jacobian).  The early labels use the other declarations only at steps
                    ``dt`` with ``dt (pull + a(0)) <= 1``, where one RK4 step inherits them
                    (``labels.py``, "Discrete time"); a control declaring no pull gets no
                    early label.
    """

    convex: bool = False
    v_nonincreasing: bool = False
    mean_conserved: bool = False
    decay_rate: Optional[float | Callable[[int], float]] = None
    chi_ball: Optional[ChiBall] = None
    decay_within: Optional[Within] = None
    symmetric_pairs: bool = False
    pull: Optional[float] = None

    def __post_init__(self):  # a NaN or negative claim would pass every audit comparison
        ball = self.chi_ball or (0.0, 0.0)
        for name, value in (("decay_rate", self.decay_rate), ("pull", self.pull),
                            ("chi_ball.gamma", ball[0]), ("chi_ball.R", ball[1])):
            if value is not None and not callable(value):
                _validate.number(f"Guarantees.{name}", value, low=0.0, allow_inf="R" in name)

    def rate(self, N: int) -> Optional[float]:
        """The declared decay rate for N agents (checked like the fields), or None."""
        r = self.decay_rate
        return _validate.number(f"Guarantees.decay_rate({N})", r(N), low=0.0) \
            if callable(r) else r

    def claims(self) -> bool:
        """Whether anything at all is declared."""
        return self != Guarantees()

    @staticmethod
    def of(control) -> "Guarantees":
        """What ``control`` declares; nothing for a control without ``guarantees``."""
        return getattr(control, "guarantees", None) or Guarantees()


def _describe(obj) -> dict:
    out = {"name": type(obj).__name__}
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, (int, float, str)) or value is None:
            out[f.name] = value
        elif hasattr(value, "describe"):
            out[f.name] = value.describe()
        else:
            out[f.name] = getattr(value, "__name__", type(value).__name__)
    return out


class Control:
    """Base of every control: subclasses are frozen dataclasses that set ``apply``
    and/or ``weight`` (compiled hooks, see the module docstring) and ``guarantees``."""

    weight = None
    apply = None
    reads_kernel = False
    guarantees = Guarantees()

    def __new__(cls, *args, **kwargs):
        # checked when an instance is made: @dataclass decorates the class after it is made
        _params.require_dataclass(cls, "replication.controls.Control")
        return super().__new__(cls)

    def params(self) -> tuple:
        """The parameters ``p`` passed to ``apply``, read by name (``p.gamma``): the
        numeric fields as a NamedTuple (:func:`replication.engine.params.of`)."""
        return _params.of(self)

    def weight_params(self) -> tuple:
        """The parameters passed to ``weight`` (default: ``params()``)."""
        return self.params()

    def run_params(self, kernel) -> tuple:
        """The parameters ``apply`` receives in a run with ``kernel`` (default:
        ``params()``; a control that reads the kernel may add facts about it, as
        ``SDRE`` adds ``Kernel.positive_definite``)."""
        return self.params()

    def check_agents(self, N: int) -> None:
        """Raise ``ValueError`` if this control cannot act on ``N`` agents (default: any N)."""

    @property
    def compiled(self) -> bool:
        """True when the integrator can run this control compiled."""
        from .hooks import hook
        return hook(self, "apply") is not None or hook(self, "weight") is not None

    def u(self, x, v, r, a=None):
        """``u`` from the hooks' Python source, run by run (``a = kernel(r)``: reads_kernel)."""
        from .hooks import hook
        weight, apply = hook(self, "weight"), hook(self, "apply")
        if apply is None and weight is None:
            raise NotImplementedError(f"{type(self).__name__} defines neither u nor the "
                                      "compiled hooks apply/weight")
        if self.reads_kernel and a is None:
            raise ValueError(f"{type(self).__name__} reads the kernel: model.control_term")
        out = np.zeros_like(v)
        p, wp = self.params(), self.weight_params()
        for b in range(v.shape[0]):
            xt, vt = np.ascontiguousarray(x[b].T), np.ascontiguousarray(v[b].T)
            W, cnt, acc = np.zeros_like(vt), np.zeros(vt.shape[1]), np.zeros_like(vt)
            if self.reads_kernel:
                W, cnt = np.ascontiguousarray(a[b], dtype=float), a[b].sum(axis=1)
            elif weight is not None:
                w = np.vectorize(lambda s: weight.py_func(s * s, wp), otypes=[float])(r[b])
                cnt = w.sum(axis=1)
                W = (np.einsum("ij,jk->ik", w, v[b]) - cnt[:, None] * v[b]).T.copy()  # no BLAS
            if apply is not None:
                apply.py_func(xt, vt, W, cnt, acc, p)
            out[b] = acc.T
        return out

    def describe(self) -> dict:
        return _describe(self)


#: controls in their own module, ``controls.NAME``; no other control's key reads their code
ELSEWHERE = {"SDRE": "sdre", "PairwiseLocal": "pairwise"}


def __getattr__(name):
    if name not in ELSEWHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(__import__(f"{__package__}.{ELSEWHERE[name]}", fromlist=[name]), name)


@njit(**_JIT)
def _no_weight(r2, p):
    return 0.0


@njit(**_JIT)
def _no_apply(x, v, W, cnt, acc, p):
    pass


@njit(**_JIT)
def _mean_velocity(v, k):
    s = 0.0
    for j in range(v.shape[1]):
        s += v[k, j]
    return s / v.shape[1]


@dataclass(frozen=True)
class Uncontrolled(Control):
    """``u_i = 0``: the plain Cucker-Smale model, eq. (cuckersmale) with u = 0.

    Guarantees: convex, V non-increasing and vbar conserved (Lemma bigv_growth),
    Theorem hhk = th:HaHaKimExtended with gamma = 0.
    """

    guarantees = Guarantees(convex=True, v_nonincreasing=True, mean_conserved=True,
                            chi_ball=ChiBall(0.0, 0.0, False), symmetric_pairs=True, pull=0.0)
    apply = _no_apply

    def u(self, x, v, r):
        return np.zeros_like(v)


@njit(**_JIT)
def _total_apply(x, v, W, cnt, acc, p):
    gamma = p.gamma
    for k in range(v.shape[0]):
        vbar = _mean_velocity(v, k)
        for i in range(v.shape[1]):
            acc[k, i] += gamma * (vbar - v[k, i])


@dataclass(frozen=True)
class Total(Control):
    """Total (centralised) feedback ``u_i = gamma (vbar - v_i)``, eq. (cuckersmale_uniform).

    ``gamma >= 0`` is a rate (1/time).  Guarantees: convex, vbar conserved, V decays
    at least like ``exp(-2 gamma t)``.
    """

    gamma: float = 1.0
    apply = _total_apply

    def __post_init__(self):
        object.__setattr__(self, "gamma", _validate.number("gamma", self.gamma, low=0.0))

    @property
    def guarantees(self):
        return Guarantees(convex=True, v_nonincreasing=True, mean_conserved=True,
                          decay_rate=self.gamma, pull=self.gamma)

    def u(self, x, v, r):
        return self.gamma * (v.mean(axis=-2, keepdims=True) - v)


@njit(**_JIT)
def _leader_apply(x, v, W, cnt, acc, p):
    gain, lead = p.gamma * p.q, p.leader
    for k in range(v.shape[0]):
        for i in range(v.shape[1]):
            acc[k, i] += gain * (v[k, lead] - v[k, i])


@dataclass(frozen=True)
class Leader(Control):
    """Leader feedback of section 6: ``u_i = -gamma (v_i - mean_i)`` with
    ``mean_i = (1 - q) v_i + q v_leader``, i.e. ``u_i = gamma q (v_leader - v_i)``.

    ``0 < q <= 1`` is the leader's weight (the paper's section 6 q, which is
    1/q of section 4, see NOTES).  Guarantees: convex, V(t) <= V0 exp(-2 gamma q t);
    vbar is not conserved, d vbar/dt = gamma q (v_leader - vbar).
    """

    q: float
    gamma: float = 1.0
    leader: int = 0
    apply = _leader_apply

    def __post_init__(self):
        object.__setattr__(self, "q", _validate.number("q", self.q, low=0.0, high=1.0,
                                                        low_open=True))
        object.__setattr__(self, "gamma", _validate.number("gamma", self.gamma, low=0.0))
        object.__setattr__(self, "leader", _validate.integer("leader", self.leader, low=0))

    @property
    def guarantees(self):
        return Guarantees(convex=True, v_nonincreasing=True, decay_rate=self.gamma * self.q,
                          pull=self.gamma * self.q)

    def check_agents(self, N: int) -> None:
        if self.leader >= N:
            raise ValueError(f"leader must be in [0, N-1] = [0, {N - 1}], got {self.leader}")

    def u(self, x, v, r):
        self.check_agents(v.shape[-2])
        return self.gamma * self.q * (v[..., self.leader:self.leader + 1, :] - v)


@njit(**_JIT)
def _omega(r2, p):
    return (1.0 + r2) ** (-p.eps)


@njit(**_JIT)
def _perturbed_apply(x, v, W, cnt, acc, p):
    alpha, beta = p.alpha, p.beta
    N = v.shape[1]
    for k in range(v.shape[0]):
        vbar = _mean_velocity(v, k)
        for i in range(N):
            # Delta_i = (N / sum_j w_ij) sum_j w_ij (v_j - vbar), with
            # sum_j w_ij (v_j - vbar) = W_i + cnt_i (v_i - vbar)
            pert = N * (W[k, i] + cnt[i] * (v[k, i] - vbar)) / cnt[i]
            acc[k, i] += alpha * (vbar - v[k, i]) - beta * pert


@dataclass(frozen=True)
class Perturbed(Control):
    """Total feedback under structured perturbation, section 6:
    ``u_i = -alpha (v_i - vbar) - beta Delta_i``.

    The structured perturbation is ``Delta_i = (1/eta_i) sum_j omega_ij (v_j - vbar)``
    with ``omega_ij = 1/(1 + r_ij^2)^eps`` and ``eta_i = (1/N) sum_j omega_ij``.
    A user may pass a numpy ``delta_fn(x, v) -> Delta`` (shape ``(B, N, d)``) instead;
    such runs use the numpy integrator.  Note the sign: section 6 subtracts
    ``beta Delta_i`` whereas eq. (cuckersmale_perturbed) adds it (NOTES).
    Guarantees: none that the early labels use (the weights are not symmetric and
    the perturbation is not a convex combination); Theorem suff_cond_consensus
    gives a rate only under its smallness condition.
    """

    alpha: float
    beta: float = 10.0
    eps: float = 1e-5
    delta_fn: Optional[Callable] = None

    def __post_init__(self):
        for name in ("alpha", "beta", "eps"):
            object.__setattr__(self, name, _validate.number(name, getattr(self, name), low=0.0))
        if self.delta_fn is not None and not callable(self.delta_fn):
            raise ValueError(f"delta_fn must be callable or None, got {self.delta_fn!r}")

    @property
    def weight(self):
        return _omega if self.delta_fn is None else None

    @property
    def apply(self):
        return _perturbed_apply if self.delta_fn is None else None

    def perturbation(self, x, v, r):
        """Delta_i of section 6 (or of ``delta_fn``), shape ``(B, N, d)``."""
        if self.delta_fn is not None:
            delta = np.asarray(self.delta_fn(x, v), dtype=float)
            if delta.shape != v.shape:
                raise ValueError(f"delta_fn must return an array of shape (B, N, d) = "
                                 f"{v.shape}, like v; got shape {delta.shape}")
            return delta
        # numpy's power takes another code path (SVML) on AVX-512 CPUs; this one is
        # the same bits everywhere (optimal.realised starts optima from it)
        omega = portable.exp(-self.eps * portable.log(1.0 + r * r))
        eta = omega.mean(axis=-1)
        vperp = v - v.mean(axis=-2, keepdims=True)
        return np.einsum("...ij,...jk->...ik", omega, vperp) / eta[..., None]

    def u(self, x, v, r):
        vbar = v.mean(axis=-2, keepdims=True)
        return -self.alpha * (v - vbar) - self.beta * self.perturbation(x, v, r)


@njit(**_JIT)
def _ball(r2, p):
    return 1.0 if r2 <= p.R2 else 0.0


@njit(**_JIT)
def _local_mean_apply(x, v, W, cnt, acc, p):
    gamma = p.gamma
    for k in range(v.shape[0]):
        for i in range(v.shape[1]):
            acc[k, i] += gamma * W[k, i] / cnt[i]


@njit(**_JIT)
def _symmetrised_apply(x, v, W, cnt, acc, p):
    gamma = p.gamma
    eta = 0.0
    for i in range(v.shape[1]):
        eta = max(eta, cnt[i])
    for k in range(v.shape[0]):
        for i in range(v.shape[1]):
            acc[k, i] += gamma * W[k, i] / eta


@dataclass(frozen=True)
class Local(Control):
    """Local feedback of radius ``R`` (length units), section 5.

    ``form="mean"``: the true local mean of eq. (truncated_perturbation),
    ``u_i = gamma (vbar_i - v_i)``, ``vbar_i`` the mean velocity over
    ``Lambda_R(i) = {j : r_ij <= R}`` (self included).  This is what the
    paper's figures simulate; it does not conserve vbar for N > 2.
    Guarantees: convex; Theorem th:HaHaKimExtended only while the flock fits in
    the ball (there it is total feedback).

    ``form="symmetric"``: the symmetrised control of eq. (cuckersmale_R) /
    (derivationR), ``u_i = (gamma/eta_R) sum_j chi_[0,R](r_ij) (v_j - v_i)`` with
    ``eta_R = max_i #Lambda_R(i)`` (eq. normalizingR).  Guarantees: convex, V
    non-increasing, vbar conserved, Theorem th:HaHaKimExtended.

    ``R = 0`` reduces to :class:`Uncontrolled`, ``R = inf`` to :class:`Total`.
    """

    R: float
    gamma: float = 1.0
    form: str = "mean"

    def __post_init__(self):
        object.__setattr__(self, "R", _validate.number("R", self.R, low=0.0, allow_inf=True))
        object.__setattr__(self, "gamma", _validate.number("gamma", self.gamma, low=0.0))
        if self.form not in ("mean", "symmetric"):
            raise ValueError(f"form must be 'mean' or 'symmetric', got {self.form!r}")

    weight = _ball

    @property
    def apply(self):
        return _local_mean_apply if self.form == "mean" else _symmetrised_apply

    @property
    def guarantees(self):
        if self.form == "symmetric":
            return Guarantees(convex=True, v_nonincreasing=True, mean_conserved=True,
                              chi_ball=ChiBall(self.gamma, self.R, False), symmetric_pairs=True,
                              pull=self.gamma)
        # R = 0 is the uncontrolled model, covered without the ball condition; its balls
        # are sets of coincident agents, each pulled to its set's mean (symmetric pairs)
        return Guarantees(convex=True, chi_ball=ChiBall(self.gamma, self.R, self.R > 0),
                          symmetric_pairs=self.R == 0, pull=self.gamma)

    def weight_params(self):
        return _params.named(R2=self.R * self.R if math.isfinite(self.R) else math.inf)

    def u(self, x, v, r):
        chi = (r <= self.R).astype(float)
        if self.form == "mean":
            local_mean = np.einsum("...ij,...jk->...ik", chi, v) / chi.sum(axis=-1)[..., None]
            return self.gamma * (local_mean - v)
        return _symmetrised(chi, v, self.gamma)


def _symmetrised(w, v, gamma):
    """``(gamma/eta) sum_j w_ij (v_j - v_i)`` with ``eta = max_i sum_k w_ik``."""
    eta = w.sum(axis=-1).max(axis=-1)[..., None, None]
    pulled = np.einsum("...ij,...jk->...ik", w, v) - w.sum(axis=-1)[..., None] * v
    return gamma * pulled / eta


@njit(**_JIT)
def _farthest_apply(x, v, W, cnt, acc, p):
    gamma = p.gamma
    D, N = v.shape
    vbar = np.empty(D)
    for k in range(D):
        vbar[k] = _mean_velocity(v, k)
    far, best = 0, -1.0
    for i in range(N):
        s = 0.0
        for k in range(D):
            s += (v[k, i] - vbar[k]) * (v[k, i] - vbar[k])
        if s > best:
            far, best = i, s
    for k in range(D):
        acc[k, far] += gamma * (vbar[k] - v[k, far])


@dataclass(frozen=True)
class Farthest(Control):
    """Sparse feedback in the spirit of the paper's reference CFPT: at each time only
    the agent farthest from the mean velocity is controlled,
    ``u_i = gamma (vbar - v_i)`` for ``i = argmax_j |v_j - vbar|`` (the first on ties),
    ``u_j = 0`` for the others.

    Guarantees: convex (``vbar - v_i = (1/N) sum_j (v_j - v_i)``); V non-increasing
    and ``V(t) <= V0 exp(-2 (gamma/N) t)``: by Lemma bigv_growth the control adds
    ``(2/N) <u_i, v_i - vbar> = -(2 gamma/N) |v_i - vbar|^2 <= -(2 gamma/N) V`` to dV/dt,
    since the largest ``|v_j - vbar|^2`` is at least their mean V.  vbar is not
    conserved.  The control switches discontinuously (the ODE is meant in
    Filippov's sense); RK4 does not see the switching times.
    """

    gamma: float = 1.0
    apply = _farthest_apply

    def __post_init__(self):
        object.__setattr__(self, "gamma", _validate.number("gamma", self.gamma, low=0.0))

    @property
    def guarantees(self):
        return Guarantees(convex=True, v_nonincreasing=True,
                          decay_rate=lambda N: self.gamma / N, pull=self.gamma)

    def u(self, x, v, r):
        vperp = v - v.mean(axis=-2, keepdims=True)
        far = np.argmax((vperp ** 2).sum(axis=-1), axis=-1)
        out = np.zeros_like(v)
        rows = np.arange(v.shape[0])
        out[rows, far] = -self.gamma * vperp[rows, far]
        return out


@dataclass(frozen=True)
class Weighted(Control):
    """General symmetrised weight control of eq. (cuckersmale_R):
    ``u_i = (gamma/eta) sum_j psi(r_ij) (v_j - v_i)``, ``eta = max_i sum_k psi(r_ik)``.

    ``psi`` maps distances to ``[0, 1]``, non-increasing (requirement (i) of
    section 5), e.g. :class:`replication.engine.psi.PsiEps` or :class:`replication.engine.psi.PsiRTheta` (compiled through their
    ``pair``); a plain numpy callable runs on the numpy integrator.
    Guarantees: convex, V non-increasing (Lemma bigv_growth with eq. maintrick).
    """

    psi: Callable
    gamma: float = 1.0

    def __post_init__(self):
        if not callable(self.psi):
            raise ValueError(f"psi must be callable, got {self.psi!r}")
        r = np.linspace(0.0, 100.0, 2001)
        w = np.asarray(self.psi(r), dtype=float)
        if w.shape != r.shape or not np.all((w >= 0) & (w <= 1)):
            raise ValueError("psi must map distances elementwise into [0, 1] (section 5, (i))")
        if np.any(np.diff(w) > 1e-12):
            raise ValueError("psi must be non-increasing (section 5, requirement (i))")
        object.__setattr__(self, "gamma", _validate.number("gamma", self.gamma, low=0.0))

    @property
    def weight(self):
        from .hooks import hook
        return hook(self.psi, "pair")

    @property
    def apply(self):
        return _symmetrised_apply if self.weight is not None else None

    @property
    def guarantees(self):
        return Guarantees(convex=True, v_nonincreasing=True, pull=self.gamma)

    def weight_params(self):
        return self.psi.params()

    def u(self, x, v, r):
        return _symmetrised(np.asarray(self.psi(r), dtype=float), v, self.gamma)
