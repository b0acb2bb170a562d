"""Every experiment end to end with --quick presets: logs written, reused, deterministic."""
import hashlib
import os
import subprocess
import sys

import pytest

from replication import experiments as E, logs


def _run_cli(root, *args):
    env = dict(os.environ, REPLICATION_ROOT=str(root))
    return subprocess.run([sys.executable, "-m", "replication", *args], env=env,
                          capture_output=True, text=True, timeout=900)


def _digests(folder):
    return {f: hashlib.sha256((folder / f).read_bytes()).hexdigest()
            for f in sorted(os.listdir(folder)) if f.endswith(".mcap")}


@pytest.fixture(scope="module")
def quick_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("quick")
    for name in E.EXPERIMENTS:
        done = _run_cli(root, "run", name, "--quick")
        assert done.returncode == 0, done.stderr
    return root


def test_every_experiment_writes_valid_logs(quick_root):
    folder = quick_root / "data" / "quick"
    for name, exp in E.EXPERIMENTS.items():
        for path in exp.module.paths(exp.quick, folder):
            assert path.exists(), path
            logs.validate(str(path))


def test_rerun_in_another_process_is_byte_identical(quick_root, tmp_path):
    for name in E.EXPERIMENTS:
        assert _run_cli(tmp_path, "run", name, "--quick").returncode == 0
    assert _digests(quick_root / "data" / "quick") == _digests(tmp_path / "data" / "quick")


def test_current_logs_are_reused_and_changed_configs_recomputed(quick_root, monkeypatch):
    monkeypatch.setenv("REPLICATION_ROOT", str(quick_root))
    folder = quick_root / "data" / "quick"
    before = {p: os.stat(p).st_mtime_ns for p in folder.glob("*.mcap")}
    for name in E.EXPERIMENTS:
        E.ensure(name, quick=True)
    assert before == {p: os.stat(p).st_mtime_ns for p in folder.glob("*.mcap")}
    # another seed is a different config: written elsewhere, the recorded data untouched
    E.ensure("leader", quick=True, seed=99)
    assert (folder / "seed99" / "leader-q1.mcap").exists()
    assert before == {p: os.stat(p).st_mtime_ns for p in folder.glob("*.mcap")}


def test_quick_regions_labels_agree_with_plain_rk4(quick_root, monkeypatch):
    monkeypatch.setenv("REPLICATION_ROOT", str(quick_root))
    for name in ("regions2", "regions20"):
        val = E.load(name, quick=True)["validation"]
        if len(val):
            assert (val.consensus_plain == val.consensus_early).mean() >= 0.99


def test_two_agent_runs_match_the_exact_criterion(quick_root, monkeypatch):
    """For N = 2 the exact criterion (theory) predicts the simulated label."""
    monkeypatch.setenv("REPLICATION_ROOT", str(quick_root))
    for key, frame in E.load("regions2", quick=True).items():
        if key != "validation":
            assert (frame.exact == frame.consensus).mean() >= 0.95, key


@pytest.mark.parametrize("args", [["run", "nope"], ["run"], ["run", "leader", "--seed", "-1"],
                                  ["frobnicate"], ["run", "leader", "--bogus"],
                                  ["sweep", "--out", "x.mcap", "--N", "1"],
                                  ["sweep", "--out", "x.mcap", "--q", "2", "--control", "leader"]])
def test_bad_command_lines_exit_2_with_one_line(tmp_path, args):
    done = _run_cli(tmp_path, *args)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr


def test_interrupted_forced_run_resumes_finished_panels(tmp_path, monkeypatch):
    """`make data` (a forced run) interrupted after some panels redoes only the rest."""
    from replication.experiments import regions
    monkeypatch.setenv("REPLICATION_ROOT", str(tmp_path))
    cfg = regions.MANY_QUICK
    calls = []
    real = regions.run_sweep

    def panels_called():
        return sum(len(X0) > 1 for X0 in calls)  # inside-region sweeps have one X0

    def flaky(spec, **kw):
        calls.append(spec.X0)
        if panels_called() == 2:
            raise KeyboardInterrupt
        return real(spec, **kw)

    monkeypatch.setattr(regions, "run_sweep", flaky)
    with pytest.raises(KeyboardInterrupt):
        E.ensure("regions20", quick=True, force=True)
    calls.clear()
    monkeypatch.setattr(regions, "run_sweep", lambda spec, **kw: calls.append(spec.X0)
                        or real(spec, **kw))
    E.ensure("regions20", quick=True, force=True)
    assert panels_called() == len(cfg.panels()) - 1  # the first panel was not redone
    assert not list((tmp_path / "data" / "quick" / ".partial").glob("*-forced.json"))
    for path in regions.paths(cfg, tmp_path / "data" / "quick"):
        logs.validate(str(path))
