"""Figure 1 (fig:1): leader feedback gives consensus for every q; a weaker leader is slower."""
from __future__ import annotations

from typing import Mapping

import numpy as np

from .. import experiments
from ..checks import (NOT_REPRODUCED, PARTIAL, REPRODUCED, Measured, Verdict, all_reach_consensus,
                      faster_with, first_hits, median, ordered, panel, quantiles, threshold_value)
from . import Check, Claim, Figure
from ._text import fmt, join


def ensemble_consensus(runs: Mapping, values: Mapping[str, float], what: str,
                       gain: float = 2.0, thresholds: Mapping | None = None) -> Verdict:
    """Every member of a seeded ensemble reaches consensus, and V respects the proven
    decay ``V(t) <= V0 exp(-gain * value * t)`` at every saved frame.

    ``runs[label]``: a batched run (``V`` of shape (members, frames)); the horizon of
    each setting is where that bound forces ``V <= consensus_V`` for every member,
    so consensus by T is the bound's prediction.  Frames with ``V < rate_floor``
    (round-off) are not compared.  Reports the distribution (min / median / max)
    of the consensus times.  All members in consensus and the bound held:
    reproduced; all in consensus only: partial; otherwise not reproduced.
    """
    thr, floor, tol = (threshold_value(k, thresholds)
                       for k in ("consensus_V", "rate_floor", "rate_tol"))
    measured, all_in, bound_ok = Measured(), True, True
    for k in ordered(values):
        r = runs[k]
        t, V = np.asarray(r.t, float), np.atleast_2d(np.asarray(r.V, float))
        tag = panel(what, values[k])
        bound = V[:, :1] * np.exp(-(gain * float(values[k]) - tol) * t)[None, :]
        use = (V >= floor) & (t > 0)[None, :]
        ratio = float(np.max(np.where(use, V / bound, 0.0)))
        times = first_hits(t, V, thr)
        n_ok = int(np.isfinite(times).sum())
        measured["members", tag] = V.shape[0]
        measured["in_consensus", tag] = n_ok
        measured["T", tag] = float(t[-1])
        quantiles(measured, "t_consensus", tag, times)
        measured["max_V_over_bound", tag] = ratio
        all_in &= n_ok == V.shape[0]
        bound_ok &= ratio <= 1.0
    status = REPRODUCED if all_in and bound_ok else (PARTIAL if all_in else NOT_REPRODUCED)
    return Verdict(status, measured,
                   f"every member reaches V <= {thr:g} by T, and V(t) <= V0 exp(-({gain:g} "
                   f"{what} - {tol:g}) t) at every saved frame with V >= {floor:g} (consensus "
                   "only: partial)")


def ensemble_ordering(runs: Mapping, values: Mapping[str, float], what: str,
                      thresholds: Mapping | None = None) -> Verdict:
    """A weaker control is slower on every member of an ensemble (same members for
    every setting): per member, the consensus time strictly decreases as ``what``
    grows.  Every member: reproduced; only the median times strictly decreasing:
    partial; otherwise not reproduced."""
    thr = threshold_value("consensus_V", thresholds)
    order = ordered(values)
    T = np.stack([first_hits(runs[k].t, np.atleast_2d(np.asarray(runs[k].V, float)), thr)
                  for k in order])                       # (settings, members)
    strict = np.all(T[:-1] > T[1:], axis=0) & np.all(np.isfinite(T), axis=0)
    med = median(T, axis=1)
    med_ok = bool(np.all(med[:-1] > med[1:]))
    measured = Measured()
    for k, m in zip(order, med):
        measured["t_consensus_median", panel(what, values[k])] = float(m)
    measured["members"] = int(T.shape[1])
    measured["members_strictly_ordered"] = int(strict.sum())
    status = REPRODUCED if strict.all() else (PARTIAL if med_ok else NOT_REPRODUCED)
    return Verdict(status, measured,
                   f"for every member the first saved time with V <= {thr:g} strictly decreases "
                   f"as {what} grows (only the medians: partial)")


def leader_q(ctx, experiment=experiments.LEADER) -> dict:
    """run label -> leader weight q of the recorded leader runs (or ensemble)."""
    return {r[0]: r[1].q for r in ctx.cfg(experiment).runs}


LEADER_CONSENSUS = Check(
    "leader_consensus", "Consensus for every q",
    run=lambda ctx: all_reach_consensus(ctx.data(experiments.LEADER)),
    thresholds=("consensus_V",),
    why="section 6 claims consensus for every 0 < q <= 1; the trajectory runs start far "
        "outside the uncontrolled certified region, so consensus is the control's work")

LEADER_SLOWER = Check(
    "leader_slower", "Weaker leader slower",
    run=lambda ctx: faster_with(ctx.data(experiments.LEADER), leader_q(ctx), "q"),
    thresholds=("consensus_V",),
    why="section 6: the weaker the leader, the longer consensus takes; same initial "
        "condition for every q, so only the control differs")

LEADER_ENSEMBLE_CONSENSUS = Check(
    "leader_ensemble_consensus", "Consensus for every q on 100 initial conditions",
    run=lambda ctx: ensemble_consensus(ctx.data(experiments.LEADER_ENSEMBLE),
                                       leader_q(ctx, experiments.LEADER_ENSEMBLE), "q"),
    thresholds=("consensus_V", "rate_floor", "rate_tol"),
    why="\"independently of the initial configuration\": one initial condition cannot "
        "show it; the ensemble spreads (X0, V0) over two decades each")

LEADER_ENSEMBLE_SLOWER = Check(
    "leader_ensemble_slower", "Weaker leader slower, member by member",
    run=lambda ctx: ensemble_ordering(ctx.data(experiments.LEADER_ENSEMBLE),
                                      leader_q(ctx, experiments.LEADER_ENSEMBLE), "q"),
    thresholds=("consensus_V",),
    why="the ordering of figure 1 on one initial condition could be luck; every "
        "member of the ensemble runs under every q")

CHECKS = (LEADER_CONSENSUS, LEADER_SLOWER, LEADER_ENSEMBLE_CONSENSUS, LEADER_ENSEMBLE_SLOWER)

FIGURE = Figure(
    number=1, label="fig:1", claim="consensus for every q; weaker leader slower",
    caption="Leader-based feedback control, 100 agents, trajectories for four leader weights q: "
            "as the strength of the leader is increased, convergent behaviour is improved.",
    experiments=(experiments.LEADER,), evidence=(experiments.LEADER_ENSEMBLE,),
    checks=(LEADER_CONSENSUS, LEADER_SLOWER, LEADER_ENSEMBLE_CONSENSUS,
            LEADER_ENSEMBLE_SLOWER),
    key_number=lambda res: "t(V <= 1e-5) = " + join(
        res.verdict(LEADER_SLOWER).measured.series("t_consensus")) + "; ensemble of "
        + _ensemble(res))


def _ensemble(res) -> str:
    m = res.verdict(LEADER_ENSEMBLE_CONSENSUS).measured
    o = res.verdict(LEADER_ENSEMBLE_SLOWER).measured
    return (f"{fmt(o['members'])}: in consensus " + ", ".join(
        f"{fmt(n)}/{fmt(m['members', t])} ({t})" for t, n in m.series("in_consensus"))
            + ", median t = " + join(m.series("t_consensus_median"))
            + f", strictly ordered {fmt(o['members_strictly_ordered'])}/{fmt(o['members'])}")

CLAIMS = (
    Claim("leader_consensus", "Leader feedback gives consensus for every 0 < q <= 1",
          "section 6: \"for 0 < q <= 1, the system will converge to consensus independently "
          "of the initial configuration\"", (1, 2), (LEADER_CONSENSUS, LEADER_ENSEMBLE_CONSENSUS)),
    Claim("leader_slower", "The weaker the leader, the longer consensus takes",
          "section 6: \"the weaker the influence of the leader, the longer the flock takes to "
          "reach consensus\"", (1, 2), (LEADER_SLOWER, LEADER_ENSEMBLE_SLOWER)),
)
