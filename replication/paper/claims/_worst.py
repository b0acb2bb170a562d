"""Verdicts and tables of the worst-case study (figures 9 and 10, issue 9).

Pure functions of recorded data (the ``worstcase``, ``growth`` and
``regions20`` logs) and of the closed forms of ``replication.clusters`` and
``replication.theory``; the declarations in ``fig09.py``/``fig10.py`` and the
report section "Beyond the paper: worst-case regions" use them.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .. import clusters, theory
from ..checks import NOT_REPRODUCED, PARTIAL, REPRODUCED, Measured, Verdict, status_of
from ..experiments import growth as _growth
from ._regions import first_failure, grid
from ._text import fmt, table


def verification(frame: pd.DataFrame, rel_threshold: float) -> Verdict:
    """Cluster runs: the label ``V(T) <= rel_threshold V0`` equals the exact criterion."""
    m = Measured()
    agree = frame.predicted == frame.consensus
    for N, sub in frame.groupby("N", sort=True):
        m["runs", f"N={N}"] = len(sub)
        m["mismatches", f"N={N}"] = int((~agree[sub.index]).sum())
        below, above = sub[sub.offset < 1], sub[sub.offset > 1]
        m["max V(T)/V0 below", f"N={N}"] = float(below.ratio.max())
        m["min V(T)/V0 above", f"N={N}"] = float(above.ratio.min())
    m["offsets"] = ", ".join(fmt(o) for o in sorted(frame.offset.unique()))
    m["rel_threshold"] = rel_threshold
    m["max rel. diff. N-agent vs two-agent V(T)/V0"] = float(
        ((frame.ratio - frame.ratio_two_agent).abs() / frame.ratio_two_agent).max())
    m["max intra-cluster velocity deviation at T"] = float(frame.rigidity.max())
    return Verdict(status_of(int(agree.sum()), len(frame)), m,
                   "every N-agent two-cluster run is labelled (V(T) <= rel_threshold V0) as "
                      "the exact two-agent criterion predicts")


def search_points(table_: pd.DataFrame) -> pd.DataFrame:
    """One row per search point: boundaries, best candidate other than the reference,
    its objective gain over the one-outlier configuration, and the labelled outcomes."""
    rows = []
    for p, sub in table_.groupby("point", sort=True):
        first = sub.iloc[0]
        others = sub[sub.family != "one outlier"]
        best = others.loc[others.objective.idxmax()]
        lab = sub[sub.labelled]
        ref = lab[lab.family == "one outlier"].iloc[0]
        rows.append({"point": p, "R": first.R, "form": first.form, "X0": first.X0,
                     "V0": first.V0, "fraction": first.fraction,
                     "V0_theorem": first.V0_theorem, "V0_cluster": first.V0_cluster,
                     "candidates": len(sub), "labelled": len(lab),
                     "best_family": best.family, "best_detail": best.detail,
                     "best_gain": float(best.objective - best.objective_outlier),
                     "failures": int((~lab.consensus).sum()),
                     "outlier_fails": not bool(ref.consensus)})
    return pd.DataFrame(rows)


def search_verdict(table_: pd.DataFrame) -> Verdict:
    """Below the cluster bound nothing labelled fails; above it the one-outlier fails."""
    pts = search_points(table_)
    m = Measured()
    ok = 0
    for r in pts.itertuples():
        panel = f"R={fmt(r.R)} {r.form} X0={fmt(r.X0)} f={fmt(r.fraction)}"
        m["V0", panel] = r.V0
        m["candidates", panel] = r.candidates
        m["labelled failures", panel] = r.failures
        m["best other family", panel] = r.best_family
        m["best objective gain", panel] = r.best_gain
        good = (r.failures == 0) if r.fraction < 1 else r.outlier_fails
        ok += bool(good)
    return Verdict(status_of(ok, len(pts)), m,
                   "at every point between the certified boundary and the cluster bound "
                      "(f < 1) no candidate fails (label V(T) <= 1e-5), and just above the "
                      "cluster bound (f > 1) the one-outlier configuration fails")


def random_boundary(frame: pd.DataFrame, X0: float, level: float) -> tuple:
    """(largest grid V0 below the first grid V0 with p < level, that first V0) in the
    X0 column of a region panel closest to ``X0`` (0 if the first row fails)."""
    g = grid(frame)
    i = int(np.argmin(np.abs(g.X0 - X0)))
    first = float(first_failure(g, level)[i])
    return float(g.V0[g.V0 < first].max(initial=0.0)), first, float(g.X0[i])


NAMED = ((0.0, 0.1), (0.0, 0.5), (2.0, 0.1), (2.0, 1.0))
"""(R, X0) of the named N = 20 points of the report (X0 on figure 7's grids)."""


def three_boundaries(regions20, N: int, gamma: float, form: str = "mean") -> pd.DataFrame:
    """Certified, worst-case and random-sampling boundaries at the NAMED points."""
    rows = []
    for R, X0 in NAMED:
        if (form, R) not in regions20:
            continue
        lo, hi, x_used = random_boundary(regions20[(form, R)], X0, 1.0)
        lo80, _, _ = random_boundary(regions20[(form, R)], X0, 0.8)
        thm = float(theory.local_v0_max(x_used, N, R, gamma))
        cl = float(clusters.cluster_bound(x_used, N, R, gamma))
        rows.append({"N": N, "R": R, "X0": x_used, "theorem": thm, "cluster": cl,
                     "random_100": lo, "random_100_fail": hi, "random_80": lo80,
                     "sharpness": cl / thm, "random_over_cluster": lo / cl})
    return pd.DataFrame(rows)


def growth_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Per (N, X0) of the growth runs: theorem, cluster bound, random 100 % / 80 %."""
    b100 = _growth.boundaries(frame, 1.0).set_index(["N", "X0"])
    b80 = _growth.boundaries(frame, 0.8).set_index(["N", "X0"])
    rows = []
    for (N, X0), r in b100.iterrows():
        thm = float(theory.hhk_v0_max(X0, N))
        cl = float(clusters.cluster_bound(X0, N))
        grid = np.sort(frame[(frame.N == N) & (frame.X0 == X0)].V0.unique())
        above = grid[grid > r.V0] if np.isfinite(r.V0) else grid
        rows.append({"N": int(N), "X0": X0, "theorem": thm, "cluster": cl,
                     "random_100": r.V0, "random_100_fail": float(above[0]) if len(above)
                     else math.inf, "random_80": b80.loc[(N, X0)].V0,
                     "censored": bool(r.censored), "sharpness": cl / thm,
                     "random_over_cluster": r.V0 / cl,
                     "fail_below_theorem": int(((frame.N == N) & (frame.X0 == X0)
                                                & (frame.V0 <= thm) & ~frame.consensus).sum())})
    return pd.DataFrame(rows)


def growth_verdict(frame: pd.DataFrame) -> Verdict:
    """No random run fails inside the certified region, and the random 100 % boundary
    drifts away from the worst case: its ratio to the cluster bound grows from the
    smallest N > 2 to the largest N at every X0."""
    t = growth_table(frame)
    m = Measured()
    for r in t.itertuples():
        panel = f"N={r.N} X0={fmt(r.X0)}"
        m["theorem", panel] = r.theorem
        m["cluster bound", panel] = r.cluster
        m["random 100 %", panel] = r.random_100
        m["random 80 %", panel] = r.random_80
        m["random 100 % / cluster", panel] = r.random_over_cluster
    fails = int(t.fail_below_theorem.sum())
    m["random failures inside the certified region"] = fails
    drift = 0
    X0s = sorted(t.X0.unique())
    for X0 in X0s:
        s = t[(t.X0 == X0) & (t.N > 2)].sort_values("N")
        drift += bool(s.random_over_cluster.iloc[-1] > s.random_over_cluster.iloc[0])
    m["X0 values with growing drift"] = f"{drift}/{len(X0s)}"
    status = REPRODUCED if fails == 0 and drift == len(X0s) else (
        NOT_REPRODUCED if fails and not drift else PARTIAL)
    return Verdict(status, m, "no random run with V0 <= the certified bound fails, and at "
                      "every X0 the random 100 % boundary over the cluster bound is larger at "
                      "the largest N than at the smallest N > 2")


def sharpness_table(Ns=(2, 5, 10, 20, 50, 100, 1000), X0s=(0.01, 0.1, 0.5, 1.0)) -> str:
    """Markdown: clusters.sharpness_factor (uncontrolled) over N and X0, with the limits."""
    rows = [[str(N)] + [fmt(float(clusters.sharpness_factor(X0, N))) for X0 in X0s]
            + [fmt(2 * (N - 1) / N), fmt(4 * ((N - 1) / N) ** 2)] for N in Ns]
    return table(["N"] + [f"X0 = {fmt(x)}" for x in X0s]
                 + ["X0 -> 0: 2(N-1)/N", "X0 -> inf: 4((N-1)/N)^2"], rows)


def upto(lo: float, hi: float) -> str:
    """A random-sampling boundary: the grid value and the first failing grid value."""
    return (f"{fmt(lo)} (first failure {fmt(hi)})" if math.isfinite(hi)
            else f">= {fmt(lo)} (no failure up to the grid top)")
