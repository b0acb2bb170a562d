"""Shared look of figures 1-8 and the one place that writes figure files.

* Agg backend, DejaVu fonts (bundled with matplotlib, so every machine renders
  the same glyphs), one set of sizes for every figure.
* :func:`new_figure` builds a ``matplotlib.figure.Figure`` directly (no pyplot
  state, nothing leaks between figures) with the constrained layout engine.
* :func:`save` writes ``<paths.figures_dir(quick)>/<name>.png`` (dpi 200) and
  ``.pdf`` with the clock-dependent metadata removed, so rendering the same data
  twice gives byte-identical files.  Each file is written next to its target and
  renamed over it: a reader never sees a half-written figure.
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib import patheffects  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .. import paths  # noqa: E402
from ...engine.files import atomic_write  # noqa: E402

DPI = 200

RC = {
    "font.family": "DejaVu Sans",
    "mathtext.fontset": "dejavusans",
    "font.size": 9,
    "axes.titlesize": 9.5,
    "axes.labelsize": 9.5,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 7.5,
    "legend.framealpha": 0.85,
    "figure.titlesize": 11,
    "axes.linewidth": 0.7,
    "lines.linewidth": 1.3,
    "xtick.direction": "out",
    "ytick.direction": "out",
    "axes.grid": False,
    "grid.linewidth": 0.4,
    "grid.alpha": 0.5,
    "image.cmap": "viridis",
    "pdf.fonttype": 42,        # embed TrueType (editable text in the PDF)
    "svg.hashsalt": "replication",
    "path.simplify": True,
}
matplotlib.rcParams.update(RC)

#: one color per curve in the time-series figures (colour-blind safe, matplotlib "tab10" order)
COLORS = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#D55E00", "#56B4E9", "#000000")
#: colours of the theoretical boundary curve and the empirical/exact contour lines
THEORY_COLOR = "#E8000B"
#: colour and dash of the worst-case cluster bound (figures 9 and 10)
WORST_COLOR = "#FF8C00"
WORST_LS = (0, (5, 2))
CONTOUR_COLOR = "white"
PROB_CMAP = "viridis"
UNSAMPLED = "0.80"          # background of map regions outside the sampled grid
CONSENSUS_THRESHOLD = 1e-5   # section 6: consensus iff V(T) <= 1e-5

PNG_METADATA = {"Software": None}
PDF_METADATA = {"CreationDate": None, "ModDate": None}


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize, squeeze: bool = False, **kw):
    """A ``Figure`` (constrained layout) and its axes array (2-D unless ``squeeze``)."""
    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=squeeze, **kw)
    return fig, axes


def save(fig: Figure, name: str, quick: bool = False) -> list[Path]:
    """Write ``name.png`` (dpi 200) and ``name.pdf`` into ``paths.figures_dir(quick)``.

    Returns the two paths.  Timestamps and software strings are left out of the
    metadata so repeated renders of the same data are byte-identical.
    """
    out_dir = paths.figures_dir(quick)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for ext, meta in (("png", PNG_METADATA), ("pdf", PDF_METADATA)):
        target = out_dir / f"{name}.{ext}"
        atomic_write(target, lambda fh: fig.savefig(fh, format=ext, dpi=DPI, metadata=meta),
                     what="figure")
        # the layout is solved once (on the PNG) and reused: same geometry in both files
        fig.set_layout_engine("none")
        written.append(target)
    return written


# --------------------------------------------------------------------------- labels

def runs_per_point(frame) -> int:
    """Largest number of runs at one grid point of a sweep table (0 if empty)."""
    return int(frame.groupby(["ix", "iv"]).size().max()) if len(frame) else 0


def fmt(value: float) -> str:
    """A parameter value for titles and legends: ``0.05``, ``1``, ``1e-05`` -> ``10^{-5}``."""
    value = float(value)
    if value != 0 and (abs(value) < 1e-3 or abs(value) >= 1e4):
        exp = int(math.floor(math.log10(abs(value))))
        mant = value / 10 ** exp
        if abs(mant - 1) < 1e-12:
            return rf"10^{{{exp}}}"
        return rf"{mant:g}\times 10^{{{exp}}}"
    return f"{value:g}"


def radius_label(R: float) -> str:
    """``$R = 0$ (uncontrolled)`` for R = 0, ``$R = 1.5$`` otherwise."""
    return r"$R = 0$ (uncontrolled)" if float(R) == 0 else rf"$R = {fmt(R)}$"


X0_LABEL = r"initial position spread $X_0 = X(0)$"
V0_LABEL = r"initial velocity spread $V_0 = V(0)$"
TIME_LABEL = r"time $t$"


def halo(width: float = 2.2, color: str = "white"):
    """Path effect: a contrasting outline, so a line reads on any colour map value."""
    return [patheffects.Stroke(linewidth=width, foreground=color), patheffects.Normal()]


# --------------------------------------------------------------------------- grids

def cell_edges(centers) -> np.ndarray:
    """Edges of the cells around sorted grid ``centers`` (midpoints, ends extended by half a cell).

    One center ``c`` gets the cell ``[c/2, 3c/2]`` (or ``[c-0.5, c+0.5]`` for c = 0).
    The lowest edge is kept >= 0 when every center is positive (X0, V0 >= 0).
    """
    c = np.asarray(centers, float)
    if c.size == 1:
        half = abs(c[0]) / 2 if c[0] != 0 else 0.5
        return np.array([c[0] - half, c[0] + half])
    mid = (c[1:] + c[:-1]) / 2
    edges = np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])
    if c[0] > 0:
        edges[0] = max(edges[0], 0.0)
    return edges


def grid(table, value: str = "p"):
    """(X0 centers, V0 centers, values[iv, ix]) from a per-point table with ix, iv, X0, V0.

    Grid points absent from the table are NaN (drawn blank), so an incomplete
    sweep still plots; an empty table gives empty arrays.
    """
    if len(table) == 0:
        return np.zeros(0), np.zeros(0), np.zeros((0, 0))
    ix = table["ix"].to_numpy(int)
    iv = table["iv"].to_numpy(int)
    nx, nv = ix.max() + 1, iv.max() + 1
    xc = np.full(nx, np.nan)
    vc = np.full(nv, np.nan)
    xc[ix] = table["X0"].to_numpy(float)
    vc[iv] = table["V0"].to_numpy(float)
    Z = np.full((nv, nx), np.nan)
    Z[iv, ix] = table[value].to_numpy(float)
    keep_x = ~np.isnan(xc)
    keep_v = ~np.isnan(vc)
    return xc[keep_x], vc[keep_v], Z[np.ix_(keep_v, keep_x)]


def crosses(Z, level: float) -> bool:
    """True when a contour at ``level`` exists on grid values ``Z`` (needs >= 2x2 points)."""
    Z = np.asarray(Z, float)
    if Z.ndim != 2 or min(Z.shape) < 2 or not np.isfinite(Z).any():
        return False
    return bool(np.nanmin(Z) < level < np.nanmax(Z))


# --------------------------------------------------------------------------- data

def load(experiment, quick: bool = False):
    """(config, recorded data) of an :class:`~replication.experiments.Experiment`; never
    simulates.

    A missing or unreadable log raises ``FileNotFoundError`` naming the command
    that records it.  (Whether the logs match the current config is the
    business of ``experiments.ensure``; figures draw what is recorded.)
    """
    from ...engine.logs import LogError

    cfg = experiment.pick(quick)
    try:
        data = experiment.load(quick)
    except (LogError, OSError) as err:
        flag = " --quick" if quick else ""
        raise FileNotFoundError(
            f"figure data for experiment {experiment.name!r} is not recorded ({err}); "
            f"record it with `python -m replication run {experiment.name}{flag}`") from err
    return cfg, data


def cli(main, argv=None) -> int:
    """``python -m replication.figures.figureN [--quick]``: render and print the paths."""
    import argparse

    p = argparse.ArgumentParser(description=(main.__module__ or "").rsplit(".", 1)[-1])
    p.add_argument("--quick", action="store_true", help="use the quick (test) data")
    args = p.parse_args(argv)
    for path in main(quick=args.quick):
        print(path)
    return 0
