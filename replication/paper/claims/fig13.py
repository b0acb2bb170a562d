"""Figure 13 and the report section "Open question 2" (beyond the paper, issue 23):
decentralised control from an optimality principle, at equal information.

Verdicts from the ``fair`` experiment's table (one row per cohort, strategy and
member, ``experiments/fair.py``), per cohort N and radius R, for each
optimality-based decentralised control (SDRE-local, MPC-local) against the local
feedbacks of the same radius, both forms, at the paper's gain and at the tuned one:
(a) it reaches consensus wherever one of them does, (b) it costs less, on the median
and on every member, (c) the share of the gap to the centralised optimum it closes.
Centralised strategies are judged against the centralised feedbacks only.  Figure
13's verdict compares the 80 % contours of the ``fair_regions`` maps.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from .. import checks, experiments, paths
from . import Check, Claim, Figure, Section
from ._fair import consensus_cover, cost_less, gap_share, wide
from ._regions import grid
from ._text import fmt, pct, table
from .fig08 import contour_area, contour_pair

CANDIDATES = ("sdre_local", "mpc_local")
RIVAL_FAMILIES = ("local_mean", "local_symmetric")
CENTRAL_CANDIDATES = ("sdre", "mpc")
CENTRAL_RIVALS = ("total", "leader", "perturbed")
OPTIMUM = "optimum"
#: relative slack of J_opt <= J_feedback (round-off only, as figure 11's)
ROUNDOFF = 1e-12
SDRE_FORM = "sdre"
LOCAL_FORMS = ("mean", "symmetric")


def _panel(family: str, R: float, N: int) -> str:
    return f"{family},R={R:g},N={N}" if not math.isnan(R) else f"{family},N={N}"


def comparisons(runs: pd.DataFrame):
    """(N, R, candidate, rivals, runs of the cohort) for every decentralised candidate
    and radius, and (N, nan, candidate, rivals, runs) for the centralised ones."""
    out = []
    for N, sub in runs.groupby("N", sort=True):
        radii = sorted(float(R) for R in sub.R.dropna().unique())
        for R in radii:
            rivals = list(dict.fromkeys(sub[(sub.family.isin(RIVAL_FAMILIES))
                                            & (sub.R == R)].strategy))
            for fam in CANDIDATES:
                cand = sub[(sub.family == fam) & (sub.R == R)].strategy.unique()
                if len(cand) and rivals:
                    out.append((int(N), R, str(cand[0]), rivals, sub))
        rivals = list(dict.fromkeys(sub[sub.family.isin(CENTRAL_RIVALS)].strategy))
        for fam in CENTRAL_CANDIDATES:
            if (sub.strategy == fam).any() and rivals:
                out.append((int(N), math.nan, fam, rivals, sub))
    return out


def _status_over(oks: list) -> str:
    return checks.status_of(sum(oks), len(oks)) if oks else checks.NOT_REPRODUCED


def equal_consensus(runs: pd.DataFrame, threshold: float, central: bool = False) -> checks.Verdict:
    """(a) The candidate reaches ``V(T) <= threshold`` on every member where a rival of
    the same information does (decentralised candidates, or the centralised ones)."""
    m, oks = checks.Measured(), []
    for N, R, cand, rivals, sub in comparisons(runs):
        if math.isnan(R) != central:
            continue
        cov = consensus_cover(wide(sub, "V_T"), cand, rivals, threshold)
        tag = _panel(cand.rsplit("_R", 1)[0], R, N)
        m["members", tag] = cov["members"]
        m["members a rival reaches", tag] = cov["rival_reaches"]
        m["misses where a rival reaches", tag] = cov["misses"]
        m["consensus share", tag] = cov["share"]
        m["best rival share", tag] = max(cov["rival_shares"].values())
        oks.append(cov["misses"] == 0)
    who = "centralised feedback" if central else "local feedback of the same radius (either form, either gain)"
    return checks.Verdict(_status_over(oks), m,
                          f"per cohort and radius: V(T) <= {threshold:g} on every member "
                          f"where some {who} reaches it")


def equal_cost(runs: pd.DataFrame, central: bool = False) -> checks.Verdict:
    """(b) The candidate's median J is below every rival's and its J is below the
    cheapest rival's on every member."""
    m, oks = checks.Measured(), []
    for N, R, cand, rivals, sub in comparisons(runs):
        if math.isnan(R) != central:
            continue
        c = cost_less(wide(sub, "J"), cand, rivals)
        tag = _panel(cand.rsplit("_R", 1)[0], R, N)
        m["members", tag] = c["members"]
        m["median J", tag] = c["median"]
        m["lowest rival median J", tag] = min(c["rival_medians"].values())
        m["median below every rival", tag] = c["median_below_every_rival"]
        m["members below the cheapest rival", tag] = c["members_below_best"]
        m["median saving on the cheapest rival", tag] = c["median_relative_saving"]
        oks.append(c["median_below_every_rival"] and c["members_below_best"] == c["members"])
    return checks.Verdict(_status_over(oks), m,
                          "per cohort and radius: median J below the median J of every rival "
                          "of the same information, and J below the cheapest rival's J on "
                          "every member")


def gap_closed(runs: pd.DataFrame) -> checks.Verdict:
    """(c) Median share of the gap between the cheapest same-radius local feedback and
    the centralised optimum that the candidate closes; it passes when positive."""
    m, oks = checks.Measured(), []
    for N, R, cand, rivals, sub in comparisons(runs):
        if math.isnan(R):
            continue
        share = gap_share(wide(sub, "J"), cand, rivals, OPTIMUM)
        tag = _panel(cand.rsplit("_R", 1)[0], R, N)
        med = float(share.median()) if len(share) else math.nan
        m["members with a gap", tag] = len(share)
        m["median share of the gap closed", tag] = med
        m["least share", tag] = float(share.min()) if len(share) else math.nan
        oks.append(med > 0)
    return checks.Verdict(_status_over(oks), m,
                          "per cohort and radius: (J_best local - J) / (J_best local - "
                          "J_optimum), median over members, is positive")


def optimum_below(runs: pd.DataFrame) -> checks.Verdict:
    """The centralised optimum costs at most every centralised feedback on every member
    (it starts from the cheapest; every solver is monotone)."""
    m, ok, total = checks.Measured(), 0, 0
    for N, sub in runs.groupby("N", sort=True):
        J = wide(sub, "J")
        fb = list(dict.fromkeys(sub[sub.family.isin(CENTRAL_RIVALS)].strategy))
        rows = J.index[J[OPTIMUM].notna()]
        best = J.loc[rows, fb].min(axis=1)
        good = J.loc[rows, OPTIMUM] <= best * (1 + ROUNDOFF)
        ok, total = ok + int(good.sum()), total + len(good)
        m["members", f"N={N}"] = len(good)
        m["violations", f"N={N}"] = int((~good).sum())
        m["median saving", f"N={N}"] = float((1 - J.loc[rows, OPTIMUM] / best).median())
    return checks.Verdict(checks.status_of(ok, total), m,
                          f"J_optimum <= min J of the constant-gain centralised feedbacks (both "
                          f"gains; the optimum starts from the cheapest) "
                          f"on every member, up to {ROUNDOFF:g} relative round-off")


def region_enlarged(frames, level: float) -> checks.Verdict:
    """Figure 13: per radius, the area under SDRE-local's ``level`` contour against each
    local form's, on the same grid (``fig08.contour_pair``: conclusive only where the
    local contour is not censored).  All pairs larger: reproduced; all smaller: not
    reproduced; otherwise partial."""
    m, verdicts = checks.Measured(), []
    radii = sorted({float(R) for f, R in frames if f == SDRE_FORM})
    for R in radii:
        g_s = grid(frames[SDRE_FORM, R])
        a_s, cens_s = contour_area(g_s, level, g_s.X0_max)
        m["area_80", f"sdre,R={R:g}"] = a_s
        m["censored_columns", f"sdre,R={R:g}"] = cens_s
        for form in LOCAL_FORMS:
            if (form, R) not in frames:
                continue
            g_l = grid(frames[form, R])
            a_l, cens_l = contour_area(g_l, level, g_l.X0_max)
            res = contour_pair(g_l, g_s, level, min(g_l.X0_max, g_s.X0_max))
            tag = f"sdre/{form},R={R:g}"
            m["area_80", f"{form},R={R:g}"] = a_l
            m["censored_columns", f"{form},R={R:g}"] = cens_l
            m["area ratio", tag] = a_s / a_l if a_l > 0 else math.inf
            m["compared_X0_length", tag] = res["measure"]
            m["verdict", tag] = res["verdict"]
            verdicts.append(res["verdict"])
    if verdicts and all(v == "increase" for v in verdicts):
        status = checks.REPRODUCED
    elif not verdicts or all(v == "decrease" for v in verdicts):
        status = checks.NOT_REPRODUCED
    else:
        status = checks.PARTIAL
    return checks.Verdict(status, m,
                          f"per radius and local form: the area under the {100 * level:g} % "
                          "contour of SDRE-local is larger than the local feedback's, "
                          "conclusively (where the local contour is inside its grid)")


def _runs(ctx):
    return ctx.data(experiments.FAIR)["runs"]


EQUAL_CONSENSUS = Check(
    "equal_info_consensus", "(a) Decentralised optimality-based control reaches consensus "
    "wherever a local feedback of the same radius does",
    run=lambda ctx: equal_consensus(_runs(ctx), checks.THRESHOLDS["consensus_V"]),
    thresholds=("consensus_V",),
    why="issue 23: at equal information the optimality-based control should not fail where "
        "the paper's local feedback, at either gain, succeeds")
EQUAL_COST = Check(
    "equal_info_cost", "(b) It costs less than every local feedback of the same radius",
    run=lambda ctx: equal_cost(_runs(ctx)),
    why="issue 23: cheaper on the median and on every member, against feedbacks at their "
        "cost-optimal gain too, so optimality is not confused with gain tuning")
GAP_CLOSED = Check(
    "equal_info_gap", "(c) Share of the gap to the centralised optimum it closes",
    run=lambda ctx: gap_closed(_runs(ctx)),
    why="issue 23: how much of what centralisation buys a decentralised optimality "
        "principle recovers")
CENTRAL_CONSENSUS = Check(
    "central_consensus", "Centralised SDRE and MPC reach consensus wherever a centralised "
    "feedback does",
    run=lambda ctx: equal_consensus(_runs(ctx), checks.THRESHOLDS["consensus_V"], central=True),
    thresholds=("consensus_V",),
    why="issue 23: centralised strategies are judged against centralised ones only")
CENTRAL_COST = Check(
    "central_cost", "Centralised SDRE and MPC cost less than every centralised feedback",
    run=lambda ctx: equal_cost(_runs(ctx), central=True),
    why="issue 23: centralised strategies are judged against centralised ones only")
FAIR_OPTIMUM = Check(
    "fair_optimum_below", "The centralised optimum costs no more than any centralised feedback",
    run=lambda ctx: optimum_below(_runs(ctx)),
    why="the optimum starts from the cheapest centralised feedback's realised control and "
        "every solver is monotone; the gap of (c) is measured to it")
REGION = Check(
    "equal_info_region", "At equal information an optimality-based control enlarges the "
    "consensus region",
    run=lambda ctx: region_enlarged(ctx.data(experiments.FAIR_REGIONS).panels,
                                    checks.THRESHOLDS["level_contour"]),
    thresholds=("level_contour",),
    why="issue 23: on the (X0, V0) plane, where the paper draws its regions")

CHECKS = (EQUAL_CONSENSUS, EQUAL_COST, GAP_CLOSED, CENTRAL_CONSENSUS, CENTRAL_COST,
          FAIR_OPTIMUM, REGION)


def _key(res) -> str:
    m = res.verdict(REGION).measured
    return "80 % area SDRE-local / local: " + ", ".join(
        f"{fmt(v)} ({t.split('/')[1]})" for t, v in m.series("area ratio"))


FIGURE = Figure(
    number=13, label="beyond:equal-information",
    claim="at equal information an optimality-based control enlarges the consensus region",
    caption="(not in the paper) Empirical 80 % consensus-probability contours of SDRE-local "
            "next to the local feedback (both forms) at the same sensing radius.",
    experiments=(experiments.FAIR_REGIONS,), checks=(REGION,), key_number=_key,
    prose="Beyond the paper; the ensemble comparison at equal information is in the section "
          "\"Open question 2: decentralised control from an optimality principle\".")


def _iqr_median(values) -> str:
    return fmt(float(np.median(values))) if len(values) else "n/a"


def strategy_table(runs: pd.DataFrame, threshold: float) -> str:
    """Per cohort, information and strategy: gain, members, consensus share, median J."""
    rows = []
    for (N, R, strategy), sub in runs.groupby(["N", "R", "strategy"], sort=False, dropna=False):
        rows.append([str(int(N)), "central" if math.isnan(R) else fmt(R), f"`{strategy}`",
                     fmt(sub.gain.iloc[0]), str(len(sub)),
                     pct(float((sub.V_T <= threshold).mean())), _iqr_median(sub.J)])
    return table(["N", "R", "strategy", "gain", "members", "consensus share", "median J"], rows)


def _figure_link(res) -> str:
    report = paths.report_path(res.quick)
    png = Path(os.path.relpath(paths.figures_dir(res.quick) / "figure13.png", report.parent))
    return f"![figure 13]({png.as_posix()})"


def _section(res) -> str:
    runs = _runs(res.ctx)
    thr = checks.THRESHOLDS["consensus_V"]
    a, b, c = (res.verdict(k) for k in (EQUAL_CONSENSUS, EQUAL_COST, GAP_CLOSED))
    reg = res.verdict(REGION)
    head = ("The concluding remarks ask for \"the consensus emergence problem, under a "
            "decentralized control computed via an optimality-based approach\". Here every "
            "strategy is compared only with strategies using the same information, and every "
            "constant-gain feedback also runs at its cost-optimal gain (tuned on members of "
            "another seed, `data/fair-tuning.mcap`). Parameters: "
            + experiments.FAIR.module.describe_params(res.ctx.cfg(experiments.FAIR)))
    summary = (f"Verdicts: (a) consensus wherever a same-radius local feedback reaches it: "
               f"{a.status}; (b) cheaper on the median and on every member: {b.status}; (c) "
               f"median share of the gap to the centralised optimum closed: "
               + ", ".join(f"{fmt(v)} ({t})" for t, v in
                           c.measured.series("median share of the gap closed"))
               + f". Figure 13 (region maps, {experiments.FAIR_REGIONS.module.describe_params(res.ctx.cfg(experiments.FAIR_REGIONS))}): "
               f"{reg.status}; area ratios "
               + ", ".join(f"{fmt(v)} ({t})" for t, v in reg.measured.series("area ratio")) + ".")
    return "\n\n".join([head, summary, strategy_table(runs, thr), _figure_link(res)])


SECTIONS = (Section("Open question 2: decentralised control from an optimality principle",
                    (EQUAL_CONSENSUS, EQUAL_COST, GAP_CLOSED, CENTRAL_CONSENSUS, CENTRAL_COST,
                     FAIR_OPTIMUM), prose=_section),)

CLAIMS = (
    Claim("equal_information", "(beyond the paper) At equal information a decentralised "
          "control from an optimality principle reaches consensus wherever, and more cheaply "
          "than, the local feedback of the same radius",
          "concluding remarks: \"the consensus emergence problem, under a decentralized "
          "control computed via an optimality-based approach\"", (11, 13),
          (EQUAL_CONSENSUS, EQUAL_COST, GAP_CLOSED, REGION)),
)
