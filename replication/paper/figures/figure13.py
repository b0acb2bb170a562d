"""Figure 13 (beyond the paper, issues 23 and 28): consensus regions at equal information
and matched effort.

One column per sensing radius R, one row per horizon T and local form (experiment
``fair_regions``): the empirical consensus probability of SDRE-local
(``controls.SDRE(nu, R)``) as cells, its empirical 80 % contour (solid black), and the
80 % contours of the local feedback of that form at three gains, all on the same grid
and the same initial conditions: the paper's gain 1 (dashed), the cost-optimal gain
gamma*(R) of experiment ``fair`` (dash-dotted) and SDRE-local's pull on an isolated
ball, 1/sqrt(nu) (dotted).  The title of each panel gives the ratio of the areas under
the contours, SDRE-local over the local feedback at each gain (over the whole grid;
lower bounds where a contour reaches the top of the grid).  The verdict compares
SDRE-local with the two matched gains; the paper's gain is context.  Recorded data
only.
"""
from __future__ import annotations

from pathlib import Path

from matplotlib.lines import Line2D

from ..claims._regions import grid
from ..claims.fig08 import contour_area
from ..claims.fig13 import FIGURE, SDRE_FORM
from ..experiments.fair_regions import LEARNED, PAPER, PULL, TUNED
from . import _panels as panels, _style as style

NAME = "figure13"
EXPERIMENT = FIGURE.experiment
LEVEL = 0.8
#: gain kind -> (line style, legend, colour)
GAIN_STYLES = {PAPER: ((0, (5, 2.5)), "the paper's gain 1", "tab:orange"),
               TUNED: ("-.", r"its cost-optimal gain $\gamma^*(R)$", "tab:cyan"),
               PULL: (":", r"SDRE-local's pull $1/\sqrt{\nu}$", "tab:pink")}
#: the learned feedback's contour, where recorded
LEARNED_STYLE = ("-", "learned from SDRE (its fitted gain)", "tab:green")
FORMS = {"mean": "true local mean", "symmetric": "symmetrised"}
SHORT = {PAPER: "1", TUNED: r"\gamma^*", PULL: r"1/\sqrt{\nu}"}


def _area(frame) -> float:
    g = grid(frame)
    return contour_area(g, LEVEL, g.X0_max)[0]


def _panel(ax, maps, cfg, form, R, T):
    """One panel; the colour mesh of SDRE-local."""
    sdre = maps[SDRE_FORM, "", R, T]
    mesh, *_ = panels.probability_map(ax, sdre)
    xc, vc, P = panels.probability_grid(sdre)
    panels.level_lines(ax, xc, vc, P, [LEVEL], color="black", ls="-", lw=2.0,
                       outline="white", min_cells=1.5)
    a_s, ratios = _area(sdre), []
    for kind in cfg.gains:
        ls, _, color = GAIN_STYLES[kind]
        frame = maps[form, kind, R, T]
        xc, vc, P = panels.probability_grid(frame)
        panels.level_lines(ax, xc, vc, P, [LEVEL], color=color, ls=ls, lw=2.0,
                           outline="white", min_cells=1.5)
        a = _area(frame)
        # a measured ratio, two decimals (the report gives four significant digits)
        ratio = f"{a_s / a:.2f}" if a > 0 else "inf"
        ratios.append(f"{ratio} (${SHORT[kind]} = {float(frame.gain.iloc[0]):.3g}$)")
    learned = maps.get((LEARNED, "", R, T))
    if learned is not None:
        ls, _, color = LEARNED_STYLE
        xc, vc, P = panels.probability_grid(learned)
        panels.level_lines(ax, xc, vc, P, [LEVEL], color=color, ls=ls, lw=1.2,
                           outline="white", min_cells=1.5)
        a = _area(learned)
        ratios.append(f"learned {a_s / a:.2f}" if a > 0 else "learned inf")
    ax.set_title(f"{style.radius_label(R)}, $T = {style.fmt(T)}$, {FORMS.get(form, form)}\n"
                 f"area SDRE / local: {', '.join(ratios)}", fontsize=7)
    return mesh


def main(quick: bool = False) -> list[Path]:
    cfg, data = style.load(EXPERIMENT, quick)
    maps = data.panels
    rows = [(T, form) for T in cfg.t_ends for form in cfg.local_forms]
    fig, axes = style.new_figure(len(rows), len(cfg.radii),
                                 figsize=(max(4.4 * len(cfg.radii), 7.0) + 1.2,
                                          3.9 * len(rows)))
    mesh = None
    for r, (T, form) in enumerate(rows):
        for ax, R in zip(axes[r], cfg.radii):
            mesh = _panel(ax, maps, cfg, form, R, T)
    if mesh is not None:
        fig.colorbar(mesh, ax=axes.ravel().tolist(), label="consensus probability (SDRE-local)",
                     shrink=0.6)
    handles = [Line2D([], [], color="black", ls="-", lw=2.0,
                      label=f"SDRE-local, {100 * LEVEL:.0f} %")]
    handles += [Line2D([], [], color=color, ls=ls, lw=2.0,
                       label=f"local feedback at {lab}, {100 * LEVEL:.0f} %")
                for kind, (ls, lab, color) in GAIN_STYLES.items() if kind in cfg.gains]
    if any(key[0] == LEARNED for key in maps):
        ls, lab, color = LEARNED_STYLE
        handles.append(Line2D([], [], color=color, ls=ls, lw=1.2,
                              label=f"feedback {lab}, {100 * LEVEL:.0f} %"))
    axes[0, 0].legend(handles=handles, loc="upper right", fontsize=6)
    per = max(style.runs_per_point(f) for f in maps.values())
    fig.suptitle(f"Consensus regions at equal information and matched effort, $N = {cfg.N}$, "
                 f"$\\nu = {style.fmt(cfg.nu)}$ ({per} runs per grid point)")
    return style.save(fig, NAME, quick)


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
