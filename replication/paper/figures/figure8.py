"""Figure 8 [fig:6]: 80 % consensus-probability contours for all radii R on one axes (N = 20).

One colour per radius; solid: the true local mean (form "mean", the paper's
controller), dashed: the symmetrised controller of Theorem HaHaKimExtended
(form "symmetric").  Each contour is computed on its own (X0, V0) grid (the
grids differ per R) from the recorded runs of experiment ``regions20``; a
panel whose probability never crosses 80 % has no line (said in the legend).
Dotted, same colours: the boundary that the theorem certifies
(``theory.local_v0_max``), for scale.  Each contour ends where its grid
ends (grid extents in the legend).  V0 is on a log axis so the small radii,
whose contours sit close to the X0 axis, stay readable.  Recorded data only.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.lines import Line2D

from .. import theory
from ..claims.fig08 import FIGURE
from . import _panels as panels, _style as style

NAME = "figure8"
EXPERIMENT = FIGURE.experiment
LEVEL = 0.8
STYLES = {"mean": ("-", "true local mean"),
          "symmetric": ((0, (5, 2.5)), "symmetrised (Theorem HaHaKimExtended)")}
SHOW_THEORY = True
LOG_V0 = True


def radius_color(k: int, n: int):
    """Colour of the k-th of n radii: ordered along 'plasma' (dark = small R)."""
    return matplotlib.colormaps["plasma"](0.02 + 0.76 * (k / max(n - 1, 1)))


def main(quick: bool = False) -> list[Path]:
    cfg, data = style.load(EXPERIMENT, quick)
    N, gamma = int(cfg.N), float(cfg.gamma)
    maps = data.panels
    keys = list(maps)
    radii = sorted({float(R) for _, R in keys})
    forms = [f for f in STYLES if any(k[0] == f for k in keys)] + sorted(
        {f for f, _ in keys} - set(STYLES))
    fig, axes = style.new_figure(1, 1, figsize=(8.6, 4.9))
    ax = axes[0, 0]
    x_hi, v_lo, v_hi = 0.0, np.inf, 0.0
    handles = []
    for k, R in enumerate(radii):
        color = radius_color(k, len(radii))
        missing = []
        extent = (0.0, 0.0)
        for form in forms:
            if (form, R) not in maps:
                continue
            xc, vc, Pm = panels.probability_grid(maps[(form, R)])
            if Pm.size == 0:
                missing.append(STYLES.get(form, (None, form))[1].split(" (")[0])
                continue
            xe, ve = style.cell_edges(xc), style.cell_edges(vc)
            extent = (max(extent[0], float(xc[-1])), max(extent[1], float(vc[-1])))
            x_hi = max(x_hi, float(xe[-1]))
            v_lo = min(v_lo, float(ve[0]))
            v_hi = max(v_hi, float(ve[-1]))
            ls = STYLES.get(form, (":", form))[0]
            lines = panels.level_lines(ax, xc, vc, Pm, [LEVEL], color=color, ls=ls, lw=1.8,
                                       outline=None, min_cells=1.5)
            if not lines:
                missing.append(STYLES.get(form, (None, form))[1].split(" (")[0])
        label = style.radius_label(R)
        label += rf"  (grid $X_0 \leq {style.fmt(extent[0])}$, $V_0 \leq {style.fmt(extent[1])}$)"
        if missing:
            label += f"  (no {100 * LEVEL:.0f} % crossing: {', '.join(missing)})"
        handles.append(Line2D([], [], color=color, lw=1.8, label=label))
    if SHOW_THEORY and x_hi > 0:
        X = np.linspace(0.0, x_hi, 600)
        for k, R in enumerate(radii):
            Vb = np.asarray(theory.local_v0_max(X, N, R, gamma=gamma), float)
            ax.plot(X, Vb, color=radius_color(k, len(radii)), ls=":", lw=1.3, zorder=3)
            v_lo = min(v_lo, float(np.nanmin(Vb[Vb > 0])) if np.any(Vb > 0) else v_lo)
    style_handles = [Line2D([], [], color="0.25", ls=STYLES.get(f, (":", f))[0], lw=1.8,
                            label=STYLES.get(f, (None, f))[1]) for f in forms]
    if len(forms) > 1 and 0.0 in radii:
        style_handles.append(Line2D([], [], ls="none",
                                    label="(at $R = 0$ both are the uncontrolled model)"))
    if SHOW_THEORY:
        style_handles.append(Line2D([], [], color="0.25", ls=":", lw=1.3,
                                    label="certified boundary (Theorem HaHaKimExtended)"))
    if x_hi > 0:
        ax.set_xlim(0.0, x_hi)
    if v_hi > 0:
        if LOG_V0:
            ax.set_yscale("log")
            ax.set_ylim(max(v_lo, v_hi * 1e-4), v_hi)
        else:
            ax.set_ylim(0.0, v_hi)
    ax.grid(True, which="major")
    ax.set_xlabel(style.X0_LABEL)
    ax.set_ylabel(style.V0_LABEL)
    leg1 = ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                     title="control radius (colour)", title_fontsize=7.5, borderaxespad=0)
    ax.add_artist(leg1)
    ax.legend(handles=style_handles, loc="lower left", bbox_to_anchor=(1.02, 0.0),
              title="controller (line style)", title_fontsize=7.5, borderaxespad=0,
              handlelength=3)
    per = max([style.runs_per_point(maps[k]) for k in keys] or [0])
    ax.set_title(rf"Empirical {100 * LEVEL:.0f} % consensus-probability contours, "
                 rf"$N = {N}$, $\gamma = {style.fmt(gamma)}$ ({per} runs per grid point)")
    return style.save(fig, NAME, quick)


if __name__ == "__main__":
    raise SystemExit(style.cli(main))
