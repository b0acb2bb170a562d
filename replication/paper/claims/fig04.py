"""Figure 4 (fig:22): X(t) and V(t) of the perturbed runs; decay rate versus 2 alpha."""
from __future__ import annotations

from .. import checks as Ck
from . import Check, Claim, Figure
from ._text import fmt

def _kappa(ctx) -> dict:
    """run label -> the half-rate alpha - beta max(phi, 0) that Theorem
    perpbound_convergence proves with the perturbation measured on the saved frames
    (read from the ``perturbed_rate`` verdict, which measured it)."""
    m = ctx.verdict("perturbed_rate").measured
    return {k: m["rate_theorem_with_measured_phi", f"alpha={c.alpha:g}"] / 2.0
            for k, c in ctx.cfg("perturbed").runs}


CHECKS = (
    Check("perturbed_rate", "Decay rate versus 2 alpha",
          run=lambda ctx: Ck.perturbed_rates(ctx.data("perturbed"),
                                             dict(ctx.cfg("perturbed").runs)),
          thresholds=("rate_floor", "rate_tol"),
          why="at eps = 1e-5 the perturbation is small, so the expectation is total feedback "
              "with gain alpha (rate 2 alpha); the theorem's rate with the measured "
              "perturbation is reported beside it"),
    Check("perturbed_X_bound", "X(t) within the bound of the proofs",
          run=lambda ctx: Ck.position_bound(
              ctx.data("perturbed"), _kappa(ctx),
              {k: f"alpha={c.alpha:g}" for k, c in ctx.cfg("perturbed").runs}),
          thresholds=("position_rtol",),
          why="figure 4 plots X(t); the proven decay of V with d sqrt X/dt <= sqrt V bounds X "
              "for all times"),
    Check("perturbed_strong_theorem", "Theorem perpbound_convergence with eps = 0.1",
          run=lambda ctx: Ck.perturbed_theorem(ctx.data("perturbed_strong"),
                                               dict(ctx.cfg("perturbed_strong").runs)),
          thresholds=("perturbation_effect", "rate_floor", "rate_tol", "consensus_V"),
          why="the figures' perturbation is too weak to test the theorem; at eps = 0.1 its term "
              "in dV/dt is as large as the feedback term while the hypothesis still holds"),
)


def _key(res) -> str:
    v = res.verdict("perturbed_rate")
    m = v.measured
    weak = (f"; perturbation too weak to test the theorem (effect <= "
            f"{fmt(max(e for _, e in m.series('effect')))})" if v.note else "")
    s = res.verdict("perturbed_strong_theorem")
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
    experiments=("perturbed",), evidence=("perturbed_strong",),
    checks=("perturbed_consensus", "alpha_faster", "perturbed_rate", "perturbed_X_bound"),
    shown=("perturbed_strong_theorem",),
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
          ("perturbed_strong_theorem",)),
)


def _size(res) -> str:
    m = res.verdict("perturbed_rate").measured
    N = res.ctx.cfg("perturbed").N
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
