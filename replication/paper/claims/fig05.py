"""Figure 5 (fig:3): local feedback of growing radius R, uncontrolled -> partial -> total flocking."""
from __future__ import annotations

from .. import checks as Ck
from . import Check, Claim, Figure
from ._text import fmt, pct

CHECKS = (
    Check("R_transition", "Transition with R",
          run=lambda ctx: Ck.local_transition(ctx.data("local"),
                                              {k: c.R for k, c in ctx.cfg("local").runs}),
          thresholds=("consensus_V", "cluster_cut"),
          why="caption fig:3: by increasing R the system transits from uncontrolled behaviour, "
              "to partial flocking, up to total flocking"),
    Check("local_ensemble_transition", "Transition with R on 100 initial conditions",
          run=lambda ctx: Ck.ensemble_transition(
              ctx.data("local_ensemble"), {k: c.R for k, c, _ in ctx.cfg("local_ensemble").runs}),
          thresholds=("consensus_V", "cluster_cut"),
          why="one initial condition per R could show the transition by luck; the ensemble "
              "gives the distribution of the number of flocks at T per R"),
)


def _key(res) -> str:
    m = res.verdict("R_transition").measured
    vt = dict(m.series("V_T"))
    e = res.verdict("local_ensemble_transition").measured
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
    experiments=("local",), evidence=("local_ensemble",),
    checks=("R_transition", "local_ensemble_transition"), key_number=_key,
    prose="`flocks`: connected components of r_ij(T) <= cluster_cut; `largest_flock_share`: "
          "agents in the largest flock / N; `max_V_within_flock`: largest velocity spread "
          "inside a flock (partial flocking: each flock aligned, flocks not).")

CLAIMS = (
    Claim("R_transition", "Growing R: uncontrolled -> partial flocking -> total flocking",
          "caption fig:3", (5,), ("R_transition", "local_ensemble_transition")),
)
