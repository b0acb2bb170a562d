"""Figure 6 [fig:4]: two agents, empirical consensus probability over (X0, V0), four radii R.

Colour: the fraction of the recorded runs per grid point that reach consensus
(V(T) <= 1e-5).  Solid line: the Theorem HaHaKimExtended bound, which for N = 2
is the exact criterion in the worst direction (v_rel parallel to x_rel,
separating; ``theory.two_agent_v0_max_worst``): below it every initial
condition reaches consensus.  Dashed contours: the probability that the exact
two-agent criterion predicts for the same initial conditions (column
``exact`` of the sweep), at 20 / 50 / 80 %; closed loops spanning fewer than 3 grid cells in
both directions (sampling noise: far from the origin the probability is a flat
~20-30 %) are left out.  Recorded data only: experiment
``regions2``.
"""
from __future__ import annotations

from pathlib import Path

from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .. import theory
from ..claims.fig06 import FIGURE
from . import _panels as panels, _style as style

NAME = "figure6"
EXPERIMENT = FIGURE.experiment
LEVELS = (0.2, 0.5, 0.8)
#: closed contour loops smaller than this many grid cells in both directions are noise
MIN_LOOP_CELLS = 3.0


def by_radius(maps: dict) -> list:
    """(form, R) keys of the region maps (sweep panels), by radius."""
    return sorted(maps, key=lambda k: (float(k[1]), k[0]))


def main(quick: bool = False) -> list[Path]:
    cfg, data = style.load(EXPERIMENT, quick)
    keys = by_radius(data.panels)
    n = len(keys)
    ncols = 2 if n > 1 else 1
    nrows = max(1, -(-n // ncols))
    fig, axes = style.new_figure(nrows, ncols, figsize=(4.0 * ncols + 0.9, 3.4 * nrows + 0.9))
    mesh = None
    gamma = float(cfg.gamma)
    for k, ax in enumerate(axes.flat):
        if k >= n:
            ax.set_visible(False)
            continue
        form, R = keys[k]
        frame = data.panels[keys[k]]
        per = style.runs_per_point(frame)
        ax.set_title(rf"{style.radius_label(R)},  $\gamma = {style.fmt(gamma)}$,  "
                     rf"{frame.ix.nunique()}$\times${frame.iv.nunique()} grid, {per} runs/point")
        m, xc, vc, _ = panels.probability_map(ax, frame)
        if m is None:
            continue
        mesh = m
        xe = style.cell_edges(xc)
        panels.boundary(ax, 0.0, xe[-1],
                        lambda X, R=float(R): theory.two_agent_v0_max_worst(X, R=R, gamma=gamma))
        if "exact" in frame:
            ex, ev, E = panels.probability_grid(frame, "exact")
            panels.level_lines(ax, ex, ev, E, LEVELS, ls="--",
                               label_fmt=lambda v: f"{100 * v:.0f}%",
                               min_cells=MIN_LOOP_CELLS)
    if mesh is not None:
        fig.colorbar(mesh, ax=axes, shrink=0.85, pad=0.02,
                     label=r"empirical consensus probability ($V(T) \leq 10^{-5}$)")
    handles = [
        Line2D([], [], color=style.THEORY_COLOR, lw=2.0, path_effects=style.halo(3.6),
               label="Theorem HaHaKimExtended (sharp, worst direction): consensus below"),
        Line2D([], [], color=style.CONTOUR_COLOR, lw=1.3, ls="--",
               path_effects=style.halo(2.7, "black"),
               label="exact two-agent criterion: predicted probability 20 / 50 / 80 %"),
        Patch(facecolor=style.UNSAMPLED, edgecolor="none", label="not sampled")]
    fig.legend(handles=handles, loc="outside lower center", ncols=2, frameon=False,
               handlelength=3.5)
    fig.suptitle(rf"Two agents ($N = {cfg.N}$), local feedback of radius $R$: "
                 r"empirical consensus regions and theoretical estimates")
    return style.save(fig, NAME, quick)


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
