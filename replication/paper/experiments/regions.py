"""Section 6, consensus regions under local feedback (figures 6, 7 and 8).

For each radius R, the empirical probability of consensus over an (X0, V0)
grid, 20 seeded initial conditions per point (paper), labelled by
``V(T) <= 1e-5`` (paper) with the proven early decisions of ``labels.py``.
One sweep log per panel: ``data/<name>-<form>-R<R>.mcap``.  A validation log
``data/<name>-validation.mcap`` re-runs, without early stopping, the runs of
the grid points whose probability is closest to 1/2 in each panel, and
records both labels.  For two agents each row also carries the exact
criterion (``theory.two_agent_consensus``) of its initial condition.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from .. import theory
from ...engine import kernels, logs
from ...engine.controls import Local
from ...engine.files import write_json
from ...engine.sweep import (SweepSpec, _load_checkpoint, clear_checkpoint, point_initial_conditions, probability_table, run_points, run_sweep)
from ._common import config_hash, log_meta, up_to_date

#: seed spawn-key prefixes (the convention of ``sweep.py``): panel k of radius
#: ``radii[k]`` draws with ``(PANEL, k)`` (both forms: paired comparisons), its
#: m-th inside-region sweep with ``(INSIDE, k, m)``
PANEL, INSIDE = 0, 1


@dataclass(frozen=True)
class RegionConfig:
    """Grid, radii and horizon of a region experiment (times in time units).

    ``X0_max``/``V0_max`` are per radius (same order as ``radii``): the grid is
    ``n_X`` by ``n_V`` points, linear from a small positive value to the max.
    The theoretical regions are thin (for N = 20 they lie below the first grid
    row), so each panel also gets points inside them: ``X0 = f X0_max`` for f in
    ``inside_X0`` and ``V0 = g V0_max(X0)`` for g in ``inside_V0``, with
    ``V0_max(X0) = theory.local_v0_max`` (eq. HaHaKimLarge, chi family; for two
    agents it is the exact worst-direction criterion).
    """

    name: str
    N: int
    radii: tuple
    X0_max: tuple
    V0_max: tuple
    forms: tuple = ("mean",)
    n_X: int = 20
    n_V: int = 20
    per_point: int = 20
    seed: int = 0
    gamma: float = 1.0
    dt: float = 0.05
    t_end: float = 2000.0
    threshold: float = 1e-5
    validation_points: int = 3
    inside_X0: tuple = (0.01, 0.05, 0.2, 0.5)
    inside_V0: tuple = (0.3, 0.6, 0.9)

    def with_seed(self, seed: int) -> "RegionConfig":
        return replace(self, seed=seed)

    def panels(self):
        """(form, R, SweepSpec) for every panel; seeds follow ``PANEL``."""
        out = []
        for form in self.forms:
            for k, R in enumerate(self.radii):
                X0 = np.linspace(self.X0_max[k] / self.n_X, self.X0_max[k], self.n_X)
                V0 = np.linspace(self.V0_max[k] / self.n_V, self.V0_max[k], self.n_V)
                spec = SweepSpec(Local(R=R, gamma=self.gamma, form=form), N=self.N,
                                 X0=X0.tolist(), V0=V0.tolist(), kernel=kernels.CuckerSmale(1.0),
                                 per_point=self.per_point, seed=self.seed,
                                 spawn_key=(PANEL, k),
                                 dt=self.dt, t_end=self.t_end, threshold=self.threshold)
                out.append((form, R, spec))
        return out


def panel_path(config: RegionConfig, data_dir: Path, form: str, R: float) -> Path:
    return Path(data_dir) / f"{config.name}-{form}-R{R:g}.mcap"


def validation_path(config: RegionConfig, data_dir: Path) -> Path:
    return Path(data_dir) / f"{config.name}-validation.mcap"


def inside_path(config: RegionConfig, data_dir: Path) -> Path:
    return Path(data_dir) / f"{config.name}-inside.mcap"


def paths(config: RegionConfig, data_dir: Path) -> list[Path]:
    return [panel_path(config, data_dir, f, R) for f, R, _ in config.panels()] + [
        validation_path(config, data_dir), inside_path(config, data_dir)]


def _inside(config: RegionConfig, form: str, R: float, spec: SweepSpec) -> pd.DataFrame:
    """Runs strictly inside the theoretical region of one panel (see RegionConfig)."""
    k = config.radii.index(R)
    frames = []
    for m, f in enumerate(config.inside_X0):
        X0 = f * config.X0_max[k]
        vmax = float(theory.local_v0_max(X0, config.N, R, config.gamma))
        sub = replace(spec, X0=[X0], V0=[g * vmax for g in config.inside_V0],
                      spawn_key=(INSIDE, k, m))
        frame = run_sweep(sub, progress=False)
        if config.N == 2:
            frame["exact"] = _exact_two_agent(sub, frame)
        frame.insert(0, "form", form)
        frame.insert(1, "R", float(R))
        frame["ix"] = m
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)


def _exact_two_agent(spec: SweepSpec, frame: pd.DataFrame) -> np.ndarray:
    """The exact two-agent criterion for every run's initial condition (same seeds)."""
    out = np.zeros(len(frame), bool)
    for (i, j), rows in frame.groupby(["ix", "iv"], sort=False).groups.items():
        x, v = point_initial_conditions(spec, i, j)
        ok = theory.two_agent_consensus(x[:, 0] - x[:, 1], v[:, 0] - v[:, 1], kernel_delta=1.0,
                                        R=spec.control.R, gamma=spec.control.gamma)
        out[np.asarray(list(rows))] = ok[frame.loc[list(rows), "rep"].to_numpy()]
    return out


def run(config: RegionConfig, data_dir: Path, *, force: bool = False,
        checkpoint_dir: Path | None = None, dask_address: str | None = None,
        progress: bool | None = None) -> list[Path]:
    """Run every panel (reusing current logs unless ``force``), then the validation
    re-runs.  A forced run that is interrupted keeps, in ``checkpoint_dir``, the list
    of panels it already rewrote, so running it again resumes instead of restarting."""
    out = paths(config, data_dir)
    if not force and up_to_date(out, config):
        return out
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    h = config_hash(config)
    record = Path(checkpoint_dir) / f"{config.name}-{h}-forced.json" if checkpoint_dir else None
    redone = set(_load_checkpoint(str(record)) or []) if force and record else set()
    validation, inside = [], []
    for form, R, spec in config.panels():
        inside.append(_inside(config, form, R, spec))
        path = panel_path(config, data_dir, form, R)
        current = up_to_date([path], config)
        if not current or (force and path.name not in redone):
            ckpt = str(checkpoint_dir) if checkpoint_dir else None
            frame = run_sweep(spec, checkpoint_dir=ckpt, dask_address=dask_address,
                              progress=progress)
            if config.N == 2:
                frame["exact"] = _exact_two_agent(spec, frame)
            logs.write_sweep(str(path), frame, meta={
                "experiment": config.name, "form": form, "R": R, **log_meta(config),
                "sweep": spec.config()})
            if ckpt:  # only now: the chunks outlive the log's rename
                clear_checkpoint(spec, ckpt)
            if force and record:
                redone.add(path.name)
                record.parent.mkdir(parents=True, exist_ok=True)
                write_json(str(record), sorted(redone))
        frame = logs.load_sweep(str(path))
        table = probability_table(frame)
        mixed = table[(table.p > 0) & (table.p < 1)]
        pick = mixed.iloc[np.argsort(np.abs(mixed.p.to_numpy() - 0.5), kind="stable")]
        pts = [(int(a), int(b)) for a, b in pick[["ix", "iv"]].to_numpy()[:config.validation_points]]
        if pts:
            plain = pd.DataFrame(run_points(replace(spec, early_stop=False), pts))
            early = frame.set_index(["ix", "iv", "rep"]).loc[
                list(map(tuple, plain[["ix", "iv", "rep"]].to_numpy()))]
            validation.append(pd.DataFrame({
                "form": form, "R": float(R), "ix": plain.ix, "iv": plain.iv, "rep": plain.rep,
                "X0": plain.X0, "V0": plain.V0, "V_T": plain.V_decided,
                "consensus_plain": plain.consensus,
                "consensus_early": early.consensus.to_numpy(),
                "reason_early": early.reason.to_numpy()}))
    cols = ["form", "R", "ix", "iv", "rep", "X0", "V0", "V_T", "consensus_plain",
            "consensus_early", "reason_early"]
    val = pd.concat(validation, ignore_index=True) if validation else pd.DataFrame(
        {c: pd.Series(dtype=t) for c, t in zip(cols, [str, float, int, int, int, float, float,
                                                       float, bool, bool, str])})
    logs.write_sweep(str(validation_path(config, data_dir)), val,
                     meta={"experiment": config.name, **log_meta(config)})
    logs.write_sweep(str(inside_path(config, data_dir)), pd.concat(inside, ignore_index=True),
                     meta={"experiment": config.name, **log_meta(config)})
    if record and record.exists():
        record.unlink()
    if checkpoint_dir:  # chunks of a run killed between a log's rename and their removal
        for _, _, spec in config.panels():
            clear_checkpoint(spec, str(checkpoint_dir))
    return out


@dataclass(frozen=True, eq=False)
class RegionData:
    """The recorded logs of one region experiment.

    ``panels``: ``(form, R) -> sweep DataFrame`` of the grid runs, in the order of
    ``RegionConfig.panels``; ``validation``: the plain-RK4 re-runs of the hardest
    grid points (``consensus_plain`` beside ``consensus_early``); ``inside``: the
    runs placed inside the theoretical regions, with ``form`` and ``R`` columns.
    """

    panels: dict
    validation: pd.DataFrame
    inside: pd.DataFrame

    def __post_init__(self):
        for key, frame in self.panels.items():
            if not (isinstance(key, tuple) and len(key) == 2 and isinstance(key[0], str)):
                raise ValueError(f"panels: keys must be (form, R) pairs, got {key!r}")
            if not isinstance(frame, pd.DataFrame):
                raise ValueError(f"panels[{key!r}] must be a DataFrame, got {type(frame).__name__}")
        for name in ("validation", "inside"):
            if not isinstance(getattr(self, name), pd.DataFrame):
                raise ValueError(f"{name} must be a DataFrame, "
                                 f"got {type(getattr(self, name)).__name__}")

    def with_panels(self, panels: dict) -> "RegionData":
        """The same validation and inside runs with other panel frames (same keys)."""
        if set(panels) != set(self.panels):
            raise ValueError(f"panels: keys must be {sorted(self.panels)}, got {sorted(panels)}")
        return replace(self, panels={key: panels[key] for key in self.panels})

    def panels_with_inside(self) -> dict:
        """``(form, R) ->`` the panel's grid runs followed by its runs inside the
        theoretical region (the rows of ``inside`` with that form and R)."""
        out = {}
        for (form, R), frame in self.panels.items():
            extra = self.inside[(self.inside.form == form) & (self.inside.R == float(R))] if len(
                self.inside) else self.inside
            out[form, R] = frame if not len(extra) else pd.concat(
                [frame, extra[frame.columns]], ignore_index=True)
        return out


def load(config: RegionConfig, data_dir: Path) -> RegionData:
    """The panels, validation re-runs and inside-region runs of ``config`` (:class:`RegionData`)."""
    return RegionData(
        panels={(f, R): logs.load_sweep(str(panel_path(config, data_dir, f, R)))
                for f, R, _ in config.panels()},
        validation=logs.load_sweep(str(validation_path(config, data_dir))),
        inside=logs.load_sweep(str(inside_path(config, data_dir))))


TWO = RegionConfig(
    name="regions2", N=2, radii=(0.0, 0.5, 1.0, 2.0),
    X0_max=(1.0, 1.0, 1.0, 2.0), V0_max=(1.5, 2.0, 2.5, 5.0), seed=10)
"""Figure 6.  Two agents, four radii.  The grid reaches past the exact worst-case
boundary (theory.two_agent_v0_max_worst; V0 = 0.62 at X0 -> 0 for R = 0, 3.2
for R = 2) so that both the sharp bound and the direction-averaged transition
are visible.  seed 10."""

MANY = RegionConfig(
    name="regions20", N=20, radii=(0.0, 0.5, 1.0, 1.5, 2.0, 3.0),
    X0_max=(1.0, 1.0, 1.0, 1.5, 2.0, 2.0), V0_max=(0.5, 0.8, 1.5, 2.0, 3.0, 6.0),
    forms=("mean", "symmetric"), seed=20)
"""Figure 7 (and 8).  N = 20, six radii, both local controllers (the true local
mean of the figures and the symmetrised one of Theorem HaHaKimExtended).
Grid maxima were chosen from a coarse pilot sweep (8 x 8 points, 8 runs each)
so that the empirical 80 % contour lies inside each panel, while the theoretical
boundary (theory.local_v0_max) stays visible near the origin.  seed 20."""

TWO_QUICK = replace(TWO, n_X=4, n_V=4, per_point=4, t_end=200.0, validation_points=1)
MANY_QUICK = replace(MANY, N=5, radii=(0.0, 1.0), X0_max=(1.0, 1.0), V0_max=(0.5, 1.0),
                     n_X=3, n_V=3, per_point=3, t_end=100.0, validation_points=1)
