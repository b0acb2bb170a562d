"""Every experiment end to end with --quick presets: logs written, reused, deterministic."""
import dataclasses
import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest

from replication import experiments, logs, simulate, theory
from replication.experiments import regions


def _run_cli(root, *args):
    env = dict(os.environ, REPLICATION_ROOT=str(root))
    return subprocess.run([sys.executable, "-m", "replication", *args], env=env,
                          capture_output=True, text=True, timeout=900)


def _digests(folder):
    return {f: hashlib.sha256((folder / f).read_bytes()).hexdigest()
            for f in sorted(os.listdir(folder)) if f.endswith(".mcap")}


@pytest.fixture(scope="module")
def quick_root(tmp_path_factory):
    """Every experiment's quick logs, written by the command line in its own process
    (the session's ``quick_data`` is written inside this one)."""
    root = tmp_path_factory.mktemp("quick")
    done = _run_cli(root, "data", "--quick")
    assert done.returncode == 0, done.stderr
    return root


def test_every_experiment_writes_valid_logs(quick_root):
    folder = quick_root / "data" / "quick"
    for name, exp in experiments.EXPERIMENTS.items():
        for path in exp.module.paths(exp.quick, folder):
            assert path.exists(), path
            logs.validate(str(path))


def test_rerun_in_another_process_is_byte_identical(quick_root, quick_data):
    assert _digests(quick_root / "data" / "quick") == _digests(quick_data / "data" / "quick")


def test_current_logs_are_reused_and_changed_configs_recomputed(quick_root, monkeypatch):
    monkeypatch.setenv("REPLICATION_ROOT", str(quick_root))
    folder = quick_root / "data" / "quick"
    before = {p: os.stat(p).st_mtime_ns for p in folder.glob("*.mcap")}
    for name in experiments.EXPERIMENTS:
        experiments.ensure(name, quick=True)
    assert before == {p: os.stat(p).st_mtime_ns for p in folder.glob("*.mcap")}
    # another seed is a different config: written elsewhere, the recorded data untouched
    experiments.ensure("leader", quick=True, seed=99)
    assert (folder / "seed99" / "leader-q1.mcap").exists()
    assert before == {p: os.stat(p).st_mtime_ns for p in folder.glob("*.mcap")}


def test_quick_regions_labels_agree_with_plain_rk4(quick_root, monkeypatch):
    monkeypatch.setenv("REPLICATION_ROOT", str(quick_root))
    for name in ("regions2", "regions20"):
        val = experiments.load(name, quick=True).validation
        if len(val):
            assert (val.consensus_plain == val.consensus_early).mean() >= 0.99


def _run_spec(cfg, specs, key, row):
    """(sweep spec, grid index) that drew a row of a panel or of the inside runs."""
    if key != "inside":
        return specs[key], row.ix
    k, m = cfg.radii.index(row.R), row.ix
    X0 = cfg.inside_X0[m] * cfg.X0_max[k]
    vmax = float(theory.local_v0_max(X0, cfg.N, row.R, cfg.gamma))
    return dataclasses.replace(specs[(row.form, row.R)], X0=[X0],
                               V0=[g * vmax for g in cfg.inside_V0],
                               spawn_key=(regions.INSIDE, k, m)), 0


def test_two_agent_runs_match_the_exact_criterion(quick_root, monkeypatch):
    """For N = 2 the exact criterion (theory) predicts the simulated label.  The quick
    horizon (T = 200) is short: a run the criterion sends to consensus may still be above
    the threshold at T, but never the other way round.  Such a run is labelled at the
    horizon or by the finite-horizon separation bound; plain RK4 to T confirms the latter."""
    from replication.sweep import point_initial_conditions
    monkeypatch.setenv("REPLICATION_ROOT", str(quick_root))
    cfg = experiments.EXPERIMENTS["regions2"].quick
    specs = {(form, R): spec for form, R, spec in cfg.panels()}
    data = experiments.load("regions2", quick=True)
    for key, frame in [*data.panels.items(), ("inside", data.inside)]:
        differ = frame[frame.exact != frame.consensus]
        assert differ.exact.all() and differ.reason.isin(["horizon", "separated"]).all(), key
        assert (frame.exact == frame.consensus).mean() >= 0.9, key
        for row in differ[differ.reason == "separated"].itertuples():
            spec, i = _run_spec(cfg, specs, key, row)
            x, v = point_initial_conditions(spec, i, row.iv)
            res = simulate(x[row.rep], v[row.rep], spec.control, kernel=spec.kernel,
                           dt=spec.dt, t_end=spec.t_end, store="observables")
            assert res.V[-1] > spec.threshold, (key, row.ix, row.iv, row.rep)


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
        experiments.ensure("regions20", quick=True, force=True)
    calls.clear()
    monkeypatch.setattr(regions, "run_sweep", lambda spec, **kw: calls.append(spec.X0)
                        or real(spec, **kw))
    experiments.ensure("regions20", quick=True, force=True)
    assert panels_called() == len(cfg.panels()) - 1  # the first panel was not redone
    assert not list((tmp_path / "data" / "quick" / ".partial").glob("*-forced.json"))
    for path in regions.paths(cfg, tmp_path / "data" / "quick"):
        logs.validate(str(path))


def _unit_draws(spec, i=0, j=0):
    """The raw uniform draws of a grid point, before the rescaling to (X0, V0)."""
    from replication.observables import spread
    from replication.sweep import point_initial_conditions
    x, v = point_initial_conditions(spec, i, j)
    return np.concatenate([(x / np.sqrt(spread(x))[:, None, None]).ravel(),
                           (v / np.sqrt(spread(v))[:, None, None]).ravel()])


def _region_specs(cfg, monkeypatch):
    """Every SweepSpec a region experiment draws from: panels and inside-region sweeps."""
    import pandas as pd
    from replication.experiments import regions
    specs = [spec for _, _, spec in cfg.panels()]
    seen = []
    monkeypatch.setattr(regions, "run_sweep", lambda s, **k: seen.append(s) or pd.DataFrame(
        {"ix": [0], "iv": [0], "rep": [0]}))
    for form, R, spec in cfg.panels():
        if form == cfg.forms[0]:
            regions._inside(cfg, form, R, spec)
    return specs, seen


def test_panel_and_inside_seeds_never_collide_across_experiment_seeds(monkeypatch):
    """Issue 11, item 4: seeds derive from SeedSequence spawn keys, not arithmetic, so seed
    20 panel 1 does not draw what seed 1020 panel 0 draws (nor 120 the inside runs of 20)."""
    from replication.experiments import regions
    draws = {}
    for seed in (20, 21, 120, 1020, 1021):
        panels, inside = _region_specs(regions.MANY.with_seed(seed), monkeypatch)
        forms = {}
        for (form, R, _), spec in zip(regions.MANY.panels(), panels):
            forms.setdefault(R, []).append(_unit_draws(spec))
        for R, same_R in forms.items():  # both forms of one radius: paired, same draws
            assert all(np.array_equal(same_R[0], d) for d in same_R)
            draws[(seed, "panel", R)] = same_R[0]
        for n, spec in enumerate(inside):
            draws[(seed, "inside", n)] = _unit_draws(spec)
    keys = list(draws)
    for a in range(len(keys)):
        for b in range(a + 1, len(keys)):
            assert not np.array_equal(draws[keys[a]], draws[keys[b]]), (keys[a], keys[b])


def test_options_reach_only_experiments_that_take_them():
    assert experiments.accepts_dask("regions20") and not experiments.accepts_dask("leader")
