"""Figure 12 (beyond the paper, issue 17): which agents are controlled when.

One raster per strategy recorded in ``optimal-raster.mcap`` (the sparse optimum,
the farthest-agent feedback, the local feedback of radius 1), for one member
outside the certified region: agent (rows) against time (columns), shaded by
|u_i| (largest over the step's RK4 stages), white where |u_i| <= 1e-8 (not
controlled).  Recorded data only.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.ticker import MaxNLocator

from ...engine.optimal import CONTROLLED
from ..claims.fig12 import FIGURE
from . import _style as style

NAME = "figure12"
EXPERIMENT = FIGURE.experiment


def main(quick: bool = False) -> list[Path]:
    cfg, data = style.load(EXPERIMENT, quick)
    raster = data["raster"]
    labels = list(dict.fromkeys(raster.strategy))
    fig, axes = style.new_figure(len(labels), 1, figsize=(9.0, 2.2 * len(labels) + 0.6))
    top = max(float(raster.norm.max()), 10 * CONTROLLED)
    norm = LogNorm(vmin=max(1e-4, top * 1e-4), vmax=top)
    for ax, label in zip(axes[:, 0], labels):
        sub = raster[raster.strategy == label]
        K, N = int(sub.step.max()) + 1, int(sub.agent.max()) + 1
        Z = np.full((N, K), np.nan)
        Z[sub.agent.to_numpy(), sub.step.to_numpy()] = sub.norm.to_numpy()
        Z[Z <= CONTROLLED] = np.nan
        im = ax.imshow(Z, aspect="auto", origin="lower", cmap="viridis", norm=norm,
                       extent=(0, K * cfg.dt, -0.5, N - 0.5), interpolation="nearest")
        share = np.isfinite(Z).mean()
        ax.set_title(f"{label}: {100 * share:.1f} % of the agent-time controlled", fontsize=8)
        ax.set_ylabel("agent")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    axes[-1, 0].set_xlabel(style.TIME_LABEL)
    fig.colorbar(im, ax=axes[:, 0].tolist(), label=r"$|u_i|$", shrink=0.8)
    fig.suptitle(rf"Controlled agents over time ($N = {cfg.N}$, one initial condition outside "
                 rf"the certified region; blank: $|u_i| \leq 10^{{-8}}$)")
    return style.save(fig, NAME, quick)


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
