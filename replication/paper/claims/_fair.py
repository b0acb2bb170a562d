"""Comparisons at equal information (issue 23), shared by figures 11 and 13.

A strategy is judged only against the rivals that use the same information: a
decentralised control of radius R against the local feedbacks of radius R, a
centralised one against the centralised feedbacks.  The inputs are wide tables,
one row per member and one column per strategy (:func:`wide`); a strategy that ran
on a subset of the members (receding horizon) is compared on that subset only.
"""
from __future__ import annotations

import numpy as np
import pandas as pd


def wide(runs: pd.DataFrame, column: str) -> pd.DataFrame:
    """member x strategy table of ``column`` (strategies in recorded order; NaN where a
    strategy did not run on a member)."""
    order = list(dict.fromkeys(runs.strategy))
    return runs.pivot(index="member", columns="strategy", values=column)[order]


def _members(table: pd.DataFrame, candidate: str) -> pd.Index:
    return table.index[table[candidate].notna()]


def consensus_cover(V_T: pd.DataFrame, candidate: str, rivals, threshold: float) -> dict:
    """Members (of the candidate's) where some rival reaches ``V(T) <= threshold``, and
    how many of them the candidate misses; the candidate's and each rival's share."""
    rows = _members(V_T, candidate)
    reached = V_T.loc[rows, [candidate, *rivals]] <= threshold
    some = reached[list(rivals)].any(axis=1)
    return {"members": len(rows), "rival_reaches": int(some.sum()),
            "misses": int((some & ~reached[candidate]).sum()),
            "share": float(reached[candidate].mean()) if len(rows) else np.nan,
            "rival_shares": {r: float(reached[r].mean()) for r in rivals}}


def cost_less(J: pd.DataFrame, candidate: str, rivals) -> dict:
    """The candidate's median J against each rival's median (same members), and the
    members where it costs less than the cheapest rival of that member."""
    rows = _members(J, candidate)
    sub = J.loc[rows]
    best = sub[list(rivals)].min(axis=1)
    medians = {r: float(sub[r].median()) for r in rivals}
    cand = float(sub[candidate].median())
    return {"members": len(rows), "median": cand, "rival_medians": medians,
            "median_below_every_rival": bool(all(cand < m for m in medians.values())),
            "members_below_best": int((sub[candidate] < best).sum()),
            "median_relative_saving": float((1.0 - sub[candidate] / best).median())}


def gap_share(J: pd.DataFrame, candidate: str, rivals, optimum: str) -> pd.Series:
    """Per member, the share of the gap between the cheapest rival and the optimum that
    the candidate closes: ``(J_best - J) / (J_best - J_opt)`` (1: it reaches the optimum,
    0: no better than the best rival, negative: worse).  Members where the best rival
    is already optimal (no gap) are left out."""
    rows = _members(J, candidate)
    sub = J.loc[rows]
    best = sub[list(rivals)].min(axis=1)
    gap = best - sub[optimum]
    keep = gap > 0
    return ((best - sub[candidate]) / gap)[keep]


def front(rows: pd.DataFrame, threshold: float, members=None) -> pd.DataFrame:
    """One point per (family, value) of a fronts table (``experiments/fronts.py``):
    ``share`` (fraction of the members with ``V(T) <= threshold``), ``median_J`` and
    ``members``, on ``members`` only if given; sorted by family (recorded order), value."""
    if members is not None:
        rows = rows[rows.member.isin(members)]
    order = list(dict.fromkeys(rows.family))
    pts = (rows.assign(_hit=rows.V_T <= threshold)
           .groupby(["family", "value"], sort=True)
           .agg(role=("role", "first"), share=("_hit", "mean"), median_J=("J", "median"),
                members=("member", "nunique")).reset_index())
    pts["_o"] = pts.family.map(order.index)
    return pts.sort_values(["_o", "value"]).drop(columns="_o").reset_index(drop=True)


def dominated(candidate: pd.DataFrame, rivals: pd.DataFrame) -> pd.Series:
    """For each rival point (rows of ``rivals``, columns ``share`` and ``median_J``):
    whether some candidate point dominates it (Pareto: share at least as high and
    median J no higher, one of them strictly).  Equal points do not dominate."""
    s, J = candidate.share.to_numpy(float), candidate.median_J.to_numpy(float)

    def beaten(r):
        weak = (s >= r.share) & (J <= r.median_J)
        return bool((weak & ((s > r.share) | (J < r.median_J))).any())
    return pd.Series([beaten(r) for r in rivals.itertuples()], index=rivals.index, dtype=bool)
