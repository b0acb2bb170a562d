"""Figure 12 (beyond the paper, issue 17): which agents are controlled when."""
from __future__ import annotations

import pandas as pd

from .. import checks, experiments
from . import Check, Figure
from ._text import pct

#: the sparse optimum "controls few agents at a time" when, on every member where it
#: acts at all, it controls at most this share of the agent-time (mean over steps of
#: the controlled share) and less than half the quadratic optimum's share; a feedback
#: of the paper controls every agent all the time (share 1), the farthest-agent one 1/N
SPARSE_SHARE = 0.25


def sparse_few(runs: pd.DataFrame) -> checks.Verdict:
    """The l1 optimum's controlled share of agent-time, against the quadratic optimum's."""
    m = checks.Measured()
    share = runs.pivot(index="member", columns="strategy", values="controlled_mean")
    active = runs.pivot(index="member", columns="strategy", values="controlled_active")
    median = runs.pivot(index="member", columns="strategy", values="controlled_median")
    for s in ("opt_sparse", "opt_quadratic", "farthest", "total"):
        m["mean controlled share", s] = float(share[s].mean())
        m["median over time of the controlled share", s] = float(median[s].median())
        m["share while active", s] = float(active[s][share[s] > 0].mean()
                                           if (share[s] > 0).any() else 0.0)
    acts = share.opt_sparse > 0
    m["members where the sparse optimum acts"] = int(acts.sum())
    good = (share.opt_sparse <= SPARSE_SHARE) & (share.opt_sparse < 0.5 * share.opt_quadratic)
    ok = int((good | ~acts).sum())
    m["members with a sparse control"] = ok
    return checks.Verdict(checks.status_of(ok, len(share)), m,
                      f"on every member the sparse optimum controls at most {SPARSE_SHARE:g} "
                      "of the agent-time and less than half the quadratic optimum's share "
                      "(agent i controlled when |u_i| > 1e-8)")


SPARSE_FEW = Check(
    "sparse_few_agents", "The sparse optimum controls few agents at a time",
    run=lambda ctx: sparse_few(ctx.data(experiments.OPTIMAL)["runs"]),
    why="CFPT's \"sparse is better\": the group-l1 cost selects few agents to control")

CHECKS = (SPARSE_FEW,)


def _key(res) -> str:
    m = res.verdict(SPARSE_FEW).measured
    return (f"sparse optimum controls {pct(m['mean controlled share', 'opt_sparse'])} of the "
            f"agent-time (quadratic optimum {pct(m['mean controlled share', 'opt_quadratic'])}, "
            f"farthest agent {pct(m['mean controlled share', 'farthest'])}); while active "
            f"{pct(m['share while active', 'opt_sparse'])} of the agents")


FIGURE = Figure(
    number=12, label="beyond:sparsity", claim="the sparse optimum controls few agents",
    caption="(not in the paper) Which agents are controlled when (|u_i| > 1e-8, shade "
            "|u_i|): sparse optimum, farthest-agent feedback and local feedback (R = 1), one "
            "initial condition outside the certified region.",
    experiments=(experiments.OPTIMAL,), checks=(SPARSE_FEW,), key_number=_key,
    prose="Beyond the paper; numbers in the section \"Beyond the paper: optimal control\".")
