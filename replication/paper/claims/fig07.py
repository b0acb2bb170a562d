"""Figure 7 (fig:5): N = 20, the theoretical region is conservative and grows with R."""
from __future__ import annotations

from .. import checks as Ck
from . import Check, Claim, Figure
from ._shared import FORMS, PRIMARY, many_bound, many_kink, with_inside
from ._text import fmt, pct

def _conservative(form):
    return Check(f"N20_conservative_{form}", f"Conservative, form `{form}`",
                 run=lambda ctx: Ck.conservative(ctx.data("regions20"), many_bound(ctx), form,
                                                 kink=many_kink(ctx)),
                 thresholds=("level_full", "level_contour"),
                 why="section 6: the estimate is conservative, i.e. contained in and smaller "
                     "than the empirical region")


def _inside(form):
    sub = lambda ctx: {k: f for k, f in with_inside(ctx.data("regions20")).items()  # noqa: E731
                       if k[0] == form}
    covered = ("covered by Theorem HaHaKimExtended" if form == "symmetric"
               else "the paper's controller, not covered by the theorem for N > 2")
    return Check(f"N20_inside_{form}", f"Inside the theoretical region, form `{form}` ({covered})",
                 run=lambda ctx: Ck.inside_share(sub(ctx), many_bound(ctx)),
                 thresholds=("inside_share", "consensus_V"),
                 why="the theorem certifies every initial condition inside its region")


def _grows(ctx):
    c = ctx.cfg("regions20")
    return Ck.theory_grows(c.radii, many_bound(ctx), min(c.X0_max), many_kink(ctx))


def _covers(ctx):
    c = ctx.cfg("cover")
    g = c.spec(c.panels()[0][1])
    # the figure's radii, then quarters of the way to R_cover: growth, not a jump
    radii = tuple(ctx.cfg("regions20").radii) + tuple(f * c.R_cover for f in (0.25, 0.5, 0.75, 1))
    return Ck.covers(many_bound(ctx, "cover"), g.X0, g.V0, radii)


CHECKS = tuple(_conservative(f) for f in FORMS) + (
    Check("N20_theory_grows", "Theoretical region grows with R", run=_grows,
          why="section 6: the theoretical consensus region increases gradually as R grows"),
    Check("cover_theory", "The theoretical region covers the grid at a finite R", run=_covers,
          why="section 6: the region grows \"eventually covering any initial configuration\"; "
              "on the grid of the largest panel the bound must reach every point at R_cover"),
    Check("cover_runs", "Every run converges at R = infinity and at R_cover",
          run=lambda ctx: Ck.all_converge(ctx.data("cover")), thresholds=("consensus_V",),
          why="what the covering region predicts (total feedback for R = infinity, Theorem "
              "HaHaKimExtended for the symmetrised control at R_cover), simulated without early "
              "decisions; the true local mean is the paper's controller"),
) + tuple(_inside(f) for f in FORMS)


def _key(res) -> str:
    m = res.verdict(f"N20_conservative_{PRIMARY}").measured
    r100 = [v for _, v in m.series("ratio_100")]
    areas = res.verdict("N20_theory_grows").measured.series("area_theory")
    return (f"{PRIMARY} form: area(p = 1) / area(theory) = "
            f"{fmt(min(r100)) if r100 else 'n/a'} to {fmt(max(r100)) if r100 else 'n/a'}; "
            "theory area over R: " + ", ".join(fmt(v) for _, v in areas)
            + f"; theory covers the R = 3 grid from R = {fmt(res.ctx.cfg('cover').R_cover)}; "
            "runs in consensus: " + ", ".join(
                f"{t} {pct(v)}"
                for t, v in res.verdict("cover_runs").measured.series("consensus_share")))


FIGURE = Figure(
    number=7, label="fig:5", claim="N = 20 estimate conservative, grows with R",
    caption="Local feedback control: empirical consensus regions and theoretical estimates for "
            "N = 20 agents and different radii R (the estimate is conservative and grows with "
            "R).",
    experiments=("regions20",), evidence=("cover",),
    checks=(f"N20_conservative_{PRIMARY}", f"N20_inside_{PRIMARY}", "N20_theory_grows",
            "cover_theory", "cover_runs"),
    shown=tuple(n for f in FORMS if f != PRIMARY
                for n in (f"N20_conservative_{f}", f"N20_inside_{f}")),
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
          "information feedback control\"", (7,), ("cover_theory", "cover_runs")),
)


def _reach(res) -> str:
    c = res.ctx.cfg("regions20")
    reach = ", ".join(f"{t}: {fmt(v)}" for t, v in Ck.bound_reach(
        res.ctx.data("regions20"), many_bound(res.ctx)).items())
    ins = {f: res.verdict(f"N20_inside_{f}").measured for f in FORMS}
    return (f"**N = {c.N} theoretical region versus the grid.** The certified region of "
            "Theorem HaHaKimExtended is tiny compared with the empirical one: the largest "
            "certified V0 over each panel's X0 values, in units of the panel's lowest grid "
            f"V0, is {reach}. So each panel also has runs placed inside it on purpose "
            f"(`data/{c.name}-inside.mcap`; X0 = f X0_max, f in {list(c.inside_X0)}, "
            f"V0 = g V0_max(X0), g in {list(c.inside_V0)}): "
            + ", ".join(f"{f}: {fmt(m['inside_runs'])} runs, {pct(m['inside_share'])} reach "
                        "consensus" for f, m in ins.items()) + ".")


def _forms(res) -> str:
    c = res.ctx.cfg("regions20")
    return ("**True local mean versus the symmetrised control.** The paper's figures use the "
            "true local mean (eq. truncated_perturbation); Theorem HaHaKimExtended is proved "
            "for the symmetrised form, which conserves vbar and never increases V. The true "
            "local mean does neither (erratum table, star configuration). Figures 5 and 6 use "
            f"the true local mean (for N = 2 the two coincide); for N = {c.N} we record both "
            "forms (" + ", ".join(f"`{f}`" for f in FORMS) + ") and judge the paper's "
            f"claims on `{PRIMARY}`, the theorem's validity on `symmetric`.")


NOTES = (_reach, _forms)
