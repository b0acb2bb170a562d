"""Figure 4 [fig:22]: X(t) and V(t) for the perturbed-feedback runs of figure 3.

Log scale; dashed: ``V0 exp(-2 alpha t)``, the decay of plain total feedback
with gain alpha (``theory.total_decay_bound``), for comparison: at eps = 1e-5 the
perturbation is nearly uniform, so the runs follow it closely.  Dotted: the
consensus threshold V = 1e-5.  Recorded data only.
"""
from __future__ import annotations

from pathlib import Path

from .. import theory
from ..claims.fig04 import FIGURE
from . import _panels as panels, _style as style

NAME = "figure4"
EXPERIMENT = FIGURE.experiment


def main(quick: bool = False) -> list[Path]:
    cfg, data = style.load(EXPERIMENT, quick)
    curves = panels.decay_curves(cfg, data, r"\alpha", "alpha",
                                 lambda V0, t, c: theory.total_decay_bound(V0, t, float(c.alpha)))
    c0 = cfg.runs[0][1]
    fig, axes = style.new_figure(1, 2, figsize=(9.0, 4.2), squeeze=True)
    panels.decay(axes[0], axes[1], curves,
                 bound_label=r"$V_0\,e^{-2\alpha t}$: total feedback rate $2\alpha$")
    fig.suptitle(rf"Perturbed total feedback ($\beta = {style.fmt(c0.beta)}$, "
                 rf"$\epsilon = {style.fmt(c0.eps)}$, $N = {cfg.N}$): $X(t)$ and $V(t)$ "
                 rf"for the runs of figure 3")
    return style.save(fig, NAME, quick)


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
