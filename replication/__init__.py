"""Reproduction of Bongini, Fornasier, Kalise, "(Un)conditional consensus emergence
under feedback controls".

Two layers: :mod:`replication.engine` (model, kernels, controls, compiled
integrator, labels, sweeps, logs), which knows nothing of the paper, and
:mod:`replication.paper` (theorems, cluster bounds, experiments, claims,
figures, report, command line) built on it.

The names users already type keep working: ``replication.simulate``,
``replication.controls``, ``replication.logs.load_run``, ``replication.theory``,
``from replication.experiments import regions``...  Each such module is the
engine's or the paper's module itself (one object under two names), found by
``_Moved`` on first import.
"""
import importlib
import importlib.abc
import importlib.util
import sys

from .engine import (NonFiniteStateError, Result, __version__, check_guarantees, controls,  # noqa: F401
                     initial_conditions, kernels, logs, observables, simulate, sweep)

#: where each module of the flat layout of versions <= 0.1 lives now
MOVED = {
    "dynamics": "engine.model", "observables": "engine.observables",
    "kernels": "engine.kernels", "controls": "engine.controls",
    "integrate": "engine.integrate", "labels": "engine.labels", "sweep": "engine.sweep",
    "logs": "engine.logs", "initial": "engine.initial", "fingerprint": "engine.keys",
    "theory": "paper.theory", "clusters": "paper.clusters", "checks": "paper.checks",
    "report": "paper.report", "cli": "paper.cli", "paths": "paper.paths",
    "experiments": "paper.experiments", "claims": "paper.claims", "figures": "paper.figures",
}
#: private modules of the flat layout: importing one says where its code went
GONE = {"_fast": "replication.engine.compiled", "_rk4": "replication.engine.rk4_template",
        "_validate": "replication.engine.validate"}


def _target(name: str):
    parts = name.split(".")
    if len(parts) < 2 or parts[0] != __name__:
        return None
    if parts[1] in GONE:
        raise ImportError(f"{name} was moved: use {GONE[parts[1]]}", name=name)
    if parts[1] not in MOVED:
        return None
    return ".".join([__name__, MOVED[parts[1]], *parts[2:]])


class _Moved(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Serves ``replication.<old>[.sub]`` as the module ``replication.<layer>.<new>[.sub]``."""

    def find_spec(self, name, path=None, target=None):
        new = _target(name)
        if new is None:
            return None
        real = importlib.util.find_spec(new)
        if real is None:
            return None
        spec = importlib.util.spec_from_loader(name, self, origin=real.origin,
                                               is_package=real.submodule_search_locations is not None)
        spec.loader_state = new
        return spec

    def create_module(self, spec):
        return importlib.import_module(spec.loader_state)

    def exec_module(self, module):
        pass  # already executed under its own name

    def get_code(self, name):  # ``python -m replication.figures`` (runpy) asks for this
        new = _target(name)
        return importlib.util.find_spec(new).loader.get_code(new)


if not any(isinstance(f, _Moved) for f in sys.meta_path):
    sys.meta_path.insert(0, _Moved())


def __getattr__(name):
    if name in MOVED:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["simulate", "check_guarantees", "initial_conditions", "Result", "NonFiniteStateError", "controls",
           "kernels", "logs", "observables", "sweep", "__version__", "engine", "paper"]
