"""Checks of the method rather than of a figure: the early decisions of the region sweeps."""
from __future__ import annotations

import math
from typing import Mapping

import pandas as pd

from .. import experiments
from ..checks import Measured, NOT_REPRODUCED, PARTIAL, REPRODUCED, Verdict, threshold_value
from . import Check, Section


def validation(frames: Mapping[str, pd.DataFrame], thresholds: Mapping | None = None) -> Verdict:
    """Early-decision labels equal the plain RK4 labels in >= validation_agreement of the
    re-runs of every region experiment (``frames``: name -> validation frame)."""
    need = threshold_value("validation_agreement", thresholds)
    measured, ok, n_tot = Measured(), True, 0
    for name in sorted(frames):
        f = frames[name]
        n = len(f)
        agree = int((f.consensus_plain.to_numpy(bool) == f.consensus_early.to_numpy(bool)).sum())
        measured["runs", name] = n
        measured["agreement", name] = agree / n if n else math.nan
        ok &= (agree / n >= need) if n else True
        n_tot += n
    measured["runs"] = n_tot
    status = PARTIAL if n_tot == 0 else (REPRODUCED if ok else NOT_REPRODUCED)
    return Verdict(status, measured,
                   f"early-decision label == plain RK4 label (integrated to T, no early stop) "
                   f"in >= {100 * need:g} % of the validation re-runs of each experiment "
                   "(no re-runs: partial, untested)")


def _validation(ctx):
    return validation({e.name: ctx.data(e).validation
                       for e in (experiments.REGIONS2, experiments.REGIONS20)})


VALIDATION = Check(
    "validation", "Validation of the early decisions", run=_validation,
    thresholds=("validation_agreement",),
    why="the early labels are proofs; re-running the hardest grid points (probability "
        "closest to 1/2) without early stopping tests the implementation")

CHECKS = (VALIDATION,)

SECTIONS = (
    Section("Early decisions", (VALIDATION,),
            prose="Every region run is integrated towards T; it is stopped early only when one "
                  "of the proven rules of the methods section fixes its label at T. The rules "
                  "are validated by re-running without early stopping the runs of the grid "
                  "points whose probability is closest to 1/2 in each panel."),
)
