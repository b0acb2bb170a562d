"""Interaction kernels ``a(r)`` of the Cucker-Smale model, eq. (kernel).

A kernel is a frozen dataclass deriving from :class:`Kernel`.  It is defined
once, by ``pair``: a numba-compiled function ``pair(r2, p) -> a`` of the
squared distance ``r2 = r_ij^2`` and the tuple ``p = kernel.params()`` (the
float fields in declaration order, unless overridden).  The compiled
integrator inlines ``pair`` into its loop over pairs; calling the kernel on
an array of distances evaluates the same definition in numpy.

The theorems need ``a`` positive, bounded, continuous and non-increasing
(section 1); building a kernel checks this on a grid.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Callable, Optional

import numpy as np
from numba import njit
from scipy import special as _special

from . import params as _params, portable, validate as _validate
from .cache import NUMBA_CACHES

_JIT = dict(cache=NUMBA_CACHES)


def check_kernel(a, r, what="kernel"):
    """Raise ValueError unless ``a`` (values on the grid ``r``) is positive, finite and
    non-increasing, as the theorems require (section 1)."""
    a = np.asarray(a, dtype=float)
    if a.shape != r.shape:
        raise ValueError(f"{what} must act elementwise: a(r).shape must equal r.shape")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{what} must be positive and finite on [0, {r[-1]:g}]")
    if np.any(np.diff(a) > 1e-12 * np.abs(a[:-1])):
        raise ValueError(f"{what} must be non-increasing on [0, {r[-1]:g}]")


class Kernel:
    """Base of every kernel.  Subclasses are frozen dataclasses and set ``pair``.

    ``pair`` (class attribute, or a property returning one): a numba ``njit``
    function ``(r2, p) -> a(sqrt(r2))`` for one pair, ``p = self.params()``.
    ``cucker_smale_delta``: declare ``delta`` if the kernel *is*
    ``1/(1 + r^2)^delta`` (the proven early labels of ``labels.py`` need it).
    ``positive_definite``: declare True only if every matrix ``[a(|x_i - x_j|)]`` is
    positive semi-definite, for all points of every dimension (SDRE then uses a
    spectrum enclosure about half as wide, ``sdre_chebyshev``).
    """

    pair = None
    cucker_smale_delta: Optional[float] = None
    positive_definite = False

    def __new__(cls, *args, **kwargs):
        # checked when an instance is made: @dataclass decorates the class after it is made
        _params.require_dataclass(cls, "replication.kernels.Kernel")
        return super().__new__(cls)

    def params(self) -> tuple:
        """The parameters ``p`` passed to ``pair``, read by name (``p.delta``): the
        numeric fields as a NamedTuple (:func:`replication.engine.params.of`)."""
        return _params.of(self)

    def __post_init__(self):
        r = np.linspace(0.0, 100.0, 2001)
        check_kernel(self(r), r, f"{type(self).__name__}.pair")

    def __call__(self, r):
        """``a(r)`` on an array of distances, from the compiled ``pair``."""
        from .hooks import hook
        r = np.asarray(r, dtype=float)
        pair, p = hook(self, "pair"), self.params()
        return np.vectorize(lambda s: pair(s * s, p), otypes=[float])(r)

    def describe(self) -> dict:
        out = {"name": type(self).__name__}
        out.update({f.name: getattr(self, f.name) for f in fields(self)})
        return out


@njit(**_JIT)
def _cs_delta1(r2, p):
    return 1.0 / (1.0 + r2)


@njit(**_JIT)
def _cs_delta_half(r2, p):
    return 1.0 / math.sqrt(1.0 + r2)


@njit(**_JIT)
def _cs_delta0(r2, p):
    return 1.0


@njit(**_JIT)
def _cs_pow(r2, p):
    return (1.0 + r2) ** (-p.delta)


@dataclass(frozen=True)
class CuckerSmale(Kernel):
    """``a(r) = 1 / (1 + r^2)^delta``, eq. (kernel); ``delta >= 0`` (dimensionless).

    ``delta <= 1/2`` gives unconditional consensus, ``delta > 1/2`` conditional
    (Theorem hhk).  The paper's numerics use ``delta = 1``.  delta = 1, 1/2 and 0
    have exact compiled forms (no libm ``pow``).

    Positive definite (``positive_definite``): ``s -> (1 + s)^-delta`` is completely
    monotone on ``s >= 0`` (``delta >= 0``), so by Schoenberg's theorem ``a(r)`` as a
    function of ``r^2`` gives positive semi-definite matrices ``[a(|x_i - x_j|)]`` in
    every dimension (H. Wendland, *Scattered Data Approximation*, Theorem 7.14).
    """

    delta: float = 1.0
    positive_definite = True

    def __post_init__(self):
        object.__setattr__(self, "delta", _validate.number("delta", self.delta, low=0.0))

    @property
    def pair(self):
        return {1.0: _cs_delta1, 0.5: _cs_delta_half, 0.0: _cs_delta0}.get(self.delta, _cs_pow)

    @property
    def cucker_smale_delta(self):
        return self.delta

    def __call__(self, r):
        # the numpy specification the compiled pair functions are tested against; the
        # labels evaluate it, so not numpy's power, which differs by CPU
        r = np.asarray(r, dtype=float)
        return portable.power(1.0 + r * r, -self.delta)


@dataclass(frozen=True)
class Custom(Kernel):
    """A kernel given as a numpy function ``fn(r) -> a(r)`` acting elementwise on arrays.

    ``fn`` must be positive, bounded and non-increasing on ``[0, inf)``; this is
    checked on ``r in [0, check_up_to]`` when the kernel is built.  A numpy
    function cannot be inlined into the compiled loop, so these runs use the
    numpy reference integrator (about 40x slower): for compiled speed write a
    :class:`Kernel` subclass with a ``pair`` function (README, "Your own control").
    """

    fn: Callable[[np.ndarray], np.ndarray]
    name: str = "custom"
    check_up_to: float = 100.0

    def __post_init__(self):
        if not callable(self.fn):
            raise ValueError(f"fn must be callable, got {self.fn!r}")
        r = np.linspace(0.0, _validate.number("check_up_to", self.check_up_to, low=0.0,
                                              low_open=True), 2001)
        check_kernel(self.fn(r), r, "kernel fn")

    def __call__(self, r):
        return np.asarray(self.fn(np.asarray(r, dtype=float)), dtype=float)

    def describe(self) -> dict:
        return {"name": f"Custom:{self.name}"}


def cs_tail(t0, delta: float) -> np.ndarray:
    """Tail of :class:`CuckerSmale`: ``int_{t0}^inf (1 + u^2)^-delta du`` for real ``t0``
    (any sign), elementwise (dimensionless; the bounds of the labels and of the paper's
    theorems rescale it).

    ``inf`` for ``delta <= 1/2``.  ``delta = 1``: ``arctan2(1, t0) = pi/2 - arctan t0``
    (no cancellation for large ``t0``).  Otherwise, with ``s = 1/(1 + t0^2)``, the
    incomplete-beta form ``(1/2) B(delta - 1/2, 1/2) I_s(delta - 1/2, 1/2)`` for
    ``t0 >= 0``, and the full-line value ``B(delta - 1/2, 1/2)`` minus it for ``t0 < 0``.
    """
    t0 = np.asarray(t0, dtype=float)
    if delta <= 0.5:
        return np.full(t0.shape, np.inf)
    if delta == 1.0:
        return portable.arctan2_one(t0)  # numpy's arctan2 differs by CPU
    a_par = delta - 0.5
    full = _special.beta(a_par, 0.5)
    with np.errstate(over="ignore"):
        s0 = 1.0 / (1.0 + t0 * t0)
    half = 0.5 * full * _special.betainc(a_par, 0.5, s0)
    return np.where(t0 >= 0.0, half, full - half)
