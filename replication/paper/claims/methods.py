"""Checks of the method rather than of a figure: the early decisions of the region sweeps."""
from __future__ import annotations

from .. import checks as Ck
from . import Check, Section


def _validation(ctx):
    return Ck.validation({n: ctx.data(n)["validation"] for n in ("regions2", "regions20")})


CHECKS = (
    Check("validation", "Validation of the early decisions", run=_validation,
          thresholds=("validation_agreement",),
          why="the early labels are proofs; re-running the hardest grid points (probability "
              "closest to 1/2) without early stopping tests the implementation"),
)

SECTIONS = (
    Section("Early decisions", ("validation",),
            prose="Every region run is integrated towards T; it is stopped early only when one "
                  "of the proven rules of the methods section fixes its label at T. The rules "
                  "are validated by re-running without early stopping the runs of the grid "
                  "points whose probability is closest to 1/2 in each panel."),
)
