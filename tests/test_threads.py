"""The compiled integrator gives the same bits for any thread count, any split of a
run's agents over threads, either pair layout, and any batch a run sits in."""
from __future__ import annotations

import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from replication import controls as C, kernels as K, simulate
from replication.engine import compiled
from replication.engine.compiled import hook, integrator, run_batch, scalar_hook
from replication.initial import initial_conditions
from replication.integrate import _compiled

# N >= SPLIT_MIN_AGENTS, so a lone run takes the split path when there are 2 threads
N_SPLIT = 1000
CASES = [
    (K.CuckerSmale(1.0), C.Local(R=0.6, gamma=1.3, form="symmetric"), 2),
    (K.CuckerSmale(0.4), C.Total(0.8), 3),  # pow kernel: the halved layout per run
    (K.CuckerSmale(1.0), C.Perturbed(1.0, 10.0, 1e-3), 1),  # exp weight: halved too
]


@pytest.fixture
def threads():
    """Set numba's thread count for the test; restored afterwards."""
    before = numba.get_num_threads()
    yield lambda n: numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(before)


@pytest.fixture
def free_cores(monkeypatch):
    """Fix what :func:`cores.free` answers (the split otherwise depends on the load)."""
    return lambda n: monkeypatch.setattr(compiled.cores, "free", lambda limit: min(n, limit))


@pytest.mark.parametrize("kernel, control, d", CASES,
                         ids=[f"{type(c).__name__}-{k.delta}-{d}" for k, c, d in CASES])
def test_one_run_has_the_same_bits_on_one_or_two_threads_and_inside_a_batch(
        threads, free_cores, kernel, control, d):
    assert N_SPLIT >= compiled.SPLIT_MIN_AGENTS
    x, v = initial_conditions(11, 3, N_SPLIT, d, 2.0, 0.7)
    kw = dict(kernel=kernel, dt=0.05, t_end=0.1, store="observables", backend="numba")
    runs = {}
    for n in (1, 2):
        threads(n)
        free_cores(n)
        res = simulate(x[1], v[1], control, **kw)
        runs[f"alone, {n} threads"] = res.x_final, res.v_final, res.V
        res = simulate(x, v, control, **kw)
        runs[f"batch of 3, {n} threads"] = res.x_final[1], res.v_final[1], res.V[1]
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads (NUMBA_NUM_THREADS)")
    assert integrator(*(hook(kernel, "pair"), hook(control, "weight"),
                        hook(control, "apply")))._split is not None  # the split path ran
    ref = runs.pop("alone, 1 threads")
    for name, got in runs.items():
        for a, b in zip(got, ref):
            assert a.tobytes() == b.tobytes(), name


def _run(integ, x, v, params, steps, blocks, split):
    B, N, d = x.shape
    x, v = x.copy(), v.copy()
    outs = (np.zeros((B, 0, N, d)), np.zeros((B, 0, N, d)), np.zeros((B, 2)),
            np.zeros((B, 2)), np.zeros((B, 2, d)))
    fn = integ.split if split else integ.batch
    fn(x, v, 0.05, steps, steps, *params, *outs, np.zeros((B, 3)), np.full(B, -1),
       (0,) * d, 0, B, blocks)
    return x, v


@pytest.mark.parametrize("d", [1, 3])
@pytest.mark.parametrize("kernel", [K.CuckerSmale(1.0), K.CuckerSmale(0.4)],
                         ids=["delta1", "delta0.4"])
def test_both_pair_layouts_and_any_agent_split_give_the_same_bits(kernel, d):
    """Halving the pair work keeps every agent's summation order; so does a split of
    the agents in 3 uneven blocks (N = 11, blocks of 3, 4, 4)."""
    control = C.Local(R=0.8, gamma=1.1, form="mean")
    hooks = hook(kernel, "pair"), hook(control, "weight"), hook(control, "apply")
    params = _compiled(kernel, control)[1:]  # the hooks' parameters as simulate passes them
    x, v = initial_conditions(12, 2, 11, d, 1.0, 0.7)
    rows = _run(integrator(*hooks, halved=False), x, v, params, 6, 1, False)
    halved = _run(integrator(*hooks, halved=True), x, v, params, 6, 1, False)
    split = _run(integrator(*hooks, halved=False), x, v, params, 6, 3, True)
    for other in (halved, split):
        assert other[0].tobytes() == rows[0].tobytes()
        assert other[1].tobytes() == rows[1].tobytes()
    assert not np.array_equal(rows[0], x)  # the runs moved


def test_halved_layout_keeps_the_self_pair_of_a_singular_kernel():
    """A kernel infinite at r = 0 makes the self pair's ``a * 0`` NaN in the loop over
    all pairs; the halved layout must fail the same way, not silently skip it."""
    from numba import njit

    @njit
    def singular(r2, p):
        return 1.0 / r2

    x, v = initial_conditions(13, 1, 5, 2, 1.0, 0.7)
    for halved in (False, True):
        integ = integrator(singular, None, None, halved=halved)
        xs, vs = _run(integ, x, v, ((), (), ()), 1, 1, False)
        assert np.isnan(vs).all()


def test_scalar_hooks_are_recognised():
    assert not scalar_hook(hook(K.CuckerSmale(1.0), "pair"))
    assert not scalar_hook(hook(C.Local(1.0), "weight"))
    assert scalar_hook(hook(K.CuckerSmale(0.4), "pair"))  # pow
    assert scalar_hook(hook(C.Perturbed(1.0, 10.0, 1e-3), "weight"))  # exp


FORKED = """
import multiprocessing, sys
import numpy as np
from replication import controls, simulate

x = np.linspace(0.0, 1.0, 4 * 10 * 2).reshape(4, 10, 2)
parent = simulate(x, -x, controls.Total(1.0), dt=0.1, t_end=1.0).V


def child(queue):
    queue.put(simulate(x, -x, controls.Total(1.0), dt=0.1, t_end=1.0).V)


queue = multiprocessing.get_context("fork").Queue()
proc = multiprocessing.get_context("fork").Process(target=child, args=(queue,))
proc.start()
try:
    got = queue.get(timeout=60)
except Exception:  # queue.Empty: the child waits on threads it does not have
    proc.kill()
    sys.exit("the forked child's simulate did not finish in 60 s")
proc.join(60)
sys.exit(0 if proc.exitcode == 0 and np.array_equal(got, parent) else "child differs")
"""


def test_a_forked_child_runs_batches_on_its_own_threads(tmp_path):
    """The batch thread pool lives for the process; a child forked after the parent used it
    inherits the pool but not its threads, and must start its own (not wait forever)."""
    script = tmp_path / "forked.py"
    script.write_text(FORKED)
    env = {**os.environ, "NUMBA_NUM_THREADS": "2"}
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300, env=env)
    assert done.returncode == 0, done.stderr[-2000:]


def test_threads_asking_at_once_share_one_batch_pool(monkeypatch):
    """The pool is created once per process and thread count even when several threads
    ask at the same time (a slow constructor widens the window a race would need)."""
    import threading
    import time

    made = []

    class SlowPool:
        def __init__(self, *args, **kwargs):
            time.sleep(0.05)
            made.append(self)

    monkeypatch.setattr(compiled, "ThreadPoolExecutor", SlowPool)
    monkeypatch.setattr(compiled, "_pools", {})
    got = []
    askers = [threading.Thread(target=lambda: got.append(compiled._pool(5))) for _ in range(6)]
    for t in askers:
        t.start()
    for t in askers:
        t.join()
    assert len(made) == 1 and all(p is made[0] for p in got)
