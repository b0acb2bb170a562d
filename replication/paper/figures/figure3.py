"""Figure 3 [fig:2]: total feedback under a structured perturbation, trajectories for four alpha.

``u_i = -alpha (v_i - vbar) - beta Delta_i``, ``Delta_i = (1/eta_i) sum_j omega_ij
(v_j - vbar)``, ``omega_ij = (1 + r_ij^2)^-eps`` (beta = 10, eps = 1e-5 as in the
paper); one panel per alpha, same initial condition.  Recorded data only:
``data/perturbed-alpha*.mcap`` (experiment ``perturbed``).
"""
from __future__ import annotations

from pathlib import Path

from . import _panels as P, _style as S, experiment

NAME = "figure3"
EXPERIMENT = experiment(NAME)


def main(quick: bool = False) -> list[Path]:
    cfg, data = S.load(EXPERIMENT, quick)
    c0 = cfg.runs[0][1]
    fig = P.trajectory_figure(
        cfg, data,
        title=lambda c: rf"correct-information gain $\alpha = {S.fmt(c.alpha)}$",
        suptitle=(r"Perturbed total feedback $u_i = -\alpha(v_i - \bar v) - \beta\Delta_i$:  "
                  rf"$\beta = {S.fmt(c0.beta)}$, $\epsilon = {S.fmt(c0.eps)}$, "
                  rf"$N = {cfg.N}$, $X_0 = {S.fmt(cfg.X0)}$, $V_0 = {S.fmt(cfg.V0)}$"))
    return S.save(fig, NAME, quick)


if __name__ == "__main__":
    raise SystemExit(S.cli(main))
