"""Inputs shared by several declarations: the theoretical bounds of the region
experiments and their controller forms."""
from __future__ import annotations

from .. import theory
from .. import experiments
from ..experiments import regions


def two_bound(ctx):
    """``bound(X0, R)`` of figure 6: the exact worst-direction two-agent criterion
    (``theory.two_agent_v0_max_worst``, equal to Theorem HaHaKimExtended for N = 2)."""
    c = ctx.cfg(experiments.REGIONS2)
    return lambda X0, R: theory.two_agent_v0_max_worst(X0, R=R, gamma=c.gamma)


def many_bound(ctx, experiment=experiments.REGIONS20):
    """``bound(X0, R)`` of figure 7: Theorem HaHaKimExtended, chi family
    (``theory.local_v0_max``)."""
    c = ctx.cfg(experiment)
    return lambda X0, R: theory.local_v0_max(X0, c.N, R, c.gamma)


def many_kink(ctx, experiment=experiments.REGIONS20):
    """X0 where the bound's integrand switches (sqrt(2 N X0) = R), for quadrature."""
    N = ctx.cfg(experiment).N
    return lambda R: (R * R / (2 * N),)


FORMS = tuple(regions.MANY.forms)
"""Controller forms of the N = 20 maps (the quick preset inherits them): one check per form."""


PRIMARY = "mean"
"""The paper's simulated controller: the claims of figures 7 and 8 are judged on it."""
