"""Figure 10 (beyond the paper, issue 9): the boundaries as N grows."""
from __future__ import annotations

from .. import experiments
from . import Check, Figure
from . import _worst as worst
from ._text import fmt

GROWTH_DRIFT = Check(
    "growth_drift", "Random sampling drifts away from the worst case as N grows",
    run=lambda ctx: worst.growth_verdict(ctx.data(experiments.GROWTH)), thresholds=("consensus_V",),
    why="a random run failing inside the certified region would contradict Theorem "
        "thm:hhk; the cluster bound falls like 1/N^2 while the random boundary does not")

CHECKS = (GROWTH_DRIFT,)


def _key(res) -> str:
    m = res.verdict(GROWTH_DRIFT).measured
    ratios = dict(m.series("random 100 % / cluster"))
    big = max(int(p.split()[0][2:]) for p in ratios)
    return ", ".join(f"random 100 % / cluster bound at N = {big}, {p.split()[1]}: {fmt(v)}"
                     for p, v in ratios.items() if p.startswith(f"N={big} "))


FIGURE = Figure(
    number=10, label="beyond:growth", claim="random sampling drifts from the worst case with N",
    caption="(not in the paper) V0_max(N) at fixed X0: theorem and cluster bound (closed "
            "forms) and the random-sampling 100 % and 80 % boundaries.",
    experiments=(experiments.GROWTH,), checks=(GROWTH_DRIFT,), key_number=_key,
    prose="Beyond the paper; numbers in the section \"Beyond the paper: worst-case regions\".")
