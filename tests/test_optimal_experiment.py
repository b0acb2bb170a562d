"""The ``optimal`` experiment (quick preset) and the checks of figures 11 and 12."""

import numpy as np
import pandas as pd
import pytest

from replication.paper import checks, theory
from replication.paper.claims import fig11, fig12
from replication.paper.experiments import optimal


def test_members_are_seeded_and_straddle_the_certified_region():
    c = optimal.CONFIG
    a, b = optimal.members(c), optimal.members(c)
    for p, q in zip(a, b):
        np.testing.assert_array_equal(p, q)
    x, v, X0, V0, inside = a
    bound = theory.hhk_v0_max(X0, c.N)
    assert inside.sum() == c.size // 2
    assert np.all(V0[inside] < bound[inside]) and np.all(V0[~inside] > 10 * bound[~inside])
    V = ((v - v.mean(axis=1, keepdims=True)) ** 2).sum(axis=-1).mean(axis=1)
    np.testing.assert_allclose(V, V0, rtol=1e-12)


def test_quick_logs_are_byte_identical_on_rerun_and_reused(tmp_path):
    first = optimal.run(optimal.QUICK, tmp_path / "a")
    second = optimal.run(optimal.QUICK, tmp_path / "b", force=True)
    for p, q in zip(first, second):
        assert p.read_bytes() == q.read_bytes()
    stamp = [p.stat().st_mtime_ns for p in first]
    optimal.run(optimal.QUICK, tmp_path / "a")  # current config hash: nothing is recomputed
    assert [p.stat().st_mtime_ns for p in first] == stamp
    data = optimal.load(optimal.QUICK, tmp_path / "a")
    runs = data["runs"]
    labels = [s for s, _ in optimal.QUICK.feedbacks()] + ["mpc", "mpc_local", "opt_quadratic",
                                                     "opt_sparse"]
    assert list(dict.fromkeys(runs.strategy)) == labels
    assert len(runs) == len(labels) * optimal.QUICK.size
    # the recorded parts add up to the recorded costs
    np.testing.assert_allclose(runs.J_quadratic, runs.JV + optimal.QUICK.nu * runs.u2, rtol=1e-14)
    raster = data["raster"]
    assert set(raster.strategy) <= set(optimal.QUICK.raster) and len(raster) > 0


def test_checks_pass_on_the_quick_data(tmp_path):
    optimal.run(optimal.QUICK, tmp_path)
    runs = optimal.load(optimal.QUICK, tmp_path)["runs"]
    v = fig11.optimum_below(runs, optimal.QUICK.M)
    assert v.status == checks.REPRODUCED
    assert v.measured["max |J_start - J_best| / J_best", "quadratic"] < 1e-12
    assert fig12.sparse_few(runs).status == checks.REPRODUCED


def _frame(opt_q=0.5, opt_s=0.3, mpc=0.7, share_s=0.05, V_T_mpc=1e-9, mpc_local=None,
           V_T_mpc_local=1e-9, V_T_local=1e-9):
    """Two members, three feedbacks (J 1, 2 and, local at R = 1, 1.5), MPC, two optima;
    known answers."""
    rows = []
    mpc_local = mpc if mpc_local is None else mpc_local
    for b in range(2):
        for s, kind, Jq, Js, share, V_T in (
                ("total", "feedback", 1.0, 1.0, 1.0, 1e-9), ("farthest", "feedback", 2.0, 2.0,
                                                              0.1, 1e-3),
                ("local_mean_R1", "feedback", 1.5, 1.5, 1.0, V_T_local),
                ("mpc", "mpc", mpc, mpc, 1.0, V_T_mpc),
                ("mpc_local", "mpc", mpc_local, mpc_local, 1.0, V_T_mpc_local),
                ("opt_quadratic", "optimum", opt_q, 0.9, 1.0, 1e-9),
                ("opt_sparse", "optimum", 0.9, opt_s, share_s, 1e-9)):
            rows.append({"strategy": s, "kind": kind, "member": b, "J_quadratic": Jq,
                         "J_sparse": Js, "J_start": 1.0, "max_u": 1.0, "V_T": V_T,
                         "controlled_mean": share, "controlled_median": share,
                         "controlled_active": share})
    return pd.DataFrame(rows)


def test_optimum_check_fails_when_a_feedback_is_cheaper():
    assert fig11.optimum_below(_frame(), None).status == checks.REPRODUCED
    v = fig11.optimum_below(_frame(opt_q=1.5), None)
    assert v.status == checks.PARTIAL and v.measured["violations", "quadratic"] == 2
    # a feedback above the bound M is not an admissible sparse start: the optimum is
    # then compared with the admissible ones only
    f = _frame(opt_s=1.5)
    assert fig11.optimum_below(f, None).status == checks.PARTIAL
    f.loc[f.strategy == "total", "max_u"] = 5.0
    assert fig11.optimum_below(f, 2.0).status == checks.REPRODUCED


def test_mpc_check_reports_which_side_is_crossed():
    assert fig11.mpc_between(_frame(), 1.0).status == checks.REPRODUCED
    v = fig11.mpc_between(_frame(mpc=1.6), 1.0)
    assert v.status == checks.NOT_REPRODUCED
    assert v.measured["members above the best feedback", "mpc"] == 2
    assert v.measured["members above the best feedback", "mpc_local"] == 2
    v = fig11.mpc_between(_frame(mpc=0.4), 1.0)
    assert v.measured["members below the optimum", "mpc_local"] == 2


def test_mpc_check_compares_at_equal_information():
    # decentralised MPC above the centralised total feedback (J 1) but below the local
    # feedback of its radius (J 1.5): between, at equal information
    v = fig11.mpc_between(_frame(mpc=0.7, mpc_local=1.2), 1.0)
    assert v.status == checks.REPRODUCED
    # centralised MPC at 1.2 is above total feedback: it fails
    v = fig11.mpc_between(_frame(mpc=1.2, mpc_local=1.2), 1.0)
    assert v.measured["members above the best feedback", "mpc"] == 2
    assert v.measured["members between", "mpc_local"] == 2
    # another radius: no local feedback of radius 2 among the rivals, so nothing bounds it
    assert fig11.rivals("mpc_local", 2.0, ["total", "local_mean_R1"]) == []
    assert fig11.rivals("mpc", 1.0, ["total", "local_mean_R1"]) == ["total"]


def test_consensus_check_reports_a_new_strategy_failing_where_a_feedback_succeeds():
    key = "fails where a feedback of equal information succeeds"
    assert fig11.consensus(_frame(), 1e-5, 1.0).status == checks.REPRODUCED
    v = fig11.consensus(_frame(V_T_mpc=1e-3), 1e-5, 1.0)
    assert v.status == checks.PARTIAL and v.measured[key, "mpc"] == 2
    # decentralised MPC failing where only the centralised total feedback succeeds is not
    # a failure at equal information; failing where the local feedback of its radius
    # succeeds is
    v = fig11.consensus(_frame(V_T_mpc_local=1e-3, V_T_local=1e-3), 1e-5, 1.0)
    assert v.status == checks.REPRODUCED and v.measured[key, "mpc_local"] == 0
    v = fig11.consensus(_frame(V_T_mpc_local=1e-3), 1e-5, 1.0)
    assert v.status == checks.PARTIAL and v.measured[key, "mpc_local"] == 2


def test_sparsity_check_fails_for_a_dense_sparse_optimum():
    assert fig12.sparse_few(_frame()).status == checks.REPRODUCED
    assert fig12.sparse_few(_frame(share_s=0.6)).status == checks.NOT_REPRODUCED


def test_quartiles_order_never_reached_last():
    q = fig11.quartiles([1.0, 2.0, np.inf, np.inf])
    assert q[0] == pytest.approx(1.75) and np.isinf(q[1]) and np.isinf(q[2])
