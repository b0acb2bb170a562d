"""Seeded ensembles of initial conditions for the trajectory claims (figures 1, 2 and 5).

The trajectory figures show one initial condition per setting; their claims
("consensus for every 0 < q <= 1, independently of the initial configuration",
"uncontrolled -> partial -> total flocking as R grows") are about all of them.
An ensemble runs ``size`` seeded initial conditions through every control of
the experiment (the same initial conditions for every control, so settings
differ only by the control) and writes one batched run log per control,
``data/<name>-<label>.mcap``, observables only (X, V, vbar per saved frame and
the final state of every run).

Initial conditions: member k has its own targets (X0_k, V0_k), log-uniform in
``[X0_range]`` x ``[V0_range]`` (a single value when the range is degenerate),
drawn from ``SeedSequence(seed, spawn_key=(0,))``; positions and velocities
from ``SeedSequence(seed, spawn_key=(1,))`` (``initial.initial_conditions``).
Each control has its own horizon (``runs`` are ``(label, control, t_end)``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ...engine import kernels, logs, portable
from ...engine.controls import Leader, Local
from ...engine.initial import initial_conditions
from ...engine.integrate import simulate
from ._common import log_meta, up_to_date


@dataclass(frozen=True)
class EnsembleConfig:
    """``runs``: (label, control, t_end) triples; ranges in squared length / speed units."""

    name: str
    runs: tuple
    N: int
    X0_range: tuple
    V0_range: tuple
    size: int = 100
    seed: int = 0
    d: int = 2
    dt: float = 0.05
    save_every: int = 20
    kernel: object = field(default_factory=lambda: kernels.CuckerSmale(1.0))

    def with_seed(self, seed: int) -> "EnsembleConfig":
        return replace(self, seed=seed)


def members(config: EnsembleConfig):
    """(x0, v0, X0, V0) of the ensemble: arrays of shape (size, N, d), (size,)."""
    rng = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(0,)))
    X0, V0 = (portable.exp(rng.uniform(portable.log(lo), portable.log(hi), config.size))
              for lo, hi in (config.X0_range, config.V0_range))
    x, v = initial_conditions(np.random.SeedSequence(config.seed, spawn_key=(1,)), config.size,
                              config.N, config.d, X0, V0)
    return x, v, X0, V0


def paths(config: EnsembleConfig, data_dir: Path) -> list[Path]:
    return [Path(data_dir) / f"{config.name}-{label}.mcap" for label, _, _ in config.runs]


def run(config: EnsembleConfig, data_dir: Path, *, force: bool = False) -> list[Path]:
    """Integrate the ensemble under every control (unless the logs are current)."""
    out = paths(config, data_dir)
    if not force and up_to_date(out, config):
        return out
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    x0, v0, _, _ = members(config)
    for (label, control, t_end), path in zip(config.runs, out):
        res = simulate(x0, v0, control, kernel=config.kernel, dt=config.dt, t_end=t_end,
                       save_every=config.save_every, store="observables")
        logs.write_run(str(path), res, meta={
            "experiment": config.name, "label": label, "seed": config.seed,
            "size": config.size, **log_meta(config)})
    return out


def load(config: EnsembleConfig, data_dir: Path) -> dict:
    """label -> batched RunLog (``V``, ``X``: (size, frames); ``x_final``: (size, N, d))."""
    return {label: logs.load_run(str(p))
            for (label, _, _), p in zip(config.runs, paths(config, data_dir))}


def describe_params(c: EnsembleConfig) -> str:
    """One line for the report."""
    runs = ", ".join(f"`{lab}` (T = {t:g})" for lab, _, t in c.runs)
    return (f"N = {c.N}, d = {c.d}, {c.size} initial conditions, X0 {fmt_range(c.X0_range)}, "
            f"V0 {fmt_range(c.V0_range)}, seed = {c.seed}, dt = {c.dt:g}, a frame every "
            f"{c.save_every} steps ({c.save_every * c.dt:g} time unit(s)); runs: {runs}.")


def fmt_range(r) -> str:
    lo, hi = r
    return f"= {lo:g}" if lo == hi else f"log-uniform in [{lo:g}, {hi:g}]"


def leader_horizon(q: float, V0_max: float, threshold: float = 1e-5, step: float = 1.0) -> float:
    """The time by which V(t) <= V0 exp(-2 q t) (section 6 convention, gamma = 1)
    guarantees V <= threshold for every member, rounded up to a whole ``step``."""
    return step * math.ceil(float(portable.log(V0_max / threshold)) / (2.0 * q) / step)


_LEADER_Q = (0.05, 0.1, 0.25, 1.0)
_V0 = (0.1, 10.0)

LEADER = EnsembleConfig(
    name="leader_ensemble", N=100, X0_range=(0.1, 10.0), V0_range=_V0, seed=101,
    runs=tuple((f"q{q:g}", Leader(q=q, gamma=1.0, leader=0), leader_horizon(q, _V0[1]))
               for q in _LEADER_Q))
"""Figures 1 and 2, "for 0 < q <= 1 ... independently of the initial configuration".
The four q of figure 1, N = 100 (paper), 100 initial conditions whose (X0, V0)
spread log-uniformly over two decades each (figure 1 has X0 = V0 = 1).  Each q
runs until the proven bound V0 exp(-2 q t) forces V <= 1e-5 for every member
(T = 139 for q = 0.05 down to T = 7 for q = 1), so the ensemble checks that bound
and measures how much earlier consensus actually comes.  seed 101."""

LOCAL = EnsembleConfig(
    name="local_ensemble", N=40, X0_range=(1.0, 1.0), V0_range=(1.0, 1.0), seed=103,
    save_every=2000,
    runs=tuple((f"R{R:g}", Local(R=R, gamma=1.0, form="mean"), 100.0)
               for R in (0, 0.5, 1, 1.5, 2, 10)))
"""Figure 5, "uncontrolled -> partial flocking -> total flocking as R grows".  The
six radii, N = 40, X0 = V0 = 1 and T = 100 of figure 5 (true local mean, gamma =
1), 100 initial conditions; only the final state is kept (a frame every 100 time
units), since the claim is about the flocks at T.  seed 103."""

LEADER_QUICK = replace(LEADER, N=6, size=4, runs=tuple(
    (lab, c, 4.0) for lab, c, _ in LEADER.runs))
LOCAL_QUICK = replace(LOCAL, N=6, size=4, save_every=80, runs=tuple(
    (lab, c, 4.0) for lab, c, _ in LOCAL.runs))
