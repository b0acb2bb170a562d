"""``replication animate LOG --out run.gif``: watch a recorded run without Foxglove.

One frame per saved step (or every ``every``-th): the agents' positions in the
plane of the first two axes (d = 1: along the line), an arrow per agent along its
velocity (the displacement in one time unit, as the log's ``/arrows`` topic), and
the time with the spreads X(t), V(t) of eq. (X), (V) in the title.  Rendered
with matplotlib's ``PillowWriter`` (Pillow ships with matplotlib), written
atomically; the same log gives the same bytes.
"""
from __future__ import annotations

import os
import shutil
import tempfile

import numpy as np

from ..engine import logs
from ..engine.files import atomic_write


class OptionError(ValueError):
    """A bad argument of :func:`animate`: ``name`` (``run``, ``every``, ``fps``) breaks
    ``rule``; the command line says the same of its option ``--name``."""

    def __init__(self, name: str, rule: str):
        super().__init__(f"{name} {rule}")
        self.name, self.rule = name, rule


def frame_steps(steps: int, every: int) -> list[int]:
    """The saved steps drawn: ``0, every, 2 every, ...`` and always the last one."""
    picked = list(range(0, steps, every))
    if picked[-1] != steps - 1:
        picked.append(steps - 1)
    return picked


def animate(log_path, out, *, run: int = 0, every: int = 1, fps: int = 20) -> str:
    """Render run ``run`` of the run log ``log_path`` to the GIF ``out``; returns ``out``.

    Raises :class:`OptionError` (a ``ValueError`` naming the argument) for a run index
    out of range, ``every`` < 1 or ``fps`` outside 1..100, ``ValueError`` for a log
    without every state (``store="observables"``), and :class:`~replication.engine.logs.LogError` for a bad log.
    """
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.figure import Figure

    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise OptionError("every", f"must be an integer >= 1, got {every!r}")
    if isinstance(fps, bool) or not isinstance(fps, int) or not 1 <= fps <= 100:
        raise OptionError("fps", f"must be an integer in [1, 100], got {fps!r}")
    log = logs.load_run(log_path)
    if log.x is None:
        raise ValueError(f"{log_path}: the log keeps only the final state (recorded with "
                         f"store='observables'); animate needs every saved state")
    x, v, X, V = log.x, log.v, log.X, log.V
    if not log.batched:
        x, v, X, V = x[None], v[None], X[None], V[None]
    if isinstance(run, bool) or not isinstance(run, int) or not 0 <= run < x.shape[0]:
        raise OptionError("run", f"must be in [0, {x.shape[0] - 1}], got {run!r}")
    x, v, X, V = x[run], v[run], X[run], V[run]
    T, N, d = x.shape
    xy = np.zeros((T, N, 2))
    uv = np.zeros((T, N, 2))
    xy[..., :min(d, 2)], uv[..., :min(d, 2)] = x[..., :2], v[..., :2]
    lo = np.minimum(xy.min(axis=(0, 1)), (xy + uv).min(axis=(0, 1)))
    hi = np.maximum(xy.max(axis=(0, 1)), (xy + uv).max(axis=(0, 1)))
    pad = 0.05 * max(float((hi - lo).max()), 1e-12)

    fig = Figure(figsize=(5, 5), dpi=80, layout="constrained")
    ax = fig.subplots()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal" if d > 1 else "auto")
    ax.set_xlabel("x")
    ax.set_ylabel("y" if d > 1 else "")
    dots = ax.scatter(xy[0, :, 0], xy[0, :, 1], s=14, color="tab:blue", zorder=3)
    arrows = ax.quiver(xy[0, :, 0], xy[0, :, 1], uv[0, :, 0], uv[0, :, 1], angles="xy",
                       scale_units="xy", scale=1.0, color="tab:red", width=0.004)
    title = ax.set_title("")
    steps = frame_steps(T, every)

    def draw(s):
        dots.set_offsets(xy[s])
        arrows.set_offsets(xy[s])
        arrows.set_UVC(uv[s, :, 0], uv[s, :, 1])
        title.set_text(f"t = {log.t[s]:.4g}   X = {X[s]:.3g}   V = {V[s]:.3g}")
        return dots, arrows, title

    anim = FuncAnimation(fig, draw, frames=steps, blit=False)

    def write(f):
        with tempfile.TemporaryDirectory() as tmp:
            name = os.path.join(tmp, "run.gif")
            anim.save(name, writer=PillowWriter(fps=fps), dpi=80)
            with open(name, "rb") as src:
                shutil.copyfileobj(src, f)

    return atomic_write(out, write, what="--out")

