"""Consensus regions at equal information (issue 23, figure 13): SDRE-local next to the
paper's local feedback, both forms, at the same sensing radius.

For each radius R in ``radii`` and each controller (``forms``: the local feedback's
"mean" and "symmetric" forms at the paper's gain 1, and "sdre", ``controls.SDRE(nu,
R)``) the empirical consensus probability over an (X0, V0) grid of figure 8's extent
for that radius (``regions.MANY``), ``per_point`` seeded initial conditions per point,
labelled by ``V(T) <= threshold``.  The three controllers of one radius draw the same
initial conditions (spawn key ``(0, k)`` for radius ``radii[k]``): paired comparisons.
One sweep log per panel: ``data/<name>-<form>-R<R>.mcap``.

Choices, and why:
* The grid is coarser than figure 8's (``n_X x n_V = 12 x 12`` points, 10 runs each,
  against 20 x 20 x 20): an SDRE-local step costs one eigendecomposition per distinct
  ball, hundreds of times a local-feedback step, and the map must fit the budget of
  `make data` on 2 cores.
* The horizon is T = 10 for every controller (figure 8: 2000), the horizon of the
  ensembles of ``fair`` and of figure 11.  The early labels of ``labels.py`` are proofs
  and apply to the local feedbacks as declared; SDRE-local declares nothing
  (``check_guarantees`` has nothing to confirm), so all its runs go to the horizon, at
  0.1 to 0.4 ms of CPU per step at N = 20 (an eigendecomposition per distinct ball and
  stage): T = 2000 would cost hours, T = 10 fits the budget of `make data` on 2 cores.
  The same T for all three keeps the comparison fair in one sense, every label answers
  "V(10) <= 1e-5", but it also rewards speed: a run that merges slowly counts as no
  consensus, and SDRE-local pulls an isolated ball at gain 2, the local feedback at 1.
  So these maps are consensus-within-10 regions, smaller than figure 8's for the local
  feedbacks, and the verdict is about them.
* nu = 1/4, figure 11's price: SDRE-local then pulls an agent whose ball holds no
  interaction at gain 1/sqrt(nu) = 2 (issue 23), the local feedbacks at gain 1.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ...engine import controls as C, kernels, labels, logs
from ...engine.sweep import SweepSpec, clear_checkpoint, run_sweep
from ._common import log_meta, up_to_date
from .regions import MANY, RegionData


@dataclass(frozen=True)
class FairRegionConfig:
    """Grid, radii, controllers and horizon of figure 13 (times in time units)."""

    name: str = "fair_regions"
    N: int = 20
    radii: tuple = (0.5, 1.0, 2.0)
    forms: tuple = ("mean", "symmetric", "sdre")
    n_X: int = 12
    n_V: int = 12
    per_point: int = 10
    seed: int = 13
    gamma: float = 1.0
    nu: float = 0.25
    dt: float = 0.05
    t_end: float = 10.0
    threshold: float = 1e-5

    def with_seed(self, seed: int) -> "FairRegionConfig":
        return replace(self, seed=seed)

    def extent(self, R: float) -> tuple:
        """(X0 max, V0 max) of figure 8's grid at radius R."""
        k = MANY.radii.index(R)
        return MANY.X0_max[k], MANY.V0_max[k]

    def control(self, form: str, R: float):
        if form == "sdre":
            return C.SDRE(nu=self.nu, R=R)
        return C.Local(R=R, gamma=self.gamma, form=form)

    def panels(self):
        """(form, R, SweepSpec) for every panel; radius k draws with spawn key (0, k)."""
        out = []
        for k, R in enumerate(self.radii):
            X0_max, V0_max = self.extent(R)
            X0 = np.linspace(X0_max / self.n_X, X0_max, self.n_X)
            V0 = np.linspace(V0_max / self.n_V, V0_max, self.n_V)
            for form in self.forms:
                control = self.control(form, R)
                # a control that declares nothing is integrated to T (no warning)
                early = bool(labels.early_rules(control, kernels.CuckerSmale(1.0)))
                out.append((form, R, SweepSpec(
                    control, N=self.N, early_stop=early, X0=X0.tolist(), V0=V0.tolist(),
                    kernel=kernels.CuckerSmale(1.0), per_point=self.per_point,
                    seed=self.seed, spawn_key=(0, k), dt=self.dt, t_end=self.t_end,
                    threshold=self.threshold)))
        return out


def panel_path(c: FairRegionConfig, data_dir: Path, form: str, R: float) -> Path:
    return Path(data_dir) / f"{c.name}-{form}-R{R:g}.mcap"


def paths(c: FairRegionConfig, data_dir: Path) -> list[Path]:
    return [panel_path(c, data_dir, f, R) for f, R, _ in c.panels()]


def run(c: FairRegionConfig, data_dir: Path, *, force: bool = False,
        checkpoint_dir: Path | None = None, dask_address: str | None = None,
        progress: bool | None = None) -> list[Path]:
    """Run every panel whose log is not current (all of them if ``force``)."""
    out = paths(c, data_dir)
    if not force and up_to_date(out, c):
        return out
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    ckpt = str(checkpoint_dir) if checkpoint_dir else None
    for form, R, spec in c.panels():
        path = panel_path(c, data_dir, form, R)
        if not force and up_to_date([path], c):
            continue
        frame = run_sweep(spec, checkpoint_dir=ckpt, dask_address=dask_address,
                          progress=progress)
        logs.write_sweep(str(path), frame, meta={"experiment": c.name, "form": form, "R": R,
                                                 **log_meta(c), "sweep": spec.config()})
        if ckpt:  # only now: the chunks outlive the log's rename
            clear_checkpoint(spec, ckpt)
    return out


def load(c: FairRegionConfig, data_dir: Path) -> RegionData:
    """The panels of ``c`` (``RegionData`` without validation or inside-region runs)."""
    import pandas as pd
    return RegionData(panels={(f, R): logs.load_sweep(str(panel_path(c, data_dir, f, R)))
                              for f, R, _ in c.panels()},
                      validation=pd.DataFrame(), inside=pd.DataFrame())


def describe_params(c: FairRegionConfig) -> str:
    """One line for the report."""
    ext = ", ".join(f"R = {R:g}: X0 <= {c.extent(R)[0]:g}, V0 <= {c.extent(R)[1]:g}"
                    for R in c.radii)
    return (f"N = {c.N}, controllers {', '.join(c.forms)} (local gain {c.gamma:g}, SDRE nu = "
            f"{c.nu:g}), grid {c.n_X} x {c.n_V} points ({ext}), {c.per_point} initial "
            f"conditions per point, seed = {c.seed}, dt = {c.dt:g}, T = {c.t_end:g}, "
            f"threshold V(T) <= {c.threshold:g}.")


CONFIG = FairRegionConfig()
QUICK = replace(CONFIG, N=5, radii=(1.0,), n_X=3, n_V=3, per_point=2, t_end=5.0)
