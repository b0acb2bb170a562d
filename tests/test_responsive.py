"""Issue 15, item 7: the tools say what they do: a line when the integrator compiles,
progress bars on verify and figures, and why each recorded log is reused or recomputed."""
import os
import subprocess
import sys

import pytest

from replication import cli, experiments as E


def _stderr_on_a_terminal(code, env):
    """Run ``python -c code`` with stderr on a pseudo-terminal; (exit code, stderr)."""
    import pty
    import select
    import time
    master, slave = pty.openpty()
    p = subprocess.Popen([sys.executable, "-c", code], env=env, stderr=slave,
                         stdout=subprocess.DEVNULL)
    os.close(slave)
    chunks, deadline = [], time.monotonic() + 300
    try:
        while True:
            ready, _, _ = select.select([master], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:        # a hung child fails the test instead of blocking the run
                p.kill()
                pytest.fail(f"no end of output within 300 s: {b''.join(chunks)[-500:]!r}")
            try:
                data = os.read(master, 4096)
            except OSError:      # EIO: the child closed the terminal
                break
            if not data:
                break
            chunks.append(data)
    finally:
        os.close(master)
    return p.wait(timeout=300), b"".join(chunks).decode(errors="replace")


def test_compile_message_once_per_new_specialisation(tmp_path):
    code = ("import numpy as np, replication as r\n"
            "x = np.array([[0.0, 0.0], [1.0, 0.5]])\n"
            "r.simulate(x, -x, r.controls.Total(0.5), t_end=0.1)\n")
    env = dict(os.environ, REPLICATION_CACHE_DIR=str(tmp_path),
               PYTHONPATH=os.pathsep.join([os.getcwd(), os.environ.get("PYTHONPATH", "")]))
    code1, err = _stderr_on_a_terminal(code, env)
    assert code1 == 0, err
    assert err.count("compiling the integrator for CuckerSmale + Total "
                     "(once per machine") == 1, err
    code2, err = _stderr_on_a_terminal(code, env)
    assert code2 == 0 and "compiling" not in err, err


@pytest.fixture
def root(quick_copy, monkeypatch):
    r = quick_copy("responsive")
    monkeypatch.setenv("REPLICATION_ROOT", str(r))
    return r


def test_reuse_and_recompute_are_explained(root, capsys):
    assert cli.main(["run", "leader", "--quick"]) == 0
    assert "[leader] reusing the recorded logs" in capsys.readouterr().err
    logs_ = E.EXPERIMENTS["leader"].module.paths(
        E.EXPERIMENTS["leader"].pick(True, None), E.data_dir(True))
    first = logs_[0]
    first.write_bytes(first.read_bytes()[: first.stat().st_size // 2])   # truncated
    os.unlink(logs_[1])
    assert cli.main(["run", "leader", "--quick"]) == 0
    err = capsys.readouterr().err
    assert "recomputing 2 log(s): 1 missing, 1 unreadable or corrupt, 0 recorded with " \
        "other inputs" in err, err


def test_verify_and_figures_show_progress(root, capsys):
    from replication.experiments import verify
    from replication import figures
    verify.verify(["leader"], quick=True, progress=True)
    err = capsys.readouterr().err
    assert "verify" in err and "1/1" in err and "experiment" in err, err
    figures.render([1], quick=True, progress=True)
    err = capsys.readouterr().err
    assert "figures" in err and "1/1" in err, err
    # off the terminal (as here, by default) nothing is printed
    verify.verify(["leader"], quick=True)
    assert capsys.readouterr().err == ""
