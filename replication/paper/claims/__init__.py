"""The claims registry: one declaration module per figure of the paper.

Every module of this package whose name does not start with ``_`` is a
declaration module.  It may define any of

``FIGURE``  a :class:`Figure`: its number and paper label, the experiment(s)
    whose recorded logs it draws and the further experiments its checks read
    (``evidence``; :class:`replication.paper.experiments.Experiment` objects, the one
    place the experiment-to-figure map is declared), the :class:`Check` objects
    that decide its status, its key number and its prose;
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

A declaration module also holds the verdict functions of its figure (pure
functions of recorded data, tested on synthetic data); verdict arithmetic and
rate fitting shared by several figures are in :mod:`replication.checks`, the
region-map verdicts shared by figures 6 to 9 in ``_regions.py``.

How to add figure N (one fixed pair of files)
---------------------------------------------
``replication/paper/claims/figNN.py`` (NN = N with two digits)::

    from ..checks import all_reach_consensus
    from ..experiments import LEADER
    from . import Check, Claim, Figure

    CONSENSUS = Check("my_check", "What is checked",
                      run=lambda ctx: all_reach_consensus(ctx.data(LEADER)),
                      thresholds=("consensus_V",), why="the paper says ...")
    CHECKS = (CONSENSUS,)
    FIGURE = Figure(number=11, label="fig:7", claim="short claim", caption="...",
                    experiments=(LEADER,), checks=(CONSENSUS,),
                    key_number=lambda res: f"{res.verdict(CONSENSUS).measured['runs']} runs")
    CLAIMS = (Claim("my_claim", "Title", 'section 6: "quote"', (11,), (CONSENSUS,)),)

and its plotting script ``replication/paper/figures/figureN.py`` (``NAME =
"figureN"``, ``EXPERIMENT = FIGURE.experiment`` with ``from ..claims.figNN import
FIGURE``, ``main(quick) -> list[Path]``).  A new experiment is one more module
in ``replication/paper/experiments/`` and one entry there.  ``make figures``, the
report, the README status block and ``python -m replication.figures`` pick the
new figure up; nothing else is edited.  A check shared by two figures is
declared once and named (as the same object) in both figures' ``checks``.

The report (:mod:`replication.paper.report`) is a generic renderer over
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

from ..checks import THRESHOLDS, Verdict, combine
from ..experiments import Experiment


def _objects(owner: str, field_name: str, values, kind: type) -> tuple:
    """``values`` as a tuple of ``kind`` instances, or ValueError naming the field."""
    values = tuple(values)
    wrong = [v for v in values if not isinstance(v, kind)]
    if wrong:
        raise ValueError(f"{owner}: {field_name} must be {kind.__name__} objects, got "
                         f"{wrong[0]!r:.60}; refer to the declared object, not its name")
    return values


@dataclass(frozen=True)
class Check:
    """One verdict: ``run(ctx)`` returns a :class:`replication.paper.checks.Verdict`."""

    name: str
    title: str
    run: Callable
    thresholds: tuple = ()
    why: str = ""

    def __post_init__(self):
        unknown = [t for t in self.thresholds if t not in THRESHOLDS]
        if unknown:
            raise ValueError(f"check {self.name!r}: unknown thresholds {unknown}; "
                             f"valid: {', '.join(THRESHOLDS)}")


@dataclass(frozen=True)
class Figure:
    """A figure of the paper.  ``experiments``: drawn by its script (the first one
    is :attr:`experiment`); ``evidence``: further experiments only its checks read
    (ensembles, studies); both :class:`replication.paper.experiments.Experiment`
    objects.  ``checks`` (:class:`Check` objects) decide its status (in display
    order); ``shown`` are reported in its section without deciding it.
    ``prose`` (str or ``(results) -> str``) precedes the verdicts;
    ``key_number(results) -> str`` is its summary line.  Its plotting script is
    the module ``replication.paper.figures.figure<number>`` (:attr:`script`)."""

    number: int
    label: str
    claim: str
    caption: str
    experiments: tuple
    checks: tuple
    key_number: Callable
    shown: tuple = ()
    prose: object = ""
    evidence: tuple = ()

    def __post_init__(self):
        owner = f"figure {self.number}"
        if not self.experiments:
            raise ValueError(f"{owner}: experiments must not be empty")
        for name, kind in (("experiments", Experiment), ("evidence", Experiment),
                           ("checks", Check), ("shown", Check)):
            object.__setattr__(self, name, _objects(owner, name, getattr(self, name), kind))

    @property
    def experiment(self) -> Experiment:
        """The experiment the figure's script draws (the first of ``experiments``)."""
        return self.experiments[0]

    @property
    def script(self) -> str:
        return f"replication.paper.figures.figure{self.number}"


@dataclass(frozen=True)
class Claim:
    """A sentence of the paper (``paper``: where and the quote) judged by ``checks``
    (:class:`Check` objects)."""

    key: str
    title: str
    paper: str
    figures: tuple
    checks: tuple

    def __post_init__(self):
        object.__setattr__(self, "checks", _objects(f"claim {self.key!r}", "checks",
                                                    self.checks, Check))


@dataclass(frozen=True)
class Section:
    """Checks that belong to no figure, rendered under ``title`` after ``prose``."""

    title: str
    checks: tuple
    prose: object = ""

    def __post_init__(self):
        object.__setattr__(self, "checks", _objects(f"section {self.title!r}", "checks",
                                                    self.checks, Check))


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
    """Check name -> :class:`Check` (names are unique across the registry; every check
    a figure, claim or section refers to is one of the declared ``CHECKS``)."""
    out = {}
    for c in _collect("CHECKS"):
        if c.name in out:
            raise ValueError(f"check {c.name!r} declared twice")
        out[c.name] = c
    declared = {id(c) for c in out.values()}
    users = [(f"figure {n}", f.checks + f.shown) for n, f in figures().items()]
    users += [(f"{c!r:.60}", c.checks) for c in claims() + sections()]
    for owner, used in users:
        missing = [c.name for c in used if id(c) not in declared]
        if missing:
            raise ValueError(f"{owner} uses checks {missing} that no module lists in CHECKS")
    return out


def claims() -> list:
    return _collect("CLAIMS")


def sections() -> list:
    return _collect("SECTIONS")


def notes() -> list:
    return _collect("NOTES")


def figures_of(experiment: Experiment) -> tuple:
    """The figures drawn from ``experiment`` or whose checks read it."""
    return tuple(n for n, f in figures().items() if experiment in f.experiments + f.evidence)


# =========================================================================== evaluation

class Context:
    """Lazy access to the recorded data and verdicts of one preset (``quick``).

    ``cfg(experiment)``/``data(experiment)``/``files(experiment)``: config, loaded
    logs and log paths of an :class:`~replication.paper.experiments.Experiment` (loaded
    once); ``verdict(check)``: the verdict of a registered :class:`Check`
    (computed once; a check may use another's verdict).
    """

    def __init__(self, quick: bool = False):
        self.quick = quick
        self._data: dict = {}
        self._verdicts: dict = {}

    def cfg(self, experiment: Experiment):
        return experiment.pick(self.quick)

    def data(self, experiment: Experiment):
        if experiment.name not in self._data:
            self._data[experiment.name] = experiment.load(self.quick)
        return self._data[experiment.name]

    def files(self, experiment: Experiment) -> list:
        return experiment.paths(self.quick)

    def verdict(self, check: Check) -> Verdict:
        if check.name not in self._verdicts:
            v = check.run(self)
            if not isinstance(v, Verdict):
                raise TypeError(f"check {check.name!r} returned {type(v).__name__}, "
                                "not a Verdict")
            self._verdicts[check.name] = v
        return self._verdicts[check.name]


@dataclass
class Results:
    """Every verdict of the registry on one preset (by check name), and the statuses
    derived from them."""

    ctx: Context
    verdicts: dict = field(default_factory=dict)

    @property
    def quick(self) -> bool:
        return self.ctx.quick

    def verdict(self, check: Check) -> Verdict:
        return self.verdicts[check.name]

    def figure_status(self, number: int) -> str:
        return combine(*(self.verdict(c) for c in figures()[number].checks))

    def claim_status(self, claim: Claim) -> str:
        return combine(*(self.verdict(c) for c in claim.checks))

    def measured(self) -> pd.DataFrame:
        """All measured values: columns ``check, quantity, panel, value``."""
        rows = [(name, q, p, v) for name, vd in self.verdicts.items()
                for q, p, v in vd.measured.rows()]
        return pd.DataFrame(rows, columns=["check", "quantity", "panel", "value"])


def evaluate(quick: bool = False) -> Results:
    """Run every registered check on the recorded data of preset ``quick``."""
    ctx = Context(quick)
    return Results(ctx, {name: ctx.verdict(check) for name, check in checks().items()})
