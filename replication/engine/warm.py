"""Ahead-of-time compilation: :func:`warm` (``make setup``) compiles the integrator of
every built-in (kernel, control) pair, and the exact adjoint of ``optimal`` (one
specialisation per d: its components are unrolled), for d = 1, 2, 3, into the on-disk
caches, so a fresh clone's first ``simulate`` or ``optimal.solve`` and its tests load
machine code instead of compiling it (numba takes seconds per specialisation)."""
from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from . import controls as C, kernels as K
from .integrate import simulate


def builtins():
    """(kernel, control) pairs covering every built-in pair of compiled hooks: the
    built-in controls (each form) with each built-in Cucker-Smale kernel form."""
    kernels = [K.CuckerSmale(1.0), K.CuckerSmale(0.5), K.CuckerSmale(0.0), K.CuckerSmale(2.0)]
    controls = [C.Uncontrolled(), C.Total(1.0), C.Leader(0.5), C.Perturbed(1.0, 10.0, 1e-5),
                C.Local(1.0), C.Local(1.0, form="symmetric"), C.Farthest(1.0),
                C.Weighted(C.PsiEps(1.0)), C.Weighted(C.PsiRTheta(1.0, 2.0)), C.SDRE(0.25),
                C.PairwiseLocal(1.0, (1.0,)), C.PairwiseLocal(1.0, (1.0,), normalise="ball")]
    return [(k, c) for k in kernels for c in controls]


def _warm_one(index, dims):
    kernel, control = builtins()[index]
    for d in dims:
        x = np.linspace(0.0, 1.0, 4 * d).reshape(2, 2, d)
        simulate(x, -x, control, kernel=kernel, dt=0.1, t_end=0.1, store="observables",
                 progress=False)


def _warm_adjoint(dims):
    from . import optimal
    problem = optimal.Problem(nu=0.25, t_end=0.1, dt=0.05)
    for d in dims:
        x = np.linspace(0.0, 1.0, 2 * d).reshape(2, d)
        optimal.smooth_gradient(problem, x, -x, np.zeros(problem.shape(2, d)))


def warm(dims=(1, 2, 3), workers=None) -> int:
    """Compile the integrators of :func:`builtins` and the adjoint of ``optimal`` for
    every d in ``dims`` into the on-disk caches (``make setup`` runs this), ``workers``
    processes at a time (default: the CPU count); returns how many (kernel, control)
    pairs were warmed.

    numba compiles one specialisation per (kernel, control, d), seconds each; done
    once here, the first ``simulate`` of a built-in and the tests load them.  The
    integrator with agents split over threads (one large run) is left to compile on
    first use.
    """
    n = len(builtins())
    workers = workers or os.cpu_count() or 1
    # spawn: numba's threads do not survive a fork
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        adjoint = pool.submit(_warm_adjoint, tuple(dims))   # first: the longest task
        list(pool.map(_warm_one, range(n), [tuple(dims)] * n))
        adjoint.result()
    return n
