"""Figure 7 (fig:5): N = 20, the theoretical region is conservative and grows with R."""
from __future__ import annotations

import math
from typing import Mapping
from typing import Callable

import numpy as np

from .. import experiments
from ..checks import NOT_REPRODUCED, PARTIAL, REPRODUCED, Measured, Verdict, panel, threshold_value
from . import Check, Claim, Figure
from ._regions import bound_on, bound_reach, conservative, inside_share, theory_area
from ._shared import FORMS, PRIMARY, many_bound, many_kink
from ._text import fmt, pct


def theory_grows(radii, bound: Callable, X0_common: float,
                 kink: Callable = lambda R: ()) -> Verdict:
    """The theoretical region's area over ``[0, X0_common]`` strictly increases with R."""
    rs = sorted(float(R) for R in radii)
    areas = [theory_area(bound, R, X0_common, math.inf, kink(R)) for R in rs]
    ok = all(b > a for a, b in zip(areas, areas[1:]))
    measured = Measured(("area_theory", panel("R", R), a) for R, a in zip(rs, areas))
    measured["X0_common"] = float(X0_common)
    return Verdict(REPRODUCED if ok else NOT_REPRODUCED, measured,
                   f"int_0^{X0_common:g} V0_max(X0, R) dX0 strictly increasing in R")


def covers(bound: Callable, X0, V0, radii) -> Verdict:
    """The theoretical region grows with R until it covers every grid point ``(X0_i, V0_j)``.

    ``share[R]`` = share of grid points with ``V0 <= bound(X0, R)``.  The share
    never falls along ``radii`` (sorted) and is 1 at the largest radius:
    reproduced; growing but not covering: partial; otherwise not reproduced.
    """
    X0, V0 = np.asarray(X0, float), np.asarray(V0, float)
    rs = sorted(float(R) for R in radii)
    shares = [float(np.mean(V0[None, :] <= bound_on(bound, X0, R)[:, None])) for R in rs]
    measured = Measured(("certified_share", panel("R", R), v) for R, v in zip(rs, shares))
    measured["grid_points"] = int(X0.size * V0.size)
    grows = all(b >= a for a, b in zip(shares, shares[1:]))
    status = REPRODUCED if grows and shares[-1] >= 1.0 else (PARTIAL if grows else NOT_REPRODUCED)
    return Verdict(status, measured,
                   "share of grid points under the theoretical bound non-decreasing in R and 1 "
                   f"at R = {rs[-1]:g} (growing only: partial)")


def all_converge(frames: Mapping, thresholds: Mapping | None = None) -> Verdict:
    """Every run of every panel reaches ``V(T) <= consensus_V`` (labels of plain runs).
    All panels: reproduced; some: partial; none: not reproduced."""
    thr = threshold_value("consensus_V", thresholds)
    measured, full = Measured(), 0
    for name in frames:
        f = frames[name]
        ok = f.consensus.to_numpy(bool)
        measured["runs", name] = len(f)
        measured["consensus_share", name] = float(ok.mean()) if len(f) else math.nan
        measured["max_V_T", name] = float(f.V_decided.max()) if len(f) else math.nan
        full += bool(len(f)) and bool(ok.all())
    status = REPRODUCED if frames and full == len(frames) else (PARTIAL if full else NOT_REPRODUCED)
    return Verdict(status, measured,
                   f"every run of every panel ends with V(T) <= {thr:g} (some panels: partial)")


def _conservative(form):
    return Check(f"N20_conservative_{form}", f"Conservative, form `{form}`",
                 run=lambda ctx: conservative(ctx.data(experiments.REGIONS20).panels,
                                              many_bound(ctx),
                                              form, kink=many_kink(ctx)),
                 thresholds=("level_full", "level_contour"),
                 why="section 6: the estimate is conservative, i.e. contained in and smaller "
                     "than the empirical region")


def _inside(form):
    sub = lambda ctx: {  # noqa: E731
        k: f for k, f in ctx.data(experiments.REGIONS20).panels_with_inside().items()
        if k[0] == form}
    covered = ("covered by Theorem HaHaKimExtended" if form == "symmetric"
               else "the paper's controller, not covered by the theorem for N > 2")
    return Check(f"N20_inside_{form}", f"Inside the theoretical region, form `{form}` ({covered})",
                 run=lambda ctx: inside_share(sub(ctx), many_bound(ctx)),
                 thresholds=("inside_share", "consensus_V"),
                 why="the theorem certifies every initial condition inside its region")


def _grows(ctx):
    c = ctx.cfg(experiments.REGIONS20)
    return theory_grows(c.radii, many_bound(ctx), min(c.X0_max), many_kink(ctx))


def _covers(ctx):
    c = ctx.cfg(experiments.COVER)
    g = c.spec(c.panels()[0][1])
    # the figure's radii, then quarters of the way to R_cover: growth, not a jump
    radii = tuple(ctx.cfg(experiments.REGIONS20).radii) + tuple(
        f * c.R_cover for f in (0.25, 0.5, 0.75, 1))
    return covers(many_bound(ctx, experiments.COVER), g.X0, g.V0, radii)


#: form -> its check, one per controller form
CONSERVATIVE = {form: _conservative(form) for form in FORMS}
INSIDE = {form: _inside(form) for form in FORMS}

THEORY_GROWS = Check(
    "N20_theory_grows", "Theoretical region grows with R", run=_grows,
    why="section 6: the theoretical consensus region increases gradually as R grows")

COVER_THEORY = Check(
    "cover_theory", "The theoretical region covers the grid at a finite R", run=_covers,
    why="section 6: the region grows \"eventually covering any initial configuration\"; "
        "on the grid of the largest panel the bound must reach every point at R_cover")

COVER_RUNS = Check(
    "cover_runs", "Every run converges at R = infinity and at R_cover",
    run=lambda ctx: all_converge(ctx.data(experiments.COVER)), thresholds=("consensus_V",),
    why="what the covering region predicts (total feedback for R = infinity, Theorem "
        "HaHaKimExtended for the symmetrised control at R_cover), simulated without early "
        "decisions; the true local mean is the paper's controller")

CHECKS = (tuple(CONSERVATIVE.values()) + (THEORY_GROWS, COVER_THEORY, COVER_RUNS)
          + tuple(INSIDE.values()))


def _key(res) -> str:
    m = res.verdict(CONSERVATIVE[PRIMARY]).measured
    r100 = [v for _, v in m.series("ratio_100")]
    areas = res.verdict(THEORY_GROWS).measured.series("area_theory")
    return (f"{PRIMARY} form: area(p = 1) / area(theory) = "
            f"{fmt(min(r100)) if r100 else 'n/a'} to {fmt(max(r100)) if r100 else 'n/a'}; "
            "theory area over R: " + ", ".join(fmt(v) for _, v in areas)
            + "; theory covers the R = 3 grid from R = "
            f"{fmt(res.ctx.cfg(experiments.COVER).R_cover)}; "
            "runs in consensus: " + ", ".join(
                f"{t} {pct(v)}"
                for t, v in res.verdict(COVER_RUNS).measured.series("consensus_share")))


FIGURE = Figure(
    number=7, label="fig:5", claim="N = 20 estimate conservative, grows with R",
    caption="Local feedback control: empirical consensus regions and theoretical estimates for "
            "N = 20 agents and different radii R (the estimate is conservative and grows with "
            "R).",
    experiments=(experiments.REGIONS20,), evidence=(experiments.COVER,),
    checks=(CONSERVATIVE[PRIMARY], INSIDE[PRIMARY], THEORY_GROWS, COVER_THEORY, COVER_RUNS),
    shown=tuple(c for f in FORMS if f != PRIMARY for c in (CONSERVATIVE[f], INSIDE[f])),
    key_number=_key,
    prose=f"Status from the `{PRIMARY}` form (the paper's simulated controller); the other form "
          "is reported for comparison. The theoretical boundary lies below the lowest grid row "
          "of every panel, so the grid cannot test containment (`contained` = untested); the "
          "status rests on three checks that can fail: the runs placed inside the theoretical "
          f"region all reach consensus (`N20_inside_{PRIMARY}`), the p = 1 area exceeds the "
          "theoretical area in every panel (`N20_conservative_*`), and the theoretical area "
          "grows with R (`N20_theory_grows`). Areas in "
          "(X0, V0) units inside each panel's grid; `ratio_100` = area of the cells with p = 1 "
          "over the theoretical area, `ratio_80` the same for p >= 0.8; `contained`: in every "
          "X0 column the first grid point with p < 1 is above the theoretical boundary.")

CLAIMS = (
    Claim("N20_conservative", "The N = 20 estimate is conservative and grows with R",
          "section 6: \"the consensus region estimate is conservative ... the theoretical "
          "consensus region increases gradually as R grows\"", (7,), FIGURE.checks[:3]),
    Claim("N20_covers", "The theoretical region eventually covers any initial configuration",
          "section 6: \"the theoretical consensus region increases gradually as R grows, "
          "eventually covering any initial configuration, which is the case of the total "
          "information feedback control\"", (7,), (COVER_THEORY, COVER_RUNS)),
)


def _reach(res) -> str:
    c = res.ctx.cfg(experiments.REGIONS20)
    reach = ", ".join(f"{t}: {fmt(v)}" for t, v in bound_reach(
        res.ctx.data(experiments.REGIONS20).panels, many_bound(res.ctx)).items())
    ins = {f: res.verdict(INSIDE[f]).measured for f in FORMS}
    return (f"**N = {c.N} theoretical region versus the grid.** The certified region of "
            "Theorem HaHaKimExtended is tiny compared with the empirical one: the largest "
            "certified V0 over each panel's X0 values, in units of the panel's lowest grid "
            f"V0, is {reach}. So each panel also has runs placed inside it on purpose "
            f"(`data/{c.name}-inside.mcap`; X0 = f X0_max, f in {list(c.inside_X0)}, "
            f"V0 = g V0_max(X0), g in {list(c.inside_V0)}): "
            + ", ".join(f"{f}: {fmt(m['inside_runs'])} runs, {pct(m['inside_share'])} reach "
                        "consensus" for f, m in ins.items()) + ".")


def _forms(res) -> str:
    c = res.ctx.cfg(experiments.REGIONS20)
    return ("**True local mean versus the symmetrised control.** The paper's figures use the "
            "true local mean (eq. truncated_perturbation); Theorem HaHaKimExtended is proved "
            "for the symmetrised form, which conserves vbar and never increases V. The true "
            "local mean does neither (erratum table, star configuration). Figures 5 and 6 use "
            f"the true local mean (for N = 2 the two coincide); for N = {c.N} we record both "
            "forms (" + ", ".join(f"`{f}`" for f in FORMS) + ") and judge the paper's "
            f"claims on `{PRIMARY}`, the theorem's validity on `symmetric`.")


NOTES = (_reach, _forms)
