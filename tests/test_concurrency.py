"""Issue 15, items 5 and 6: identical sweeps started together in one folder all finish
with the right bytes (the checkpoints are locked: the later ones wait, then reuse or
resume), and a failed sweep leaves no empty checkpoint folder."""
import os
import subprocess
import sys

import pytest

from replication import controls as C
from replication.engine import sweep

ARGS = ["sweep", "--control", "total", "--N", "6", "--X0", "0.2,0.5,0.8,1.1", "--V0", "0.3,0.6,0.9",
        "--per-point", "20", "--t-end", "200", "--no-early-stop", "--dt", "0.05"]  # 3 chunks


def _env():
    return dict(os.environ, PYTHONPATH=os.pathsep.join(
        [os.getcwd(), os.environ.get("PYTHONPATH", "")]))


def test_three_identical_sweeps_at_once(tmp_path):
    solo = tmp_path / "solo"
    solo.mkdir()
    subprocess.run([sys.executable, "-m", "replication", *ARGS, "--out",
                    str(solo / "s.mcap")], check=True, env=_env(), capture_output=True,
                   timeout=600)
    want = (solo / "s.mcap").read_bytes()
    shared = tmp_path / "shared"
    shared.mkdir()
    outs = ["a.mcap", "a.mcap", "b.mcap"]
    procs = [subprocess.Popen([sys.executable, "-m", "replication", *ARGS, "--out",
                               str(shared / o)], env=_env(), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for o in outs]
    results = [p.communicate(timeout=600) for p in procs]
    for p, (out, err) in zip(procs, results):
        assert p.returncode == 0, err
        assert "Traceback" not in err and "No such file" not in err, err
    assert (shared / "a.mcap").read_bytes() == want
    assert (shared / "b.mcap").read_bytes() == want
    # checkpoints, lock files and temporary files are all gone
    assert sorted(os.listdir(shared)) == ["a.mcap", "b.mcap"]


def test_a_failed_sweep_leaves_no_empty_checkpoint_folder(tmp_path, monkeypatch):
    spec = sweep.SweepSpec(C.Total(1.0), N=3, X0=[0.1], V0=[0.1], per_point=2, t_end=1.0,
                           early_stop=False)

    def fail(*a, **k):
        raise OSError("disk gone")
    monkeypatch.setattr(sweep, "run_points", fail)
    ckpt = tmp_path / ".partial"
    with pytest.raises(OSError):
        sweep.run_sweep(spec, checkpoint_dir=str(ckpt), progress=False)
    assert os.listdir(tmp_path) == []


def test_finished_chunks_of_a_failed_sweep_are_kept(tmp_path, monkeypatch):
    spec = sweep.SweepSpec(C.Total(1.0), N=3, X0=[0.1, 0.2], V0=[0.1], per_point=2,
                           t_end=1.0, early_stop=False)
    real = sweep.run_points
    calls = []

    def second_fails(s, points):
        calls.append(points)
        if len(calls) == 2:
            raise OSError("disk gone")
        return real(s, points)
    monkeypatch.setattr(sweep, "run_points", second_fails)
    ckpt = tmp_path / ".partial"
    with pytest.raises(OSError):
        sweep.run_sweep(spec, checkpoint_dir=str(ckpt), runs_per_chunk=2, progress=False)
    assert os.listdir(ckpt) == [spec.config_hash()]         # the lock file is gone
    assert os.listdir(ckpt / spec.config_hash()) == ["chunk-00000.json"]
