"""Beyond the paper (issue 17): what consensus costs under feedback, receding-horizon
and open-loop optimal control (figures 11 and 12).

Every strategy runs from the same ``size`` seeded initial conditions of N = 20
agents in d = 2 (CuckerSmale(1) kernel, RK4, dt = 0.05, T = 10).  Member k has
``X0_k`` log-uniform in ``X0_range`` (``SeedSequence(seed, spawn_key=(0,))``); the
first half lie *inside* the region Theorem thm:hhk certifies for the uncontrolled
model (``V0_k = inside_factor * theory.hhk_v0_max(X0_k, N)``), the second half far
*outside* it (``V0_k = V0_outside``); positions and velocities from
``SeedSequence(seed, spawn_key=(1,))``.

Strategies (gain 1 for every feedback): total; leader (q = 1/2); local, both
forms, R in ``radii``; perturbed (alpha = 1, beta = 10, eps = 1e-5, section 6);
farthest agent; receding horizon, centralised (H = 2, tau = 1/2) and
decentralised (sensing radius ``R_mpc`` = 1, H = 2, tau = 1); the open-loop
optimum for the quadratic and for the sparse cost.

Choices, and why:
* ``nu = 1/4`` (both costs): for the linearised deviation mode (a = 1) the
  infinite-horizon LQ gain is ``P/nu = -1 + sqrt(1 + 1/nu) = 1.24``, close to the
  feedbacks' gain 1, so the optimum and the feedbacks pay comparable prices and
  the comparison is not decided by the price alone.  The sparse cost uses the
  same nu on ``(1/N) sum |u_i|``.
* ``M = 2.5`` bounds ``|u_i|`` for the sparse optimum only (CFPT's setting): without
  a bound the l1 optimum is an impulse (every agent kicked to the mean within
  one step), which says nothing about sparsity.  2.5 is meant to lie above the
  largest ``|u_i|`` any gain-1 feedback applies on this ensemble (the column
  ``max_u`` records it and figure 11's verdict counts the runs above M), so that
  every feedback is an admissible start; a feedback above M would be left out of
  the comparison and counted, not projected.  The quadratic optimum is unbounded.
* T = 10: gain-1 feedbacks bring V0 = 1 to 1e-5 in about 6 time units; the
  farthest-agent feedback (rate 1/N) cannot, which the report states.
* The optimum is solved on the *stage* grid (``optimal`` module docstring), started
  from the cheapest feedback of that cost on each member: its realised control is
  exactly representable, so ``J_opt <= min_feedback J`` is a property the
  monotone solvers must deliver on every member (checked by figure 11's claims);
  ``iterations`` bounds the solver's work.
* The MPC horizon H = 2 covers the time over which an applied control still
  lowers V appreciably (the feedbacks halve V in about 0.35); tau = 1/2 (1 for
  the decentralised variant, which solves N problems per decision) keeps the run
  within the time budget of `make data` (the whole experiment takes about a minute on
  2 cores).

Measures per (strategy, member), one row of ``data/optimal.mcap``: the cost
parts ``JV = int V``, ``u2 = int (1/N) sum |u_i|^2``, ``u1 = int (1/N) sum |u_i|``,
both costs ``J_quadratic = JV + nu u2`` and ``J_sparse = JV + nu u1``, ``V_T``,
the first step time with ``V <= threshold`` (inf if never), the median and mean
over steps of the share of agents with ``|u_i| > optimal.CONTROLLED`` (1e-8),
the mean share over the steps where any agent is controlled (``controlled_active``),
the smallest relative distance ``| |u_i| / 1e-8 - 1 |`` of any entry to that threshold
(``controlled_margin``: the shares cannot change unless some |u_i| moves by more
than this fraction, e.g. between two CPUs), and the largest share over steps of agents
within :data:`NEAR` of it (``controlled_near``: how far the shares can move when no
|u_i| moves by more than that fraction),
the largest ``|u_i|`` (``max_u``),
and for the optima the start (``start``, ``J_start``) and the decrease of J over the
last :data:`TAIL` iterations (``J_tail``: how far from stationary the solver stopped;
``verify`` compares an optimum's J within it).  ``data/optimal-raster.mcap``:
``|u_i|`` per step and agent for the raster member and the strategies of
figure 12.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ...engine import kernels as K, logs, mpc as _mpc, optimal as _opt, portable
from ...engine.controls import Farthest, Leader, Local, Perturbed, Total
from ...engine.initial import initial_conditions
from .. import theory
from ._common import log_meta, up_to_date


@dataclass(frozen=True)
class OptimalConfig:
    """Times in time units; ``X0_range`` squared length; ``V0_outside`` squared speed."""

    name: str = "optimal"
    N: int = 20
    d: int = 2
    size: int = 12
    X0_range: tuple = (0.1, 1.0)
    inside_factor: float = 0.5
    V0_outside: float = 1.0
    seed: int = 117
    dt: float = 0.05
    t_end: float = 10.0
    nu: float = 0.25
    M: float = 2.5
    radii: tuple = (0.5, 1.0, 2.0)
    iterations: int = 150
    H: float = 2.0
    tau: float = 0.5
    tau_local: float = 1.0
    R_mpc: float = 1.0
    mpc_iterations: int = 30
    threshold: float = 1e-5
    raster: tuple = ("opt_sparse", "farthest", "local_mean_R1")

    def with_seed(self, seed: int) -> "OptimalConfig":
        return replace(self, seed=seed)

    @property
    def raster_member(self) -> int:
        """The first member outside the certified region."""
        return self.size // 2

    def feedbacks(self) -> tuple:
        """(label, control) of the paper's feedbacks and the farthest-agent one."""
        local = tuple((f"local_{form}_R{R:g}", Local(R=R, gamma=1.0, form=form))
                      for form in ("mean", "symmetric") for R in self.radii)
        return (("total", Total(1.0)), ("leader", Leader(q=0.5, gamma=1.0)), *local,
                ("perturbed", Perturbed(alpha=1.0, beta=10.0, eps=1e-5)),
                ("farthest", Farthest(1.0)))

    def receding(self) -> tuple:
        """(label, RecedingHorizon) of the two receding-horizon controllers."""
        base = _mpc.RecedingHorizon(nu=self.nu, H=self.H, tau=self.tau, dt=self.dt,
                                    iterations=self.mpc_iterations)
        return (("mpc", base), ("mpc_local", replace(base, R=self.R_mpc, tau=self.tau_local)))

    def problem(self, cost: str) -> _opt.Problem:
        return _opt.Problem(nu=self.nu, t_end=self.t_end, dt=self.dt, cost=cost, grid="stage",
                            M=self.M if cost == "sparse" else None, kernel=K.CuckerSmale(1.0))


def members(c: OptimalConfig):
    """(x0, v0, X0, V0, inside) of the ensemble, arrays over members."""
    rng = np.random.default_rng(np.random.SeedSequence(c.seed, spawn_key=(0,)))
    X0 = portable.exp(rng.uniform(portable.log(c.X0_range[0]), portable.log(c.X0_range[1]),
                                  c.size))
    inside = np.arange(c.size) < c.size // 2
    V0 = np.where(inside, c.inside_factor * theory.hhk_v0_max(X0, c.N), c.V0_outside)
    x, v = initial_conditions(np.random.SeedSequence(c.seed, spawn_key=(1,)), c.size, c.N,
                              c.d, X0, V0)
    return x, v, X0, V0, inside


def paths(c: OptimalConfig, data_dir: Path) -> list[Path]:
    return [Path(data_dir) / f"{c.name}.mcap", Path(data_dir) / f"{c.name}-raster.mcap"]


def _row(c, label, kind, b, V, parts, norms):
    JV, u2, u1 = parts
    share = (norms > _opt.CONTROLLED).mean(axis=1)
    hit = np.flatnonzero(V <= c.threshold)
    return {"strategy": label, "kind": kind, "member": b, "JV": JV, "u2": u2, "u1": u1,
            "J_quadratic": JV + c.nu * u2, "J_sparse": JV + c.nu * u1, "V_T": float(V[-1]),
            "t_consensus": float(hit[0] * c.dt) if hit.size else math.inf,
            "controlled_median": float(np.median(share)), "controlled_mean": float(share.mean()),
            "controlled_active": float(share[share > 0].mean()) if (share > 0).any() else 0.0,
            "controlled_margin": float(np.min(np.abs(norms / _opt.CONTROLLED - 1.0))),
            "controlled_near": float((np.abs(norms / _opt.CONTROLLED - 1.0) < NEAR).mean(
                axis=1).max()),
            "max_u": float(norms.max()),
            "start": "", "J_start": math.nan, "J_tail": math.nan}


def _norms(u):
    """|u_i| per step and agent, the largest over the step's stages (K, N)."""
    u4 = u[:, None] if u.ndim == 3 else u
    return np.sqrt((u4 ** 2).sum(axis=-1)).max(axis=1)


#: ``controlled_near``: the largest share, over steps, of agents with |u_i| within this
#: relative distance of the threshold (the entries a perturbation below it can flip)
NEAR = 1e-3

#: ``J_tail``: the decrease of the optimum's J over its last this many iterations
TAIL = 10


def _strategies(c, x0, v0):
    """Yield (label, kind, member, V, (JV, u2, u1), |u_i| per step and agent (K, N),
    solver columns)."""
    pq = c.problem("quadratic")
    best = {cost: np.full(c.size, np.inf) for cost in ("quadratic", "sparse")}
    starts = {cost: [None] * c.size for cost in best}
    for label, control in c.feedbacks():
        U = _opt.realised(pq, x0, v0, control)
        for b in range(c.size):
            tr, norms = _opt.evaluate(pq, x0[b], v0[b], U[b]), _norms(U[b])
            admissible = {"quadratic": True, "sparse": norms.max() <= c.M}
            for cost, J in (("quadratic", tr.JV + c.nu * tr.u2), ("sparse", tr.JV + c.nu * tr.u1)):
                if admissible[cost] and J < best[cost][b]:
                    best[cost][b], starts[cost][b] = J, (label, U[b])
            yield label, "feedback", b, tr.V, (tr.JV, tr.u2, tr.u1), norms, {}
    for label, controller in c.receding():
        res = _mpc.receding_horizon(x0, v0, controller, t_end=c.t_end)
        for b in range(c.size):
            yield label, "mpc", b, res.V[b], (res.JV[b], res.u2[b], res.u1[b]), \
                _norms(res.u[b]), {}
    for cost in ("quadratic", "sparse"):
        p = c.problem(cost)
        for b in range(c.size):
            start, U0 = starts[cost][b] or ("zero", None)  # no admissible feedback
            sol = _opt.solve(p, x0[b], v0[b], U0, iterations=c.iterations, tol=1e-9)
            tr = sol.trajectory
            tail = sol.history[-1 - min(TAIL, sol.iterations)] - sol.history[-1]
            yield f"opt_{cost}", "optimum", b, tr.V, (tr.JV, tr.u2, tr.u1), _norms(sol.u), {
                "start": start, "J_start": float(sol.history[0]), "J_tail": float(tail)}


def run(c: OptimalConfig, data_dir: Path, *, force: bool = False) -> list[Path]:
    """Run every strategy on the ensemble (unless the logs are current); write both logs."""
    out = paths(c, data_dir)
    if not force and up_to_date(out, c):
        return out
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    x0, v0, X0, V0, inside = members(c)
    rows, raster = [], []
    for label, kind, b, V, parts, norms, solver in _strategies(c, x0, v0):
        row = _row(c, label, kind, b, V, parts, norms)
        row.update({"X0": float(X0[b]), "V0": float(V0[b]), "inside": bool(inside[b]),
                    **solver})
        rows.append(row)
        if b == c.raster_member and label in c.raster:
            raster += [{"strategy": label, "step": n, "agent": i, "norm": float(norms[n, i])}
                       for n in range(norms.shape[0]) for i in range(norms.shape[1])]
    meta = {"experiment": c.name, "seed": c.seed, "size": c.size, **log_meta(c)}
    logs.write_sweep(str(out[0]), pd.DataFrame(rows), meta=meta)
    logs.write_sweep(str(out[1]), pd.DataFrame(raster), meta={**meta, "member": c.raster_member})
    return out


def load(c: OptimalConfig, data_dir: Path) -> dict:
    """``runs``: one row per (strategy, member); ``raster``: |u_i| per step and agent."""
    a, b = paths(c, data_dir)
    return {"runs": logs.load_sweep(str(a)), "raster": logs.load_sweep(str(b))}


def describe_params(c: OptimalConfig) -> str:
    """One line for the report."""
    return (f"N = {c.N}, d = {c.d}, {c.size} initial conditions (half inside the certified "
            f"region, V0 = {c.inside_factor:g} x theory.hhk_v0_max; half at V0 = "
            f"{c.V0_outside:g}), X0 log-uniform in [{c.X0_range[0]:g}, {c.X0_range[1]:g}], "
            f"seed = {c.seed}, dt = {c.dt:g}, T = {c.t_end:g}, nu = {c.nu:g}, M = {c.M:g} "
            f"(sparse optimum), {c.iterations} solver iterations; MPC H = {c.H:g}, tau = "
            f"{c.tau:g} (decentralised: R = {c.R_mpc:g}, tau = {c.tau_local:g}), "
            f"{c.mpc_iterations} iterations per decision; threshold V <= {c.threshold:g}.")


CONFIG = OptimalConfig()
QUICK = replace(CONFIG, N=6, size=2, t_end=2.0, iterations=15, mpc_iterations=5, H=1.0,
                radii=(1.0,))

