"""Figure 7 [fig:5]: N = 20, empirical consensus probability and the theoretical estimate, six radii.

For every radius R two maps side by side: the true local mean over the ball
(the controller of the paper's figures, form "mean") and the symmetrised
controller that Theorem HaHaKimExtended covers (form "symmetric").  Colour: the
fraction of the recorded runs per grid point that reach consensus (V(T) <=
1e-5); white line: the empirical 80 % contour; red line (hatched below): the
region certified by the theorem, ``theory.local_v0_max(X0, N, R)`` (R = 0 is
Ha-Ha-Kim).  That region is small: the axes start at the origin (the grey
strip is not sampled), the curve is drawn thick and its height at X0 = 0 is
printed on each panel.  Recorded data only: experiment ``regions20``.
"""
from __future__ import annotations

import math
from pathlib import Path

from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .. import theory
from ..claims.fig07 import FIGURE
from . import _panels as panels, _style as style

NAME = "figure7"
EXPERIMENT = FIGURE.experiment
LEVEL = 0.8
FORMS = {"mean": "true local mean", "symmetric": "symmetrised (Theorem HaHaKimExtended)"}
PAIRS_PER_ROW = 2


def main(quick: bool = False) -> list[Path]:
    cfg, data = style.load(EXPERIMENT, quick)
    fig, _ = draw(cfg, data.panels)
    return style.save(fig, NAME, quick)


def layout(maps: dict):
    """(radii, forms, nrows, ncols, figsize in inches) of the panel grid for the
    region maps ``(form, R) -> sweep frame``."""
    radii = sorted({float(k[1]) for k in maps})
    forms = [f for f in FORMS if any((f, R) in maps for R in radii)] + sorted(
        {k[0] for k in maps} - set(FORMS))
    per_row = max(1, min(PAIRS_PER_ROW, len(radii)))
    nrows = max(1, math.ceil(len(radii) / per_row))
    ncols = per_row * len(forms)
    return radii, forms, nrows, ncols, (3.25 * ncols + 0.8, 2.95 * nrows + 1.0)


def draw(cfg, maps: dict, parent=None, overlay=None, extra_handles=()):
    """Draw the region maps ``(form, R) -> sweep frame`` as panels into ``parent`` (a
    Figure or SubFigure; default: a new figure).

    ``overlay(ax, form, R)``, if given, draws on every panel after the figure-7
    layers and ``extra_handles`` join the legend (figure 9 adds the worst-case
    layers this way).  Returns (the figure or subfigure, {(form, R): axes}).
    """
    radii, forms, nrows, ncols, figsize = layout(maps)
    N, gamma = int(cfg.N), float(cfg.gamma)
    per_row = ncols // len(forms) if forms else 1
    if parent is None:
        fig, axes = style.new_figure(nrows, ncols, figsize=figsize)
    else:
        fig, axes = parent, parent.subplots(nrows, ncols, squeeze=False)
    axes_at = {}
    mesh = None
    for ax in axes.flat:
        ax.set_visible(False)
    for k, R in enumerate(radii):
        for j, form in enumerate(forms):
            if (form, R) not in maps:
                continue
            ax = axes[k // per_row, (k % per_row) * len(forms) + j]
            ax.set_visible(True)
            axes_at[(form, R)] = ax
            frame = maps[(form, R)]
            ax.set_title(f"{style.radius_label(R)}\n{FORMS.get(form, form)}", fontsize=8.5)
            m, xc, vc, Pm = panels.probability_map(ax, frame)
            if m is None:
                continue
            mesh = m
            xe, ve = style.cell_edges(xc), style.cell_edges(vc)
            fn = (lambda X, R=R: theory.local_v0_max(X, N, R, gamma=gamma))
            _, Vb, _ = panels.boundary(ax, 0.0, xe[-1], fn, lw=2.6, fill=True)
            panels.level_lines(ax, xc, vc, Pm, [LEVEL], ls="-", lw=1.4, label_fmt=None)
            ax.annotate(rf"certified: $V_0 \leq {float(Vb[0]):.2g}$ at $X_0 = 0$",
                        xy=(0.0, float(Vb[0])), xytext=(0.04, min(0.85, 0.05 + float(Vb[0]) / ve[-1])),
                        textcoords="axes fraction", fontsize=6.5, color=style.THEORY_COLOR,
                        ha="left", va="bottom", path_effects=style.halo(2.0),
                        arrowprops=dict(arrowstyle="-", color=style.THEORY_COLOR, lw=0.6))
            if (k % per_row) * len(forms) + j > 0:
                ax.set_ylabel(r"$V_0$")
            if overlay is not None:
                overlay(ax, form, R)
    if mesh is not None:
        fig.colorbar(mesh, ax=axes, shrink=0.7, pad=0.01, aspect=30,
                     label=r"empirical consensus probability ($V(T) \leq 10^{-5}$)")
    handles = [
        Line2D([], [], color=style.THEORY_COLOR, lw=2.2, path_effects=style.halo(3.8),
               label=r"Theorem HaHaKimExtended boundary $V_0 = V_{\max}(X_0; N, R)$ "
                     "(proved for the symmetrised form)"),
        Patch(facecolor=(1, 1, 1, 0.45), edgecolor=style.THEORY_COLOR, hatch="////",
              label="certified consensus region"),
        Patch(facecolor=style.UNSAMPLED, edgecolor="none", label="not sampled"),
        Line2D([], [], color=style.CONTOUR_COLOR, lw=1.4, path_effects=style.halo(2.8, "black"),
               label=f"empirical {100 * LEVEL:.0f} % consensus contour"), *extra_handles]
    fig.legend(handles=handles, loc="outside lower center", ncols=4, frameon=False,
               handlelength=3)
    per = max([style.runs_per_point(f) for f in maps.values()] or [0])
    fig.suptitle(rf"$N = {N}$ agents, local feedback of radius $R$ "
                 rf"($\gamma = {style.fmt(gamma)}$): "
                 rf"empirical consensus probability ({per} runs per grid point) "
                 r"and the theoretical estimate")
    return fig, axes_at


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
