"""Issue 23: the comparisons at equal information (verdicts on constructed tables with
known answers), the gain search, and the member-parallel map."""

import math
import os

import numpy as np
import pandas as pd
import pytest

from replication.engine import ensemble, optimal as opt
from replication.paper import checks
from replication.paper.claims import fig13
from replication.paper.claims._fair import gap_share, wide
from replication.paper.experiments import fair

R_, P_, N_ = checks.REPRODUCED, checks.PARTIAL, checks.NOT_REPRODUCED
REACHED, MISSED = 1e-9, 1e-2


def _runs(J=None, V_T=None, members=4):
    """One cohort (N = 20), radius 1: both local forms at both gains, SDRE-local,
    MPC-local on members 0 and 1, centralised total (both gains), SDRE, MPC, optimum.
    ``J`` / ``V_T``: {strategy: value or per-member list} overriding the defaults."""
    base = {  # strategy: (family, info, R, J)
        "local_mean_R1_paper": ("local_mean", "local", 1.0, 3.0),
        "local_mean_R1_tuned": ("local_mean", "local", 1.0, 2.5),
        "local_symmetric_R1_paper": ("local_symmetric", "local", 1.0, 3.2),
        "local_symmetric_R1_tuned": ("local_symmetric", "local", 1.0, 2.0),
        "sdre_local_R1": ("sdre_local", "local", 1.0, 1.5),
        "mpc_local_R1": ("mpc_local", "local", 1.0, 1.8),
        "total_paper": ("total", "central", math.nan, 1.4),
        "total_tuned": ("total", "central", math.nan, 1.2),
        "sdre": ("sdre", "central", math.nan, 1.1),
        "mpc": ("mpc", "central", math.nan, 1.05),
        "optimum": ("optimum", "central", math.nan, 1.0),
    }
    rows = []
    for s, (family, info, R, J0) in base.items():
        for b in range(members):
            if family.startswith("mpc") and b >= 2:
                continue  # receding horizon on a subset

            def pick(table, default):
                v = (table or {}).get(s, default)
                return v[b] if isinstance(v, (list, tuple)) else v
            rows.append({"N": 20, "strategy": s, "family": family, "info": info, "R": R,
                         "gain": 1.0, "member": b, "J": pick(J, J0),
                         "V_T": pick(V_T, REACHED)})
    return pd.DataFrame(rows)


def test_comparisons_group_strategies_by_information():
    groups = {(R if not math.isnan(R) else "c", cand): rivals
              for _, R, cand, rivals, _ in fig13.comparisons(_runs())}
    local = ["local_mean_R1_paper", "local_mean_R1_tuned", "local_symmetric_R1_paper",
             "local_symmetric_R1_tuned"]
    assert groups[1.0, "sdre_local_R1"] == local and groups[1.0, "mpc_local_R1"] == local
    assert groups["c", "sdre"] == ["total_paper", "total_tuned"]
    assert groups["c", "mpc"] == ["total_paper", "total_tuned"]


def test_consensus_verdict_fails_where_a_same_radius_feedback_succeeds():
    assert fig13.equal_consensus(_runs(), 1e-5).status == R_
    # everybody misses member 3: no rival reaches it, so no failure
    v = fig13.equal_consensus(_runs(V_T={s: [REACHED] * 3 + [MISSED] for s in (
        "local_mean_R1_paper", "local_mean_R1_tuned", "local_symmetric_R1_paper",
        "local_symmetric_R1_tuned", "sdre_local_R1")}), 1e-5)
    assert v.status == R_ and v.measured["members a rival reaches", "sdre_local,R=1,N=20"] == 3
    # SDRE-local misses member 2, which only the tuned symmetric feedback reaches
    miss = [MISSED, MISSED, MISSED, REACHED]
    v = fig13.equal_consensus(_runs(V_T={
        "sdre_local_R1": [REACHED, REACHED, MISSED, REACHED],
        "local_mean_R1_paper": miss, "local_mean_R1_tuned": miss,
        "local_symmetric_R1_paper": miss}), 1e-5)
    assert v.measured["misses where a rival reaches", "sdre_local,R=1,N=20"] == 1
    assert v.measured["misses where a rival reaches", "mpc_local,R=1,N=20"] == 0
    assert v.status == P_
    # a centralised control is not judged against the local feedbacks ...
    v = fig13.equal_consensus(_runs(V_T={"sdre": MISSED, "total_paper": MISSED,
                                         "total_tuned": MISSED}), 1e-5, central=True)
    assert v.measured["misses where a rival reaches", "sdre,N=20"] == 0
    # ... but against the centralised ones
    v = fig13.equal_consensus(_runs(V_T={"sdre": MISSED}), 1e-5, central=True)
    assert v.measured["misses where a rival reaches", "sdre,N=20"] == 4 and v.status == P_


def test_cost_verdict_needs_the_median_and_every_member():
    assert fig13.equal_cost(_runs()).status == R_
    # cheaper on the median, but above the tuned symmetric feedback on one member
    v = fig13.equal_cost(_runs(J={"sdre_local_R1": [1.5, 1.5, 1.5, 2.1]}))
    m = v.measured
    assert m["median below every rival", "sdre_local,R=1,N=20"]
    assert m["members below the cheapest rival", "sdre_local,R=1,N=20"] == 3
    assert v.status == P_
    # above a rival's median: fails even if ... both candidates fail -> not reproduced
    v = fig13.equal_cost(_runs(J={"sdre_local_R1": 2.2, "mpc_local_R1": 2.2}))
    assert v.status == N_
    assert not v.measured["median below every rival", "sdre_local,R=1,N=20"]
    # MPC is compared on its members only (0 and 1): expensive elsewhere does not count
    v = fig13.equal_cost(_runs(J={"local_symmetric_R1_tuned": [2.0, 2.0, 1.0, 1.0],
                                  "sdre_local_R1": [1.5, 1.5, 0.9, 0.9]}))
    assert v.measured["members", "mpc_local,R=1,N=20"] == 2 and v.status == R_


def test_gap_share_is_the_closed_fraction():
    runs = _runs(J={"sdre_local_R1": [1.5, 2.0, 1.0, 2.5]})
    # best local rival 2.0 (tuned symmetric), optimum 1.0
    share = gap_share(wide(runs, "J"), "sdre_local_R1",
                      ["local_mean_R1_tuned", "local_symmetric_R1_tuned"], "optimum")
    np.testing.assert_allclose(share.to_numpy(), [0.5, 0.0, 1.0, -0.5])
    v = fig13.gap_closed(runs)
    assert v.measured["median share of the gap closed", "sdre_local,R=1,N=20"] == \
        pytest.approx(0.25)
    assert v.status == R_
    v = fig13.gap_closed(_runs(J={"sdre_local_R1": 2.5, "mpc_local_R1": 2.0}))
    assert v.status == N_


def test_optimum_verdict_counts_a_cheaper_centralised_feedback():
    assert fig13.optimum_below(_runs()).status == R_
    v = fig13.optimum_below(_runs(J={"total_tuned": [0.5, 1.2, 1.2, 1.2]}))
    assert v.measured["violations", "N=20"] == 1 and v.status == P_


def test_gain_search_finds_a_known_minimum_and_records_every_evaluation():
    calls = []

    def f(g):
        calls.append(g)
        return (math.log(g) - math.log(2.5)) ** 2
    g, value, history = fair.tune(f, 0.1, 10.0, 9, 1e-5)
    assert g == pytest.approx(2.5, rel=1e-3)
    assert [h[0] for h in history] == calls and value == min(h[1] for h in history)
    # a minimum at the bound is found too, and never beaten by a scanned gain
    g, value, _ = fair.tune(lambda g: g, 0.1, 10.0, 9, 1e-5)
    assert g == pytest.approx(0.1, abs=1e-3) and value <= 0.1


def test_cohort_subsets_hold_both_halves():
    c = fair.Cohort(20, 10, 1, 2, 4, 4, 2, 10, 10)
    np.testing.assert_array_equal(c.subset(4), [0, 1, 5, 6])
    np.testing.assert_array_equal(c.subset(2), [0, 5])
    with pytest.raises(ValueError, match="mpc_members"):
        fair.Cohort(20, 10, 1, 2, 4, 3, 2, 10, 10)
    with pytest.raises(ValueError, match="mpc_local_members"):
        fair.Cohort(20, 10, 1, 2, 4, 2, 12, 10, 10)


def _problem_items():
    p = opt.Problem(nu=0.25, t_end=0.5, dt=0.05, grid="stage")
    x, v = np.random.default_rng(0).uniform(-1, 1, (2, 3, 4, 2))
    from replication.engine.controls import Total
    return [(p, x[b], v[b], Total(1.0), 3) for b in range(3)]


def test_members_map_gives_the_same_bits_in_processes_and_in_order():
    items = _problem_items()
    here = ensemble.map_members(fair._opt_member, items, workers=1, progress=False)
    there = ensemble.map_members(fair._opt_member, items, workers=2, progress=False)
    for a, b in zip(here, there):
        for p, q in zip(a, b):
            assert np.asarray(p).tobytes() == np.asarray(q).tobytes()
    direct = [fair._opt_member(it) for it in items]
    assert [float(r[3]) for r in here] == [float(r[3]) for r in direct]
    with pytest.raises(ValueError, match="workers"):
        ensemble.map_members(fair._opt_member, items, workers=0)


def test_members_map_on_dask_gives_the_same_bits():
    distributed = pytest.importorskip("distributed")
    items = _problem_items()[:2]
    here = ensemble.map_members(fair._opt_member, items, workers=1, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as c:
        there = ensemble.map_members(fair._opt_member, items, dask_address=c.scheduler_address,
                                     progress=False)
    for a, b in zip(here, there):
        assert np.asarray(a[0]).tobytes() == np.asarray(b[0]).tobytes()


def test_members_map_and_sweeps_share_one_dask_map():
    """Issue 30.5: one Dask map serves ensembles and sweeps, so an unreachable
    scheduler is the same one-line error from both."""
    pytest.importorskip("distributed")
    from replication.engine import sweep
    assert sweep.dask_map is ensemble.dask_map
    with pytest.raises(ValueError, match="unreachable"):
        ensemble.map_members(_pid, range(2), dask_address="tcp://127.0.0.1:9", progress=False)


def _pid(_):
    return os.getpid()


def test_few_members_run_in_this_process_by_default():
    # fewer than MEMBERS_PER_PROCESS members per core: no pool (its start costs seconds)
    few = ensemble.MEMBERS_PER_PROCESS * ensemble.workers_default() - 1
    assert ensemble.map_members(_pid, range(few), progress=False) == [os.getpid()] * few


def _fronts_learned(V_T, J, gains=(0.5, 1.0, 2.0), members=4):
    """A fronts table: the learned feedback at R = 1 at three gains, on ``members``."""
    return pd.DataFrame([{"N": 20, "family": "learned", "R": 1.0, "member": b, "J": J[b],
                          "V_T": V_T[b], "role": "learned", "parameter": "gain", "value": g}
                         for g in gains for b in range(members)])


def test_the_learned_feedback_is_a_candidate_of_the_ensemble_verdicts():
    """Issue 28: its rows at the fitted gain 1 (from ``fronts``, the same members) join
    verdicts (a) and (b) as ``learned_R1``; its other gains do not."""
    assert fig13.with_learned(_runs(), _fronts_learned([REACHED] * 4, [9.0] * 4)
                              .assign(role="rival")).equals(_runs())
    good = fig13.with_learned(_runs(), _fronts_learned([REACHED] * 4, [1.6] * 4))
    learned = good[good.strategy == "learned_R1"]
    assert len(learned) == 4 and set(learned.gain) == {1.0} and set(learned["info"]) == {"local"}
    assert fig13.equal_consensus(good, 1e-5).status == R_
    assert fig13.equal_cost(good).status == R_
    # misses member 1 (every rival reaches it), and costs more than the tuned symmetric
    bad = fig13.with_learned(_runs(), _fronts_learned([REACHED, MISSED, REACHED, REACHED],
                                                      [2.5] * 4))
    v = fig13.equal_consensus(bad, 1e-5)
    assert v.measured["misses where a rival reaches", "learned,R=1,N=20"] == 1
    assert v.status == P_
    c = fig13.equal_cost(bad)
    assert not c.measured["median below every rival", "learned,R=1,N=20"] and c.status == P_
