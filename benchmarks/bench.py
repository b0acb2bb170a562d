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
   run of the same size (``simulate``, one run, same steps): target <= 3x (issue 17).

Target (issue 2): >= 4e5 steps/s for N = 20, d = 2, delta = 1, B = 1000.
"""
from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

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


def adjoint_cost():
    from replication.engine import optimal as O
    print(f"\n{'N':>5} {'grid':<6} {'forward (s)':>12} {'gradient (s)':>13} {'gradient/forward':>17}")
    worst = 0.0
    for n in (20, 100):
        x, v = rp.initial_conditions(5, None, n, 2, 1.0, 0.5)
        fwd = _best(lambda: rp.simulate(x, v, None, dt=0.05, t_end=10.0, store="observables"))
        for grid in ("step", "stage"):
            p = O.Problem(nu=0.25, t_end=10.0, dt=0.05, grid=grid)
            u = 0.1 * np.ones(p.shape(n, 2))
            g = _best(lambda: O.smooth_gradient(p, x, v, u))
            worst = max(worst, g / fwd)
            print(f"{n:>5} {grid:<6} {fwd:>12.3g} {g:>13.3g} {g / fwd:>17.2f}")
    print(f"worst gradient/forward ratio {worst:.2f} (target <= 3)")


def main():
    adjoint_cost()
    builtins_vs_numpy()
    user_vs_builtin()
    fastmath_cost()
    target = rate(*rp.initial_conditions(1, 1000, 20, 2, 1.0, 0.5), C.Local(1.0), 200)
    print(f"\ntarget case N=20 d=2 B=1000 local-mean: {target:.3g} steps/s (target 4e5)")
    log_read()


if __name__ == "__main__":
    main()
