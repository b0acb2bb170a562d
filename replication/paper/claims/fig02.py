"""Figure 2 (fig:12): X(t) and V(t) of the leader runs; V decays at least at the proven rate 2q."""
from __future__ import annotations

from typing import Mapping

from .. import experiments
from ..checks import (NOT_REPRODUCED, PARTIAL, REPRODUCED, Measured, Verdict, decay_rate, ordered,
                      panel, position_bound, threshold_value)
from . import Check, Figure
from ._text import fmt
from .fig01 import leader_q
from .fig01 import LEADER_CONSENSUS, LEADER_SLOWER


def proven_rate_respected(runs: Mapping, values: Mapping[str, float], what: str,
                          gain: float = 2.0, thresholds: Mapping | None = None,
                          bound_name: str = "proven") -> Verdict:
    """Measured decay of V against the rate ``gain * value`` (leader: ``2 q``).

    The bound ``V(t) <= V(s) exp(-2 q (t - s))`` holds from every state (the system
    is autonomous), so it must hold between any two saved frames: the smallest
    frame-to-frame rate must be ``>= 2 q - rate_tol`` (reproduced).  If only the
    least-squares rate respects it: partial.  Otherwise: not reproduced.
    """
    floor, tol = threshold_value("rate_floor", thresholds), threshold_value("rate_tol", thresholds)
    measured, ok_local, ok_fit = Measured(), [], []
    for k in ordered(values):
        r = decay_rate(runs[k], floor)
        bound = gain * float(values[k])
        tag = panel(what, values[k])
        measured["rate_fit", tag] = r["fit"]
        measured["rate_min_local", tag] = r["min_local"]
        measured[f"rate_{bound_name}", tag] = bound
        ok_local.append(r["min_local"] >= bound - tol)
        ok_fit.append(r["fit"] >= bound - tol)
    status = REPRODUCED if all(ok_local) else (PARTIAL if all(ok_fit) else NOT_REPRODUCED)
    return Verdict(status, measured,
                   f"-d log V/dt over the frames with V >= {floor:g}: smallest frame-to-frame "
                   f"rate >= {gain:g} {what} - {tol:g} for every run (only the least-squares "
                   "rate: partial)")


LEADER_RATE = Check(
    "leader_rate", "Decay at least at the proven rate",
    run=lambda ctx: proven_rate_respected(ctx.data(experiments.LEADER), leader_q(ctx), "q",
                                          gain=2.0),
    thresholds=("rate_floor", "rate_tol"),
    why="V(t) <= V(s) exp(-2 q (t - s)) holds from every state (section 4 with the "
        "section 6 convention, gamma = 1), so between any two saved frames")

LEADER_X_BOUND = Check(
    "leader_X_bound", "X(t) within the bound of the proofs",
    run=lambda ctx: position_bound(
        ctx.data(experiments.LEADER),
        {k: c.q * c.gamma for k, c in ctx.cfg(experiments.LEADER).runs},
        {k: panel("q", q) for k, q in leader_q(ctx).items()}),
    thresholds=("position_rtol",),
    why="figure 2 plots X(t); with V <= V0 exp(-2 q t) and d sqrt X/dt <= sqrt V the "
        "theory bounds X for all times, so the flock stays bounded and X converges")

CHECKS = (LEADER_RATE, LEADER_X_BOUND)


def _key(res) -> str:
    m = res.verdict(LEADER_RATE).measured
    return "min rate of V = " + ", ".join(
        f"{fmt(v)} >= 2q = {fmt(m['rate_proven', t])}" for t, v in m.series("rate_min_local"))


FIGURE = Figure(
    number=2, label="fig:12", claim="V decays; at least at the proven rate 2q",
    caption="Leader-based feedback control: evolution of X(t) and V(t) for the simulations of "
            "figure 1.",
    experiments=(experiments.LEADER,),
    checks=(LEADER_CONSENSUS, LEADER_SLOWER, LEADER_RATE, LEADER_X_BOUND),
    key_number=_key,
    prose="X(t) and V(t) of the runs of figure 1 with the proven bound V0 exp(-2 q t). "
          "`rate_min_local` is the smallest rate -d log V/dt between two saved frames, "
          "`rate_fit` the least-squares rate of log V (frames with V >= rate_floor). X(t) is "
          "checked against sqrt X(t) <= sqrt X0 + sqrt V0 (1 - exp(-q t)) / q; `X_T_over_limit` "
          "is X(T) over the bound's limit (sqrt X0 + sqrt V0 / q)^2.")
