"""Figure 5 [fig:3]: local feedback of radius R, trajectories of N = 40 agents for six radii.

The control is the true local mean over the ball of radius R (eq.
truncated_perturbation, gamma = 1); R = 0 is the uncontrolled Cucker-Smale model.
Each panel marks the ball of radius R around the final position of the agent
with the most neighbours in it (the reach of its control).  Recorded data only: ``data/local-R*.mcap`` (experiment ``local``).
"""
from __future__ import annotations

from pathlib import Path

from ..claims.fig05 import FIGURE
from . import _panels as panels, _style as style

NAME = "figure5"
EXPERIMENT = FIGURE.experiment


def main(quick: bool = False) -> list[Path]:
    return panels.trajectory_page(
        NAME, EXPERIMENT, quick,
        title=lambda c: style.radius_label(c.R),
        ball=lambda c: float(c.R) if float(c.R) > 0 else None,
        panel_size=(3.5, 3.3),
        suptitle=lambda cfg, c0: (
            r"Local feedback $u_i = \gamma(\bar v_{R,i} - v_i)$, "
            r"$\bar v_{R,i}$ = mean velocity within distance $R$ of agent $i$" "\n"
            rf"$\gamma = {style.fmt(c0.gamma)}$, $N = {cfg.N}$, $X_0 = {style.fmt(cfg.X0)}$, "
            rf"$V_0 = {style.fmt(cfg.V0)}$"))


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
