"""Issue 10, item 6: a researcher's own control runs in a sweep from the command line
(``--control MODULE:CLASS --param NAME=VALUE``), and a control that declares no
guarantees is told, once, that every run goes to the horizon."""
import textwrap

import pytest

from replication import cli, logs

SMALL = ["--N", "4", "--X0", "0.1,0.5", "--V0", "0.1", "--per-point", "2", "--t-end", "20"]

MODULE = textwrap.dedent('''
    from dataclasses import dataclass

    from numba import njit

    from replication import controls


    @njit(cache=True)
    def _spring_apply(x, v, W, cnt, acc, p):
        # a pull of every agent toward the centre of mass: not a combination of v_j - v_i
        D, N = x.shape
        for c in range(D):
            m = 0.0
            for j in range(N):
                m += x[c, j]
            m /= N
            for i in range(N):
                acc[c, i] += p[0] * (m - x[c, i])


    @dataclass(frozen=True)
    class Spring(controls.Control):
        stiffness: float = 1.0
        apply = _spring_apply


    @dataclass(frozen=True)
    class Aligned(controls.Control):
        gamma: float = 1.0
        apply = controls.Total.apply

        @property
        def guarantees(self):  # total feedback's, at this gain (its pull is the gain)
            return controls.Total(self.gamma).guarantees
''')


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    (tmp_path / "mycontrols.py").write_text(MODULE)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def test_user_control_from_the_command_line(user_module, capsys):
    out = user_module / "spring.mcap"
    code = cli.main(["sweep", "--control", "mycontrols:Spring", "--param", "stiffness=0.5",
                     *SMALL, "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    # declared nothing: one line says so, and every run is labelled at the horizon
    assert captured.err.count("declares no guarantees") == 1, captured.err
    frame = logs.load_sweep(str(out))
    assert len(frame) == 4 and (frame.reason == "horizon").all()
    assert "4 runs" in captured.out


def test_declared_user_control_gets_early_labels(user_module, capsys):
    out = user_module / "aligned.mcap"
    code = cli.main(["sweep", "--control", "mycontrols:Aligned", "--param", "gamma=2",
                     *SMALL, "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "declares no guarantees" not in captured.err
    assert (logs.load_sweep(str(out)).reason != "horizon").all()


@pytest.mark.parametrize("argv, words", [
    (["--control", "mycontrols:Nope"], ("cannot import", "Nope")),
    (["--control", "nomodule:Spring"], ("cannot import", "nomodule")),
    (["--control", "mycontrols:MODULE_NAME_IS_NOT_A_CLASS"], ("cannot import",)),
    (["--control", "mycontrols:Spring", "--param", "stiffness"], ("NAME=VALUE",)),
    (["--control", "mycontrols:Spring", "--param", "k=3"], ("--param",)),
    (["--control", "mycontrols:Spring", "--gamma", "2"], ("--gamma", "--param")),
    (["--control", "local", "--param", "k=3"], ("--param",)),
    (["--control", "nonsense"], ("--control", "MODULE:CLASS")),
])
def test_bad_user_control_is_one_line(user_module, capsys, argv, words):
    code = cli.main(["sweep", *argv, *SMALL, "--out", str(user_module / "x.mcap")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err


def test_farthest_is_a_built_in_choice(tmp_path, capsys):
    out = tmp_path / "f.mcap"
    assert cli.main(["sweep", "--control", "farthest", "--gamma", "2", *SMALL,
                     "--out", str(out)]) == 0, capsys.readouterr().err
    params = logs.load_sweep(str(out))
    assert len(params) == 4
