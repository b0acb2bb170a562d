"""Beyond the paper: how the consensus boundaries grow with N (figure 10, issue 9).

At fixed ``X0`` the certified boundary (Theorem thm:hhk, ``theory.hhk_v0_max``)
and the worst-case cluster bound (``clusters.cluster_bound``) are closed forms
in N, drawn by the figure for N = 2 .. 1000.  This experiment records the third
boundary, the one random sampling sees: for every N of ``Ns`` an uncontrolled
sweep (paper's sampling: uniform in [-1, 1], rescaled to (X0, V0); label
``V(T) <= 1e-5`` at T = 2000 with the proven early decisions of ``labels.py``)
over a geometric V0 grid, ``per_point`` runs per point.  The sweep seed of each
N is drawn from ``SeedSequence(seed, spawn_key=(N,))``.  One log,
``data/growth.mcap``, rows of ``sweep.run_sweep`` plus a column ``N``.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ...engine import kernels, logs, portable
from ...engine.controls import Uncontrolled
from ...engine.sweep import SweepSpec, probability_table, run_sweep
from ._common import log_meta, up_to_date


@dataclass(frozen=True)
class GrowthConfig:
    """``V0`` grid: ``n_V`` values geometric from ``V0_min`` to ``V0_max`` (velocity^2)."""

    name: str = "growth"
    Ns: tuple = (2, 5, 10, 20, 50, 100)
    X0: tuple = (0.1, 0.5)
    V0_min: float = 0.02
    V0_max: float = 1.28
    n_V: int = 10
    per_point: int = 8
    dt: float = 0.05
    t_end: float = 2000.0
    threshold: float = 1e-5
    seed: int = 100

    def with_seed(self, seed: int) -> "GrowthConfig":
        return replace(self, seed=seed)

    def spec(self, N: int) -> SweepSpec:
        seed = int(np.random.SeedSequence(self.seed, spawn_key=(N,)).generate_state(1)[0])
        return SweepSpec(Uncontrolled(), N=N, X0=list(self.X0),
                         V0=portable.geomspace(self.V0_min, self.V0_max, self.n_V).tolist(),
                         kernel=kernels.CuckerSmale(1.0), per_point=self.per_point, seed=seed,
                         dt=self.dt, t_end=self.t_end, threshold=self.threshold)


def paths(config: GrowthConfig, data_dir: Path) -> list[Path]:
    return [Path(data_dir) / f"{config.name}.mcap"]


def run(config: GrowthConfig, data_dir: Path, *, force: bool = False,
        progress=None) -> list[Path]:
    out = paths(config, data_dir)
    if not force and up_to_date(out, config):
        return out
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    frames = []
    for N in config.Ns:
        frame = run_sweep(config.spec(N), progress=progress)
        frame.insert(0, "N", N)
        frames.append(frame)
    logs.write_sweep(str(out[0]), pd.concat(frames, ignore_index=True),
                     meta={"experiment": config.name, **log_meta(config)})
    return out


def load(config: GrowthConfig, data_dir: Path) -> pd.DataFrame:
    return logs.load_sweep(str(paths(config, data_dir)[0]))


def boundaries(frame: pd.DataFrame, level: float) -> pd.DataFrame:
    """Per (N, X0): the largest grid V0 below which every point has ``p >= level``.

    The first grid point with ``p < level`` ends the region; the boundary is the
    grid value before it (``nan`` if the first point already fails, the last
    grid value if none fails: a lower bound).  Columns N, X0, V0, censored.
    """
    rows = []
    for (N, X0), sub in frame.groupby(["N", "X0"], sort=True):
        t = probability_table(sub).sort_values("V0")
        bad = np.flatnonzero(t.p.to_numpy() < level)
        V = t.V0.to_numpy()
        if bad.size == 0:
            rows.append({"N": N, "X0": X0, "V0": float(V[-1]), "censored": True})
        else:
            rows.append({"N": N, "X0": X0, "V0": float(V[bad[0] - 1]) if bad[0] else np.nan,
                         "censored": False})
    return pd.DataFrame(rows)


CONFIG = GrowthConfig()
QUICK = replace(CONFIG, Ns=(2, 5), n_V=3, per_point=2, t_end=100.0)
