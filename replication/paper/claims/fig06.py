"""Figure 6 (fig:4): two agents, the theoretical consensus region is sharp."""
from __future__ import annotations

import math
from typing import Mapping

from .. import experiments
from ..checks import Measured, NOT_REPRODUCED, REPRODUCED, Verdict, threshold_value
from . import Check, Claim, Figure
from ._regions import inside_share, panel_keys, region_panel, sharpness
from ._shared import two_bound
from ._text import fmt, pct


def exact_agreement(frames: Mapping, thresholds: Mapping | None = None) -> Verdict:
    """Two agents: simulated label == exact criterion (column ``exact``) for >= exact_agreement."""
    need = threshold_value("exact_agreement", thresholds)
    measured, n, agree = Measured(), 0, 0
    for key in panel_keys(frames):
        f = frames[key]
        same = f.exact.to_numpy(bool) == f.consensus.to_numpy(bool)
        tag = region_panel(*key)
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


TWO_INSIDE = Check(
    "two_inside", "Inside the region",
    run=lambda ctx: inside_share(ctx.data(experiments.REGIONS2).panels_with_inside(),
                                 two_bound(ctx), use_exact=True),
    thresholds=("inside_share", "consensus_V"),
    why="the theorem certifies every initial condition below the boundary")

TWO_SHARP = Check(
    "two_sharp", "Sharpness",
    run=lambda ctx: sharpness(ctx.data(experiments.REGIONS2).panels, two_bound(ctx)),
    thresholds=("sharp_steps", "majority"),
    why="section 6: for R > 0 the predicted region coincides with the observed one, so "
        "failures must start right above the boundary")

TWO_EXACT = Check(
    "two_exact", "Agreement with the exact criterion",
    run=lambda ctx: exact_agreement(ctx.data(experiments.REGIONS2).panels),
    thresholds=("exact_agreement",),
    why="for two agents the limit of V is known in closed form "
        "(theory.two_agent_consensus), an independent second implementation")

CHECKS = (TWO_INSIDE, TWO_SHARP, TWO_EXACT)


def _key(res) -> str:
    m2, s, e = (res.verdict(c).measured for c in (TWO_INSIDE, TWO_SHARP, TWO_EXACT))
    return (f"inside the bound {pct(m2['inside_share'])} of {fmt(m2['inside_runs'])} runs reach "
            f"consensus; sharp columns {fmt(s['sharp_columns'])}/{fmt(s['columns'])}; "
            f"agreement with exact criterion {pct(e['agreement'])}")


FIGURE = Figure(
    number=6, label="fig:4", claim="two-agent estimate sharp",
    caption="Local feedback control: empirical consensus regions and theoretical estimates for "
            "two-agent systems (the estimate is sharp).",
    experiments=(experiments.REGIONS2,), checks=(TWO_INSIDE, TWO_SHARP, TWO_EXACT), key_number=_key,
    prose="Theory: `theory.two_agent_v0_max_worst` (the exact two-agent criterion in the worst "
          "direction, v_rel parallel to x_rel and separating; equal to Theorem HaHaKimExtended "
          "for N = 2). For N = 2 the true local mean and the symmetrised control coincide "
          "(`tests/test_engine.py::test_two_agents_mean_equals_symmetric`).")

CLAIMS = (
    Claim("two_agent_sharp", "The two-agent estimate is sharp",
          "section 6: \"for R > 0, the consensus region predicted by the theorem coincides with "
          "the numerically observed ones\"", (6,), (TWO_INSIDE, TWO_SHARP, TWO_EXACT)),
)


def _horizon(res) -> str:
    m = res.verdict(TWO_INSIDE).measured
    parts = [f"{t}: {fmt(n)} of {fmt(m['inside_runs', t])} runs inside the region missed the "
             f"threshold at T ({fmt(m['inside_failures_horizon', t])} of them predicted "
             f"convergent by the exact criterion), V0 / bound <= "
             f"{fmt(m['fail_max_V0_over_bound', t])}, V(T) <= "
             f"{fmt(m['fail_max_V_T_over_threshold', t])} x 1e-5"
             for t, n in m.series("inside_failures")]
    e = res.verdict(TWO_EXACT).measured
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
    e = res.verdict(TWO_EXACT).measured
    dt = res.ctx.cfg(experiments.REGIONS2).dt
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
