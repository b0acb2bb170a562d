"""``make bench``: integrator throughput and log reading speed.

Throughput is RK4 steps per second summed over the batch.  Every number is
printed beside a baseline run in the same process, as a ratio, so the numbers
compare across machines (and survive a busy machine better than absolutes):

1. built-in controls, compiled against the plain-numpy reference (``backend="numpy"``);
2. a user-written control and a user-written kernel (subclasses with their own
   hooks, as a user writes them) against the equivalent built-in: target >= 0.7x,
   N = 20, 100, 1000;
3. the cost of bit-identity: the compiled integrator without fastmath against the
   same integrator with ``fastmath=True`` (reassociation and FMA contraction,
   results that depend on the CPU);
4. one exact adjoint gradient of the optimal-control cost (``engine/optimal.py``:
   forward with stored stages plus the backward sweep) against a compiled forward
   run of the same size (``simulate``, one run, same steps) and against the adjoint's
   own forward (``optimal.evaluate``), on the step and the stage grid, N = 20 and 100
   in d = 2 and N = 100 in d = 3, in CPU seconds, medians of back-to-back rounds:
   target <= 3x (issue 17);
5. scale (issue 16): one run of N = 1000, 4000, 10000 agents in pair interactions
   per second per core (4 RK4 stages x N^2 pairs per step), next to a fused numba
   RK4 parallel over agents (the reference) and to as many runs as threads
   (target: one run >= 0.85 of that); a log-log plot of time per step against N,
   ``benchmarks/scale.png``;
6. the two pair layouts of ``rk4_template.py`` (all ordered pairs vectorised,
   or each unordered pair once) at N = 20, 100, 1000, 4000, for a rational and a
   ``pow`` kernel: ``compiled.halved_pays`` keeps the faster one;
7. peak memory of a sweep at N = 1000 with 100 runs per point (target < 2 GB), in a
   subprocess (``resource.getrusage`` max RSS);
8. one flock under load (issue 21, part 7): one run of N = 1000 over all threads
   against the same run on one thread, with 0, 1 and as many busy-loop processes as
   cores started by the bench, medians of back-to-back pairs; the default schedule
   (the cores free now, ``engine/cores.py``) and the split forced over all threads
   (target with every core busy: default >= 0.8x one thread);
9. the early labels at N = 20,000 (issue 21, part 6): a one-run, one-step sweep with
   early labels against the same sweep with ``early_stop=False`` (target <= 2x).
10. the SDRE feedback (``engine/sdre.py``, Chebyshev interpolation of its gain),
   centralised and with R = 1, against ``Local(1)`` at N = 20, 100, 1000 from
   ``initial_conditions(X0=0.5, V0=0.5)`` (partly overlapping balls), with issue 30's
   targets (<= 15x, 30x, 50x centralised; <= 40x, 300x at R = 1).

Target (issue 2): >= 4e5 steps/s for N = 20, d = 2, delta = 1, B = 1000.

    python benchmarks/bench.py [--only scale layouts memory ...]
"""
from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

import replication as rp
from replication import controls as C, kernels as K

CONTROLS = {
    "uncontrolled": C.Uncontrolled(),
    "total": C.Total(1.0),
    "leader": C.Leader(0.5),
    "perturbed": C.Perturbed(1.0, 10.0, 1e-5),
    "local-mean": C.Local(1.0),
    "local-symmetric": C.Local(1.0, form="symmetric"),
    "farthest": C.Farthest(1.0),
}


# what a user writes: the built-in Total feedback and delta = 1 kernel again, as
# subclasses with their own hooks (shared with tests/test_user_hooks.py, which checks
# that they give the built-ins' bits)
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_user_hooks import MyCS1 as UserKernel, MyTotal as UserTotal  # noqa: E402


def rate(x, v, control, steps, backend="numba", kernel=None, repeats=3):
    """Best-of-``repeats`` steps/s (summed over the batch)."""
    kernel = K.CuckerSmale(1.0) if kernel is None else kernel
    rp.simulate(x[:2], v[:2], control, kernel=kernel, t_end=0.05 * 2, backend=backend)
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        rp.simulate(x, v, control, kernel=kernel, dt=0.05, t_end=0.05 * steps,
                    save_every=steps, store="observables", backend=backend)
        best = max(best, x.shape[0] * steps / (time.perf_counter() - t0))
    return best


def rate_raw(fn, x, v, steps, hooks_params, repeats=3):
    """Steps/s of a given compiled ``rk4_batch`` (to compare two compilations)."""
    from replication.engine.compiled import run_batch
    B, N, d = x.shape
    best = 0.0
    for _ in range(repeats + 1):
        xx, vv = x.copy(), v.copy()
        outs = (np.zeros((B, 0, N, d)), np.zeros((B, 0, N, d)), np.zeros((B, 2)),
                np.zeros((B, 2)), np.zeros((B, 2, d)))
        t0 = time.perf_counter()
        run_batch(fn, xx, vv, 0.05, steps, steps, *hooks_params, outs, np.full(B, -1))
        best = max(best, B * steps / (time.perf_counter() - t0))
    return best


SIZES = {20: (1000, 200), 100: (100, 40), 1000: (4, 4)}  # N: (batch, steps)


def builtins_vs_numpy():
    print(f"{'N':>4} {'control':<16} {'compiled steps/s':>17} {'numpy steps/s':>14} {'ratio':>7}")
    for n in (2, 20, 100):
        batch = {2: 1000, 20: 1000, 100: 100}[n]
        steps = {2: 2000, 20: 200, 100: 40}[n]
        x, v = rp.initial_conditions(0, batch, n, 2, 1.0, 0.5)
        for name, control in CONTROLS.items():
            fast = rate(x, v, control, steps)
            nb = max(batch // 10, 2)
            slow = rate(x[:nb], v[:nb], control, max(steps // 10, 4), "numpy", repeats=1)
            print(f"{n:>4} {name:<16} {fast:>17.3g} {slow:>14.3g} {fast / slow:>7.1f}")


def user_vs_builtin():
    print(f"\n{'N':>5} {'case':<28} {'built-in':>10} {'user':>10} {'user/built-in':>14}")
    cases = {"control Total(1)": (UserTotal(1.0), None, C.Total(1.0), None),
             "kernel delta=1, Local(1)": (C.Local(1.0), UserKernel(), C.Local(1.0), None)}
    worst = np.inf
    for n, (batch, steps) in SIZES.items():
        x, v = rp.initial_conditions(2, batch, n, 2, 1.0, 0.5)
        for name, (uc, uk, bc, bk) in cases.items():
            built = rate(x, v, bc, steps, kernel=bk)
            user = rate(x, v, uc, steps, kernel=uk)
            worst = min(worst, user / built)
            print(f"{n:>5} {name:<28} {built:>10.3g} {user:>10.3g} {user / built:>14.2f}")
    print(f"worst user/built-in ratio {worst:.2f} (target >= 0.7)")


def fastmath_cost():
    from replication.engine.compiled import hook, integrator
    from replication.integrate import _compiled
    print(f"\n{'N':>5} {'case':<18} {'strict':>10} {'fastmath=True':>14} {'strict/fast':>12}")
    for n, (batch, steps) in SIZES.items():
        x, v = rp.initial_conditions(3, batch, n, 2, 1.0, 0.5)
        for name, control in (("local-mean", C.Local(1.0)), ("total", C.Total(1.0))):
            strict, *params = _compiled(K.CuckerSmale(1.0), control)
            fast = integrator(hook(K.CuckerSmale(1.0), "pair"), hook(control, "weight"),
                              hook(control, "apply"), fastmath=True)
            a = rate_raw(strict, x, v, steps, params)
            b = rate_raw(fast, x, v, steps, params)
            print(f"{n:>5} {name:<18} {a:>10.3g} {b:>14.3g} {a / b:>12.2f}")


def log_read():
    from replication import logs
    x, v = rp.initial_conditions(0, None, 100, 2, 1.0, 0.5)
    res = rp.simulate(x, v, C.Total(1.0), dt=0.05, t_end=100.0)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bench.mcap")
        logs.write_run(path, res)
        t0 = time.perf_counter()
        run = logs.load_run(path)
        el = time.perf_counter() - t0
        assert np.array_equal(run.x, res.x)
        print(f"\nload_run: 100 agents x {res.t.size} steps in {el:.3f} s "
              f"({os.path.getsize(path) / 1e6:.1f} MB)")


def _best(fn, repeats=5):
    fn()
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _paired(fns, repeats):
    """CPU seconds of the process (``time.process_time``) of each of ``fns`` run back to
    back ``repeats`` times (after one warm-up call each), one row per round: ratios of
    a row are paired, so a load that comes and goes falls on both sides of them."""
    for fn in fns:
        fn()
    rows = []
    for _ in range(repeats):
        row = []
        for fn in fns:
            t0 = time.process_time()
            fn()
            row.append(time.process_time() - t0)
        rows.append(row)
    return np.array(rows)


def adjoint_cost(repeats=41):
    """The exact adjoint gradient (``optimal.smooth_gradient``: a forward that keeps the
    stage states, then the backward sweep) against ``simulate``'s forward run of the
    same flock and horizon, and against the adjoint's own forward (``optimal.evaluate``).
    CPU seconds of the process (every side runs on one thread at these N, and on a
    shared machine the wall clock also counts the time other processes held the core),
    medians of back-to-back rounds; the target (issue 17) is gradient/simulate <= 3 on
    both grids (gradient/evaluate is shown beside it: the adjoint's forward alone).
    What bounds it: per pair the backward's loop (``adjoint_kernels.vjp``) does 23
    operations to the forward's 12, with the same one division, so the gradient costs
    at most about 1 + 23/12 = 2.9 forward runs where the pair loops dominate (the
    ``optimal`` module docstring); the O(K N d) work of a stage-grid control (4 values
    per step) is done inside the compiled sweeps."""
    from replication.engine import optimal as O
    print(f"\nadjoint gradient against a forward run (CPU seconds, medians of {repeats} "
          f"back-to-back rounds; load average {os.getloadavg()[0]:.2f} at the start)")
    print(f"{'N':>5} {'d':>2} {'grid':<6} {'simulate (s)':>13} {'gradient (s)':>13} "
          f"{'gradient/simulate':>18} {'gradient/evaluate':>18}")
    worst, worst_own = 0.0, 0.0
    for n, d in ((20, 2), (100, 2), (100, 3)):
        x, v = rp.initial_conditions(5, None, n, d, 1.0, 0.5)
        for grid in ("step", "stage"):
            p = O.Problem(nu=0.25, t_end=10.0, dt=0.05, grid=grid)
            u = 0.1 * np.ones(p.shape(n, d))
            t = _paired([lambda: rp.simulate(x, v, None, dt=0.05, t_end=10.0,
                                             store="observables"),
                         lambda: O.smooth_gradient(p, x, v, u),
                         lambda: O.evaluate(p, x, v, u)], repeats)
            sim, own = np.median(t[:, 1] / t[:, 0]), np.median(t[:, 1] / t[:, 2])
            worst, worst_own = max(worst, sim), max(worst_own, own)
            print(f"{n:>5} {d:>2} {grid:<6} {np.median(t[:, 0]):>13.3g} "
                  f"{np.median(t[:, 1]):>13.3g} {sim:>18.2f} {own:>18.2f}")
    print(f"worst gradient/simulate {worst:.2f} (target <= 3), gradient/evaluate "
          f"{worst_own:.2f}; load average {os.getloadavg()[0]:.2f} at the end")


@njit(parallel=True, boundscheck=False, error_model="numpy", cache=True)
def _reference_accel(x, v, acc):
    """The reference: agent-major ``(N, 2)`` state, a parallel loop over agents each
    summing over partners (delta = 1, uncontrolled), the way one writes it first."""
    N = x.shape[0]
    for i in prange(N):
        s0 = 0.0
        s1 = 0.0
        for j in range(N):
            d0 = x[j, 0] - x[i, 0]
            d1 = x[j, 1] - x[i, 1]
            a = 1.0 / (1.0 + (d0 * d0 + d1 * d1))
            s0 += a * (v[j, 0] - v[i, 0])
            s1 += a * (v[j, 1] - v[i, 1])
        acc[i, 0] = s0 / N
        acc[i, 1] = s1 / N


@njit(cache=True)
def _reference_rk4(x, v, h, nsteps):
    """Fused RK4 of one run with :func:`_reference_accel`; returns (x, v)."""
    a = np.empty_like(v)
    for _ in range(nsteps):
        _reference_accel(x, v, a)
        k1x, k1v = v.copy(), a.copy()
        _reference_accel(x + 0.5 * h * k1x, v + 0.5 * h * k1v, a)
        k2x, k2v = v + 0.5 * h * k1v, a.copy()
        _reference_accel(x + 0.5 * h * k2x, v + 0.5 * h * k2v, a)
        k3x, k3v = v + 0.5 * h * k2v, a.copy()
        _reference_accel(x + h * k3x, v + h * k3v, a)
        k4x, k4v = v + h * k3v, a
        x = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        v = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    return x, v


def _seconds_per_step(fn, steps, repeats):
    return _best(lambda: fn(steps), repeats) / steps


def _project_step(x, v):
    return lambda steps: rp.simulate(x, v, C.Uncontrolled(), dt=0.05, t_end=0.05 * steps,
                                     save_every=steps, store="observables", progress=False)


def _reference_step(x, v):
    return lambda steps: _reference_rk4(x.copy(), v.copy(), 0.05, steps)


def scale():
    threads = numba.get_num_threads()
    print(f"\n{threads} threads; pair interactions per second per core (4 N^2 per step)")
    print(f"{'N':>6} {'one run':>10} {'reference':>10} {'one/ref':>8} "
          f"{threads:>2} runs/thread {'one/many':>9}")
    steps = {1000: 6, 4000: 1, 10000: 1}
    for n, k in steps.items():
        x, v = rp.initial_conditions(4, threads, n, 2, 1.0, 0.5)
        pairs = 4.0 * n * n
        one = pairs / _seconds_per_step(_project_step(x[0], v[0]), k, 2) / threads
        ref = pairs / _seconds_per_step(_reference_step(x[0], v[0]), k, 2) / threads
        many = pairs / _seconds_per_step(_project_step(x, v), k, 2)  # threads runs, per core
        print(f"{n:>6} {one:>10.3g} {ref:>10.3g} {one / ref:>8.2f} {many:>16.3g} "
              f"{one / many:>9.2f}")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    sizes = np.array([100, 200, 500, 1000, 2000, 5000, 10000])
    ours, refs = [], []
    for n in sizes:
        x, v = rp.initial_conditions(5, None, int(n), 2, 1.0, 0.5)
        k = max(1, int(2e7 // (4 * n * n)))
        ours.append(_seconds_per_step(_project_step(x, v), k, 2))
        refs.append(_seconds_per_step(_reference_step(x, v), k, 2))
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.loglog(sizes, ours, "o-", label="replication (one run)")
    ax.loglog(sizes, refs, "s--", label="fused reference")
    ax.loglog(sizes, ours[3] * (sizes / sizes[3]) ** 2.0, ":", color="gray", label="slope 2")
    ax.set_xlabel("agents N")
    ax.set_ylabel("seconds per RK4 step")
    ax.set_title(f"one run, d = 2, delta = 1, {threads} threads")
    ax.legend()
    out = Path(__file__).with_name("scale.png")
    fig.savefig(out, dpi=100, bbox_inches="tight")
    slope = np.polyfit(np.log(sizes[3:]), np.log(ours[3:]), 1)[0]
    print(f"time per step vs N: slope {slope:.2f} for N >= 1000 (plot {out.name})")


def layouts():
    from replication.engine.compiled import halved_pays, hook, integrator
    from replication.integrate import _compiled
    print(f"\n{'N':>5} {'kernel':<10} {'all pairs':>10} {'halved':>10} {'halved/all':>11} "
          f"{'kept':>8}  (steps/s, Local(1) mean, runs one per thread)")
    control = C.Local(1.0)
    for kernel in (K.CuckerSmale(1.0), K.CuckerSmale(0.4)):
        pair = hook(kernel, "pair")
        hooks = pair, hook(control, "weight"), hook(control, "apply")
        params = _compiled(kernel, control)[1:]
        kept = "halved" if halved_pays(*hooks[:2]) else "all"
        for n, (batch, steps) in {20: (400, 100), 100: (40, 40), 1000: (2, 4),
                                  4000: (2, 1)}.items():
            x, v = rp.initial_conditions(6, batch, n, 2, 1.0, 0.5)
            full = rate_raw(integrator(*hooks, halved=False), x, v, steps, params, repeats=2)
            half = rate_raw(integrator(*hooks, halved=True), x, v, steps, params, repeats=2)
            print(f"{n:>5} delta={kernel.delta:<4} {full:>10.3g} {half:>10.3g} "
                  f"{half / full:>11.2f} {kept:>8}")


_MEMORY_CHILD = """
import resource, numpy as np
from replication import controls as C, sweep
spec = sweep.SweepSpec(control=C.Local(1.0), N=1000, X0=[40.0], V0=[0.3], per_point=100,
                       dt=0.05, t_end=0.1)
rows = sweep.run_points(spec, spec.points)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, len(rows))
"""


def memory():
    out = subprocess.run([sys.executable, "-c", _MEMORY_CHILD], capture_output=True,
                         text=True, check=True).stdout.split()
    peak_gb = int(out[0]) * 1024 / 1e9
    print(f"\nsweep N = 1000, {out[1]} runs at one point (early labels at t = 0): "
          f"peak RSS {peak_gb:.2f} GB (target < 2 GB)")


#: agents of the sweep that warms the labels' shortcuts up (labels.PRUNE_AGENTS or more)
PRUNE_WARM = 300


def early_labels(N=20_000):
    from replication.engine import sweep
    spec = sweep.SweepSpec(C.Local(1.0), N=N, X0=[0.5], V0=[0.5], per_point=1, dt=0.05,
                           t_end=0.05)
    # compile the integrator of this N (one large run splits its agents over threads),
    # audit the control, import what the labels import
    sweep.run_sweep(replace(spec, early_stop=False), progress=False)
    sweep.run_sweep(replace(spec, N=PRUNE_WARM), progress=False)
    seconds = {}
    for early in (False, True):
        t0 = time.perf_counter()
        frame = sweep.run_sweep(replace(spec, early_stop=early), progress=False)
        seconds[early] = time.perf_counter() - t0
    print(f"\nsweep of one run, one step, N = {N}: {seconds[True]:.1f} s with early labels "
          f"({frame.reason[0]}), {seconds[False]:.1f} s without: ratio "
          f"{seconds[True] / seconds[False]:.2f} (target <= 2)")


def _calls(x, v, control, seconds=0.4):
    """A call of ``simulate`` that lasts at least ``seconds``, and its steps: compiled
    first by one step at the full size (a large N compiles the split integrator, a
    small one the batch integrator), then the number of steps doubled until one call
    lasts ``seconds`` (short calls measure the thread pool, not the control)."""
    def once(steps):
        t0 = time.perf_counter()
        rp.simulate(x, v, control, dt=0.05, t_end=0.05 * steps, save_every=steps,
                    store="observables", progress=False)
        return time.perf_counter() - t0
    once(1)
    steps = 1
    while once(steps) < seconds:
        steps *= 2
    return once, steps


def _paired_rates(x, v, control, baseline, rounds=4):
    """Best steps/s of ``control`` and of ``baseline`` over ``rounds`` alternations of one
    call each: on a shared machine whose second core comes and goes, both then see
    its good spells (three calls of one, then three of the other, did not: the ratio
    moved from 37 to 68 between runs)."""
    calls = [_calls(x, v, c) for c in (control, baseline)]
    best = [math.inf, math.inf]
    for _ in range(rounds):
        for k, (once, steps) in enumerate(calls):
            best[k] = min(best[k], once(steps))
    return [x.shape[0] * steps / t for (_, steps), t in zip(calls, best)]


def _balls_note(x, control):
    """Distinct balls and their median size in the first run's initial state."""
    from replication.engine.sdre import ball_sizes
    sizes = ball_sizes(x[0], control.R)
    return f"{len(sizes)} distinct balls of median {int(np.median(sizes))} agents"


#: issue 30's targets, (N, R) -> largest SDRE / Local(1) time ratio
SDRE_TARGETS = {(20, None): 15, (100, None): 30, (1000, None): 50, (20, 1.0): 40,
                (100, 1.0): 300}


def sdre_cost():
    """From ``initial_conditions(X0=0.5, V0=0.5)``, issue 30's trial: at R = 1 the balls
    overlap without being equal (the note gives how many distinct balls)."""
    print(f"\n{'N':>5} {'control':<22} {'steps/s':>10} {'Local(1) steps/s':>17} "
          f"{'Local/control':>14} {'target':>7}")
    for n, batch in {20: 100, 100: 4, 1000: 1}.items():
        x, v = rp.initial_conditions(2, batch, n, 2, 0.5, 0.5)
        for name, control in (("SDRE(nu=0.25)", C.SDRE(0.25)),
                              ("SDRE(nu=0.25, R=1)", C.SDRE(0.25, R=1.0))):
            got, local = _paired_rates(x, v, control, C.Local(1.0),
                                       rounds=2 if n == 1000 else 4)
            target = SDRE_TARGETS.get((n, control.R))
            note = "" if control.R is None else "  " + _balls_note(x, control)
            print(f"{n:>5} {name:<22} {got:>10.3g} {local:>17.3g} {local / got:>14.3g} "
                  f"{'<= ' + str(target) if target else '-':>7}{note}")


_BUSY = "while True:\n    pass\n"


def _load_rate(integ, params, x, v, threads, blocks=None, seconds=1.0, chunk=10):
    """Steps/s of one run over ``seconds``, in calls of ``chunk`` steps (about the
    0.2 s slices of ``simulate``, so the schedule is chosen again at each call) on
    ``threads`` numba threads; ``blocks`` forces the split."""
    from replication.engine.compiled import run_batch
    B, N, d = x.shape
    outs = (np.zeros((B, 0, N, d)), np.zeros((B, 0, N, d)), np.zeros((B, 2)),
            np.zeros((B, 2)), np.zeros((B, 2, d)))
    xx, vv = x.copy(), v.copy()
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            run_batch(integ, xx, vv, 0.01, chunk, chunk, *params, outs, np.full(B, -1),
                      blocks=blocks)
            steps += chunk
        return steps / (time.perf_counter() - t0)
    finally:
        numba.set_num_threads(before)


def under_load(repeats=5):
    from replication.integrate import _compiled
    threads = numba.get_num_threads()
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    integ, *params = _compiled(K.CuckerSmale(1.0), C.Uncontrolled())
    x, v = rp.initial_conditions(7, 1, 1000, 2, 1.0, 0.5)
    _load_rate(integ, params, x, v, threads, blocks=threads, seconds=0.1)  # compile
    print(f"\none run N = 1000, {threads} threads against 1 thread, with busy-loop processes"
          f" (medians of {repeats} back-to-back triples; load average at the start)")
    print(f"{'busy':>4} {'loadavg':>8} {'1 thread steps/s':>17} {'default/1':>10} "
          f"{'split/1':>8}")
    worst = math.inf
    for busy in sorted({0, 1, cores}):
        procs = [subprocess.Popen([sys.executable, "-c", _BUSY]) for _ in range(busy)]
        try:
            time.sleep(0.5)  # let them reach their loops
            load = os.getloadavg()[0]
            one, auto, split = [], [], []
            for _ in range(repeats):
                one.append(_load_rate(integ, params, x, v, 1))
                auto.append(_load_rate(integ, params, x, v, threads))
                split.append(_load_rate(integ, params, x, v, threads, blocks=threads))
        finally:
            for proc in procs:
                proc.kill()
                proc.wait()
        ratio = np.median(np.array(auto) / np.array(one))
        if busy == cores:
            worst = ratio
        print(f"{busy:>4} {load:>8.2f} {np.median(one):>17.3g} {ratio:>10.2f} "
              f"{np.median(np.array(split) / np.array(one)):>8.2f}")
    print(f"default / one thread with {cores} busy processes: {worst:.2f} (target >= 0.8)")


def target():
    got = rate(*rp.initial_conditions(1, 1000, 20, 2, 1.0, 0.5), C.Local(1.0), 200)
    print(f"\ntarget case N=20 d=2 B=1000 local-mean: {got:.3g} steps/s (target 4e5)")


SECTIONS = {"adjoint": adjoint_cost, "builtins": builtins_vs_numpy, "user": user_vs_builtin,
            "fastmath": fastmath_cost,
            "target": target, "logs": log_read, "scale": scale, "layouts": layouts,
            "memory": memory, "load": under_load, "labels": early_labels, "sdre": sdre_cost}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=sorted(SECTIONS), default=list(SECTIONS))
    for name in parser.parse_args().only:
        SECTIONS[name]()


if __name__ == "__main__":
    main()
