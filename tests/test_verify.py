"""Issue 11, item 0: ``verify`` recomputes a seeded sample of every recorded log and
compares it with data/ (bytes where they must be equal, labels always, numbers within
the stated tolerance), prints a table and exits non-zero on a mismatch."""
import dataclasses

import pytest

from replication.engine import keys
from replication import cli, controls, logs, simulate
from replication import experiments
from replication.experiments import leader, regions, trajectories, verify
from replication.initial import initial_conditions


@pytest.fixture(scope="module")
def quick_root(quick_copy):
    return quick_copy("verify")


@pytest.fixture
def in_root(quick_root, monkeypatch):
    monkeypatch.setenv("REPLICATION_ROOT", str(quick_root))
    return quick_root / "data" / "quick"


def _table(capsys, *argv):
    code = cli.main(["verify", "--quick", *argv])
    return code, capsys.readouterr().out


def test_current_quick_data_verify_and_every_log_is_listed(in_root, capsys):
    code, out = _table(capsys)
    assert code == 0, out
    for name, exp in experiments.EXPERIMENTS.items():
        for p in exp.module.paths(exp.quick, in_root):
            line = next(l for l in out.splitlines() if l.startswith(f"{name}: {p.name} "))
            assert " identical" in line, line


def test_a_flipped_label_is_a_mismatch(in_root, capsys):
    cfg = regions.MANY_QUICK
    form, R, spec = cfg.panels()[1]
    path = regions.panel_path(cfg, in_root, form, R)
    original = path.read_bytes()
    try:
        frame = logs.load_sweep(str(path))
        frame.loc[5, "consensus"] = not frame.loc[5, "consensus"]
        logs.write_sweep(str(path), frame, meta=frame.attrs["params"])
        code, out = _table(capsys, "regions20", "--sample", "1000")
        assert code == 1
        line = next(l for l in out.splitlines() if path.name in l)
        assert "MISMATCH" in line and "consensus" in line
        assert sum("MISMATCH" in l for l in out.splitlines()) == 1
    finally:
        path.write_bytes(original)


def test_missing_and_stale_logs_are_reported(in_root, capsys, monkeypatch):
    path = in_root / "local-R1.mcap"
    original = path.read_bytes()
    path.unlink()
    try:
        code, out = _table(capsys, "local")
        assert code == 1 and "missing" in next(l for l in out.splitlines() if path.name in l)
    finally:
        path.write_bytes(original)
    monkeypatch.setattr(keys, "versions", lambda: {"numpy": "0.0-other"})
    code, out = _table(capsys, "local", "regions2")
    assert code == 1
    assert all(" stale " in l for l in out.splitlines()[1:-1]), out


def test_experiments_added_later_are_covered_by_the_generic_check(in_root, capsys,
                                                                 monkeypatch):
    cfg = dataclasses.replace(leader.QUICK, name="extra", N=5)
    monkeypatch.setitem(experiments.EXPERIMENTS, "extra",
                        experiments.Experiment("extra", trajectories, cfg, cfg))
    experiments.ensure("extra", quick=True)
    code, out = _table(capsys, "extra")
    assert code == 0, out
    assert sum(l.startswith("extra: extra-") and " identical" in l
               for l in out.splitlines()) == len(cfg.runs)


def _result(control=controls.Total(1.0)):
    x, v = initial_conditions(0, None, 4, 2, 1.0, 1.0)
    return simulate(x, v, control, dt=0.05, t_end=1.0)


def _pair(tmp_path, control, scale):
    res = _result(control=control)
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    logs.write_run(str(a), res)
    xs = res.x * (1 + scale)
    logs.write_run(str(b), dataclasses.replace(res, x=xs, x_final=xs[-1].copy()))
    return a, b


def test_tolerance_and_bytes_classes(tmp_path):
    a, b = _pair(tmp_path, controls.Total(1.0), 1e-14)
    assert verify.compare_files(a, a)[1] == "identical"
    assert verify.compare_files(a, b)[1] == "MISMATCH"  # must be bit-identical
    assert verify.compare_files(a, b, libm="pow")[1] == "close"  # within 1e-9
    a, b = _pair(tmp_path, controls.Total(1.0), 1e-6)
    assert verify.compare_files(a, b, libm="pow")[1] == "MISMATCH"  # beyond the tolerance
    c = tmp_path / "c.mcap"
    logs.write_run(str(c), _result(), meta={"note": "other"})
    check, result, detail = verify.compare_files(a, c)
    assert result == "MISMATCH" and "metadata" in detail and "note" in detail
    assert verify.libm_reason(experiments.EXPERIMENTS["perturbed"].config)
    assert verify.libm_reason(experiments.EXPERIMENTS["leader"].config) is None
    assert verify.libm_reason(experiments.EXPERIMENTS["regions20"].config) is None


@pytest.mark.parametrize("name, column", [("fair", "J"), ("fair", "median_J"),
                                          ("fronts", "V_T")])
def test_ensembles_are_checked_on_seeded_members_and_a_changed_number_is_found(
        in_root, capsys, name, column):
    """``fair`` and ``fronts`` are sampled by member (issue 30: ``make verify`` in budget):
    a number changed on a sampled member (every eligible one at ``--sample 1000``) or in
    a gain search's evaluation is a mismatch of that log alone."""
    exp = experiments.EXPERIMENTS[name]
    paths = exp.module.paths(exp.quick, in_root)
    path = paths[1] if column == "median_J" else paths[0]
    original = path.read_bytes()
    try:
        frame = logs.load_sweep(str(path))
        row = 0 if column == "median_J" else frame.index[frame.member == 0][-1]
        frame.loc[row, column] = frame.loc[row, column] * (1 + 1e-6) + 1e-12
        logs.write_sweep(str(path), frame, meta=frame.attrs["params"])
        code, out = _table(capsys, name, "--sample", "1000")
        assert code == 1
        lines = [l for l in out.splitlines() if l.startswith(f"{name}: ")]
        bad = [l for l in lines if "MISMATCH" in l]
        assert len(bad) == 1 and path.name in bad[0], out
        assert any("identical" in l for l in lines) or len(lines) == 1
    finally:
        path.write_bytes(original)


def test_two_processes_give_the_same_table(in_root):
    """``make verify`` checks two experiments at once; the rows are those of one process,
    in the order asked."""
    names = ["leader", "regions2", "local"]
    one = verify.verify(names, quick=True, sample=1, recorded=in_root, jobs=1)
    two = verify.verify(names, quick=True, sample=1, recorded=in_root, jobs=2)
    assert one == two and [r.log.split(":")[0] for r in two][0] == "leader"
