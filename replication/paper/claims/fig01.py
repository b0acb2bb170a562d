"""Figure 1 (fig:1): leader feedback gives consensus for every q; a weaker leader is slower."""
from __future__ import annotations

from .. import checks as Ck
from . import Check, Claim, Figure
from ._text import fmt, join


def leader_q(ctx, name: str = "leader") -> dict:
    """run label -> leader weight q of the recorded leader runs (or ensemble)."""
    return {r[0]: r[1].q for r in ctx.cfg(name).runs}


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
    Check("leader_ensemble_consensus", "Consensus for every q on 100 initial conditions",
          run=lambda ctx: Ck.ensemble_consensus(ctx.data("leader_ensemble"),
                                                leader_q(ctx, "leader_ensemble"), "q"),
          thresholds=("consensus_V", "rate_floor", "rate_tol"),
          why="\"independently of the initial configuration\": one initial condition cannot "
              "show it; the ensemble spreads (X0, V0) over two decades each"),
    Check("leader_ensemble_slower", "Weaker leader slower, member by member",
          run=lambda ctx: Ck.ensemble_ordering(ctx.data("leader_ensemble"),
                                               leader_q(ctx, "leader_ensemble"), "q"),
          thresholds=("consensus_V",),
          why="the ordering of figure 1 on one initial condition could be luck; every "
              "member of the ensemble runs under every q"),
)

FIGURE = Figure(
    number=1, label="fig:1", claim="consensus for every q; weaker leader slower",
    caption="Leader-based feedback control, 100 agents, trajectories for four leader weights q: "
            "as the strength of the leader is increased, convergent behaviour is improved.",
    experiments=("leader",), evidence=("leader_ensemble",),
    checks=("leader_consensus", "leader_slower", "leader_ensemble_consensus",
            "leader_ensemble_slower"),
    key_number=lambda res: "t(V <= 1e-5) = " + join(
        res.verdict("leader_slower").measured.series("t_consensus")) + "; ensemble of "
        + _ensemble(res))


def _ensemble(res) -> str:
    m = res.verdict("leader_ensemble_consensus").measured
    o = res.verdict("leader_ensemble_slower").measured
    return (f"{fmt(o['members'])}: in consensus " + ", ".join(
        f"{fmt(n)}/{fmt(m['members', t])} ({t})" for t, n in m.series("in_consensus"))
        + ", median t = " + join(m.series("t_consensus_median"))
        + f", strictly ordered {fmt(o['members_strictly_ordered'])}/{fmt(o['members'])}")

CLAIMS = (
    Claim("leader_consensus", "Leader feedback gives consensus for every 0 < q <= 1",
          "section 6: \"for 0 < q <= 1, the system will converge to consensus independently "
          "of the initial configuration\"", (1, 2), ("leader_consensus", "leader_ensemble_consensus")),
    Claim("leader_slower", "The weaker the leader, the longer consensus takes",
          "section 6: \"the weaker the influence of the leader, the longer the flock takes to "
          "reach consensus\"", (1, 2), ("leader_slower", "leader_ensemble_slower")),
)
