"""Certified consensus regions: Theorem thm:hhk (section 2) and Theorem
th:HaHaKimExtended with its control families chi, psi_eps, psi_R_theta (section 5),
and the boundary curves drawn in the figures.
"""
from __future__ import annotations

import math
from typing import Callable, Iterable

import numpy as np
from scipy import integrate

from ...engine import validate
from ...engine.kernels import cs_tail
from .arguments import (array, decay_exponent, eps_exponent, gain, gain_times, n_agents, radius,
                        scalar_or_array, theta_exponent)
from .two_agents import two_agent_v0_max_worst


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
    X0 = array("X0", X0)
    N = n_agents(N)
    delta = decay_exponent(delta)
    c = math.sqrt(2.0 * N)
    return scalar_or_array(cs_tail(c * np.sqrt(X0), delta) / c)


def hhk_v0_max(X0, N, delta=1.0):
    """Largest ``V0`` (velocity^2) certified by Theorem thm:hhk, eq. (HaHaKim): ``hhk_integral^2``.

    ``inf`` when the integral diverges (``delta <= 1/2``).
    """
    return scalar_or_array(np.square(hhk_integral(X0, N, delta)))


def hhk_consensus(X0, V0, N, delta=1.0):
    """Boolean array: does eq. (HaHaKim) ``int_{sqrt X0}^inf a(sqrt(2N) r) dr >= sqrt(V0)`` hold?

    Sufficient condition of Theorem thm:hhk for the uncontrolled system
    eq. (cuckersmale) with ``u = 0``.  ``X0``, ``V0`` broadcast.
    """
    V0 = array("V0", V0)
    return scalar_or_array(np.sqrt(V0) <= hhk_integral(X0, N, delta))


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
    lower = array("lower", lower)
    upper = array("upper", upper, allow_inf=True)
    N = n_agents(N)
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
                total += integrate.quad(f, p, q, epsabs=epsabs, epsrel=epsrel, limit=limit)[0]
        out[idx] = total
    return scalar_or_array(out)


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
    X0 = array("X0", X0)
    N = n_agents(N)
    R = radius(R)
    gamma = gain(gamma)
    if np.isinf(R):
        val = np.full(X0.shape, np.inf)
    else:
        val = np.maximum(0.0, R / math.sqrt(2.0 * N) - np.sqrt(X0))
    return scalar_or_array(gain_times(gamma, val))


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
    X0 = array("X0", X0)
    N = n_agents(N)
    eps = eps_exponent(eps)
    gamma = gain(gamma)
    if np.isinf(eps):
        val = np.zeros(X0.shape)
    else:
        c = math.sqrt(2.0 * N)
        val = cs_tail(c * np.sqrt(X0), eps) / c
    return scalar_or_array(gain_times(gamma, val))


def _psi_R_theta(X0, N, R, theta, gamma, as_printed):
    """Both cases of the psi_{R,theta} integral; ``as_printed`` reproduces the
    paper's formula (theta terms without the 1/sqrt(2N) factor)."""
    X0 = array("X0", X0)
    N = n_agents(N)
    R = radius(R)
    theta = theta_exponent(theta)
    gamma = gain(gamma)
    if np.isinf(theta):
        return extended_integral_chi(X0, N, R, gamma)
    if np.isinf(R):
        return scalar_or_array(gain_times(gamma, np.full(X0.shape, np.inf)))
    c = math.sqrt(2.0 * N)
    u0 = c * np.sqrt(X0)
    base = np.maximum(u0 - R, 0.0) + 1.0  # >= 1, equals u0 - R + 1 in the outer case
    inner = (R - u0) + 1.0 / (theta - 1.0)
    outer = base ** (1.0 - theta) / (theta - 1.0)
    if as_printed:
        val = np.where(u0 <= R, inner / c + (1.0 - 1.0 / c) / (theta - 1.0), outer)
    else:
        val = np.where(u0 <= R, inner, outer) / c
    return scalar_or_array(gain_times(gamma, val))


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
    return scalar_or_array(np.square(hhk_integral(X0, N, delta)
                                     + extended_integral_chi(X0, N, R, gamma)))


def psi_eps_v0_max(X0, N, eps, gamma=1.0, delta=1.0):
    """Largest ``V0`` certified by eq. (HaHaKimLarge) for ``psi_eps = (1+r^2)^-eps``.

    ``(hhk_integral + extended_integral_psi_eps)^2``, Theorem th:HaHaKimExtended.
    Units: velocity^2.
    """
    return scalar_or_array(np.square(hhk_integral(X0, N, delta)
                                     + extended_integral_psi_eps(X0, N, eps, gamma)))


def psi_R_theta_v0_max(X0, N, R, theta, gamma=1.0, delta=1.0):
    """Largest ``V0`` certified by eq. (HaHaKimLarge) for ``psi_{R,theta}`` (corrected integral).

    ``(hhk_integral + extended_integral_psi_R_theta)^2``, Theorem th:HaHaKimExtended.
    Units: velocity^2.
    """
    return scalar_or_array(np.square(hhk_integral(X0, N, delta)
                                     + extended_integral_psi_R_theta(X0, N, R, theta, gamma)))


def paper_psi_R_theta_v0_max_as_printed(X0, N, R, theta, gamma=1.0, delta=1.0):
    """``V0`` bound obtained with the paper's printed ``psi_{R,theta}`` integral (erroneous)."""
    return scalar_or_array(np.square(hhk_integral(X0, N, delta)
                                     + paper_psi_R_theta_integral_as_printed(X0, N, R, theta,
                                                                             gamma)))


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
    V0 = array("V0", V0)
    return scalar_or_array(V0 <= extended_v0_max(X0, N, R, gamma, delta, psi, eps, theta))


def extended_v0_max_quad(X0, N, kernel: Callable, psi: Callable | None = None, gamma=1.0,
                         eta_norm=None, breaks: Iterable[float] = ()):
    """eq. (HaHaKimLarge) by quadrature for user kernels: ``(int a + gamma N/||eta|| int psi)^2``.

    ``kernel(u)`` and ``psi(u)`` are callables of a distance; ``eta_norm`` is
    ``||eta||_inf`` in ``[1, N]`` (default ``N``, the bound used by the paper's
    examples).  See :func:`integral` for ``breaks``.  Units: velocity^2.
    """
    N = n_agents(N)
    gamma = gain(gamma)
    eta = float(N) if eta_norm is None else validate.number("eta_norm", eta_norm, low=1.0,
                                                            high=float(N))
    root = np.sqrt(array("X0", X0))
    total = np.asarray(integral(kernel, root, N, breaks=breaks), dtype=float)
    if psi is not None and gamma > 0:
        total = total + gamma * N / eta * np.asarray(integral(psi, root, N, breaks=breaks))
    return scalar_or_array(np.square(total))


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
    ``"two_agent_worst"``
    (:func:`~replication.paper.theory.two_agents.two_agent_v0_max_worst`, requires
    ``N = 2``; ``R``, ``gamma``, ``delta``).  The region below the curve is certified.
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
        if n_agents(N) != 2:
            raise ValueError(f"N must be 2 for kind='two_agent_worst', got {N!r}")
        return two_agent_v0_max_worst(X0_grid, **params)
    raise ValueError(f"kind must be one of {BOUNDARY_KINDS}, got {kind!r}")
