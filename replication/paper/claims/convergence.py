"""The convergence study of the region maps: label flips at dt/2 and 2T, and whether
every verdict of the region figures survives them."""
from __future__ import annotations

import math
from typing import Mapping

import pandas as pd

from .. import experiments
from ..checks import Measured, NOT_REPRODUCED, REPRODUCED, Verdict
from . import Check, Context, Section, figures
from ._regions import region_panel


def convergence(study: pd.DataFrame, statuses: Mapping, mixed_runs: Mapping | None = None
                ) -> Verdict:
    """Step-size and horizon convergence of the region labels.

    ``study``: one row per re-run of a sampled mixed grid point with its recorded
    label ``consensus`` and the labels at dt/2 and 2T (``consensus_half_dt``,
    ``consensus_double_T``); flips and flip rates are reported per panel.
    ``statuses[(variant, check)] = (recorded status, status with the re-run
    labels substituted)``.  Every verdict unchanged under both variants:
    reproduced; otherwise not reproduced (the note names the verdicts that move).
    ``mixed_runs[panel]`` (optional): runs at the panel's mixed points, for the
    expected number of flips over the whole panel (flip rate x mixed runs).
    """
    measured = Measured()
    keys = study[["experiment", "form", "R"]].drop_duplicates().itertuples(index=False)
    for e, form, R in sorted(keys, key=lambda k: (k[0], k[1], float(k[2]))):
        g = study[(study.experiment == e) & (study.form == form) & (study.R == R)]
        tag = f"{e}:{region_panel(form, R)}"
        measured["runs", tag] = len(g)
        for col, name in (("consensus_half_dt", "half_dt"), ("consensus_double_T", "double_T")):
            old, new = g.consensus.to_numpy(bool), g[col].to_numpy(bool)
            flips = int((old != new).sum())
            measured[f"flips_{name}", tag] = flips
            measured[f"flips_to_consensus_{name}", tag] = int((~old & new).sum())
            measured[f"flip_rate_{name}", tag] = flips / len(g) if len(g) else math.nan
            if mixed_runs and tag in mixed_runs:
                measured[f"expected_flips_{name}", tag] = flips / len(g) * mixed_runs[tag]
    for col, name in (("consensus_half_dt", "half_dt"), ("consensus_double_T", "double_T")):
        measured[f"flips_{name}"] = int((study.consensus.to_numpy(bool)
                                         != study[col].to_numpy(bool)).sum())
    measured["runs"] = len(study)
    moved = sorted(f"{c} ({v}: {a} -> {b})" for (v, c), (a, b) in statuses.items() if a != b)
    measured["verdicts_checked"] = len({c for _, c in statuses})
    measured["verdicts_moved"] = len(moved)
    return Verdict(NOT_REPRODUCED if moved else REPRODUCED, measured,
                   "every verdict of the region figures keeps its status when the re-run labels "
                   "at dt/2 and at 2T replace the recorded ones",
                   note="verdicts that move: " + "; ".join(moved) if moved else "")


VARIANTS = {"dt/2": "consensus_half_dt", "2T": "consensus_double_T"}


class _Substituted(Context):
    """The recorded data with the labels of the re-run points replaced by one variant."""

    def __init__(self, base: Context, study: pd.DataFrame, column: str):
        super().__init__(base.quick)
        self._base, self._study, self._column = base, study, column

    def data(self, experiment):
        if experiment.name not in self._data:
            rows = self._study[self._study.experiment == experiment.name]
            data = self._base.data(experiment)
            if len(rows):
                panels = dict(data.panels)
                for (form, R), g in rows.groupby(["form", "R"], sort=False):
                    key = next(k for k in panels if k[0] == form and float(k[1]) == float(R))
                    f = panels[key].copy()
                    idx = pd.MultiIndex.from_frame(f[["ix", "iv", "rep"]])
                    new = pd.Series(g[self._column].to_numpy(bool),
                                    index=pd.MultiIndex.from_frame(g[["ix", "iv", "rep"]]))
                    hit = idx.isin(new.index)
                    f.loc[hit, "consensus"] = new.loc[idx[hit]].to_numpy()
                    panels[key] = f
                data = data.with_panels(panels)
            self._data[experiment.name] = data
        return self._data[experiment.name]


def _study(ctx):
    study = ctx.data(experiments.CONVERGENCE)
    # the study's rows name the region experiments they re-ran
    studied = [experiments.EXPERIMENTS[name] for name in sorted(set(study.experiment))]
    judged = [c for f in figures().values() if any(e in f.experiments for e in studied)
              for c in f.checks]
    statuses = {}
    for variant, column in VARIANTS.items():
        sub = _Substituted(ctx, study, column)
        for check in dict.fromkeys(judged):
            statuses[(variant, check.name)] = (ctx.verdict(check).status, check.run(sub).status)
    mixed = {}
    for experiment in studied:
        for key, f in ctx.data(experiment).panels.items():
            p = f.groupby(["ix", "iv"]).consensus.transform("mean")
            mixed[f"{experiment.name}:{region_panel(*key)}"] = int(((p > 0) & (p < 1)).sum())
    return convergence(study, statuses, mixed)


CONVERGENCE = Check(
    "convergence", "Labels and verdicts at dt/2 and 2T", run=_study,
    why="the maps are RK4 at dt = 0.05 to T = 2000; near the boundary labels can depend "
        "on the step (the local control is discontinuous at r_ij = R) and on the horizon "
        "(slow convergence)")

CHECKS = (CONVERGENCE,)

SECTIONS = (
    Section("Convergence of the region maps", (CONVERGENCE,),
            prose="A seeded sample of mixed grid points (0 < p < 1) of every panel of the "
                  "region experiments is re-run at dt/2 and at 2T (`replication/paper/"
                  "experiments/convergence.py`). `flip_rate_*` is the share of re-runs whose label changes, "
                  "`flips_to_consensus_*` those that reach consensus only in the variant, and "
                  "`expected_flips_*` the flip rate times the runs at all mixed points of the "
                  "panel (a coarse extrapolation from 20 - 60 re-runs per panel). Every "
                  "decisive check of figures 6-8 is then re-evaluated with the re-run labels in "
                  "place of the recorded ones; the extrapolated flips are not substituted, so "
                  "the survival of a verdict is shown for the sampled points only."),
)
