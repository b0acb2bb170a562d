"""Decay rates of V under the feedback controls (sections 3 and 4).
"""
from __future__ import annotations

import math

import numpy as np

from ...engine import validate
from .arguments import array, gain, n_agents, scalar_or_array


# ----------------------------------------------------------------------------
# decay rates (sections 3 and 4)
# ----------------------------------------------------------------------------

def total_decay_bound(V0, t, gamma):
    """``V0 exp(-2 gamma t)``: bound on ``V(t)`` under total feedback, eq. (cuckersmale_uniform).

    From Lemma lem:bigv_growth, eq. (maintool), with ``alpha = gamma``, ``Delta = 0``
    (Corollary cor:noperp_convergence).  ``V0`` velocity^2, ``t`` time, ``gamma`` 1/time.
    """
    V0 = array("V0", V0)
    t = array("t", t)
    gamma = gain(gamma)
    return scalar_or_array(V0 * np.exp(-2.0 * gamma * t))


def leader_decay_bound(V0, t, q, gamma=1.0):
    """``V0 exp(-2 gamma q t)``: leader feedback in the section 6 convention.

    Section 6 uses ``vbar_i = (1 - q) v_i + q v_1`` with ``q in (0, 1]``, i.e. the
    section 4 weight ``1/q`` of the leader is this ``q`` (NOTES.md); the section 4
    computation then gives ``dV/dt <= -2 gamma q V``.  The paper's numerics use
    ``gamma = 1``.
    """
    V0 = array("V0", V0)
    t = array("t", t)
    q = validate.number("q", q, low=0.0, low_open=True, high=1.0)
    gamma = gain(gamma)
    return scalar_or_array(V0 * np.exp(-2.0 * gamma * q * t))


def leader_decay_bound_conjugate(V0, t, q, gamma=1.0):
    """``V0 exp(-2 gamma t / q)``: leader feedback in the section 4 convention.

    ``vbar_i = v_i/p + v_1/q`` with conjugate exponents ``1/p + 1/q = 1``,
    ``q in (1, inf)``; section 4 shows ``dV/dt <= -(2 gamma / q) V``.
    """
    V0 = array("V0", V0)
    t = array("t", t)
    q = validate.number("q", q, low=1.0, low_open=True)
    gamma = gain(gamma)
    return scalar_or_array(V0 * np.exp(-2.0 * gamma * t / q))


def perturbed_decay_rate(alpha, beta, ell):
    """``2 beta (alpha/beta - ell) = 2 alpha - 2 beta ell``: rate of Theorem th:perpbound_convergence.

    Under eq. (smallerror) with ``phi <= ell``, ``V(t) <= V(T) exp(-rate (t - T))``.
    The theorem needs ``ell < alpha/beta``, i.e. a positive rate; a non-positive
    return value means no decay is certified.  ``alpha, beta`` (1/time) and
    ``ell`` (dimensionless) must be >= 0.
    """
    alpha = validate.number("alpha", alpha, low=0.0)
    beta = validate.number("beta", beta, low=0.0)
    ell = validate.number("ell", ell, low=0.0)
    return 2.0 * alpha - 2.0 * beta * ell


def perturbed_decay_bound(V_T, t, alpha, beta, ell, T=0.0):
    """``V(T) exp(-perturbed_decay_rate(alpha, beta, ell) (t - T))`` for ``t >= T``.

    Theorem th:perpbound_convergence; ``V_T`` velocity^2, ``t``, ``T`` time.
    """
    V_T = array("V_T", V_T)
    T = validate.number("T", T, low=0.0)
    t = array("t", t, low=T)
    return scalar_or_array(V_T * np.exp(-perturbed_decay_rate(alpha, beta, ell) * (t - T)))


def max_tolerable_ell(alpha, beta):
    """``alpha / beta``: supremum of admissible ``ell`` in Theorem th:perpbound_convergence.

    Also the perturbation ratio ``|Delta_i| <= eps_i |v_i_perp|``, ``eps_i <= ell``, of the
    last theorem of section 3.  ``inf`` for ``beta = 0``.
    """
    alpha = validate.number("alpha", alpha, low=0.0)
    beta = validate.number("beta", beta, low=0.0)
    return math.inf if beta == 0.0 else alpha / beta


def omega_decay_rate(S, I, N, alpha, beta):
    """``2 (alpha - beta (S - N I))``: rate from eq. (decayperp), Theorem th:suff_cond_consensus.

    ``dV/dt <= -2 a V + 2 beta (S - N I - alpha/beta) V``, so ``V`` decays at least
    like ``exp(-rate t)``; consensus is certified when this stays >= a positive
    constant.  ``S = max_i sum_j omega_ij``, ``I = min_ij omega_ij`` (>= 0).
    """
    S = validate.number("S", S, low=0.0)
    I = validate.number("I", I, low=0.0)
    N = n_agents(N)
    alpha = validate.number("alpha", alpha, low=0.0)
    beta = validate.number("beta", beta, low=0.0)
    return 2.0 * (alpha - beta * (S - N * I))


def stochastic_corollary_condition(vartheta, N, alpha, beta):
    """First corollary of section 4: ``vartheta > (beta - alpha)/(N beta)`` for a symmetric
    stochastic ``omega`` with ``min omega_ij >= vartheta > 0``.  Returns bool."""
    vartheta = validate.number("vartheta", vartheta, low=0.0, low_open=True)
    N = n_agents(N)
    alpha = validate.number("alpha", alpha, low=0.0)
    beta = validate.number("beta", beta, low=0.0, low_open=True)
    return bool(vartheta > (beta - alpha) / (N * beta))


def phi_corollary_condition(N, alpha, beta, eta_min):
    """Corollary cor:phi_consensus, eq. (betaalpha): ``1 <= N beta/alpha <= eta(t)`` for all t.

    ``eta_min = inf_t eta(t)``.  Returns bool.  (NOTES.md: with the paper's
    ``eta = max_i sum_j phi`` the row sums are <= 1, so vbar is not conserved.)
    """
    N = n_agents(N)
    alpha = validate.number("alpha", alpha, low=0.0, low_open=True)
    beta = validate.number("beta", beta, low=0.0)
    eta_min = validate.number("eta_min", eta_min, low=0.0, allow_inf=True)
    ratio = N * beta / alpha
    return bool(1.0 <= ratio <= eta_min)
