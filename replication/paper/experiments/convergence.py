"""Convergence study of the region maps (figures 6, 7 and 8): are the labels converged
in the step and in the horizon?

The maps label each run by RK4 at dt to horizon T.  For every panel of every
studied region experiment, a seeded sample of its *mixed* grid points (empirical
probability strictly between 0 and 1, the only points whose label a small
numerical change can move) is re-run twice with the same initial conditions
(``sweep.point_initial_conditions`` of the panel's spec: ``SeedSequence(seed,
spawn_key=(regions.PANEL, k, i, j))``): at dt/2 (same T) and at 2T
(same dt), with the same proven early decisions (``labels.py``).  The sample of
panel k of study s is drawn by ``default_rng(SeedSequence(seed, spawn_key=(s,
k)))`` among the mixed points of the recorded panel, so the study reads the
recorded panel logs (record the region experiments first).  One sweep log,
``data/<name>.mcap``: a row per re-run with the recorded label and both new ones.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ...engine import logs
from ...engine.sweep import probability_table, run_points
from . import regions
from ._common import log_meta, up_to_date


@dataclass(frozen=True)
class ConvergenceConfig:
    """``studies``: the region configs studied; ``points[s]``: mixed points per panel of study s."""

    name: str
    studies: tuple
    points: tuple
    seed: int = 0

    def with_seed(self, seed: int) -> "ConvergenceConfig":
        # the studied panels of a seeded run are the region experiments at that seed
        return replace(self, seed=seed, studies=tuple(s.with_seed(seed) for s in self.studies))


def paths(config: ConvergenceConfig, data_dir: Path) -> list[Path]:
    return [Path(data_dir) / f"{config.name}.mcap"]


def sample(config: ConvergenceConfig, s: int, k: int, frame: pd.DataFrame) -> list[tuple]:
    """The sampled mixed grid points (ix, iv) of panel k of study s."""
    tab = probability_table(frame)
    mixed = sorted(map(tuple, tab[(tab.p > 0) & (tab.p < 1)][["ix", "iv"]].to_numpy().tolist()))
    rng = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(s, k)))
    n = min(config.points[s], len(mixed))
    return [tuple(int(a) for a in mixed[i]) for i in sorted(rng.choice(len(mixed), n, False))]


def run(config: ConvergenceConfig, data_dir: Path, *, force: bool = False) -> list[Path]:
    out = paths(config, data_dir)
    if not force and up_to_date(out, config):
        return out
    rows = []
    for s, study in enumerate(config.studies):
        try:
            recorded = regions.load(study, data_dir).panels
        except (logs.LogError, OSError) as err:
            raise FileNotFoundError(f"the convergence study reads the recorded {study.name!r} "
                                    f"panels ({err}); record them first") from err
        for k, (form, R, spec) in enumerate(study.panels()):
            base = recorded[(form, R)].set_index(["ix", "iv", "rep"])
            pts = sample(config, s, k, recorded[(form, R)])
            if not pts:
                continue
            half = pd.DataFrame(run_points(replace(spec, dt=spec.dt / 2), pts))
            double = pd.DataFrame(run_points(replace(spec, t_end=2 * spec.t_end), pts))
            key = list(map(tuple, half[["ix", "iv", "rep"]].to_numpy()))
            rows.append(pd.DataFrame({
                "experiment": study.name, "form": form, "R": float(R),
                "ix": half.ix, "iv": half.iv, "rep": half.rep, "X0": half.X0, "V0": half.V0,
                "consensus": base.loc[key].consensus.to_numpy(bool),
                "consensus_half_dt": half.consensus.to_numpy(bool),
                "consensus_double_T": double.consensus.to_numpy(bool),
                "reason_half_dt": half.reason.to_numpy(), "reason_double_T": double.reason.to_numpy(),
                "V_half_dt": half.V_decided.to_numpy(float),
                "V_double_T": double.V_decided.to_numpy(float)}))
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    if not rows:
        raise ValueError(f"{config.name}: no panel of {[st.name for st in config.studies]} has "
                         "a mixed grid point (0 < p < 1) to re-run")
    frame = pd.concat(rows, ignore_index=True)
    logs.write_sweep(str(out[0]), frame, meta={"experiment": config.name,
                                               **log_meta(config)})
    return out


def load(config: ConvergenceConfig, data_dir: Path) -> pd.DataFrame:
    """One row per re-run (see the module docstring)."""
    return logs.load_sweep(str(paths(config, data_dir)[0]))


def describe_params(c: ConvergenceConfig) -> str:
    return ("studies: " + ", ".join(
        f"`{st.name}` ({p} mixed point(s) per panel, {st.per_point} runs each, dt = "
        f"{st.dt:g} -> {st.dt / 2:g}, T = {st.t_end:g} -> {2 * st.t_end:g})"
        for st, p in zip(c.studies, c.points)) + f"; seed = {c.seed}.")


CONVERGENCE = ConvergenceConfig(name="convergence", studies=(regions.TWO, regions.MANY),
                                points=(3, 1), seed=50)
"""Three mixed points per two-agent panel (cheap) and one per N = 20 panel: 4 x 3 x 20
+ 12 x 1 x 20 = 480 re-runs at each of dt/2 and 2T (as many as the pilot study of
issue 8).  seed 50."""

QUICK = replace(CONVERGENCE, studies=(regions.TWO_QUICK, regions.MANY_QUICK), points=(1, 1))
