"""One seeded experiment per part of section 6 (see each module's docstring).

``EXPERIMENTS`` maps a name to its module, paper config and ``--quick`` config
(small N, grid and horizon, same code path).  :func:`ensure` runs an
experiment unless its recorded logs are current (config hash unchanged).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .. import paths as _paths
from . import (convergence, cover, ensembles, growth, leader, local, perturbed, perturbed_strong,
               regions, trajectories, worstcase)


@dataclass(frozen=True)
class Experiment:
    name: str
    module: object
    config: object
    quick: object

    def pick(self, quick: bool = False, seed: int | None = None):
        cfg = self.quick if quick else self.config
        return cfg if seed is None else cfg.with_seed(seed)


EXPERIMENTS = {
    "leader": Experiment("leader", trajectories, leader.CONFIG, leader.QUICK),
    "perturbed": Experiment("perturbed", trajectories, perturbed.CONFIG, perturbed.QUICK),
    "local": Experiment("local", trajectories, local.CONFIG, local.QUICK),
    "regions2": Experiment("regions2", regions, regions.TWO, regions.TWO_QUICK),
    "regions20": Experiment("regions20", regions, regions.MANY, regions.MANY_QUICK),
    "leader_ensemble": Experiment("leader_ensemble", ensembles, ensembles.LEADER,
                                  ensembles.LEADER_QUICK),
    "local_ensemble": Experiment("local_ensemble", ensembles, ensembles.LOCAL,
                                 ensembles.LOCAL_QUICK),
    "cover": Experiment("cover", cover, cover.COVER, cover.QUICK),
    "perturbed_strong": Experiment("perturbed_strong", trajectories, perturbed_strong.CONFIG,
                                   perturbed_strong.QUICK),
    "convergence": Experiment("convergence", convergence, convergence.CONVERGENCE,
                              convergence.QUICK),
    "worstcase": Experiment("worstcase", worstcase, worstcase.CONFIG, worstcase.QUICK),
    "growth": Experiment("growth", growth, growth.CONFIG, growth.QUICK),
}


def ensure(name: str, *, quick: bool = False, seed: int | None = None, force: bool = False,
           dask_address: str | None = None, progress: bool | None = None) -> list[Path]:
    """Make sure the logs of experiment ``name`` exist for the current config; return them."""
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; valid: {', '.join(EXPERIMENTS)}")
    exp = EXPERIMENTS[name]
    cfg = exp.pick(quick, seed)
    data = data_dir(quick, seed)
    if exp.module is regions:
        return regions.run(cfg, data, force=force, checkpoint_dir=_paths.checkpoint_dir(quick),
                           dask_address=dask_address, progress=progress)
    return exp.module.run(cfg, data, force=force)


def load(name: str, *, quick: bool = False, seed: int | None = None):
    """The recorded data of an experiment, for figure scripts (see each module's ``load``)."""
    exp = EXPERIMENTS[name]
    return exp.module.load(exp.pick(quick, seed), data_dir(quick, seed))


def data_dir(quick: bool = False, seed: int | None = None) -> Path:
    """Recorded logs; a non-default ``seed`` gets its own folder so it never
    overwrites the recorded data of the paper settings."""
    base = _paths.data_dir(quick)
    return base if seed is None else base / f"seed{seed}"
