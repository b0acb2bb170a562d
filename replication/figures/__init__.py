"""Figures 1-8 of section 6 (published numbering, NOTES.md) and figures 9-10 beyond the
paper (worst-case regions, issue 9), one module per figure.

Every module has ``main(quick=False) -> list[Path]``: it loads the recorded
logs of its experiment (``experiments.load``; it never simulates), draws the
figure and writes ``figureN.png`` (dpi 200) and ``figureN.pdf`` into
``paths.figures_dir(quick)``.  Shared look and the file writer: ``_style``;
shared panels: ``_panels``.  Rendering the same data twice gives byte-identical
files.

    python -m replication.figures [--quick] [N ...]     # all figures, or some
    python -m replication.figures.figure6 [--quick]     # one figure
"""
from __future__ import annotations

import importlib
from pathlib import Path

NUMBERS = tuple(range(1, 11))


def __getattr__(name):
    """``FIGURES``: figure number -> module (each has ``main(quick=False) -> list[Path]``).

    Built on first use, so that ``python -m replication.figures.figureN`` does not
    import its own module twice (runpy warns about that).
    """
    if name == "FIGURES":
        figures = {n: importlib.import_module(f"{__name__}.figure{n}") for n in NUMBERS}
        globals()["FIGURES"] = figures
        return figures
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def render(numbers, quick: bool = False) -> list[Path]:
    """Render the given figure numbers; the written paths, in order."""
    figures = globals().get("FIGURES") or __getattr__("FIGURES")
    out: list[Path] = []
    for n in numbers:
        if n not in figures:
            raise ValueError(f"no figure {n!r}; valid: {', '.join(map(str, figures))}")
        out.extend(figures[n].main(quick=quick))
    return out


def render_all(quick: bool = False) -> list[Path]:
    """Render every figure (1-10) from the recorded data; the written PNG and PDF paths."""
    return render(NUMBERS, quick=quick)
