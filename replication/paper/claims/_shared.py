"""Inputs shared by several declarations: theoretical bounds of the region
experiments and the frames with the runs placed inside the theoretical regions."""
from __future__ import annotations

import pandas as pd

from .. import theory
from ..experiments import regions as _regions


def with_inside(data) -> dict:
    """(form, R) -> the panel's grid runs together with its runs placed inside the
    theoretical region (``data["inside"]``, see experiments.regions.RegionConfig)."""
    inside = data.get("inside")
    out = {}
    for key, frame in data.items():
        if not isinstance(key, tuple):
            continue
        extra = None
        if inside is not None and len(inside):
            extra = inside[(inside.form == key[0]) & (inside.R == float(key[1]))]
        out[key] = frame if extra is None or not len(extra) else pd.concat(
            [frame, extra[frame.columns]], ignore_index=True)
    return out


def two_bound(ctx):
    """``bound(X0, R)`` of figure 6: the exact worst-direction two-agent criterion
    (``theory.two_agent_v0_max_worst``, equal to Theorem HaHaKimExtended for N = 2)."""
    c = ctx.cfg("regions2")
    return lambda X0, R: theory.two_agent_v0_max_worst(X0, R=R, gamma=c.gamma)


def many_bound(ctx, name: str = "regions20"):
    """``bound(X0, R)`` of figure 7: Theorem HaHaKimExtended, chi family
    (``theory.local_v0_max``)."""
    c = ctx.cfg(name)
    return lambda X0, R: theory.local_v0_max(X0, c.N, R, c.gamma)


def many_kink(ctx, name: str = "regions20"):
    """X0 where the bound's integrand switches (sqrt(2 N X0) = R), for quadrature."""
    N = ctx.cfg(name).N
    return lambda R: (R * R / (2 * N),)


FORMS = tuple(_regions.MANY.forms)
"""Controller forms of the N = 20 maps (the quick preset inherits them): one check per form."""


PRIMARY = "mean"
"""The paper's simulated controller: the claims of figures 7 and 8 are judged on it."""
