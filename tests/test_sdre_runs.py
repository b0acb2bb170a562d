"""SDRE feedback as a user runs it (issue 23): sweeps with and without early labels, Dask
with the same rows as a local run, and ``--control sdre --param ...`` on the command line."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import replication as rp
from replication import cli, controls as C, logs, sweep

SMALL = ["--N", "4", "--X0", "0.1,0.5", "--V0", "0.1", "--per-point", "2", "--t-end", "20"]


def spec(control, **kw):
    base = dict(control=control, N=5, X0=[0.2, 1.5], V0=[0.1, 1.0], per_point=3, seed=4,
                t_end=30.0)
    base.update(kw)
    return sweep.SweepSpec(**base)


def test_centralised_sweep_labels_early_from_the_declared_rate_and_runs_agree():
    """The declared rate certifies every run (V decays at least like exp(-2t/sqrt(nu)),
    from any state); the plain runs to the horizon agree."""
    early = sweep.run_sweep(spec(C.SDRE(nu=0.25)), progress=False)
    assert early.consensus.all() and (early.reason != "horizon").all()
    plain = sweep.run_sweep(spec(C.SDRE(nu=0.25), early_stop=False), progress=False)
    assert plain.consensus.all() and (plain.reason == "horizon").all()


def test_local_sweep_runs_to_the_horizon_and_matches_simulate():
    """SDRE-local declares only its rate inside the balls: a run that does not provably
    stay in them is integrated to T, and its label is the horizon V of the same run made
    by simulate."""
    s = spec(C.SDRE(nu=0.25, R=0.5))
    frame = sweep.run_sweep(s, progress=False)
    assert set(frame.reason) <= {"horizon", "certified"}
    row = frame.iloc[-1]
    assert row.reason == "horizon"
    x0, v0 = sweep.point_initial_conditions(s, int(row.ix), int(row.iv))
    run = rp.simulate(x0, v0, s.control, dt=s.dt, t_end=s.t_end, store="observables")
    k = int(row.rep)
    assert run.V[k, -1] == row.V_decided and (run.V[k, -1] <= s.threshold) == row.consensus


def test_dask_gives_the_rows_of_a_local_run():
    distributed = pytest.importorskip("distributed")
    s = spec(C.SDRE(nu=0.25, R=1.0))
    local = sweep.run_sweep(s, runs_per_chunk=4, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        remote = sweep.run_sweep(s, runs_per_chunk=4, dask_address=cluster.scheduler_address,
                                 progress=False)
    pd.testing.assert_frame_equal(local, remote)


def test_command_line_sdre_with_its_fields(tmp_path, capsys):
    out = tmp_path / "sdre.mcap"
    code = cli.main(["sweep", "--control", "sdre", "--param", "nu=0.5", "--param", "R=1",
                     *SMALL, "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "declares no guarantees" not in captured.err   # the local one: inside its balls
    frame = logs.load_sweep(str(out))
    control = frame.attrs["params"]["sweep"]["control"]
    assert control == {"name": "SDRE", "nu": 0.5, "R": 1.0} and len(frame) == 4
    code = cli.main(["sweep", "--control", "sdre", *SMALL, "--out", str(tmp_path / "c.mcap")])
    assert code == 0 and "declares no guarantees" not in capsys.readouterr().err
    assert (logs.load_sweep(str(tmp_path / "c.mcap")).reason != "horizon").all()


@pytest.mark.parametrize("argv, words", [
    (["--param", "nu=0"], ("nu", "[1e-12, 1e+12]")),
    (["--param", "nu=1e300"], ("nu", "[1e-12, 1e+12]", "1e+300")),   # was ZeroDivisionError
    (["--param", "R=-1"], ("R must be in [0, inf",)),
    (["--param", "nu=abc"], ("nu", "number")),
    (["--param", "gamma=1"], ("gamma", "nu", "R")),
    (["--R", "1"], ("--R", "--param")),
])
def test_command_line_bad_sdre_fields_are_one_line(tmp_path, capsys, argv, words):
    code = cli.main(["sweep", "--control", "sdre", *argv, *SMALL,
                     "--out", str(tmp_path / "x.mcap")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err


def test_sdre_is_a_name_of_the_controls_module_without_an_import_of_it():
    """``controls.SDRE`` resolves on first use; no other control's reuse key reads sdre.py."""
    from replication.engine import keys
    assert C.SDRE is __import__("replication.engine.sdre", fromlist=["SDRE"]).SDRE
    assert "SDRE" in C.ELSEWHERE
    assert "replication.engine.sdre" not in keys.module_closure(["replication.engine.controls"])
    assert "replication.engine.sdre" in keys.module_closure(["replication.engine.sdre"])
    assert np.isfinite(C.SDRE(nu=1.0).guarantees.rate(3))
