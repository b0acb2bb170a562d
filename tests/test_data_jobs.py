"""``replication data --jobs J`` (``make data``: 2): experiments in parallel processes write
the bytes a sequential run writes, and an experiment that reads others' logs
(``Experiment.after``) starts only once they are finished."""
import subprocess
import sys

import pytest

from replication import experiments

NAMES = ["regions2", "regions20", "convergence", "leader"]


def test_parallel_experiments_write_the_sequential_bytes_in_dependency_order(quick_copy,
                                                                              monkeypatch):
    root = quick_copy("jobs")
    monkeypatch.setenv("REPLICATION_ROOT", str(root))
    files = [p for n in NAMES for p in experiments.EXPERIMENTS[n].paths(quick=True)]
    recorded = {p: p.read_bytes() for p in files}   # written by ensure, one at a time
    for p in files:
        p.unlink()
    lines = []
    experiments.ensure_all(NAMES, jobs=2, quick=True, say=lines.append)
    assert {p: p.read_bytes() for p in files} == recorded

    def at(prefix):
        return next(k for k, line in enumerate(lines) if line.startswith(prefix))

    assert at("[data] regions2 done") < at("[data] convergence")
    assert at("[data] regions20 done") < at("[data] convergence")
    assert at("[data] regions20") < at("[data] regions2 done")   # two at once
    assert len([line for line in lines if " done (" in line]) == len(NAMES)


def test_jobs_below_one_are_refused_by_name():
    with pytest.raises(ValueError, match="jobs"):
        experiments.ensure_all(NAMES, jobs=0, quick=True)
    done = subprocess.run([sys.executable, "-m", "replication", "data", "--quick", "--jobs", "0"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and len(done.stderr.splitlines()) == 1
    assert "--jobs" in done.stderr and ">= 1" in done.stderr


def test_the_longest_chain_of_experiments_starts_first():
    """``make data`` on 2 cores: ``fair`` (and ``learned``) feed ``fair_regions``, the
    longest chain, so they start before the long independent sweeps; an experiment
    still comes after those it reads."""
    order = experiments.critical_first(list(experiments.EXPERIMENTS))
    assert order[0] == "fair" and order.index("fair_regions") < order.index("regions20")
    assert order.index("learned") < order.index("regions20")
    small = experiments.critical_first(["leader", "convergence", "regions20"])
    assert small.index("regions20") < small.index("leader")
