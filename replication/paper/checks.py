"""Verdict arithmetic shared by every claim declaration, and the shared rate fitting.

Every number that decides a verdict lives in :data:`THRESHOLDS` (with the reason
for its value); nothing in the declarations hides another cut-off.  A check
returns a :class:`Verdict`: ``status`` is ``"reproduced"``, ``"partial"`` or
``"not reproduced"``, ``measured`` holds the numbers the status was decided from,
and ``check`` states the rule in words (the report prints it).

Inputs are what :func:`replication.paper.experiments.load` returns: for trajectory
experiments a dict ``label -> RunLog`` (anything with ``t``, ``V`` and, where
needed, ``x``, ``v``, ``x_final``, ``v_final``) plus the parameter each label
stands for.  The verdicts of one figure live with its declaration
(``claims/figNN.py``); those of the region maps shared by figures 6-9 in
``claims/_regions.py``.  The tests feed synthetic data with known answers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import pandas as pd

REPRODUCED, PARTIAL, NOT_REPRODUCED = "reproduced", "partial", "not reproduced"
STATUSES = (REPRODUCED, PARTIAL, NOT_REPRODUCED)

#: Every threshold a verdict depends on: name -> (value, reason for the value).
_THRESHOLDS = {
    "consensus_V": (1e-5, "section 6: \"consensus has been achieved if the final value of V is "
                    "lower or equal to 1e-5\"; the paper's operational label, used everywhere"),
    "rate_floor": (1e-12, "decay rates are fitted to log V up to the first frame below it: V of "
                   "O(1) velocities has absolute round-off ~1e-16 sqrt(V), so above 1e-12 the "
                   "relative error of log V is < 1e-9 (below ~1e-28 V is pure round-off)"),
    "rate_tol": (1e-3, "absolute tolerance (1/time) against a proven rate: RK4 at dt = 0.05 with "
                 "rates <= 3 has a rate error ~1e-5; two orders of margin, far below the gaps "
                 "tested (>= 1e-2)"),
    "position_rtol": (1e-6, "relative slack of the position bound sqrt X(t) <= sqrt X0 + "
                      "sqrt V0 (1 - exp(-k t)) / k: RK4 at dt = 0.05 is accurate to ~1e-8 "
                      "relative on these smooth runs, the bound is exact for no run"),
    "perturbation_effect": (0.5, "a perturbed run tests Theorem perpbound_convergence only when "
                            "the perturbation term of dV/dt, 2 beta |phi| V, reaches at least "
                            "half the feedback term 2 alpha V (at 1e-5 it is below 10 %)"),
    "cluster_cut": (2.0, "flocks at T are the components of r_ij(T) <= cut: inside a flock the "
                    "spacing stays O(1) (sqrt(2 X0) = 1.4 at X0 = 1), flocks that never align "
                    "are O(10 - 100) apart at T = 100"),
    "inside_share": (1.0, "a theorem certifies every initial condition in its region: all runs "
                     "inside must reach consensus, no slack"),
    "sharp_steps": (1.0, "the boundary lies between two grid rows, so the first row above it is "
                    "at most one V0 step away: 1 step means the first row above already fails"),
    "majority": (0.5, "share of sharp columns for a partial instead of not reproduced"),
    "exact_agreement": (0.99, "same standard as the early-decision validation"),
    "validation_agreement": (0.99, "early decisions must give the plain RK4 label in >= 99 % of "
                             "the validation re-runs"),
    "level_full": (1.0, "the 100 % region: cells where every run reached consensus"),
    "level_contour": (0.8, "figure 8 and the paper's text: the 80 % contour"),
}
THRESHOLDS = {k: v for k, (v, _) in _THRESHOLDS.items()}
REASONS = {k: r for k, (_, r) in _THRESHOLDS.items()}


class Measured:
    """Measured values of one check as a tidy table: rows ``(quantity, panel, value)``.

    ``panel`` is the run or panel a value belongs to (``"q=0.1"``, ``"mean,R=1"``),
    ``""`` for a value of the whole check.  ``m[q] = v`` / ``m[q, panel] = v``
    set a value, ``m[q]`` / ``m[q, panel]`` read it, :meth:`series` gives one
    quantity over the panels in insertion order.
    """

    def __init__(self, rows=()):
        self._v: dict = {}
        for q, p, v in rows:
            self[q, p] = v

    @staticmethod
    def _key(key):
        return (key[0], str(key[1])) if isinstance(key, tuple) else (key, "")

    def __setitem__(self, key, value):
        self._v[self._key(key)] = value

    def __getitem__(self, key):
        return self._v[self._key(key)]

    def __contains__(self, key):
        return self._key(key) in self._v

    def __len__(self):
        return len(self._v)

    def rows(self) -> list[tuple]:
        return [(q, p, v) for (q, p), v in self._v.items()]

    def series(self, quantity: str) -> list[tuple[str, object]]:
        """``(panel, value)`` of ``quantity`` over its panels (``""`` excluded)."""
        return [(p, v) for (q, p), v in self._v.items() if q == quantity and p]

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows(), columns=["quantity", "panel", "value"])


@dataclass(frozen=True)
class Verdict:
    """``status`` in :data:`STATUSES`; ``measured``: :class:`Measured` (a dict is
    converted: keys ``quantity`` or ``(quantity, panel)``); ``check``: the rule in words."""

    status: str
    measured: Measured
    check: str
    note: str = ""

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        if not isinstance(self.measured, Measured):
            m = Measured()
            for k, v in dict(self.measured).items():
                m[k] = v
            object.__setattr__(self, "measured", m)


def combine(*verdicts: Verdict) -> str:
    """All reproduced -> reproduced; all not reproduced -> not reproduced; else partial."""
    st = [v.status for v in verdicts]
    if all(s == REPRODUCED for s in st):
        return REPRODUCED
    if all(s == NOT_REPRODUCED for s in st):
        return NOT_REPRODUCED
    return PARTIAL


def panel(name: str, value: float) -> str:
    """The panel tag of a run with parameter ``name = value`` (``"q=0.1"``, ``"R=2"``):
    verdicts write their measured values under it and readers look them up with it."""
    return f"{name}={value:g}"


def status_of(ok: int, total: int) -> str:
    """``ok`` of ``total`` cases pass: all -> reproduced, none -> not reproduced, else partial."""
    return REPRODUCED if ok == total else NOT_REPRODUCED if ok == 0 else PARTIAL


def threshold_value(key: str, thresholds: Mapping | None) -> float:
    return (thresholds or THRESHOLDS)[key]


# =========================================================================== trajectories

def consensus_time(run, threshold: float) -> float:
    """First saved time with ``V <= threshold``, ``inf`` if never."""
    V = np.asarray(run.V, float)
    hit = np.nonzero(V <= threshold)[0]
    return float(np.asarray(run.t, float)[hit[0]]) if hit.size else math.inf


def ordered(values: Mapping[str, float]) -> list[str]:
    return sorted(values, key=lambda k: (float(values[k]), k))


def all_reach_consensus(runs: Mapping, thresholds: Mapping | None = None) -> Verdict:
    """Every run ends with ``V(T) <= consensus_V`` (the paper's label)."""
    thr = threshold_value("consensus_V", thresholds)
    VT = {k: float(np.asarray(r.V, float)[-1]) for k, r in runs.items()}
    ok = {k: v <= thr for k, v in VT.items()}
    n_ok = sum(ok.values())
    status = status_of(n_ok, len(ok))
    measured = Measured(("V_T", k, VT[k]) for k in sorted(VT))
    measured["runs"] = len(VT)
    measured["runs_in_consensus"] = n_ok
    return Verdict(status, measured,
                   f"V(T) <= {thr:g} for every run (all runs: reproduced; none: not reproduced)")


def faster_with(runs: Mapping, values: Mapping[str, float], what: str,
                thresholds: Mapping | None = None) -> Verdict:
    """Consensus time (first saved ``V <= consensus_V``) strictly decreasing in ``values``.

    ``values[label]`` is the parameter of each run (q, alpha).  Ties (equal times
    at the save resolution) give "partial"; any increase gives "not reproduced".
    A run that never reaches consensus has time ``inf``.
    """
    thr = threshold_value("consensus_V", thresholds)
    order = ordered(values)
    times = [consensus_time(runs[k], thr) for k in order]
    strict = all(a > b for a, b in zip(times, times[1:]))
    weak = all(a >= b for a, b in zip(times, times[1:])) and not (
        any(math.isinf(a) and math.isinf(b) for a, b in zip(times, times[1:])))
    status = REPRODUCED if strict else (PARTIAL if weak else NOT_REPRODUCED)
    measured = Measured(("t_consensus", panel(what, values[k]), t) for k, t in zip(order, times))
    return Verdict(status, measured,
                   f"first saved time with V <= {thr:g} strictly decreasing as {what} grows "
                   "(ties: partial; any increase: not reproduced)")


def rate_window(run, floor: float):
    t = np.asarray(run.t, float)
    V = np.asarray(run.V, float)
    below = np.nonzero(~(V >= floor))[0]
    k = int(below[0]) if below.size else len(V)
    return t[:k], V[:k]


def decay_rate(run, floor: float) -> dict:
    """Least-squares rate ``-d log V / dt`` and the smallest frame-to-frame rate, over
    the frames from t = 0 up to the first ``V < floor``."""
    t, V = rate_window(run, floor)
    if len(t) < 2 or np.any(V <= 0):
        return {"fit": math.nan, "min_local": math.nan, "frames": int(len(t)),
                "t_window": float(t[-1]) if len(t) else 0.0}
    lv = np.log(V)
    slope = np.polyfit(t, lv, 1)[0]
    local = -np.diff(lv) / np.diff(t)
    return {"fit": float(-slope), "min_local": float(local.min()), "frames": int(len(t)),
            "t_window": float(t[-1])}


def position_bound(runs: Mapping, kappa: Mapping[str, float], what: Mapping[str, str],
                   thresholds: Mapping | None = None) -> Verdict:
    """X(t) against the bound the proofs use (figures 2 and 4).

    For any dynamics ``d sqrt(X)/dt <= sqrt(V)`` (Cauchy-Schwarz on
    ``dX/dt = (2/N) sum <x_i^perp, v_i^perp>``; the corrected eq. HaHaDecay), and
    a proven decay ``V(t) <= V0 exp(-2 k t)`` gives
    ``sqrt X(t) <= sqrt X0 + sqrt V0 (1 - exp(-k t)) / k``: X stays bounded and
    converges.  ``kappa[label]`` is the proven half-rate ``k`` of each run (leader:
    ``q``; perturbed: ``alpha - beta max(phi, 0)``), ``what[label]`` its panel
    name.  Every saved frame within the bound (relative slack ``position_rtol``)
    for every run: reproduced; otherwise not reproduced.  ``X_T_over_limit`` is
    X(T) over the bound's limit ``(sqrt X0 + sqrt V0 / k)^2``.
    """
    tol = threshold_value("position_rtol", thresholds)
    measured, ok = Measured(), []
    for k in sorted(kappa, key=lambda lab: (float(kappa[lab]), lab)):   # saved frames t > 0
        run, kap = runs[k], float(kappa[k])
        t = np.asarray(run.t, float)
        sX, sV0 = np.sqrt(np.asarray(run.X, float)), math.sqrt(float(np.asarray(run.V)[0]))
        bound = sX[0] + sV0 * (-np.expm1(-kap * t)) / kap if kap > 0 else np.full_like(t, np.inf)
        excess = float(np.max(sX[1:] / bound[1:] - 1.0)) if len(t) > 1 else 0.0
        limit = (sX[0] + sV0 / kap) ** 2 if kap > 0 else math.inf
        measured["k", what[k]] = kap
        measured["max_sqrtX_over_bound", what[k]] = excess + 1.0
        measured["X_T", what[k]] = float(sX[-1] ** 2)
        measured["X_T_over_limit", what[k]] = float(sX[-1] ** 2 / limit)
        ok.append(excess <= tol)
    return Verdict(REPRODUCED if ok and all(ok) else NOT_REPRODUCED, measured,
                   "sqrt X(t) <= sqrt X0 + sqrt V0 (1 - exp(-k t)) / k at every saved frame of "
                   f"every run (relative slack {tol:g}), k the proven half-rate of V")


# =========================================================================== ensembles

def first_hits(t, V, threshold) -> np.ndarray:
    """Per member (rows of V), the first saved time with V <= threshold (inf if none)."""
    hit = V <= threshold
    first = np.argmax(hit, axis=1)
    return np.where(hit.any(axis=1), np.asarray(t, float)[first], math.inf)


def median(a, axis=None):
    """Lower median: a member's own value, so that inf (never) stays inf."""
    return np.quantile(np.asarray(a, float), 0.5, axis=axis, method="lower")


def quantiles(m: Measured, name: str, panel: str, values) -> None:
    a = np.asarray(values, float)
    for q, label in ((0.0, "min"), (0.5, "median"), (1.0, "max")):
        m[f"{name}_{label}", panel] = (float(np.quantile(a, q, method="lower")) if a.size
                                       else math.nan)

