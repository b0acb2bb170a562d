"""Worst-case study (issue 9): experiment code paths and the verdicts built on them."""
import numpy as np
import pandas as pd
import pytest

from replication import checks, clusters, theory
from replication.claims import _worst as worst
from replication.experiments import growth, worstcase
from replication.observables import V, X


def test_quick_verification_runs_match_the_formula():
    """The experiment's own N-agent cluster runs (quick preset: N = 5, R in {0, 1}, both
    forms, +-3 %) are labelled as the two-agent criterion predicts, and follow the
    two-agent system to round-off."""
    frame = worstcase.verify(worstcase.QUICK)
    assert len(frame) == 20
    assert (frame.predicted == frame.consensus).all()
    assert set(frame.predicted) == {True, False}
    assert ((frame.ratio - frame.ratio_two_agent).abs() <= 1e-9 * frame.ratio_two_agent).all()
    assert np.allclose(frame.V0, frame.offset * frame.V0_boundary, rtol=1e-12)
    assert worst.verification(frame, worstcase.QUICK.rel_threshold).status == checks.REPRODUCED


def test_verification_verdict_sees_a_mismatch():
    frame = pd.DataFrame({"N": [5, 5], "offset": [0.97, 1.03], "predicted": [True, False],
                          "consensus": [True, True], "ratio": [1e-5, 1e-5],
                          "ratio_two_agent": [1e-5, 1e-5], "rigidity": [0.0, 0.0]})
    v = worst.verification(frame, 1e-4)
    assert v.status == checks.PARTIAL and v.measured["mismatches", "N=5"] == 1


@pytest.mark.parametrize("family", worstcase.FAMILIES)
def test_candidates_have_the_prescribed_spreads(family):
    rng = np.random.default_rng(np.random.SeedSequence(1, spawn_key=(0,)))
    x, v, what = worstcase._family(family, rng, 5, 20, 0.1, 0.016)
    assert x.shape == (5, 20, 2) and len(what) == 5
    assert np.allclose(X(x), 0.1, rtol=1e-12) and np.allclose(V(v), 0.016, rtol=1e-12)
    assert np.allclose(x.mean(axis=1), 0, atol=1e-14)


def test_one_outlier_reference_sits_on_the_cluster_boundary():
    x, v = worstcase._outlier(20, 0.1, float(clusters.cluster_bound(0.1, 20)))
    assert X(x) == pytest.approx(0.1, rel=1e-13)
    w = v[0] - v[1]
    assert bool(theory.two_agent_consensus(x[0] - x[1], w * (1 - 1e-9)))
    assert not bool(theory.two_agent_consensus(x[0] - x[1], w * (1 + 1e-9)))


def test_search_verdict_rules():
    base = {"R": 0.0, "form": "mean", "X0": 0.1, "V0": 0.01, "V0_theorem": 0.005,
            "V0_cluster": 0.017, "detail": "", "objective": -1.0, "objective_outlier": -1.0,
            "reason": "", "t_decided": 1.0, "labelled": True}
    rows = [dict(base, point=0, fraction=0.9, family="one outlier", consensus=True),
            dict(base, point=0, fraction=0.9, family="uniform", consensus=True),
            dict(base, point=1, fraction=1.1, family="one outlier", consensus=False),
            dict(base, point=1, fraction=1.1, family="uniform", consensus=False)]
    assert worst.search_verdict(pd.DataFrame(rows)).status == checks.REPRODUCED
    rows[1]["consensus"] = False   # a failure below the cluster bound beats the outlier
    assert worst.search_verdict(pd.DataFrame(rows)).status == checks.PARTIAL


def test_growth_boundaries_known_answer():
    rows = [{"N": 5, "X0": 0.1, "ix": 0, "iv": j, "rep": r, "V0": V0, "consensus": ok}
            for j, (V0, oks) in enumerate([(0.1, (1, 1)), (0.2, (1, 0)), (0.4, (0, 0))])
            for r, ok in enumerate(map(bool, oks))]
    frame = pd.DataFrame(rows)
    assert growth.boundaries(frame, 1.0).V0.tolist() == [0.1]
    assert growth.boundaries(frame, 0.5).V0.tolist() == [0.2]
    t = worst.growth_table(frame)
    assert t.random_100_fail.tolist() == [0.2] and t.fail_below_theorem.tolist() == [0]
