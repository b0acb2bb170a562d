"""The paper's second open question at equal information (issue 23): decentralised
control from an optimality principle against the local feedbacks of the same radius,
and every feedback at its cost-optimal gain.

Ensembles (``cohorts``): N = 20 with 100 members and N = 100 with 20, each drawn as
figure 11's ensemble (``optimal.members``: X0 log-uniform in ``X0_range``, the first
half *inside* the region Theorem thm:hhk certifies without control at
``inside_factor`` times its bound, the second half at ``V0_outside``), each from its
own seed.  CuckerSmale(1) kernel, RK4, dt = 0.05, T = 10, cost
``J = int_0^T [V + nu (1/N) sum |u_i|^2] dt`` with nu = 1/4 (figure 11's price).

Strategies, grouped by the information they use:

* centralised: total, leader (q = 1/2), perturbed (beta = 10, eps = 1e-5, section
  6), SDRE (``controls.SDRE(nu)``), receding horizon (MPC, H = 2, tau = 1/2) and the
  open-loop optimum (quadratic cost, stage grid, started from the cheapest
  centralised feedback of the member, so it is below all of them);
* decentralised at radius R in ``radii``: local feedback, both forms, SDRE-local
  (``controls.SDRE(nu, R)``) and MPC-local (H = 2, tau = 1).

Every constant-gain feedback runs at the paper's gain 1 (``gain = "paper"``) and at
its cost-optimal gain gamma* (``"tuned"``; alpha for the perturbed feedback): the gain
minimising the median J over the members of the cohort's *tuning* ensemble (same
recipe, another seed), found by a coarse log-spaced scan of ``scan`` gains in
``gain_range`` followed by a bounded Brent search (scipy ``minimize_scalar``,
``xatol``) between the neighbours of the best scanned gain.  Every evaluation of the
search is recorded in ``data/fair-tuning.mcap`` (a gain searched on the members it
is judged on would flatter it).

Subsets (each the first members of both halves, inside and outside the certified
region), because the 15-minute budget of `make data` on 2 cores does not hold the
whole ensembles: the decentralised receding horizon solves up to N problems per
decision (3 to 7 s of CPU per member and radius at N = 20, 7 to 40 s at N = 100), so it
runs on ``mpc_local_members`` = 8 members at N = 20 and 4 at N = 100 (issue 28: at
least 4); the optimum (150 L-BFGS iterations, about 3 s per member at N = 20 and 25
times that at N = 100) runs on all members at N = 20 and on ``opt_members`` = 2 at N =
100; SDRE-local at N = 100 (an eigendecomposition of up to 100 x 100 per agent and
stage) runs on ``sdre_local_members`` = 20, every member (issue 28: at least 20, once
the SDRE speed-up of issue 28's companion made it affordable; the field stays, so a
slower machine can set it lower).  The centralised receding horizon and SDRE run on
every member.  A verdict that uses a subset compares the strategies on those members
only.  The optimum starts from the cheapest constant-gain centralised feedback
(SDRE's realised control would cost an eigendecomposition per agent and stage in
numpy).

Feedbacks and SDRE run as one batch of the compiled integrator (numba's threads
spread the members); MPC and the optimum are one Python loop per member and are
spread over processes or Dask (``engine/ensemble.py``), same bytes either way.

Measures per (cohort, strategy, member), one row of ``data/fair.mcap``: ``JV``,
``u2``, ``J``, ``V_T``, the first step time with ``V <= threshold`` (inf if never),
and the strategy's ``info`` (central / local), ``R``, ``family``, ``gain_kind``
and ``gain``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import minimize_scalar

from ...engine import controls as C, kernels as K, logs, mpc as _mpc, optimal as _opt, portable
from ...engine.ensemble import map_members
from ...engine.integrate import simulate
from ._common import log_meta, require_current, up_to_date
from .optimal import members as _members

CENTRAL, LOCAL = "central", "local"
PAPER, TUNED = "paper", "tuned"


@dataclass(frozen=True)
class Cohort:
    """An ensemble drawn as figure 11's (``optimal.members``): ``size`` members of N
    agents in d dimensions from ``seed``; ``tune_size`` members from ``tune_seed``
    tune the gains; ``mpc_members`` of them (half inside) run the centralised receding
    horizon, ``mpc_local_members`` the decentralised one, ``opt_members`` the optimum,
    ``sdre_local_members`` SDRE-local (every other strategy runs on all members)."""

    N: int
    size: int
    seed: int
    tune_seed: int
    tune_size: int
    mpc_members: int
    mpc_local_members: int
    opt_members: int
    sdre_local_members: int
    d: int = 2
    X0_range: tuple = (0.1, 1.0)
    inside_factor: float = 0.5
    V0_outside: float = 1.0

    def __post_init__(self):
        if self.size < 2 or self.size % 2:
            raise ValueError(f"size must be even and >= 2, got {self.size!r}")
        for name in ("mpc_members", "mpc_local_members", "opt_members", "sdre_local_members"):
            k = getattr(self, name)
            if k % 2 or not 0 <= k <= self.size:
                raise ValueError(f"{name} must be even and in [0, size = {self.size}], "
                                 f"got {k!r}")

    def tuning(self) -> "Cohort":
        """The tuning ensemble (its members run only the constant-gain feedbacks)."""
        return replace(self, size=self.tune_size, seed=self.tune_seed, mpc_members=0,
                       mpc_local_members=0, opt_members=0, sdre_local_members=0)

    def subset(self, count: int) -> np.ndarray:
        """The first ``count / 2`` members of each half (inside, outside)."""
        half, k = self.size // 2, count // 2
        return np.r_[np.arange(k), half + np.arange(k)]


@dataclass(frozen=True)
class FairConfig:
    """Times in time units; gains in 1/time."""

    name: str = "fair"
    cohorts: tuple = (Cohort(20, 100, 231, 232, 20, 100, 8, 100, 100),
                      Cohort(100, 20, 233, 234, 8, 20, 4, 2, 20))
    radii: tuple = (0.5, 1.0, 2.0)
    dt: float = 0.05
    t_end: float = 10.0
    nu: float = 0.25
    threshold: float = 1e-5
    gain_range: tuple = (0.1, 10.0)
    scan: int = 9
    xatol: float = 1e-3
    iterations: int = 150
    H: float = 2.0
    tau: float = 0.5
    tau_local: float = 1.0
    mpc_iterations: int = 30

    def with_seed(self, seed: int) -> "FairConfig":
        """Every cohort and tuning seed derived from ``seed`` (spawn keys (k, 0), (k, 1))."""
        def derive(*key):
            return int(np.random.SeedSequence(seed, spawn_key=key).generate_state(1)[0])
        return replace(self, cohorts=tuple(replace(c, seed=derive(k, 0), tune_seed=derive(k, 1))
                                           for k, c in enumerate(self.cohorts)))

    def families(self) -> tuple:
        """(family, info, R, gain -> control) of the constant-gain feedbacks."""
        central = (("total", lambda g: C.Total(g)), ("leader", lambda g: C.Leader(0.5, g)),
                   ("perturbed", lambda g: C.Perturbed(alpha=g, beta=10.0, eps=1e-5)))
        out = [(f, CENTRAL, math.nan, make) for f, make in central]
        for R in self.radii:
            for form in ("mean", "symmetric"):
                out.append((f"local_{form}", LOCAL, R,
                            lambda g, R=R, form=form: C.Local(R=R, gamma=g, form=form)))
        return tuple(out)

    def sdre(self) -> tuple:
        """(family, info, R, control) of the SDRE feedbacks (``controls.SDRE``)."""
        return (("sdre", CENTRAL, math.nan, C.SDRE(nu=self.nu)),
                *(("sdre_local", LOCAL, R, C.SDRE(nu=self.nu, R=R)) for R in self.radii))

    def receding(self) -> tuple:
        """(family, info, R, RecedingHorizon) of the receding-horizon controllers."""
        base = _mpc.RecedingHorizon(nu=self.nu, H=self.H, tau=self.tau, dt=self.dt,
                                    iterations=self.mpc_iterations)
        return (("mpc", CENTRAL, math.nan, base),
                *(("mpc_local", LOCAL, R, replace(base, R=R, tau=self.tau_local))
                  for R in self.radii))

    def problem(self) -> _opt.Problem:
        return _opt.Problem(nu=self.nu, t_end=self.t_end, dt=self.dt, grid="stage",
                            kernel=K.CuckerSmale(1.0))


def label(family: str, R: float, gain_kind: str = "") -> str:
    """Strategy label: family, radius for the decentralised ones, gain kind."""
    s = family if math.isnan(R) else f"{family}_R{R:g}"
    return f"{s}_{gain_kind}" if gain_kind else s


def paths(c: FairConfig, data_dir: Path) -> list[Path]:
    return [Path(data_dir) / f"{c.name}.mcap", Path(data_dir) / f"{c.name}-tuning.mcap"]


def _feedback_runs(c: FairConfig, control, x0, v0):
    """(V (B, K + 1), JV, u2) of a compiled feedback on the batch."""
    res = simulate(x0, v0, control, kernel=K.CuckerSmale(1.0), dt=c.dt, t_end=c.t_end,
                   store="observables", progress=False, cost=True)
    return res.V, np.asarray(res.cost.V), np.asarray(res.cost.u2)


def _median_J(c, make, x0, v0, gain) -> float:
    _, JV, u2 = _feedback_runs(c, make(float(gain)), x0, v0)
    return float(np.median(JV + c.nu * u2))


def tune(objective, lo: float, hi: float, scan: int, xatol: float):
    """The gain in [lo, hi] minimising ``objective`` (scan on a log grid, then bounded
    Brent between the neighbours of the best scanned gain); returns (gain, value,
    history of (gain, value) in evaluation order).  The result is never worse than the
    best scanned gain."""
    history = []

    def f(g):
        value = float(objective(float(g)))
        history.append((float(g), value))
        return value

    grid = portable.geomspace(lo, hi, scan)  # numpy's differs by CPU (issue 29)
    values = [f(g) for g in grid]
    k = int(np.argmin(values))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, scan - 1)]
    minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": xatol})
    best = min(range(len(history)), key=lambda i: (history[i][1], i))
    return history[best][0], history[best][1], history


def _cohort_tuning(c: FairConfig, cohort: Cohort):
    """{(family, R): gamma*} and the tuning rows of one cohort."""
    x, v, *_ = _members(cohort.tuning())
    gains, rows = {}, []
    for family, info, R, make in c.families():
        g, value, hist = tune(lambda g: _median_J(c, make, x, v, g), *c.gain_range, c.scan,
                              c.xatol)
        gains[family, R] = g
        rows += [{"N": cohort.N, "family": family, "info": info, "R": R, "evaluation": k,
                  "gain": gk, "median_J": Jk, "chosen": gk == g and Jk == value}
                 for k, (gk, Jk) in enumerate(hist)]
    return gains, rows


def _row(c, cohort, family, info, R, gain_kind, gain, b, V, JV, u2):
    hit = np.flatnonzero(np.asarray(V) <= c.threshold)
    return {"N": cohort.N, "strategy": label(family, R, gain_kind), "family": family,
            "info": info, "R": R, "gain_kind": gain_kind, "gain": gain, "member": b,
            "JV": float(JV), "u2": float(u2), "J": float(JV + c.nu * u2),
            "V_T": float(V[-1]), "t_consensus": float(hit[0] * c.dt) if hit.size else math.inf}


def _mpc_member(args):
    controller, x0, v0, t_end = args
    res = _mpc.receding_horizon(x0, v0, controller, t_end=t_end)
    return res.V, res.JV, res.u2


def _opt_member(args):
    problem, x0, v0, start, iterations = args
    sol = _opt.solve(problem, x0, v0, start, iterations=iterations, tol=1e-9)
    tr = sol.trajectory
    return tr.V, tr.JV, tr.u2, float(sol.history[0])


def _cohort_runs(c, cohort, gains, dask_address, progress, members=None):
    """Every strategy on the members of one cohort: the table rows.  ``members``: only
    those (``verify``'s sample; a member's rows are the same bits alone or in the whole
    cohort, the runs being independent)."""
    x0, v0, X0, V0, inside = _members(cohort)

    def keep(sub):
        return sub if members is None else sub[np.isin(sub, members)]
    rows, best = [], {}  # best: member -> (J, control) among centralised feedbacks
    fixed = [(f, i, R, kind, g, make(g)) for f, i, R, make in c.families()
             for kind, g in ((PAPER, 1.0), (TUNED, gains[f, R]))]
    fixed += [(f, i, R, "", math.nan, ctl) for f, i, R, ctl in c.sdre()]
    for family, info, R, kind, g, control in fixed:
        sub = keep(cohort.subset(cohort.sdre_local_members) if family == "sdre_local" else
                   np.arange(cohort.size))
        if not sub.size:
            continue
        V, JV, u2 = _feedback_runs(c, control, x0[sub], v0[sub])
        for k, b in enumerate(sub):
            rows.append(_row(c, cohort, family, info, R, kind, g, b, V[k], JV[k], u2[k]))
            J = JV[k] + c.nu * u2[k]
            # the optimum starts from the cheapest constant-gain centralised feedback
            # (SDRE's realised control costs an eigendecomposition per agent and stage)
            if info == CENTRAL and kind and J < best.get(b, (math.inf,))[0]:
                best[b] = (J, control)
    for family, info, R, controller in c.receding():
        sub = keep(cohort.subset(cohort.mpc_local_members if info == LOCAL else
                                 cohort.mpc_members))
        if not sub.size:
            continue
        out = map_members(_mpc_member, [(controller, x0[b], v0[b], c.t_end) for b in sub],
                          dask_address=dask_address, progress=progress,
                          desc=f"{label(family, R)} N={cohort.N}")
        rows += [_row(c, cohort, family, info, R, "", math.nan, b, *res)
                 for b, res in zip(sub, out)]
    sub = keep(cohort.subset(cohort.opt_members))
    out = map_members(_opt_member, [(c.problem(), x0[b], v0[b], best[b][1], c.iterations)
                                    for b in sub],
                      dask_address=dask_address, progress=progress, desc=f"optimum N={cohort.N}")
    for b, (V, JV, u2, J_start) in zip(sub, out):
        rows.append({**_row(c, cohort, "optimum", CENTRAL, math.nan, "", math.nan, b, V, JV,
                            u2), "J_start": J_start})
    for r in rows:
        b = r["member"]
        r.update({"X0": float(X0[b]), "V0": float(V0[b]), "inside": bool(inside[b])})
    return rows


def run(c: FairConfig, data_dir: Path, *, force: bool = False, dask_address: str | None = None,
        progress: bool | None = None) -> list[Path]:
    """Tune, run every strategy on every cohort (unless the logs are current), write both logs."""
    out = paths(c, data_dir)
    if not force and up_to_date(out, c):
        return out
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    rows, tuning = [], []
    for cohort in c.cohorts:
        gains, trows = _cohort_tuning(c, cohort)
        tuning += trows
        rows += _cohort_runs(c, cohort, gains, dask_address, progress)
    meta = {"experiment": c.name, **log_meta(c)}
    logs.write_sweep(str(out[0]), _frame(rows), meta=meta)
    logs.write_sweep(str(out[1]), pd.DataFrame(tuning), meta=meta)
    return out


def _frame(rows) -> pd.DataFrame:
    frame = pd.DataFrame(rows)
    frame["J_start"] = frame.get("J_start", pd.Series(math.nan, index=frame.index))
    return frame


def recompute(c: FairConfig, data_dir: Path, members: dict) -> pd.DataFrame:
    """The rows of the runs log (``paths(c)[0]``) of the members ``members`` ({cohort N:
    member indices}), recomputed with the gains of the tuning log recorded in
    ``data_dir``, in the log's order (``verify``'s sampled check)."""
    tuning = logs.load_sweep(str(paths(c, data_dir)[1]))
    out = []
    for cohort in c.cohorts:
        chosen = tuning[(tuning.N == cohort.N) & tuning.chosen.astype(bool)]
        gains = {(f, R): float(chosen.gain[(chosen.family == f) & _same_R(chosen.R, R)].iloc[0])
                 for f, _, R, _ in c.families()}   # keyed by the config's R (NaN: itself)
        out += _cohort_runs(c, cohort, gains, None, False, np.asarray(members[cohort.N]))
    return _frame(out)


def evaluate(c: FairConfig, N: int, family: str, R: float, gain: float) -> float:
    """One evaluation of a gain search: the median J of ``family`` (radius R, NaN for the
    centralised ones) at ``gain`` on the tuning members of cohort N."""
    cohort = next(k for k in c.cohorts if k.N == N)
    x, v, *_ = _members(cohort.tuning())
    (make,) = [mk for f, _, Rk, mk in c.families() if f == family and _same_R(Rk, R)]
    return _median_J(c, make, x, v, gain)


def _same_R(a, b):
    """Radius equality with NaN (the centralised strategies) equal to itself."""
    return (a == b) | (np.isnan(a) & np.isnan(b))


def load(c: FairConfig, data_dir: Path) -> dict:
    """``runs``: one row per (cohort N, strategy, member); ``tuning``: every evaluation
    of the gain searches."""
    a, b = paths(c, data_dir)
    return {"runs": logs.load_sweep(str(a)), "tuning": logs.load_sweep(str(b))}


def recorded(c: FairConfig, data_dir: Path, which: int, reader: str) -> pd.DataFrame:
    """Log ``which`` of :func:`paths` (0: the runs, 1: the gain searches) for experiment
    ``reader``, which reads it; FileNotFoundError naming the command that records it if
    it is missing or not current for ``c``."""
    return logs.load_sweep(str(require_current(paths(c, data_dir)[which], c, reader)))


def describe_params(c: FairConfig) -> str:
    """One line for the report."""
    cohorts = "; ".join(
        f"N = {k.N}: {k.size} members (seed {k.seed}), gains tuned on {k.tune_size} members "
        f"(seed {k.tune_seed}), receding horizon on {k.mpc_members} (centralised) and "
        f"{k.mpc_local_members} (decentralised), the optimum on {k.opt_members}, "
        f"SDRE-local on {k.sdre_local_members}" for k in c.cohorts)
    return (f"{cohorts}; radii {', '.join(f'{R:g}' for R in c.radii)}; dt = {c.dt:g}, T = "
            f"{c.t_end:g}, nu = {c.nu:g}, threshold V(T) <= {c.threshold:g}; gains searched "
            f"in [{c.gain_range[0]:g}, {c.gain_range[1]:g}] ({c.scan} scanned, then Brent to "
            f"{c.xatol:g}); optimum {c.iterations} iterations; MPC H = {c.H:g}, tau = "
            f"{c.tau:g} (decentralised tau = {c.tau_local:g}), {c.mpc_iterations} iterations "
            f"per decision.")


CONFIG = FairConfig()
QUICK = replace(CONFIG, cohorts=(Cohort(6, 4, 231, 232, 2, 2, 2, 4, 4),), radii=(1.0,), t_end=2.0,
                scan=4, xatol=0.05, iterations=10, H=1.0, mpc_iterations=5)
