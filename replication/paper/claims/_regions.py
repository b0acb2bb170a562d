"""Verdicts on the region maps shared by figures 6 to 9.

Inputs are the panels of :class:`replication.experiments.regions.RegionData`: a
mapping ``(form, R) -> sweep DataFrame`` (columns ``ix, iv, rep, X0, V0,
consensus, reason, V_decided`` and, for two agents, ``exact``), and
``bound(X0, R)``, the theorem's largest certified V0.  The verdicts of one figure
only live in its declaration (``fig06.py``, ``fig07.py``, ``fig08.py``).

Grid convention of the region maps (``RegionConfig.panels``): the grid points
are ``X0_i = (i + 1) dX``, ``V0_j = (j + 1) dV`` with ``dX = X0_max / n_X`` and
``dV = V0_max / n_V``; point ``(i, j)`` stands for the cell
``[i dX, (i + 1) dX] x [j dV, (j + 1) dV]``, so the cells tile
``[0, X0_max] x [0, V0_max]`` and an area is a number of cells times ``dX dV``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np
import pandas as pd
from scipy import integrate

from ..checks import NOT_REPRODUCED, PARTIAL, REPRODUCED, Measured, Verdict, threshold_value


@dataclass(frozen=True)
class Grid:
    """Probability grid of one sweep panel (see the module docstring for cells)."""

    X0: np.ndarray          # (nX,) grid values
    V0: np.ndarray          # (nV,)
    P: np.ndarray           # (nX, nV) empirical probability
    n: np.ndarray           # (nX, nV) runs per point
    dX: float = field(default=0.0)
    dV: float = field(default=0.0)

    @property
    def X0_max(self) -> float:
        return float(self.X0[-1])

    @property
    def V0_max(self) -> float:
        return float(self.V0[-1])


def grid(frame: pd.DataFrame, column: str = "consensus") -> Grid:
    """The (X0, V0) probability grid of a sweep frame (``column`` averaged per point)."""
    f = frame.assign(_y=frame[column].astype(float))
    t = f.groupby(["ix", "iv"], sort=True).agg(X0=("X0", "first"), V0=("V0", "first"),
                                               p=("_y", "mean"), n=("_y", "size")).reset_index()
    nX, nV = int(t.ix.max()) + 1, int(t.iv.max()) + 1
    P = np.full((nX, nV), np.nan)
    n = np.zeros((nX, nV), int)
    P[t.ix.to_numpy(), t.iv.to_numpy()] = t.p.to_numpy()
    n[t.ix.to_numpy(), t.iv.to_numpy()] = t.n.to_numpy()
    X0 = t.groupby("ix").X0.first().to_numpy(float)
    V0 = t.groupby("iv").V0.first().to_numpy(float)
    return Grid(X0, V0, P, n, float(X0[-1] / nX), float(V0[-1] / nV))


def region_panel(form: str, R: float) -> str:
    """The panel tag of the region map of controller ``form`` and radius ``R`` (``"mean,R=1"``)."""
    return f"{form},R={float(R):g}"


def bound_on(bound: Callable, X0, R):
    return np.asarray(bound(np.asarray(X0, float), float(R)), float)


def panel_keys(frames: Mapping):
    """(form, R) keys of the sweep panels, ordered by form then R."""
    return sorted(frames, key=lambda k: (k[0], float(k[1])))


def inside_share(frames: Mapping, bound: Callable, thresholds: Mapping | None = None,
                 use_exact: bool = False) -> Verdict:
    """Share of runs with ``V0 <= bound(X0, R)`` that reached consensus (must be 1).

    ``bound(X0, R)``: the theorem's largest certified V0.  A failing run is
    *explained by the horizon* when, for two agents (``use_exact``), the exact
    criterion says it converges (it only missed ``V(T) <= consensus_V`` at the finite
    T, whether that was seen at T or proven earlier by the finite-horizon
    ``separated`` bound); for N > 2, where nothing tells what happens after T, only
    when no proof decided it (``reason == "horizon"``: integrated to T).  Status: share
    = 1: reproduced; every failure explained by the horizon: partial; no run
    inside any panel: partial (untested); otherwise not reproduced.
    """
    need = threshold_value("inside_share", thresholds)
    thr = threshold_value("consensus_V", thresholds)
    measured, tot_in, tot_ok, tot_unexplained = Measured(), 0, 0, 0
    for key in panel_keys(frames):
        f = frames[key]
        b = bound_on(bound, f.X0.to_numpy(), key[1])
        ins = f.V0.to_numpy() <= b
        fails = ins & ~f.consensus.to_numpy(bool)
        explained = fails & (f.exact.to_numpy(bool) if use_exact
                             else f.reason.to_numpy() == "horizon")
        tag = region_panel(*key)
        n_in, n_fail = int(ins.sum()), int(fails.sum())
        measured["inside_runs", tag] = n_in
        measured["inside_share", tag] = (n_in - n_fail) / n_in if n_in else math.nan
        if n_fail:
            measured["inside_failures", tag] = n_fail
            measured["inside_failures_horizon", tag] = int(explained.sum())
            measured["fail_max_V0_over_bound", tag] = float((f.V0.to_numpy() / b)[fails].max())
            measured["fail_max_V_T_over_threshold", tag] = float(
                f.V_decided.to_numpy()[fails].max() / thr)
        tot_in += n_in
        tot_ok += n_in - n_fail
        tot_unexplained += n_fail - int(explained.sum())
    share = tot_ok / tot_in if tot_in else math.nan
    measured["inside_runs"] = tot_in
    measured["inside_share"] = share
    if tot_in == 0:
        status = PARTIAL
    elif share >= need:
        status = REPRODUCED
    elif tot_unexplained == 0:
        status = PARTIAL
    else:
        status = NOT_REPRODUCED
    return Verdict(status, measured,
                   f"share of runs with V0 <= theoretical bound reaching V(T) <= {thr:g} "
                   f">= {need:g} (failures all "
                   + ("predicted convergent by the exact criterion" if use_exact
                      else "undecided until T")
                   + ": partial; no run inside: partial, untested)",
                   note="" if tot_in else "no recorded run lies inside the theoretical region")


def bound_reach(frames: Mapping, bound: Callable) -> dict:
    """How far the theoretical region reaches into each grid panel: its largest V0 over
    the panel's X0 values, in units of the panel's lowest V0 (< 1: below every row)."""
    out = {}
    for key in panel_keys(frames):
        f = frames[key]
        top = bound_on(bound, np.unique(f.X0.to_numpy()), key[1]).max()
        out[region_panel(*key)] = float(top / f.V0.min())
    return out


def first_failure(g: Grid, level: float = 1.0) -> np.ndarray:
    """Per X0 column, the lowest grid V0 with probability < level (inf if none)."""
    out = np.full(len(g.X0), math.inf)
    for i in range(len(g.X0)):
        bad = np.nonzero(g.P[i] < level - 1e-12)[0]
        if bad.size:
            out[i] = g.V0[bad[0]]
    return out


def sharpness(frames: Mapping, bound: Callable, thresholds: Mapping | None = None) -> Verdict:
    """Two agents: does empirical failure start right above the theoretical boundary?

    For every X0 column whose boundary lies inside the grid (``bound < V0_max``),
    ``gap = (lowest V0 with p < 1 - bound) / dV`` in V0 grid steps.  The column
    is sharp when ``0 < gap <= sharp_steps``: no grid point below the boundary
    fails (from below) and the first one above it already does (from above).
    All columns sharp: reproduced; a majority: partial; otherwise not reproduced.
    """
    steps, maj = threshold_value("sharp_steps", thresholds), threshold_value("majority", thresholds)
    measured, n_col, n_sharp, n_below, n_above, gaps_all = Measured(), 0, 0, 0, 0, []
    for key in panel_keys(frames):
        g = grid(frames[key])
        b = bound_on(bound, g.X0, key[1])
        ff = first_failure(g, 1.0)
        use = b < g.V0_max
        gaps = (ff[use] - b[use]) / g.dV
        below, above = gaps <= 0, gaps > steps
        tag = region_panel(*key)
        measured["columns", tag] = int(use.sum())
        measured["sharp_columns", tag] = int((~below & ~above).sum())
        measured["failing_below", tag] = int(below.sum())
        measured["late_above", tag] = int(above.sum())
        measured["max_gap_steps", tag] = float(gaps.max()) if gaps.size else math.nan
        measured["min_gap_steps", tag] = float(gaps.min()) if gaps.size else math.nan
        n_col += int(use.sum())
        n_sharp += int((~below & ~above).sum())
        n_below += int(below.sum())
        n_above += int(above.sum())
        gaps_all.extend(gaps.tolist())
    measured["columns"] = n_col
    measured["sharp_columns"] = n_sharp
    measured["failing_below"] = n_below
    measured["late_above"] = n_above
    measured["max_gap_steps"] = float(max(gaps_all)) if gaps_all else math.nan
    measured["min_gap_steps"] = float(min(gaps_all)) if gaps_all else math.nan
    share = n_sharp / n_col if n_col else 0.0
    if n_col and n_sharp == n_col:
        status = REPRODUCED
    else:
        status = PARTIAL if share >= maj else NOT_REPRODUCED
    return Verdict(status, measured,
                   f"in every X0 column the lowest grid V0 with empirical probability < 1 lies "
                   f"above the theoretical boundary (none fails below it) and at most "
                   f"{steps:g} V0 grid step(s) above it (a majority >= {maj:g} of the columns: "
                   "partial)")


def theory_area(bound: Callable, R: float, X0_max: float, V0_max: float = math.inf,
                kinks=()) -> float:
    """``int_0^{X0_max} min(bound(X0, R), V0_max) dX0`` (quadrature split at ``kinks``)."""
    pts = sorted({0.0, float(X0_max), *[float(k) for k in kinks if 0 < k < X0_max]})

    def f(x):
        return min(float(bound_on(bound, x, R)), V0_max)

    return float(sum(integrate.quad(f, a, b, limit=400, epsabs=1e-13, epsrel=1e-10)[0]
                     for a, b in zip(pts[:-1], pts[1:])))


def conservative(frames: Mapping, bound: Callable, form: str, kink: Callable = lambda R: (),
                 thresholds: Mapping | None = None) -> Verdict:
    """Figure 7: the theoretical region is contained in and smaller than the empirical one.

    Per panel of ``form``: ``area_theory`` = :func:`theory_area` clipped to the grid;
    ``area_100`` / ``area_80`` = (number of cells with p = 1 / p >= 0.8) x dX dV;
    ratios to ``area_theory``.  ``grid_points_inside`` counts the grid points with
    ``V0 <= bound(X0)``; only where there are some can the grid test containment
    (``contained``: in every X0 column the lowest grid V0 with p < 1 lies above
    ``bound(X0_i)``), otherwise ``contained`` is "untested" (containment then
    rests on the runs placed inside the region, :func:`inside_share`).  A panel
    is conservative when ``area_100 > area_theory`` and it is not tested as
    uncontained.  All panels: reproduced; some: partial; none: not reproduced.
    """
    full, lev = (threshold_value(k, thresholds) for k in ("level_full", "level_contour"))
    measured, good, untested = Measured(), 0, 0
    keys = [k for k in panel_keys(frames) if k[0] == form]
    for key in keys:
        R = float(key[1])
        g = grid(frames[key])
        cell = g.dX * g.dV
        a_th = theory_area(bound, R, g.X0_max, g.V0_max, kink(R))
        a100 = float((g.P >= full - 1e-12).sum() * cell)
        a80 = float((g.P >= lev - 1e-12).sum() * cell)
        b = bound_on(bound, g.X0, R)
        n_in = int((g.V0[None, :] <= b[:, None]).sum())
        contained = bool(np.all(first_failure(g, full) > b))
        tag = region_panel(form, R)
        measured["area_theory", tag] = a_th
        measured["area_100", tag] = a100
        measured["area_80", tag] = a80
        measured["ratio_100", tag] = a100 / a_th if a_th > 0 else math.inf
        measured["ratio_80", tag] = a80 / a_th if a_th > 0 else math.inf
        measured["grid_points_inside", tag] = n_in
        measured["contained", tag] = contained if n_in else "untested"
        untested += not n_in
        good += (contained or not n_in) and a100 > a_th
    measured["conservative_panels"] = good
    measured["panels"] = len(keys)
    measured["containment_untested_panels"] = untested
    status = REPRODUCED if keys and good == len(keys) else (PARTIAL if good else NOT_REPRODUCED)
    return Verdict(status, measured,
                   "every panel: the p = 1 cells cover more area than the theoretical region "
                   "within the grid, and where grid points lie under the theoretical boundary, "
                   "the lowest grid V0 with p < 1 in each X0 column lies above it (some panels: "
                   "partial)",
                   note=(f"containment is untested on the grid in {untested} of {len(keys)} "
                         "panels (no grid point under the boundary); there it rests on the runs "
                         "placed inside the region" if untested else ""))

