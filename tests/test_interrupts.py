"""Issue 15, item 7: ``simulate`` runs in compiled slices of bounded wall time, so Ctrl-C
acts within a slice (the main thread regains control between two calls), and slicing
changes no number."""
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from replication import controls as C, simulate
from replication.engine import integrate
from replication.initial import initial_conditions


def _count_calls(monkeypatch):
    calls = []
    real = integrate._advance

    def counted(*a, **k):
        calls.append(a[6])       # nsteps of this call
        return real(*a, **k)
    monkeypatch.setattr(integrate, "_advance", counted)
    return calls


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("store, save_every", [("all", 1), ("all", 7), ("observables", 70)])
def test_slices_change_no_bit(monkeypatch, backend, store, save_every):
    x0, v0 = initial_conditions(3, 5, 6, 2, 1.0, 1.0)
    kw = dict(dt=0.05, t_end=0.05 * 140, save_every=save_every, store=store, backend=backend)
    monkeypatch.setattr(integrate, "FIRST_SLICE_WORK", 1e30)
    monkeypatch.setattr(integrate, "SLICE_SECONDS", 1e30)
    calls = _count_calls(monkeypatch)
    whole = simulate(x0, v0, C.Local(R=1.0), **kw)
    assert calls == [0, 140]          # the initial save, then one call
    # one step per call: every save interval longer than a step is run in pieces
    monkeypatch.setattr(integrate, "FIRST_SLICE_WORK", 1.0)
    monkeypatch.setattr(integrate, "SLICE_SECONDS", 1e-12)
    calls.clear()
    sliced = simulate(x0, v0, C.Local(R=1.0), **kw)
    assert calls == [0] + [1] * 140
    for name in ("t", "X", "V", "vbar", "x_final", "v_final"):
        assert getattr(whole, name).tobytes() == getattr(sliced, name).tobytes(), name
    if store == "all":
        assert whole.x.tobytes() == sliced.x.tobytes() and whole.v.tobytes() == sliced.v.tobytes()


def test_non_finite_time_is_right_across_slices(monkeypatch):
    """The reported blow-up time counts the steps of earlier slices."""
    x0 = np.array([[0.0], [1.0]])
    v0 = np.array([[0.0], [1.0]])
    ref = None
    for first, secs in ((1e30, 1e30), (1.0, 1e-12)):
        monkeypatch.setattr(integrate, "FIRST_SLICE_WORK", first)
        monkeypatch.setattr(integrate, "SLICE_SECONDS", secs)
        with pytest.raises(integrate.NonFiniteStateError) as e:
            simulate(x0, v0, C.Perturbed(1e6, beta=0.0), dt=0.5, t_end=50.0, save_every=10)
        ref = ref or str(e.value)
        assert str(e.value) == ref


SCRIPT = textwrap.dedent('''
    import signal, sys, time
    # a runner started in the background by a shell ignores SIGINT, and so would we
    signal.signal(signal.SIGINT, signal.default_int_handler)
    import numpy as np
    from replication import simulate, controls as C
    from replication.initial import initial_conditions
    x, v = initial_conditions(0, 2, 300, 2, 1.0, 1.0)
    simulate(x, v, C.Total(1.0), dt=0.01, t_end=0.02)        # compile outside the timing
    print("ready", flush=True)
    try:
        simulate(x, v, C.Total(1.0), dt=0.01, t_end=1e5, store="observables",
                 save_every=10**7)                            # hours of work in one save
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        sys.exit(130)
    print("finished", flush=True)
''')


def test_ctrl_c_interrupts_a_long_simulate(tmp_path):
    (tmp_path / "long.py").write_text(SCRIPT)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [os.getcwd(), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.Popen([sys.executable, str(tmp_path / "long.py")], stdout=subprocess.PIPE,
                         text=True, env=env)
    try:
        assert p.stdout.readline().strip() == "ready"
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        # a run of hours ends well within the wait: the interrupt acted between slices
        out, _ = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130 and out.strip() == "interrupted"
