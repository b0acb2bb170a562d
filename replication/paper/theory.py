"""Consensus conditions of the paper as pure, vectorised functions.

Conventions (see ``/work/shared/paper/NOTES.md``):

* ``X0 = X(0)`` and ``V0 = V(0)`` are the position and velocity spreads
  ``X = 1/(2N^2) sum_ij |x_i - x_j|^2`` (length^2) and
  ``V = 1/(2N^2) sum_ij |v_i - v_j|^2`` (velocity^2) of section 2; the theorem
  statements write ``B(x0, x0)`` for them.
* The kernel is eq. (kernel), ``a(r) = (1 + r^2)^-delta`` with ``delta >= 0``
  (a rate, 1/time, with distances in length units).
* Every "integral" below is ``int_{sqrt X0}^inf k(sqrt(2N) r) dr`` for some rate
  kernel ``k``; it has the units of a velocity and is compared with
  ``sqrt(V0)``.  The matching ``*_v0_max`` is its square: the largest ``V0``
  (velocity^2) that the theorem certifies for the given ``X0``.  ``inf`` means
  the integral diverges, i.e. consensus is unconditional.
* ``gamma >= 0`` is the feedback gain (1/time).  For Theorem th:HaHaKimExtended
  we use ``||eta||_inf <= N`` (true for every family in section 5), so the
  control term of eq. (HaHaKimLarge) is ``gamma * int psi(sqrt(2N) r) dr``.
* Arrays: ``X0``, ``V0``, ``t`` broadcast with numpy rules; the other
  parameters are scalars.  Scalar inputs give numpy scalars.

Bad parameters raise ``ValueError`` naming the parameter and its allowed range.

Derivation of the incomplete-beta closed form (used for ``delta``, ``eps`` > 1/2):
with ``u = sqrt(2N) r`` and ``u0 = sqrt(2 N X0)``,
``int_{sqrt X0}^inf (1 + 2N r^2)^-delta dr = (1/sqrt(2N)) int_{u0}^inf (1+u^2)^-delta du``;
the substitution ``s = 1/(1+u^2)`` (``du = -s^(-3/2) (1-s)^(-1/2) ds / 2``) gives
``int_{u0}^inf (1+u^2)^-delta du = (1/2) int_0^{s0} s^(delta-3/2) (1-s)^(-1/2) ds
= (1/2) B(delta - 1/2, 1/2) I_{s0}(delta - 1/2, 1/2)``, ``s0 = 1/(1 + u0^2)``,
with ``I`` the regularised incomplete beta function (``scipy.special.betainc``).
For ``delta = 1`` this is ``arcsin(sqrt(s0)) = pi/2 - arctan(u0)``.  For
``delta <= 1/2`` the integrand decays like ``u^(-2 delta)`` and the integral diverges.
"""
from __future__ import annotations

import math
from typing import Callable, Iterable

import numpy as np
from scipy import integrate as _integrate
from scipy import special as _special

from ..engine import validate as _validate
from ..engine.kernels import cs_tail as _cs_tail

__all__ = [
    "hhk_integral", "integral", "hhk_v0_max", "hhk_consensus",
    "extended_integral_chi", "extended_integral_psi_eps", "extended_integral_psi_R_theta",
    "paper_psi_R_theta_integral_as_printed", "paper_psi_R_theta_v0_max_as_printed",
    "local_v0_max", "psi_eps_v0_max", "psi_R_theta_v0_max", "extended_v0_max",
    "extended_consensus", "extended_v0_max_quad",
    "total_decay_bound", "leader_decay_bound", "leader_decay_bound_conjugate",
    "perturbed_decay_rate", "perturbed_decay_bound", "max_tolerable_ell",
    "omega_decay_rate", "stochastic_corollary_condition", "phi_corollary_condition",
    "two_agent_line_integral", "two_agent_consensus", "two_agent_v0_max_worst",
    "boundary_curve", "BOUNDARY_KINDS",
]


# ----------------------------------------------------------------------------
# validation helpers
# ----------------------------------------------------------------------------

def _array(name: str, value, *, low: float = 0.0, allow_inf: bool = False) -> np.ndarray:
    """``value`` as a float array with every entry in ``[low, inf)`` (``[low, inf]``)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number or an array of real numbers, "
                         f"got {value!r}") from None
    hi = "inf]" if allow_inf else "inf)"
    if np.any(np.isnan(arr)):
        raise ValueError(f"{name} must be in [{low:g}, {hi}, got NaN")
    if not allow_inf and np.any(np.isinf(arr)):
        raise ValueError(f"{name} must be finite, in [{low:g}, {hi}, got an infinite entry")
    if np.any(arr < low):
        raise ValueError(f"{name} must be in [{low:g}, {hi}, got minimum {arr.min()!r}")
    return arr


def _N(N) -> int:
    return _validate.integer("N", N, low=2)


def _gamma(gamma) -> float:
    return _validate.number("gamma", gamma, low=0.0)


def _R(R) -> float:
    return _validate.number("R", R, low=0.0, allow_inf=True)


def _delta(delta) -> float:
    return _validate.number("delta", delta, low=0.0)


def _theta(theta) -> float:
    return _validate.number("theta", theta, low=1.0, low_open=True, allow_inf=True)


def _eps(eps) -> float:
    return _validate.number("eps", eps, low=0.0, allow_inf=True)


def _out(arr):
    """numpy scalar for 0-d results, array otherwise."""
    arr = np.asarray(arr)
    return arr[()] if arr.ndim == 0 else arr


def _gain_times(gamma: float, integral_value: np.ndarray) -> np.ndarray:
    """``gamma * integral`` with ``0 * inf = 0`` (no control means no control term)."""
    if gamma == 0.0:
        return np.zeros_like(integral_value)
    return gamma * integral_value


# ----------------------------------------------------------------------------
# Theorem thm:hhk
# ----------------------------------------------------------------------------

def hhk_integral(X0, N, delta=1.0):
    """``int_{sqrt X0}^inf a(sqrt(2N) r) dr`` for ``a(r) = (1+r^2)^-delta``, eq. (HaHaKim).

    The left side of eq. (HaHaKim) of Theorem thm:hhk (Ha-Ha-Kim), a velocity.
    Closed forms (``u0 = sqrt(2 N X0)``):

    * ``delta = 1``: ``(pi/2 - arctan u0) / sqrt(2N)``;
    * ``delta > 1/2``: ``B(delta-1/2, 1/2) I_{1/(1+u0^2)}(delta-1/2, 1/2) / (2 sqrt(2N))``
      (regularised incomplete beta, derivation in the module docstring);
    * ``delta <= 1/2``: ``inf`` (divergent: unconditional consensus, section 1).

    ``X0`` (length^2) array >= 0; ``N >= 2`` integer; ``delta >= 0``.
    """
    X0 = _array("X0", X0)
    N = _N(N)
    delta = _delta(delta)
    c = math.sqrt(2.0 * N)
    return _out(_cs_tail(c * np.sqrt(X0), delta) / c)


def hhk_v0_max(X0, N, delta=1.0):
    """Largest ``V0`` (velocity^2) certified by Theorem thm:hhk, eq. (HaHaKim): ``hhk_integral^2``.

    ``inf`` when the integral diverges (``delta <= 1/2``).
    """
    return _out(np.square(hhk_integral(X0, N, delta)))


def hhk_consensus(X0, V0, N, delta=1.0):
    """Boolean array: does eq. (HaHaKim) ``int_{sqrt X0}^inf a(sqrt(2N) r) dr >= sqrt(V0)`` hold?

    Sufficient condition of Theorem thm:hhk for the uncontrolled system
    eq. (cuckersmale) with ``u = 0``.  ``X0``, ``V0`` broadcast.
    """
    V0 = _array("V0", V0)
    return _out(np.sqrt(V0) <= hhk_integral(X0, N, delta))


# ----------------------------------------------------------------------------
# generic quadrature
# ----------------------------------------------------------------------------

def integral(kernel: Callable, lower, N, upper=np.inf, breaks: Iterable[float] = (),
             epsabs: float = 1e-13, epsrel: float = 1e-11, limit: int = 500):
    """``int_{lower}^{upper} kernel(sqrt(2N) r) dr`` by ``scipy.integrate.quad``.

    The generic form of the integrals of eq. (HaHaKim) and eq. (HaHaKimLarge)
    (``lower = sqrt(X0)``, length; ``upper`` defaults to ``inf``) for any
    callable positive non-increasing ``kernel(u)`` of a distance ``u``; used to
    cross-check the closed forms and for user kernels.  ``breaks`` are distances
    ``u`` where the kernel is not smooth (e.g. ``R`` for ``chi_[0,R]`` or
    ``psi_{R,theta}``); the interval is split there so quad does not miss a jump.
    ``lower`` and ``upper`` broadcast (arrays >= 0, ``upper >= lower``).
    Divergence is not detected: quad then returns a large number and warns.
    """
    if not callable(kernel):
        raise ValueError(f"kernel must be callable, got {kernel!r}")
    lower = _array("lower", lower)
    upper = _array("upper", upper, allow_inf=True)
    N = _N(N)
    lo, hi = np.broadcast_arrays(lower, upper)
    if np.any(hi < lo):
        raise ValueError("upper must be >= lower")
    c = math.sqrt(2.0 * N)
    rb = sorted({float(b) / c for b in breaks if np.isfinite(b) and b >= 0})

    def f(r):
        return float(kernel(c * r))

    out = np.empty(lo.shape)
    for idx in np.ndindex(lo.shape):
        a_, b_ = float(lo[idx]), float(hi[idx])
        pts = [a_] + [p for p in rb if a_ < p < b_] + [b_]
        total = 0.0
        for p, q in zip(pts[:-1], pts[1:]):
            if q > p:
                total += _integrate.quad(f, p, q, epsabs=epsabs, epsrel=epsrel, limit=limit)[0]
        out[idx] = total
    return _out(out)


# ----------------------------------------------------------------------------
# Theorem th:HaHaKimExtended: control integrals
# ----------------------------------------------------------------------------

def extended_integral_chi(X0, N, R, gamma=1.0):
    """Control term of eq. (HaHaKimLarge) for ``psi = chi_[0,R]``, ``||eta_R||_inf <= N``.

    ``gamma * int_{sqrt X0}^inf chi_[0,R](sqrt(2N) r) dr = gamma * max(0, R/sqrt(2N) - sqrt(X0))``
    (section 5, the local-feedback family of eq. (truncated_perturbation) /
    eq. (normalizingR)); zero when ``sqrt(2 N X0) > R`` (Theorem thm:hhk recovered),
    ``inf`` for ``R = inf`` with ``gamma > 0`` (total feedback).  Units: velocity
    (``gamma`` 1/time, ``R`` length, ``X0`` length^2).
    """
    X0 = _array("X0", X0)
    N = _N(N)
    R = _R(R)
    gamma = _gamma(gamma)
    if np.isinf(R):
        val = np.full(X0.shape, np.inf)
    else:
        val = np.maximum(0.0, R / math.sqrt(2.0 * N) - np.sqrt(X0))
    return _out(_gain_times(gamma, val))


def extended_integral_psi_eps(X0, N, eps, gamma=1.0):
    """Control term of eq. (HaHaKimLarge) for ``psi_eps(r) = (1 + r^2)^-eps``, ``||eta||_inf <= N``.

    ``gamma * int_{sqrt X0}^inf (1 + 2N r^2)^-eps dr`` (section 5, first example
    after Theorem th:HaHaKimExtended), same closed forms as :func:`hhk_integral`
    with ``delta -> eps``:

    * ``eps = inf``: ``psi_inf = chi_{0}``, integral 0 (plain Cucker-Smale);
    * ``eps > 1/2``: arctan (``eps = 1``) / incomplete-beta form;
    * ``eps <= 1/2`` (in particular ``eps = 0``, ``psi = 1``, uniform feedback): ``inf``.

    (The paper swaps Omega_CS and Omega_U here: ``eps = 0`` is the uniform
    feedback, ``eps = inf`` plain Cucker-Smale; see NOTES.md.)  Units: velocity.
    """
    X0 = _array("X0", X0)
    N = _N(N)
    eps = _eps(eps)
    gamma = _gamma(gamma)
    if np.isinf(eps):
        val = np.zeros(X0.shape)
    else:
        c = math.sqrt(2.0 * N)
        val = _cs_tail(c * np.sqrt(X0), eps) / c
    return _out(_gain_times(gamma, val))


def _psi_R_theta(X0, N, R, theta, gamma, as_printed):
    """Both cases of the psi_{R,theta} integral; ``as_printed`` reproduces the
    paper's formula (theta terms without the 1/sqrt(2N) factor)."""
    X0 = _array("X0", X0)
    N = _N(N)
    R = _R(R)
    theta = _theta(theta)
    gamma = _gamma(gamma)
    if np.isinf(theta):
        return extended_integral_chi(X0, N, R, gamma)
    if np.isinf(R):
        return _out(_gain_times(gamma, np.full(X0.shape, np.inf)))
    c = math.sqrt(2.0 * N)
    u0 = c * np.sqrt(X0)
    base = np.maximum(u0 - R, 0.0) + 1.0  # >= 1, equals u0 - R + 1 in the outer case
    inner = (R - u0) + 1.0 / (theta - 1.0)
    outer = base ** (1.0 - theta) / (theta - 1.0)
    if as_printed:
        val = np.where(u0 <= R, inner / c + (1.0 - 1.0 / c) / (theta - 1.0), outer)
    else:
        val = np.where(u0 <= R, inner, outer) / c
    return _out(_gain_times(gamma, val))


def extended_integral_psi_R_theta(X0, N, R, theta, gamma=1.0):
    """Control term of eq. (HaHaKimLarge) for ``psi_{R,theta}`` (corrected), ``||eta||_inf <= N``.

    ``psi_{R,theta}(r) = 1`` for ``r <= R`` and ``(r - R + 1)^-theta`` for ``r > R``
    (section 5, last example), ``theta > 1``.  With ``u0 = sqrt(2 N X0)``:

    * ``u0 <= R``: ``R/sqrt(2N) - sqrt(X0) + 1/(sqrt(2N) (theta - 1))``;
    * ``u0 >  R``: ``1 / (sqrt(2N) (theta - 1) (u0 - R + 1)^(theta - 1))``,

    times ``gamma``.  The printed paper lacks the ``1/sqrt(2N)`` in the
    ``theta`` terms (and has a stray "11"): see
    :func:`paper_psi_R_theta_integral_as_printed`.  ``theta = inf`` gives
    :func:`extended_integral_chi`; ``R = inf`` gives ``inf``.  Units: velocity.
    """
    return _psi_R_theta(X0, N, R, theta, gamma, as_printed=False)


def paper_psi_R_theta_integral_as_printed(X0, N, R, theta, gamma=1.0):
    """The paper's printed (erroneous) value of ``gamma * int psi_{R,theta}(sqrt(2N) r) dr``.

    Section 5, last example: ``R/sqrt(2N) - sqrt(X0) + 1/(theta - 1)`` when
    ``sqrt(2 N X0) <= R`` and ``1/((theta - 1)(sqrt(2 N X0) - R + 1)^(theta - 1))``
    otherwise, times ``gamma``.  Both ``theta`` terms miss a factor
    ``1/sqrt(2N)`` (compare :func:`extended_integral_psi_R_theta` and quadrature);
    kept only to show the erratum in the replication report.
    """
    return _psi_R_theta(X0, N, R, theta, gamma, as_printed=True)


# ----------------------------------------------------------------------------
# Theorem th:HaHaKimExtended: certified V0
# ----------------------------------------------------------------------------

def local_v0_max(X0, N, R, gamma=1.0, delta=1.0):
    """Largest ``V0`` certified by Theorem th:HaHaKimExtended for ``psi = chi_[0,R]``.

    ``(hhk_integral(X0, N, delta) + gamma max(0, R/sqrt(2N) - sqrt(X0)))^2``,
    eq. (HaHaKimLarge) with ``||eta_R||_inf <= N`` (section 5).  ``R = 0``
    recovers Theorem thm:hhk.  Units: velocity^2.
    """
    return _out(np.square(hhk_integral(X0, N, delta) + extended_integral_chi(X0, N, R, gamma)))


def psi_eps_v0_max(X0, N, eps, gamma=1.0, delta=1.0):
    """Largest ``V0`` certified by eq. (HaHaKimLarge) for ``psi_eps = (1+r^2)^-eps``.

    ``(hhk_integral + extended_integral_psi_eps)^2``, Theorem th:HaHaKimExtended.
    Units: velocity^2.
    """
    return _out(np.square(hhk_integral(X0, N, delta)
                          + extended_integral_psi_eps(X0, N, eps, gamma)))


def psi_R_theta_v0_max(X0, N, R, theta, gamma=1.0, delta=1.0):
    """Largest ``V0`` certified by eq. (HaHaKimLarge) for ``psi_{R,theta}`` (corrected integral).

    ``(hhk_integral + extended_integral_psi_R_theta)^2``, Theorem th:HaHaKimExtended.
    Units: velocity^2.
    """
    return _out(np.square(hhk_integral(X0, N, delta)
                          + extended_integral_psi_R_theta(X0, N, R, theta, gamma)))


def paper_psi_R_theta_v0_max_as_printed(X0, N, R, theta, gamma=1.0, delta=1.0):
    """``V0`` bound obtained with the paper's printed ``psi_{R,theta}`` integral (erroneous)."""
    return _out(np.square(hhk_integral(X0, N, delta)
                          + paper_psi_R_theta_integral_as_printed(X0, N, R, theta, gamma)))


_PSI_FAMILIES = ("chi", "psi_eps", "psi_R_theta")


def extended_v0_max(X0, N, R=None, gamma=1.0, delta=1.0, psi="chi", eps=None, theta=None):
    """Dispatcher for Theorem th:HaHaKimExtended, eq. (HaHaKimLarge).

    ``psi = "chi"`` (needs ``R``) -> :func:`local_v0_max`; ``"psi_eps"`` (needs
    ``eps``) -> :func:`psi_eps_v0_max`; ``"psi_R_theta"`` (needs ``R``, ``theta``)
    -> :func:`psi_R_theta_v0_max`.  Units: velocity^2.
    """
    if psi == "chi":
        if R is None:
            raise ValueError("R must be given (in [0, inf]) for psi='chi'")
        return local_v0_max(X0, N, R, gamma, delta)
    if psi == "psi_eps":
        if eps is None:
            raise ValueError("eps must be given (in [0, inf]) for psi='psi_eps'")
        return psi_eps_v0_max(X0, N, eps, gamma, delta)
    if psi == "psi_R_theta":
        if R is None or theta is None:
            raise ValueError("R (in [0, inf]) and theta (in (1, inf]) must be given "
                             "for psi='psi_R_theta'")
        return psi_R_theta_v0_max(X0, N, R, theta, gamma, delta)
    raise ValueError(f"psi must be one of {_PSI_FAMILIES}, got {psi!r}")


def extended_consensus(X0, V0, N, R=None, gamma=1.0, delta=1.0, psi="chi", eps=None,
                       theta=None):
    """Boolean array: does eq. (HaHaKimLarge) hold (Theorem th:HaHaKimExtended)?

    ``V0 <= extended_v0_max(...)``; same parameters as :func:`extended_v0_max`.
    """
    V0 = _array("V0", V0)
    return _out(V0 <= extended_v0_max(X0, N, R, gamma, delta, psi, eps, theta))


def extended_v0_max_quad(X0, N, kernel: Callable, psi: Callable | None = None, gamma=1.0,
                         eta_norm=None, breaks: Iterable[float] = ()):
    """eq. (HaHaKimLarge) by quadrature for user kernels: ``(int a + gamma N/||eta|| int psi)^2``.

    ``kernel(u)`` and ``psi(u)`` are callables of a distance; ``eta_norm`` is
    ``||eta||_inf`` in ``[1, N]`` (default ``N``, the bound used by the paper's
    examples).  See :func:`integral` for ``breaks``.  Units: velocity^2.
    """
    N = _N(N)
    gamma = _gamma(gamma)
    eta = float(N) if eta_norm is None else _validate.number("eta_norm", eta_norm, low=1.0,
                                                             high=float(N))
    root = np.sqrt(_array("X0", X0))
    total = np.asarray(integral(kernel, root, N, breaks=breaks), dtype=float)
    if psi is not None and gamma > 0:
        total = total + gamma * N / eta * np.asarray(integral(psi, root, N, breaks=breaks))
    return _out(np.square(total))


# ----------------------------------------------------------------------------
# decay rates (sections 3 and 4)
# ----------------------------------------------------------------------------

def total_decay_bound(V0, t, gamma):
    """``V0 exp(-2 gamma t)``: bound on ``V(t)`` under total feedback, eq. (cuckersmale_uniform).

    From Lemma lem:bigv_growth, eq. (maintool), with ``alpha = gamma``, ``Delta = 0``
    (Corollary cor:noperp_convergence).  ``V0`` velocity^2, ``t`` time, ``gamma`` 1/time.
    """
    V0 = _array("V0", V0)
    t = _array("t", t)
    gamma = _gamma(gamma)
    return _out(V0 * np.exp(-2.0 * gamma * t))


def leader_decay_bound(V0, t, q, gamma=1.0):
    """``V0 exp(-2 gamma q t)``: leader feedback in the section 6 convention.

    Section 6 uses ``vbar_i = (1 - q) v_i + q v_1`` with ``q in (0, 1]``, i.e. the
    section 4 weight ``1/q`` of the leader is this ``q`` (NOTES.md); the section 4
    computation then gives ``dV/dt <= -2 gamma q V``.  The paper's numerics use
    ``gamma = 1``.
    """
    V0 = _array("V0", V0)
    t = _array("t", t)
    q = _validate.number("q", q, low=0.0, low_open=True, high=1.0)
    gamma = _gamma(gamma)
    return _out(V0 * np.exp(-2.0 * gamma * q * t))


def leader_decay_bound_conjugate(V0, t, q, gamma=1.0):
    """``V0 exp(-2 gamma t / q)``: leader feedback in the section 4 convention.

    ``vbar_i = v_i/p + v_1/q`` with conjugate exponents ``1/p + 1/q = 1``,
    ``q in (1, inf)``; section 4 shows ``dV/dt <= -(2 gamma / q) V``.
    """
    V0 = _array("V0", V0)
    t = _array("t", t)
    q = _validate.number("q", q, low=1.0, low_open=True)
    gamma = _gamma(gamma)
    return _out(V0 * np.exp(-2.0 * gamma * t / q))


def perturbed_decay_rate(alpha, beta, ell):
    """``2 beta (alpha/beta - ell) = 2 alpha - 2 beta ell``: rate of Theorem th:perpbound_convergence.

    Under eq. (smallerror) with ``phi <= ell``, ``V(t) <= V(T) exp(-rate (t - T))``.
    The theorem needs ``ell < alpha/beta``, i.e. a positive rate; a non-positive
    return value means no decay is certified.  ``alpha, beta`` (1/time) and
    ``ell`` (dimensionless) must be >= 0.
    """
    alpha = _validate.number("alpha", alpha, low=0.0)
    beta = _validate.number("beta", beta, low=0.0)
    ell = _validate.number("ell", ell, low=0.0)
    return 2.0 * alpha - 2.0 * beta * ell


def perturbed_decay_bound(V_T, t, alpha, beta, ell, T=0.0):
    """``V(T) exp(-perturbed_decay_rate(alpha, beta, ell) (t - T))`` for ``t >= T``.

    Theorem th:perpbound_convergence; ``V_T`` velocity^2, ``t``, ``T`` time.
    """
    V_T = _array("V_T", V_T)
    T = _validate.number("T", T, low=0.0)
    t = _array("t", t, low=T)
    return _out(V_T * np.exp(-perturbed_decay_rate(alpha, beta, ell) * (t - T)))


def max_tolerable_ell(alpha, beta):
    """``alpha / beta``: supremum of admissible ``ell`` in Theorem th:perpbound_convergence.

    Also the perturbation ratio ``|Delta_i| <= eps_i |v_i_perp|``, ``eps_i <= ell``, of the
    last theorem of section 3.  ``inf`` for ``beta = 0``.
    """
    alpha = _validate.number("alpha", alpha, low=0.0)
    beta = _validate.number("beta", beta, low=0.0)
    return math.inf if beta == 0.0 else alpha / beta


def omega_decay_rate(S, I, N, alpha, beta):
    """``2 (alpha - beta (S - N I))``: rate from eq. (decayperp), Theorem th:suff_cond_consensus.

    ``dV/dt <= -2 a V + 2 beta (S - N I - alpha/beta) V``, so ``V`` decays at least
    like ``exp(-rate t)``; consensus is certified when this stays >= a positive
    constant.  ``S = max_i sum_j omega_ij``, ``I = min_ij omega_ij`` (>= 0).
    """
    S = _validate.number("S", S, low=0.0)
    I = _validate.number("I", I, low=0.0)
    N = _N(N)
    alpha = _validate.number("alpha", alpha, low=0.0)
    beta = _validate.number("beta", beta, low=0.0)
    return 2.0 * (alpha - beta * (S - N * I))


def stochastic_corollary_condition(vartheta, N, alpha, beta):
    """First corollary of section 4: ``vartheta > (beta - alpha)/(N beta)`` for a symmetric
    stochastic ``omega`` with ``min omega_ij >= vartheta > 0``.  Returns bool."""
    vartheta = _validate.number("vartheta", vartheta, low=0.0, low_open=True)
    N = _N(N)
    alpha = _validate.number("alpha", alpha, low=0.0)
    beta = _validate.number("beta", beta, low=0.0, low_open=True)
    return bool(vartheta > (beta - alpha) / (N * beta))


def phi_corollary_condition(N, alpha, beta, eta_min):
    """Corollary cor:phi_consensus, eq. (betaalpha): ``1 <= N beta/alpha <= eta(t)`` for all t.

    ``eta_min = inf_t eta(t)``.  Returns bool.  (NOTES.md: with the paper's
    ``eta = max_i sum_j phi`` the row sums are <= 1, so vbar is not conserved.)
    """
    N = _N(N)
    alpha = _validate.number("alpha", alpha, low=0.0, low_open=True)
    beta = _validate.number("beta", beta, low=0.0)
    eta_min = _validate.number("eta_min", eta_min, low=0.0, allow_inf=True)
    ratio = N * beta / alpha
    return bool(1.0 <= ratio <= eta_min)


# ----------------------------------------------------------------------------
# two agents: the exact criterion
# ----------------------------------------------------------------------------

def _pair(x_rel, v_rel):
    try:
        x = np.asarray(x_rel, dtype=float)
        v = np.asarray(v_rel, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("x_rel and v_rel must be real arrays of shape (..., d)") from None
    if x.ndim == 0:
        x = x[None]
    if v.ndim == 0:
        v = v[None]
    if x.shape[-1] != v.shape[-1] or x.shape[-1] < 1:
        raise ValueError(f"x_rel and v_rel must have the same last (spatial) dimension d >= 1, "
                         f"got shapes {x.shape} and {v.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
        raise ValueError("x_rel and v_rel must be finite")
    x, v = np.broadcast_arrays(x, v)
    return x, v


def two_agent_line_integral(x_rel, v_rel, kernel_delta=1.0, R=0.0, gamma=1.0):
    """``int_0^inf k(|x_rel + s e|) ds``, ``e = v_rel/|v_rel|``, ``k = a + gamma chi_[0,R]``.

    For ``N = 2`` the relative motion ``x = x1 - x2``, ``v = v1 - v2`` obeys
    ``x' = v``, ``v' = -k(|x|) v`` under the local feedback of
    eq. (truncated_perturbation) (the true local mean and the symmetrised
    eq. (cuckersmale_R) coincide for two agents), so ``v`` keeps its direction
    and ``|v|`` falls by ``k`` per unit of travelled length.  With ``s0 = <x, e>``
    and ``p`` the perpendicular distance, ``|x + s e|^2 = p^2 + (s + s0)^2``:

    * a-part, ``delta = 1``: ``arctan2(q, s0) / q`` with ``q = sqrt(1 + p^2)``;
      general ``delta > 1/2``: ``q^(1 - 2 delta) F(s0/q)`` with
      ``F(t) = int_t^inf (1+u^2)^-delta du`` (incomplete beta); ``inf`` for
      ``delta <= 1/2``;
    * chi-part: length of ``{s >= 0 : p^2 + (s+s0)^2 <= R^2}``.

    Last axis of ``x_rel``, ``v_rel`` is the spatial dimension ``d`` (batch over
    leading axes; a scalar is a 1-d vector).  For ``v_rel = 0`` the direction is
    undefined and the minimum over directions (the separating one,
    ``e = x/|x|``) is returned.  Units: velocity (rate x length).
    """
    x, v = _pair(x_rel, v_rel)
    delta = _validate.number("kernel_delta", kernel_delta, low=0.0)
    R = _R(R)
    gamma = _gamma(gamma)
    speed = np.linalg.norm(v, axis=-1)
    xn = np.linalg.norm(x, axis=-1)
    e_default = np.zeros(x.shape)
    e_default[..., 0] = 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        e = np.where((speed > 0)[..., None], v / speed[..., None],
                     np.where((xn > 0)[..., None], x / xn[..., None], e_default))
    s0 = np.sum(x * e, axis=-1)
    p2 = np.sum(np.square(x - s0[..., None] * e), axis=-1)
    q = np.sqrt(1.0 + p2)
    if delta <= 0.5:
        a_part = np.full(s0.shape, np.inf)
    elif delta == 1.0:
        a_part = np.arctan2(q, s0) / q
    else:
        a_part = q ** (1.0 - 2.0 * delta) * _cs_tail(s0 / q, delta)
    if gamma == 0.0 or R == 0.0:
        chi_len = np.zeros(s0.shape)
    elif np.isinf(R):
        chi_len = np.full(s0.shape, np.inf)
    else:
        h2 = R * R - p2
        h = np.sqrt(np.maximum(h2, 0.0))
        hi = -s0 + h
        lo = np.maximum(0.0, -s0 - h)
        chi_len = np.where(h2 > 0, np.maximum(0.0, hi - lo), 0.0)
    return _out(a_part + _gain_times(gamma, chi_len))


def two_agent_consensus(x_rel, v_rel, kernel_delta=1.0, R=0.0, gamma=1.0):
    """Exact two-agent criterion: consensus iff ``|v_rel| <= int_0^inf k(|x_rel + s e|) ds``.

    NOTES.md "Closed forms worth having"; ``k = a + gamma chi_[0,R]`` (local
    feedback of section 5 for ``N = 2``; ``R = 0`` is the uncontrolled model).
    ``x_rel = x1 - x2``, ``v_rel = v1 - v2`` of shape ``(..., d)``; returns a bool
    per pair.  In terms of the spreads, ``X0 = |x_rel|^2/4`` and ``V0 = |v_rel|^2/4``.
    """
    x, v = _pair(x_rel, v_rel)
    speed = np.linalg.norm(v, axis=-1)
    total = np.asarray(two_agent_line_integral(x, v, kernel_delta, R, gamma))
    return _out((speed == 0) | (speed <= total))


def two_agent_v0_max_worst(X0, R=0.0, gamma=1.0, delta=1.0):
    """Worst-direction two-agent bound: ``((int_{2 sqrt X0}^inf k(u) du) / 2)^2``.

    The exact criterion with ``v_rel`` parallel to ``x_rel`` (separating), where
    ``|x_rel + s e| = |x_rel| + s`` is largest and the line integral smallest:
    ``2 sqrt(V0) <= int_{|x_rel|}^inf (a(u) + gamma chi_[0,R](u)) du``,
    ``|x_rel| = 2 sqrt(X0)``.  Equals :func:`local_v0_max` with ``N = 2``
    (Theorem th:HaHaKimExtended is sharp for two agents in this direction).
    Units: velocity^2.
    """
    X0 = _array("X0", X0)
    R = _R(R)
    gamma = _gamma(gamma)
    delta = _delta(delta)
    L = 2.0 * np.sqrt(X0)
    a_part = _cs_tail(L, delta)
    chi = np.full(L.shape, np.inf) if np.isinf(R) else np.maximum(0.0, R - L)
    return _out(np.square(0.5 * (a_part + _gain_times(gamma, chi))))


# ----------------------------------------------------------------------------
# boundary curves
# ----------------------------------------------------------------------------

BOUNDARY_KINDS = ("hhk", "chi", "psi_eps", "psi_R_theta", "two_agent_worst")


def boundary_curve(kind: str, X0_grid, N, **params):
    """``V0_max`` over ``X0_grid`` for plotting a certified-consensus boundary.

    ``kind``: ``"hhk"`` (:func:`hhk_v0_max`; ``delta``), ``"chi"``
    (:func:`local_v0_max`; ``R``, ``gamma``, ``delta``), ``"psi_eps"``
    (:func:`psi_eps_v0_max`; ``eps``, ``gamma``, ``delta``), ``"psi_R_theta"``
    (:func:`psi_R_theta_v0_max`; ``R``, ``theta``, ``gamma``, ``delta``),
    ``"two_agent_worst"`` (:func:`two_agent_v0_max_worst`, requires ``N = 2``;
    ``R``, ``gamma``, ``delta``).  The region below the curve is certified.
    """
    if kind == "hhk":
        return hhk_v0_max(X0_grid, N, **params)
    if kind == "chi":
        return local_v0_max(X0_grid, N, **params)
    if kind == "psi_eps":
        return psi_eps_v0_max(X0_grid, N, **params)
    if kind == "psi_R_theta":
        return psi_R_theta_v0_max(X0_grid, N, **params)
    if kind == "two_agent_worst":
        if _N(N) != 2:
            raise ValueError(f"N must be 2 for kind='two_agent_worst', got {N!r}")
        return two_agent_v0_max_worst(X0_grid, **params)
    raise ValueError(f"kind must be one of {BOUNDARY_KINDS}, got {kind!r}")
