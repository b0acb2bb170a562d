"""Figure 5 (fig:3): local feedback of growing radius R, uncontrolled -> partial -> total flocking."""
from __future__ import annotations

from typing import Mapping

import numpy as np
from scipy.sparse.csgraph import connected_components

from ...engine.model import distances
from .. import experiments
from ..checks import (NOT_REPRODUCED, PARTIAL, REPRODUCED, Measured, Verdict, median, ordered,
                      panel, quantiles, threshold_value)
from . import Check, Claim, Figure
from ._text import fmt, pct


def clusters(x_final, cut: float) -> tuple[int, np.ndarray]:
    """Single-linkage flocks: connected components of ``r_ij <= cut``; (count, labels)."""
    r = distances(np.asarray(x_final, float))
    n, lab = connected_components(r <= cut, directed=False)
    return int(n), lab


def local_transition(runs: Mapping, radii: Mapping[str, float],
                     thresholds: Mapping | None = None) -> Verdict:
    """Figure 5: no consensus at the smallest R, partial flocking in between, full
    consensus at the largest R.

    * none at R_min: ``V(T) > consensus_V``;
    * full at R_max: ``V(T) <= consensus_V`` and one flock;
    * partial flocking at some intermediate R: ``V(T) > consensus_V`` and
      ``1 < #flocks < #flocks(R_min)`` (flocks: :func:`clusters` with ``cluster_cut``);
    * monotone: the number of flocks never grows with R.

    All four: reproduced.  Both ends right but no partial regime or not monotone:
    partial.  Otherwise not reproduced.
    """
    thr, cut = (threshold_value(k, thresholds) for k in ("consensus_V", "cluster_cut"))
    order = ordered(radii)
    info = {}
    for k in order:
        r = runs[k]
        n, lab = clusters(r.x_final, cut)
        vf = np.asarray(r.v_final, float)
        within = max(float(((vf[lab == c] - vf[lab == c].mean(0)) ** 2).sum(-1).mean())
                     for c in range(n))
        info[k] = {"V_T": float(np.asarray(r.V, float)[-1]), "flocks": n,
                   "largest": float(np.bincount(lab).max() / len(lab)), "within": within}
    lo, hi = order[0], order[-1]
    none_lo = info[lo]["V_T"] > thr
    full_hi = info[hi]["V_T"] <= thr and info[hi]["flocks"] == 1
    partial = [k for k in order[1:-1]
               if info[k]["V_T"] > thr and 1 < info[k]["flocks"] < info[lo]["flocks"]]
    counts = [info[k]["flocks"] for k in order]
    mono = all(a >= b for a, b in zip(counts, counts[1:]))
    if none_lo and full_hi and partial and mono:
        status = REPRODUCED
    elif none_lo and full_hi:
        status = PARTIAL
    else:
        status = NOT_REPRODUCED
    measured = Measured()
    for k in order:
        tag = panel("R", radii[k])
        measured["V_T", tag] = info[k]["V_T"]
        measured["flocks", tag] = info[k]["flocks"]
        measured["largest_flock_share", tag] = info[k]["largest"]
        measured["max_V_within_flock", tag] = info[k]["within"]
    measured["partial_flocking_radii"] = len(partial)
    measured["flock_count_monotone"] = bool(mono)
    return Verdict(status, measured,
                   f"R_min: V(T) > {thr:g}; some intermediate R: V(T) > {thr:g} with "
                   f"1 < #flocks < #flocks(R_min) (flocks = components of r_ij(T) <= {cut:g}); "
                   f"R_max: V(T) <= {thr:g} and one flock; #flocks non-increasing in R")


def ensemble_transition(runs: Mapping, radii: Mapping[str, float],
                        thresholds: Mapping | None = None) -> Verdict:
    """Figure 5 on an ensemble: the transition uncontrolled -> partial -> total flocking.

    Per radius, over the members: share in consensus (``V(T) <= consensus_V``)
    and the number of flocks at T (:func:`clusters`, ``cluster_cut``).
    * uncontrolled at R_min: no member in consensus;
    * total at R_max: every member in consensus in one flock;
    * partial at some intermediate R: the median member is not in consensus and
      has ``1 < flocks < median flocks at R_min``;
    * monotone: the median number of flocks never grows and the consensus share
      never falls as R grows.
    All four: reproduced; both ends: partial; otherwise not reproduced.
    """
    thr, cut = (threshold_value(k, thresholds) for k in ("consensus_V", "cluster_cut"))
    order = ordered(radii)
    info, measured = {}, Measured()
    for k in order:
        r = runs[k]
        VT = np.atleast_2d(np.asarray(r.V, float))[:, -1]
        xf = np.asarray(r.x_final, float).reshape((len(VT),) + np.shape(r.x_final)[-2:])
        fl = np.array([clusters(x, cut)[0] for x in xf])
        share = float(np.mean(VT <= thr))
        info[k] = {"share": share, "median": float(median(fl)),
                   "median_in": bool(median(VT) <= thr),
                   "one": bool(np.all((VT <= thr) & (fl == 1)))}
        tag = panel("R", radii[k])
        measured["members", tag] = len(VT)
        measured["consensus_share", tag] = share
        quantiles(measured, "flocks", tag, fl)
        measured["flocks_q25", tag] = float(np.quantile(fl, 0.25, method="lower"))
        measured["flocks_q75", tag] = float(np.quantile(fl, 0.75, method="lower"))
        measured["median_V_T", tag] = float(median(VT))
    lo, hi = order[0], order[-1]
    none_lo = info[lo]["share"] == 0.0
    full_hi = info[hi]["one"]
    partial = [k for k in order[1:-1] if not info[k]["median_in"]
               and 1 < info[k]["median"] < info[lo]["median"]]
    meds = [info[k]["median"] for k in order]
    shares = [info[k]["share"] for k in order]
    mono = all(a >= b for a, b in zip(meds, meds[1:])) and all(
        a <= b for a, b in zip(shares, shares[1:]))
    measured["partial_flocking_radii"] = len(partial)
    measured["monotone"] = bool(mono)
    status = REPRODUCED if none_lo and full_hi and partial and mono else (
        PARTIAL if none_lo and full_hi else NOT_REPRODUCED)
    return Verdict(status, measured,
                   f"R_min: no member with V(T) <= {thr:g}; R_max: every member in consensus "
                   "in one flock; some intermediate R: median member not in consensus with "
                   "1 < flocks < median flocks at R_min; median flocks non-increasing and "
                   f"consensus share non-decreasing in R (flocks: components of r_ij(T) <= "
                   f"{cut:g}; both ends only: partial)")


R_TRANSITION = Check(
    "R_transition", "Transition with R",
    run=lambda ctx: local_transition(ctx.data(experiments.LOCAL),
                                     {k: c.R for k, c in ctx.cfg(experiments.LOCAL).runs}),
    thresholds=("consensus_V", "cluster_cut"),
    why="caption fig:3: by increasing R the system transits from uncontrolled behaviour, "
        "to partial flocking, up to total flocking")

LOCAL_ENSEMBLE_TRANSITION = Check(
    "local_ensemble_transition", "Transition with R on 100 initial conditions",
    run=lambda ctx: ensemble_transition(
        ctx.data(experiments.LOCAL_ENSEMBLE),
        {k: c.R for k, c, _ in ctx.cfg(experiments.LOCAL_ENSEMBLE).runs}),
    thresholds=("consensus_V", "cluster_cut"),
    why="one initial condition per R could show the transition by luck; the ensemble "
        "gives the distribution of the number of flocks at T per R")

CHECKS = (R_TRANSITION, LOCAL_ENSEMBLE_TRANSITION)


def _key(res) -> str:
    m = res.verdict(R_TRANSITION).measured
    vt = dict(m.series("V_T"))
    e = res.verdict(LOCAL_ENSEMBLE_TRANSITION).measured
    return ("flocks at T / V(T): " + ", ".join(f"{t}: {fmt(n)} / {fmt(vt[t])}"
                                               for t, n in m.series("flocks"))
            + "; ensemble median flocks / consensus share: " + ", ".join(
                f"{t}: {fmt(n)} / {pct(e['consensus_share', t])}"
                for t, n in e.series("flocks_median")))


FIGURE = Figure(
    number=5, label="fig:3", claim="R = 0 uncontrolled -> partial -> total flocking",
    caption="Local feedback control, N = 40, different radii R: by increasing R the system "
            "transits from uncontrolled behaviour, to partial flocking, up to total, fast "
            "flocking.",
    experiments=(experiments.LOCAL,), evidence=(experiments.LOCAL_ENSEMBLE,),
    checks=(R_TRANSITION, LOCAL_ENSEMBLE_TRANSITION), key_number=_key,
    prose="`flocks`: connected components of r_ij(T) <= cluster_cut; `largest_flock_share`: "
          "agents in the largest flock / N; `max_V_within_flock`: largest velocity spread "
          "inside a flock (partial flocking: each flock aligned, flocks not).")

CLAIMS = (
    Claim("R_transition", "Growing R: uncontrolled -> partial flocking -> total flocking",
          "caption fig:3", (5,), (R_TRANSITION, LOCAL_ENSEMBLE_TRANSITION)),
)
