"""Seeded initial conditions rescaled to a prescribed (X0, V0), section 6.

Draw ``(x~, v~)`` uniform in ``[-1, 1]^{N d}`` and rescale
``x = sqrt(X0 / X[x~]) x~``, ``v = sqrt(V0 / V[v~]) v~`` so that
``(X[x], V[v]) = (X0, V0)`` to round-off (section 6, first display).
"""
from __future__ import annotations

import numpy as np

from . import validate as _validate
from .observables import spread


def initial_conditions(seed, batch, N: int, d: int, X0, V0):
    """Return ``(x, v)`` of shape ``(batch, N, d)`` with ``X = X0`` and ``V = V0``.

    ``seed`` is an int, a ``numpy.random.SeedSequence`` or a ``Generator``;
    ``batch`` >= 1, or None for a single run of shape ``(N, d)``.  ``X0``, ``V0``
    (squared length and squared speed units) are scalars or arrays of shape
    ``(batch,)``, each >= 0.  A batch whose arrays would not fit in the available
    memory is refused with ``ValueError`` giving both sizes, before anything is
    allocated.
    """
    N = _validate.integer("N", N, low=2)
    d = _validate.integer("d", d, low=1)
    if d > 3:
        raise ValueError(f"d must be 1, 2 or 3, got {d}")
    seed = _validate.seed("seed", seed)
    single = batch is None
    B = 1 if single else _validate.integer("batch", batch, low=1)
    targets = []
    for name, value in (("X0", X0), ("V0", V0)):
        try:
            a = np.broadcast_to(_validate.real_array(name, value), (B,))
        except ValueError:
            raise ValueError(f"{name} must be a number >= 0 or an array of shape ({B},), "
                             f"got {value!r}") from None
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        targets.append(a)
    from .integrate import check_memory
    # x, v and the deviations spread() takes from one of them
    check_memory(3 * 8.0 * B * N * d, f"initial_conditions of batch = {B:,} runs of N = {N}, "
                                      f"d = {d}", "use a smaller batch (or fewer agents N)")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    x = rng.uniform(-1.0, 1.0, size=(B, N, d))
    v = rng.uniform(-1.0, 1.0, size=(B, N, d))
    x *= np.sqrt(targets[0] / spread(x))[:, None, None]
    v *= np.sqrt(targets[1] / spread(v))[:, None, None]
    return (x[0], v[0]) if single else (x, v)
