"""Issue 11, items 1, 2 and 11: sweep checkpoints under faults.

Checkpoints outlive the output's atomic rename (a failed or killed final write
loses nothing and leaves no orphan file), a damaged or edited chunk is detected
and recomputed, the work between two interruption points is bounded, and the
progress bar of a resumed sweep starts at the finished count.
"""
import json
import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from replication import controls as C, logs, sweep


def small_spec(**kw):
    base = dict(control=C.Local(1.0), N=4, X0=[0.1, 0.6, 1.5], V0=[0.05, 0.4, 1.5],
                per_point=4, seed=3, t_end=100.0)
    base.update(kw)
    return sweep.SweepSpec(**base)


@pytest.fixture(scope="module")
def full():
    return sweep.run_sweep(small_spec(), runs_per_chunk=8, progress=False)


def _counting(monkeypatch):
    calls = []
    real = sweep.run_points
    monkeypatch.setattr(sweep, "run_points", lambda s, pts: calls.append(list(pts)) or real(s, pts))
    return calls


def _chunk_files(ckpt):
    return sorted(Path(ckpt).rglob("chunk-*.json"))


def test_failed_final_write_keeps_every_chunk(tmp_path, monkeypatch, full):
    """Disk full during the write of the log: the chunks survive, no partial file is left,
    and the rerun recomputes nothing."""
    spec, ckpt, out = small_spec(), tmp_path / ".partial", tmp_path / "s.mcap"
    real = logs.container.write_mcap

    def disk_full(path, fill):
        def failing(w):
            fill(w)
            raise OSError(28, "No space left on device")
        return real(path, failing)

    monkeypatch.setattr(logs.container, "write_mcap", disk_full)
    with pytest.raises(OSError):
        sweep.run_sweep(spec, checkpoint_dir=str(ckpt), out=str(out), runs_per_chunk=8,
                        progress=False)
    assert not out.exists()
    assert sorted(os.listdir(tmp_path)) == [".partial"]  # no orphan s.mcap.partial-*
    assert len(_chunk_files(ckpt)) == len(sweep._chunks(spec, 8))
    monkeypatch.setattr(logs.container, "write_mcap", real)
    calls = _counting(monkeypatch)
    got = sweep.run_sweep(spec, checkpoint_dir=str(ckpt), out=str(out), runs_per_chunk=8,
                          progress=False)
    assert calls == []
    pd.testing.assert_frame_equal(got, full)
    pd.testing.assert_frame_equal(logs.load_sweep(str(out)).drop(columns=[]), full,
                                  check_dtype=False)
    assert os.listdir(tmp_path) == ["s.mcap"]  # no empty .partial/ beside the output


KILL_DURING_WRITE = """
import os, signal, sys
from replication import cli, logs
real = logs.container.write_mcap
def dying(path, fill):
    def fill_then_die(w):
        fill(w)
        os.kill(os.getpid(), signal.SIGKILL)
    return real(path, fill_then_die)
logs.container.write_mcap = dying
sys.exit(cli.main(sys.argv[1:]))
"""


def test_kill_9_during_the_final_write_loses_nothing(tmp_path, monkeypatch, capsys):
    out = tmp_path / "s.mcap"
    args = ["sweep", "--control", "local", "--R", "1", "--N", "4", "--X0", "0.1:1.5:3",
            "--V0", "0.05:1.5:3", "--per-point", "4", "--t-end", "100", "--out", str(out)]
    died = subprocess.run([sys.executable, "-c", KILL_DURING_WRITE, *args],
                          capture_output=True, text=True, timeout=300)
    assert died.returncode == -signal.SIGKILL, died.stderr
    assert not out.exists()
    orphans = [f for f in os.listdir(tmp_path) if f.startswith("s.mcap.partial-")]
    assert orphans  # the killed writer's file (nothing can remove it at kill time)
    assert _chunk_files(tmp_path / ".partial")  # the finished work survived the kill
    from replication import cli
    calls = _counting(monkeypatch)
    assert cli.main(args) == 0, capsys.readouterr().err
    assert calls == []  # resumed entirely from the checkpoints
    assert os.listdir(tmp_path) == ["s.mcap"]  # orphan and checkpoints gone
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    again = subprocess.run([sys.executable, "-m", "replication", *args[:-1],
                            str(fresh / "s.mcap")], capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert out.read_bytes() == (fresh / "s.mcap").read_bytes()


def _damage_keep_10_rows_and_flip(rec):
    rec["rows"] = rec["rows"][:10]
    rec["rows"][0]["consensus"] = not rec["rows"][0]["consensus"]


def _damage_flip_one_label(rec):
    rec["rows"][3]["consensus"] = not rec["rows"][3]["consensus"]


def _damage_edit_a_number(rec):
    rec["rows"][1]["V_decided"] *= 1.5


def _damage_move_points(rec):
    rec["points"] = [[0, 0]] * len(rec["points"])


DAMAGE = {"keep 10 rows and flip a label": _damage_keep_10_rows_and_flip,
          "flip one label": _damage_flip_one_label, "edit a number": _damage_edit_a_number,
          "other grid points": _damage_move_points}


@pytest.mark.parametrize("how", list(DAMAGE) + ["truncated", "not JSON", "empty list"])
def test_damaged_or_edited_chunk_is_recomputed(tmp_path, monkeypatch, full, how):
    spec, ckpt = small_spec(), tmp_path / "ckpt"
    sweep.run_sweep(spec, checkpoint_dir=str(ckpt), runs_per_chunk=8, progress=False)
    files = _chunk_files(ckpt)
    assert len(files) == len(sweep._chunks(spec, 8))  # kept: no out= was given
    victim = files[1]
    text = victim.read_text()
    if how in DAMAGE:
        rec = json.loads(text)
        DAMAGE[how](rec)
        victim.write_text(json.dumps(rec))
    else:
        victim.write_text({"truncated": text[:len(text) // 2], "not JSON": "\x00garbage",
                           "empty list": "[]"}[how])
    calls = _counting(monkeypatch)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = sweep.run_sweep(spec, checkpoint_dir=str(ckpt), runs_per_chunk=8, progress=False)
    assert calls == [sweep._chunks(spec, 8)[1]]  # exactly the damaged chunk, nothing else
    assert any(issubclass(w.category, sweep.CheckpointWarning) and victim.name in str(w.message)
               for w in caught)
    pd.testing.assert_frame_equal(got, full)


def test_chunks_bound_the_work_between_interruption_points(monkeypatch):
    """A chunk is the work Ctrl-C can drop: by default no call gets more than
    ``default_runs_per_chunk(N)`` runs (runs x N^2 at most ``CHUNK_WORK``), and at least
    two chunks here, so a checkpoint is written before the end."""
    spec = small_spec(X0=np.linspace(0.1, 1, 5).tolist(), V0=np.linspace(0.1, 1, 12).tolist(),
                      per_point=20, t_end=20.0)
    sizes = []
    real = sweep.run_points
    monkeypatch.setattr(sweep, "run_points",
                        lambda s, pts: sizes.append(len(pts) * s.per_point) or real(s, pts))
    sweep.run_sweep(spec, progress=False)
    most = sweep.default_runs_per_chunk(spec.N)
    assert spec.runs > most and most * spec.N ** 2 <= sweep.CHUNK_WORK
    assert sum(sizes) == spec.runs and max(sizes) <= most and len(sizes) >= 2


def test_progress_bar_of_a_resumed_sweep_starts_at_the_finished_count(tmp_path, monkeypatch,
                                                                      capsys):
    spec, ckpt = small_spec(), tmp_path / "ckpt"
    real = sweep.run_points
    calls = []

    def flaky(s, pts):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(s, pts)

    monkeypatch.setattr(sweep, "run_points", flaky)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(spec, checkpoint_dir=str(ckpt), runs_per_chunk=4, progress=False)
    monkeypatch.setattr(sweep, "run_points", real)
    capsys.readouterr()
    sweep.run_sweep(spec, checkpoint_dir=str(ckpt), runs_per_chunk=4, progress=True)
    err = capsys.readouterr().err
    first = err.replace("\r", "\n").strip().splitlines()[0]
    assert " 8/36 " in first, first  # two finished chunks of 4 runs, not 0/36


def test_orphan_partial_files_of_killed_writers_are_removed(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "s.mcap"
    orphan = tmp_path / f"s.mcap.partial-{dead.pid}-1"
    live = tmp_path / f"s.mcap.partial-{os.getpid()}-999"
    other = tmp_path / "t.mcap.partial-1-1"
    for f in (orphan, live, other):
        f.write_bytes(b"x" * 100)
    logs.write_sweep(str(out), [{"a": 1}])
    assert not orphan.exists()
    assert live.exists() and other.exists()  # a live writer's file, another log's file


def test_dask_scheduler_without_workers_times_out_with_a_message():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as c:
        with pytest.raises(ValueError, match="no workers"):
            sweep.run_sweep(small_spec(), dask_address=c.scheduler_address, dask_timeout=1.0,
                            progress=False)
