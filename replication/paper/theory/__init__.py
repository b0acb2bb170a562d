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

from .decay import (leader_decay_bound, leader_decay_bound_conjugate, max_tolerable_ell,
                    omega_decay_rate, perturbed_decay_bound, perturbed_decay_rate,
                    phi_corollary_condition, stochastic_corollary_condition, total_decay_bound)
from .regions import (BOUNDARY_KINDS, boundary_curve, extended_consensus,
                      extended_integral_chi, extended_integral_psi_eps,
                      extended_integral_psi_R_theta, extended_v0_max, extended_v0_max_quad,
                      hhk_consensus, hhk_integral, hhk_v0_max, integral, local_v0_max,
                      paper_psi_R_theta_integral_as_printed,
                      paper_psi_R_theta_v0_max_as_printed, psi_eps_v0_max, psi_R_theta_v0_max)
from .two_agents import two_agent_consensus, two_agent_line_integral, two_agent_v0_max_worst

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
