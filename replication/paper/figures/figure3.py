"""Figure 3 [fig:2]: total feedback under a structured perturbation, trajectories for four alpha.

``u_i = -alpha (v_i - vbar) - beta Delta_i``, ``Delta_i = (1/eta_i) sum_j omega_ij
(v_j - vbar)``, ``omega_ij = (1 + r_ij^2)^-eps`` (beta = 10, eps = 1e-5 as in the
paper); one panel per alpha, same initial condition.  Recorded data only:
``data/perturbed-alpha*.mcap`` (experiment ``perturbed``).
"""
from __future__ import annotations

from pathlib import Path

from ..claims.fig03 import FIGURE
from . import _panels as panels, _style as style

NAME = "figure3"
EXPERIMENT = FIGURE.experiment


def main(quick: bool = False) -> list[Path]:
    return panels.trajectory_page(
        NAME, EXPERIMENT, quick,
        title=lambda c: rf"correct-information gain $\alpha = {style.fmt(c.alpha)}$",
        suptitle=lambda cfg, c0: (
            r"Perturbed total feedback $u_i = -\alpha(v_i - \bar v) - \beta\Delta_i$:  "
            rf"$\beta = {style.fmt(c0.beta)}$, $\epsilon = {style.fmt(c0.eps)}$, "
            rf"$N = {cfg.N}$, $X_0 = {style.fmt(cfg.X0)}$, $V_0 = {style.fmt(cfg.V0)}$"))


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
