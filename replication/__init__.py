"""Reproduction of Bongini, Fornasier, Kalise, "(Un)conditional consensus emergence
under feedback controls": the controlled Cucker-Smale model, its feedback
controls, the paper's consensus bounds, and seeded experiments for section 6."""
from importlib.metadata import PackageNotFoundError, version as _version

from . import clusters, controls, kernels, logs, observables, sweep, theory  # noqa: F401
from .initial import initial_conditions
from .integrate import NonFiniteStateError, Result, simulate

try:
    __version__ = _version("replication")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = ["simulate", "initial_conditions", "Result", "NonFiniteStateError", "clusters",
           "controls", "kernels", "logs", "observables", "sweep", "theory", "__version__"]
