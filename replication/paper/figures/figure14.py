"""Figure 14 (beyond the paper, issue 28): cost-consensus fronts at equal information.

One panel per sensing radius R (experiment ``fronts``, N = 20, the members of
``fair``): for each decentralised family, its consensus share (members with V(T) <=
1e-5, in %) against its median cost J = int_0^T [V + nu |u|^2 / N] dt (nu = 1/4 for
every family) as its parameter varies, one front per family, joined in parameter
order: the local feedback (both forms) over its gain, SDRE-local over its price nu,
MPC-local over its horizon H (on its subset of members, named in the legend), and
any further family recorded (the learned feedback).  The first and the last
parameter value of each front are written beside its ends.  Up and to the left is
better; the verdict of figure 14 asks whether an optimality-based front dominates
every local-feedback point.  Recorded data only.
"""
from __future__ import annotations

from pathlib import Path

from ..claims._fair import front
from ..claims.fig14 import FIGURE
from . import _style as style

NAME = "figure14"
EXPERIMENT = FIGURE.experiment
#: family -> (label, marker, line style, colour); a family not listed gets a default
STYLES = {"local_mean": ("local feedback, true local mean", "o", "--", "tab:orange"),
          "local_symmetric": ("local feedback, symmetrised", "s", ":", "tab:blue"),
          "sdre_local": ("SDRE-local", "D", "-", "black"),
          "mpc_local": ("MPC-local", "^", "-.", "tab:red"),
          "learned": ("learned feedback", "v", "-", "tab:green")}
SYMBOLS = {"gain": r"\gamma", "nu": r"\nu", "H": "H"}


def _style(family: str, k: int):
    return STYLES.get(family, (family.replace("_", " "), "P", "-", style.COLORS[k % 7]))


def main(quick: bool = False) -> list[Path]:
    cfg, runs = style.load(EXPERIMENT, quick)
    thr = cfg.fair.threshold
    radii = sorted(float(R) for R in runs.R.unique())
    fig, axes = style.new_figure(1, len(radii), figsize=(max(4.4 * len(radii), 8.0), 4.4))
    size = int(runs.member.nunique())
    for ax, R in zip(axes[0], radii):
        at = runs[runs.R == R]
        for k, family in enumerate(dict.fromkeys(at.family)):
            rows = at[at.family == family]
            pts = front(rows, thr)
            label, marker, ls, color = _style(family, k)
            param = rows.parameter.iloc[0]
            n = int(pts.members.max())
            sym = SYMBOLS.get(param, param)
            lab = f"{label} (${sym}$)" + ("" if n == size else f", {n} members")
            ax.plot(pts.median_J, 100 * pts.share, marker=marker, ls=ls, color=color, ms=4,
                    lw=1.2, label=lab)
            for i, ha in ((0, "right"), (len(pts) - 1, "left")):
                ax.annotate(f"${sym}={style.fmt(pts.value.iloc[i])}$",
                            (pts.median_J.iloc[i], 100 * pts.share.iloc[i]), fontsize=6,
                            color=color, ha=ha, va="bottom", xytext=(0, 3),
                            textcoords="offset points")
        ax.set_title(style.radius_label(R))
        ax.set_ylim(-5, 105)
        ax.set_xlabel(r"median cost $J = \int_0^T (V + \nu |u|^2/N)\,dt$ (length$^2$/time)")
        ax.grid(True)
    axes[0, 0].set_ylabel(f"consensus share, $V(T) \\leq {style.fmt(thr)}$ (% of members)")
    axes[0, -1].legend(loc="lower right", fontsize=6.5)
    fig.suptitle(f"Cost-consensus fronts at equal information, $N = {cfg.N}$, "
                 f"$T = {style.fmt(cfg.fair.t_end)}$, $\\nu = {style.fmt(cfg.fair.nu)}$ in $J$ "
                 f"({size} members)")
    return style.save(fig, NAME, quick)


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
