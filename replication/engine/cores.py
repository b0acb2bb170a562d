"""How many cores this process can use now, measured rather than assumed.

Spreading one run's agents over threads (``compiled.run_batch``) synchronises the
threads four times per RK4 step.  When other processes hold the cores, the kernel
deschedules one of our threads for a time slice (milliseconds, longer than a stage
at N = 1000) and every other thread waits at the barrier: on a 2-core machine with
two busy processes the split ran at 0.46x one thread (issue 21, part 7).  So the
split is used only over cores that are actually free.

The measure: over the interval since the previous call, the idle time of the CPUs
this process may run on (``/proc/stat``, idle + iowait) plus this process's own
CPU time, per second of wall time.  Both what we left unused and what we used
ourselves count, so the answer does not depend on whether the last call was split:
quiet, 2 cores give about 2; one busy process beside one thread of ours, about 1;
two busy processes, about 2/3.  Over intervals too short for the kernel's clock
ticks the previous answer stands; with no recent interval (the first call, or
after a pause) the instantaneous count of runnable tasks (``/proc/loadavg``)
stands in.  Without ``/proc`` (not Linux) every allowed core counts as free.

The answer only chooses how the work is scheduled, never what is computed: every
schedule gives the same bits (tests/test_threads.py).
"""
from __future__ import annotations

import os
import threading
import time

#: an interval shorter than this (s) is a few clock ticks per core: too coarse to judge
MIN_INTERVAL = 0.05
#: an interval longer than this (s) says little about now
MAX_INTERVAL = 2.0

_lock = threading.Lock()
_last: dict = {}  # pid -> (wall, idle + own CPU seconds, answer)


def allowed() -> set:
    """The CPUs this process may run on."""
    try:
        return os.sched_getaffinity(0)
    except (AttributeError, OSError):
        return set(range(os.cpu_count() or 1))


def _idle_seconds(cpus) -> float | None:
    """Idle plus iowait seconds since boot of ``cpus``, or None without ``/proc/stat``."""
    try:
        with open("/proc/stat") as f:
            lines = f.read().splitlines()
        tick = os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, AttributeError):
        return None
    total = 0
    for line in lines:
        name, *fields = line.split()
        if name[:3] == "cpu" and name[3:].isdigit() and int(name[3:]) in cpus:
            total += int(fields[3]) + int(fields[4])
    return total / tick


def _runnable_elsewhere() -> int | None:
    """Tasks runnable now besides the caller (``/proc/loadavg``), or None."""
    try:
        with open("/proc/loadavg") as f:
            return max(0, int(f.read().split()[3].split("/")[0]) - 1)
    except (OSError, ValueError, IndexError):
        return None


def free(limit: int) -> int:
    """The cores this process can use now, between 1 and ``limit``."""
    cpus = allowed()
    limit = max(1, min(limit, len(cpus)))
    if limit == 1:
        return 1
    idle = _idle_seconds(cpus)
    if idle is None:
        return limit
    now, used = time.monotonic(), idle + time.process_time()
    with _lock:
        wall, before, answer = _last.get(os.getpid(), (-MAX_INTERVAL, 0.0, None))
        span = now - wall
        if answer is not None and span < MIN_INTERVAL:
            return answer
        if span <= MAX_INTERVAL:
            cores = (used - before) / span
        else:
            others = _runnable_elsewhere()
            cores = len(cpus) - (0 if others is None else others)
        answer = max(1, min(limit, round(cores)))
        _last[os.getpid()] = (now, used, answer)
    return answer
