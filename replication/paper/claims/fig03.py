"""Figure 3 (fig:2): total feedback under structured perturbation; larger alpha, faster consensus."""
from __future__ import annotations

from .. import experiments
from ..checks import all_reach_consensus, faster_with
from . import Check, Claim, Figure
from ._text import join


def alphas(ctx) -> dict:
    return {k: c.alpha for k, c in ctx.cfg(experiments.PERTURBED).runs}


PERTURBED_CONSENSUS = Check(
    "perturbed_consensus", "Consensus for every alpha",
    run=lambda ctx: all_reach_consensus(ctx.data(experiments.PERTURBED)),
    thresholds=("consensus_V",),
    why="the runs of figure 3 are meant to reach consensus for every alpha")

ALPHA_FASTER = Check(
    "alpha_faster", "Larger alpha faster",
    run=lambda ctx: faster_with(ctx.data(experiments.PERTURBED), alphas(ctx), "alpha"),
    thresholds=("consensus_V",),
    why="caption fig:2: the stronger the correct-information term, the faster consensus")

CHECKS = (PERTURBED_CONSENSUS, ALPHA_FASTER)

FIGURE = Figure(
    number=3, label="fig:2", claim="larger alpha, faster consensus",
    caption="Total feedback under structured perturbations (beta = 10, eps = 1e-5), "
            "trajectories for four alpha: the stronger the correct-information term, the "
            "faster consensus is achieved.",
    experiments=(experiments.PERTURBED,), checks=(PERTURBED_CONSENSUS, ALPHA_FASTER),
    key_number=lambda res: "t(V <= 1e-5) = " + join(
        res.verdict(ALPHA_FASTER).measured.series("t_consensus")))

CLAIMS = (
    Claim("alpha_faster", "Larger alpha (correct-information gain) gives faster consensus",
          "section 6 / caption fig:2: \"the stronger the correct information term is, the "
          "faster consensus is achieved\"", (3, 4), (ALPHA_FASTER,)),
)
