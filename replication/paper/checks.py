"""Verdicts on the paper's claims, each a pure function of recorded data.

Every number that decides a verdict lives in :data:`THRESHOLDS` (with the reason
for its value); nothing below hides another cut-off.  A check returns a
:class:`Verdict`: ``status`` is ``"reproduced"``, ``"partial"`` or ``"not
reproduced"``, ``measured`` holds the numbers the status was decided from, and
``check`` states the rule in words (the report prints it).

Inputs are what :func:`replication.experiments.load` returns: for trajectory
experiments a dict ``label -> RunLog`` (anything with ``t``, ``V`` and, where
needed, ``x``, ``v``, ``x_final``, ``v_final``) plus the parameter each label
stands for; for region experiments a dict ``(form, R) -> sweep DataFrame``
(columns ``ix, iv, rep, X0, V0, consensus, reason, V_decided`` and, for two
agents, ``exact``).  The tests feed synthetic data with known answers.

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
from scipy import integrate as _integrate
from scipy.sparse.csgraph import connected_components

from ..engine import controls as C
from ..engine.model import distances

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


def _thr(key: str, thresholds: Mapping | None) -> float:
    return (thresholds or THRESHOLDS)[key]


# =========================================================================== trajectories

def consensus_time(run, threshold: float) -> float:
    """First saved time with ``V <= threshold``, ``inf`` if never."""
    V = np.asarray(run.V, float)
    hit = np.nonzero(V <= threshold)[0]
    return float(np.asarray(run.t, float)[hit[0]]) if hit.size else math.inf


def _ordered(values: Mapping[str, float]) -> list[str]:
    return sorted(values, key=lambda k: (float(values[k]), k))


def all_reach_consensus(runs: Mapping, thresholds: Mapping | None = None) -> Verdict:
    """Every run ends with ``V(T) <= consensus_V`` (the paper's label)."""
    thr = _thr("consensus_V", thresholds)
    VT = {k: float(np.asarray(r.V, float)[-1]) for k, r in runs.items()}
    ok = {k: v <= thr for k, v in VT.items()}
    n_ok = sum(ok.values())
    status = REPRODUCED if n_ok == len(ok) else (NOT_REPRODUCED if n_ok == 0 else PARTIAL)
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
    thr = _thr("consensus_V", thresholds)
    order = _ordered(values)
    times = [consensus_time(runs[k], thr) for k in order]
    strict = all(a > b for a, b in zip(times, times[1:]))
    weak = all(a >= b for a, b in zip(times, times[1:])) and not (
        any(math.isinf(a) and math.isinf(b) for a, b in zip(times, times[1:])))
    status = REPRODUCED if strict else (PARTIAL if weak else NOT_REPRODUCED)
    measured = Measured(("t_consensus", f"{what}={values[k]:g}", t) for k, t in zip(order, times))
    return Verdict(status, measured,
                   f"first saved time with V <= {thr:g} strictly decreasing as {what} grows "
                   "(ties: partial; any increase: not reproduced)")


def _rate_window(run, floor: float):
    t = np.asarray(run.t, float)
    V = np.asarray(run.V, float)
    below = np.nonzero(~(V >= floor))[0]
    k = int(below[0]) if below.size else len(V)
    return t[:k], V[:k]


def decay_rate(run, floor: float) -> dict:
    """Least-squares rate ``-d log V / dt`` and the smallest frame-to-frame rate, over
    the frames from t = 0 up to the first ``V < floor``."""
    t, V = _rate_window(run, floor)
    if len(t) < 2 or np.any(V <= 0):
        return {"fit": math.nan, "min_local": math.nan, "frames": int(len(t)),
                "t_window": float(t[-1]) if len(t) else 0.0}
    lv = np.log(V)
    slope = np.polyfit(t, lv, 1)[0]
    local = -np.diff(lv) / np.diff(t)
    return {"fit": float(-slope), "min_local": float(local.min()), "frames": int(len(t)),
            "t_window": float(t[-1])}


def proven_rate_respected(runs: Mapping, values: Mapping[str, float], what: str,
                          gain: float = 2.0, thresholds: Mapping | None = None,
                          bound_name: str = "proven") -> Verdict:
    """Measured decay of V against the rate ``gain * value`` (leader: ``2 q``).

    The bound ``V(t) <= V(s) exp(-2 q (t - s))`` holds from every state (the system
    is autonomous), so it must hold between any two saved frames: the smallest
    frame-to-frame rate must be ``>= 2 q - rate_tol`` (reproduced).  If only the
    least-squares rate respects it: partial.  Otherwise: not reproduced.
    """
    floor, tol = _thr("rate_floor", thresholds), _thr("rate_tol", thresholds)
    measured, ok_local, ok_fit = Measured(), [], []
    for k in _ordered(values):
        r = decay_rate(runs[k], floor)
        bound = gain * float(values[k])
        tag = f"{what}={values[k]:g}"
        measured["rate_fit", tag] = r["fit"]
        measured["rate_min_local", tag] = r["min_local"]
        measured[f"rate_{bound_name}", tag] = bound
        ok_local.append(r["min_local"] >= bound - tol)
        ok_fit.append(r["fit"] >= bound - tol)
    status = REPRODUCED if all(ok_local) else (PARTIAL if all(ok_fit) else NOT_REPRODUCED)
    return Verdict(status, measured,
                   f"-d log V/dt over the frames with V >= {floor:g}: smallest frame-to-frame "
                   f"rate >= {gain:g} {what} - {tol:g} for every run (only the least-squares "
                   "rate: partial)")


def perturbation_stats(run, control, floor: float) -> dict:
    """Size of the structured perturbation along a recorded run.

    Over the saved frames with ``V >= floor`` (below that v_perp is round-off):
    ``ell`` = max over frames and agents of ``|Delta_i| / |v_i^perp|`` (the
    hypothesis of the last theorem of section 3), ``norm_ratio`` = max over frames
    of ``|Delta| / |v^perp|`` (all agents), and ``phi`` = max over frames of
    ``-sum <Delta_i, v_i^perp> / sum |v_i^perp|^2`` (eq. smallerror with the
    section 6 sign ``-beta Delta``; negative means the perturbation helps).
    """
    t, V = _rate_window(run, floor)
    x = np.asarray(run.x, float)[: len(t)]
    v = np.asarray(run.v, float)[: len(t)]
    D = control.perturbation(x, v, distances(x))
    vp = v - v.mean(axis=-2, keepdims=True)
    nvp = np.linalg.norm(vp, axis=-1)
    nD = np.linalg.norm(D, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        per = np.where(nvp > 0, nD / np.where(nvp > 0, nvp, 1.0), 0.0)
    norm_ratio = np.linalg.norm(D.reshape(len(t), -1), axis=1) / np.linalg.norm(
        vp.reshape(len(t), -1), axis=1)
    phi = -np.einsum("tik,tik->t", D, vp) / np.einsum("tik,tik->t", vp, vp)
    return {"ell": float(per.max()), "norm_ratio": float(norm_ratio.max()),
            "phi": float(phi.max()), "phi_abs": float(np.abs(phi).max()), "frames": int(len(t))}


def perturbed_rates(runs: Mapping, controls: Mapping[str, C.Perturbed],
                    thresholds: Mapping | None = None) -> Verdict:
    """Measured decay rate against ``2 alpha`` (total feedback with gain alpha).

    Section 6 has no proven rate for this control (its weights are not symmetric);
    at eps = 1e-5 the perturbation is small, so the expectation is the total
    feedback rate ``2 alpha``.  Beside it we report the rate that the last theorem
    of section 3 / Theorem perpbound_convergence would give with the measured
    perturbation, ``2 (alpha - beta max(phi, 0))`` (valid if ``phi < alpha/beta``
    at all times; we only see the saved frames).  Status: smallest frame-to-frame
    rate ``>= 2 alpha - rate_tol`` for every alpha: reproduced; only
    ``>= 2 (alpha - beta phi) - rate_tol``: partial; else not reproduced.
    """
    floor, tol = _thr("rate_floor", thresholds), _thr("rate_tol", thresholds)
    measured, ok_total, ok_theorem, effect = Measured(), [], [], {}
    values = {k: c.alpha for k, c in controls.items()}
    for k in _ordered(values):
        ctl = controls[k]
        r = decay_rate(runs[k], floor)
        p = perturbation_stats(runs[k], ctl, floor)
        tag = f"alpha={ctl.alpha:g}"
        proven = 2.0 * (ctl.alpha - ctl.beta * max(p["phi"], 0.0))
        measured["rate_fit", tag] = r["fit"]
        measured["rate_min_local", tag] = r["min_local"]
        measured["rate_total_feedback", tag] = 2.0 * ctl.alpha
        measured["rate_theorem_with_measured_phi", tag] = proven
        measured["ell_max", tag] = p["ell"]
        measured["norm_ratio_max", tag] = p["norm_ratio"]
        measured["phi_max", tag] = p["phi"]
        measured["abs_phi_max", tag] = p["phi_abs"]
        measured["alpha_over_beta", tag] = ctl.alpha / ctl.beta if ctl.beta else math.inf
        measured["effect", tag] = effect[k] = _effect(ctl, p)
        ok_total.append(r["min_local"] >= 2.0 * ctl.alpha - tol)
        ok_theorem.append(r["min_local"] >= proven - tol)
    status = REPRODUCED if all(ok_total) else (PARTIAL if all(ok_theorem) else NOT_REPRODUCED)
    need = _thr("perturbation_effect", thresholds)
    weak = max(effect.values(), default=0.0) < need
    return Verdict(status, measured,
                   f"smallest frame-to-frame rate of V (frames with V >= {floor:g}) >= "
                   f"2 alpha - {tol:g} for every alpha (only >= 2 (alpha - beta phi): partial)",
                   note=(f"the perturbation was too weak to test the perturbed theorem: its term "
                         f"in dV/dt is at most {max(effect.values()):.2g} of the feedback term "
                         f"(`effect` = beta max|phi| / alpha < {need:g} for every alpha), so these "
                         "runs are total feedback with gain alpha" if weak else ""))


def _effect(ctl, stats) -> float:
    """Perturbation term over feedback term in dV/dt: beta max|phi| / alpha (eq. smallerror)."""
    return ctl.beta * stats["phi_abs"] / ctl.alpha if ctl.alpha else math.inf


def perturbed_theorem(runs: Mapping, controls: Mapping, thresholds: Mapping | None = None
                      ) -> Verdict:
    """Theorem perpbound_convergence on runs where the perturbation matters.

    Per run (``controls[label]``: its Perturbed control), over the saved frames
    with ``V >= rate_floor``: ``phi`` of eq. smallerror (:func:`perturbation_stats`),
    the hypothesis ``max phi < alpha / beta``, the theorem's rate
    ``2 (alpha - beta max(phi, 0))`` against the smallest frame-to-frame rate of
    V, and ``effect`` = beta max|phi| / alpha.  Every run strong (effect >=
    perturbation_effect), inside the hypothesis, at or above the rate and in
    consensus at T: reproduced.  A run too weak or outside the hypothesis:
    partial (the theorem is not tested there).  A run inside the hypothesis
    below the rate or not in consensus: not reproduced.
    """
    floor, tol, thr, need = (_thr(k, thresholds) for k in
                             ("rate_floor", "rate_tol", "consensus_V", "perturbation_effect"))
    measured, untested, failed = Measured(), 0, 0
    for k in _ordered({k: c.alpha for k, c in controls.items()}):
        ctl = controls[k]
        r, p = decay_rate(runs[k], floor), perturbation_stats(runs[k], ctl, floor)
        proven = 2.0 * (ctl.alpha - ctl.beta * max(p["phi"], 0.0))
        hyp = p["phi"] < (ctl.alpha / ctl.beta if ctl.beta else math.inf)
        eff = _effect(ctl, p)
        VT = float(np.asarray(runs[k].V, float)[-1])
        tag = f"alpha={ctl.alpha:g}"
        measured["effect", tag] = eff
        measured["phi_max", tag] = p["phi"]
        measured["alpha_over_beta", tag] = ctl.alpha / ctl.beta if ctl.beta else math.inf
        measured["rate_min_local", tag] = r["min_local"]
        measured["rate_theorem", tag] = proven
        measured["rate_total_feedback", tag] = 2.0 * ctl.alpha
        measured["ell_max", tag] = p["ell"]
        measured["V_T", tag] = VT
        if eff < need or not hyp:
            untested += 1
        elif r["min_local"] < proven - tol or VT > thr:
            failed += 1
    measured["untested_runs"] = untested
    status = NOT_REPRODUCED if failed else (PARTIAL if untested else REPRODUCED)
    return Verdict(status, measured,
                   f"for every run with beta max|phi| / alpha >= {need:g} and max phi < alpha / "
                   f"beta (the theorem's hypothesis on the saved frames): smallest frame-to-frame "
                   f"rate of V >= 2 (alpha - beta max(phi, 0)) - {tol:g} and V(T) <= {thr:g} "
                   "(runs too weak or outside the hypothesis: partial, untested)")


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
    tol = _thr("position_rtol", thresholds)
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
    thr, cut = _thr("consensus_V", thresholds), _thr("cluster_cut", thresholds)
    order = _ordered(radii)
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
        tag = f"R={radii[k]:g}"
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


# =========================================================================== ensembles

def _first_hits(t, V, threshold) -> np.ndarray:
    """Per member (rows of V), the first saved time with V <= threshold (inf if none)."""
    hit = V <= threshold
    first = np.argmax(hit, axis=1)
    return np.where(hit.any(axis=1), np.asarray(t, float)[first], math.inf)


def _median(a, axis=None):
    """Lower median: a member's own value, so that inf (never) stays inf."""
    return np.quantile(np.asarray(a, float), 0.5, axis=axis, method="lower")


def _quantiles(m: Measured, name: str, panel: str, values) -> None:
    a = np.asarray(values, float)
    for q, label in ((0.0, "min"), (0.5, "median"), (1.0, "max")):
        m[f"{name}_{label}", panel] = (float(np.quantile(a, q, method="lower")) if a.size
                                       else math.nan)


def ensemble_consensus(runs: Mapping, values: Mapping[str, float], what: str,
                       gain: float = 2.0, thresholds: Mapping | None = None) -> Verdict:
    """Every member of a seeded ensemble reaches consensus, and V respects the proven
    decay ``V(t) <= V0 exp(-gain * value * t)`` at every saved frame.

    ``runs[label]``: a batched run (``V`` of shape (members, frames)); the horizon of
    each setting is where that bound forces ``V <= consensus_V`` for every member,
    so consensus by T is the bound's prediction.  Frames with ``V < rate_floor``
    (round-off) are not compared.  Reports the distribution (min / median / max)
    of the consensus times.  All members in consensus and the bound held:
    reproduced; all in consensus only: partial; otherwise not reproduced.
    """
    thr, floor, tol = (_thr(k, thresholds) for k in ("consensus_V", "rate_floor", "rate_tol"))
    measured, all_in, bound_ok = Measured(), True, True
    for k in _ordered(values):
        r = runs[k]
        t, V = np.asarray(r.t, float), np.atleast_2d(np.asarray(r.V, float))
        tag = f"{what}={values[k]:g}"
        bound = V[:, :1] * np.exp(-(gain * float(values[k]) - tol) * t)[None, :]
        use = (V >= floor) & (t > 0)[None, :]
        ratio = float(np.max(np.where(use, V / bound, 0.0)))
        times = _first_hits(t, V, thr)
        n_ok = int(np.isfinite(times).sum())
        measured["members", tag] = V.shape[0]
        measured["in_consensus", tag] = n_ok
        measured["T", tag] = float(t[-1])
        _quantiles(measured, "t_consensus", tag, times)
        measured["max_V_over_bound", tag] = ratio
        all_in &= n_ok == V.shape[0]
        bound_ok &= ratio <= 1.0
    status = REPRODUCED if all_in and bound_ok else (PARTIAL if all_in else NOT_REPRODUCED)
    return Verdict(status, measured,
                   f"every member reaches V <= {thr:g} by T, and V(t) <= V0 exp(-({gain:g} "
                   f"{what} - {tol:g}) t) at every saved frame with V >= {floor:g} (consensus "
                   "only: partial)")


def ensemble_ordering(runs: Mapping, values: Mapping[str, float], what: str,
                      thresholds: Mapping | None = None) -> Verdict:
    """A weaker control is slower on every member of an ensemble (same members for
    every setting): per member, the consensus time strictly decreases as ``what``
    grows.  Every member: reproduced; only the median times strictly decreasing:
    partial; otherwise not reproduced."""
    thr = _thr("consensus_V", thresholds)
    order = _ordered(values)
    T = np.stack([_first_hits(runs[k].t, np.atleast_2d(np.asarray(runs[k].V, float)), thr)
                  for k in order])                       # (settings, members)
    strict = np.all(T[:-1] > T[1:], axis=0) & np.all(np.isfinite(T), axis=0)
    med = _median(T, axis=1)
    med_ok = bool(np.all(med[:-1] > med[1:]))
    measured = Measured()
    for k, m in zip(order, med):
        measured["t_consensus_median", f"{what}={values[k]:g}"] = float(m)
    measured["members"] = int(T.shape[1])
    measured["members_strictly_ordered"] = int(strict.sum())
    status = REPRODUCED if strict.all() else (PARTIAL if med_ok else NOT_REPRODUCED)
    return Verdict(status, measured,
                   f"for every member the first saved time with V <= {thr:g} strictly decreases "
                   f"as {what} grows (only the medians: partial)")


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
    thr, cut = _thr("consensus_V", thresholds), _thr("cluster_cut", thresholds)
    order = _ordered(radii)
    info, measured = {}, Measured()
    for k in order:
        r = runs[k]
        VT = np.atleast_2d(np.asarray(r.V, float))[:, -1]
        xf = np.asarray(r.x_final, float).reshape((len(VT),) + np.shape(r.x_final)[-2:])
        fl = np.array([clusters(x, cut)[0] for x in xf])
        share = float(np.mean(VT <= thr))
        info[k] = {"share": share, "median": float(_median(fl)),
                   "median_in": bool(_median(VT) <= thr),
                   "one": bool(np.all((VT <= thr) & (fl == 1)))}
        tag = f"R={radii[k]:g}"
        measured["members", tag] = len(VT)
        measured["consensus_share", tag] = share
        _quantiles(measured, "flocks", tag, fl)
        measured["flocks_q25", tag] = float(np.quantile(fl, 0.25, method="lower"))
        measured["flocks_q75", tag] = float(np.quantile(fl, 0.75, method="lower"))
        measured["median_V_T", tag] = float(_median(VT))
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


# =========================================================================== region maps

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


def _bound_on(bound: Callable, X0, R):
    return np.asarray(bound(np.asarray(X0, float), float(R)), float)


def _panels(frames: Mapping):
    """(form, R) keys of the sweep panels, ordered by form then R."""
    return sorted((k for k in frames if isinstance(k, tuple)), key=lambda k: (k[0], float(k[1])))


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
    need = _thr("inside_share", thresholds)
    thr = _thr("consensus_V", thresholds)
    measured, tot_in, tot_ok, tot_unexplained = Measured(), 0, 0, 0
    for key in _panels(frames):
        f = frames[key]
        b = _bound_on(bound, f.X0.to_numpy(), key[1])
        ins = f.V0.to_numpy() <= b
        fails = ins & ~f.consensus.to_numpy(bool)
        explained = fails & (f.exact.to_numpy(bool) if use_exact
                             else f.reason.to_numpy() == "horizon")
        tag = f"{key[0]},R={float(key[1]):g}"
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
    for key in _panels(frames):
        f = frames[key]
        top = _bound_on(bound, np.unique(f.X0.to_numpy()), key[1]).max()
        out[f"{key[0]},R={float(key[1]):g}"] = float(top / f.V0.min())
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
    steps, maj = _thr("sharp_steps", thresholds), _thr("majority", thresholds)
    measured, n_col, n_sharp, n_below, n_above, gaps_all = Measured(), 0, 0, 0, 0, []
    for key in _panels(frames):
        g = grid(frames[key])
        b = _bound_on(bound, g.X0, key[1])
        ff = first_failure(g, 1.0)
        use = b < g.V0_max
        gaps = (ff[use] - b[use]) / g.dV
        below, above = gaps <= 0, gaps > steps
        tag = f"{key[0]},R={float(key[1]):g}"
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


def exact_agreement(frames: Mapping, thresholds: Mapping | None = None) -> Verdict:
    """Two agents: simulated label == exact criterion (column ``exact``) for >= exact_agreement."""
    need = _thr("exact_agreement", thresholds)
    measured, n, agree = Measured(), 0, 0
    for key in _panels(frames):
        f = frames[key]
        same = f.exact.to_numpy(bool) == f.consensus.to_numpy(bool)
        tag = f"{key[0]},R={float(key[1]):g}"
        measured["agreement", tag] = float(same.mean()) if len(f) else math.nan
        mism = ~same
        measured["mismatches", tag] = int(mism.sum())
        measured["mismatches_horizon_exact_true", tag] = int(
            (mism & (f.reason.to_numpy() == "horizon") & f.exact.to_numpy(bool)).sum())
        # the other direction: simulated consensus although the exact criterion predicts a
        # positive limit of V (a label that a longer horizon cannot explain)
        measured["mismatches_sim_consensus_exact_not", tag] = int(
            (mism & ~f.exact.to_numpy(bool)).sum())
        n += len(f)
        agree += int(same.sum())
    measured["runs"] = n
    measured["agreement"] = agree / n if n else math.nan
    status = REPRODUCED if n and agree / n >= need else NOT_REPRODUCED
    return Verdict(status, measured,
                   f"simulated label (V(T) <= 1e-5) equals the exact two-agent criterion in "
                   f">= {100 * need:g} % of the runs")


def theory_area(bound: Callable, R: float, X0_max: float, V0_max: float = math.inf,
                kinks=()) -> float:
    """``int_0^{X0_max} min(bound(X0, R), V0_max) dX0`` (quadrature split at ``kinks``)."""
    pts = sorted({0.0, float(X0_max), *[float(k) for k in kinks if 0 < k < X0_max]})

    def f(x):
        return min(float(_bound_on(bound, x, R)), V0_max)

    return float(sum(_integrate.quad(f, a, b, limit=400, epsabs=1e-13, epsrel=1e-10)[0]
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
    full, lev = _thr("level_full", thresholds), _thr("level_contour", thresholds)
    measured, good, untested = Measured(), 0, 0
    keys = [k for k in _panels(frames) if k[0] == form]
    for key in keys:
        R = float(key[1])
        g = grid(frames[key])
        cell = g.dX * g.dV
        a_th = theory_area(bound, R, g.X0_max, g.V0_max, kink(R))
        a100 = float((g.P >= full - 1e-12).sum() * cell)
        a80 = float((g.P >= lev - 1e-12).sum() * cell)
        b = _bound_on(bound, g.X0, R)
        n_in = int((g.V0[None, :] <= b[:, None]).sum())
        contained = bool(np.all(first_failure(g, full) > b))
        tag = f"{form},R={R:g}"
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


def theory_grows(radii, bound: Callable, X0_common: float,
                 kink: Callable = lambda R: ()) -> Verdict:
    """The theoretical region's area over ``[0, X0_common]`` strictly increases with R."""
    rs = sorted(float(R) for R in radii)
    areas = [theory_area(bound, R, X0_common, math.inf, kink(R)) for R in rs]
    ok = all(b > a for a, b in zip(areas, areas[1:]))
    measured = Measured(("area_theory", f"R={R:g}", a) for R, a in zip(rs, areas))
    measured["X0_common"] = float(X0_common)
    return Verdict(REPRODUCED if ok else NOT_REPRODUCED, measured,
                   f"int_0^{X0_common:g} V0_max(X0, R) dX0 strictly increasing in R")


def contour_heights(g: Grid, level: float) -> tuple[np.ndarray, np.ndarray]:
    """Per X0 column, the V0 where the empirical probability first drops below ``level``.

    Walking up the column from ``(V0 = 0, p = 1)`` (no velocity spread is
    consensus), the crossing is linearly interpolated between the last point with
    ``p >= level`` and the first with ``p < level``.  Columns that never drop
    below ``level`` are censored at ``V0_max``.  Returns (heights, censored).
    """
    h = np.empty(len(g.X0))
    cens = np.zeros(len(g.X0), bool)
    for i in range(len(g.X0)):
        vs = np.concatenate([[0.0], g.V0])
        ps = np.concatenate([[1.0], g.P[i]])
        bad = np.nonzero(ps < level - 1e-12)[0]
        if not bad.size:
            h[i], cens[i] = g.V0_max, True
            continue
        j = bad[0]
        p0, p1 = ps[j - 1], ps[j]
        h[i] = vs[j - 1] + (p0 - level) / (p0 - p1) * (vs[j] - vs[j - 1])
    return h, cens


def _steps(g: Grid, values: np.ndarray, X0_common: float):
    """Piecewise-constant function on the column cells ``[i dX, (i+1) dX]`` cut at
    ``X0_common``: list of (a, b, value)."""
    out = []
    for i in range(len(g.X0)):
        a, b = i * g.dX, min((i + 1) * g.dX, X0_common)
        if b > a:
            out.append((a, b, values[i]))
    return out


def _at(steps, x):
    for a, b, val in steps:
        if a <= x < b:
            return val
    return steps[-1][2]


def contour_area(g: Grid, level: float, X0_common: float) -> tuple[float, int]:
    """``int_0^{X0_common}`` of the piecewise-constant contour height (columns are cells
    ``[i dX, (i+1) dX]``) and the number of censored columns it used; with censored
    columns the area is a lower bound."""
    h, cens = contour_heights(g, level)
    st = _steps(g, h, X0_common)
    return float(sum((b - a) * val for a, b, val in st)), int(cens[: len(st)].sum())


def contour_pair(g_small: Grid, g_big: Grid, level: float, X0_common: float) -> dict:
    """Compare the contour areas of two panels (smaller R first) where that is conclusive.

    A censored column of the smaller-R panel only gives a lower bound, so the
    comparison is restricted to the set S of X0 in [0, X0_common] where the
    smaller-R column is not censored.  Over S: ``big > small`` with the
    larger-R heights (a lower bound where censored) is a conclusive increase;
    ``big <= small`` with no censored larger-R column in S is a conclusive
    decrease; anything else (or S empty) is inconclusive.
    """
    hs, cs = contour_heights(g_small, level)
    hb, cb = contour_heights(g_big, level)
    ss, sb = _steps(g_small, np.c_[hs, cs], X0_common), _steps(g_big, np.c_[hb, cb], X0_common)
    cuts = sorted({0.0, float(X0_common), *[a for a, _, _ in ss + sb], *[b for _, b, _ in ss + sb]})
    measure = a_small = a_big = 0.0
    big_censored = False
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b <= a:
            continue
        m = 0.5 * (a + b)
        h_s, c_s = _at(ss, m)
        h_b, c_b = _at(sb, m)
        if c_s:
            continue
        measure += b - a
        a_small += (b - a) * h_s
        a_big += (b - a) * h_b
        big_censored |= bool(c_b)
    if measure <= 0:
        verdict = "inconclusive"
    elif a_big > a_small:
        verdict = "increase"
    elif not big_censored:
        verdict = "decrease"
    else:
        verdict = "inconclusive"
    return {"measure": measure, "area_small": a_small, "area_big": a_big, "verdict": verdict}


def contour_outward(frames: Mapping, form: str, thresholds: Mapping | None = None) -> Verdict:
    """Figure 8: the 80 % contour moves away from the origin as R grows.

    Heights of the 80 % contour per X0 column (:func:`contour_heights`), in
    absolute (X0, V0) units, over the X0 range common to all panels
    ``[0, min X0_max]``.  For each pair of consecutive radii the areas under the
    two contours are compared by :func:`contour_pair` on the X0 set where the
    smaller-R contour is inside its panel (not censored).  Every pair a
    conclusive increase: reproduced; some conclusive decrease: not reproduced;
    otherwise (some inconclusive): partial.  The whole-range areas are reported
    too (lower bounds where columns are censored).
    """
    lev = _thr("level_contour", thresholds)
    keys = sorted((k for k in _panels(frames) if k[0] == form), key=lambda k: float(k[1]))
    grids = {k: grid(frames[k]) for k in keys}
    xc = min(g.X0_max for g in grids.values()) if grids else 0.0
    measured = Measured([("X0_common", "", xc)])
    for k in keys:
        area, n_cens = contour_area(grids[k], lev, xc)
        measured["area_80", f"{form},R={float(k[1]):g}"] = area
        measured["censored_columns", f"{form},R={float(k[1]):g}"] = n_cens
    verdicts = []
    for a, b in zip(keys, keys[1:]):
        res = contour_pair(grids[a], grids[b], lev, xc)
        tag = f"{form},R={float(a[1]):g}->{float(b[1]):g}"
        measured["compared_X0_length", tag] = res["measure"]
        measured["area_80_smaller_R", tag] = res["area_small"]
        measured["area_80_larger_R", tag] = res["area_big"]
        measured["increase", tag] = res["verdict"] == "increase"
        verdicts.append(res["verdict"])
    measured["pairs"] = len(verdicts)
    measured["conclusive_increases"] = verdicts.count("increase")
    if verdicts and all(v == "increase" for v in verdicts):
        status = REPRODUCED
    elif "decrease" in verdicts or not verdicts:
        status = NOT_REPRODUCED
    else:
        status = PARTIAL
    return Verdict(status, measured,
                   f"for each pair of consecutive R: area under the {100 * lev:g} % contour "
                   f"over the X0 in [0, {xc:g}] where the smaller-R contour stays inside its "
                   "panel is larger for the larger R (all pairs: reproduced; a decrease: not "
                   "reproduced; only inconclusive otherwise: partial)")


def covers(bound: Callable, X0, V0, radii) -> Verdict:
    """The theoretical region grows with R until it covers every grid point ``(X0_i, V0_j)``.

    ``share[R]`` = share of grid points with ``V0 <= bound(X0, R)``.  The share
    never falls along ``radii`` (sorted) and is 1 at the largest radius:
    reproduced; growing but not covering: partial; otherwise not reproduced.
    """
    X0, V0 = np.asarray(X0, float), np.asarray(V0, float)
    rs = sorted(float(R) for R in radii)
    shares = [float(np.mean(V0[None, :] <= _bound_on(bound, X0, R)[:, None])) for R in rs]
    measured = Measured(("certified_share", f"R={R:g}", v) for R, v in zip(rs, shares))
    measured["grid_points"] = int(X0.size * V0.size)
    grows = all(b >= a for a, b in zip(shares, shares[1:]))
    status = REPRODUCED if grows and shares[-1] >= 1.0 else (PARTIAL if grows else NOT_REPRODUCED)
    return Verdict(status, measured,
                   "share of grid points under the theoretical bound non-decreasing in R and 1 "
                   f"at R = {rs[-1]:g} (growing only: partial)")


def all_converge(frames: Mapping, thresholds: Mapping | None = None) -> Verdict:
    """Every run of every panel reaches ``V(T) <= consensus_V`` (labels of plain runs).
    All panels: reproduced; some: partial; none: not reproduced."""
    thr = _thr("consensus_V", thresholds)
    measured, full = Measured(), 0
    for name in frames:
        f = frames[name]
        ok = f.consensus.to_numpy(bool)
        measured["runs", name] = len(f)
        measured["consensus_share", name] = float(ok.mean()) if len(f) else math.nan
        measured["max_V_T", name] = float(f.V_decided.max()) if len(f) else math.nan
        full += bool(len(f)) and bool(ok.all())
    status = REPRODUCED if frames and full == len(frames) else (PARTIAL if full else NOT_REPRODUCED)
    return Verdict(status, measured,
                   f"every run of every panel ends with V(T) <= {thr:g} (some panels: partial)")


def convergence(study: pd.DataFrame, statuses: Mapping, mixed_runs: Mapping | None = None
                ) -> Verdict:
    """Step-size and horizon convergence of the region labels.

    ``study``: one row per re-run of a sampled mixed grid point with its recorded
    label ``consensus`` and the labels at dt/2 and 2T (``consensus_half_dt``,
    ``consensus_double_T``); flips and flip rates are reported per panel.
    ``statuses[(variant, check)] = (recorded status, status with the re-run
    labels substituted)``.  Every verdict unchanged under both variants:
    reproduced; otherwise not reproduced (the note names the verdicts that move).
    ``mixed_runs[panel]`` (optional): runs at the panel's mixed points, for the
    expected number of flips over the whole panel (flip rate x mixed runs).
    """
    measured = Measured()
    keys = study[["experiment", "form", "R"]].drop_duplicates().itertuples(index=False)
    for e, form, R in sorted(keys, key=lambda k: (k[0], k[1], float(k[2]))):
        g = study[(study.experiment == e) & (study.form == form) & (study.R == R)]
        tag = f"{e}:{form},R={float(R):g}"
        measured["runs", tag] = len(g)
        for col, name in (("consensus_half_dt", "half_dt"), ("consensus_double_T", "double_T")):
            old, new = g.consensus.to_numpy(bool), g[col].to_numpy(bool)
            flips = int((old != new).sum())
            measured[f"flips_{name}", tag] = flips
            measured[f"flips_to_consensus_{name}", tag] = int((~old & new).sum())
            measured[f"flip_rate_{name}", tag] = flips / len(g) if len(g) else math.nan
            if mixed_runs and tag in mixed_runs:
                measured[f"expected_flips_{name}", tag] = flips / len(g) * mixed_runs[tag]
    for col, name in (("consensus_half_dt", "half_dt"), ("consensus_double_T", "double_T")):
        measured[f"flips_{name}"] = int((study.consensus.to_numpy(bool)
                                         != study[col].to_numpy(bool)).sum())
    measured["runs"] = len(study)
    moved = sorted(f"{c} ({v}: {a} -> {b})" for (v, c), (a, b) in statuses.items() if a != b)
    measured["verdicts_checked"] = len({c for _, c in statuses})
    measured["verdicts_moved"] = len(moved)
    return Verdict(NOT_REPRODUCED if moved else REPRODUCED, measured,
                   "every verdict of the region figures keeps its status when the re-run labels "
                   "at dt/2 and at 2T replace the recorded ones",
                   note="verdicts that move: " + "; ".join(moved) if moved else "")


def validation(frames: Mapping[str, pd.DataFrame], thresholds: Mapping | None = None) -> Verdict:
    """Early-decision labels equal the plain RK4 labels in >= validation_agreement of the
    re-runs of every region experiment (``frames``: name -> validation frame)."""
    need = _thr("validation_agreement", thresholds)
    measured, ok, n_tot = Measured(), True, 0
    for name in sorted(frames):
        f = frames[name]
        n = len(f)
        agree = int((f.consensus_plain.to_numpy(bool) == f.consensus_early.to_numpy(bool)).sum())
        measured["runs", name] = n
        measured["agreement", name] = agree / n if n else math.nan
        ok &= (agree / n >= need) if n else True
        n_tot += n
    measured["runs"] = n_tot
    status = PARTIAL if n_tot == 0 else (REPRODUCED if ok else NOT_REPRODUCED)
    return Verdict(status, measured,
                   f"early-decision label == plain RK4 label (integrated to T, no early stop) "
                   f"in >= {100 * need:g} % of the validation re-runs of each experiment "
                   "(no re-runs: partial, untested)")


# =========================================================================== configurations

def star_configuration(k: int = 5, R: float = 1.0):
    """Centre with k leaves at 0.95 R (leaves mutually farther than R) plus two far agents
    balancing the mean velocity (tests/test_engine.py::test_true_local_mean_can_increase_V)."""
    cstar = 1.0 / (k + 1) + 0.5
    ang = 2 * np.pi * np.arange(k) / k
    leaves = 0.95 * R * np.stack([np.cos(ang), np.sin(ang)], 1)
    far = np.array([[1000.0, 0.0], [0.0, 1000.0]])
    x = np.vstack([[0.0, 0.0], leaves, far])
    vs = np.concatenate([[1.0], np.full(k, cstar), np.full(2, -(1.0 + k * cstar) / 2)])
    v = np.stack([vs, np.zeros_like(vs)], 1)
    return x, v
