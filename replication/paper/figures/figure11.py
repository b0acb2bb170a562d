"""Figure 11 (beyond the paper, issue 17): cost against time to consensus, per strategy.

Two panels, members inside / outside the region Theorem thm:hhk certifies for
the uncontrolled model.  One marker per strategy of experiment ``optimal`` at
the ensemble medians of the quadratic cost J and of the first time with
V <= 1e-5, with interquartile bars in both directions.  A strategy with a
member that never reaches 1e-5 by T has an infinite median or quartile; it is
drawn at the right edge (T) with an open marker.  Recorded data only.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

from ..claims.fig11 import FIGURE, quartiles
from . import _style as style

NAME = "figure11"
EXPERIMENT = FIGURE.experiment
MARKERS = {"feedback": "o", "mpc": "s", "optimum": "*"}
PALETTE = matplotlib.colormaps["tab20"]  # 14 strategies: one colour each


def _panel(ax, runs, t_end):
    kinds = runs.groupby("strategy", sort=False).kind.first()
    for k, (s, sub) in enumerate(runs.groupby("strategy", sort=False)):
        J = quartiles(sub.J_quadratic)
        t = np.minimum(quartiles(sub.t_consensus), t_end)
        censored = not np.isfinite(sub.t_consensus.median())
        color = PALETTE(k % PALETTE.N)
        ax.errorbar(t[1], J[1], xerr=[[t[1] - t[0]], [t[2] - t[1]]],
                    yerr=[[J[1] - J[0]], [J[2] - J[1]]], fmt=MARKERS[kinds[s]], color=color,
                    mfc="white" if censored else color, ms=7 if kinds[s] == "optimum" else 5,
                    capsize=2, lw=0.8, label=s)
    ax.set_yscale("log")
    ax.set_xlim(0, t_end * 1.03)
    ax.set_xlabel(r"time to $V \leq 10^{-5}$ (median, IQR)")
    ax.set_ylabel(r"$J = \int_0^T V + \nu\,\frac{1}{N}\sum_i |u_i|^2\,dt$ (median, IQR)")
    ax.grid(True, which="major")


def main(quick: bool = False) -> list[Path]:
    cfg, data = style.load(EXPERIMENT, quick)
    runs = data["runs"]
    fig, axes = style.new_figure(1, 2, figsize=(11.0, 5.6))
    for ax, inside in zip(axes[0], (True, False)):
        sub = runs[runs.inside == inside]
        _panel(ax, sub, cfg.t_end)
        where = "inside" if inside else "outside"
        ax.set_title(f"{sub.member.nunique()} members {where} the certified region")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=7, fontsize=6.5,
               title="open marker: median time not reached by T (drawn at T)",
               title_fontsize=6.5)
    fig.suptitle(rf"Cost and speed of consensus per strategy ($N = {cfg.N}$, "
                 rf"$\nu = {style.fmt(cfg.nu)}$, $T = {style.fmt(cfg.t_end)}$)")
    return style.save(fig, NAME, quick)


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
