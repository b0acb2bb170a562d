"""Figure 4 (fig:22): X(t) and V(t) of the perturbed runs; decay rate versus 2 alpha."""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from ...engine import controls
from ...engine.model import distances
from .. import experiments
from ..checks import (NOT_REPRODUCED, PARTIAL, REPRODUCED, Measured, Verdict, decay_rate, ordered,
                      panel, position_bound, rate_window, threshold_value)
from . import Check, Claim, Figure
from ._text import fmt
from .fig03 import ALPHA_FASTER, PERTURBED_CONSENSUS


def perturbation_stats(run, control, floor: float) -> dict:
    """Size of the structured perturbation along a recorded run.

    Over the saved frames with ``V >= floor`` (below that v_perp is round-off):
    ``ell`` = max over frames and agents of ``|Delta_i| / |v_i^perp|`` (the
    hypothesis of the last theorem of section 3), ``norm_ratio`` = max over frames
    of ``|Delta| / |v^perp|`` (all agents), and ``phi`` = max over frames of
    ``-sum <Delta_i, v_i^perp> / sum |v_i^perp|^2`` (eq. smallerror with the
    section 6 sign ``-beta Delta``; negative means the perturbation helps).
    """
    t, V = rate_window(run, floor)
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


def perturbed_rates(runs: Mapping, controls: Mapping[str, controls.Perturbed],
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
    floor, tol = threshold_value("rate_floor", thresholds), threshold_value("rate_tol", thresholds)
    measured, ok_total, ok_theorem, effect = Measured(), [], [], {}
    values = {k: c.alpha for k, c in controls.items()}
    for k in ordered(values):
        ctl = controls[k]
        r = decay_rate(runs[k], floor)
        p = perturbation_stats(runs[k], ctl, floor)
        tag = panel("alpha", ctl.alpha)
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
        measured["effect", tag] = effect[k] = perturbation_effect(ctl, p)
        ok_total.append(r["min_local"] >= 2.0 * ctl.alpha - tol)
        ok_theorem.append(r["min_local"] >= proven - tol)
    status = REPRODUCED if all(ok_total) else (PARTIAL if all(ok_theorem) else NOT_REPRODUCED)
    need = threshold_value("perturbation_effect", thresholds)
    weak = max(effect.values(), default=0.0) < need
    return Verdict(status, measured,
                   f"smallest frame-to-frame rate of V (frames with V >= {floor:g}) >= "
                   f"2 alpha - {tol:g} for every alpha (only >= 2 (alpha - beta phi): partial)",
                   note=(f"the perturbation was too weak to test the perturbed theorem: its term "
                         f"in dV/dt is at most {max(effect.values()):.2g} of the feedback term "
                         f"(`effect` = beta max|phi| / alpha < {need:g} for every alpha), so these "
                         "runs are total feedback with gain alpha" if weak else ""))


def perturbation_effect(ctl, stats) -> float:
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
    floor, tol, thr, need = (threshold_value(k, thresholds) for k in
                             ("rate_floor", "rate_tol", "consensus_V", "perturbation_effect"))
    measured, untested, failed = Measured(), 0, 0
    for k in ordered({k: c.alpha for k, c in controls.items()}):
        ctl = controls[k]
        r, p = decay_rate(runs[k], floor), perturbation_stats(runs[k], ctl, floor)
        proven = 2.0 * (ctl.alpha - ctl.beta * max(p["phi"], 0.0))
        hyp = p["phi"] < (ctl.alpha / ctl.beta if ctl.beta else math.inf)
        eff = perturbation_effect(ctl, p)
        VT = float(np.asarray(runs[k].V, float)[-1])
        tag = panel("alpha", ctl.alpha)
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


def _kappa(ctx) -> dict:
    """run label -> the half-rate alpha - beta max(phi, 0) that Theorem
    perpbound_convergence proves with the perturbation measured on the saved frames
    (read from the ``perturbed_rate`` verdict, which measured it)."""
    m = ctx.verdict(PERTURBED_RATE).measured
    return {k: m["rate_theorem_with_measured_phi", panel("alpha", c.alpha)] / 2.0
            for k, c in ctx.cfg(experiments.PERTURBED).runs}


PERTURBED_RATE = Check(
    "perturbed_rate", "Decay rate versus 2 alpha",
    run=lambda ctx: perturbed_rates(ctx.data(experiments.PERTURBED),
                                    dict(ctx.cfg(experiments.PERTURBED).runs)),
    thresholds=("rate_floor", "rate_tol"),
    why="at eps = 1e-5 the perturbation is small, so the expectation is total feedback "
        "with gain alpha (rate 2 alpha); the theorem's rate with the measured "
        "perturbation is reported beside it")

PERTURBED_X_BOUND = Check(
    "perturbed_X_bound", "X(t) within the bound of the proofs",
    run=lambda ctx: position_bound(
        ctx.data(experiments.PERTURBED), _kappa(ctx),
        {k: panel("alpha", c.alpha) for k, c in ctx.cfg(experiments.PERTURBED).runs}),
    thresholds=("position_rtol",),
    why="figure 4 plots X(t); the proven decay of V with d sqrt X/dt <= sqrt V bounds X "
        "for all times")

PERTURBED_STRONG_THEOREM = Check(
    "perturbed_strong_theorem", "Theorem perpbound_convergence with eps = 0.1",
    run=lambda ctx: perturbed_theorem(ctx.data(experiments.PERTURBED_STRONG),
                                      dict(ctx.cfg(experiments.PERTURBED_STRONG).runs)),
    thresholds=("perturbation_effect", "rate_floor", "rate_tol", "consensus_V"),
    why="the figures' perturbation is too weak to test the theorem; at eps = 0.1 its term "
        "in dV/dt is as large as the feedback term while the hypothesis still holds")

CHECKS = (PERTURBED_RATE, PERTURBED_X_BOUND, PERTURBED_STRONG_THEOREM)


def _key(res) -> str:
    v = res.verdict(PERTURBED_RATE)
    m = v.measured
    weak = (f"; perturbation too weak to test the theorem (effect <= "
            f"{fmt(max(e for _, e in m.series('effect')))})" if v.note else "")
    s = res.verdict(PERTURBED_STRONG_THEOREM)
    return ("min rate of V = " + ", ".join(
        f"{fmt(r)} vs 2 alpha = {fmt(m['rate_total_feedback', t])}"
        for t, r in m.series("rate_min_local")) + weak
            + f"; eps = 0.1: theorem {s.status}, min rate " + ", ".join(
            f"{fmt(r)} >= {fmt(s.measured['rate_theorem', t])}"
            for t, r in s.measured.series("rate_min_local")))


FIGURE = Figure(
    number=4, label="fig:22", claim="larger alpha, faster decay of V",
    caption="Total feedback under structured perturbations: X(t) and V(t) for the simulations "
            "of figure 3.",
    experiments=(experiments.PERTURBED,), evidence=(experiments.PERTURBED_STRONG,),
    checks=(PERTURBED_CONSENSUS, ALPHA_FASTER, PERTURBED_RATE, PERTURBED_X_BOUND),
    shown=(PERTURBED_STRONG_THEOREM,),
    key_number=_key,
    prose="X(t) and V(t) of the runs of figure 3 beside the total-feedback rate 2 alpha. The "
          "weights omega_ij / eta_i are not symmetric, so the section 4 theorems do not apply "
          "verbatim. `ell_max` is the largest |Delta_i| / |v_i^perp| over the saved frames and "
          "agents (the last theorem of section 3 needs ell < alpha / beta), `norm_ratio_max` "
          "the same over all agents at once, `phi_max` the largest -sum <Delta_i, v_i^perp> / "
          "sum |v_i^perp|^2 of eq. smallerror with the section 6 sign (negative: the "
          "perturbation helps), and `rate_theorem_with_measured_phi` = 2 (alpha - beta "
          "max(phi_max, 0)).")

CLAIMS = (
    Claim("perturbed_theorem", "Perturbed feedback converges at rate 2 (alpha - beta phi)",
          "section 3, Theorem perpbound_convergence: if sum <Delta_i, v_i^perp> <= phi sum "
          "|v_i^perp|^2 with phi <= ell < alpha / beta, the system tends to consensus", (4,),
          (PERTURBED_STRONG_THEOREM,)),
)


def _size(res) -> str:
    m = res.verdict(PERTURBED_RATE).measured
    N = res.ctx.cfg(experiments.PERTURBED).N
    ells = m.series("ell_max")
    below = [t for t, v in ells if v < m["alpha_over_beta", t]]
    if len(below) == len(ells):
        small = ("below alpha/beta for every alpha, so the last theorem of section 3 applies on "
                 "the saved frames and the runs are close to total feedback with gain alpha")
    else:
        small = (f"below alpha/beta only for {', '.join(below) or 'no alpha'} (of {len(ells)}), "
                 "so the last theorem of section 3 does not cover every run")
    return ("**Size of the structured perturbation.** At eps = 1e-5 the weights are "
            "1 - O(eps log(1 + r^2)), so Delta_i = -(eps/eta_i) sum_j log(1 + r_ij^2) v_j^perp "
            f"+ O(eps^2): a sum over all N = {N} agents. Measured over the saved frames: "
            f"|Delta| / |v_perp| <= {fmt(max(v for _, v in m.series('norm_ratio_max')))} for "
            f"the whole flock and |Delta_i| / |v_i^perp| <= {fmt(max(v for _, v in ells))} per "
            f"agent (NOTES.md anticipated about 1e-5), {small} (see the figure 4 table).")


NOTES = (_size,)
