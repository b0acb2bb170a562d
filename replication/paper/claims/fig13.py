"""Figure 13 and the report section "Open question 2" (beyond the paper, issue 23):
decentralised control from an optimality principle, at equal information.

Verdicts from the ``fair`` experiment's table (one row per cohort, strategy and
member, ``experiments/fair.py``), per cohort N and radius R, for each
optimality-based decentralised control (SDRE-local, MPC-local, and the feedback
learned from centralised SDRE at its fitted gain 1, whose rows on the same members
``fronts`` records: :func:`with_learned`) against the local feedbacks of the same
radius, both forms, at the paper's gain and at the tuned one:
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
from ..experiments import fair as _fair_exp, fair_regions as _fr, fronts as _fronts
from . import Check, Claim, Figure, Section
from ._fair import consensus_cover, cost_less, gap_share, wide
from ._regions import grid
from ._text import fmt, pct, table
from .fig08 import contour_area, contour_pair
from .fig14 import FRONTS, SOME, fronts_dominate, learned_present

CANDIDATES = ("sdre_local", "mpc_local", "learned")
#: the learned feedback's fitted gain (``controls.PairwiseLocal``: phi as fitted)
LEARNED_GAIN = 1.0
RIVAL_FAMILIES = ("local_mean", "local_symmetric")
CENTRAL_CANDIDATES = ("sdre", "mpc")
CENTRAL_RIVALS = ("total", "leader", "perturbed")
OPTIMUM = "optimum"
#: relative slack of J_opt <= J_feedback (round-off only, as figure 11's)
ROUNDOFF = 1e-12
SDRE_FORM = _fr.SDRE
#: the gain kinds that match SDRE-local's effort: the cost-optimal gain, its own pull
MATCHED = (_fr.TUNED, _fr.PULL)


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


def region_pairs(panels, level: float, T: float) -> list:
    """Per radius, local form and gain kind at horizon ``T`` (``fair_regions`` panels,
    keyed (form, gain kind, R, T)): the area under SDRE-local's ``level`` contour against
    the local feedback's on the same grid (``fig08.contour_pair``: conclusive only where
    the local contour is not censored)."""
    out = []
    radii = sorted({float(R) for f, _, R, t in panels if f == SDRE_FORM and t == T})
    for R in radii:
        g_s = grid(panels[SDRE_FORM, "", R, T])
        a_s, cens_s = contour_area(g_s, level, g_s.X0_max)
        for (form, kind, Rk, t), frame in panels.items():
            if form == SDRE_FORM or Rk != R or t != T:
                continue
            g_l = grid(frame)
            a_l, cens_l = contour_area(g_l, level, g_l.X0_max)
            res = contour_pair(g_l, g_s, level, min(g_l.X0_max, g_s.X0_max))
            out.append({"R": R, "form": form, "kind": kind, "gain": float(frame.gain.iloc[0]),
                        "area_sdre": a_s, "censored_sdre": cens_s, "area": a_l,
                        "censored": cens_l, "ratio": a_s / a_l if a_l > 0 else math.inf,
                        "measure": res["measure"], "verdict": res["verdict"]})
    return out


def region_matched(panels, level: float, T: float, matched=MATCHED) -> checks.Verdict:
    """Figure 13 at horizon ``T``: per radius and local form, SDRE-local's ``level`` area
    is conclusively larger than the local feedback's at *every* matched gain kind
    (``matched``: the cost-optimal gain and SDRE-local's isolated-ball pull).  All pairs
    enlarged: reproduced; none: not reproduced; otherwise partial.  The other gain kinds
    (the paper's gain 1) and the learned feedback (at its fitted gain) are measured as
    context and decide nothing."""
    m, oks = checks.Measured(), []
    m["T"] = float(T)
    pairs = region_pairs(panels, level, T)
    for R in sorted({p["R"] for p in pairs}):
        m["area_80", f"sdre,R={R:g}"] = next(p["area_sdre"] for p in pairs if p["R"] == R)
        m["censored_columns", f"sdre,R={R:g}"] = next(p["censored_sdre"] for p in pairs
                                                      if p["R"] == R)
        for form in dict.fromkeys(p["form"] for p in pairs if p["R"] == R):
            mine = [p for p in pairs if p["R"] == R and p["form"] == form]
            for p in mine:
                tag = f"sdre/{form} {p['kind']},R={R:g}"
                m["gain", tag] = p["gain"]
                m["area_80", tag] = p["area"]
                m["censored_columns", tag] = p["censored"]
                m["area ratio", tag] = p["ratio"]
                m["compared_X0_length", tag] = p["measure"]
                m["verdict", tag] = p["verdict"]
            rivals = [p for p in mine if p["kind"] in matched]
            if not rivals:  # the learned feedback: no gain to match, context only
                continue
            ok = all(p["verdict"] == "increase" for p in rivals)
            m["enlarged at matched gains", f"{form},R={R:g}"] = ok
            oks.append(ok)
    return checks.Verdict(_status_over(oks), m,
                          f"at T = {T:g}, per radius and local form: the area under the "
                          f"{100 * level:g} % contour of SDRE-local is larger, conclusively "
                          f"(where the local contour is inside its grid), than the local "
                          f"feedback's at each matched gain ({', '.join(matched)}); the "
                          f"paper's gain is context")


def horizons_agree(by_T: dict) -> checks.Verdict:
    """Whether each (form, R) verdict of :func:`region_matched` is the same at every
    horizon (``by_T``: horizon -> its verdict): all the same: reproduced, none:
    not reproduced, otherwise partial."""
    m, oks = checks.Measured(), []
    series = {T: dict(v.measured.series("enlarged at matched gains")) for T, v in by_T.items()}
    tags = list(dict.fromkeys(t for s in series.values() for t in s))
    for tag in tags:
        got = [series[T].get(tag) for T in by_T]
        for T, g in zip(by_T, got):
            m[f"enlarged at T = {T:g}", tag] = g
        same = len(set(got)) == 1 and None not in got
        m["same at every horizon", tag] = same
        oks.append(same)
    return checks.Verdict(_status_over(oks), m,
                          "per radius and local form: the matched-gain verdict of figure 13 "
                          "is the same at T = " + ", ".join(f"{T:g}" for T in by_T))


def with_learned(runs: pd.DataFrame, fronts: pd.DataFrame,
                 gain: float = LEARNED_GAIN) -> pd.DataFrame:
    """``fair``'s table with the learned feedback's rows at ``gain`` appended, as a
    decentralised strategy ``learned_R<R>`` of each radius: ``fronts`` ran it on
    ``fair``'s members of its cohort (same recipe, seed and horizon) and recorded the
    same columns.  Without learned rows in ``fronts``, ``runs`` unchanged."""
    rows = fronts[(fronts.role == _fronts.LEARNED)
                  & np.isclose(fronts.value, gain, rtol=1e-12, atol=0)].copy()
    if rows.empty:
        return runs
    rows["strategy"] = [_fair_exp.label(f, float(R)) for f, R in zip(rows.family, rows.R)]
    rows["info"], rows["gain_kind"], rows["gain"] = _fair_exp.LOCAL, "", rows.value
    return pd.concat([runs, rows[[c for c in runs.columns if c in rows.columns]]],
                     ignore_index=True)


def _runs(ctx):
    return with_learned(ctx.data(experiments.FAIR)["runs"], ctx.data(experiments.FRONTS))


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
def _region(ctx, which: int) -> checks.Verdict:
    cfg = ctx.cfg(experiments.FAIR_REGIONS)
    return region_matched(ctx.data(experiments.FAIR_REGIONS).panels,
                          checks.THRESHOLDS["level_contour"], cfg.t_ends[which])


REGION = Check(
    "equal_info_region", "At equal information and matched gain an optimality-based "
    "control enlarges the consensus region (the ensembles' horizon)",
    run=lambda ctx: _region(ctx, 0), thresholds=("level_contour",),
    why="issue 28: on the (X0, V0) plane, where the paper draws its regions, against the "
        "local feedback at its cost-optimal gain and at SDRE-local's own pull, so that "
        "optimality is not confused with gain")
REGION_LONG = Check(
    "equal_info_region_long", "The same at the long horizon",
    run=lambda ctx: _region(ctx, -1), thresholds=("level_contour",),
    why="issue 28: a short horizon rewards speed; at the long one slow consensus counts")
REGION_HORIZONS = Check(
    "equal_info_region_horizons", "Figure 13's verdicts are the same at both horizons",
    run=lambda ctx: horizons_agree({T: _region(ctx, k) for k, T in enumerate(
        ctx.cfg(experiments.FAIR_REGIONS).t_ends)}),
    why="issue 28: whether the answer depends on the horizon of the labels")

CHECKS = (EQUAL_CONSENSUS, EQUAL_COST, GAP_CLOSED, CENTRAL_CONSENSUS, CENTRAL_COST,
          FAIR_OPTIMUM, REGION, REGION_LONG, REGION_HORIZONS)


def pair_tag(tag: str) -> tuple:
    """A tag of :func:`region_matched`, ``"sdre/mean tuned,R=0.5"``, as its parts
    ``("mean", "tuned", "0.5")``."""
    head, R = tag.split(",R=")
    form, kind = head.split("/", 1)[1].split(" ")
    return form, kind, R


def _matched_ratios(v: checks.Verdict) -> str:
    return ", ".join(f"{fmt(r)} ({form} {kind}, R={R})" for (form, kind, R), r in
                     ((pair_tag(t), r) for t, r in v.measured.series("area ratio"))
                     if kind in MATCHED)


def _key(res) -> str:
    short, long = res.verdict(REGION), res.verdict(REGION_LONG)
    agree = res.verdict(REGION_HORIZONS).measured.series("same at every horizon")
    return (f"80 % area SDRE-local / local at matched gains, T = {fmt(short.measured['T'])}: "
            f"{_matched_ratios(short)}; T = {fmt(long.measured['T'])}: "
            f"{_matched_ratios(long)}; verdict the same at both horizons for "
            f"{sum(bool(v) for _, v in agree)}/{len(agree)}")


FIGURE = Figure(
    number=13, label="beyond:equal-information",
    claim="at equal information and matched gain an optimality-based control enlarges the "
          "consensus region",
    caption="(not in the paper) Empirical 80 % consensus-probability contours of SDRE-local "
            "next to the local feedback (both forms) at the same sensing radius, at the "
            "paper's gain, the cost-optimal gain and SDRE-local's own pull, at two horizons.",
    experiments=(experiments.FAIR_REGIONS,), checks=(REGION, REGION_LONG),
    shown=(REGION_HORIZONS,), key_number=_key,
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


def _figure_link(res, n: int) -> str:
    report = paths.report_path(res.quick)
    png = Path(os.path.relpath(paths.figures_dir(res.quick) / f"figure{n}.png", report.parent))
    return f"![figure {n}]({png.as_posix()})"


def _join(items, none: str) -> str:
    items = list(items)
    if not items:
        return none
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def answer(short: checks.Verdict, long: checks.Verdict, fronts: checks.Verdict,
           learned: checks.Verdict | None = None) -> str:
    """The opening paragraph of "Open question 2", from the verdicts of figure 13 at both
    horizons (:func:`region_matched`), of figure 14 (``fig14.fronts_dominate``) and,
    if recorded (``learned`` not None), of the learned feedback's front."""
    from .fig14 import SOME

    def region(v):
        won = [f"the {t.split(',R=')[0]} form at R = {t.split(',R=')[1]}"
               for t, ok in v.measured.series("enlarged at matched gains") if ok]
        lost = {}
        for t, verdict in v.measured.series("verdict"):
            form, kind, R = pair_tag(t)
            if verdict == "decrease" and kind in MATCHED:
                lost.setdefault(f"the {form} form at R = {R}", []).append(kind)
        lost = [f"{place} ({' and '.join(kinds)} gain{'s' if len(kinds) > 1 else ''})"
                for place, kinds in lost.items()]
        return fmt(v.measured["T"]), won, lost

    (T1, won1, lost1), (T2, won2, lost2) = region(short), region(long)
    dom = fronts.measured.series(SOME)
    fam = fronts.measured.series("front dominates")
    yes = [t.split("=")[1] for t, ok in dom if ok]
    no = [t.split("=")[1] for t, ok in dom if not ok]
    who = {R: [t.split(",")[0] for t, ok in fam if ok and t.endswith(f"R={R}")] for R in yes}
    free = dict(fronts.measured.series("undominated local points"))
    nothing = "no form at any radius"
    text = [
        f"**Answer.** At matched effort (figure 13: the local feedback at its cost-optimal "
        f"gain gamma*(R) and at SDRE-local's own pull 1/sqrt(nu)), the optimality principle "
        f"enlarges the 80 % consensus region at T = {T1} for {_join(won1, nothing)}, and at "
        f"T = {T2} for {_join(won2, nothing)}.",
        f"The paper's local feedback at a matched gain does as well or better (a region "
        f"conclusively not smaller than SDRE-local's) at T = {T1} for "
        f"{_join(lost1, nothing)}, and at T = {T2} for {_join(lost2, nothing)}; the other "
        f"comparisons are inconclusive on this grid or favour SDRE-local.",
        "On the cost-consensus fronts (figure 14, no choice of gain), an optimality-based "
        "front dominates every local-feedback point at "
        + _join((f"R = {R} ({', '.join(who[R])})" for R in yes), "no radius")
        + ("; at " + _join((f"R = {R}" for R in no), "") + " none does ("
           + "; ".join(f"{t.split(',')[0]} at R = {t.split('R=')[1]} leaves {free[t]} "
                       "undominated" for t, _ in fam if t.split("R=")[1] in no) + ")"
           if no else "") + "."]
    if learned is not None:
        ldom = [t.split("=")[1] for t, ok in learned.measured.series(SOME) if ok]
        text.append("The feedback learned from the optimum has a front dominating every "
                    "local-feedback point at "
                    + _join((f"R = {R}" for R in ldom), "no radius") + ".")
    return " ".join(text)


def ratio_table(by_T: dict) -> str:
    """Per radius, local form and horizon: the 80 % area ratio SDRE-local / local at each
    gain kind (the gain in brackets) and the matched-gain verdict (``by_T``: horizon ->
    :func:`region_matched` verdict)."""
    rows = []
    for T, v in by_T.items():
        m = v.measured
        gains, ratios = dict(m.series("gain")), dict(m.series("area ratio"))
        for tag, ok in m.series("enlarged at matched gains"):
            form, R = tag.split(",R=")
            cells = []
            for kind in _fr.GAIN_KINDS:
                key = f"sdre/{form} {kind},R={R}"
                cells.append(f"{fmt(ratios[key])} ({fmt(gains[key])})" if key in ratios
                             else "n/a")
            rows.append([R, form, fmt(T), *cells, fmt(ok)])
    return table(["R", "form", "T", *(f"ratio at the {k} gain" for k in _fr.GAIN_KINDS),
                  "enlarged at matched gains"], rows)


def front_table(v: checks.Verdict) -> str:
    """Per radius and optimality-based family (``fig14.fronts_dominate``'s verdict): its
    members, best share and cost, how many local-feedback points its front dominates,
    and which it leaves undominated."""
    m = v.measured
    rows = []
    for tag, ok in m.series("front dominates"):
        family, R = tag.split(",R=")
        rows.append([R, f"`{family}`", fmt(m["members", tag]), pct(m["highest share", tag]),
                     fmt(m["lowest median J", tag]),
                     f"{m['of them dominated', tag]}/{m['local-feedback points', tag]}",
                     fmt(ok), m["undominated local points", tag]])
    return table(["R", "family", "members", "highest share", "lowest median J",
                  "local points dominated", "front dominates", "undominated local points"],
                 rows)


def _section(res) -> str:
    runs = _runs(res.ctx)
    thr = checks.THRESHOLDS["consensus_V"]
    a, b, c = (res.verdict(k) for k in (EQUAL_CONSENSUS, EQUAL_COST, GAP_CLOSED))
    short, long = res.verdict(REGION), res.verdict(REGION_LONG)
    front_runs = res.ctx.data(experiments.FRONTS)
    learned = fronts_dominate(front_runs, thr, roles=(_fronts.LEARNED,)) \
        if learned_present(front_runs) else None
    opening = answer(short, long, res.verdict(FRONTS), learned)
    head = ("The concluding remarks ask for \"the consensus emergence problem, under a "
            "decentralized control computed via an optimality-based approach\". Here every "
            "strategy is compared only with strategies using the same information, and every "
            "constant-gain feedback also runs at its cost-optimal gain (tuned on members of "
            "another seed, `data/fair-tuning.mcap`). Parameters: "
            + experiments.FAIR.module.describe_params(res.ctx.cfg(experiments.FAIR)))
    regions = experiments.FAIR_REGIONS.module.describe_params(
        res.ctx.cfg(experiments.FAIR_REGIONS)).rstrip(".")
    summary = (f"Verdicts: (a) consensus wherever a same-radius local feedback reaches it: "
               f"{a.status}; (b) cheaper on the median and on every member: {b.status}; (c) "
               f"median share of the gap to the centralised optimum closed: "
               + ", ".join(f"{fmt(v)} ({t})" for t, v in
                           c.measured.series("median share of the gap closed"))
               + f". Figure 13 (region maps, {regions}): {short.status} at T = "
               f"{fmt(short.measured['T'])}, {long.status} at T = {fmt(long.measured['T'])}, "
               f"against the matched gains; the 80 % area ratios SDRE-local / local at each "
               f"gain (the gain in brackets), then the ensembles of `fair`:")
    fronts_params = experiments.FRONTS.module.describe_params(
        res.ctx.cfg(experiments.FRONTS)).rstrip(".")
    fronts = f"Figure 14 (fronts, {fronts_params}): {res.verdict(FRONTS).status}."
    by_T = {short.measured["T"]: short, long.measured["T"]: long}
    return "\n\n".join([opening, head, summary, ratio_table(by_T), strategy_table(runs, thr),
                         _figure_link(res, 13), fronts, front_table(res.verdict(FRONTS)),
                         _figure_link(res, 14)])


SECTIONS = (Section("Open question 2: decentralised control from an optimality principle",
                    (EQUAL_CONSENSUS, EQUAL_COST, GAP_CLOSED, CENTRAL_CONSENSUS, CENTRAL_COST,
                     FAIR_OPTIMUM), prose=_section),)

CLAIMS = (
    Claim("equal_information", "(beyond the paper) At equal information a decentralised "
          "control from an optimality principle reaches consensus wherever, and more cheaply "
          "than, the local feedback of the same radius",
          "concluding remarks: \"the consensus emergence problem, under a decentralized "
          "control computed via an optimality-based approach\"", (11, 13),
          (EQUAL_CONSENSUS, EQUAL_COST, GAP_CLOSED, REGION, REGION_LONG)),
)
