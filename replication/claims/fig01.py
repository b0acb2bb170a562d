"""Figure 1 (fig:1): leader feedback gives consensus for every q; a weaker leader is slower."""
from __future__ import annotations

from .. import checks as Ck
from . import Check, Claim, Figure
from ._text import join


def leader_q(ctx) -> dict:
    """run label -> leader weight q of the recorded leader runs."""
    return {lab: c.q for lab, c in ctx.cfg("leader").runs}


CHECKS = (
    Check("leader_consensus", "Consensus for every q",
          run=lambda ctx: Ck.all_reach_consensus(ctx.data("leader")),
          thresholds=("consensus_V",),
          why="section 6 claims consensus for every 0 < q <= 1; the trajectory runs start far "
              "outside the uncontrolled certified region, so consensus is the control's work"),
    Check("leader_slower", "Weaker leader slower",
          run=lambda ctx: Ck.faster_with(ctx.data("leader"), leader_q(ctx), "q"),
          thresholds=("consensus_V",),
          why="section 6: the weaker the leader, the longer consensus takes; same initial "
              "condition for every q, so only the control differs"),
)

FIGURE = Figure(
    number=1, label="fig:1", claim="consensus for every q; weaker leader slower",
    caption="Leader-based feedback control, 100 agents, trajectories for four leader weights q: "
            "as the strength of the leader is increased, convergent behaviour is improved.",
    experiments=("leader",), checks=("leader_consensus", "leader_slower"),
    key_number=lambda res: "t(V <= 1e-5) = " + join(
        res.verdict("leader_slower").measured.series("t_consensus")))

CLAIMS = (
    Claim("leader_consensus", "Leader feedback gives consensus for every 0 < q <= 1",
          "section 6: \"for 0 < q <= 1, the system will converge to consensus independently "
          "of the initial configuration\"", (1, 2), ("leader_consensus",)),
    Claim("leader_slower", "The weaker the leader, the longer consensus takes",
          "section 6: \"the weaker the influence of the leader, the longer the flock takes to "
          "reach consensus\"", (1, 2), ("leader_slower",)),
)
