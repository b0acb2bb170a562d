"""Cost-consensus fronts at equal information (issue 28, figure 14): every decentralised
family over its own parameter, no choice of gain.

On the members of experiment ``fair``'s cohort N = ``N`` (``fair``'s recipe and seed,
drawn by the same code, ``optimal.members``), at each radius R in ``radii``, each
*family* of ``families`` runs at each value of its parameter; every run gives one row
(``J``, ``V_T``, ...) as a row of ``fair``.  A family's point at one value is its
consensus share (``V(T) <= fair.threshold``) and median J over the members it ran on;
its front is the curve of those points over the parameter.  J is always ``fair``'s
cost, ``int_0^T [V + nu (1/N) sum |u_i|^2] dt`` at ``fair.nu`` = 1/4, whatever price
the family was designed with.

The families (``FAMILIES``; role ``rival``: the paper's local feedback, ``optimal``: a
control from an optimality principle, ``learned``: a feedback learned from the optimum):

* ``local_mean``, ``local_symmetric``: ``controls.Local(R, gain, form)`` at 11 gains
  log-spaced in [0.25, 8] (``portable.geomspace``, the same bits on every CPU);
* ``sdre_local``: ``controls.SDRE(nu, R)`` at 6 prices nu = 16, 4, 1, 1/4, 1/16, 1/64,
  so its pull on an agent alone in its ball, 1/sqrt(nu), runs over 0.25, 0.5, ..., 8,
  the range of the local gains;
* ``mpc_local``: ``fair``'s decentralised receding horizon (tau = ``fair.tau_local``,
  ``fair.mpc_iterations`` iterations per decision) at horizons H = 1 and 2, on
  ``fair``'s documented subset ``mpc_local_members`` (8 of the 100 members, the first 4
  of each half): 3 to 7 s of CPU per member, radius and horizon, too much for the
  budget of `make data` on all members.  At the horizon ``fair`` ran (H = 2) the rows
  are copied from ``data/fair.mcap`` (same controller, same members: the same bits),
  so only H = 1 is computed here; the experiment therefore runs after ``fair``;
* ``learned``: the feedback learned from centralised SDRE (experiment ``learned``,
  ``controls.PairwiseLocal``; fitted on members of its own seed, never these) at the
  11 gains of the local feedbacks, read from ``data/learned.mcap`` (so the experiment
  also runs after ``learned``; the config holds ``learned``'s, so the numbers key of
  these logs follows it).

Adding a family is one line of ``FAMILIES``: ``Family(name, role, parameter, values,
make)`` with ``make(fronts_config, R, value, data_dir)`` (``data_dir``: the folder
of the run, which holds the logs of ``fair`` and ``learned``) returning a ``Control`` (run as one
compiled batch on all members) or an ``mpc.RecedingHorizon`` (one member per process,
on the members of ``subset``, a field of ``fair.Cohort``).

One sweep log, ``data/<name>.mcap``: one row per (R, family, value, member) with
``role``, ``parameter``, ``value`` and ``source`` (``fronts``, or ``fair`` for copied
rows).
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from ...engine import controls as C, logs, mpc as _mpc, portable
from ...engine.ensemble import map_members
from . import fair, learned
from ._common import log_meta, require_current, up_to_date

RIVAL, OPTIMAL, LEARNED = "rival", "optimal", "learned"
ROLES = (RIVAL, OPTIMAL, LEARNED)


@dataclass(frozen=True)
class Family:
    """One front: ``make(fair_config, R, value)`` is the controller of radius R at the
    parameter ``value``; ``role`` one of ``ROLES``; ``subset``: the field of
    ``fair.Cohort`` naming how many members it runs on ("" = every member)."""

    name: str
    role: str
    parameter: str
    values: tuple
    make: Callable
    subset: str = ""

    def __post_init__(self):
        if self.role not in ROLES:
            raise ValueError(f"role must be one of {ROLES}, got {self.role!r}")
        values = tuple(float(v) for v in self.values)
        if not values or any(not v > 0 for v in values) or len(set(values)) != len(values):
            raise ValueError(f"values of family {self.name!r} must be distinct positive "
                             f"numbers, got {self.values!r}")
        object.__setattr__(self, "values", values)
        counts = [f.name for f in fields(fair.Cohort) if f.name.endswith("_members")]
        if self.subset and self.subset not in counts:
            raise ValueError(f"subset must be '' or one of {counts}, got {self.subset!r}")

    def describe(self) -> dict:
        return {"name": self.name, "role": self.role, "parameter": self.parameter,
                "values": list(self.values), "subset": self.subset,
                "make": f"{self.make.__module__}:{self.make.__qualname__}"}


def local_mean(c, R, gain, data_dir):
    return C.Local(R=R, gamma=gain, form="mean")


def local_symmetric(c, R, gain, data_dir):
    return C.Local(R=R, gamma=gain, form="symmetric")


def sdre_local(c, R, nu, data_dir):
    return C.SDRE(nu=nu, R=R)


def mpc_local(c, R, H, data_dir):
    """``fair``'s decentralised receding horizon of radius R, at horizon H."""
    (ctl,) = [ctl for family, _, Rk, ctl in c.fair.receding()
              if family == "mpc_local" and Rk == R]
    return replace(ctl, H=H)


def learned_local(c, R, gain, data_dir):
    """The feedback learned from centralised SDRE (``learned``), from its log in
    ``data_dir``."""
    require_current(learned.paths(c.learned, data_dir)[0], c.learned, c.name)
    return learned.from_table(learned.load(c.learned, data_dir), R, gain)


#: 11 local gains in [0.25, 8] (1/time), ratio sqrt(2)
GAINS = tuple(float(g) for g in portable.geomspace(0.25, 8.0, 11))
#: SDRE prices with isolated-ball pulls 1/sqrt(nu) = 0.25, 0.5, ..., 8
PRICES = (16.0, 4.0, 1.0, 0.25, 0.0625, 0.015625)

FAMILIES = (
    Family("local_mean", RIVAL, "gain", GAINS, local_mean),
    Family("local_symmetric", RIVAL, "gain", GAINS, local_symmetric),
    Family("sdre_local", OPTIMAL, "nu", PRICES, sdre_local),
    Family("mpc_local", OPTIMAL, "H", (1.0, 2.0), mpc_local, subset="mpc_local_members"),
    Family("learned", LEARNED, "gain", GAINS, learned_local),
)


@dataclass(frozen=True)
class FrontsConfig:
    """``fair``: the config whose cohort N = ``N`` gives the members, the horizon, dt,
    the cost and the receding-horizon settings; ``radii`` among its radii."""

    name: str = "fronts"
    fair: fair.FairConfig = fair.CONFIG
    learned: learned.LearnedConfig = learned.CONFIG
    N: int = 20
    radii: tuple = (0.5, 1.0, 2.0)
    families: tuple = FAMILIES

    def __post_init__(self):
        if self.N not in [k.N for k in self.fair.cohorts]:
            raise ValueError(f"N must be the N of a cohort of the fair config "
                             f"({[k.N for k in self.fair.cohorts]}), got {self.N!r}")
        if not self.radii or not set(self.radii) <= set(self.fair.radii):
            raise ValueError(f"radii must be among the fair radii {self.fair.radii}, got "
                             f"{self.radii!r}")
        names = [f.name for f in self.families]
        if not names or len(set(names)) != len(names) or \
                any(not isinstance(f, Family) for f in self.families):
            raise ValueError(f"families must be Family objects with distinct names, got "
                             f"{names!r}")

    def with_seed(self, seed: int) -> "FrontsConfig":
        # the members of a seeded run are fair's at that seed
        return replace(self, fair=self.fair.with_seed(seed))

    def cohort(self) -> fair.Cohort:
        return next(k for k in self.fair.cohorts if k.N == self.N)


def paths(c: FrontsConfig, data_dir: Path) -> list[Path]:
    return [Path(data_dir) / f"{c.name}.mcap"]


def _recorded_receding(c: FrontsConfig, data_dir: Path) -> pd.DataFrame:
    """``fair``'s recorded decentralised receding-horizon rows of cohort N."""
    runs = fair.recorded(c.fair, data_dir, 0, c.name)
    return runs[(runs.N == c.N) & (runs.family == "mpc_local")]


def _copied(c, recorded, R, controller, sub):
    """The rows ``fair`` recorded for ``controller`` on members ``sub``, or None."""
    if controller not in [ctl for family, _, Rk, ctl in c.fair.receding()
                          if family == "mpc_local" and Rk == R]:
        return None
    rows = recorded[(recorded.R == R) & recorded.member.isin(sub)].sort_values("member")
    return rows if list(rows.member) == list(sub) else None


def _family_rows(c, family, x0, v0, recorded, data_dir, dask_address, progress, members=None):
    cohort = c.cohort()
    sub = cohort.subset(getattr(cohort, family.subset)) if family.subset \
        else np.arange(cohort.size)
    if members is not None:   # verify's sample: a member's rows are its own
        sub = sub[np.isin(sub, members)]
    rows = []
    if not sub.size:
        return rows
    for R in c.radii:
        for value in family.values:
            ctl = family.make(c, R, value, data_dir)
            base = {"role": family.role, "parameter": family.parameter, "value": value}
            if isinstance(ctl, _mpc.RecedingHorizon):
                copied = _copied(c, recorded(), R, ctl, sub)
                if copied is not None:
                    rows += [{**fair._row(c.fair, cohort, family.name, fair.LOCAL, R, "",
                                          value, int(r.member), [r.V_T], r.JV, r.u2),
                              "t_consensus": float(r.t_consensus), **base, "source": "fair"}
                             for r in copied.itertuples()]
                    continue
                out = map_members(fair._mpc_member,
                                  [(ctl, x0[b], v0[b], c.fair.t_end) for b in sub],
                                  dask_address=dask_address, progress=progress,
                                  desc=f"{family.name} R={R:g} H={value:g}")
            else:
                V, JV, u2 = fair._feedback_runs(c.fair, ctl, x0[sub], v0[sub])
                out = zip(V, JV, u2)
            rows += [{**fair._row(c.fair, cohort, family.name, fair.LOCAL, R, "", value, b,
                                  *res), **base, "source": c.name}
                     for b, res in zip(sub, out)]
    return rows


def run(c: FrontsConfig, data_dir: Path, *, force: bool = False,
        dask_address: str | None = None, progress: bool | None = None) -> list[Path]:
    """Every family at every value and radius (unless the log is current); one log."""
    out = paths(c, data_dir)
    if not force and up_to_date(out, c):
        return out
    frame = _frame(c, data_dir, dask_address, progress)
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    logs.write_sweep(str(out[0]), frame, meta={"experiment": c.name, **log_meta(c)})
    return out


def _frame(c, data_dir, dask_address=None, progress=None, members=None) -> pd.DataFrame:
    """The log's table: every family at every value and radius, on every member or on
    ``members`` alone (:func:`recompute`)."""
    x0, v0, X0, V0, inside = fair._members(c.cohort())
    cache = {}

    def recorded():
        if "rows" not in cache:
            cache["rows"] = _recorded_receding(c, data_dir)
        return cache["rows"]

    rows = []
    for family in c.families:
        rows += _family_rows(c, family, x0, v0, recorded, data_dir, dask_address, progress,
                             members)
    frame = pd.DataFrame(rows).drop(columns=["gain", "gain_kind", "strategy", "info"])
    b = frame.member.to_numpy()
    frame["X0"], frame["V0"], frame["inside"] = X0[b], V0[b], inside[b]
    return frame


def recompute(c: FrontsConfig, data_dir: Path, members) -> pd.DataFrame:
    """The rows of the log for ``members`` alone, recomputed, in the log's order
    (``verify``'s sampled check; the logs of ``fair`` and ``learned`` are read from
    ``data_dir``)."""
    return _frame(c, data_dir, progress=False, members=np.asarray(members))


def load(c: FrontsConfig, data_dir: Path) -> pd.DataFrame:
    """One row per (R, family, value, member) (see the module docstring)."""
    return logs.load_sweep(str(paths(c, data_dir)[0]))


def describe_params(c: FrontsConfig) -> str:
    """One line for the report."""
    k = c.cohort()
    fams = "; ".join(
        f"`{f.name}` ({f.role}) at {f.parameter} = {', '.join(f'{v:.4g}' for v in f.values)}"
        + (f" on {getattr(k, f.subset)} members" if f.subset else "") for f in c.families)
    return (f"the {k.size} members of experiment `{c.fair.name}`, N = {k.N} (seed {k.seed}), "
            f"radii {', '.join(f'{R:g}' for R in c.radii)}, T = {c.fair.t_end:g}, dt = "
            f"{c.fair.dt:g}, J at nu = {c.fair.nu:g}, consensus V(T) <= "
            f"{c.fair.threshold:g}; families: {fams}.")


def _thinned(family: Family) -> Family:
    """First, middle and last value: the quick preset's fronts."""
    v = family.values
    return replace(family, values=tuple(dict.fromkeys((v[0], v[len(v) // 2], v[-1]))))


CONFIG = FrontsConfig()
QUICK = replace(CONFIG, fair=fair.QUICK, learned=learned.QUICK, N=fair.QUICK.cohorts[0].N, radii=fair.QUICK.radii,
                families=tuple(_thinned(f) for f in FAMILIES))
