"""Figure 8 (fig:6): the 80 % consensus contour moves away from the origin as R grows."""
from __future__ import annotations

from .. import checks as Ck
from . import Check, Claim, Figure
from ._shared import FORMS, PRIMARY
from ._text import fmt


def _contour(form):
    return Check(f"contour_{form}", f"Contour moves outward, form `{form}`",
                 run=lambda ctx: Ck.contour_outward(ctx.data("regions20"), form),
                 thresholds=("level_contour",),
                 why="section 6: the 80 % contours locate farther from the origin as R grows")


CHECKS = tuple(_contour(f) for f in FORMS)


def _key(res) -> str:
    c = res.verdict(f"contour_{PRIMARY}").measured
    return (f"{PRIMARY} form: {fmt(c['conclusive_increases'])}/{fmt(c['pairs'])} consecutive R "
            "pairs with a larger 80 % area; areas " + ", ".join(
                f"{fmt(v)} ({t.split(',')[1]})" for t, v in c.series("area_80")))


FIGURE = Figure(
    number=8, label="fig:6", claim="80 % contour moves outward with R",
    caption="Local feedback control: empirical contour lines of 80 % consensus probability for "
            "different radii (they move away from the origin as R grows).",
    experiments=("regions20",), checks=(f"contour_{PRIMARY}",),
    shown=tuple(f"contour_{f}" for f in FORMS if f != PRIMARY), key_number=_key,
    prose="80 % contour per X0 column: walking up from (V0 = 0, p = 1), the V0 where the "
          "empirical probability first drops below 0.8 (linear interpolation between grid "
          "points); a column that never drops is censored at the panel's V0 max (its height is "
          "only a lower bound). `area_80` integrates the contour over the X0 range common to "
          "all panels; the pairwise comparison uses only the X0 where the smaller-R contour is "
          f"not censored. Status from the `{PRIMARY}` form.")

CLAIMS = (
    Claim("contour_outward", "The 80 % contour moves away from the origin as R grows",
          "section 6: \"contour lines showing the 80% probability of consensus for different "
          "radii locate farther from the origin as R increases\"", (8,), FIGURE.checks),
)


def _censored(res) -> str:
    n = res.ctx.cfg("regions20").n_X
    cens = ", ".join(f"{t}: {fmt(v)}/{n}" for f in FORMS
                     for t, v in res.verdict(f"contour_{f}").measured.series("censored_columns"))
    return ("**80 % contour at small X0.** At small X0 the empirical probability stays >= 0.8 "
            "up to the top of some panels, so there the contour is censored (a lower bound); "
            f"censored columns per panel within the common X0 range: {cens}. Figure 8's check "
            "compares radii only where the smaller radius' contour is inside its panel.")


NOTES = (_censored,)
