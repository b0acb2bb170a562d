"""Sweeps: proven early labels, seeds independent of chunking, resume, Dask."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from replication import controls as C, kernels as K, labels, sweep, theory
from replication.initial import initial_conditions

CS = K.CuckerSmale(1.0)


def small_spec(**kw):
    base = dict(control=C.Local(1.0), N=5, X0=[0.1, 0.6, 1.5], V0=[0.05, 0.4, 1.5],
                per_point=4, seed=3, t_end=300.0)
    base.update(kw)
    return sweep.SweepSpec(**base)


def test_certificate_at_t0_is_the_theorem():
    """labels.certified from the initial state is exactly eq. (HaHaKimLarge), chi family."""
    X0 = np.linspace(0.01, 1.0, 40)
    for R in (0.0, 1.0, 3.0):
        vmax = theory.local_v0_max(X0, 20, R)
        for factor, expect in ((0.98, True), (1.02, False)):
            # t_left = 0 and threshold = inf: only the theorem's condition decides
            got = labels.certified(C.Local(R, form="symmetric"), CS, 20, X0, factor * vmax,
                                   0.0, np.inf, dt=0.05)
            assert np.all(got == expect), (R, factor)


def test_certificate_bound_at_horizon_is_respected():
    """A certified run must really have V(T) below the threshold."""
    from replication import simulate
    x, v = initial_conditions(0, 30, 6, 2, 0.05, 0.02)
    ctrl = C.Local(2.0, form="symmetric")
    cert = labels.certified(ctrl, CS, 6, 0.05 * np.ones(30), 0.02 * np.ones(30), 40.0, 1e-5, dt=0.05)
    assert cert.any()
    res = simulate(x, v, ctrl, t_end=40.0, save_every=800, store="observables")
    assert np.all(res.V[cert, -1] <= 1e-5)


def test_separated_clusters_are_detected_and_consensus_is_not():
    # two clusters 50 apart flying apart at relative speed 2: no consensus ever
    x = np.array([[[0.0, 0.0], [0.1, 0.0], [50.0, 0.0], [50.1, 0.0]]])
    v = np.array([[[-1.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [1.0, 0.0]]])
    st, why = labels.decide(C.Uncontrolled(), CS, x, v, 1000.0, 1e-5, dt=0.05)
    assert st[0] == labels.NO_CONSENSUS and why[0] == "separated"
    # the same clusters approaching each other are not declared separated
    st, _ = labels.decide(C.Uncontrolled(), CS, x, -v, 1000.0, 1e-5, dt=0.05)
    assert st[0] != labels.NO_CONSENSUS
    # within the control radius the gap does not count
    st, _ = labels.decide(C.Local(100.0), CS, x, v, 1000.0, 1e-5, dt=0.05)
    assert st[0] != labels.NO_CONSENSUS


def test_early_labels_agree_with_plain_rk4():
    """Issue 4: labels with early stopping agree with plain RK4 to T (here all of them)."""
    for spec in (small_spec(), small_spec(control=C.Local(1.0, form="symmetric")),
                 small_spec(control=C.Uncontrolled(), N=2, X0=[0.05, 0.3], V0=[0.1, 0.7])):
        early = sweep.run_sweep(spec, progress=False)
        plain = sweep.run_sweep(sweep.SweepSpec(**{**spec.__dict__, "early_stop": False}),
                                progress=False)
        agree = (early.consensus == plain.consensus).mean()
        assert agree >= 0.99, (spec.control, agree)
        assert (plain.reason == "horizon").all()
        assert early.t_decided.mean() < spec.t_end  # early stopping actually happened


def test_results_do_not_depend_on_chunking():
    spec = small_spec()
    a = sweep.run_sweep(spec, runs_per_chunk=4, progress=False)
    b = sweep.run_sweep(spec, runs_per_chunk=1000, progress=False)
    pd.testing.assert_frame_equal(a, b)
    # the default chunk, sized by work (one chunk here), is a chunking like any other
    assert sweep.default_runs_per_chunk(spec.N) >= spec.runs
    pd.testing.assert_frame_equal(a, sweep.run_sweep(spec, progress=False))


def test_default_chunk_is_bounded_by_work():
    for N in (1, 2, 20, 100, 1000, 20_000):
        k = sweep.default_runs_per_chunk(N)
        assert 1 <= k <= sweep.CHUNK_RUNS_MAX
        assert k * N * N <= sweep.CHUNK_WORK or k == 1


def test_resume_after_interruption_counts_nothing_twice(tmp_path, monkeypatch):
    spec = small_spec()
    full = sweep.run_sweep(spec, runs_per_chunk=4, progress=False)
    calls = []
    real = sweep.run_points

    def flaky(s, pts):
        calls.append(tuple(pts))
        if len(calls) == 4:
            raise KeyboardInterrupt
        return real(s, pts)

    monkeypatch.setattr(sweep, "run_points", flaky)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(spec, runs_per_chunk=4, checkpoint_dir=str(tmp_path / "ckpt"),
                        progress=False)
    assert len(calls) == 4
    calls.clear()
    monkeypatch.setattr(sweep, "run_points", lambda s, pts: calls.append(tuple(pts)) or real(s, pts))
    resumed = sweep.run_sweep(spec, runs_per_chunk=4, checkpoint_dir=str(tmp_path / "ckpt"),
                              out=str(tmp_path / "s.mcap"), progress=False)
    n_chunks = len(spec.points)  # 4 runs per chunk = one point per chunk
    assert len(calls) == n_chunks - 3  # the three finished chunks were not recomputed
    pd.testing.assert_frame_equal(resumed, full)
    # checkpoints (and their emptied folder) are removed once the log is written
    assert os.listdir(tmp_path) == ["s.mcap"]


def test_kill_9_then_resume(tmp_path):
    out = tmp_path / "s.mcap"
    args = [sys.executable, "-m", "replication", "sweep", "--control", "local", "--R", "1",
            "--N", "12", "--X0", "0.2:1.5:6", "--V0", "0.2:2:6", "--per-point", "20",
            "--t-end", "400", "--out", str(out)]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    part = tmp_path / ".partial"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if part.exists() and any(f.endswith(".json") for _, _, fs in os.walk(part) for f in fs):
            break
        time.sleep(0.2)
    if proc.poll() is not None:
        pytest.skip("the sweep finished before it could be killed")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not out.exists()  # nothing finished-looking was left
    done = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    again = tmp_path / "again.mcap"
    subprocess.run(args[:-1] + [str(again)], check=True, capture_output=True, timeout=600)
    from replication import logs
    pd.testing.assert_frame_equal(logs.load_sweep(str(out)), logs.load_sweep(str(again)))


def test_dask_local_cluster_gives_identical_results():
    distributed = pytest.importorskip("distributed")
    spec = small_spec()
    local = sweep.run_sweep(spec, runs_per_chunk=8, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        remote = sweep.run_sweep(spec, runs_per_chunk=8, dask_address=cluster.scheduler_address,
                                 progress=False)
    pd.testing.assert_frame_equal(local, remote)


def test_unreachable_dask_fails_fast():
    pytest.importorskip("distributed")
    t0 = time.time()
    with pytest.raises(ValueError, match="unreachable"):
        sweep.run_sweep(small_spec(), dask_address="tcp://127.0.0.1:9", progress=False)
    assert time.time() - t0 < 30


@pytest.mark.parametrize("kw, name", [({"N": 1}, "N"), ({"per_point": 0}, "per_point"),
                                      ({"X0": [-1.0]}, "X0"), ({"dt": 0.0}, "dt"),
                                      ({"t_end": 1.03, "dt": 0.05}, "t_end")])
def test_bad_spec(kw, name):
    with pytest.raises(ValueError, match=name):
        small_spec(**kw)
