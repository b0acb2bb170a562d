"""Two keys (issue 22 item 1): the numbers key follows only the modules that compute a
result, the file key of a log adds the code that writes it.  Each test edits one
module as the keys see it (the source it was loaded from, :func:`keys._ran`), never
the checkout, and fails when the key is too broad or too narrow."""
import numpy as np
import pytest

from replication import cli, experiments, logs
from replication.engine import compiled, keys, warm
from replication.experiments import _common

#: code edits, as (module, old text, new text); old must occur in the module
WRITER_FORMAT = ("replication.engine.logs.runs", 'separators=(",", ":"),\n',
                 'separators=(", ", ": "),\n')
MPC = ("replication.engine.mpc", "tol: float = 1e-6", "tol: float = 1e-7")
MODEL_ALIGNMENT = ("replication.engine.model", "* v) / n\n", "* v) / float(n)\n")
COMPILED_ALIGNMENT = ("replication.engine.rk4_template", "acc[0, i] += a * e0",
                      "acc[0, i] += e0 * a")


def _edit(monkeypatch, edit):
    """The keys see ``edit`` applied to its module's source, as if made before import."""
    module, old, new = edit
    ran = keys._ran

    def edited(name, path):
        text, changed = ran(name, path)
        if name == module:
            assert old in text, (module, old)
            text = text.replace(old, new)
        return text, changed

    monkeypatch.setattr(keys, "_ran", edited)
    monkeypatch.setattr(keys, "_closures", {})


def _configs():
    return {(name, quick): exp.pick(quick) for name, exp in experiments.EXPERIMENTS.items()
            for quick in (False, True)}


def _log_keys():
    return {k: (_common.config_hash(c), _common.file_key(c)) for k, c in _configs().items()}


def _integrator_keys():
    out = {}
    for kernel, control in warm.builtins():
        pair, weight, apply = (compiled.hook(kernel, "pair"), compiled.hook(control, "weight"),
                               compiled.hook(control, "apply"))
        for cost in (False, True):
            out[(kernel.describe()["name"], repr(kernel), repr(control), cost)] = \
                compiled.cached_source(pair, weight, apply, cost=cost,
                                       halved=compiled.halved_pays(pair, weight))[1]
    return out


@pytest.fixture(scope="module")
def before():
    return _log_keys(), _integrator_keys()


def test_every_key_exists(before):
    logs_before, integrators = before
    assert len(logs_before) == 2 * len(experiments.EXPERIMENTS)
    assert None not in integrators.values() and len(set(integrators.values())) > 1


def test_a_log_writer_edit_changes_only_file_keys(before, monkeypatch):
    _edit(monkeypatch, WRITER_FORMAT)
    after = _log_keys()
    for k, (numbers, file) in before[0].items():
        assert after[k][0] == numbers, k     # too broad: the writer computes no number
        assert after[k][1] != file, k        # too narrow: the file is written by it
    assert _integrator_keys() == before[1]


#: the experiments that run receding-horizon control (figure 11's and the equal-information
#: comparison's MPC and MPC-local) and those whose config holds fair's (its tuned gains and
#: its receding-horizon rows), and learned, which draws its members with optimal.members
#: (a module that runs receding horizon): the only ones an mpc.py edit may stale
RECEDING_HORIZON = ["fair", "fair_regions", "fronts", "learned", "optimal"]


def test_an_mpc_edit_stales_only_the_optimal_control_logs(before, monkeypatch):
    _edit(monkeypatch, MPC)
    after = _log_keys()
    changed = sorted({name for (name, _), keys_ in after.items()
                      if keys_[0] != before[0][(name, _)][0]})
    assert changed == RECEDING_HORIZON
    assert all(after[k][1] != before[0][k][1] for k in after if k[0] in RECEDING_HORIZON)
    assert _integrator_keys() == before[1]


def test_an_alignment_edit_stales_every_log_and_every_integrator(before, monkeypatch):
    """The alignment term of eq. (cuckersmale) is written in the numpy model (every
    experiment takes code from it) and in the compiled template (every integrator, and
    every log but the optimal-control ones, which integrate with their own adjoint
    kernels)."""
    _edit(monkeypatch, MODEL_ALIGNMENT)
    after = _log_keys()
    assert all(after[k][0] != v[0] and after[k][1] != v[1] for k, v in before[0].items())
    assert _integrator_keys() == before[1]  # no compiled integrator runs model.py
    monkeypatch.undo()
    _edit(monkeypatch, COMPILED_ALIGNMENT)
    after = _log_keys()
    assert all(after[k][0] != v[0] for k, v in before[0].items() if k[0] != "optimal")
    integrators = _integrator_keys()
    assert all(integrators[k] != v for k, v in before[1].items())


def test_an_edited_user_helper_stales_that_users_results(tmp_path, monkeypatch):
    """A user control's key follows the helper its module imports, and through a
    package's ``__init__`` only where names are taken from it."""
    pkg = tmp_path / "userpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from .gains import gain\nimport json\n\n"
                                     "SCALE = 2.0\n")
    (pkg / "gains.py").write_text("def gain():\n    return 1.0\n")
    (pkg / "unused.py").write_text("X = 1\n")
    (tmp_path / "userctl.py").write_text("from userpkg import gain\n\n\n"
                                         "def hook():\n    return gain()\n")
    (tmp_path / "userscale.py").write_text("from userpkg import SCALE, unused\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert set(keys.module_closure(["userctl"])) == {"userctl", "userpkg.gains"}
    assert set(keys.module_closure(["userscale"])) == {
        "userscale", "userpkg", "userpkg.gains", "userpkg.unused"}
    base = keys.code_key("userctl")
    _edit(monkeypatch, ("userpkg.gains", "return 1.0", "return 5.0"))
    assert keys.code_key("userctl") != base
    monkeypatch.undo()
    monkeypatch.syspath_prepend(str(tmp_path))
    _edit(monkeypatch, ("userpkg", "SCALE = 2.0", "SCALE = 3.0"))
    assert keys.code_key("userctl") == base   # gain is re-exported, SCALE not taken


def _arrays(path):
    if logs.read_index(str(path)).metadata["provenance"]["format"] == logs.SWEEP_FORMAT:
        return logs.load_sweep(str(path))
    log = logs.load_run(str(path))
    out = {f: getattr(log, f) for f in ("t", "x", "v", "X", "V", "vbar", "x_final",
                                        "v_final", "cost")}
    out["params"] = {k: v for k, v in log.params.items() if k != "file_key"}
    return out


def _same(a, b) -> bool:
    """Equal bit for bit: arrays, frames, dicts and tuples of them."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.tobytes() == b.tobytes()
    return a.equals(b) if hasattr(a, "equals") else a == b


def test_a_log_writer_edit_re_encodes_every_log_without_simulating(
        quick_copy, monkeypatch, capsys):
    root = quick_copy("reencode")
    monkeypatch.setenv("REPLICATION_ROOT", str(root))
    paths = [p for name in experiments.EXPERIMENTS for p in experiments.EXPERIMENTS[name]
             .paths(quick=True)]
    held = {p: _arrays(p) for p in paths}
    _edit(monkeypatch, WRITER_FORMAT)

    def no_simulation(*args, **kwargs):
        raise AssertionError("a simulation ran")

    monkeypatch.setattr(compiled, "run_batch", no_simulation)
    for exp in experiments.EXPERIMENTS.values():
        if hasattr(exp.module, "log_meta"):  # every recomputation writes with it
            monkeypatch.setattr(exp.module, "log_meta", no_simulation)
    capsys.readouterr()
    assert cli.main(["data", "--quick"]) == 0
    err = capsys.readouterr().err
    for p in paths:
        assert f"re-encoded {p} (writer changed, numbers current)" in err, p
        assert _same(held[p], _arrays(p)), p
    assert "recomputing" not in err
    assert all(experiments.stale(name, quick=True) == [] for name in experiments.EXPERIMENTS)


def test_a_log_that_no_longer_loads_is_recomputed(quick_copy, monkeypatch, capsys):
    root = quick_copy("reencode-fails")
    monkeypatch.setenv("REPLICATION_ROOT", str(root))
    paths = experiments.EXPERIMENTS["local"].paths(quick=True)
    held = {p: _arrays(p) for p in paths}
    _edit(monkeypatch, WRITER_FORMAT)

    def unreadable(path, update):
        raise logs.LogError(f"{path}: a layout this writer no longer reads")

    monkeypatch.setattr(logs, "reencode", unreadable)
    capsys.readouterr()
    assert cli.main(["run", "local", "--quick"]) == 0
    err = capsys.readouterr().err
    assert "re-encoded" not in err
    assert f"[local] recomputing {len(paths)} log(s)" in err
    assert experiments.stale("local", quick=True) == []
    for p in paths:  # recomputed: the same numbers again
        assert _same(held[p], _arrays(p)), p
