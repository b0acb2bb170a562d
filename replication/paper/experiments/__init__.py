"""One seeded experiment per part of section 6 (see each module's docstring).

Each experiment is one :class:`Experiment` object (``LEADER``, ``REGIONS2``, ...):
its module, paper config and ``--quick`` config (small N, grid and horizon, same
code path); the claims and figures refer to these objects.  ``EXPERIMENTS`` maps
their names to them (for the command line and the logs, which record names).
:func:`ensure` runs an experiment unless its recorded logs are current (numbers
key and file key unchanged); a log whose numbers key is current but whose writer
changed is re-encoded from its arrays instead (:func:`reencode`).

An experiment module provides ``paths(config, data_dir)``, ``run(config,
data_dir, *, force, ...)`` and ``load(config, data_dir)``; ``run`` may also take
``checkpoint_dir``, ``dask_address`` and ``progress`` (``ensure`` passes those it
accepts).  ``verify`` (``python -m replication verify``) recomputes a whole
experiment and compares every log, unless the entry names a cheaper sampled
check (``Experiment.verify``, see :mod:`replication.paper.experiments.verify`).
"""
from __future__ import annotations

import inspect
import multiprocessing
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

from ...engine import validate as _validate

from .. import paths as _paths
from . import (convergence, cover, ensembles, fair, fair_regions, fronts, growth, leader, learned,
               local, optimal, perturbed, perturbed_strong, regions, trajectories, worstcase)
from . import verify as _verify


@dataclass(frozen=True)
class Experiment:
    name: str
    module: object
    config: object
    quick: object
    #: sampled check for ``verify`` (None: recompute every log and compare)
    verify: Optional[Callable] = None
    #: experiments whose recorded logs this one reads (``ensure_all`` runs them first)
    after: tuple = ()
    #: about how long ``make data`` takes over it (s, 2 cores): orders the parallel
    #: schedule (:func:`critical_first`), never what is computed
    seconds: float = 10.0

    def pick(self, quick: bool = False, seed: int | None = None):
        cfg = self.quick if quick else self.config
        return cfg if seed is None else cfg.with_seed(seed)

    def paths(self, quick: bool = False, seed: int | None = None) -> list[Path]:
        """The log files of this experiment for preset ``quick`` (and ``seed``)."""
        return self.module.paths(self.pick(quick, seed), data_dir(quick, seed))

    def load(self, quick: bool = False, seed: int | None = None):
        """The recorded data, for checks and figure scripts (see the module's ``load``)."""
        return self.module.load(self.pick(quick, seed), data_dir(quick, seed))


LEADER = Experiment("leader", trajectories, leader.CONFIG, leader.QUICK)
PERTURBED = Experiment("perturbed", trajectories, perturbed.CONFIG, perturbed.QUICK)
LOCAL = Experiment("local", trajectories, local.CONFIG, local.QUICK)
REGIONS2 = Experiment("regions2", regions, regions.TWO, regions.TWO_QUICK,
                      verify=_verify.regions_sample, seconds=46)
REGIONS20 = Experiment("regions20", regions, regions.MANY, regions.MANY_QUICK,
                       verify=_verify.regions_sample, seconds=614)
LEADER_ENSEMBLE = Experiment("leader_ensemble", ensembles, ensembles.LEADER,
                             ensembles.LEADER_QUICK)
LOCAL_ENSEMBLE = Experiment("local_ensemble", ensembles, ensembles.LOCAL, ensembles.LOCAL_QUICK)
COVER = Experiment("cover", cover, cover.COVER, cover.QUICK)
PERTURBED_STRONG = Experiment("perturbed_strong", trajectories, perturbed_strong.CONFIG,
                              perturbed_strong.QUICK)
CONVERGENCE = Experiment("convergence", convergence, convergence.CONVERGENCE, convergence.QUICK,
                         after=("regions2", "regions20"), seconds=25)
WORSTCASE = Experiment("worstcase", worstcase, worstcase.CONFIG, worstcase.QUICK, seconds=39)
GROWTH = Experiment("growth", growth, growth.CONFIG, growth.QUICK)
OPTIMAL = Experiment("optimal", optimal, optimal.CONFIG, optimal.QUICK,
                     verify=_verify.solver_check)
FAIR = Experiment("fair", fair, fair.CONFIG, fair.QUICK, verify=_verify.fair_sample,
                  seconds=251)
FAIR_REGIONS = Experiment("fair_regions", fair_regions, fair_regions.CONFIG, fair_regions.QUICK,
                          verify=_verify.panels_sample, after=("fair", "learned"),
                          seconds=737)
LEARNED = Experiment("learned", learned, learned.CONFIG, learned.QUICK)
FRONTS = Experiment("fronts", fronts, fronts.CONFIG, fronts.QUICK, after=("fair", "learned"),
                    verify=_verify.fronts_sample, seconds=112)

#: name -> experiment, in the order the command line and the report list them
EXPERIMENTS = {e.name: e for e in (LEADER, PERTURBED, LOCAL, REGIONS2, REGIONS20, LEADER_ENSEMBLE,
                                   LOCAL_ENSEMBLE, COVER, PERTURBED_STRONG, CONVERGENCE,
                                   WORSTCASE, GROWTH, OPTIMAL, FAIR, FAIR_REGIONS, FRONTS,
                                   LEARNED)}


def _run_options(name: str) -> set:
    return set(inspect.signature(EXPERIMENTS[name].module.run).parameters)


def accepts_dask(name: str) -> bool:
    """Whether experiment ``name`` runs sweeps that ``--dask`` can distribute."""
    return "dask_address" in _run_options(name)


def ensure(name: str, *, quick: bool = False, seed: int | None = None, force: bool = False,
           dask_address: str | None = None, progress: bool | None = None) -> list[Path]:
    """Make sure the logs of experiment ``name`` exist for the current config; return them."""
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; valid: {', '.join(EXPERIMENTS)}")
    exp = EXPERIMENTS[name]
    cfg = exp.pick(quick, seed)
    data = data_dir(quick, seed)
    wanted = {"checkpoint_dir": _paths.checkpoint_dir(quick), "dask_address": dask_address,
              "progress": progress}
    takes = _run_options(name)
    if not force:
        reencode(name, quick=quick, seed=seed)
    return exp.module.run(cfg, data, force=force,
                          **{k: v for k, v in wanted.items() if k in takes})


def _ensure_one(name, quick, force, dask_address, say_stale, progress=None):
    """:func:`ensure`, after ``say_stale(name)``; in a worker of :func:`ensure_all` with
    ``progress=False`` (two bars would overwrite each other on one terminal)."""
    if say_stale is not None:
        say_stale(name)
    ensure(name, quick=quick, force=force, dask_address=dask_address, progress=progress)


def _in_dependency_order(names: Sequence[str]) -> list:
    """``names`` in their order, except that an experiment comes after those of ``names``
    whose logs it reads (``Experiment.after``)."""
    out, todo = [], list(names)
    while todo:
        ready = [n for n in todo if not set(EXPERIMENTS[n].after) & set(todo)]
        if not ready:
            raise ValueError(f"experiments {', '.join(todo)} wait for each other "
                             f"(Experiment.after is circular)")
        out.append(ready[0])
        todo.remove(ready[0])
    return out


def critical_first(names: Sequence[str]) -> list:
    """``names`` by the length of the longest chain of ``Experiment.after`` each one
    starts (its own ``seconds`` plus the longest chain of those of ``names`` that read
    it), longest first, ties in the order of ``names``: list scheduling, so that the
    chain ``fair`` -> ``fair_regions`` starts at once instead of after the short ones."""
    chain: dict = {}

    def length(n):
        if chain.get(n, 0.0) is None:
            raise ValueError(f"experiment {n} waits for itself (Experiment.after is circular)")
        if n not in chain:
            chain[n] = None
            readers = [m for m in names if n in EXPERIMENTS[m].after]
            chain[n] = EXPERIMENTS[n].seconds + max((length(m) for m in readers), default=0.0)
        return chain[n]
    return sorted(names, key=lambda n: -length(n))


def ensure_all(names: Sequence[str], *, jobs: int = 1, quick: bool = False,
               force: bool = False, dask_address: str | None = None,
               say: Callable[[str], None] = lambda line: None,
               say_stale: Optional[Callable[[str], None]] = None) -> None:
    """:func:`ensure` every experiment of ``names``, ``jobs`` at a time.

    ``jobs`` > 1 runs experiments in that many processes (``spawn``), an experiment
    only once those it reads (``Experiment.after``) are done, the longest chains first
    otherwise (:func:`critical_first`).  An experiment's logs are a function of its config and code
    alone, so they get the same bytes whatever runs beside them; what parallel
    experiments buy is the cores one leaves idle (its Python-side labels, the last
    runs of a sweep chunk, the serial parts of an ensemble).  ``say`` gets one line as
    each experiment starts and, with ``jobs`` > 1, as each finishes; ``say_stale(name)``
    (module-level, so that a worker can run it) reports what is reused or recomputed.
    """
    jobs = min(_validate.integer("jobs", jobs, low=1), max(1, len(names)))  # no idle workers
    pending, running = critical_first(names), {}
    if jobs == 1:
        for name in _in_dependency_order(pending):
            say(f"[data] {name}")
            _ensure_one(name, quick, force, dask_address, say_stale)
        return
    pool = ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"))
    try:
        while pending or running:
            unfinished = set(pending) | {n for n, _ in running.values()}
            for name in [n for n in pending if not set(EXPERIMENTS[n].after) & unfinished]:
                if len(running) >= jobs:
                    break
                pending.remove(name)
                say(f"[data] {name}")
                running[pool.submit(_ensure_one, name, quick, force, dask_address, say_stale,
                                    False)] = (name, time.monotonic())
            if not running:
                raise ValueError(f"experiments {', '.join(pending)} wait for each other "
                                 f"(Experiment.after is circular)")
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                name, start = running.pop(fut)
                fut.result()   # a worker's error, raised here
                say(f"[data] {name} done ({time.monotonic() - start:.0f} s)")
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def reencode(name: str, *, quick: bool = False, seed: int | None = None) -> list[Path]:
    """Rewrite from their recorded arrays, with no simulation, the logs of experiment
    ``name`` whose numbers are current but whose writer changed; the logs rewritten."""
    from ._common import reencode as _reencode
    exp = EXPERIMENTS[name]
    cfg = exp.pick(quick, seed)
    return _reencode([Path(p) for p in exp.module.paths(cfg, data_dir(quick, seed))], cfg)


def stale(name: str, *, quick: bool = False, seed: int | None = None) -> list[Path]:
    """The logs of experiment ``name`` that are not current: missing, or recorded with
    other inputs (config, numerics version, the code that computes or that writes
    them); after :func:`reencode`, those that :func:`ensure` would recompute."""
    from ._common import current
    exp = EXPERIMENTS[name]
    cfg = exp.pick(quick, seed)
    return [Path(p) for p in exp.module.paths(cfg, data_dir(quick, seed))
            if not current(p, cfg)]


def load(name: str, *, quick: bool = False, seed: int | None = None):
    """The recorded data of an experiment, for figure scripts (see each module's ``load``)."""
    return EXPERIMENTS[name].load(quick, seed)


def data_dir(quick: bool = False, seed: int | None = None) -> Path:
    """Recorded logs; a non-default ``seed`` gets its own folder so it never
    overwrites the recorded data of the paper settings."""
    base = _paths.data_dir(quick)
    return base if seed is None else base / f"seed{seed}"
