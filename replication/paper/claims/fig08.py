"""Figure 8 (fig:6): the 80 % consensus contour moves away from the origin as R grows."""
from __future__ import annotations

from typing import Mapping

import numpy as np

from .. import experiments
from ..checks import Measured, NOT_REPRODUCED, PARTIAL, REPRODUCED, Verdict, threshold_value
from . import Check, Claim, Figure
from ._regions import Grid, grid, panel_keys, region_panel
from ._shared import FORMS, PRIMARY
from ._text import fmt


def contour_heights(g: Grid, level: float) -> tuple[np.ndarray, np.ndarray]:
    """Per X0 column, the V0 where the empirical probability first drops below ``level``.

    Walking up the column from ``(V0 = 0, p = 1)`` (no velocity spread is
    consensus), the crossing is linearly interpolated between the last point with
    ``p >= level`` and the first with ``p < level``.  Columns that never drop
    below ``level`` are censored at ``V0_max``.  Returns (heights, censored).
    """
    h = np.empty(len(g.X0))
    cens = np.zeros(len(g.X0), bool)
    for i in range(len(g.X0)):
        vs = np.concatenate([[0.0], g.V0])
        ps = np.concatenate([[1.0], g.P[i]])
        bad = np.nonzero(ps < level - 1e-12)[0]
        if not bad.size:
            h[i], cens[i] = g.V0_max, True
            continue
        j = bad[0]
        p0, p1 = ps[j - 1], ps[j]
        h[i] = vs[j - 1] + (p0 - level) / (p0 - p1) * (vs[j] - vs[j - 1])
    return h, cens


def _steps(g: Grid, values: np.ndarray, X0_common: float):
    """Piecewise-constant function on the column cells ``[i dX, (i+1) dX]`` cut at
    ``X0_common``: list of (a, b, value)."""
    out = []
    for i in range(len(g.X0)):
        a, b = i * g.dX, min((i + 1) * g.dX, X0_common)
        if b > a:
            out.append((a, b, values[i]))
    return out


def _at(steps, x):
    for a, b, val in steps:
        if a <= x < b:
            return val
    return steps[-1][2]


def contour_area(g: Grid, level: float, X0_common: float) -> tuple[float, int]:
    """``int_0^{X0_common}`` of the piecewise-constant contour height (columns are cells
    ``[i dX, (i+1) dX]``) and the number of censored columns it used; with censored
    columns the area is a lower bound."""
    h, cens = contour_heights(g, level)
    st = _steps(g, h, X0_common)
    return float(sum((b - a) * val for a, b, val in st)), int(cens[: len(st)].sum())


def contour_pair(g_small: Grid, g_big: Grid, level: float, X0_common: float) -> dict:
    """Compare the contour areas of two panels (smaller R first) where that is conclusive.

    A censored column of the smaller-R panel only gives a lower bound, so the
    comparison is restricted to the set S of X0 in [0, X0_common] where the
    smaller-R column is not censored.  Over S: ``big > small`` with the
    larger-R heights (a lower bound where censored) is a conclusive increase;
    ``big <= small`` with no censored larger-R column in S is a conclusive
    decrease; anything else (or S empty) is inconclusive.
    """
    hs, cs = contour_heights(g_small, level)
    hb, cb = contour_heights(g_big, level)
    ss, sb = _steps(g_small, np.c_[hs, cs], X0_common), _steps(g_big, np.c_[hb, cb], X0_common)
    cuts = sorted({0.0, float(X0_common), *[a for a, _, _ in ss + sb], *[b for _, b, _ in ss + sb]})
    measure = a_small = a_big = 0.0
    big_censored = False
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b <= a:
            continue
        m = 0.5 * (a + b)
        h_s, c_s = _at(ss, m)
        h_b, c_b = _at(sb, m)
        if c_s:
            continue
        measure += b - a
        a_small += (b - a) * h_s
        a_big += (b - a) * h_b
        big_censored |= bool(c_b)
    if measure <= 0:
        verdict = "inconclusive"
    elif a_big > a_small:
        verdict = "increase"
    elif not big_censored:
        verdict = "decrease"
    else:
        verdict = "inconclusive"
    return {"measure": measure, "area_small": a_small, "area_big": a_big, "verdict": verdict}


def contour_outward(frames: Mapping, form: str, thresholds: Mapping | None = None) -> Verdict:
    """Figure 8: the 80 % contour moves away from the origin as R grows.

    Heights of the 80 % contour per X0 column (:func:`contour_heights`), in
    absolute (X0, V0) units, over the X0 range common to all panels
    ``[0, min X0_max]``.  For each pair of consecutive radii the areas under the
    two contours are compared by :func:`contour_pair` on the X0 set where the
    smaller-R contour is inside its panel (not censored).  Every pair a
    conclusive increase: reproduced; some conclusive decrease: not reproduced;
    otherwise (some inconclusive): partial.  The whole-range areas are reported
    too (lower bounds where columns are censored).
    """
    lev = threshold_value("level_contour", thresholds)
    keys = [k for k in panel_keys(frames) if k[0] == form]  # by R
    grids = {k: grid(frames[k]) for k in keys}
    xc = min(g.X0_max for g in grids.values()) if grids else 0.0
    measured = Measured([("X0_common", "", xc)])
    for k in keys:
        area, n_cens = contour_area(grids[k], lev, xc)
        measured["area_80", region_panel(form, k[1])] = area
        measured["censored_columns", region_panel(form, k[1])] = n_cens
    verdicts = []
    for a, b in zip(keys, keys[1:]):
        res = contour_pair(grids[a], grids[b], lev, xc)
        tag = f"{form},R={float(a[1]):g}->{float(b[1]):g}"
        measured["compared_X0_length", tag] = res["measure"]
        measured["area_80_smaller_R", tag] = res["area_small"]
        measured["area_80_larger_R", tag] = res["area_big"]
        measured["increase", tag] = res["verdict"] == "increase"
        verdicts.append(res["verdict"])
    measured["pairs"] = len(verdicts)
    measured["conclusive_increases"] = verdicts.count("increase")
    if verdicts and all(v == "increase" for v in verdicts):
        status = REPRODUCED
    elif "decrease" in verdicts or not verdicts:
        status = NOT_REPRODUCED
    else:
        status = PARTIAL
    return Verdict(status, measured,
                   f"for each pair of consecutive R: area under the {100 * lev:g} % contour "
                   f"over the X0 in [0, {xc:g}] where the smaller-R contour stays inside its "
                   "panel is larger for the larger R (all pairs: reproduced; a decrease: not "
                   "reproduced; only inconclusive otherwise: partial)")


def _contour(form):
    return Check(f"contour_{form}", f"Contour moves outward, form `{form}`",
                 run=lambda ctx: contour_outward(ctx.data(experiments.REGIONS20).panels, form),
                 thresholds=("level_contour",),
                 why="section 6: the 80 % contours locate farther from the origin as R grows")


#: form -> its check, one per controller form
CONTOUR = {form: _contour(form) for form in FORMS}
CHECKS = tuple(CONTOUR.values())


def _key(res) -> str:
    c = res.verdict(CONTOUR[PRIMARY]).measured
    return (f"{PRIMARY} form: {fmt(c['conclusive_increases'])}/{fmt(c['pairs'])} consecutive R "
            "pairs with a larger 80 % area; areas " + ", ".join(
                f"{fmt(v)} ({t.split(',')[1]})" for t, v in c.series("area_80")))


FIGURE = Figure(
    number=8, label="fig:6", claim="80 % contour moves outward with R",
    caption="Local feedback control: empirical contour lines of 80 % consensus probability for "
            "different radii (they move away from the origin as R grows).",
    experiments=(experiments.REGIONS20,), checks=(CONTOUR[PRIMARY],),
    shown=tuple(CONTOUR[f] for f in FORMS if f != PRIMARY), key_number=_key,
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
    n = res.ctx.cfg(experiments.REGIONS20).n_X
    cens = ", ".join(f"{t}: {fmt(v)}/{n}" for f in FORMS
                     for t, v in res.verdict(CONTOUR[f]).measured.series("censored_columns"))
    return ("**80 % contour at small X0.** At small X0 the empirical probability stays >= 0.8 "
            "up to the top of some panels, so there the contour is censored (a lower bound); "
            f"censored columns per panel within the common X0 range: {cens}. Figure 8's check "
            "compares radii only where the smaller radius' contour is inside its panel.")


NOTES = (_censored,)
