"""Panel builders shared by the figure scripts (they only draw recorded data)."""
from __future__ import annotations

import math

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from ...engine.sweep import probability_table
from . import _style as style

PATH_COLOR = "#7a9cc6"
LEADER_COLOR = "#D55E00"
FINAL_COLOR = "#1b1b1b"
ARROW_FRACTION = 0.08   # longest final-velocity arrow, as a fraction of the panel span
ARROW_COLOR = "#1f4e8c"
BALL_COLOR = "#C2186B"
ZOOM_BELOW = 0.06        # a ball narrower than this fraction of the panel gets a zoom inset


def _nice(value: float) -> float:
    """``value`` rounded down to 1, 2 or 5 times a power of ten (quiver key length)."""
    if not np.isfinite(value) or value <= 0:
        return 0.0
    exp = math.floor(math.log10(value))
    for m in (5, 2, 1):
        if m * 10 ** exp <= value:
            return m * 10 ** exp
    return 10 ** exp


# --------------------------------------------------------------------------- trajectories

def trajectories(ax, run, *, highlight: int | None = None, highlight_label: str = "leader",
                 ball: float | None = None):
    """Agent paths (thin), initial (open) and final (filled) positions, final velocity arrows.

    ``highlight``: index of an agent drawn thick (the leader); ``ball``: radius of
    a dashed circle drawn around the final position of the agent with the most
    neighbours within that radius (the reach of its local control).  A ball much
    larger than the flock is clipped rather than shrinking the paths.
    Returns the legend handles.
    """
    x = np.asarray(run.x, float)
    v = np.asarray(run.v, float)
    ball_agent = _busiest_agent(x[-1, :, :2], ball) if ball else None
    handles = _paths(ax, x, run.t, highlight, highlight_label)
    view = _view(ax, x, v, ball, ball_agent)
    if view["vmax"] > 0:
        handles.append(_velocity_arrows(ax, x, v, view))
    if ball:
        handles.append(_ball(ax, x, v, ball, ball_agent, view))
    ax.set_xlabel(r"$x_1$")
    ax.set_ylabel(r"$x_2$")
    return handles


def _busiest_agent(xf: np.ndarray, ball: float) -> int:
    """The agent with the most neighbours within ``ball`` at the final positions ``xf``
    (among ties, the one nearest the flock's centroid)."""
    r = np.linalg.norm(xf[:, None, :] - xf[None, :, :], axis=-1)
    count = (r <= ball).sum(axis=1)
    tied = np.nonzero(count == count.max())[0]
    return int(tied[np.argmin(np.linalg.norm(xf[tied] - xf.mean(axis=0), axis=1))])


def _paths(ax, x, t, highlight, highlight_label) -> list:
    """Paths, initial and final positions and the highlighted agent; their legend handles."""
    N = x.shape[1]
    ax.add_collection(LineCollection([x[:, i, :2] for i in range(N)], colors=PATH_COLOR,
                                     linewidths=0.45, alpha=0.6, zorder=1))
    handles = [Line2D([], [], color=PATH_COLOR, lw=0.8, label="agent paths")]
    ax.scatter(x[0, :, 0], x[0, :, 1], s=7, facecolors="none", edgecolors="0.35",
               linewidths=0.5, zorder=2)
    handles.append(Line2D([], [], ls="none", marker="o", mfc="none", mec="0.35", ms=3.5,
                          mew=0.6, label=rf"initial positions ($t = {style.fmt(t[0])}$)"))
    ax.scatter(x[-1, :, 0], x[-1, :, 1], s=7, color=FINAL_COLOR, linewidths=0, zorder=4)
    handles.append(Line2D([], [], ls="none", marker="o", color=FINAL_COLOR, ms=3,
                          label=rf"final positions ($t = {style.fmt(t[-1])}$)"))
    if highlight is not None:
        ax.plot(x[:, highlight, 0], x[:, highlight, 1], color=LEADER_COLOR, lw=1.5, zorder=5)
        ax.plot(x[-1, highlight, 0], x[-1, highlight, 1], "o", color=LEADER_COLOR, ms=4.5,
                mec="white", mew=0.6, zorder=7)
        handles.append(Line2D([], [], color=LEADER_COLOR, lw=1.5, marker="o", ms=4,
                              label=highlight_label))
    return handles


def _view(ax, x, v, ball, ball_agent) -> dict:
    """Square limits around the paths, the ball (if it fits) and the arrow tips, with a
    small margin.  Returns the arrow scale (``per_speed``: length per velocity,
    ``vmax``), ``half`` the half-width of the view, ``ball_fits`` and ``frac``, where
    the drawing is in axes fractions (to place the key and the inset in empty space)."""
    pts = [x[..., :2].reshape(-1, 2)]
    ball_fits = bool(ball) and 2 * ball <= 1.2 * float(np.max(np.ptp(pts[0], axis=0)))
    if ball_fits:
        c = x[-1, ball_agent, :2]
        pts.append(np.array([c - ball, c + ball]))
    lo = np.nanmin(np.concatenate(pts), axis=0)
    hi = np.nanmax(np.concatenate(pts), axis=0)
    span = float(max(np.max(hi - lo), 1e-9))
    vf = v[-1, :, :2]
    speed = np.linalg.norm(vf, axis=1)
    vmax = float(np.max(speed)) if speed.size else 0.0
    per_speed = ARROW_FRACTION * span / vmax if vmax > 0 else 0.0
    tips = x[-1, :, :2] + per_speed * vf
    lo = np.minimum(lo, tips.min(axis=0))
    hi = np.maximum(hi, tips.max(axis=0))
    mid = (lo + hi) / 2
    half = 0.53 * float(max(np.max(hi - lo), 1e-9))
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal", adjustable="box")
    frac = (np.concatenate([x[..., :2].reshape(-1, 2), tips]) - (mid - half)) / (2 * half)
    return {"per_speed": per_speed, "vmax": vmax, "half": half, "ball_fits": ball_fits,
            "frac": frac}


def _velocity_arrows(ax, x, v, view):
    """Final velocity arrows and their key, in the emptiest corner; the legend handle."""
    vf, frac = v[-1, :, :2], view["frac"]
    q = ax.quiver(x[-1, :, 0], x[-1, :, 1], vf[:, 0], vf[:, 1], angles="xy",
                  scale_units="xy", scale=1.0 / view["per_speed"], color=ARROW_COLOR,
                  width=0.0035, headwidth=3.5, headlength=4, headaxislength=3.5, alpha=0.9,
                  zorder=6)
    key = _nice(view["vmax"])
    # the key goes in the emptiest corner of the panel (fewest points and arrow tips)
    spots = [(0.07, 0.95, "E", (0.02, 0.32)), (0.93, 0.95, "W", (0.68, 0.98)),
             (0.07, 0.04, "E", (0.02, 0.32)), (0.93, 0.04, "W", (0.68, 0.98))]

    def crowd(spot):
        (x0, x1), y = spot[3], spot[1]
        inside = (frac[:, 0] > x0) & (frac[:, 0] < x1) & (np.abs(frac[:, 1] - y) < 0.06)
        return int(np.sum(inside))

    kx, ky, pos, _ = min(spots, key=crowd)
    ax.quiverkey(q, kx, ky, key, rf"$|v| = {style.fmt(key)}$", labelpos=pos,
                 coordinates="axes", fontproperties={"size": 7})
    return Line2D([], [], color=ARROW_COLOR, lw=0, marker=r"$\rightarrow$", ms=9,
                  label="final velocities")


def _ball(ax, x, v, ball, agent, view):
    """The dashed ball around ``agent``, a note when it is clipped, an inset when it is
    too small to see; the legend handle."""
    c = x[-1, agent, :2]
    ax.add_patch(Circle(c, ball, fill=False, ls="--", lw=1.1, color=BALL_COLOR, zorder=8))
    ax.plot(*c, "o", color=BALL_COLOR, ms=4.5, mec="white", mew=0.6, zorder=8)
    handle = Line2D([], [], color=BALL_COLOR, ls="--", lw=1.1, marker="o", ms=4,
                    label=r"ball of radius $R$ around the agent with most neighbours")
    if not view["ball_fits"]:
        ax.text(0.5, 0.02, "the ball is larger than the view (clipped)", transform=ax.transAxes,
                ha="center", va="bottom", fontsize=6.5, color=BALL_COLOR,
                path_effects=style.halo(2.0))
    if 2 * ball < ZOOM_BELOW * 2 * view["half"]:
        _ball_zoom(ax, x, v, ball, agent, view["frac"])
    return handle


def _ball_zoom(ax, x, v, ball, agent, frac):
    """Inset zoomed on a ball too small to see at the panel's scale (final state only)."""
    c = x[-1, agent, :2]
    w = 2.5 * ball                                    # half-width of the zoom window
    # the emptiest quarter of the panel hosts the inset
    size = 0.40
    boxes = [(0.05, 0.50), (0.57, 0.50), (0.05, 0.06), (0.57, 0.06)]

    def crowd(b):
        inside = ((frac[:, 0] > b[0]) & (frac[:, 0] < b[0] + size)
                  & (frac[:, 1] > b[1]) & (frac[:, 1] < b[1] + size + 0.05))
        return int(np.sum(inside))

    bx, by = min(boxes, key=crowd)
    ins = ax.inset_axes([bx, by, size, size])
    N = x.shape[1]
    ins.add_collection(LineCollection([x[:, i, :2] for i in range(N)], colors=PATH_COLOR,
                                      linewidths=0.45, alpha=0.6, zorder=1))
    xf, vf = x[-1, :, :2], v[-1, :, :2]
    near = np.all(np.abs(xf - c) <= 1.5 * w, axis=1)
    ins.scatter(xf[near, 0], xf[near, 1], s=7, color=FINAL_COLOR, linewidths=0, zorder=4)
    vmax = float(np.max(np.linalg.norm(vf[near], axis=1))) if near.any() else 0.0
    if vmax > 0:
        ins.quiver(xf[near, 0], xf[near, 1], vf[near, 0], vf[near, 1], angles="xy",
                   scale_units="xy", scale=vmax / (0.25 * w), color=ARROW_COLOR, width=0.012,
                   headwidth=3.5, headlength=4, headaxislength=3.5, zorder=6)
    ins.add_patch(Circle(c, ball, fill=False, ls="--", lw=1.1, color=BALL_COLOR, zorder=8))
    ins.plot(*c, "o", color=BALL_COLOR, ms=4, mec="white", mew=0.6, zorder=8)
    ins.set_xlim(c[0] - w, c[0] + w)
    ins.set_ylim(c[1] - w, c[1] + w)
    ins.set_aspect("equal", adjustable="box")
    ins.tick_params(labelsize=6, length=2, pad=1)
    ins.set_title("zoom, final state", fontsize=6.5, pad=2)
    ax.indicate_inset_zoom(ins, edgecolor="0.4", alpha=0.8, lw=0.6)


# --------------------------------------------------------------------------- X(t), V(t)

def decay_curves(cfg, data, symbol: str, attr: str, bound):
    """``(label, run, bound_t)`` for each recorded run of a trajectory config, where
    ``bound_t(t) = bound(V0, t - t0, control)`` is the reference decay of that run."""
    curves = []
    for label, control in cfg.runs:
        if label in data:
            run = data[label]
            curves.append((rf"${symbol} = {style.fmt(getattr(control, attr))}$", run,
                           lambda t, run=run, c=control: bound(float(run.V[0]), t - t[0], c)))
    return curves


def decay(axX, axV, curves, *, bound_label: str, threshold: float = style.CONSENSUS_THRESHOLD):
    """X(t) and V(t) on log axes, one line per run, each with its dashed reference curve.

    ``curves``: (legend label, RunLog, reference or None) triples, ``reference(t)``
    giving the dashed curve (e.g. ``V0 exp(-2 q t)``) on the run's time points.
    Puts one legend for both panels below them; returns its handles.
    """
    vpos = []
    for k, (label, run, reference) in enumerate(curves):
        color = style.COLORS[k % len(style.COLORS)]
        t = np.asarray(run.t, float)
        X = np.asarray(run.X, float)
        V = np.asarray(run.V, float)
        axX.plot(t, np.where(X > 0, X, np.nan), color=color, label=label)
        axV.plot(t, np.where(V > 0, V, np.nan), color=color, label=label)
        vpos.append(V[V > 0])
        if reference is not None:
            ref = np.asarray(reference(t), float)
            axV.plot(t, np.where(ref > 0, ref, np.nan), color=color, ls=(0, (4, 2.5)),
                     lw=1.0, alpha=0.9)
    vpos = np.concatenate(vpos) if vpos else np.array([])
    if vpos.size:
        bottom = max(float(vpos.min()) / 5, 1e-300)
        top = float(vpos.max()) * 5
        axV.set_ylim(min(bottom, threshold / 10), top)
    axV.axhline(threshold, color="0.3", ls=":", lw=1.0)
    for ax in (axX, axV):
        ax.set_yscale("log")
        ax.set_xlabel(style.TIME_LABEL)
        ax.grid(True, which="major")
        ax.set_xlim(min(c[1].t[0] for c in curves), max(c[1].t[-1] for c in curves))
    axX.set_ylabel(r"position spread $X(t)$")
    axV.set_ylabel(r"velocity spread $V(t)$")
    axX.set_title(r"$X(t) = \frac{1}{2N^2}\sum_{i,j}\|x_i - x_j\|^2$")
    axV.set_title(r"$V(t) = \frac{1}{2N^2}\sum_{i,j}\|v_i - v_j\|^2$")
    # one legend for both panels, below them (the panels' corners hold data at some t)
    handles, _ = axX.get_legend_handles_labels()
    handles = handles + [
        Line2D([], [], color="0.3", ls=(0, (4, 2.5)), lw=1.0, label=bound_label),
        Line2D([], [], color="0.3", ls=":", lw=1.0,
               label=rf"consensus threshold $V = {style.fmt(threshold)}$")]
    axX.figure.legend(handles=handles, loc="outside lower center",
                      ncols=min(len(handles), 6), frameon=False, handlelength=2.6)
    return handles


# --------------------------------------------------------------------------- probability maps

def probability_grid(frame, column: str = "consensus"):
    """(X0 centers, V0 centers, P[iv, ix]): mean of ``column`` per grid point."""
    table = probability_table(frame if column == "consensus"
                              else frame.assign(consensus=frame[column].astype(bool)))
    return style.grid(table, "p")


def probability_map(ax, frame, *, origin: bool = True):
    """Empirical consensus probability as cells on the (X0, V0) grid. Returns (mesh, xc, vc, P).

    Each grid point is drawn as its cell (edges halfway to the neighbours).  With
    ``origin`` the axes start at (0, 0) so theoretical curves can be followed to
    X0 -> 0; the strip below/left of the first cells is not sampled and shows grey.
    """
    xc, vc, P = probability_grid(frame)
    ax.set_xlabel(style.X0_LABEL)
    ax.set_ylabel(style.V0_LABEL)
    if P.size == 0:
        ax.set_facecolor(style.UNSAMPLED)
        ax.text(0.5, 0.5, "no recorded runs", transform=ax.transAxes, ha="center")
        return None, xc, vc, P
    xe, ve = style.cell_edges(xc), style.cell_edges(vc)
    mesh = ax.pcolormesh(xe, ve, P, cmap=style.PROB_CMAP, vmin=0.0, vmax=1.0, shading="flat",
                         rasterized=True, edgecolors="face", linewidth=0)
    ax.set_facecolor(style.UNSAMPLED)
    ax.set_xlim(min(0.0, xe[0]) if origin else xe[0], xe[-1])
    ax.set_ylim(min(0.0, ve[0]) if origin else ve[0], ve[-1])
    return mesh, xc, vc, P



def level_lines(ax, xc, vc, Z, levels, *, color=style.CONTOUR_COLOR, ls="--", lw=1.3,
                label_fmt=None, outline="black", min_cells: float = 1.5, zorder=7):
    """Contour lines of grid values ``Z[iv, ix]`` (on the cell centers) at ``levels``.

    Levels the data do not cross are skipped (so a 1x1 or constant grid draws
    nothing).  Closed loops smaller than ``min_cells`` grid cells in both
    directions (single-point Monte-Carlo noise) are dropped.  With ``label_fmt``
    the longest line of each level and every line longer than 6 cells are
    labelled at their middle.  Returns the
    kept lines as {level: [vertex arrays]}.
    """
    import contourpy

    xc = np.asarray(xc, float)
    vc = np.asarray(vc, float)
    Z = np.asarray(Z, float)
    out = {}
    if min(len(xc), len(vc)) < 2:
        return out
    dx = float(np.min(np.diff(xc))) if len(xc) > 1 else 1.0
    dv = float(np.min(np.diff(vc))) if len(vc) > 1 else 1.0
    gen = contourpy.contour_generator(xc, vc, np.ma.masked_invalid(Z),
                                      line_type=contourpy.LineType.Separate)
    pe = style.halo(lw + 1.4, outline) if outline else None
    for level in levels:
        if not style.crosses(Z, level):
            continue
        keep = []
        for line in gen.lines(level):
            line = np.asarray(line, float)
            if len(line) < 2:
                continue
            closed = np.allclose(line[0], line[-1])
            ext = np.ptp(line, axis=0)
            if closed and ext[0] < min_cells * dx and ext[1] < min_cells * dv:
                continue
            keep.append(line)
        if not keep:
            continue
        out[level] = keep
        lc = LineCollection(keep, colors=color, linestyles=ls, linewidths=lw, zorder=zorder)
        if pe:
            lc.set_path_effects(pe)
        ax.add_collection(lc, autolim=False)
        if label_fmt is not None:
            # label the longest line of the level, and every other line longer than 6 cells
            length = [float(np.sum(np.hypot(*(np.diff(ln, axis=0) / [dx, dv]).T))) for ln in keep]
            order = np.argsort(length)[::-1]
            for rank, i in enumerate(order):
                if rank > 0 and length[i] < 6:
                    break
                ln = keep[i]
                mid = ln[len(ln) // 2]
                ax.text(mid[0], mid[1], label_fmt(level), color=color, fontsize=6.5,
                        ha="center", va="center", zorder=zorder + 1, clip_on=True,
                        path_effects=style.halo(2.0, outline or "black"))
    return out


def boundary(ax, X0_lo, X0_hi, fn, *, lw=2.0, color=style.THEORY_COLOR, n=400, fill=False, **kw):
    """Theoretical boundary ``V0 = fn(X0)`` over [X0_lo, X0_hi] (clipped to the axes)."""
    X = np.linspace(X0_lo, X0_hi, n)
    Vb = np.asarray(fn(X), float)
    line, = ax.plot(X, Vb, color=color, lw=lw, path_effects=style.halo(lw + 1.6), zorder=6, **kw)
    if fill:
        ax.fill_between(X, 0, Vb, facecolor=(1, 1, 1, 0.45), edgecolor=color, hatch="////",
                        lw=0, zorder=5)
    return X, Vb, line


def trajectory_figure(cfg, data, *, title, suptitle, highlight=None, highlight_label="leader",
                      ball=None, ncols: int = 2, panel_size=(3.6, 3.45)):
    """One equal-aspect trajectory panel per run of ``cfg.runs`` (grid with ``ncols`` columns).

    ``title(control) -> str``; ``highlight(control) -> agent index or None``;
    ``ball(control) -> radius or None``.  One legend for the figure, below the panels.
    """
    runs = [(label, control) for label, control in cfg.runs if label in data]
    n = len(runs)
    ncols = max(1, min(ncols, n))
    nrows = max(1, math.ceil(n / ncols))
    fig, axes = style.new_figure(nrows, ncols, figsize=(panel_size[0] * ncols,
                                                        panel_size[1] * nrows + 0.9))
    handles = []
    for k, ax in enumerate(axes.flat):
        if k >= n:
            ax.set_visible(False)
            continue
        label, control = runs[k]
        h = trajectories(ax, data[label],
                         highlight=highlight(control) if highlight else None,
                         highlight_label=highlight_label,
                         ball=ball(control) if ball else None)
        if len(h) > len(handles):
            handles = h
        ax.set_title(title(control))
    fig.suptitle(suptitle)
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3),
               frameon=False)
    return fig



def trajectory_page(name: str, experiment, quick: bool, *, suptitle, **options):
    """The whole of a trajectory figure (figures 3 and 5): the recorded runs of
    ``experiment`` drawn by :func:`trajectory_figure` with ``options``, titled
    ``suptitle(cfg, control)`` (the experiment's config and its first run's control),
    saved as ``name``; the written paths."""
    cfg, data = style.load(experiment, quick)
    fig = trajectory_figure(cfg, data, suptitle=suptitle(cfg, cfg.runs[0][1]), **options)
    return style.save(fig, name, quick)
