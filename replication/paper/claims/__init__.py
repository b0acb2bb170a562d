"""The claims registry: one declaration module per figure of the paper.

Every module of this package whose name does not start with ``_`` is a
declaration module.  It may define any of

``FIGURE``  a :class:`Figure`: its number and paper label, the experiment(s)
    whose recorded logs it draws and the further experiments its checks read
    (``evidence``; together the one place the experiment-to-figure map is
    declared), the names of the checks that decide its status, its key number
    and its prose;
``CHECKS``  a tuple of :class:`Check`: a name, a title, ``run(ctx) ->
    checks.Verdict`` computed from recorded data only, the keys of the
    thresholds it depends on (``checks.THRESHOLDS``; their reasons are
    ``checks.REASONS``) and why the check tests the claim;
``CLAIMS``  a tuple of :class:`Claim`: a sentence of the paper and the checks
    that judge it;
``SECTIONS`` a tuple of :class:`Section` for checks that belong to no figure
    (the early-decision validation, the convergence study);
``NOTES``   callables ``(results) -> str``: paragraphs for the report's
    "Obstacles and deviations".

How to add figure N + 1 (one file)
----------------------------------
Write ``replication/claims/figNN.py``::

    from .. import checks as Ck
    from . import Check, Claim, Figure

    CHECKS = (Check("my_check", "What is checked",
                    run=lambda ctx: Ck.all_reach_consensus(ctx.data("myexp")),
                    thresholds=("consensus_V",), why="the paper says ..."),)
    FIGURE = Figure(number=9, label="fig:7", claim="short claim", caption="...",
                    experiments=("myexp",), checks=("my_check",),
                    key_number=lambda res: f"{res.verdict('my_check').measured['runs']} runs")
    CLAIMS = (Claim("my_claim", "Title", 'section 6: "quote"', (9,), ("my_check",)),)

and its plotting script ``replication/figures/figure9.py`` (``NAME =
"figure9"``, ``main(quick) -> list[Path]``; it finds its experiment with
``_style.experiment(NAME)``).  ``make figures``, the report, the README status
block and ``python -m replication.figures`` pick the new module up; nothing
else is edited.  A check shared by two figures is declared once and named in
both figures' ``checks``.

The report (:mod:`replication.report`) is a generic renderer over
:func:`evaluate`'s :class:`Results`; measured values are a tidy table
``(check, quantity, panel, value)`` (:meth:`Results.measured`).
"""
from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import pandas as pd

from .. import checks as Ck
from .. import experiments as E


@dataclass(frozen=True)
class Check:
    """One verdict: ``run(ctx)`` returns a :class:`replication.checks.Verdict`."""

    name: str
    title: str
    run: Callable
    thresholds: tuple = ()
    why: str = ""

    def __post_init__(self):
        unknown = [t for t in self.thresholds if t not in Ck.THRESHOLDS]
        if unknown:
            raise ValueError(f"check {self.name!r}: unknown thresholds {unknown}; "
                             f"valid: {', '.join(Ck.THRESHOLDS)}")


@dataclass(frozen=True)
class Figure:
    """A figure of the paper.  ``experiments``: drawn by its script (the first one
    is what ``figures.experiment(NAME)`` returns); ``evidence``: further
    experiments only its checks read (ensembles, studies).  ``checks`` decide its
    status (in display order); ``shown`` are reported in its section without
    deciding it.  ``prose`` (str or ``(results) -> str``) precedes the verdicts;
    ``key_number(results) -> str`` is its summary line."""

    number: int
    label: str
    claim: str
    caption: str
    experiments: tuple
    checks: tuple
    key_number: Callable
    shown: tuple = ()
    prose: object = ""
    script: str = ""
    evidence: tuple = ()

    def __post_init__(self):
        if not self.experiments:
            raise ValueError(f"figure {self.number}: experiments must not be empty")
        if not self.script:
            object.__setattr__(self, "script", f"replication.figures.figure{self.number}")


@dataclass(frozen=True)
class Claim:
    """A sentence of the paper (``paper``: where and the quote) judged by ``checks``."""

    key: str
    title: str
    paper: str
    figures: tuple
    checks: tuple


@dataclass(frozen=True)
class Section:
    """Checks that belong to no figure, rendered under ``title`` after ``prose``."""

    title: str
    checks: tuple
    prose: object = ""


# =========================================================================== discovery

@lru_cache(maxsize=None)
def modules() -> tuple:
    """The declaration modules, figures first (by number), then the others by name."""
    mods = [importlib.import_module(f"{__name__}.{m.name}")
            for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_")]
    return tuple(sorted(mods, key=lambda m: (getattr(m, "FIGURE", None) is None,
                                             getattr(getattr(m, "FIGURE", None), "number", 0),
                                             m.__name__)))


def _collect(attr: str) -> list:
    return [x for m in modules() for x in getattr(m, attr, ())]


@lru_cache(maxsize=None)
def figures() -> dict:
    """Figure number -> :class:`Figure`, in number order."""
    out = {}
    for m in modules():
        f = getattr(m, "FIGURE", None)
        if f is None:
            continue
        if f.number in out:
            raise ValueError(f"figure {f.number} declared twice ({m.__name__})")
        out[f.number] = f
    return dict(sorted(out.items()))


@lru_cache(maxsize=None)
def checks() -> dict:
    """Check name -> :class:`Check` (names are unique across the registry)."""
    out = {}
    for c in _collect("CHECKS"):
        if c.name in out:
            raise ValueError(f"check {c.name!r} declared twice")
        out[c.name] = c
    known = set(out)
    for f in figures().values():
        missing = [n for n in f.checks + f.shown if n not in known]
        if missing:
            raise ValueError(f"figure {f.number} names undeclared checks {missing}")
        bad = [e for e in f.experiments + f.evidence if e not in E.EXPERIMENTS]
        if bad:
            raise ValueError(f"figure {f.number} names unknown experiments {bad}")
    for c in claims() + sections():
        missing = [n for n in c.checks if n not in known]
        if missing:
            raise ValueError(f"{c!r:.60} names undeclared checks {missing}")
    return out


def claims() -> list:
    return _collect("CLAIMS")


def sections() -> list:
    return _collect("SECTIONS")


def notes() -> list:
    return _collect("NOTES")


def figures_of(experiment: str) -> tuple:
    """The figures drawn from ``experiment`` or whose checks read it."""
    return tuple(n for n, f in figures().items() if experiment in f.experiments + f.evidence)


# =========================================================================== evaluation

class Context:
    """Lazy access to the recorded data and verdicts of one preset (``quick``).

    ``cfg(name)``/``data(name)``/``files(name)``: config, loaded logs and log
    paths of experiment ``name`` (loaded once); ``verdict(check)``: the verdict
    of a registered check (computed once; a check may use another's verdict).
    """

    def __init__(self, quick: bool = False):
        self.quick = quick
        self._data: dict = {}
        self._verdicts: dict = {}

    def cfg(self, name: str):
        return E.EXPERIMENTS[name].pick(self.quick)

    def data(self, name: str):
        if name not in self._data:
            self._data[name] = E.load(name, quick=self.quick)
        return self._data[name]

    def files(self, name: str) -> list:
        return E.EXPERIMENTS[name].module.paths(self.cfg(name), E.data_dir(self.quick))

    def verdict(self, name: str) -> Ck.Verdict:
        if name not in self._verdicts:
            v = checks()[name].run(self)
            if not isinstance(v, Ck.Verdict):
                raise TypeError(f"check {name!r} returned {type(v).__name__}, not a Verdict")
            self._verdicts[name] = v
        return self._verdicts[name]


@dataclass
class Results:
    """Every verdict of the registry on one preset, and the statuses derived from them."""

    ctx: Context
    verdicts: dict = field(default_factory=dict)

    @property
    def quick(self) -> bool:
        return self.ctx.quick

    def verdict(self, name: str) -> Ck.Verdict:
        return self.verdicts[name]

    def figure_status(self, number: int) -> str:
        return Ck.combine(*(self.verdicts[n] for n in figures()[number].checks))

    def claim_status(self, claim: Claim) -> str:
        return Ck.combine(*(self.verdicts[n] for n in claim.checks))

    def measured(self) -> pd.DataFrame:
        """All measured values: columns ``check, quantity, panel, value``."""
        rows = [(name, q, p, v) for name, vd in self.verdicts.items()
                for q, p, v in vd.measured.rows()]
        return pd.DataFrame(rows, columns=["check", "quantity", "panel", "value"])


def evaluate(quick: bool = False) -> Results:
    """Run every registered check on the recorded data of preset ``quick``."""
    ctx = Context(quick)
    return Results(ctx, {name: ctx.verdict(name) for name in checks()})
