"""Issue 29, item 4: the bad inputs found, each refused clearly or given a right result.

Every test here failed on the code before the fix (a traceback, a hang, a silent
result or a message that did not name the input).  Cache folders are temporary folders
only; nothing outside ``tmp_path`` is touched.
"""
import math
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from replication import cli, controls as C, simulate
from replication.engine import cache, integrate, optimal, sdre
from replication.engine.audit import check_guarantees
from replication.engine.mpc import RecedingHorizon
from replication.paper import experiments

ROOT = Path(__file__).resolve().parents[1]


# --- data --jobs 99999999999999999999 -------------------------------------------------

def test_data_jobs_huge_is_capped_with_a_note(monkeypatch, capsys):
    """Was OverflowError (ProcessPoolExecutor of 1e20 workers)."""
    seen = []
    monkeypatch.setattr(experiments, "ensure_all", lambda names, jobs, **k: seen.append(jobs))
    assert cli.main(["data", "--jobs", "99999999999999999999"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    cores = len(os.sched_getaffinity(0))
    assert seen == [min(cores, len(experiments.EXPERIMENTS))]
    assert len(err) == 1 and "capped at" in err[0] and f"{cores} cores" in err[0], err
    assert cli.main(["data", "--jobs", "1"]) == 0 and seen[-1] == 1
    assert capsys.readouterr().err == ""


def test_ensure_all_caps_jobs_at_the_experiments(monkeypatch):
    """One experiment with jobs = 1e20 runs in this process (no pool of 1e20 workers)."""
    ran = []
    monkeypatch.setattr(experiments, "_ensure_one", lambda name, *a, **k: ran.append(name))
    experiments.ensure_all(["leader"], jobs=10**20, quick=True)
    assert ran == ["leader"]


# --- SDRE at N = 10^6 ---------------------------------------------------------------

def test_sdre_at_a_million_agents_is_refused_up_front_with_the_estimate(monkeypatch):
    """Ran for minutes, uninterruptible; now refused before anything is built: the
    control reads the N x N kernel matrix (8e12 bytes at N = 1e6)."""
    monkeypatch.setattr(integrate, "available_memory", lambda: 24 * 2**30)
    N = 10**6
    x = np.zeros((N, 1))
    x[:, 0] = np.arange(N)
    with pytest.raises(ValueError, match=r"kernel matrix.* TiB of memory, more than the "
                                         r"24.0 GiB available"):
        simulate(x, np.zeros_like(x), C.SDRE(), dt=0.05, t_end=0.05)
    # the estimate counts at least the kernel matrix itself, 8 N^2 bytes
    assert integrate.result_bytes(1, N, 1, 0, 2, reads_kernel=True) >= 8.0 * N * N
    assert integrate.result_bytes(1, N, 1, 0, 2) < 1e9


# --- a NaN claim ------------------------------------------------------------------

@dataclass(frozen=True)
class NaNRate(C.Control):
    """Total feedback declaring a NaN decay rate (a number or a function of N)."""

    gamma: float = 1.0
    as_function: bool = False
    apply = C.Total.apply

    @property
    def guarantees(self):
        rate = (lambda N: math.nan) if self.as_function else math.nan
        return C.Guarantees(v_nonincreasing=True, decay_rate=rate)

    def u(self, x, v, r):
        return self.gamma * (v.mean(axis=-2, keepdims=True) - v)


@pytest.mark.parametrize("as_function", [False, True])
def test_check_guarantees_refuses_a_nan_decay_rate(as_function):
    """Was ok=True: every comparison with NaN is False, so no state failed."""
    with pytest.raises(ValueError, match="decay_rate"):
        check_guarantees(NaNRate(as_function=as_function), states=10)


@pytest.mark.parametrize("field, value", [("decay_rate", math.nan), ("pull", math.nan),
                                          ("pull", -1.0), ("decay_rate", math.inf),
                                          ("decay_rate", "1")])
def test_guarantees_validate_their_numbers(field, value):
    with pytest.raises(ValueError, match=f"Guarantees.{field}"):
        C.Guarantees(**{field: value})
    with pytest.raises(ValueError, match="chi_ball.gamma"):
        C.Guarantees(chi_ball=C.ChiBall(math.nan, 1.0, False))
    assert C.Guarantees(chi_ball=C.ChiBall(1.0, math.inf, False)).chi_ball.R == math.inf


# --- the cache folder and make clean-cache ----------------------------------------

def _marked_cache(path):
    """A cache folder as the package leaves it."""
    (path / "audit").mkdir(parents=True)
    (path / "audit" / "k.json").write_text("{}")
    (path / "rk4_0123abcd.py").write_text("# generated")
    (path / cache.MARKER).write_text("")
    return path


def test_empty_cache_variable_means_unset(monkeypatch, tmp_path):
    """Was Path(""), the working folder: make clean-cache then ran rm -rf ."""
    monkeypatch.setenv("REPLICATION_CACHE_DIR", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.folder() == tmp_path / "xdg" / "replication" / "rk4"


def test_clean_removes_only_a_marked_folder_of_its_own_files(tmp_path):
    mine = _marked_cache(tmp_path / "mine")
    assert cache.clean(mine).startswith(f"removed {mine} (3 files")   # the marker too
    assert not mine.exists()
    assert "nothing to remove" in cache.clean(tmp_path / "gone")
    for extra in ("notes.txt", None):        # a foreign file; or no marker
        folder = _marked_cache(tmp_path / f"other-{extra}")
        if extra:
            (folder / extra).write_text("mine")
        else:
            (folder / cache.MARKER).unlink()
        with pytest.raises(cache.CacheFolderError, match="not a cache folder"):
            cache.clean(folder)
        assert (folder / "rk4_0123abcd.py").exists()


def test_clean_refuses_a_file_a_fifo_and_a_link(tmp_path):
    (tmp_path / "file").write_text("x")
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "link").symlink_to(_marked_cache(tmp_path / "real"), target_is_directory=True)
    for name, what in (("file", "a regular file"), ("fifo", "a FIFO"),
                       ("link", "a symbolic link")):
        with pytest.raises(cache.CacheFolderError, match=what):
            cache.clean(tmp_path / name)
    assert (tmp_path / "file").read_text() == "x" and (tmp_path / "real" / cache.MARKER).exists()


def test_the_package_marks_only_a_folder_with_nothing_else_in_it(monkeypatch, tmp_path):
    monkeypatch.setenv("REPLICATION_CACHE_DIR", str(tmp_path / "new"))
    assert cache.writable() == tmp_path / "new" and (tmp_path / "new" / cache.MARKER).exists()
    (tmp_path / "work").mkdir()
    (tmp_path / "work" / "thesis.tex").write_text("x")
    monkeypatch.setenv("REPLICATION_CACHE_DIR", str(tmp_path / "work"))
    assert cache.writable() == tmp_path / "work"        # still usable as a cache...
    assert not (tmp_path / "work" / cache.MARKER).exists()
    with pytest.raises(cache.CacheFolderError):            # ...but never removed
        cache.clean()


def _make_clean_cache(cwd, **env):
    shutil.copy(ROOT / "Makefile", cwd / "Makefile")
    (cwd / "replication" / "engine").mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "replication" / "engine" / "cache.py",
                cwd / "replication" / "engine" / "cache.py")
    return subprocess.run(["make", "-s", "clean-cache", f"PYTHON={sys.executable}"], cwd=cwd,
                          env={**os.environ, **env}, capture_output=True, text=True,
                          timeout=120)


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_make_clean_cache_never_removes_the_working_folder(tmp_path):
    """REPLICATION_CACHE_DIR= and REPLICATION_CACHE_DIR=. in a folder of other files."""
    work = tmp_path / "work"
    work.mkdir()
    (work / "keep.txt").write_text("x")
    xdg = tmp_path / "xdg"
    _marked_cache(xdg / "replication" / "rk4")
    done = _make_clean_cache(work, REPLICATION_CACHE_DIR="", XDG_CACHE_HOME=str(xdg))
    assert done.returncode == 0, done.stderr
    assert not (xdg / "replication" / "rk4").exists() and (work / "keep.txt").exists()
    done = _make_clean_cache(work, REPLICATION_CACHE_DIR=".")
    assert done.returncode != 0 and "not a cache folder" in done.stderr, done.stderr
    assert (work / "keep.txt").exists() and (work / "Makefile").exists()
    (tmp_path / "afile").write_text("x")
    done = _make_clean_cache(work, REPLICATION_CACHE_DIR=str(tmp_path / "afile"))
    assert done.returncode != 0 and "a regular file" in done.stderr
    assert (tmp_path / "afile").read_text() == "x"


def test_cache_command_refuses_a_file_named_as_the_folder(tmp_path, monkeypatch, capsys):
    """Was "0 files, 0.0 MiB"."""
    os.mkfifo(tmp_path / "fifo")
    monkeypatch.setenv("REPLICATION_CACHE_DIR", str(tmp_path / "fifo"))
    assert cli.main(["cache"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a folder" in err[0], err


# --- RecedingHorizon H ------------------------------------------------------------

@pytest.mark.parametrize("H, rule", [(0, r"\(0, inf\)"), (-1, r"\(0, inf\)"),
                                     (math.nan, "finite"), (math.inf, "finite"),
                                     ("1", "real number"), (0.07, "multiple of dt"),
                                     (1e12, "at most")])
def test_receding_horizon_names_H(H, rule):
    """Was "t_end must be ...": H is passed to optimal.Problem as its t_end."""
    with pytest.raises(ValueError, match=rf"^H must .*{rule}"):
        RecedingHorizon(nu=0.25, H=H, tau=0.05)


def test_receding_horizon_bad_dt_names_dt():
    with pytest.raises(ValueError, match=r"^dt must"):
        RecedingHorizon(nu=0.25, H=1.0, tau=0.5, dt=math.nan)


# --- SDRE nu ------------------------------------------------------------------------

@pytest.mark.parametrize("nu", [1e300, 1e13, 1e-13, 5e-324])
def test_sdre_nu_outside_the_range_is_refused(nu):
    """nu = 1e300 was accepted, then "the control returned NaN or inf"."""
    with pytest.raises(ValueError, match=r"nu must be in \[1e-12, 1e\+12\]"):
        C.SDRE(nu=nu)


@pytest.mark.parametrize("nu, dt", [(1e12, 0.05), (1e-12, 1e-6)])
def test_sdre_at_the_ends_of_the_nu_range_computes(nu, dt):
    """The gain g(l) = (1/nu) / (sqrt(l^2 + 1/nu) + l) stays finite where L has its zero
    mode (round-off of either sign), and V does not grow (it decays, centralised)."""
    rng = np.random.default_rng(3)
    x, v = rng.normal(size=(6, 2)), rng.normal(size=(6, 2))
    for R in (None, 1.0):
        run = simulate(x, v, C.SDRE(nu=nu, R=R), dt=dt, t_end=4 * dt)
        assert np.isfinite(run.v).all()
        if R is None:
            assert (np.diff(run.V) <= 1e-12 * run.V[0]).all()
    L = sdre.laplacian(np.ones((6, 6)), 6)
    assert np.isfinite(sdre.gain_matrix(L - 1e-16 * np.eye(6), 1e12)).all()


# --- an exception in a compiled hook -----------------------------------------------

@njit(cache=True)
def _raising_apply(x, v, W, cnt, acc, p):
    if x[0, 0] > p.limit:
        raise ValueError("position beyond the limit")


@dataclass(frozen=True)
class Raising(C.Control):
    limit: float = 0.5
    apply = _raising_apply


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_an_exception_in_a_compiled_hook_names_the_control_and_the_hook(backend):
    """Was only "position beyond the limit" (a ValueError passed through unnamed); it is
    raised at a stage state, not at the state where the call started."""
    x = np.zeros((3, 1))
    v = np.array([[0.0], [1.0], [1.0]])
    v[0] = 1.0
    with pytest.raises(integrate.HookError) as err:
        simulate(x, v, Raising(0.5), dt=0.1, t_end=10.0, backend=backend)
    msg = str(err.value)
    assert "control Raising" in msg and "'apply'" in msg and "position beyond" in msg, msg


# --- optimal.solve start -------------------------------------------------------------

def test_solve_says_what_start_may_be():
    """Was "could not convert string to float: 'total'"."""
    P = optimal.Problem(nu=0.25, t_end=0.5)
    x = np.random.default_rng(0).normal(size=(4, 2))
    with pytest.raises(ValueError, match=r"start must be None \(u = 0\), a control array of "
                                         r"shape \(10, 4, 2\).* or a feedback control"):
        optimal.solve(P, x, x.copy(), "total")


# --- Ctrl-C inside one long compiled step ---------------------------------------------

LONG_STEP = textwrap.dedent('''
    import signal, sys
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from dataclasses import dataclass
    import numpy as np
    from numba import njit
    from replication import simulate, controls as C

    @njit
    def slow_apply(x, v, W, cnt, acc, p):   # one evaluation: about p.n operations
        s = 0.0
        for k in range(p.n):
            s += 1e-300 * k
        acc[0, 0] += s

    @dataclass(frozen=True)
    class Slow(C.Control):
        n: int = 10
        apply = slow_apply

    x, v = np.zeros((2, 1)), np.zeros((2, 1))
    simulate(x, v, Slow(), dt=0.1, t_end=0.1)                # compile outside the timing
    print("ready", flush=True)
    try:
        simulate(x, v, Slow(n=10**13), dt=0.1, t_end=0.1)    # one step of hours
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        sys.exit(130)
    print("finished", flush=True)
''')


def test_ctrl_c_acts_inside_one_long_step(tmp_path):
    """Was: SIGINT did nothing inside one SDRE step of many agents (minutes)."""
    (tmp_path / "step.py").write_text(LONG_STEP)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT),
                                                       os.environ.get("PYTHONPATH", "")]))
    p = subprocess.Popen([sys.executable, str(tmp_path / "step.py")], stdout=subprocess.PIPE,
                         text=True, env=env, cwd=tmp_path)
    try:
        assert p.stdout.readline().strip() == "ready"
        time.sleep(1.0)
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=60)
        waited = time.monotonic() - sent
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130 and out.strip() == "interrupted", out
    assert waited < 30      # an hour-long step: ended by the interrupt, not by finishing
