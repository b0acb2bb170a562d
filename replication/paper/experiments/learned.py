"""A decentralised feedback learned from the optimum (issue 28, item 4): the
supervised-learning route to optimal feedback laws (Albi, Bicego, Kalise and
co-authors), restricted to the information of a ball of radius R.

Model: ``controls.PairwiseLocal(R, coefficients, normalise=...)``,
``u_i = (1/n_i) sum_{j: r_ij <= R} phi(r_ij) (v_j - v_i)``, ``phi`` piecewise linear
through ``nodes`` coefficients on a uniform grid of ``[0, R]`` (``engine/pairwise.py``),
``n_i = N`` (``"flock"``: symmetric pair weights) or the size of agent i's ball
(``"ball"``: the local mean's factor, the ball-size dependence of the optimum, which far
apart pulls every agent at the same rate whatever its neighbourhood).  ``u`` is linear in
the coefficients, so fitting them is linear least squares; both forms are fitted.

Training set: ``size`` members drawn as ``fair``'s and figure 11's ensembles
(``optimal.members``: X0 log-uniform in ``X0_range``, the first half inside the region
Theorem thm:hhk certifies without control at ``inside_factor`` times its bound, the
second half at ``V0_outside``), from their *own* seed (``seed``; ``fair`` draws from
231 to 234), N = 20, d = 2, CuckerSmale(1).  Each member runs the centralised SDRE
feedback ``controls.SDRE(nu)`` (nu = 1/4, ``fair``'s price) for ``t_end`` at step
``dt``; every ``sample_every`` steps the state is a sample, and its targets are SDRE's
``u_i`` there (its compiled hook), every agent and component one equation
``sum_k c_k F_k = u``.  The model is fitted to the centralised law, not to SDRE-local:
what is learned is how much of the optimum's feedback the ball can reproduce.  Targets
are a feedback evaluated on its own trajectories (the states a good controller visits);
the open-loop optima would give one control history per member at far greater cost.
Plain least squares weighs every equation alike, so states far from consensus (large
u) dominate and the near-consensus tail of each run counts little.

Fit: per (normalisation, radius), the least-squares coefficients by Householder QR
written out in elementwise IEEE arithmetic with fixed-order dot products
(``portable.dot``), the same bits on every CPU (no BLAS, no LAPACK).  Unconstrained: the
sign of every coefficient is what the data say, and the control declares what its signs
allow (``engine/pairwise.py``).  The log records, per (normalisation, R, node), the
coefficient, and per fit the relative residual ``|F c - u| / |u|`` (the share of the
optimum's feedback the ball cannot express), the number of equations and ``cond_R`` =
max/min ``|R_kk|`` of the triangular factor (a lower bound on the condition number of
the design matrix).  :func:`control` returns, unless told, the normalisation with the
smaller residual at R: a choice made on the training set alone, never on the ``fair``
members the feedback is judged on.

Log ``data/learned.mcap``: one row per (normalisation, R, node); the training set in its
metadata.  :func:`control` gives the fitted control of a radius from the recorded log.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional

import numpy as np
import pandas as pd

from ...engine import controls as C, kernels as K, logs, portable, validate as _validate
from ...engine.hooks import hook
from ...engine.integrate import simulate
from ...engine.pairwise import PairwiseLocal
from ._common import log_meta, up_to_date
from .optimal import members as _members


@dataclass(frozen=True)
class LearnedConfig:
    """Training ensemble (``optimal.members``'s fields), SDRE runs (times in time units)
    and the basis (``nodes`` coefficients per radius)."""

    name: str = "learned"
    N: int = 20
    d: int = 2
    size: int = 40
    seed: int = 241
    X0_range: tuple = (0.1, 1.0)
    inside_factor: float = 0.5
    V0_outside: float = 1.0
    nu: float = 0.25
    dt: float = 0.05
    t_end: float = 10.0
    sample_every: int = 5
    radii: tuple = (0.5, 1.0, 2.0)
    nodes: int = 8
    normalisations: tuple = ("flock", "ball")

    def with_seed(self, seed: int) -> "LearnedConfig":
        return replace(self, seed=seed)

    def target(self):
        """The control whose feedback is learned."""
        return C.SDRE(nu=self.nu)


def paths(c: LearnedConfig, data_dir: Path) -> list[Path]:
    return [Path(data_dir) / f"{c.name}.mcap"]


def trajectory_states(c: LearnedConfig, control):
    """(x, v), each (S, N, d): every ``sample_every``-th state of ``control``'s runs from
    the training members (members in order, then time)."""
    x0, v0, *_ = _members(c)
    res = simulate(x0, v0, control, kernel=K.CuckerSmale(1.0), dt=c.dt, t_end=c.t_end,
                   save_every=c.sample_every, progress=False)
    N, d = x0.shape[1:]
    return res.x.reshape(-1, N, d), res.v.reshape(-1, N, d)


def _squared_distances(x):
    """``r_ij^2`` (S, N, N), the components summed in the integrator's order."""
    r2 = np.zeros(x.shape[:2] + x.shape[1:2])
    for k in range(x.shape[2]):
        diff = x[:, None, :, k] - x[:, :, None, k]
        r2 = r2 + diff * diff
    return r2


def controls_at(control, kernel, x, v) -> np.ndarray:
    """``u`` (S, N, d) of a compiled ``control`` at the states, from its own hooks as the
    integrator calls them (the bits of the runs; a numpy form may use LAPACK)."""
    S, N, d = x.shape
    apply = hook(control, "apply")
    if control.reads_kernel:
        pair, p = hook(kernel, "pair"), kernel.params()
    else:
        pair, p = hook(control, "weight"), control.weight_params()
    w = np.vectorize(lambda q: pair(q, p), otypes=[float])(_squared_distances(x))
    out = np.empty_like(v)
    for s in range(S):
        xt, vt = np.ascontiguousarray(x[s].T), np.ascontiguousarray(v[s].T)
        acc, W = np.zeros((d, N)), np.ascontiguousarray(w[s])
        if not control.reads_kernel:
            W = np.zeros((d, N))
            for j in range(N):  # the pair loop's order
                W = W + w[s, :, j] * (vt[:, j:j + 1] - vt)
        apply(xt, vt, W, w[s].sum(axis=1), acc, control.run_params(kernel))
        out[s] = acc.T
    return out


def hats(r, R: float, K_: int) -> np.ndarray:
    """The hat functions of ``K_`` uniform nodes on ``[0, R]`` at the distances ``r``,
    ``(..., K_)``; zero beyond R (and for R = 0).  ``sum_k c_k hats_k = phi``."""
    r = np.asarray(r, dtype=float)
    out = np.zeros(r.shape + (K_,))
    if R == 0:
        return out
    inside = r <= R
    if K_ == 1:
        out[..., 0] = inside
        return out
    s = np.where(inside, r, 0.0) * ((K_ - 1) / R)
    k = np.minimum(np.floor(s).astype(int), K_ - 1)
    t = s - k
    for j in range(K_):
        out[..., j] = np.where(inside, np.where(k == j, 1.0 - t, 0.0)
                               + np.where(k == j - 1, t, 0.0), 0.0)
    return out


def features(x, v, R: float, K_: int, normalise: str = "flock") -> np.ndarray:
    """The design matrix (S N d, K_): column k is ``(1/n_i) sum_j hat_k(r_ij) (v_j - v_i)``
    for each sample, agent and component (rows in that order), summed over j in order;
    ``n_i = N`` (``"flock"``) or the size of agent i's ball (``"ball"``)."""
    S, N, d = x.shape
    r2 = _squared_distances(x)
    H = hats(np.sqrt(r2), R, K_)  # (S, i, j, k)
    F = np.zeros((S, N, K_, d))
    for j in range(N):
        F = F + H[:, :, j, :, None] * (v[:, None, j, None, :] - v[:, :, None, :])
    n = float(N) if normalise == "flock" else (r2 <= R * R).sum(axis=2)[:, :, None, None]
    return (F / n).transpose(0, 1, 3, 2).reshape(-1, K_)


def lstsq(A, y):
    """Least squares ``min |A c - y|`` by Householder QR in elementwise arithmetic with
    :func:`~replication.engine.portable.dot` (the same bits on every CPU):
    ``(c, |A c - y|, cond_R)``, cond_R the ratio of the largest to the smallest ``|R_kk|``.
    A column that the reflections leave zero (a node no pair distance reaches) is a
    ``ValueError`` naming it."""
    A, y = np.array(A, dtype=float), np.array(y, dtype=float)
    M, K_ = A.shape
    if M < K_:
        raise ValueError(f"need at least as many equations as coefficients, got {M} < {K_}")
    diag = np.empty(K_)
    for k in range(K_):
        col = A[k:, k]
        norm = math.sqrt(portable.dot(col, col))
        if norm == 0.0:
            raise ValueError(f"coefficient {k} is not determined by the data (no sample "
                             f"reaches its basis function)")
        alpha = -norm if col[0] >= 0 else norm
        w = col.copy()
        w[0] -= alpha
        ww = portable.dot(w, w)
        for j in range(k, K_):
            A[k:, j] = A[k:, j] - w * (2.0 * portable.dot(w, A[k:, j]) / ww)
        y[k:] = y[k:] - w * (2.0 * portable.dot(w, y[k:]) / ww)
        diag[k] = abs(A[k, k])
    c = np.zeros(K_)
    for k in range(K_ - 1, -1, -1):
        s = y[k]
        for j in range(k + 1, K_):
            s -= A[k, j] * c[j]
        c[k] = s / A[k, k]
    return c, math.sqrt(portable.dot(y[K_:], y[K_:])), float(diag.max() / diag.min())


def fit(x, v, u, R: float, K_: int, normalise: str = "flock"):
    """(coefficients, relative residual ``|F c - u| / |u|``, equations, cond_R) of the
    model at radius R on the states ``x, v`` with targets ``u`` (each (S, N, d))."""
    A, y = features(x, v, R, K_, normalise), np.asarray(u, dtype=float).reshape(-1)
    c, res, cond = lstsq(A, y)
    return c, res / math.sqrt(portable.dot(y, y)), y.size, cond


def run(c: LearnedConfig, data_dir: Path, *, force: bool = False) -> list[Path]:
    """Sample SDRE's runs, fit every radius (unless the log is current), write the log."""
    out = paths(c, data_dir)
    if not force and up_to_date(out, c):
        return out
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    target = c.target()
    x, v = trajectory_states(c, target)
    u = controls_at(target, K.CuckerSmale(1.0), x, v)
    rows = []
    for normalise in c.normalisations:
        for R in c.radii:
            coef, rel, equations, cond = fit(x, v, u, R, c.nodes, normalise)
            nodes = PairwiseLocal(R, tuple(coef)).nodes
            rows += [{"normalise": normalise, "R": float(R), "node": k, "r": float(nodes[k]),
                      "coefficient": float(coef[k]), "residual": rel, "equations": equations,
                      "cond_R": cond} for k in range(c.nodes)]
    training = {"target": target.describe(), "kernel": K.CuckerSmale(1.0).describe(),
                "members": c.size, "seed": c.seed, "N": c.N, "d": c.d,
                "X0_range": list(c.X0_range), "inside_factor": c.inside_factor,
                "V0_outside": c.V0_outside, "dt": c.dt, "t_end": c.t_end,
                "sample_every": c.sample_every, "states": int(x.shape[0])}
    meta = {"experiment": c.name, "training": training, **log_meta(c)}
    logs.write_sweep(str(out[0]), pd.DataFrame(rows), meta=meta)
    return out


def load(c: LearnedConfig, data_dir: Path) -> pd.DataFrame:
    """One row per (normalisation, R, node): ``normalise``, ``R``, ``node``, ``r``,
    ``coefficient``, ``residual`` (of the fit), ``equations``, ``cond_R``."""
    return logs.load_sweep(str(paths(c, data_dir)[0]))


def from_table(table: pd.DataFrame, R: float, gain: float = 1.0,
               normalise: Optional[str] = None) -> PairwiseLocal:
    """The fitted control of radius ``R`` in a table of :func:`load`, times ``gain``:
    of normalisation ``normalise``, by default the one with the smaller training
    residual at R (chosen on the training set alone, never on the members it is judged on)."""
    rows = table[table["R"] == float(R)]
    if rows.empty:
        radii = ", ".join(f"{r:g}" for r in sorted(set(table["R"])))
        raise ValueError(f"R must be one of the fitted radii {radii}, got {R!r}")
    if normalise is None:
        normalise = rows["normalise"].iloc[int(np.argmin(rows["residual"].to_numpy()))]
    rows = rows[rows["normalise"] == normalise].sort_values("node")
    if rows.empty:
        raise ValueError(f"normalise must be one of the fitted "
                         f"{', '.join(sorted(set(table['normalise'])))}, got {normalise!r}")
    return PairwiseLocal(R=float(R), coefficients=tuple(rows["coefficient"]), gain=gain,
                         normalise=normalise)


def control(R: float, gain: float = 1.0, normalise: Optional[str] = None, *,
            quick: bool = False) -> PairwiseLocal:
    """The learned feedback of radius ``R`` (times ``gain``) from the recorded log of the
    paper preset (``quick``: of the ``--quick`` one); ``normalise`` as in
    :func:`from_table`."""
    from ..paths import data_dir   # not the package's: it imports every experiment
    cfg = QUICK if quick else CONFIG
    path = paths(cfg, data_dir(quick))[0]
    if not path.is_file():
        raise ValueError(f"no recorded log {str(path)!r}: run `python -m replication run "
                         f"learned{' --quick' if quick else ''}` first")
    return from_table(load(cfg, data_dir(quick)), R, gain, normalise)


#: ``Learned.normalise``: the normalisation with the smaller training residual
BEST = "best"


@dataclass(frozen=True)
class Learned(PairwiseLocal):
    """:class:`~replication.engine.pairwise.PairwiseLocal` with the coefficients fitted at
    radius ``R`` read from the recorded log (:func:`control`) unless given: the command
    line's ``--control learned --param R=1 [--param gain=2] [--param normalise=flock]
    [--param quick=true]`` (``normalise``: ``"best"``, ``"flock"`` or ``"ball"``)."""

    R: float = 1.0
    coefficients: tuple = ()
    gain: float = 1.0
    normalise: str = BEST
    quick: bool = False

    def __post_init__(self):
        if isinstance(self.coefficients, tuple) and not self.coefficients:
            R = _validate.number("R", self.R, low=0.0)
            fitted = control(R, normalise=None if self.normalise == BEST else self.normalise,
                             quick=bool(self.quick))
            object.__setattr__(self, "coefficients", fitted.coefficients)
            object.__setattr__(self, "normalise", fitted.normalise)
        super().__post_init__()


def describe_params(c: LearnedConfig) -> str:
    """One line for the report."""
    return (f"{c.size} training members (seed {c.seed}, drawn as fair's), N = {c.N}, d = {c.d}; "
            f"targets: SDRE(nu = {c.nu:g}) on its own runs, dt = {c.dt:g}, T = {c.t_end:g}, a "
            f"sample every {c.sample_every} steps; phi piecewise linear on {c.nodes} nodes of "
            f"[0, R], R in {', '.join(f'{R:g}' for R in c.radii)}, normalised by "
            f"{' and '.join(c.normalisations)}; linear least squares.")


CONFIG = LearnedConfig()
QUICK = replace(CONFIG, N=6, size=2, t_end=2.0, radii=(1.0,), nodes=4)
