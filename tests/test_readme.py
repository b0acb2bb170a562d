"""The README works as printed (issue 11, items 12 and 13).

* Its Python examples run, in order, in a scratch folder, and write nothing into a
  ``data/`` folder (the recorded data are tracked; examples must not mix into them).
* Its ``sh`` blocks run as printed, line by line, from a folder where ``.venv`` is
  this environment (the newcomer path after ``make setup``), with exit code 0.
* Every other command it prints parses (those take minutes to hours), and every
  ``make`` target it names exists.
* Every file its examples write, run from the repository root, is ignored by git.
"""
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
VENV_BIN = ".venv/bin/"


def _blocks(lang):
    """The contents of the fenced blocks whose info string is ``lang`` ("" = none)."""
    out, current, info = [], None, None
    for line in README.splitlines():
        if line.startswith("```"):
            if current is None:
                current, info = [], line[3:].strip()
            else:
                if info == lang:
                    out.append("\n".join(current))
                current = None
        elif current is not None:
            current.append(line)
    return out


def _commands(text):
    return [shlex.split(line, comments=True) for line in text.splitlines()
            if shlex.split(line, comments=True)]


def test_readme_python_blocks_run(tmp_path, monkeypatch):
    blocks = _blocks("python")
    assert len(blocks) >= 2
    monkeypatch.chdir(tmp_path)
    namespace = {}
    for code in blocks:
        exec(compile(code, str(README), "exec"), namespace)
    assert not (tmp_path / "data").exists()


@pytest.fixture
def newcomer(tmp_path):
    """A scratch folder whose .venv is this environment, and data/ kept out of the repo."""
    script = Path(sys.prefix) / "bin" / "replication"
    if not script.exists():
        pytest.fail(f"{script} missing: the console script of pyproject.toml is not "
                    f"installed (run make setup)")
    (tmp_path / ".venv").symlink_to(sys.prefix)
    env = dict(os.environ, REPLICATION_ROOT=str(tmp_path / "root"))
    env.pop("VIRTUAL_ENV", None)
    return tmp_path, env


def test_readme_shell_commands_run_as_printed(newcomer):
    cwd, env = newcomer
    blocks = _blocks("sh")
    assert blocks, "the README has no runnable (sh) block"
    # a user who ran the README in the checkout has a my-sweep.mcap there (git-ignored):
    # the commands must leave it as it was, not it be absent (issue 29)
    before = _stat(ROOT / "my-sweep.mcap")
    for argv in (a for b in blocks for a in _commands(b)):
        assert argv[0] == VENV_BIN + "replication", argv
        done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                              timeout=600)
        assert done.returncode == 0, (argv, done.stderr)
    assert _stat(ROOT / "my-sweep.mcap") == before
    assert sorted(p.name for p in cwd.iterdir()) == [".venv", "my-sweep.mcap", "root"]


def _stat(path):
    """``(inode, size, mtime)`` of ``path``, or None: whether a file was written."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    return st.st_ino, st.st_size, st.st_mtime_ns


def test_every_other_printed_command_parses_and_make_targets_exist():
    from replication import cli
    targets = set(re.findall(r"^([a-z-]+):", (ROOT / "Makefile").read_text(), flags=re.M))
    seen = 0
    for block in _blocks(""):
        for argv in _commands(block):
            if argv[0] == "make":
                assert argv[1] in targets, argv
            elif argv[0] == VENV_BIN + "replication":
                args = cli.build_parser().parse_args(argv[1:])
                assert args.func is not None, argv
            else:
                continue
            seen += 1
    assert seen >= 8
    assert "python -m replication " not in README.replace("`python -m replication`", "") \
        .replace(".venv/bin/python -m replication", "")


def _example_outputs():
    """The files the README's examples write: ``--out FILE`` of its commands, and the
    first argument of the Python examples' ``write_run`` / ``write_sweep`` calls."""
    outs = set(re.findall(r"""write_(?:run|sweep)\(["']([^"']+)["']""", README))
    for block in _blocks("") + _blocks("sh"):
        for argv in _commands(block):
            outs.update(b for a, b in zip(argv, argv[1:]) if a == "--out")
    return sorted(outs)


def test_every_file_the_examples_write_is_git_ignored():
    """Run from a clone, the examples must not leave files git offers to commit (issue
    21.8: the animate example's GIF was not ignored)."""
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    outs = _example_outputs()
    assert {"leader.gif", "my-sweep.mcap", "my-run.mcap"} <= set(outs), outs
    done = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "--no-index", *outs],
                          capture_output=True, text=True, timeout=60)
    ignored = set(done.stdout.split())
    assert ignored == set(outs), f"not git-ignored: {sorted(set(outs) - ignored)}"
