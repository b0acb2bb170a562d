"""Figure 10 (beyond the paper): growth of the consensus boundaries with N, uncontrolled model.

One panel per X0 of experiment ``growth``: V0_max(N) on log-log axes for
N = 2 .. 1000 of the certified boundary of Theorem thm:hhk
(``theory.hhk_v0_max``, red) and of the one-outlier cluster bound
(``clusters.cluster_bound``, orange dashed; the unconditional region lies
between them), and, from the recorded runs, the random-sampling 100 % and
80 % boundaries (largest grid V0 below which every grid point has p = 1,
resp. p >= 0.8; the bar spans the grid cell up to the next grid value).
Right panel: the sharpness factor cluster bound / theorem, and the ratio of
the random 100 % boundary to the cluster bound.  Recorded data only.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import clusters, theory
from ..experiments import growth
from ..claims.fig10 import FIGURE
from . import _style as style

NAME = "figure10"
EXPERIMENT = FIGURE.experiment
N_CURVE = np.unique(np.geomspace(2, 1000, 200).round().astype(int))
LEVELS = ((1.0, "o", "random sampling, 100 % boundary"),
          (0.8, "s", "random sampling, 80 % boundary"))


def main(quick: bool = False) -> list[Path]:
    cfg, frame = style.load(EXPERIMENT, quick)
    X0s = sorted(frame.X0.unique())
    grid = np.geomspace(cfg.V0_min, cfg.V0_max, cfg.n_V)
    fig, axes = style.new_figure(1, len(X0s) + 1, figsize=(4.1 * (len(X0s) + 1), 4.3))
    ratio_ax = axes[0, -1]
    for k, X0 in enumerate(X0s):
        ax = axes[0, k]
        thm = np.array([float(theory.hhk_v0_max(X0, n)) for n in N_CURVE])
        worst = np.array([float(clusters.cluster_bound(X0, n)) for n in N_CURVE])
        ax.plot(N_CURVE, thm, color=style.THEORY_COLOR, lw=2.0, label="Theorem thm:hhk (certified)")
        ax.plot(N_CURVE, worst, color=style.WORST_COLOR, lw=2.0, ls=style.WORST_LS,
                label="cluster bound (one outlier fails above)")
        ax.fill_between(N_CURVE, thm, worst, color=style.WORST_COLOR, alpha=0.15, lw=0,
                        label="unconditional boundary lies here")
        color = style.COLORS[k]
        for j, (level, marker, label) in enumerate(LEVELS):
            b = growth.boundaries(frame, level)
            b = b[b.X0 == X0]
            nxt = [grid[min(np.searchsorted(grid, v) + 1, len(grid) - 1)] for v in b.V0]
            shift = 1.0 + 0.06 * (j - 0.5)   # side by side, not on top of each other
            ax.errorbar(b.N * shift, b.V0, yerr=[np.zeros(len(b)), np.array(nxt) - b.V0],
                        fmt=marker, color="0.15", mfc="white" if j else "0.15", ms=5,
                        capsize=2, lw=0.8, label=label)
            if level == 1.0:
                worst_at = np.array([float(clusters.cluster_bound(X0, n)) for n in b.N])
                ratio_ax.plot(b.N, b.V0.to_numpy() / worst_at, marker, color=color, ms=5,
                              label=rf"random 100 % / cluster bound, $X_0 = {style.fmt(X0)}$")
        ratio_ax.plot(N_CURVE, worst / thm, color=color, lw=1.6,
                      label=rf"cluster bound / theorem, $X_0 = {style.fmt(X0)}$")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(r"number of agents $N$")
        ax.set_ylabel(r"largest $V_0$ of the region")
        ax.set_title(rf"$X_0 = {style.fmt(X0)}$, uncontrolled")
        ax.grid(True, which="major")
        ax.legend(fontsize=6.5, loc="lower left")
    ratio_ax.set_xscale("log")
    ratio_ax.set_yscale("log")
    ratio_ax.set_xlabel(r"number of agents $N$")
    ratio_ax.set_ylabel("ratio of boundaries")
    ratio_ax.set_title("sharpness of the theorem; drift of random sampling")
    ratio_ax.grid(True, which="major")
    ratio_ax.legend(fontsize=6.5, loc="upper left")
    fig.suptitle(r"Growth in $N$ of the certified, worst-case and random-sampling consensus "
                 rf"boundaries ({cfg.per_point} random runs per grid point, V0 grid ratio "
                 rf"{grid[1] / grid[0]:.2f})")
    return style.save(fig, NAME, quick)


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
