"""The one reuse key (issue 14 item 2, issue 15 item 1): compiled integrators, sweep
checkpoints and recorded logs are reused only under the content of all the code that
runs, found by following imports (a user's helper modules included), the parameters,
and the versions of the libraries that change numbers."""
import json
import os
import subprocess
import sys
import textwrap

import pytest

from replication import controls, kernels, logs, sweep
from replication.engine import keys
from replication.experiments import _common

CODE = '''
"""Module docstring."""
import math

SCALE = 2.0


def helper(x):
    return SCALE * x


def rk4(x, dt: float) -> float:
    """Docstring."""
    # a comment
    return x + dt * helper(x)
'''


def test_comments_docstrings_and_layout_do_not_count():
    edited = CODE.replace('"""Docstring."""', '"""Another docstring,\n    longer."""') \
        .replace("# a comment", "# why this is right") \
        .replace("return x + dt * helper(x)", "return x + dt * helper(  x  )  # note") \
        .replace('"""Module docstring."""', "")
    edited += '\n"""An attribute docstring."""\n'
    assert keys.source_fingerprint(edited) == keys.source_fingerprint(CODE)


def test_code_edits_count():
    base = keys.source_fingerprint(CODE)
    for old, new in (("x + dt", "x - dt"), ("SCALE = 2.0", "SCALE = 2.5"),
                     ("import math", "import cmath"), ("dt: float", "dt: int")):
        assert keys.source_fingerprint(CODE.replace(old, new)) != base, (old, new)


def test_the_closure_is_found_not_listed():
    """From the regions experiment: the engine, the bounds it uses, its runner; not the
    report, the figures or the command line, and no library."""
    found = keys.module_closure(["replication.paper.experiments.regions"])
    for name in ("replication.engine.integrate", "replication.engine.rk4_template",
                 "replication.engine.labels", "replication.engine.kernels",
                 "replication.paper.theory", "replication.paper.experiments._common"):
        assert name in found, name
    for name in ("replication.paper.report", "replication.paper.cli", "numpy", "numba"):
        assert name not in found, name
    # an alias of the flat layout is the module itself
    assert keys.code_key("replication.controls") == keys.code_key("replication.engine.controls")


SDRE_CODE = ("replication.engine.sdre", "replication.engine.sdre_chebyshev")


def test_lazily_exported_controls_count_where_they_are_used():
    """``controls.SDRE`` lives in ``sdre.py`` behind the module ``__getattr__`` of
    ``controls``: the experiments that build it (``fair``, and through ``learned`` the
    fronts and the matched-gain maps) are keyed by its code, one that does not (the
    regions) is not, and so the quick logs of ``fair`` went stale when the SDRE code
    changed (they were reused, numbers of the old code under the new key's name)."""
    for name in ("fair", "fronts", "learned", "fair_regions"):
        found = keys.module_closure([f"replication.paper.experiments.{name}"])
        assert all(m in found for m in SDRE_CODE), name
    found = keys.module_closure(["replication.paper.experiments.regions"])
    assert not any(m in found for m in SDRE_CODE)
    assert "replication.engine.pairwise" in keys.module_closure(
        ["replication.paper.experiments.learned"])


@pytest.mark.parametrize("source, uses", [
    ("from replication import controls as C\n\ndef f():\n    return C.SDRE()\n", True),
    ("import replication as rp\n\ndef f():\n    return rp.controls.SDRE()\n", True),
    ("from replication.controls import SDRE\n", True),
    ("import replication.controls as C\n\ndef f():\n    return C.Local(1.0)\n", False),
])
def test_a_user_module_is_keyed_by_the_lazy_control_it_names(tmp_path, monkeypatch,
                                                              source, uses):
    (tmp_path / "lazyuser.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    found = keys.module_closure(["lazyuser"])
    assert "lazyuser" in found
    assert all(m in found for m in SDRE_CODE) is uses


def _user_package(folder, gain, helper="gainlib", module="usercontrol", cls="Pull",
                  extra=""):
    """A user control ``module.cls`` pulling every velocity to the mean with the gain
    of module ``helper`` (``extra``: more lines of the class body)."""
    (folder / f"{helper}.py").write_text(textwrap.dedent(f"""
        from numba import njit

        GAIN = {gain!r}


        @njit(cache=True)
        def gain():
            return GAIN
        """))
    (folder / f"{module}.py").write_text(textwrap.dedent(f"""
        from dataclasses import dataclass

        from numba import njit

        from replication import controls
        from {helper} import gain


        @njit(cache=True)
        def pull_apply(x, v, W, cnt, acc, p):
            g = gain() * p.gamma
            D, N = v.shape
            for c in range(D):
                m = 0.0
                for j in range(N):
                    m += v[c, j]
                m /= N
                for i in range(N):
                    acc[c, i] += g * (m - v[c, i])


        @dataclass(frozen=True)
        class {cls}(controls.Control):
            gamma: float = 0.1
            apply = pull_apply
        """) + extra)


RUN = """
import json, sys
import replication as rp
from replication import sweep
from replication.engine import keys
from usercontrol import Pull
x0, v0 = rp.initial_conditions(seed=3, batch=2, N=6, d=2, X0=0.5, V0=0.5)
res = rp.simulate(x0, v0, Pull(), dt=0.05, t_end=1.0, store="observables")
spec = sweep.SweepSpec(Pull(), N=4, X0=[0.1], V0=[0.1], per_point=2, t_end=20.0)
rp.logs.write_run(sys.argv[1], res)
print(json.dumps({"V": res.V[:, -1].tolist(), "sweep": spec.config_hash(),
                  "code": keys.code_key(Pull)}))
"""


def _run(folder, cache, out):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(folder), os.getcwd()]),
               REPLICATION_CACHE_DIR=str(cache))
    done = subprocess.run([sys.executable, "-c", RUN, str(out)], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_editing_a_helper_module_of_a_user_control_is_never_stale(tmp_path):
    """The hook calls ``gain()`` from another module: editing it recompiles the
    integrator and changes the sweep's checkpoint key, and the rerun equals a clean run
    (a fresh cache folder)."""
    cache = tmp_path / "cache"
    _user_package(tmp_path, 1.0)
    first = _run(tmp_path, cache, tmp_path / "a.mcap")
    _user_package(tmp_path, 5.0)
    edited = _run(tmp_path, cache, tmp_path / "b.mcap")
    clean = _run(tmp_path, tmp_path / "clean-cache", tmp_path / "c.mcap")
    assert edited["V"] != first["V"]           # the edit reached the compiled code ...
    assert edited["V"] == clean["V"]           # ... exactly as a clean run
    assert edited["sweep"] != first["sweep"] and edited["code"] != first["code"]
    assert edited["sweep"] == clean["sweep"]
    # the log says which code ran
    code = logs.load_run(str(tmp_path / "b.mcap")).params["code"]["control"]
    assert code == {"module": "usercontrol", "qualname": "Pull", "source": edited["code"]}


def test_the_key_covers_versions_and_parameters(monkeypatch):
    spec = sweep.SweepSpec(controls.Local(1.0), N=4, X0=[0.1], V0=[0.1], per_point=2,
                           t_end=20.0)
    h = spec.config_hash()
    assert sweep.SweepSpec(controls.Local(1.5), N=4, X0=[0.1], V0=[0.1], per_point=2,
                           t_end=20.0).config_hash() != h
    monkeypatch.setattr(keys, "versions", lambda: {"numpy": "0.0-other"})
    assert spec.config_hash() != h


def test_code_held_by_fields_counts():
    """A Custom kernel's numpy fn lives in the user's module: it is part of the key."""
    custom = kernels.Custom(lambda r: 1.0 / (1.0 + r * r))
    assert __name__ in keys.module_closure([keys._module_of(r) for r in keys._roots(custom)])


def test_code_without_a_source_file_has_no_key():
    namespace = {"__name__": "not_a_file"}
    exec("class Ghost:\n    pass\n", namespace)
    with pytest.raises(keys.NoKeyError, match="not_a_file"):
        keys.code_key(namespace["Ghost"])


def test_stale_log_is_recomputed(tmp_path, monkeypatch, capsys):
    """A log recorded by other code or library versions is not reused (the command says
    so), and the new one records the key it was made with."""
    from replication import cli, experiments
    monkeypatch.setenv("REPLICATION_ROOT", str(tmp_path))
    paths = experiments.ensure("local", quick=True)
    before = {p: os.stat(p).st_mtime_ns for p in paths}
    assert experiments.ensure("local", quick=True) == paths  # current: reused
    assert before == {p: os.stat(p).st_mtime_ns for p in paths}
    old = json.loads(logs.read_index(str(paths[0])).metadata["params"]["experiment_code"])
    monkeypatch.setattr(keys, "versions", lambda: {"numpy": "0.0-other"})
    assert experiments.stale("local", quick=True) == paths
    capsys.readouterr()
    assert cli.main(["run", "local", "--quick"]) == 0
    # every log is stale for the same reason: the library versions
    assert (f"[local] recomputing {len(paths)} log(s): 0 missing, {len(paths)} recorded with "
            f"other inputs") in capsys.readouterr().err
    assert experiments.stale("local", quick=True) == []
    for p in paths:
        assert os.stat(p).st_mtime_ns != before[p], p
        meta = logs.read_index(str(p)).metadata["params"]
        assert json.loads(meta["experiment_code"]) != old
        assert json.loads(meta["config_hash"]) == _common.config_hash(
            experiments.EXPERIMENTS["local"].quick)


def test_the_cached_closure_follows_edits_in_the_same_process(tmp_path, monkeypatch):
    """``code_key`` reuses a module closure while its files are unchanged; an edit of any
    file in it, or a new import of a new module, is seen by the next call."""
    monkeypatch.syspath_prepend(str(tmp_path))
    top, helper = tmp_path / "keytop.py", tmp_path / "keyhelper.py"
    helper.write_text("GAIN = 1\n")
    top.write_text("import keyhelper\n")
    first = keys.code_key("keytop")
    assert keys.code_key("keytop") == first
    stamp = helper.stat().st_mtime_ns

    def edit(path, text, ns):
        path.write_text(text)
        os.utime(path, ns=(ns, ns))  # a later modification time, whatever the clock's grain

    edit(helper, "GAIN = 5\n", stamp + 10**9)
    second = keys.code_key("keytop")
    assert second != first
    (tmp_path / "keynew.py").write_text("TABLE = (1, 2)\n")
    edit(top, "import keyhelper\nimport keynew\n", stamp + 2 * 10**9)
    third = keys.code_key("keytop")
    assert third not in (first, second)
    assert "keynew" in keys.module_closure(["keytop"])
    edit(tmp_path / "keynew.py", "TABLE = (1, 3)\n", stamp + 3 * 10**9)
    assert keys.code_key("keytop") not in (first, second, third)


# --------------------------------------------------------------------------- issue 21.2

def _guarded_package(folder, gain):
    """A user control whose hook takes its gain from a helper module, declaring that V
    never increases: true for gain > 0, false for gain < 0."""
    _user_package(folder, gain, "guardgain", "guardcontrol", "Guarded",
                  "    guarantees = controls.Guarantees(v_nonincreasing=True, "
                  "mean_conserved=True)\n")


EDIT_AND_RUN = """
import json, os, sys, warnings
import replication as rp
from replication import kernels
from replication.engine.audit import audit_once
from guardcontrol import Guarded
if sys.argv[1] == "edit":  # the helper is edited on disk after it was imported
    stamp = os.stat("guardgain.py").st_mtime_ns
    with open("guardgain.py", "w") as f:
        f.write(open("guardgain.py.next").read())
    os.utime("guardgain.py", ns=(stamp + 10**9, stamp + 10**9))
with warnings.catch_warnings(record=True) as seen:
    warnings.simplefilter("always")
    x0, v0 = rp.initial_conditions(seed=3, batch=2, N=6, d=2, X0=0.5, V0=0.5)
    res = rp.simulate(x0, v0, Guarded(gamma=2.0), dt=0.05, t_end=1.0, store="observables")
    ok = audit_once(Guarded(gamma=2.0), kernels.CuckerSmale(1.0)).ok
print(json.dumps({"V": res.V[:, -1].tolist(), "ok": bool(ok),
                  "warned": sorted({str(w.message).split()[1] for w in seen
                                    if type(w.message).__name__ == "StaleModuleWarning"})}))
"""


def _edit_and_run(folder, cache, mode):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(folder), os.getcwd()]),
               REPLICATION_CACHE_DIR=str(cache))
    done = subprocess.run([sys.executable, "-c", EDIT_AND_RUN, mode], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_helper_edited_after_import_never_poisons_a_later_process(tmp_path):
    """Issue 21 item 2: import a control, edit the helper module its hook calls, run in
    the same process (the imported code runs, the package warns naming the module),
    then a fresh process with the same cache gets what a clean cache gives: the edited
    code's numbers and its failing audit.  Red when the key is read from the disk: the
    first process stores the old code's integrator and passing audit under the edited
    file's key, and the second reuses them."""
    cache = tmp_path / "cache"
    _guarded_package(tmp_path, 1.0)
    (tmp_path / "guardgain.py.next").write_text(
        (tmp_path / "guardgain.py").read_text().replace("GAIN = 1.0", "GAIN = -1.0"))
    same = _edit_and_run(tmp_path, cache, "edit")
    assert same["warned"] == ["guardgain"]
    assert same["ok"] is True              # the code as imported: V does not increase
    later = _edit_and_run(tmp_path, cache, "run")
    clean = _edit_and_run(tmp_path, tmp_path / "clean-cache", "run")
    assert later["warned"] == [] and clean["warned"] == []
    assert clean["ok"] is False            # the edited helper breaks the declaration
    assert later == clean
    assert later["V"] != same["V"]


def _decay(r):
    return 1.0 / (1.0 + r * r)


def test_the_provenance_of_a_custom_kernel_records_its_fn():
    """Issue 22 item 2: a log says which numpy ``fn`` a ``Custom`` kernel ran, and its
    source key covers that function's module (the class's module alone does not)."""
    custom = kernels.Custom(_decay)
    record = keys.provenance(custom)
    assert record["held"] == {"fn": f"{__name__}:_decay"}
    assert record["source"] == keys.code_key(custom) != keys.code_key(kernels.Custom)
    assert "held" not in keys.provenance(kernels.CuckerSmale(1.0))
