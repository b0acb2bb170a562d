"""Figure 9 (beyond the paper): certified, worst-case and random consensus regions at N = 20.

Top: the panels of figure 7 (empirical consensus probability of random initial
conditions, white 80 % contour, red certified region of Theorem
HaHaKimExtended) with, in orange, the one-outlier cluster bound
``clusters.cluster_bound(X0, N, R)``: above it one agent leaving the other
N - 1 fails to reach consensus, so the unconditional region lies between the
red and the orange curves.  Markers: the adversarial search points of
experiment ``worstcase`` (open: every candidate reached consensus; filled: some
candidate failed).  R = 0 points appear in both forms (the forms coincide at
R = 0).  Bottom left: the best configuration found below the cluster bound
(largest failure objective relative to the one-outlier configuration), its
trajectories; bottom right: for every search point, the best objective of each
candidate family relative to the one-outlier configuration (> 0 would beat it).
Recorded data only: experiments ``regions20`` and ``worstcase``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .. import clusters, theory
from ..claims.fig09 import FIGURE
from . import _panels as panels, _style as style, figure7

NAME = "figure9"
FAMILY_MARKERS = {"two clusters": "s", "several clusters": "^", "outlier + noise": "o",
                  "several outliers": "v", "uniform": "x", "optimised": "*"}
BOTTOM_HEIGHT = 3.6


def _overlay(search, N, gamma):
    points = search.groupby("point").agg(R=("R", "first"), form=("form", "first"),
                                         X0=("X0", "first"), V0=("V0", "first"))
    points["fails"] = ~search[search.labelled].groupby("point").consensus.all()

    def draw(ax, form, R):
        x_hi = ax.get_xlim()[1]
        _, Vb, _ = panels.boundary(ax, 1e-3 * x_hi, x_hi,
                                   lambda X: clusters.cluster_bound(X, N, R, gamma),
                                   color=style.WORST_COLOR, lw=2.0, ls=style.WORST_LS)
        # log V0: the certified and worst-case regions are thin strips on figure 7's axes
        # (figure 7's linear-axis label of the certified height is dropped)
        for text in list(ax.texts):
            text.remove()
        ax.set_yscale("log")
        ax.set_ylim(0.1 * float(theory.local_v0_max(x_hi, N, R, gamma)), ax.get_ylim()[1])
        here = points[(points.R == R) & ((points.form == form) | (points.R == 0))]
        for fails, sub in here.groupby("fails"):
            ax.scatter(sub.X0, sub.V0, s=26, marker="o", zorder=9, linewidths=1.1,
                       facecolors=style.WORST_COLOR if fails else "white", edgecolors="black")
    return draw


def _best(ax, run):
    meta = run.meta
    handles = panels.trajectories(ax, run)
    ax.legend(handles=handles, fontsize=6, loc="best")
    ax.set_title(f"best candidate below the cluster bound:\n{meta['family']}, {meta['detail']}\n"
                 rf"$R = {style.fmt(meta['R'])}$ ({meta['form']}), "
                 rf"$X_0 = {style.fmt(meta['X0'])}$, "
                 rf"$V_0 = {meta['V0']:.3g}$", fontsize=7)


def _gains(ax, search):
    pts = search.groupby("point").agg(R=("R", "first"), form=("form", "first"),
                                      X0=("X0", "first"), f=("fraction", "first"))
    rel = search.assign(gain=search.objective - search.objective_outlier)
    for fam, marker in FAMILY_MARKERS.items():
        best = rel[rel.family == fam].groupby("point").gain.max()
        if len(best):
            ax.scatter(best.index, best.to_numpy(), marker=marker, s=22, label=fam,
                       facecolors="none" if marker not in "x*" else None,
                       edgecolors="0.15" if marker not in "x*" else None,
                       color="0.15" if marker in "x*" else None, zorder=3)
    ax.axhline(0.0, color=style.WORST_COLOR, lw=1.6, label="one-outlier configuration")
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.set_xticks(pts.index, [f"R={style.fmt(r)} {fo[:3]}\nX0={style.fmt(x)} f={style.fmt(f)}"
                              for r, fo, x, f in pts.to_numpy()], fontsize=5.5, rotation=90)
    ax.set_ylabel(r"$\log V(T_s)/V_0$ minus the one-outlier value")
    ax.set_title(r"does anything beat one outlier? best candidate per family and point "
                 r"($T_s$ = screening horizon)", fontsize=7.5)
    ax.grid(True, axis="y")
    ax.legend(fontsize=6, ncols=4, loc="lower left")


def main(quick: bool = False) -> list[Path]:
    cfg7, data7 = style.load(figure7.EXPERIMENT, quick)
    cfg, worst = style.load(FIGURE.experiment, quick)
    N, gamma = int(cfg7.N), float(cfg7.gamma)
    search = worst["search"][lambda t: t.X0 > 0]
    if int(cfg.N) != N:
        search = search.iloc[:0]
    *_, (w, h) = figure7.layout(data7.panels)
    fig = Figure(figsize=(w, h + BOTTOM_HEIGHT), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=[h, BOTTOM_HEIGHT])
    extra = [Line2D([], [], color=style.WORST_COLOR, lw=2.0, ls=style.WORST_LS,
                    path_effects=style.halo(3.6),
                    label="cluster bound: one agent leaving N-1 fails above it"),
             Line2D([], [], ls="none", marker="o", mfc="white", mec="black",
                    label="adversarial search point, all candidates converge"),
             Line2D([], [], ls="none", marker="o", mfc=style.WORST_COLOR, mec="black",
                    label="adversarial search point, a candidate fails")]
    figure7.draw(cfg7, data7.panels, parent=top, overlay=_overlay(search, N, gamma),
                 extra_handles=extra)
    top.suptitle(rf"$N = {N}$: certified (red), worst-case (orange) and random-sampling "
                 r"consensus regions, local feedback of radius $R$")
    axes = bottom.subplots(1, 2, width_ratios=[1, 2.2])
    _best(axes[0], worst["best"])
    _gains(axes[1], worst["search"])
    _freeze_layout(fig)
    return style.save(fig, NAME, quick)


def _freeze_layout(fig, digits: int = 6):
    """Solve the constrained layout once and round every panel position.

    With subfigures the layout solution varies in its last bits with the
    process's string-hash seed, which changed the PDF's text coordinates from one
    run to the next; positions rounded to 1e-6 of the figure make it reproducible.
    """
    fig.draw_without_rendering()
    fig.set_layout_engine("none")
    for sub in fig.subfigs:
        box = sub.bbox_relative
        sub.bbox_relative.set_points(np.round(box.get_points(), digits))
    for ax in fig.get_axes():
        ax.set_position(np.round(ax.get_position(original=False).bounds, digits))


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
