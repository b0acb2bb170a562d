"""The convergence study of the region maps: label flips at dt/2 and 2T, and whether
every verdict of the region figures survives them."""
from __future__ import annotations

import pandas as pd

from .. import checks as Ck
from . import Check, Context, Section, checks, figures

VARIANTS = {"dt/2": "consensus_half_dt", "2T": "consensus_double_T"}


class _Substituted(Context):
    """The recorded data with the labels of the re-run points replaced by one variant."""

    def __init__(self, base: Context, study: pd.DataFrame, column: str):
        super().__init__(base.quick)
        self._base, self._study, self._column = base, study, column

    def data(self, name: str):
        if name not in self._data:
            rows = self._study[self._study.experiment == name]
            data = self._base.data(name)
            if len(rows):
                data = dict(data)
                for (form, R), g in rows.groupby(["form", "R"], sort=False):
                    key = next(k for k in data if isinstance(k, tuple) and k[0] == form
                               and float(k[1]) == float(R))
                    f = data[key].copy()
                    idx = pd.MultiIndex.from_frame(f[["ix", "iv", "rep"]])
                    new = pd.Series(g[self._column].to_numpy(bool),
                                    index=pd.MultiIndex.from_frame(g[["ix", "iv", "rep"]]))
                    hit = idx.isin(new.index)
                    f.loc[hit, "consensus"] = new.loc[idx[hit]].to_numpy()
                    data[key] = f
            self._data[name] = data
        return self._data[name]


def _study(ctx):
    study = ctx.data("convergence")
    names = set(study.experiment)
    judged = [n for f in figures().values() if names & set(f.experiments) for n in f.checks]
    statuses = {}
    for variant, column in VARIANTS.items():
        sub = _Substituted(ctx, study, column)
        for name in dict.fromkeys(judged):
            statuses[(variant, name)] = (ctx.verdict(name).status,
                                         checks()[name].run(sub).status)
    mixed = {}
    for e in names:
        for key, f in ctx.data(e).items():
            if isinstance(key, tuple):
                p = f.groupby(["ix", "iv"]).consensus.transform("mean")
                mixed[f"{e}:{key[0]},R={float(key[1]):g}"] = int(((p > 0) & (p < 1)).sum())
    return Ck.convergence(study, statuses, mixed)


CHECKS = (
    Check("convergence", "Labels and verdicts at dt/2 and 2T", run=_study,
          why="the maps are RK4 at dt = 0.05 to T = 2000; near the boundary labels can depend "
              "on the step (the local control is discontinuous at r_ij = R) and on the horizon "
              "(slow convergence)"),
)

SECTIONS = (
    Section("Convergence of the region maps", ("convergence",),
            prose="A seeded sample of mixed grid points (0 < p < 1) of every panel of the "
                  "region experiments is re-run at dt/2 and at 2T (`replication/experiments/"
                  "convergence.py`). `flip_rate_*` is the share of re-runs whose label changes, "
                  "`flips_to_consensus_*` those that reach consensus only in the variant, and "
                  "`expected_flips_*` the flip rate times the runs at all mixed points of the "
                  "panel (a coarse extrapolation from 20 - 60 re-runs per panel). Every "
                  "decisive check of figures 6-8 is then re-evaluated with the re-run labels in "
                  "place of the recorded ones; the extrapolated flips are not substituted, so "
                  "the survival of a verdict is shown for the sampled points only."),
)
