"""Figure 11 (beyond the paper, issue 17): what consensus costs, per strategy.

Verdicts from the ``optimal`` experiment's table (one row per strategy and
member, ``experiments/optimal.py``): the open-loop optimum against every
feedback it could have started from, the receding-horizon cost against the
optimum and the best feedback, and which strategies reach consensus.  The
report section "Beyond the paper: optimal control" is declared here too.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from .. import checks, experiments
from . import Check, Claim, Figure, Section, fig12
from ._text import fmt, pct, table

#: relative slack of J_opt <= J_feedback: the optimum starts from the cheapest
#: admissible feedback's realised control (stage grid), whose J it reproduces to
#: round-off (~1e-15 relative), and every solver is monotone; 1e-12 is round-off only
ROUNDOFF = 1e-12
COSTS = ("quadratic", "sparse")


def _wide(runs: pd.DataFrame, column: str) -> pd.DataFrame:
    """member x strategy table of one column (strategies in recorded order)."""
    order = list(dict.fromkeys(runs.strategy))
    return runs.pivot(index="member", columns="strategy", values=column)[order]


def _best_feedback(runs: pd.DataFrame, cost: str, M) -> pd.Series:
    """Per member, the cheapest admissible feedback's J for ``cost`` (|u| <= M when bounded)."""
    fb = runs[runs.kind == "feedback"]
    if cost == "sparse" and M is not None:
        fb = fb[fb.max_u <= M]
    return fb.groupby("member")[f"J_{cost}"].min()


def optimum_below(runs: pd.DataFrame, M) -> checks.Verdict:
    """On every member, each optimum costs at most every (admissible) feedback."""
    m, ok, total = checks.Measured(), 0, 0
    for cost in COSTS:
        opt = runs[runs.strategy == f"opt_{cost}"].set_index("member")[f"J_{cost}"]
        best = _best_feedback(runs, cost, M).reindex(opt.index)
        start = runs[runs.strategy == f"opt_{cost}"].set_index("member").J_start
        good = opt <= best * (1 + ROUNDOFF)
        ok, total = ok + int(good.sum()), total + len(opt)
        gain = 1.0 - opt / best
        m["members", cost] = len(opt)
        m["violations", cost] = int((~good).sum())
        m["median relative saving", cost] = float(gain.median())
        m["min relative saving", cost] = float(gain.min())
        m["max |J_start - J_best| / J_best", cost] = float(((start - best) / best).abs().max())
    fb = runs[runs.kind == "feedback"]
    m["feedback runs above M (not admissible sparse starts)"] = (
        0 if M is None else int((fb.max_u > M).sum()))
    return checks.Verdict(checks.status_of(ok, total), m,
                      "on every member, J of the optimum (each cost) <= the smallest J of "
                      f"the feedbacks admissible for it, up to {ROUNDOFF:g} relative round-off")


def rivals(strategy: str, R_mpc: float, feedbacks) -> list:
    """The feedbacks with the same information as ``strategy`` (issue 23): the local
    feedbacks of radius ``R_mpc`` for the decentralised receding horizon, the
    centralised feedbacks (every feedback that is not local) for the others."""
    local = [f for f in feedbacks if f.startswith("local_")]
    if strategy == "mpc_local":
        return [f for f in local if f.endswith(f"_R{R_mpc:g}")]
    return [f for f in feedbacks if f not in local]


def mpc_between(runs: pd.DataFrame, R_mpc: float) -> checks.Verdict:
    """Receding horizon (quadratic cost) between the quadratic optimum and the best
    feedback of the same information (:func:`rivals`)."""
    m, ok, total = checks.Measured(), 0, 0
    opt = runs[runs.strategy == "opt_quadratic"].set_index("member").J_quadratic
    Jw = _wide(runs, "J_quadratic").reindex(opt.index)
    fb = list(runs[runs.kind == "feedback"].strategy.unique())
    for label in ("mpc", "mpc_local"):
        best = Jw[rivals(label, R_mpc, fb)].min(axis=1)
        J = Jw[label]
        below, above = J < opt * (1 - ROUNDOFF), J > best * (1 + ROUNDOFF)
        good = ~below & ~above
        ok, total = ok + int(good.sum()), total + len(J)
        m["members between", label] = int(good.sum())
        m["members below the optimum", label] = int(below.sum())
        m["members above the best feedback", label] = int(above.sum())
        m["median (J - J_opt) / (J_best - J_opt)", label] = float(
            ((J - opt) / (best - opt)).median())
    return checks.Verdict(checks.status_of(ok, total), m,
                      "on every member, J_opt <= J_mpc <= min J of the feedbacks with the same "
                      "information (quadratic cost): centralised feedbacks for `mpc`, the "
                      f"local feedbacks of radius {R_mpc:g} for `mpc_local`")


def consensus(runs: pd.DataFrame, threshold: float, R_mpc: float) -> checks.Verdict:
    """Consensus share per strategy; the members where a new strategy fails although a
    feedback of the same information (:func:`rivals`) succeeds (reported, not tuned away)."""
    m = checks.Measured()
    reached = _wide(runs, "V_T") <= threshold
    fb = list(runs[runs.kind == "feedback"].strategy.unique())
    worse = 0
    for s in reached.columns:
        m["consensus share", s] = float(reached[s].mean())
        if s not in fb:
            n = int((reached[rivals(s, R_mpc, fb)].any(axis=1) & ~reached[s]).sum())
            m["fails where a feedback of equal information succeeds", s] = n
            worse += n
    return checks.Verdict(checks.REPRODUCED if worse == 0 else checks.PARTIAL, m,
                      f"V(T) <= {threshold:g} per strategy and member; the MPC and optimal "
                      "strategies should reach consensus wherever a feedback with the same "
                      "information does (centralised feedbacks for the centralised ones, the "
                      f"local feedbacks of radius {R_mpc:g} for `mpc_local`)")


OPTIMUM_BELOW = Check(
    "optimum_below_feedbacks", "The optimum costs no more than any feedback",
    run=lambda ctx: optimum_below(ctx.data(experiments.OPTIMAL)["runs"],
                                  ctx.cfg(experiments.OPTIMAL).M),
    why="issue 17: started from a feedback's realised control the optimum's J never "
        "exceeds that feedback's J; started from the cheapest one, it is below all")
MPC_BETWEEN = Check(
    "mpc_between", "Receding horizon costs between the optimum and the best feedback",
    run=lambda ctx: mpc_between(ctx.data(experiments.OPTIMAL)["runs"],
                                ctx.cfg(experiments.OPTIMAL).R_mpc),
    why="issue 17: MPC's cost should lie between the optimum and the best feedback, "
        "or the report says that it does not")
OPTIMAL_CONSENSUS = Check(
    "optimal_consensus", "Which strategies reach consensus",
    run=lambda ctx: consensus(ctx.data(experiments.OPTIMAL)["runs"],
                              checks.THRESHOLDS["consensus_V"],
                              ctx.cfg(experiments.OPTIMAL).R_mpc),
    thresholds=("consensus_V",),
    why="a strategy that fails where a feedback succeeds must be reported")

CHECKS = (OPTIMUM_BELOW, MPC_BETWEEN, OPTIMAL_CONSENSUS)


def _key(res) -> str:
    m = res.verdict(OPTIMUM_BELOW).measured
    b = res.verdict(MPC_BETWEEN).measured
    n = fmt(m['members', 'quadratic'])
    return (f"optimum below every feedback on {fmt(m['members', 'quadratic'] - m['violations', 'quadratic'])}"
            f"/{n} members (quadratic), median saving "
            f"{pct(m['median relative saving', 'quadratic'])}; MPC between the optimum and the "
            f"best feedback of equal information on {fmt(b['members between', 'mpc'])}/{n} "
            f"(centralised), {fmt(b['members between', 'mpc_local'])}/{n} (decentralised, "
            f"against the local feedbacks of its radius)")


FIGURE = Figure(
    number=11, label="beyond:optimal", claim="optimal control is cheaper than every feedback",
    caption="(not in the paper) Cost J (quadratic) against the time to V <= 1e-5 per "
            "strategy: ensemble medians with interquartile bars, inside and outside the "
            "region certified for the uncontrolled model.",
    experiments=(experiments.OPTIMAL,), checks=(OPTIMUM_BELOW, MPC_BETWEEN),
    shown=(OPTIMAL_CONSENSUS,), key_number=_key,
    prose="Beyond the paper; numbers in the section \"Beyond the paper: optimal control\".")


def quartiles(a) -> np.ndarray:
    """Quartiles (25, 50, 75 %) of values that may be inf (never reached): inf is
    ordered last and a quartile interpolating into it is inf."""
    a = np.where(np.isinf(np.asarray(a, dtype=float)), 1e300, a)
    q = np.quantile(a, [0.25, 0.5, 0.75])
    return np.where(q > 1e290, np.inf, q)  # any positive weight on a never-reached value


def _iqr(a) -> str:
    q = quartiles(a)
    return f"{fmt(q[1])} [{fmt(q[0])}, {fmt(q[2])}]"


def _strategy_rows(runs: pd.DataFrame, threshold: float) -> list:
    rows = []
    for (s, inside), sub in runs.groupby(["strategy", "inside"], sort=False):
        rows.append([f"`{s}`", "inside" if inside else "outside",
                     fmt(float((sub.V_T <= threshold).mean())), _iqr(sub.J_quadratic),
                     _iqr(sub.J_sparse), _iqr(sub.t_consensus), fmt(sub.controlled_mean.mean()),
                     fmt(sub.controlled_active.mean())])
    return rows


def _beyond(res) -> str:
    c = res.ctx.cfg(experiments.OPTIMAL)
    runs = res.ctx.data(experiments.OPTIMAL)["runs"]
    thr = checks.THRESHOLDS["consensus_V"]
    ob = res.verdict(OPTIMUM_BELOW).measured
    mb = res.verdict(MPC_BETWEEN).measured
    cs = res.verdict(OPTIMAL_CONSENSUS).measured
    sp = res.verdict(fig12.SPARSE_FEW).measured
    fails = [(s, v) for s, v in cs.series("fails where a feedback of equal information succeeds")
             if v]
    between = all(mb["members below the optimum", s] == 0
                  and mb["members above the best feedback", s] == 0 for s in ("mpc", "mpc_local"))
    head = (f"The paper's second open question (concluding remarks): consensus under a control "
            f"computed by an optimality principle. Cost J = int_0^T [V + nu L(u)] dt, L = (1/N) "
            f"sum |u_i|^2 (quadratic) or (1/N) sum |u_i| (sparse), nu = {fmt(c.nu)}, T = "
            f"{fmt(c.t_end)}, dt = {fmt(c.dt)}, N = {c.N}, d = {c.d}, {c.size} initial "
            f"conditions (half inside the region Theorem thm:hhk certifies without control, "
            f"V0 = {fmt(c.inside_factor)} x the bound, half at V0 = {fmt(c.V0_outside)}; X0 "
            f"log-uniform in [{fmt(c.X0_range[0])}, {fmt(c.X0_range[1])}]). Every feedback "
            f"has gain 1. MPC: H = {fmt(c.H)}, tau = {fmt(c.tau)} (decentralised: radius "
            f"{fmt(c.R_mpc)}, tau = {fmt(c.tau_local)}). The sparse optimum is bounded by "
            f"|u_i| <= M = {fmt(c.M)}; the optima are computed with the exact discrete "
            f"adjoint of RK4 (`engine/optimal.py`), started from the cheapest feedback.")
    verdicts = (
        f"The quadratic optimum saves a median {pct(ob['median relative saving', 'quadratic'])} "
        f"(least {pct(ob['min relative saving', 'quadratic'])}) of the cheapest feedback's "
        f"cost, the sparse optimum {pct(ob['median relative saving', 'sparse'])} of the "
        f"cheapest feedback's sparse cost; violations: "
        f"{fmt(ob['violations', 'quadratic'])} and {fmt(ob['violations', 'sparse'])}. "
        + ("MPC's cost lies between the optimum and the best feedback on every member. "
           if between else
           "MPC's cost does **not** always lie between the optimum and the best feedback: "
           + "; ".join(f"`{s}` below the optimum on {fmt(mb['members below the optimum', s])}, "
                       f"above the best feedback on "
                       f"{fmt(mb['members above the best feedback', s])} members"
                       for s in ("mpc", "mpc_local")) + ". ")
        + (("Strategies failing to reach consensus by T where a feedback of the same "
            "information succeeds: "
            + ", ".join(f"`{s}` on {fmt(v)} member(s)" for s, v in fails) + ". ")
           if fails else "Every MPC and optimal run reaches consensus wherever a feedback of "
           "the same information does. ")
        + f"The sparse optimum controls on average {pct(sp['mean controlled share', 'opt_sparse'])} "
        f"of the agent-time (quadratic optimum: {pct(sp['mean controlled share', 'opt_quadratic'])}), "
        f"{'but' if sp['share while active', 'opt_sparse'] > fig12.SPARSE_SHARE else 'and'} "
        f"while it acts it acts on {pct(sp['share while active', 'opt_sparse'])} of the agents"
        + (": it is sparse in time more than across agents (figure 12)."
           if sp['share while active', 'opt_sparse'] > fig12.SPARSE_SHARE else "."))
    tab = table(["strategy", "region", "consensus share", "J quadratic, median [IQR]",
                 "J sparse, median [IQR]", "time to V <= 1e-5, median [IQR]",
                 "controlled share", "share while active"], _strategy_rows(runs, thr))
    return "\n\n".join([head, verdicts, tab])


SECTIONS = (Section("Beyond the paper: optimal control", (), prose=_beyond),)

CLAIMS = (
    Claim("optimal_control", "(beyond the paper) Optimal and receding-horizon control reach "
          "consensus at a lower cost than the paper's feedbacks",
          "concluding remarks: \"Another natural extension of our work would be to consider "
          "the consensus emergence problem, under a decentralized control computed via an "
          "optimality-based approach\"", (11, 12),
          (OPTIMUM_BELOW, MPC_BETWEEN, fig12.SPARSE_FEW)),
)
