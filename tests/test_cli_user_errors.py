"""Issue 15, items 4 and 8: every mistake on the user's path is one line on stderr and
exit code 2 (bad field values, an exception inside a user hook, a module that fails to
import, a sweep too large for memory), and a user kernel runs from the command line.
Issue 21.5: a control or kernel class that is not a dataclass, and a hook that raises
inside the guarantee audit, are one line too."""
import textwrap

import numpy as np
import pytest

from replication import cli, logs, simulate
from replication.engine import integrate, sweep

SMALL = ["--N", "4", "--X0", "0.1,0.5", "--V0", "0.1", "--per-point", "2", "--t-end", "20"]

MODULE = textwrap.dedent('''
    from dataclasses import dataclass
    from numba import njit
    from replication import controls, kernels

    @njit(cache=True)
    def _w(r2, p):
        return 1.0

    @njit(cache=True)
    def _scaled_apply(x, v, W, cnt, acc, p):
        for c in range(x.shape[0]):
            for i in range(x.shape[1]):
                acc[c, i] += W[c, i] * (1.0 / (p[0] * x.shape[1]))

    @dataclass(frozen=True)
    class Scaled(controls.Control):
        """u_i = (1 / (k N)) sum_j (v_j - v_i): total feedback of gain 1/k."""
        k: float = 1.0
        weight = _w
        apply = _scaled_apply

    @dataclass(frozen=True)
    class Claimed(Scaled):
        """Scaled, declaring what it guarantees: the audit runs its hooks before a sweep."""
        # pull 1 holds for k >= 1 (gain 1/k): the audit runs, and at k = 0 its hooks divide
        guarantees = controls.Guarantees(convex=True, v_nonincreasing=True,
                                         mean_conserved=True, pull=1.0)

    class Plain(controls.Control):
        """Scaled's hooks on a class that is not a dataclass."""
        weight = _w
        apply = _scaled_apply

    @njit(cache=True)
    def _exp_pair(r2, p):
        return 1.0 / (1.0 + r2 / (p[0] * p[0]))

    @dataclass(frozen=True)
    class Wide(kernels.Kernel):
        """a(r) = 1 / (1 + (r / scale)^2): Cucker-Smale delta = 1 at length scale."""
        scale: float = 1.0
        pair = _exp_pair

    class PlainKernel(kernels.Kernel):
        pair = _exp_pair
''')


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    (tmp_path / "mine.py").write_text(MODULE)
    (tmp_path / "broken.py").write_text("import numpy\nraise RuntimeError('oops at import')\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def _one_line(capsys, argv, *words):
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err
    return err


@pytest.mark.parametrize("argv, words", [
    (["--control", "mine:Scaled", "--param", "k=abc"], ("k=abc", "Scaled", "float", "number")),
    (["--control", "mine:Scaled", "--param", "nope=1"], ("no field 'nope'", "k")),
    (["--control", "broken:Anything"], ("broken", "RuntimeError", "oops at import")),
    (["--kernel", "broken:Anything"], ("--kernel", "RuntimeError")),
    (["--kernel", "mine:Wide", "--kernel-param", "scale=wide"], ("scale=wide", "float")),
    (["--kernel", "mine:Scaled"], ("--kernel", "Kernel class")),
    (["--kernel", "mine:Wide", "--delta", "2"], ("--delta", "--kernel-param")),
    (["--kernel-param", "scale=2"], ("--kernel-param", "MODULE:CLASS")),
    (["--kernel", "gaussian"], ("--kernel", "cucker-smale")),
    (["--control", "mine:Plain"], ("--control mine:Plain", "not a dataclass",
                                   "@dataclass(frozen=True)")),
    (["--control", "mine:Plain", "--param", "k=1"], ("mine:Plain", "not a dataclass")),
    (["--kernel", "mine:PlainKernel"], ("--kernel mine:PlainKernel", "not a dataclass")),
])
def test_bad_user_input_is_one_line(user_module, capsys, argv, words, monkeypatch):
    def boom(*a, **k):
        raise AssertionError("a run was computed before the input was checked")
    monkeypatch.setattr(sweep, "run_points", boom)
    _one_line(capsys, ["sweep", *argv, *SMALL, "--out", str(user_module / "x.mcap")], *words)


def test_exception_in_a_user_hook_names_control_and_hook(user_module, capsys):
    err = _one_line(capsys, ["sweep", "--control", "mine:Scaled", "--param", "k=0", *SMALL,
                             "--no-early-stop", "--out", str(user_module / "x.mcap")],
                    "Scaled", "'apply'", "ZeroDivisionError")
    assert "'k': 0.0" in err


def test_exception_in_a_hook_during_the_audit_is_one_line(user_module, capsys):
    """With early labels the sweep audits the declared guarantees first, running the hooks'
    Python source: k = 0 divides by zero there, reported as in simulate."""
    err = _one_line(capsys, ["sweep", "--control", "mine:Claimed", "--param", "k=0", *SMALL,
                             "--out", str(user_module / "x.mcap")],
                    "Claimed", "'apply'", "ZeroDivisionError")
    assert "'k': 0.0" in err


def test_exception_in_a_hook_during_the_audit_from_python(user_module):
    import mine
    from replication import check_guarantees
    with pytest.raises(integrate.HookError, match="Claimed.*ZeroDivisionError.*'apply'"):
        check_guarantees(mine.Claimed(0.0))
    assert check_guarantees(mine.Claimed(2.0)).ok     # the same class, a valid k


def test_a_class_that_is_not_a_dataclass_is_refused_when_made(user_module):
    import mine
    with pytest.raises(TypeError, match="Plain derives from replication.controls.Control "
                                        "but is not a dataclass"):
        mine.Plain()
    with pytest.raises(TypeError, match="PlainKernel derives from replication.kernels.Kernel"):
        mine.PlainKernel()


def test_exception_in_a_hook_from_python_is_a_hook_error(user_module):
    import mine
    x = np.array([[0.0], [1.0], [3.0]])
    v = np.array([[1.0], [0.0], [-1.0]])
    with pytest.raises(integrate.HookError, match="Scaled.*ZeroDivisionError.*'apply'"):
        simulate(x, v, mine.Scaled(0.0), t_end=1.0)


def test_user_kernel_from_the_command_line(user_module, capsys):
    """--kernel MODULE:CLASS with scale = 1 is the built-in Cucker-Smale kernel (delta = 1)
    written differently: the same labels, and the log records the user kernel."""
    a, b = user_module / "user.mcap", user_module / "builtin.mcap"
    assert cli.main(["sweep", "--control", "total", "--kernel", "mine:Wide",
                     "--kernel-param", "scale=1", *SMALL, "--no-early-stop",
                     "--out", str(a)]) == 0, capsys.readouterr().err
    assert cli.main(["sweep", "--control", "total", *SMALL, "--no-early-stop",
                     "--out", str(b)]) == 0, capsys.readouterr().err
    fa, fb = logs.load_sweep(str(a)), logs.load_sweep(str(b))
    assert (fa.consensus == fb.consensus).all()
    np.testing.assert_allclose(fa.V_decided, fb.V_decided, rtol=1e-12)
    assert logs.read_index(str(a)).metadata["params"]["sweep.kernel.name"] == '"Wide"'


def test_sweep_too_large_for_memory_is_refused_with_the_number(tmp_path, capsys, monkeypatch):
    def boom(*a, **k):
        raise AssertionError("a run was computed before the memory estimate")
    monkeypatch.setattr(sweep, "run_points", boom)
    monkeypatch.setattr(integrate, "available_memory", lambda: 16 * 2**30)
    err = _one_line(capsys, ["sweep", "--N", "100000000", "--out", str(tmp_path / "x.mcap")],
                    "memory", "N = 100000000", "16.0 GiB available")
    # a default chunk at this N is one grid point, 20 runs (sweep.default_runs_per_chunk);
    # linear in N: per run 10 N d (integrator) + 4 N d (states) + (6 d + 4) N (labels)
    # floats, d = 2: 4.4e9 floats = 32.78 GiB, 20 runs 655.6 GiB, plus four label blocks
    # of 2^23 floats (0.25 GiB); the former (2 d + 4) N^2 per run was 5.7 EiB
    assert "20 runs" in err and "about 655.9 GiB" in err


def test_simulate_too_large_for_memory_is_refused(monkeypatch):
    monkeypatch.setattr(integrate, "available_memory", lambda: 10**6)
    x = np.zeros((10, 50, 2))
    x[:, :, 0] = np.arange(50)
    # 201 saves of x and v: 2 x 10 x 201 x 50 x 2 floats = 3.07 MiB, plus observables
    # and working copies: 3.2 MiB
    with pytest.raises(ValueError, match=r"simulate of 10 run\(s\).*about 3\.2 MiB.*976\.6 KiB"):
        simulate(x, np.zeros_like(x), t_end=100.0, dt=0.5)
    # the same run keeping only observables fits
    simulate(x, np.zeros_like(x), t_end=100.0, dt=0.5, store="observables")
