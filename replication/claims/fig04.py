"""Figure 4 (fig:22): X(t) and V(t) of the perturbed runs; decay rate versus 2 alpha."""
from __future__ import annotations

from .. import checks as Ck
from . import Check, Figure
from ._text import fmt

def _kappa(ctx) -> dict:
    """run label -> the half-rate alpha - beta max(phi, 0) that Theorem
    perpbound_convergence proves with the perturbation measured on the saved frames."""
    data, floor = ctx.data("perturbed"), Ck.THRESHOLDS["rate_floor"]
    return {k: c.alpha - c.beta * max(Ck.perturbation_stats(data[k], c, floor)["phi"], 0.0)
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
)


def _key(res) -> str:
    m = res.verdict("perturbed_rate").measured
    return "min rate of V = " + ", ".join(
        f"{fmt(v)} vs 2 alpha = {fmt(m['rate_total_feedback', t])}"
        for t, v in m.series("rate_min_local"))


FIGURE = Figure(
    number=4, label="fig:22", claim="larger alpha, faster decay of V",
    caption="Total feedback under structured perturbations: X(t) and V(t) for the simulations "
            "of figure 3.",
    experiments=("perturbed",), checks=("perturbed_consensus", "alpha_faster", "perturbed_rate", "perturbed_X_bound"),
    key_number=_key,
    prose="X(t) and V(t) of the runs of figure 3 beside the total-feedback rate 2 alpha. The "
          "weights omega_ij / eta_i are not symmetric, so the section 4 theorems do not apply "
          "verbatim. `ell_max` is the largest |Delta_i| / |v_i^perp| over the saved frames and "
          "agents (the last theorem of section 3 needs ell < alpha / beta), `norm_ratio_max` "
          "the same over all agents at once, `phi_max` the largest -sum <Delta_i, v_i^perp> / "
          "sum |v_i^perp|^2 of eq. smallerror with the section 6 sign (negative: the "
          "perturbation helps), and `rate_theorem_with_measured_phi` = 2 (alpha - beta "
          "max(phi_max, 0)).")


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
