"""Figure 2 (fig:12): X(t) and V(t) of the leader runs; V decays at least at the proven rate 2q."""
from __future__ import annotations

from .. import checks as Ck
from . import Check, Figure
from ._text import fmt
from .fig01 import leader_q

CHECKS = (
    Check("leader_rate", "Decay at least at the proven rate",
          run=lambda ctx: Ck.proven_rate_respected(ctx.data("leader"), leader_q(ctx), "q",
                                                   gain=2.0),
          thresholds=("rate_floor", "rate_tol"),
          why="V(t) <= V(s) exp(-2 q (t - s)) holds from every state (section 4 with the "
              "section 6 convention, gamma = 1), so between any two saved frames"),
    Check("leader_X_bound", "X(t) within the bound of the proofs",
          run=lambda ctx: Ck.position_bound(
              ctx.data("leader"), {k: c.q * c.gamma for k, c in ctx.cfg("leader").runs},
              {k: f"q={q:g}" for k, q in leader_q(ctx).items()}),
          thresholds=("position_rtol",),
          why="figure 2 plots X(t); with V <= V0 exp(-2 q t) and d sqrt X/dt <= sqrt V the "
              "theory bounds X for all times, so the flock stays bounded and X converges"),
)


def _key(res) -> str:
    m = res.verdict("leader_rate").measured
    return "min rate of V = " + ", ".join(
        f"{fmt(v)} >= 2q = {fmt(m['rate_proven', t])}" for t, v in m.series("rate_min_local"))


FIGURE = Figure(
    number=2, label="fig:12", claim="V decays; at least at the proven rate 2q",
    caption="Leader-based feedback control: evolution of X(t) and V(t) for the simulations of "
            "figure 1.",
    experiments=("leader",), checks=("leader_consensus", "leader_slower", "leader_rate", "leader_X_bound"),
    key_number=_key,
    prose="X(t) and V(t) of the runs of figure 1 with the proven bound V0 exp(-2 q t). "
          "`rate_min_local` is the smallest rate -d log V/dt between two saved frames, "
          "`rate_fit` the least-squares rate of log V (frames with V >= rate_floor). X(t) is "
          "checked against sqrt X(t) <= sqrt X0 + sqrt V0 (1 - exp(-q t)) / q; `X_T_over_limit` "
          "is X(T) over the bound's limit (sqrt X0 + sqrt V0 / q)^2.")
