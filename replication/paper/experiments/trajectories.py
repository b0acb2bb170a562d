"""Trajectory experiments (figures 1-5): one seeded initial condition, several controls.

Every control of an experiment starts from the same initial condition (drawn
with the experiment seed and rescaled to (X0, V0), section 6), so the panels
differ only by the control.  Each run is written to ``data/<name>-<label>.mcap``.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ...engine import kernels, logs
from ...engine.initial import initial_conditions
from ...engine.integrate import simulate
from ._common import log_meta, up_to_date


@dataclass(frozen=True)
class TrajectoryConfig:
    """A trajectory experiment.  ``runs``: (label, control) pairs; times in time units."""

    name: str
    runs: tuple
    N: int
    X0: float
    V0: float
    seed: int = 0
    d: int = 2
    dt: float = 0.05
    t_end: float = 60.0
    save_every: int = 10
    kernel: object = field(default_factory=lambda: kernels.CuckerSmale(1.0))

    def with_seed(self, seed: int) -> "TrajectoryConfig":
        return replace(self, seed=seed)


def paths(config: TrajectoryConfig, data_dir: Path) -> list[Path]:
    return [Path(data_dir) / f"{config.name}-{label}.mcap" for label, _ in config.runs]


def run(config: TrajectoryConfig, data_dir: Path, *, force: bool = False) -> list[Path]:
    """Simulate every control (unless the recorded logs are current) and write the logs."""
    out = paths(config, data_dir)
    if not force and up_to_date(out, config):
        return out
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    x0, v0 = initial_conditions(config.seed, None, config.N, config.d, config.X0, config.V0)
    for (label, control), path in zip(config.runs, out):
        res = simulate(x0, v0, control, kernel=config.kernel, dt=config.dt,
                       t_end=config.t_end, save_every=config.save_every)
        logs.write_run(str(path), res, meta={
            "experiment": config.name, "label": label, "seed": config.seed,
            "X0": config.X0, "V0": config.V0, **log_meta(config)})
    return out


def load(config: TrajectoryConfig, data_dir: Path) -> dict:
    """label -> RunLog, for the figure scripts."""
    return {label: logs.load_run(str(p)) for (label, _), p in zip(config.runs, paths(config, data_dir))}


def consensus_time(run_log, threshold: float = 1e-5) -> float:
    """First saved time with V <= threshold (time units), inf if never reached."""
    hit = np.nonzero(np.asarray(run_log.V) <= threshold)[0]
    return float(run_log.t[hit[0]]) if hit.size else float("inf")
