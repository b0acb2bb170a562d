"""Figure 14 (beyond the paper, issue 28): cost-consensus fronts at equal information,
the comparison that needs no choice of gain.

Verdict from the ``fronts`` table (``experiments/fronts.py``: one row per radius,
family, parameter value and member): per radius R, does a front of an
optimality-based family (role ``optimal``: SDRE-local, MPC-local) dominate every
point of the local feedback (role ``rival``: both forms, every gain)?  A front
dominates a point when one of its points has a consensus share at least as high and
a median J no higher, one of them strictly (``_fair.dominated``).  A family that
ran on a subset of the members (MPC-local) is compared with the local points
computed on that subset.  The same function judges the learned feedback (role
``learned``) once its family is recorded.
"""
from __future__ import annotations

from .. import checks, experiments
from ..experiments.fronts import LEARNED, OPTIMAL, RIVAL
from . import Check, Claim, Figure
from ._fair import dominated, front
from ._text import fmt

#: per-radius quantity of :func:`fronts_dominate`
SOME = "some candidate front dominates"


def fronts_dominate(runs, threshold: float, roles=(OPTIMAL,)) -> checks.Verdict:
    """Per radius: whether the front of some family of ``roles`` dominates every
    local-feedback point (on that family's members).  Every radius: reproduced; none:
    not reproduced; otherwise partial (also not reproduced if no such family ran)."""
    m, oks = checks.Measured(), []
    for R in sorted(float(r) for r in runs.R.unique()):
        at = runs[runs.R == R]
        rivals = at[at.role == RIVAL]
        cands = list(dict.fromkeys(at[at.role.isin(roles)].family))
        some = False
        for fam in cands:
            rows = at[at.family == fam]
            members = sorted(rows.member.unique())
            pts = front(rows, threshold)
            local = front(rivals, threshold, members)
            dom = dominated(pts, local)
            ok = bool(len(local)) and bool(dom.all())
            tag = f"{fam},R={R:g}"
            m["members", tag] = len(members)
            m["points", tag] = len(pts)
            m["highest share", tag] = float(pts.share.max())
            m["lowest median J", tag] = float(pts.median_J.min())
            m["local-feedback points", tag] = len(local)
            m["of them dominated", tag] = int(dom.sum())
            m["front dominates", tag] = ok
            m["undominated local points", tag] = ", ".join(
                f"{r.family} gain {r.value:.3g}" for r in local[~dom.to_numpy()].itertuples()) \
                or "none"
            some |= ok
        if cands:
            m[SOME, f"R={R:g}"] = some
            oks.append(some)
    status = checks.status_of(sum(oks), len(oks)) if oks else checks.NOT_REPRODUCED
    return checks.Verdict(status, m,
                          f"per radius: the front (consensus share V(T) <= {threshold:g}, "
                          f"median J) of some {'/'.join(roles)} family dominates every "
                          "local-feedback point, both forms, every gain (Pareto: share at "
                          "least as high and median J no higher, one strictly), on that "
                          "family's members")


def _runs(ctx):
    return ctx.data(experiments.FRONTS)


def learned_present(runs) -> bool:
    """Whether a learned family is recorded in the fronts table."""
    return bool((runs.role == LEARNED).any())


FRONTS = Check(
    "fronts_dominate", "A decentralised optimality-based family's cost-consensus front "
    "dominates every local-feedback point",
    run=lambda ctx: fronts_dominate(_runs(ctx), checks.THRESHOLDS["consensus_V"]),
    thresholds=("consensus_V",),
    why="issue 28: the comparison that needs no choice of gain; a family helps only if it "
        "buys more consensus for no more cost than every gain of the paper's feedback")

CHECKS = (FRONTS,)


def _key(res) -> str:
    m = res.verdict(FRONTS).measured
    return "front dominates every local-feedback point: " + ", ".join(
        f"{fmt(v)} ({t})" for t, v in m.series("front dominates"))


FIGURE = Figure(
    number=14, label="beyond:fronts",
    claim="an optimality-based decentralised front dominates the local feedback's",
    caption="(not in the paper) Consensus share against median cost of each decentralised "
            "family over its parameter, one panel per sensing radius.",
    experiments=(experiments.FRONTS,), checks=(FRONTS,), key_number=_key,
    prose="Beyond the paper; the answer to the second open question is in the section "
          "\"Open question 2: decentralised control from an optimality principle\".")

CLAIMS = (
    Claim("fronts", "(beyond the paper) At every radius a decentralised control from an "
          "optimality principle reaches a higher consensus share at no higher median cost "
          "than the local feedback at any gain",
          "concluding remarks: \"the consensus emergence problem, under a decentralized "
          "control computed via an optimality-based approach\"", (14,), (FRONTS,)),
)

