"""Large radii: the local-feedback region "eventually covering any initial configuration".

Section 6 (discussion of fig:5): the theoretical region of Theorem
HaHaKimExtended grows with R, "eventually covering any initial configuration,
which is the case of the total information feedback".  This experiment sweeps
the grid of the largest N = 20 panel of figure 7 (R = 3) under three controls:
total feedback (R = infinity), and the symmetrised and true local mean
controls at ``R_cover``, the smallest radius (rounded up to ``R_step``) whose
theoretical bound ``theory.local_v0_max`` certifies every grid point.  Every run
is integrated to T without early decisions (the early rules include the
theorem itself, which is what is tested here), one sweep log per panel,
``data/<name>-<panel>.mcap``.  The runs of grid point (i, j) are
``SeedSequence(seed, spawn_key=(i, j))`` in every panel (same initial
conditions for every control).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import theory
from ...engine import kernels, logs
from ...engine.controls import Local, Total
from ...engine.sweep import SweepSpec, run_sweep
from ._common import log_meta, up_to_date


def covering_radius(X0: float, V0: float, N: int, gamma: float = 1.0, step: float = 0.5) -> float:
    """Smallest multiple of ``step`` with ``theory.local_v0_max(X0, N, R) >= V0``
    (the bound is non-decreasing and unbounded in R)."""
    hi = step
    while float(theory.local_v0_max(X0, N, hi, gamma)) < V0:
        hi *= 2.0
    lo = 0.0
    while hi - lo > step / 4:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if float(theory.local_v0_max(X0, N, mid, gamma)) < V0 else (lo, mid)
    return step * math.ceil(hi / step)


@dataclass(frozen=True)
class CoverConfig:
    """Grid ``X0_i = (i + 1) X0_max / n_X``, ``V0_j = (j + 1) V0_max / n_V`` (as the region maps)."""

    name: str
    N: int
    X0_max: float
    V0_max: float
    n_X: int = 10
    n_V: int = 10
    per_point: int = 5
    seed: int = 0
    gamma: float = 1.0
    dt: float = 0.05
    t_end: float = 100.0
    threshold: float = 1e-5
    R_step: float = 0.5

    def with_seed(self, seed: int) -> "CoverConfig":
        return replace(self, seed=seed)

    @property
    def R_cover(self) -> float:
        # the bound decreases in X0, so the corner (X0_max, V0_max) is the hardest point
        return covering_radius(self.X0_max, self.V0_max, self.N, self.gamma, self.R_step)

    def panels(self):
        """(panel name, control) for every panel."""
        R = self.R_cover
        return (("total", Total(gamma=self.gamma)),
                (f"symmetric-R{R:g}", Local(R=R, gamma=self.gamma, form="symmetric")),
                (f"mean-R{R:g}", Local(R=R, gamma=self.gamma, form="mean")))

    def spec(self, control) -> SweepSpec:
        X0 = np.linspace(self.X0_max / self.n_X, self.X0_max, self.n_X)
        V0 = np.linspace(self.V0_max / self.n_V, self.V0_max, self.n_V)
        return SweepSpec(control, N=self.N, X0=X0.tolist(), V0=V0.tolist(),
                         kernel=kernels.CuckerSmale(1.0), per_point=self.per_point, seed=self.seed,
                         dt=self.dt, t_end=self.t_end, threshold=self.threshold,
                         early_stop=False)


def paths(config: CoverConfig, data_dir: Path) -> list[Path]:
    return [Path(data_dir) / f"{config.name}-{p}.mcap" for p, _ in config.panels()]


def run(config: CoverConfig, data_dir: Path, *, force: bool = False) -> list[Path]:
    out = paths(config, data_dir)
    if not force and up_to_date(out, config):
        return out
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    for (panel, control), path in zip(config.panels(), out):
        spec = config.spec(control)
        frame = run_sweep(spec, progress=False)
        logs.write_sweep(str(path), frame, meta={"experiment": config.name, "panel": panel,
                                                 **log_meta(config), "sweep": spec.config()})
    return out


def load(config: CoverConfig, data_dir: Path) -> dict:
    """panel name -> sweep DataFrame."""
    return {p: logs.load_sweep(str(f)) for (p, _), f in zip(config.panels(), paths(config, data_dir))}


def describe_params(c: CoverConfig) -> str:
    return (f"N = {c.N}, grid {c.n_X} x {c.n_V} points over X0 <= {c.X0_max:g}, V0 <= "
            f"{c.V0_max:g}, {c.per_point} initial conditions per point, gamma = {c.gamma:g}, "
            f"dt = {c.dt:g}, T = {c.t_end:g} (no early decisions), R_cover = {c.R_cover:g}; "
            "panels: " + ", ".join(f"`{p}`" for p, _ in c.panels()) + ".")


COVER = CoverConfig(name="cover", N=20, X0_max=2.0, V0_max=6.0, seed=30)
"""Figure 7's largest panel (R = 3: X0 <= 2, V0 <= 6, N = 20) on a 10 x 10 grid with
5 runs per point (coarser than figure 7: the claim is that every point converges,
not a probability map).  T = 100: total feedback, and local feedback whose ball
holds the whole flock, decay at rate 2 gamma = 2, so V0 <= 6 is below 1e-5 by
t ~ 7; anything else left at T is a failure.  seed 30."""

QUICK = replace(COVER, N=5, n_X=2, n_V=2, per_point=2, t_end=20.0)
