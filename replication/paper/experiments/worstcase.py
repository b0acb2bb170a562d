"""Beyond the paper: worst-case consensus regions (figure 9, issue 9).

Two parts, both seeded (``numpy.random.SeedSequence`` spawn keys) and recorded:

Verification (``data/<name>-verify.mcap``).  N-agent runs started from two rigid
clusters (``clusters.cluster_state``: ``k`` agents and ``N - k`` agents at
separation ``separation`` along e1, separating along e1, the worst direction)
at ``V0 = offset * clusters.cluster_v0_max``, offsets 0.97 and 1.03, for every
N, k in {1, N/2}, radius and local-feedback form.  Label: consensus iff
``V(T) <= rel_threshold * V0``.  The paper's absolute ``1e-5`` cannot resolve
+-3 % here: a run 3 % above the boundary keeps ``V -> V0 (1 - 1/sqrt(1.03))^2 =
2.1e-4 V0`` forever, which is below 1e-5 whenever ``V0 < 0.05``; ``1e-4`` is
half that plateau, and the horizons are long enough for the 3 %-below runs to
fall under it (two-agent pilot).  Each row also carries the same ratio for the
two-agent system with the same ``(r, w)``, and the largest velocity deviation
inside a cluster at T (rigidity).  A named point adds the issue's example
(N = 20, k = 1, X0 = 0.1, R = 0).

Adversarial search (``data/<name>-search.mcap``, best run ``<name>-best.mcap``).
At N = 20, for each (R, form, X0) of ``points`` and each fraction f, the point
``V0 = V_thm + f (V_cluster - V_thm)`` between the certified boundary
(``theory.local_v0_max``) and the cluster bound (``clusters.cluster_bound``)
for ``f < 1``; ``f = 1.1`` lies just above the cluster bound, where the
one-outlier configuration must fail (a check that the search detects failure).
Candidates, all rescaled to exactly (X0, V0): two clusters of random size and
velocity direction, three to five random clusters, the one-outlier
configuration plus Gaussian noise, several single outliers leaving one
cluster, and uniform random draws (the paper's sampling).  Each is scored by
the smooth failure objective ``log(V(T_s)/V0)`` (larger = further from
consensus) at a short horizon ``T_s``; at the flagged points, for
``f = optimise_fraction``, the best candidate is then improved by L-BFGS (engine.lbfgs)
over all positions and velocities (forward-difference gradient in one batched
integration).  The ``keep`` best
candidates, the optimiser's result and the one-outlier configuration itself are
labelled with the paper's test (``V(T) <= 1e-5``, T = 2000, proven early
decisions of ``labels.py``).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from .. import clusters, theory
from ...engine import lbfgs, logs, portable
from ...engine.controls import Local
from ...engine.integrate import simulate
from ...engine.observables import V as _V, X as _X
from ...engine.sweep import SweepSpec, label_states
from ._common import log_meta, up_to_date

FAMILIES = ("two clusters", "several clusters", "outlier + noise", "several outliers",
            "uniform")


@dataclass(frozen=True)
class WorstConfig:
    """Settings of both parts (times in time units, V0 in velocity^2)."""

    name: str = "worstcase"
    verify_N: tuple = (5, 20, 100)
    verify_radii: tuple = (0.0, 1.0, 2.0)
    verify_t_end: tuple = (1200.0, 600.0, 300.0)
    forms: tuple = ("mean", "symmetric")
    offsets: tuple = (0.97, 1.03)
    separation: float = 0.25
    named: tuple = (20, 0.1, 0.0, 6000.0)
    rel_threshold: float = 1e-4
    N: int = 20
    points: tuple = ((0.0, "mean", 0.01, False), (0.0, "mean", 0.1, True),
                     (0.0, "mean", 0.5, False), (1.0, "mean", 0.01, True),
                     (1.0, "symmetric", 0.01, False), (2.0, "mean", 0.1, False),
                     (2.0, "symmetric", 0.1, True))
    fractions: tuple = (0.5, 0.9, 1.1)
    per_family: int = 16
    screen_t_end: float = 100.0
    keep: int = 3
    optimise_fraction: float = 0.9
    maxiter: int = 4
    fd_step: float = 1e-4
    gamma: float = 1.0
    dt: float = 0.05
    t_end: float = 2000.0
    threshold: float = 1e-5
    best_save_every: int = 200
    seed: int = 90

    def with_seed(self, seed: int) -> "WorstConfig":
        return replace(self, seed=seed)

    def search_points(self):
        """(R, form, X0, f, optimise) of every search point: each entry of ``points``
        (radius, form, X0, run the optimiser at ``optimise_fraction``) at each fraction."""
        return [(R, form, X0, f, opt and f == self.optimise_fraction)
                for R, form, X0, opt in self.points for f in self.fractions]


def paths(config: WorstConfig, data_dir: Path) -> list[Path]:
    d = Path(data_dir)
    return [d / f"{config.name}-{part}.mcap" for part in ("verify", "search", "best")]


# --------------------------------------------------------------------------- verification

def _verify_cases(config: WorstConfig):
    """(N, R, form, t_end, [(k, X0)]) batches of the verification runs."""
    out = []
    for N in config.verify_N:
        ks = sorted({1, N // 2})
        for R, T in zip(config.verify_radii, config.verify_t_end):
            for form in config.forms:
                pts = [(k, float(k * (N - k) / N**2 * config.separation**2)) for k in ks]
                out.append((N, R, form, T, pts))
    N, X0, R, T = config.named
    out += [(N, R, form, T, [(1, X0)]) for form in config.forms]
    return out


def _final_ratio(x, v, control, config, T):
    res = simulate(x, v, control, dt=config.dt, t_end=T, save_every=round(T / config.dt),
                   store="observables", progress=False)
    return res, res.V[:, -1] / res.V[:, 0]


def verify(config: WorstConfig) -> pd.DataFrame:
    rows = []
    for N, R, form, T, pts in _verify_cases(config):
        control = Local(R=R, gamma=config.gamma, form=form)
        runs = [(k, X0, off) for k, X0 in pts for off in config.offsets]
        r, w, bound = [], [], []
        for k, X0, off in runs:
            vb = float(clusters.cluster_v0_max(X0, N, k, R, config.gamma))
            dist = float(clusters.cluster_distance(X0, N, k))
            speed = float(np.sqrt(off * vb * N**2 / (k * (N - k))))
            r.append([dist, 0.0])
            w.append([speed, 0.0])
            bound.append(vb)
        r, w = np.array(r), np.array(w)
        states = [clusters.cluster_state(N, k, r[i], w[i]) for i, (k, _, _) in enumerate(runs)]
        x = np.stack([s[0] for s in states])
        v = np.stack([s[1] for s in states])
        res, ratio = _final_ratio(x, v, control, config, T)
        twin = [clusters.cluster_state(2, 1, r[i], w[i]) for i in range(len(runs))]
        _, ratio2 = _final_ratio(np.stack([s[0] for s in twin]), np.stack([s[1] for s in twin]),
                                 control, config, T)
        predicted = theory.two_agent_consensus(r, w, kernel_delta=1.0, R=R, gamma=config.gamma)
        for i, (k, X0, off) in enumerate(runs):
            vf = res.v_final[i]
            dev = max(float(np.max(np.sqrt(((g - g.mean(axis=0)) ** 2).sum(axis=-1))))
                      for g in (vf[:k], vf[k:]))
            rows.append({"N": N, "k": k, "R": float(R), "form": form, "X0": X0,
                         "V0": float(res.V[i, 0]), "V0_boundary": bound[i], "offset": off,
                         "t_end": float(T), "V_T": float(res.V[i, -1]),
                         "ratio": float(ratio[i]), "ratio_two_agent": float(ratio2[i]),
                         "rigidity": dev, "predicted": bool(predicted[i]),
                         "consensus": bool(ratio[i] <= config.rel_threshold)})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------- search

def _normalise(x, v, X0, V0):
    """Centre and rescale (B, N, d) states to spreads exactly (X0, V0)."""
    x = x - x.mean(axis=-2, keepdims=True)
    v = v - v.mean(axis=-2, keepdims=True)
    return (x * np.sqrt(X0 / _X(x))[..., None, None], v * np.sqrt(V0 / _V(v))[..., None, None])


def _rotate(e, angle):
    c, s = portable.cos_sin(angle)
    return np.stack([c * e[..., 0] - s * e[..., 1], s * e[..., 0] + c * e[..., 1]], axis=-1)


def _outlier(N, X0, V0):
    """The one-outlier configuration (k = 1, separating along e1) at (X0, V0)."""
    dist = float(clusters.cluster_distance(X0, N, 1))
    speed = float(np.sqrt(V0 * N**2 / (N - 1)))
    return clusters.cluster_state(N, 1, np.array([dist, 0.0]), np.array([speed, 0.0]))


def _family(name, rng, n, N, X0, V0, ref=None):
    """``n`` candidate states of one family and a short description of each.

    ``ref``: the normalised one-outlier configuration ``(x, v)``, each (1, N, d), at
    (X0, V0) (``_normalise`` of ``_outlier``); computed here if not given."""
    if ref is None and name == "outlier + noise":
        ref = _normalise(*(a[None] for a in _outlier(N, X0, V0)), X0, V0)
    xs, vs, what = [], [], []
    for _ in range(n):
        if name == "two clusters":
            k = int(rng.integers(1, N // 2 + 1))
            angle = float(rng.uniform(0.0, np.pi / 2))
            e = np.array([1.0, 0.0])
            x, v = clusters.cluster_state(N, k, e, _rotate(e, angle))
            what.append(f"k={k}, angle={np.degrees(angle):.0f} deg")
        elif name == "several clusters":
            m = int(rng.integers(3, 6))
            label = np.sort(rng.integers(0, m, N))
            cx, cv = rng.normal(size=(m, 2)), rng.normal(size=(m, 2))
            x, v = cx[label], cv[label]
            what.append(f"{m} clusters, sizes {np.bincount(label, minlength=m).tolist()}")
        elif name == "outlier + noise":
            sigma = float(rng.choice([0.01, 0.03, 0.1, 0.3]))
            x = ref[0][0] + sigma * np.sqrt(X0) * rng.normal(size=(N, 2))
            v = ref[1][0] + sigma * np.sqrt(V0) * rng.normal(size=(N, 2))
            what.append(f"sigma={sigma:g}")
        elif name == "several outliers":
            m = int(rng.integers(2, 5))
            e = _rotate(np.array([1.0, 0.0]), rng.uniform(0, 2 * np.pi, m))
            x, v = np.zeros((N, 2)), np.zeros((N, 2))
            x[:m] = e * rng.uniform(0.5, 1.0, (m, 1))
            v[:m] = e * rng.uniform(0.5, 1.0, (m, 1))
            what.append(f"{m} outliers")
        else:
            x, v = rng.uniform(-1, 1, (N, 2)), rng.uniform(-1, 1, (N, 2))
            what.append("uniform")
        xs.append(x)
        vs.append(v)
    x, v = _normalise(np.array(xs), np.array(vs), X0, V0)
    return x, v, what


def _objective(x, v, control, config, V0):
    """Smooth failure objective log(V(T_s)/V0) of each state of a batch."""
    res = simulate(x, v, control, dt=config.dt, t_end=config.screen_t_end,
                   save_every=round(config.screen_t_end / config.dt), store="observables",
                   progress=False)
    return portable.log(res.V[:, -1] / V0)


def _optimise(x0, v0, control, config, X0, V0):
    """L-BFGS ascent of the objective over all positions and velocities."""
    shape = x0.shape
    n = x0.size

    def unpack(z):
        z = z.reshape(-1, 2 * n)
        return _normalise(z[:, :n].reshape(-1, *shape), z[:, n:].reshape(-1, *shape), X0, V0)

    def f_and_grad(z):
        h = config.fd_step * max(1.0, float(np.max(np.abs(z))))
        batch = np.vstack([z, z + h * np.eye(2 * n)])
        vals = _objective(*unpack(batch), control, config, V0)
        return -vals[0], -(vals[1:] - vals[0]) / h

    z0 = np.concatenate([x0.ravel(), v0.ravel()])
    # the engine's fixed-order L-BFGS (scipy's takes its inner products from BLAS,
    # whose order depends on the CPU); scipy's default gradient tolerance 1e-5
    z, history, _ = lbfgs.minimize(f_and_grad, z0, iterations=config.maxiter, gtol=1e-5,
                                   evaluations=3 * config.maxiter)
    x, v = unpack(z)
    return x[0], v[0], len(history)


def search(config: WorstConfig):
    """(table of scored and labelled candidates, best state below the cluster bound).

    "Best" is the candidate other than the one-outlier reference with the largest
    objective gain over that reference at its point, among points with ``f < 1``."""
    N = config.N
    rows, best = [], None
    for p, (R, form, X0, f, opt) in enumerate(config.search_points()):
        control = Local(R=R, gamma=config.gamma, form=form)
        v_thm = float(theory.local_v0_max(X0, N, R, config.gamma))
        v_cl = float(clusters.cluster_bound(X0, N, R, config.gamma))
        V0 = v_thm + f * (v_cl - v_thm)
        ref_x, ref_v = _normalise(*(a[None] for a in _outlier(N, X0, V0)), X0, V0)
        xs, vs, fams, what = [], [], [], []
        for q, fam in enumerate(FAMILIES):
            rng = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(p, q)))
            x, v, w = _family(fam, rng, config.per_family, N, X0, V0, (ref_x, ref_v))
            xs.append(x)
            vs.append(v)
            fams += [fam] * len(w)
            what += w
        x, v = np.concatenate(xs), np.concatenate(vs)
        score = _objective(x, v, control, config, V0)
        ref_score = float(_objective(ref_x, ref_v, control, config, V0)[0])
        order = np.argsort(-score, kind="stable")
        top, rest = order[:config.keep], order[config.keep:]
        cand_x, cand_v = [x[top], ref_x], [v[top], ref_v]
        cand = [(fams[i], what[i], float(score[i])) for i in top]
        cand.append(("one outlier", "k=1, separating", ref_score))
        if opt:
            ox, ov, nit = _optimise(x[top[0]], v[top[0]], control, config, X0, V0)
            cand_x.append(ox[None])
            cand_v.append(ov[None])
            cand.append(("optimised", f"L-BFGS from best {fams[top[0]]}, {nit} iterations",
                         float(_objective(ox[None], ov[None], control, config, V0)[0])))
        spec = SweepSpec(control, N=N, X0=[X0], V0=[V0], dt=config.dt, t_end=config.t_end,
                         threshold=config.threshold)
        sx, sv = np.concatenate(cand_x), np.concatenate(cand_v)
        labelled = label_states(spec, sx, sv)
        base = {"point": p, "R": float(R), "form": form, "X0": X0, "V0": V0, "fraction": f,
                "V0_theorem": v_thm, "V0_cluster": v_cl}
        for i in rest:
            rows.append({**base, "family": fams[i], "detail": what[i], "objective": float(score[i]),
                         "objective_outlier": ref_score, "labelled": False, "consensus": False,
                         "reason": "", "t_decided": float("nan")})
        for (fam, w, s), lab in zip(cand, labelled):
            rows.append({**base, "family": fam, "detail": w, "objective": s,
                         "objective_outlier": ref_score, "labelled": True,
                         "consensus": lab["consensus"], "reason": lab["reason"],
                         "t_decided": lab["t_decided"]})
        others = [i for i, c in enumerate(cand) if c[0] != "one outlier"]
        j = max(others, key=lambda i: cand[i][2])
        gain = cand[j][2] - ref_score
        if f < 1 and (best is None or gain > best[0]):
            best = (gain, sx[j], sv[j], control, (p, R, form, X0, V0, f, cand[j][0], cand[j][1]))
    table = pd.DataFrame(rows).sort_values(["point", "objective"], ascending=[True, False],
                                           kind="stable").reset_index(drop=True)
    return table, best


def run(config: WorstConfig, data_dir: Path, *, force: bool = False) -> list[Path]:
    """Run both parts unless the logs are current; returns the three log paths."""
    out = paths(config, data_dir)
    if not force and up_to_date(out, config):
        return out
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    meta = {"experiment": config.name, **log_meta(config)}
    logs.write_sweep(str(out[0]), verify(config), meta=meta)
    table, (gain, bx, bv, control, info) = search(config)
    logs.write_sweep(str(out[1]), table, meta=meta)
    res = simulate(bx, bv, control, dt=config.dt, t_end=config.t_end,
                   save_every=config.best_save_every, progress=False)
    keys = ("point", "R", "form", "X0", "V0", "fraction", "family", "detail")
    logs.write_run(str(out[2]), res, meta={**meta, **dict(zip(keys, info)),
                                           "objective_gain": float(gain)})
    return out


def load(config: WorstConfig, data_dir: Path) -> dict:
    """``verify`` and ``search`` tables and the ``best`` run (a logs.RunLog)."""
    p = paths(config, data_dir)
    return {"verify": logs.load_sweep(str(p[0])), "search": logs.load_sweep(str(p[1])),
            "best": logs.load_run(str(p[2]))}


CONFIG = WorstConfig()
QUICK = replace(CONFIG, verify_N=(5,), verify_radii=(0.0, 1.0), verify_t_end=(1200.0, 600.0),
                named=(5, 0.1, 0.0, 6000.0), N=5, points=((0.0, "mean", 0.1, True),),
                fractions=(0.9,), per_family=3, keep=2, maxiter=2, t_end=200.0,
                best_save_every=100)
