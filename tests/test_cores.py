"""One run's agents go over threads only on cores that are free (issue 21, part 7): the
measure of :mod:`replication.engine.cores`, and what ``run_batch`` does with it.  The
speed itself is a benchmark (``make bench``, section "load"), not a test."""
from __future__ import annotations

import numba
import numpy as np
import pytest

from replication import controls as C, kernels as K
from replication.engine import compiled, cores
from replication.initial import initial_conditions
from replication.integrate import _compiled


class Clock:
    """Fake wall time, own CPU time and idle time of the machine's CPUs."""

    def __init__(self, monkeypatch, cpus=2):
        self.wall = self.own = self.idle = 100.0
        monkeypatch.setattr(cores, "_last", {})
        monkeypatch.setattr(cores, "allowed", lambda: set(range(cpus)))
        monkeypatch.setattr(cores.time, "monotonic", lambda: self.wall)
        monkeypatch.setattr(cores.time, "process_time", lambda: self.own)
        monkeypatch.setattr(cores, "_idle_seconds", lambda cpus: self.idle)
        monkeypatch.setattr(cores, "_runnable_elsewhere", lambda: 0)

    def advance(self, seconds, own_cores, idle_cores):
        self.wall += seconds
        self.own += seconds * own_cores
        self.idle += seconds * idle_cores


def test_free_cores_count_what_others_leave_unused(monkeypatch):
    clock = Clock(monkeypatch)
    assert cores.free(2) == 2  # no interval yet: nothing else runnable
    cases = [  # (own cores used, idle cores) over 0.2 s -> answer
        ((1.0, 1.0), 2),    # quiet, one thread of ours
        ((2.0, 0.0), 2),    # quiet, split over both
        ((1.0, 0.0), 1),    # one busy process beside our one thread
        ((4 / 3, 0.0), 1),  # one busy process beside our split
        ((2 / 3, 0.0), 1),  # two busy processes, our one thread
        ((1.0, 0.0), 1),    # two busy processes, our split
        ((0.0, 0.0), 1),    # never fewer than one
    ]
    for (own, idle), want in cases:
        clock.advance(0.2, own, idle)
        assert cores.free(2) == want, (own, idle)
    clock.advance(0.2, 1.0, 1.0)
    assert cores.free(1) == 1  # never more than asked
    clock.advance(0.2, 0.0, 8.0)
    assert cores.free(8) == 2  # nor than the CPUs this process may use


def test_intervals_too_short_keep_the_answer_and_old_ones_ask_the_run_queue(monkeypatch):
    clock = Clock(monkeypatch)
    assert cores.free(2) == 2  # no interval yet: nothing else runnable
    clock.advance(0.2, 1.0, 0.0)
    assert cores.free(2) == 1
    clock.advance(0.01, 0.0, 2.0)  # a few clock ticks: not judged
    assert cores.free(2) == 1
    clock.advance(0.2, 1.0, 1.0)  # judged from the start of the short one
    assert cores.free(2) == 2
    clock.advance(60.0, 0.0, 0.0)  # a minute ago says little about now
    monkeypatch.setattr(cores, "_runnable_elsewhere", lambda: 2)
    assert cores.free(2) == 1
    monkeypatch.setattr(cores, "_runnable_elsewhere", lambda: 0)
    clock.advance(60.0, 0.0, 0.0)
    assert cores.free(2) == 2


def test_the_real_measure_stays_in_range():
    for _ in range(3):
        assert 1 <= cores.free(2) <= min(2, len(cores.allowed()))
    assert cores.free(1) == 1


def _advance(integ, x, v, params, **kw):
    """Two steps of ``run_batch`` from copies of ``(x, v)``."""
    x, v = x.copy(), v.copy()
    B, N, d = x.shape
    outs = (np.zeros((B, 0, N, d)), np.zeros((B, 0, N, d)), np.zeros((B, 2)),
            np.zeros((B, 2)), np.zeros((B, 2, d)))
    compiled.run_batch(integ, x, v, 0.05, 2, 2, *params, outs, np.full(B, -1), **kw)
    return x, v


@pytest.mark.parametrize("free", [1, 2])
def test_a_lone_large_run_is_split_only_over_free_cores(monkeypatch, free):
    """With one core free the run stays on the calling thread (the split integrator is
    not even compiled); with two it is split; the bits are those of any forced split."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads (NUMBA_NUM_THREADS)")
    monkeypatch.setattr(compiled.cores, "free", lambda limit: min(free, limit))
    integ, *params = _compiled(K.CuckerSmale(1.0), C.Total(0.7))
    fresh = compiled.Integrator(integ._build)  # its split compiles on first use
    x, v = initial_conditions(21, 1, compiled.SPLIT_MIN_AGENTS, 2, 1.0, 0.5)
    before = numba.get_num_threads()
    numba.set_num_threads(2)
    try:
        got = _advance(fresh, x, v, params)
    finally:
        numba.set_num_threads(before)
    assert (fresh._split is not None) == (free == 2)
    ref = _advance(integ, x, v, params, blocks=1)
    for other in (got, _advance(integ, x, v, params, blocks=3)):
        assert other[0].tobytes() == ref[0].tobytes()
        assert other[1].tobytes() == ref[1].tobytes()
    assert not np.array_equal(ref[0], x)
