"""Figure 1 [fig:1]: leader-based feedback, agent trajectories for four leader weights q.

``u_i = -(v_i - vbar_i)``, ``vbar_i = (1 - q) v_i + q v_1`` (agent 1 is the leader);
one panel per q, all from the same initial condition.  Recorded data only:
``data/leader-q*.mcap`` (experiment ``leader``).
"""
from __future__ import annotations

from pathlib import Path

from ..claims.fig01 import FIGURE
from . import _panels as panels, _style as style

NAME = "figure1"
EXPERIMENT = FIGURE.experiment


def main(quick: bool = False) -> list[Path]:
    cfg, data = style.load(EXPERIMENT, quick)
    fig = panels.trajectory_figure(
        cfg, data,
        title=lambda c: rf"leader weight $q = {style.fmt(c.q)}$",
        highlight=lambda c: int(c.leader),
        highlight_label=f"leader (agent {int(cfg.runs[0][1].leader) + 1}) path",
        suptitle=(r"Leader-based feedback $u_i = -(v_i - \bar v_i)$, "
                  r"$\bar v_i = (1-q)\,v_i + q\,v_1$:  "
                  rf"$N = {cfg.N}$, $X_0 = {style.fmt(cfg.X0)}$, $V_0 = {style.fmt(cfg.V0)}$"))
    return style.save(fig, NAME, quick)


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
