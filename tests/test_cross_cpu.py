"""Issue 29.2: ``make cross-cpu`` (``tools/cross_cpu.py``), without qemu.

The real check needs Debian's qemu-user and minutes (CI runs ``make cross-cpu``).  Here
its logic runs against fakes in a temporary PATH: the one skip line when qemu is missing
and cannot be installed, the apt-get install (retried after an update), an unknown CPU
model, the guard against processes that would escape the emulation, where two logs
first differ, and the whole pipeline with a "qemu" that runs the command natively: then
the code compiled for the reported CPU must be the code the second run loads (no numba
cache file written by it), and every log must equal the reference.
"""
import importlib.util
import multiprocessing
import multiprocessing.process
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tools" / "cross_cpu.py"
CHMOD = shutil.which("chmod")  # resolved before the tests empty PATH


def _load():
    spec = importlib.util.spec_from_file_location("cross_cpu", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module   # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


xc = _load()


def _tool(folder: Path, name: str, body: str) -> Path:
    path = folder / name
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


@pytest.fixture
def bare_path(tmp_path, monkeypatch):
    """PATH holding only a folder for the fakes (they name other programs by full path)."""
    folder = tmp_path / "bin"
    folder.mkdir()
    monkeypatch.setenv("PATH", str(folder))
    return folder


def test_skips_in_one_line_without_qemu_nor_apt_get(tmp_path):
    """A subprocess as make runs it, with a PATH that has neither qemu nor apt-get."""
    empty = tmp_path / "empty"
    empty.mkdir()
    done = subprocess.run([sys.executable, str(SCRIPT), "--install"], capture_output=True,
                          text=True, env={**os.environ, "PATH": str(empty)}, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [
        "cross-cpu: skipped: no qemu-x86_64 on PATH, and no apt-get to install qemu-user with"]
    assert done.stderr == ""


def test_without_root_apt_get_is_not_run(bare_path, monkeypatch, capsys):
    log = bare_path / "calls"
    _tool(bare_path, "apt-get", f'echo "$@" >> {log}\n')
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    assert xc.main(["--install"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "cross-cpu: skipped: no qemu-x86_64 on PATH, and not root to install it (Debian: "
        "sudo apt-get install qemu-user)"]
    assert not log.exists()


def test_as_root_installs_qemu_user_updating_the_lists_when_needed(bare_path, monkeypatch):
    """The first install fails (no package lists), the update makes the second work."""
    log = bare_path / "calls"
    _tool(bare_path, "apt-get", f"""echo "$@" >> {log}
case "$1" in
  update) : > {bare_path}/updated ;;
  install) [ -e {bare_path}/updated ] || {{ echo "E: no package qemu-user" >&2; exit 100; }}
           printf '#!/bin/sh\\n' > {bare_path}/qemu-x86_64; {CHMOD} +x {bare_path}/qemu-x86_64 ;;
esac
""")
    monkeypatch.setattr(os, "geteuid", lambda: 0)
    found, why = xc.find_qemu(install=True)
    assert found == str(bare_path / "qemu-x86_64") and why == ""
    assert log.read_text().splitlines() == ["install -y -q qemu-user", "update -q",
                                            "install -y -q qemu-user"]


def test_a_failed_install_is_one_skip_line_with_apt_gets_reason(bare_path, monkeypatch, capsys):
    _tool(bare_path, "apt-get", 'echo "E: Unable to locate package qemu-user" >&2; exit 100\n')
    monkeypatch.setattr(os, "geteuid", lambda: 0)
    assert xc.main(["--install"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == ("cross-cpu: skipped: apt-get install -y -q qemu-user failed (E: Unable "
                       "to locate package qemu-user)")
    assert out[:-1] == ["cross-cpu: installing qemu-user (apt-get install -y -q qemu-user)"]


def test_an_unknown_cpu_model_is_one_error_line(bare_path, capsys):
    _tool(bare_path, "qemu-x86_64",
          'echo "qemu-x86_64: unable to find CPU model \'$2\'" >&2; exit 1\n')
    assert xc.main(["--cpus", "Bogus-v9", "--experiments", "leader"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "qemu-x86_64 -cpu Bogus-v9 fails: qemu-x86_64: unable to find " \
                             "CPU model 'Bogus-v9'" in err[0], err


def test_bad_experiment_names_are_refused():
    with pytest.raises(ValueError, match="unknown experiment 'nope'"):
        xc._names("leader,nope")
    # an experiment comes with those whose logs it reads, in the registry's order
    assert xc._names("convergence") == ["regions2", "regions20", "convergence"]
    # and each after those it reads, also when every experiment is checked
    every = xc._names(None)
    assert every.index("learned") < every.index("fair_regions") < len(every)
    assert every.index("fair") < every.index("fronts") and every.index("learned") < \
        every.index("fronts")


def test_a_cpu_with_features_the_host_lacks_is_named():
    host = xc.Identity("znver3", "+64bit,+avx,+avx2,+fma,-avx512f", ("AVX", "AVX2"))
    skx = xc.Identity("skylake-avx512", "+64bit,+avx,+avx2,+fma,+avx512f,+avx512bw", ())
    assert xc.missing_features(skx, host) == ["avx512bw", "avx512f"]
    assert xc.missing_features(xc.Identity("nehalem", "+64bit,-avx,-avx2", ()), host) == []


def test_the_canary_names_the_functions_whose_bits_moved():
    host = xc.Identity("znver3", "", (), {"exp": "1", "log": "2", "log10": "3", "power": "4"})
    low = xc.Identity("nehalem", "", (), {"exp": "9", "log": "2", "log10": "3", "power": "8"})
    assert xc.probe_differences(low, host) == ("numpy exp, power give other last bits than "
                                               "on the host")
    assert xc.probe_differences(host, host) == "numpy exp, log, log10, power give the host's bits"
    assert set(xc.probe()) == set(xc.PROBED) and xc.probe() == xc.probe()


def test_a_child_may_not_start_a_process(monkeypatch):
    """Under qemu-user a started process runs natively: the recomputing child refuses."""
    monkeypatch.setattr(multiprocessing.process.BaseProcess, "start",
                        multiprocessing.process.BaseProcess.start)
    xc.forbid_processes()
    with pytest.raises(RuntimeError, match="natively outside the emulated CPU"):
        multiprocessing.get_context("spawn").Process(target=print).start()


def test_first_difference_of_tables_names_the_row_and_columns(tmp_path):
    from replication.engine import logs
    rows = [{"ix": i, "form": "mean", "V_T": 0.1 * i, "p": 0.5} for i in range(5)]
    logs.write_sweep(str(tmp_path / "a.mcap"), rows)
    rows[3]["V_T"] = np.nextafter(rows[3]["V_T"], 1.0)
    rows[4]["p"] = 0.25
    logs.write_sweep(str(tmp_path / "b.mcap"), rows)
    where = xc.first_difference(tmp_path / "a.mcap", tmp_path / "b.mcap")
    assert where == "row 3 of 5 (ix=3, form=mean): V_T; 2 rows differ"


def test_first_difference_of_runs_names_the_saved_step_and_arrays(tmp_path):
    import replication as rp
    from replication import controls
    from replication.engine import logs
    x0, v0 = rp.initial_conditions(seed=0, batch=None, N=4, d=2, X0=0.5, V0=0.3)
    moved = v0.copy()
    moved[0, 0] += 1e-6
    for name, v in (("a", v0), ("b", moved)):
        res = rp.simulate(x0, v, controls.Total(1.0), dt=0.1, t_end=1.0, save_every=2,
                          backend="numpy")
        logs.write_run(str(tmp_path / f"{name}.mcap"), res)
    where = xc.first_difference(tmp_path / "a.mcap", tmp_path / "b.mcap")
    assert where == ("saved step 0 (t = 0): v, V, vbar; differing later or only at the end: "
                     "x, X, x_final, v_final")


def test_the_pipeline_with_a_native_qemu_gives_the_reference(quick_data, bare_path, tmp_path,
                                                             monkeypatch, capsys):
    """A "qemu" that drops ``-cpu`` and runs the command natively: both recomputations
    must give the reference's bytes, and the second must load the code the first
    compiled for the CPU it reported (no cache file written)."""
    _tool(bare_path, "qemu-x86_64", 'shift 2\nexec "$@"\n')
    monkeypatch.setenv("REPLICATION_ROOT", str(quick_data))
    code = xc.main(["--cpus", "Fake-v1", "--experiments", "leader", "--cache",
                    str(tmp_path / "cache"), "--out", str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert code == 0, out
    n = len(list((quick_data / "data" / "quick").glob("leader-*.mcap")))
    assert n and f"[Fake-v1 emulated] {n} of {n} logs identical" in out, out
    assert "[Fake-v1 emulated] leader:" in out and "(1/1)" in out
    assert "numba cache files written under emulation: 0" in out, out
    assert "canary: numpy exp, log, log10, power give the host's bits" in out, out
    assert f"{2 * n} logs compared, {2 * n} identical, 0 close, 0 differ" in out, out
    assert len(list((tmp_path / "out" / "Fake-v1" / "emulated" / "data" / "quick")
                    .glob("leader-*.mcap"))) == n
