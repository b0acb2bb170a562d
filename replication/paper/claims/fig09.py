"""Figure 9 (beyond the paper, issue 9): certified, worst-case and random regions at N = 20."""
from __future__ import annotations

from .. import clusters
from .. import experiments
from . import Check, Claim, Figure, Section
from . import _worst as worst
from ._text import fmt, table
from .fig10 import GROWTH_DRIFT

CLUSTER_REDUCTION = Check(
    "cluster_reduction", "N-agent cluster runs follow the two-agent criterion",
    run=lambda ctx: worst.verification(ctx.data(experiments.WORSTCASE)["verify"],
                                       ctx.cfg(experiments.WORSTCASE).rel_threshold),
    why="two rigid clusters evolve exactly like two agents (replication/paper/clusters.py), so "
        "their consensus boundary is the two-agent one; recorded N-agent runs 3 % on "
        "each side of it test the algebra")

WORST_CASE_SEARCH = Check(
    "worst_case_search", "Nothing found beats the one-outlier configuration",
    run=lambda ctx: worst.search_verdict(ctx.data(experiments.WORSTCASE)["search"]),
    thresholds=("consensus_V",),
    why="if a configuration failed below the cluster bound, the unconditional region "
        "would be smaller than the one-outlier family says")

CHECKS = (CLUSTER_REDUCTION, WORST_CASE_SEARCH)


def _key(res) -> str:
    v = res.verdict(CLUSTER_REDUCTION).measured
    runs = sum(x for _, x in v.series("runs"))
    bad = sum(x for _, x in v.series("mismatches"))
    s = res.verdict(WORST_CASE_SEARCH).measured
    below = [p for p, _ in s.series("V0") if "f=1.1" not in p]
    fails = sum(x for p, x in s.series("labelled failures") if p in below)
    sf = float(clusters.sharpness_factor(0.1, 20))
    return (f"{runs - bad}/{runs} cluster runs as predicted; {fails} failures at "
            f"{len(below)} search points below the cluster bound; sharpness factor at N = 20, "
            f"X0 = 0.1: {fmt(sf)}")


FIGURE = Figure(
    number=9, label="beyond:worst",
    claim="worst case: theorem within a factor 2-4 of sharp (R = 0)",
    caption="(not in the paper) Figure 7's panels with the one-outlier cluster bound and the "
            "adversarial search points: certified, worst-case and random-sampling regions.",
    experiments=(experiments.WORSTCASE, experiments.REGIONS20),
    checks=(CLUSTER_REDUCTION, WORST_CASE_SEARCH),
    key_number=_key,
    prose="Beyond the paper. The cluster bound `clusters.cluster_bound` is the boundary of the "
          "one-outlier family (one agent leaving N - 1 co-located agents along their axis): above "
          "it that configuration provably fails, so the unconditional consensus region lies "
          "between the certified (red) and the cluster (orange) curves. `cluster_reduction` "
          "checks the reduction on recorded N-agent runs; `worst_case_search` tries to beat the "
          "one-outlier family (families, optimiser and labels in the experiment's docstring).")


def _beyond(res) -> str:
    c = res.ctx.cfg(experiments.REGIONS20)
    three = worst.three_boundaries(res.ctx.data(experiments.REGIONS20).panels, c.N, c.gamma)
    rows = [[str(r.N), fmt(r.R), fmt(r.X0), fmt(r.theorem), fmt(r.cluster),
             worst.upto(r.random_100, r.random_100_fail), fmt(r.random_80),
             fmt(r.sharpness), fmt(r.random_over_cluster)] for r in three.itertuples()]
    g = worst.growth_table(res.ctx.data(experiments.GROWTH))
    grow = [[str(r.N), fmt(r.X0), fmt(r.theorem), fmt(r.cluster),
             worst.upto(r.random_100, r.random_100_fail), fmt(r.random_80), fmt(r.sharpness),
             fmt(r.random_over_cluster)] for r in g.itertuples()]
    pts = worst.search_points(res.ctx.data(experiments.WORSTCASE)["search"])
    srch = [[fmt(r.R), r.form, fmt(r.X0), fmt(r.fraction), fmt(r.V0), str(r.candidates),
             str(r.failures), f"{r.best_family} ({r.best_detail})", fmt(r.best_gain),
             "fails" if r.outlier_fails else "converges"] for r in pts.itertuples()]
    gc = res.ctx.cfg(experiments.GROWTH)
    named = three[(three.R == 0) & (abs(three.X0 - 0.1) < 1e-9)]
    n20 = named.iloc[0] if len(named) else None
    head = ("" if n20 is None else
            f"At N = 20, X0 = {fmt(n20.X0)}, uncontrolled: the theorem certifies V0 <= "
            f"{fmt(n20.theorem)}, the one-outlier configuration fails above V0 = "
            f"{fmt(n20.cluster)}, and random sampling (figure 7's grid, "
            f"{res.ctx.cfg(experiments.REGIONS20).per_point} runs per point) has p = 1 up to "
            f"{fmt(n20.random_100)}. The unconditional boundary is between the first two: the "
            f"theorem is sharp within a factor {fmt(n20.sharpness)}, while the random-sampling "
            f"100 % boundary is {fmt(n20.random_over_cluster)} times the worst-case bound. ")
    return "\n\n".join([
        head + "The paper's statement that the N = 20 estimate is \"conservative\" (figure 7, "
        "verdict unchanged) is true of random initial conditions: most configurations with a "
        "given (X0, V0) converge far outside the certified region. It does not mean the "
        "theorem is loose as a statement about every configuration: the area ratios of "
        "figure 7 (p = 1 area over the theoretical area) measure the sampling protocol, not "
        "the estimate, because uniform draws almost never produce an isolated outlier.",
        "**Three boundaries side by side** (N = 20, form `mean`; random boundary = largest "
        "grid V0 below the first grid point with p < 1, on figure 7's grid; the X0 column "
        "closest to the named value):",
        table(["N", "R", "X0", "certified (theorem)", "cluster bound (worst found)",
               "random 100 %", "random 80 %", "sharpness factor", "random / cluster"], rows),
        "**Sharpness factor** cluster bound / theorem, uncontrolled (`clusters.sharpness_"
        "factor`). For delta = 1 it lies between 2(N - 1)/N (X0 -> 0) and 4((N - 1)/N)^2 "
        "(X0 -> inf), by the concavity of arctan (proof in the docstring, property test in "
        "`tests/test_clusters.py`): without control the theorem is within a factor 4 of the "
        "worst case for every N and X0. With local feedback the factor can be larger (R = 2, "
        "X0 = 0.1 above: the theorem has dropped the control term, sqrt(2 N X0) = R, while "
        "the outlier is still inside the ball).",
        worst.sharpness_table(),
        f"**Growth in N** (figure 10; uncontrolled, {gc.per_point} random runs per point, V0 "
        f"grid geometric {fmt(gc.V0_min)} .. {fmt(gc.V0_max)} with {gc.n_V} points, so the "
        "random boundaries are grid values, accurate to one grid ratio; at N = 2 the "
        "theorem is sharp and the random 100 % value is the grid point below it, the first "
        "failing grid value lying above it):",
        table(["N", "X0", "theorem", "cluster bound", "random 100 %", "random 80 %",
               "sharpness", "random 100 % / cluster"], grow),
        "**Adversarial search** (N = 20; f = fraction of the way from the certified to the "
        "cluster bound; gain = best candidate's log V(T_s)/V0 minus the one-outlier value at "
        "the screening horizon; failures among the labelled candidates, paper's label):",
        table(["R", "form", "X0", "f", "V0", "candidates", "failures", "best other",
               "gain", "one outlier"], srch),
        "No configuration found fails below the cluster bound; the local optimiser, started "
        "from the best screened candidate, ends on the one-outlier configuration or next to "
        "it. A positive gain at the screening horizon (with local feedback, a few percent in "
        "V(T_s)) did not turn into a failure. The paper's label resolves the boundary only "
        "to a few percent in V0: a run 3 % above the cluster bound keeps V -> 2.1e-4 V0, "
        "below 1e-5 whenever V0 < 0.05, and runs just below it are still slow at T = 2000 "
        "(hence the relative threshold of the verification runs). This is evidence, not a "
        "proof, that the "
        "one-outlier bound is the true unconditional boundary; what is proved is only that "
        "the true boundary lies between the two curves."])


SECTIONS = (Section("Beyond the paper: worst-case regions", (), prose=_beyond),)

CLAIMS = (
    Claim("worst_case", "(beyond the paper) The N-agent estimate is within a factor 2-4 of the "
          "worst case; random sampling does not test it",
          "concluding remarks: \"numerical evidence suggest that sharper consensus estimates "
          "should be possible\"", (9, 10),
          (CLUSTER_REDUCTION, WORST_CASE_SEARCH, GROWTH_DRIFT)),
)
