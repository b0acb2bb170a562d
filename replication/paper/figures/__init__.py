"""The paper's figures, one module per figure (published numbering, NOTES.md).

Which figures exist, and which experiment each draws, is declared once, in the
claims registry (:mod:`replication.paper.claims`): ``figureN.py`` is the script of
``claims/figNN.py``'s ``FIGURE`` (``Figure.script``) and takes its experiment
from it (``EXPERIMENT = FIGURE.experiment``).  Every figure module has ``NAME =
"figureN"`` and ``main(quick=False) -> list[Path]``: it loads the recorded logs
of its experiment (``_style.load``; it never simulates), draws the figure and
writes ``figureN.png`` (dpi 200) and ``figureN.pdf`` into
``paths.figures_dir(quick)``.  Shared look and the file writer: ``_style``;
shared panels: ``_panels``.  Rendering the same data twice gives byte-identical
files.

    python -m replication.figures [--quick] [N ...]     # all figures, or some
    python -m replication.figures.figure6 [--quick]     # one figure
"""
from __future__ import annotations

import importlib
from typing import Optional
from pathlib import Path


def _registry():
    from .. import claims
    return claims.figures()


def __getattr__(name):
    """``NUMBERS``: the declared figure numbers; ``FIGURES``: number -> module (each has
    ``main(quick=False) -> list[Path]``).

    Built on first use, so that ``python -m replication.figures.figureN`` does not
    import its own module twice (runpy warns about that).
    """
    if name == "NUMBERS":
        return tuple(_registry())
    if name == "FIGURES":
        figures = {n: importlib.import_module(f.script) for n, f in _registry().items()}
        globals()["FIGURES"] = figures
        return figures
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def render(numbers, quick: bool = False, progress: Optional[bool] = None) -> list[Path]:
    """Render the given figure numbers; the written paths, in order.  ``progress``: a
    bar over the figures on stderr (default: on a terminal)."""
    import sys
    from tqdm import tqdm
    figures = globals().get("FIGURES") or __getattr__("FIGURES")
    for n in numbers:
        if n not in figures:
            raise ValueError(f"no figure {n!r}; valid: {', '.join(map(str, figures))}")
    out: list[Path] = []
    for n in tqdm(numbers, unit="figure", desc="figures",
                  disable=(not sys.stderr.isatty()) if progress is None else not progress):
        out.extend(figures[n].main(quick=quick))
    return out


def render_all(quick: bool = False, progress: Optional[bool] = None) -> list[Path]:
    """Render every declared figure from the recorded data; the written PNG and PDF paths."""
    return render(tuple(_registry()), quick=quick, progress=progress)
