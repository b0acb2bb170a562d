"""The engine: the controlled Cucker-Smale model, batched over initial conditions.

Reusable on its own; it knows nothing of the paper built on it
(``replication.paper``), and ``tests/test_layers.py`` fails if it ever imports it.

- ``model``: right-hand side in numpy (the reference), ``observables``: X, V, vbar;
- ``kernels``, ``controls``: frozen dataclasses with compiled hooks;
- ``integrate.simulate``: fixed-step RK4 on one compiled path (``compiled``,
  specialised from ``rk4_template``);
- ``labels``: proven early consensus labels (``audit.check_guarantees`` tests the
  declarations they read), ``sweep``: consensus-probability maps;
- ``logs``: MCAP logs, ``keys``: the numbers key and file key (content-addressed), ``files``: the one
  atomic write (regular files only);
- ``initial``: seeded initial conditions, ``validate``: input checks.
"""
from . import keys  # noqa: F401 (first: it records the source of every module imported after)
from . import controls, kernels, logs, observables, sweep  # noqa: F401
from .audit import check_guarantees
from .initial import initial_conditions
from .integrate import NonFiniteStateError, Result, simulate
from .version import __version__

__all__ = ["simulate", "check_guarantees", "initial_conditions", "Result", "NonFiniteStateError", "controls",
           "kernels", "logs", "observables", "sweep", "__version__"]
