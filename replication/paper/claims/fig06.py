"""Figure 6 (fig:4): two agents, the theoretical consensus region is sharp."""
from __future__ import annotations

from .. import checks as Ck
from . import Check, Claim, Figure
from ._shared import two_bound, with_inside
from ._text import fmt, pct

CHECKS = (
    Check("two_inside", "Inside the region",
          run=lambda ctx: Ck.inside_share(with_inside(ctx.data("regions2")), two_bound(ctx),
                                          use_exact=True),
          thresholds=("inside_share", "consensus_V"),
          why="the theorem certifies every initial condition below the boundary"),
    Check("two_sharp", "Sharpness",
          run=lambda ctx: Ck.sharpness(ctx.data("regions2"), two_bound(ctx)),
          thresholds=("sharp_steps", "majority"),
          why="section 6: for R > 0 the predicted region coincides with the observed one, so "
              "failures must start right above the boundary"),
    Check("two_exact", "Agreement with the exact criterion",
          run=lambda ctx: Ck.exact_agreement(ctx.data("regions2")),
          thresholds=("exact_agreement",),
          why="for two agents the limit of V is known in closed form "
              "(theory.two_agent_consensus), an independent second implementation"),
)


def _key(res) -> str:
    m2, s, e = (res.verdict(n).measured for n in ("two_inside", "two_sharp", "two_exact"))
    return (f"inside the bound {pct(m2['inside_share'])} of {fmt(m2['inside_runs'])} runs reach "
            f"consensus; sharp columns {fmt(s['sharp_columns'])}/{fmt(s['columns'])}; "
            f"agreement with exact criterion {pct(e['agreement'])}")


FIGURE = Figure(
    number=6, label="fig:4", claim="two-agent estimate sharp",
    caption="Local feedback control: empirical consensus regions and theoretical estimates for "
            "two-agent systems (the estimate is sharp).",
    experiments=("regions2",), checks=("two_inside", "two_sharp", "two_exact"), key_number=_key,
    prose="Theory: `theory.two_agent_v0_max_worst` (the exact two-agent criterion in the worst "
          "direction, v_rel parallel to x_rel and separating; equal to Theorem HaHaKimExtended "
          "for N = 2). For N = 2 the true local mean and the symmetrised control coincide "
          "(`tests/test_engine.py::test_two_agents_mean_equals_symmetric`).")

CLAIMS = (
    Claim("two_agent_sharp", "The two-agent estimate is sharp",
          "section 6: \"for R > 0, the consensus region predicted by the theorem coincides with "
          "the numerically observed ones\"", (6,), ("two_inside", "two_sharp", "two_exact")),
)


def _horizon(res) -> str:
    m = res.verdict("two_inside").measured
    parts = [f"{t}: {fmt(n)} of {fmt(m['inside_runs', t])} runs inside the region missed the "
             f"threshold at T ({fmt(m['inside_failures_horizon', t])} of them predicted "
             f"convergent by the exact criterion), V0 / bound <= "
             f"{fmt(m['fail_max_V0_over_bound', t])}, V(T) <= "
             f"{fmt(m['fail_max_V_T_over_threshold', t])} x 1e-5"
             for t, n in m.series("inside_failures")]
    e = res.verdict("two_exact").measured
    return ("**Finite horizon.** The operational label V(T) <= 1e-5 is a finite-time proxy for "
            "V -> 0. Near the boundary convergence becomes very slow (the agents drift far "
            "apart while they align, so the kernel that aligns them becomes weak)"
            + (", so some runs inside the theoretical region have not reached 1e-5 at T"
               if parts else "; no two-agent run inside the theoretical region missed the "
               "threshold") + ". Two agents: " + ("; ".join(parts) or "none")
            + ". Mismatches with the exact two-agent criterion: " + ", ".join(
                f"{t}: {fmt(v)} (of which undecided until T with exact = convergent: "
                f"{fmt(e['mismatches_horizon_exact_true', t])})"
                for t, v in e.series("mismatches")) + ".")


def _step(res) -> str:
    e = res.verdict("two_exact").measured
    dt = res.ctx.cfg("regions2").dt
    wrong = [(t, v) for t, v in e.series("mismatches_sim_consensus_exact_not") if v]
    return ("**Step size at the ball boundary.** "
            + ("The opposite mismatch, a simulated consensus where the exact two-agent "
               "criterion predicts a positive limit of V, occurs in "
               + ", ".join(f"{t}: {fmt(v)}" for t, v in wrong)
               + " run(s); a longer horizon cannot explain it. " if wrong else
               "No run reached simulated consensus where the exact two-agent criterion "
               "predicts a positive limit of V. ")
            + "The local control switches on and off where r_ij crosses R: the right-hand "
            f"side is discontinuous there and fixed-step RK4 (dt = {fmt(dt)}) is only "
            "first-order accurate across the switch "
            "(`tests/test_engine.py::test_two_agents_lyapunov_constant_when_separating` allows "
            "an O(dt) jump there), so labels of runs very close to the boundary can depend on "
            "dt; the convergence study tests this.")


NOTES = (_horizon, _step)
