"""Consensus regions at equal information and matched effort (issues 23 and 28, figure
13): SDRE-local next to the paper's local feedback, both forms, at the same sensing
radius, with the local feedback at three gains.

For each radius R in ``radii``, each horizon T in ``t_ends`` and each controller the
empirical consensus probability over an (X0, V0) grid of figure 8's extent for that
radius (``regions.MANY``), ``per_point`` seeded initial conditions per point, labelled
by ``V(T) <= threshold``.  The controllers: SDRE-local, ``controls.SDRE(nu, R)``, and
the local feedback ``controls.Local(R, gamma, form)`` of each form in ``local_forms``
at each gain kind of ``gains``:

* ``"paper"``: the paper's gain ``gamma`` = 1 (context: SDRE-local pulls harder);
* ``"tuned"``: the cost-optimal gain gamma*(R) of that form and radius, recorded by
  experiment ``fair`` in ``data/fair-tuning.mcap`` (the row ``chosen`` of the cohort
  N = ``tuning_N``: the gain minimising the median J of its tuning ensemble, another
  seed than these maps).  The config holds ``fair``'s config (``tuning``), so the
  numbers key of these maps follows every input of the tuned gains, and the
  experiment runs after ``fair`` (``Experiment.after``);
* ``"pull"``: 1/sqrt(nu), the gain at which SDRE-local pulls an agent whose ball holds
  no interaction (S = sqrt(L^2 + Pi/nu) - L with L = 0: ``engine/sdre.py``).

Beside them, as context, the feedback learned from centralised SDRE (experiment
``learned``, ``controls.PairwiseLocal`` at its fitted gain 1; read from
``data/learned.mcap``, so the experiment also runs after ``learned``).

The verdict of figure 13 compares SDRE-local with the matched gains (tuned, pull);
the paper's gain is context.  Every controller of one radius draws the same initial
conditions at every horizon (spawn key ``(0, k)`` for radius ``radii[k]``): paired
comparisons.  One sweep log per panel, ``data/<name>-<form>-<gain>-R<R>-T<T>.mcap``
(``data/<name>-sdre-R<R>-T<T>.mcap`` for SDRE-local, ``-learned-`` for the learned
feedback), with the gain each run used in its ``gain`` column.

Choices, and why:
* The grid is coarser than figure 8's (``n_X x n_V = 12 x 12`` points, 10 runs each,
  against 20 x 20 x 20), the same for all 24 panels of a horizon: an SDRE-local step
  costs a Chebyshev evaluation of its gain per distinct ball (``engine/sdre_chebyshev.py``),
  some 40 times a local-feedback step at N = 20, and the maps must fit the budget of
  `make data` on 2 cores.  These maps are a
  subset of figure 8's plane for that reason only.
* Two horizons, ``t_ends = (10, 50)``.  T = 10 is the horizon of the ensembles of
  ``fair`` and of figure 11; it rewards speed (a run that merges slowly counts as no
  consensus, and the gains differ in speed), so the maps are consensus-within-T
  regions, smaller than figure 8's (T = 2000) for the local feedbacks.  T = 50 asks
  whether each verdict survives when slow consensus counts.  The early labels of
  ``labels.py`` are proofs and apply to each control as it declares; SDRE-local's
  only one ("inside every ball": centralised once the flock fits in every ball) fires
  on few of these runs, whose flocks merge through chains of overlapping balls, so
  most of its runs are integrated to T.  T = 2000 for SDRE-local would cost hours.
* nu = 1/4, figure 11's price: the pull gain is then 2.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ...engine import controls as C, kernels, labels, logs
from ...engine.sweep import SweepSpec, clear_checkpoint, run_sweep
from . import fair, learned as _learned
from ._common import log_meta, require_current, up_to_date
from .regions import MANY

SDRE, LEARNED = "sdre", "learned"
PAPER, TUNED, PULL = "paper", "tuned", "pull"
GAIN_KINDS = (PAPER, TUNED, PULL)


@dataclass(frozen=True)
class FairRegionConfig:
    """Grid, radii, controllers and horizons of figure 13 (times in time units, gains in
    1/time); ``tuning``: the config of experiment ``fair`` whose recorded gain searches
    give gamma*(R) (cohort N = ``tuning_N``)."""

    name: str = "fair_regions"
    N: int = 20
    radii: tuple = (0.5, 1.0, 2.0)
    local_forms: tuple = ("mean", "symmetric")
    gains: tuple = GAIN_KINDS
    n_X: int = 12
    n_V: int = 12
    per_point: int = 10
    seed: int = 13
    gamma: float = 1.0
    nu: float = 0.25
    dt: float = 0.05
    t_ends: tuple = (10.0, 50.0)
    threshold: float = 1e-5
    tuning: fair.FairConfig = fair.CONFIG
    tuning_N: int = 20
    learned: _learned.LearnedConfig = _learned.CONFIG

    def __post_init__(self):
        unknown = [g for g in self.gains if g not in GAIN_KINDS]
        if unknown or not self.gains:
            raise ValueError(f"gains must be a non-empty tuple of {GAIN_KINDS}, got "
                             f"{self.gains!r}")
        if not self.t_ends or any(not (float(t) > 0) for t in self.t_ends):
            raise ValueError(f"t_ends must be a non-empty tuple of positive horizons, got "
                             f"{self.t_ends!r}")
        if self.tuning_N not in [k.N for k in self.tuning.cohorts]:
            raise ValueError(f"tuning_N must be the N of a cohort of the tuning config "
                             f"({[k.N for k in self.tuning.cohorts]}), got {self.tuning_N!r}")

    def with_seed(self, seed: int) -> "FairRegionConfig":
        # the gains of a seeded run are those tuned by experiment fair at that seed
        return replace(self, seed=seed, tuning=self.tuning.with_seed(seed))

    def extent(self, R: float) -> tuple:
        """(X0 max, V0 max) of figure 8's grid at radius R."""
        k = MANY.radii.index(R)
        return MANY.X0_max[k], MANY.V0_max[k]

    def pull(self) -> float:
        """SDRE-local's pull on an agent alone in its ball, 1/sqrt(nu) (1/time)."""
        return 1.0 / math.sqrt(self.nu)

    def keys(self) -> list:
        """(form, gain kind, R, T) of every panel, in recording order (kind "" for SDRE-local
        and the learned feedback)."""
        return [(form, kind, R, T) for T in self.t_ends for R in self.radii
                for form, kind in [(f, g) for f in self.local_forms for g in self.gains]
                + [(SDRE, ""), (LEARNED, "")]]

    def tuned_gains(self, data_dir: Path) -> dict:
        """{(form, R): gamma*} read from the recorded gain searches of experiment ``fair``
        (``data/<fair>-tuning.mcap``); FileNotFoundError if they are missing or not
        current for ``tuning``."""
        rows = fair.recorded(self.tuning, data_dir, 1, self.name)
        out = {}
        for form in self.local_forms:
            for R in self.radii:
                hit = rows[(rows.N == self.tuning_N) & (rows.family == f"local_{form}")
                           & (rows.R == R) & rows.chosen.astype(bool)]
                if len(hit) != 1:
                    raise ValueError(f"{self.tuning.name}: {len(hit)} chosen gains for "
                                     f"local_{form}, R = {R:g}, N = {self.tuning_N} (want "
                                     f"exactly 1)")
                out[form, R] = float(hit.gain.iloc[0])
        return out

    def gain(self, kind: str, form: str, R: float, tuned: dict) -> float:
        """The gain of kind ``kind`` for the local feedback of ``form`` at radius R."""
        if kind == TUNED:
            return tuned[form, R]
        return self.gamma if kind == PAPER else self.pull()

    def recorded(self, data_dir: Path) -> dict:
        """What the panels read from other experiments' logs in ``data_dir``: the gains
        gamma* of :meth:`tuned_gains`, and the learned feedback of each radius under the
        key (``LEARNED``, R), at its fitted gain 1 (experiment ``learned``)."""
        gains = self.tuned_gains(data_dir)
        require_current(_learned.paths(self.learned, data_dir)[0], self.learned, self.name)
        table = _learned.load(self.learned, data_dir)
        return {**gains, **{(LEARNED, R): _learned.from_table(table, R) for R in self.radii}}

    def control(self, form: str, kind: str, R: float, tuned: dict):
        """The controller of a panel; ``tuned`` from :meth:`recorded`."""
        if form == SDRE:
            return C.SDRE(nu=self.nu, R=R)
        if form == LEARNED:
            return tuned[LEARNED, R]
        return C.Local(R=R, gamma=self.gain(kind, form, R, tuned), form=form)

    def panels(self, tuned: dict):
        """((form, gain kind, R, T), SweepSpec) for every panel, with ``tuned`` the inputs
        of :meth:`FairRegionConfig.recorded`; radius k draws with spawn key (0, k) at
        every T."""
        out = []
        for form, kind, R, T in self.keys():
            k = self.radii.index(R)
            X0_max, V0_max = self.extent(R)
            X0 = np.linspace(X0_max / self.n_X, X0_max, self.n_X)
            V0 = np.linspace(V0_max / self.n_V, V0_max, self.n_V)
            control = self.control(form, kind, R, tuned)
            # a control that declares nothing is integrated to T (no warning)
            early = bool(labels.early_rules(control, kernels.CuckerSmale(1.0)))
            out.append(((form, kind, R, T), SweepSpec(
                control, N=self.N, early_stop=early, X0=X0.tolist(), V0=V0.tolist(),
                kernel=kernels.CuckerSmale(1.0), per_point=self.per_point, seed=self.seed,
                spawn_key=(0, k), dt=self.dt, t_end=float(T), threshold=self.threshold)))
        return out


def panel_path(c: FairRegionConfig, data_dir: Path, form: str, kind: str, R: float,
               T: float) -> Path:
    gain = f"-{kind}" if kind else ""
    return Path(data_dir) / f"{c.name}-{form}{gain}-R{R:g}-T{T:g}.mcap"


def paths(c: FairRegionConfig, data_dir: Path) -> list[Path]:
    return [panel_path(c, data_dir, *key) for key in c.keys()]


def run(c: FairRegionConfig, data_dir: Path, *, force: bool = False,
        checkpoint_dir: Path | None = None, dask_address: str | None = None,
        progress: bool | None = None) -> list[Path]:
    """Run every panel whose log is not current (all of them if ``force``)."""
    out = paths(c, data_dir)
    if not force and up_to_date(out, c):
        return out
    tuned = c.recorded(data_dir)
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    ckpt = str(checkpoint_dir) if checkpoint_dir else None
    for key, spec in c.panels(tuned):
        path = panel_path(c, data_dir, *key)
        if not force and up_to_date([path], c):
            continue
        frame = run_sweep(spec, checkpoint_dir=ckpt, dask_address=dask_address,
                          progress=progress)
        form, kind, R, T = key
        gain = _gain(c, key, tuned)
        frame["gain"] = gain
        logs.write_sweep(str(path), frame, meta={
            "experiment": c.name, "form": form, "gain_kind": kind, "gain": gain, "R": R,
            "t_end": T, **log_meta(c), "sweep": spec.config()})
        if ckpt:  # only now: the chunks outlive the log's rename
            clear_checkpoint(spec, ckpt)
    return out


def sweep_panels(c: FairRegionConfig, data_dir: Path) -> list:
    """``(path, spec, extra columns)`` of every panel, for ``verify.panels_sample`` (the
    tuned gains read from ``fair``'s recorded tuning log in ``data_dir``)."""
    tuned = c.recorded(data_dir)
    return [(panel_path(c, data_dir, *key), spec, {"gain": _gain(c, key, tuned)})
            for key, spec in c.panels(tuned)]


def _gain(c: FairRegionConfig, key: tuple, tuned: dict) -> float:
    """The gain column of a panel: the local feedback's gain, the learned feedback's
    (its fitted 1), NaN for SDRE-local."""
    form, kind, R, _ = key
    if form == SDRE:
        return math.nan
    return tuned[LEARNED, R].gain if form == LEARNED else c.gain(kind, form, R, tuned)


@dataclass(frozen=True)
class FairRegionData:
    """``panels``: (form, gain kind, R, T) -> sweep frame (kind "" for SDRE-local; the
    gain a local panel ran at is its ``gain`` column)."""

    panels: dict

    def gain(self, form: str, kind: str, R: float, T: float) -> float:
        return float(self.panels[form, kind, R, T].gain.iloc[0])


def load(c: FairRegionConfig, data_dir: Path) -> FairRegionData:
    """The panels of ``c``."""
    return FairRegionData({key: logs.load_sweep(str(panel_path(c, data_dir, *key)))
                           for key in c.keys()})


def describe_params(c: FairRegionConfig) -> str:
    """One line for the report."""
    ext = ", ".join(f"R = {R:g}: X0 <= {c.extent(R)[0]:g}, V0 <= {c.extent(R)[1]:g}"
                    for R in c.radii)
    return (f"N = {c.N}, SDRE-local (nu = {c.nu:g}) against the local feedback "
            f"({', '.join(c.local_forms)}) at gains {', '.join(c.gains)} (paper: "
            f"{c.gamma:g}; tuned: gamma*(R) of experiment `{c.tuning.name}`, cohort N = "
            f"{c.tuning_N}; pull: 1/sqrt(nu) = {c.pull():g}), grid {c.n_X} x {c.n_V} points "
            f"({ext}), {c.per_point} initial conditions per point, seed = {c.seed}, dt = "
            f"{c.dt:g}, T = {', '.join(f'{t:g}' for t in c.t_ends)}, threshold V(T) <= "
            f"{c.threshold:g}.")


CONFIG = FairRegionConfig()
QUICK = replace(CONFIG, N=6, radii=(1.0,), n_X=3, n_V=3, per_point=2, t_ends=(2.0, 5.0),
                tuning=fair.QUICK, tuning_N=6, learned=_learned.QUICK)
