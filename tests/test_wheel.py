"""Issue 24, item 2: a wheel that works on its own, without make and without the checkout.

``python -m build`` makes an sdist and a wheel (the wheel built from the sdist, so
both are complete).  The wheel is installed, with its declared dependencies only,
into a fresh virtual environment in a temporary folder; there, from a folder that is
not the checkout, the README's usage and log examples run, ``replication --version``
prints the version, a CLI sweep writes a log that validates and reads back, and the
paper's commands, which need the checkout's ``data/``, stop with one line.

A full install rather than ``--no-deps`` on top of this environment: only then does
a missing dependency in ``pyproject.toml`` fail here (this environment has the test
tools too).  pip takes the dependencies from its cache where it has them.
"""
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tomllib
import zipfile
from pathlib import Path

import pytest

from test_readme import README, _blocks

ROOT = Path(__file__).resolve().parents[1]
VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
#: one sweep the README shows: 3 x 3 grid points, 4 runs each
SWEEP = ["sweep", "--control", "local", "--R", "1", "--N", "5", "--X0", "0.1:1:3",
         "--V0", "0.1:1:3", "--per-point", "4", "--t-end", "100", "--out", "my-sweep.mcap"]
PAPER_COMMANDS = (["run", "leader", "--quick"], ["figures", "--quick"], ["verify", "--quick"],
                  ["data", "--quick"])

pytestmark = pytest.mark.xdist_group("wheel")   # one build and one install per session


def _env():
    """This environment's variables without what would lead back to the checkout."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "VIRTUAL_ENV", "REPLICATION_ROOT")}
    env["PYTHONNOUSERSITE"] = "1"
    return env


def _run(argv, cwd, check=True, timeout=900):
    done = subprocess.run([str(a) for a in argv], cwd=cwd, env=_env(), capture_output=True,
                          text=True, timeout=timeout)
    if check and done.returncode != 0:
        pytest.fail(f"{' '.join(map(str, argv))} exited {done.returncode}:\n"
                    f"{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    return done


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    _run([sys.executable, "-m", "build", "--outdir", out, ROOT], cwd=out)
    return out


@pytest.fixture(scope="module")
def fresh(dist, tmp_path_factory):
    """(python, replication script, work folder) of a new environment holding the wheel."""
    home = tmp_path_factory.mktemp("fresh")
    assert ROOT not in home.resolve().parents
    venv = home / "venv"
    _run([sys.executable, "-m", "venv", venv], cwd=home)
    python = venv / "bin" / "python"
    (wheel,) = dist.glob("*.whl")
    # --no-compile: nothing needs the .pyc files ahead of time, and writing them for every
    # dependency was most of the install (measured at load average ~20: about 4 min
    # without, about 14 with)
    _run([python, "-m", "pip", "install", "--quiet", "--no-compile",
          "--disable-pip-version-check", wheel], cwd=home)
    work = home / "work"
    work.mkdir()
    yield python, venv / "bin" / "replication", work
    shutil.rmtree(venv)   # about 700 MB; pytest keeps the temporary folders of 3 sessions


def test_build_gives_an_sdist_and_a_wheel_with_licence_and_layout(dist):
    assert sorted(p.name for p in dist.iterdir()) == [
        f"replication-{VERSION}-py3-none-any.whl", f"replication-{VERSION}.tar.gz"]
    with zipfile.ZipFile(dist / f"replication-{VERSION}-py3-none-any.whl") as whl:
        names = whl.namelist()
        meta = whl.read(f"replication-{VERSION}.dist-info/METADATA").decode()
        layout = json.loads(whl.read("replication/engine/logs/foxglove-layout.json"))
    assert "License-Expression: BSD-3-Clause" in meta.splitlines()
    assert f"replication-{VERSION}.dist-info/licenses/LICENSE" in names
    assert "3D!agents" in layout["configById"]
    assert not [n for n in names if n.split("/")[0] in ("data", "figures", "tests")]
    with tarfile.open(dist / f"replication-{VERSION}.tar.gz") as sdist:
        members = {m.name.split("/", 1)[1] for m in sdist.getmembers() if "/" in m.name}
    assert {"LICENSE", "pyproject.toml", "replication/engine/logs/foxglove-layout.json"} <= members
    assert not [m for m in members if m.endswith(".mcap")]


def test_the_wheel_imports_from_its_own_environment(fresh):
    python, _, work = fresh
    code = ("import json, replication.engine, replication.logs as L; "
            "print(replication.engine.__file__); print(L.FOXGLOVE_LAYOUT); "
            "json.loads(L.FOXGLOVE_LAYOUT.read_text())")
    out = _run([python, "-c", code], cwd=work).stdout.split()
    venv = python.parent.parent
    assert all(venv in Path(p).parents for p in out), out


def _section_python(heading):
    """The first python block of the README section ``heading``."""
    section = README.split(f"\n{heading}\n", 1)[1]
    return next(b for b in _blocks("python") if b in section)


def test_readme_usage_and_log_examples_run_in_the_fresh_environment(fresh):
    python, _, work = fresh
    script = "\n".join([
        _section_python("## Usage"),
        # the log it wrote reads back bit for bit
        "import numpy as np",
        "log = rp.logs.load_run('my-run.mcap')",
        "assert np.array_equal(log.V, res.V) and np.array_equal(log.x, res.x)",
        _section_python("### With pandas and numpy"),
        "assert np.array_equal(log.V, res.V) and len(df) == len(rows)",
        "print('examples ok')"])
    (work / "examples.py").write_text(script)
    assert _run([python, "examples.py"], cwd=work).stdout.strip().endswith("examples ok")
    assert {"my-run.mcap", "total.mcap", "sweep.mcap"} <= {p.name for p in work.iterdir()}


def test_installed_command_gives_its_version_and_runs_a_sweep(fresh):
    python, replication, work = fresh
    assert _run([replication, "--version"], cwd=work).stdout.strip() == f"replication {VERSION}"
    _run([replication, *SWEEP], cwd=work)
    assert _run([replication, "inspect", "my-sweep.mcap", "--validate"],
                cwd=work).stdout.splitlines()[-1].startswith("OK")
    check = ("from replication.logs import load_sweep; df = load_sweep('my-sweep.mcap'); "
             "print(len(df), sorted(set(df.X0)), sorted(set(df.V0)))")
    assert _run([python, "-c", check], cwd=work).stdout.split(maxsplit=1) == [
        "36", "[0.1, 0.55, 1.0] [0.1, 0.55, 1.0]\n"]


def test_paper_commands_stop_with_one_line_without_a_checkout(fresh):
    python, replication, work = fresh
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     cwd=work).stdout.strip())
    for argv in PAPER_COMMANDS:
        done = _run([replication, *argv], cwd=work, check=False)
        assert done.returncode == 2, (argv, done.stderr)
        assert len(done.stderr.splitlines()) == 1, (argv, done.stderr)
        assert "no data/ folder" in done.stderr and "REPLICATION_ROOT" in done.stderr
    assert not (site / "data").exists() and not (site / "figures").exists()
    assert not (site / "REPLICATION.md").exists()
