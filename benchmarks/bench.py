"""``make bench``: integrator throughput and log reading speed.

Throughput is RK4 steps per second summed over the batch.  Each compiled
measurement is printed beside a plain-numpy reference (``backend="numpy"``)
run in the same process, as a ratio, so the numbers compare across machines.
Target (issue 2): >= 4e5 steps/s for N = 20, d = 2, delta = 1, B = 1000.
"""
from __future__ import annotations

import time

import numpy as np

import replication as rp
from replication import controls as C

CONTROLS = {
    "uncontrolled": C.Uncontrolled(),
    "total": C.Total(1.0),
    "leader": C.Leader(0.5),
    "perturbed": C.Perturbed(1.0, 10.0, 1e-5),
    "local-mean": C.Local(1.0),
    "local-symmetric": C.Local(1.0, form="symmetric"),
}


def rate(x, v, control, steps, backend, repeats=3):
    """Best-of-``repeats`` steps/s (summed over the batch)."""
    rp.simulate(x[:2], v[:2], control, t_end=0.05 * 2, backend=backend)  # compile / warm up
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        rp.simulate(x, v, control, dt=0.05, t_end=0.05 * steps, store="observables",
                    backend=backend)
        best = max(best, x.shape[0] * steps / (time.perf_counter() - t0))
    return best


def main():
    print(f"{'N':>4} {'control':<16} {'compiled steps/s':>17} {'numpy steps/s':>14} {'ratio':>7}")
    for n in (2, 20, 100):
        batch = {2: 1000, 20: 1000, 100: 100}[n]
        steps = {2: 2000, 20: 200, 100: 40}[n]
        x, v = rp.initial_conditions(0, batch, n, 2, 1.0, 0.5)
        for name, control in CONTROLS.items():
            fast = rate(x, v, control, steps, "numba")
            nb = max(batch // 10, 2)
            slow = rate(x[:nb], v[:nb], control, max(steps // 10, 4), "numpy", repeats=1)
            print(f"{n:>4} {name:<16} {fast:>17.3g} {slow:>14.3g} {fast / slow:>7.1f}")
    target = rate(*rp.initial_conditions(1, 1000, 20, 2, 1.0, 0.5), C.Local(1.0), 200, "numba")
    print(f"target case N=20 d=2 B=1000 local-mean: {target:.3g} steps/s (target 4e5)")
    try:
        from replication import logs
    except ImportError:
        return
    x, v = rp.initial_conditions(0, None, 100, 2, 1.0, 0.5)
    res = rp.simulate(x, v, C.Total(1.0), dt=0.05, t_end=100.0)
    import tempfile, os
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bench.mcap")
        logs.write_run(path, res)
        t0 = time.perf_counter()
        run = logs.load_run(path)
        el = time.perf_counter() - t0
        assert np.array_equal(run.x, res.x)
        print(f"load_run: 100 agents x {res.t.size} steps in {el:.3f} s "
              f"({os.path.getsize(path) / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
