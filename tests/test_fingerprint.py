"""Issue 11, item 3: the reuse key of recorded logs includes the numerics version.

Comment and docstring edits leave it unchanged, code edits change it; a log
recorded by other numerics is recomputed, and a checkpoint of other numerics
is not resumed.
"""
import json
import os

from replication import fingerprint as F, logs, sweep
from replication import controls as C
from replication.experiments import _common

CODE = '''
"""Module docstring."""
import math

SCALE = 2.0


def helper(x):
    return SCALE * x


def unrelated(x):
    return x - 1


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
    assert F.source_fingerprint(edited) == F.source_fingerprint(CODE)


def test_code_edits_count():
    base = F.source_fingerprint(CODE)
    for old, new in (("x + dt", "x - dt"), ("SCALE = 2.0", "SCALE = 2.5"),
                     ("import math", "import cmath"), ("x - 1", "x - 2"),
                     ("dt: float", "dt: int")):
        assert F.source_fingerprint(CODE.replace(old, new)) != base, (old, new)


def test_roots_follow_what_they_call_and_ignore_the_rest():
    base = F.source_fingerprint(CODE, ["rk4"])
    assert F.source_fingerprint(CODE.replace("x - 1", "x - 2"), ["rk4"]) == base
    assert F.source_fingerprint(CODE.replace("SCALE = 2.0", "SCALE = 3.0"), ["rk4"]) != base
    assert F.source_fingerprint(CODE.replace("SCALE * x", "SCALE / x"), ["rk4"]) != base


def test_numerics_cover_integrator_kernels_controls_and_labels():
    for m in ("compiled", "integrate", "kernels", "controls", "labels", "model"):
        assert f"replication.engine.{m}" in F.NUMERICS_MODULES
    assert "run_points" in F.SWEEP_ROOTS[1]
    assert len(F.numerics_version()) == 16


def test_stale_log_is_recomputed(tmp_path, monkeypatch, capsys):
    """A log recorded by other numerics is not reused (the command says so), and the new
    one records its version."""
    from replication import cli, experiments as E
    monkeypatch.setenv("REPLICATION_ROOT", str(tmp_path))
    paths = E.ensure("local", quick=True)
    before = {p: os.stat(p).st_mtime_ns for p in paths}
    assert E.ensure("local", quick=True) == paths  # current: reused
    assert before == {p: os.stat(p).st_mtime_ns for p in paths}
    old = json.loads(logs.read_index(str(paths[0])).metadata["params"]["numerics"])
    monkeypatch.setattr(_common, "numerics_version", lambda: "0123456789abcdef")
    assert E.stale("local", quick=True) == paths
    capsys.readouterr()
    assert cli.main(["run", "local", "--quick"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"[local] recomputing {len(paths)} log(s): 0 missing, {len(paths)} "
                   f"recorded with other inputs (config, numerics version or runner code)"]
    assert E.stale("local", quick=True) == []
    for p in paths:
        assert os.stat(p).st_mtime_ns != before[p], p
        meta = logs.read_index(str(p)).metadata["params"]
        assert json.loads(meta["numerics"]).startswith("0123456789abcdef") != \
            old.startswith("0123456789abcdef")


def test_checkpoints_of_other_numerics_are_not_resumed(monkeypatch):
    spec = sweep.SweepSpec(C.Local(1.0), N=4, X0=[0.1], V0=[0.1], per_point=2, t_end=20.0)
    h = spec.config_hash()
    monkeypatch.setattr(sweep, "numerics_version", lambda: "0123456789abcdef")
    assert spec.config_hash() != h
    assert spec.config()["numerics"] == "0123456789abcdef"


def test_every_module_is_classified_as_numerics_or_not():
    """A module added to the package must say whether it can change recorded numbers."""
    from pathlib import Path
    import replication
    pkg = Path(replication.__file__).parent
    found = {"replication", "replication.engine", "replication.paper"} | {
        f"replication.{p.parent.relative_to(pkg).as_posix().replace('/', '.')}.{p.stem}".replace(
            "replication...", "replication.")
        for p in [*pkg.glob("*.py"), *pkg.glob("*/*.py"), *pkg.glob("paper/theory/*.py")]
        if p.stem != "__init__"} | {"replication.paper.theory"}
    numerics = set(F.NUMERICS_MODULES) | {F.SWEEP_ROOTS[0]}
    assert not numerics & set(F.NOT_NUMERICS)
    assert found == numerics | set(F.NOT_NUMERICS), found ^ (numerics | set(F.NOT_NUMERICS))
