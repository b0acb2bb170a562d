"""Figure 2 [fig:12]: X(t) and V(t) for the leader-feedback runs of figure 1.

Log scale; dashed: the decay bound ``V(t) <= V0 exp(-2 q t)`` of the leader
feedback in the section 6 convention (``theory.leader_decay_bound``, gamma = 1);
dotted: the consensus threshold V = 1e-5 of section 6.  Recorded data only.
"""
from __future__ import annotations

from pathlib import Path

from .. import theory
from ..claims.fig02 import FIGURE
from . import _panels as panels, _style as style

NAME = "figure2"
EXPERIMENT = FIGURE.experiment


def main(quick: bool = False) -> list[Path]:
    cfg, data = style.load(EXPERIMENT, quick)
    curves = panels.decay_curves(cfg, data, "q", "q", lambda V0, t, c: theory.leader_decay_bound(
        V0, t, float(c.q), gamma=float(c.gamma)))
    fig, axes = style.new_figure(1, 2, figsize=(9.0, 4.2), squeeze=True)
    panels.decay(axes[0], axes[1], curves, bound_label=r"bound $V_0\,e^{-2qt}$")
    fig.suptitle(rf"Leader-based feedback, $N = {cfg.N}$: evolution of $X(t)$ and $V(t)$ "
                 rf"for the runs of figure 1")
    return style.save(fig, NAME, quick)


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
