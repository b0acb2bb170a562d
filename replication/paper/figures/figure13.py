"""Figure 13 (beyond the paper, issue 23): consensus regions at equal information.

One panel per sensing radius R: the empirical consensus probability of SDRE-local
(``controls.SDRE(nu, R)``) as cells, and the empirical 80 % contours of SDRE-local
(solid), the true local mean (dashed) and the symmetrised local feedback (dotted),
all three on the same grid and the same initial conditions (experiment
``fair_regions``).  The title of each panel gives the ratio of the areas under the
contours (SDRE-local over each local form, over the whole grid; lower bounds where a
contour reaches the top of the grid).  Recorded data only.
"""
from __future__ import annotations

from pathlib import Path

from matplotlib.lines import Line2D

from ..claims._regions import grid
from ..claims.fig08 import contour_area
from ..claims.fig13 import FIGURE
from . import _panels as panels, _style as style

NAME = "figure13"
EXPERIMENT = FIGURE.experiment
LEVEL = 0.8
STYLES = {"sdre": ("-", "SDRE-local", "black"),
          "mean": ((0, (5, 2.5)), "local feedback, true local mean", "tab:orange"),
          "symmetric": (":", "local feedback, symmetrised", "tab:blue")}


def _area(frame) -> float:
    g = grid(frame)
    return contour_area(g, LEVEL, g.X0_max)[0]


def main(quick: bool = False) -> list[Path]:
    cfg, data = style.load(EXPERIMENT, quick)
    maps = data.panels
    radii = sorted({float(R) for _, R in maps})
    fig, axes = style.new_figure(1, len(radii), figsize=(4.2 * len(radii) + 1.2, 4.2))
    mesh = None
    for ax, R in zip(axes[0], radii):
        if ("sdre", R) in maps:
            mesh, *_ = panels.probability_map(ax, maps["sdre", R])
        areas = {}
        for form, (ls, _, color) in STYLES.items():
            if (form, R) not in maps:
                continue
            xc, vc, P = panels.probability_grid(maps[form, R])
            panels.level_lines(ax, xc, vc, P, [LEVEL], color=color, ls=ls, lw=2.0,
                               outline="white", min_cells=1.5)
            areas[form] = _area(maps[form, R])
        # a measured ratio, two decimals (the report gives four significant digits)
        ratios = ", ".join(f"{areas['sdre'] / areas[f]:.2f} ({f})"
                           for f in ("mean", "symmetric")
                           if f in areas and "sdre" in areas and areas[f] > 0)
        ax.set_title(f"{style.radius_label(R)}\narea ratio SDRE / local: {ratios}", fontsize=8)
    if mesh is not None:
        fig.colorbar(mesh, ax=axes[0].tolist(), label="consensus probability (SDRE-local)",
                     shrink=0.85)
    handles = [Line2D([], [], color=color, ls=ls, lw=2.0, label=f"{lab}, {100 * LEVEL:.0f} %")
               for ls, lab, color in STYLES.values()]
    axes[0, 0].legend(handles=handles, loc="upper right", fontsize=6.5)
    per = max(style.runs_per_point(f) for f in maps.values())
    fig.suptitle(f"Consensus regions at equal information, $N = {cfg.N}$, "
                 f"$\\nu = {style.fmt(cfg.nu)}$, $T = {style.fmt(cfg.t_end)}$ "
                 f"({per} runs per grid point)")
    return style.save(fig, NAME, quick)


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
