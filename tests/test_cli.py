"""Issue 11, items 5-8, 10, 11 and 13: the command line under bad input and faults.

Every failure is one line on stderr and exit code 2, found before any run is
computed; options that do not apply are refused; ``sweep --help`` documents
every option and its default.
"""
import errno
import os

import pytest

from replication import cli, paths, sweep

SMALL = ["--N", "4", "--X0", "0.1,0.5", "--V0", "0.1", "--per-point", "2", "--t-end", "20"]


@pytest.fixture
def no_compute(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("a run was computed before the input was checked")
    monkeypatch.setattr(sweep, "run_points", boom)


def _fails_with_one_line(capsys, argv, *words):
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def test_out_is_an_existing_directory(tmp_path, capsys, no_compute):
    _fails_with_one_line(capsys, ["sweep", *SMALL, "--out", str(tmp_path)], "--out",
                         "directory")


def test_out_is_empty(capsys, no_compute):
    _fails_with_one_line(capsys, ["sweep", *SMALL, "--out", ""], "--out")


def test_out_in_a_folder_that_is_a_file(tmp_path, capsys, no_compute):
    f = tmp_path / "file"
    f.write_text("")
    _fails_with_one_line(capsys, ["sweep", *SMALL, "--out", str(f / "s.mcap")], "--out",
                         "not a folder")


def test_out_in_a_missing_folder(tmp_path, capsys, no_compute):
    _fails_with_one_line(capsys, ["sweep", *SMALL, "--out", str(tmp_path / "no" / "s.mcap")],
                         "--out", "does not exist")


def test_out_in_a_read_only_folder(tmp_path, capsys, monkeypatch, no_compute):
    # tests may run as root, where chmod does not stop writes: fail the probe the way a
    # read-only file system does
    def read_only(folder):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(folder))
    monkeypatch.setattr(paths, "_probe", read_only)
    _fails_with_one_line(capsys, ["sweep", *SMALL, "--out", str(tmp_path / "s.mcap")],
                         "--out", "Read-only file system")
    assert not os.listdir(tmp_path)  # not even a checkpoint folder


def test_write_failure_after_computing_is_one_line_and_resumable(tmp_path, capsys,
                                                                 monkeypatch):
    from replication import logs
    real = logs.container.write_mcap

    def disk_full(path, fill):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
    monkeypatch.setattr(logs.container, "write_mcap", disk_full)
    out = tmp_path / "s.mcap"
    line = _fails_with_one_line(capsys, ["sweep", *SMALL, "--out", str(out)],
                                "No space left on device", "resume")
    assert str(out) in line
    monkeypatch.setattr(logs.container, "write_mcap", real)
    calls = []
    real_points = sweep.run_points
    monkeypatch.setattr(sweep, "run_points",
                        lambda s, p: calls.append(p) or real_points(s, p))
    assert cli.main(["sweep", *SMALL, "--out", str(out)]) == 0
    assert calls == [] and os.listdir(tmp_path) == ["s.mcap"]


def test_blow_up_is_one_line(tmp_path, capsys):
    _fails_with_one_line(capsys, ["sweep", "--control", "perturbed", "--alpha", "100",
                                  "--beta", "0", "--N", "5",
                                  "--X0", "0.1", "--V0", "0.1", "--per-point", "2", "--dt",
                                  "0.5", "--t-end", "50", "--no-early-stop",
                                  "--out", str(tmp_path / "s.mcap")],
                         "non-finite")


def test_dask_scheduler_without_workers_is_one_line(tmp_path, capsys, monkeypatch):
    distributed = pytest.importorskip("distributed")
    real = sweep.run_sweep
    monkeypatch.setattr(sweep, "run_sweep", lambda *a, **k: real(*a, **{**k, "dask_timeout": 1}))
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as c:
        _fails_with_one_line(capsys, ["sweep", *SMALL, "--dask", c.scheduler_address,
                                      "--out", str(tmp_path / "s.mcap")], "no workers")


def test_absurd_grid_is_refused_with_the_run_count(tmp_path, capsys, no_compute):
    line = _fails_with_one_line(capsys, ["sweep", "--V0", "0:1:1000000000",
                                         "--out", str(tmp_path / "s.mcap")], "runs")
    assert f"{20 * 10**9 * 20:,}" in line  # X0 20 x V0 1e9 x 20 per point


@pytest.mark.parametrize("opt, value, name", [("--dt", "1e-300", "dt"),
                                              ("--t-end", "1e12", "t_end"),
                                              ("--dt", "nan", "dt"), ("--N", "1", "N")])
def test_absurd_time_parameters_name_the_parameter(tmp_path, capsys, no_compute, opt, value,
                                                   name):
    _fails_with_one_line(capsys, ["sweep", *SMALL, opt, value,
                                  "--out", str(tmp_path / "s.mcap")], name)


@pytest.mark.parametrize("argv, word", [
    (["sweep", "--control", "none", "--gamma", "-5"], "--gamma"),
    (["sweep", "--control", "total", "--R", "2"], "--R"),
    (["sweep", "--control", "local", "--q", "0.5"], "--q"),
    (["sweep", "--control", "leader", "--alpha", "1"], "--alpha"),
    (["run", "leader", "--dask", "tcp://127.0.0.1:9"], "--dask"),
])
def test_options_that_do_not_apply_are_refused(tmp_path, capsys, no_compute, argv, word):
    out = ["--out", str(tmp_path / "s.mcap")] if argv[0] == "sweep" else []
    _fails_with_one_line(capsys, argv + out, word, "does not apply")


def test_no_empty_partial_folder_is_left_beside_the_output(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["sweep", *SMALL, "--out", "s.mcap"]) == 0
    assert os.listdir(tmp_path) == ["s.mcap"]


def test_sweep_help_documents_every_option_and_its_default(capsys):
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if hasattr(a, "choices") and a.choices
               and "sweep" in a.choices).choices["sweep"]
    text = " ".join(sub.format_help().split())
    for action in sub._actions:
        if not action.option_strings or action.dest == "help":
            continue
        assert action.help, action.option_strings
        if action.default not in (None, False):
            assert f"(default: {action.default})" in text, action.option_strings
    for control_option in ("--gamma", "--R", "--q", "--alpha", "--beta", "--eps"):
        assert control_option in text and "only for --control" in text


def test_inspect_says_what_a_foreign_mcap_file_is(tmp_path, capsys):
    from mcap.writer import Writer
    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start(library="someone else")
        ch = w.register_channel("/chatter", "json", w.register_schema("s", "jsonschema", b"{}"))
        w.add_message(ch, log_time=0, publish_time=0, data=b"{}")
        w.finish()
    assert cli.main(["inspect", str(other), "--validate"]) == 0
    out = capsys.readouterr().out
    assert "not a replication log" in out and "someone else" in out
    assert out.strip().splitlines()[-1] != "OK"


def _interrupt(*a, **k):
    raise KeyboardInterrupt


@pytest.mark.parametrize("argv, where, resumes", [
    (["inspect", "LOG"], "replication.engine.logs.read_index", False),
    (["inspect", "--validate", "LOG"], "replication.engine.logs.validate", False),
    (["verify", "leader"], "replication.paper.experiments.verify.verify", False),
    (["animate", "LOG", "--out", "OUT"], "replication.paper.animate.animate", False),
    (["sweep", *SMALL, "--out", "OUT"], "replication.engine.sweep.run_sweep", True),
    (["figures"], "replication.paper.experiments.ensure", True),
    (["run", "leader"], "replication.paper.experiments.ensure", True),
])
def test_ctrl_c_offers_to_resume_only_what_keeps_finished_work(tmp_path, capsys, monkeypatch,
                                                              argv, where, resumes):
    """Issue 21.5: inspect, verify and animate write nothing a rerun could pick up, so
    their interrupt line does not say "rerun the same command to resume"."""
    monkeypatch.setenv("REPLICATION_ROOT", str(tmp_path))
    monkeypatch.setattr("replication.paper.cli._say_stale", lambda *a, **k: None)
    monkeypatch.setattr(where, _interrupt)
    subs = {"LOG": str(tmp_path / "run.mcap"), "OUT": str(tmp_path / "out.gif" if
                                                          argv[0] == "animate" else
                                                          tmp_path / "s.mcap")}
    (tmp_path / "run.mcap").write_bytes(b"")
    code = cli.main([subs.get(a, a) for a in argv])
    err = capsys.readouterr().err
    assert code == 130 and len(err.strip().splitlines()) == 1, err
    assert f"{argv[0]}: interrupted" in err
    assert ("rerun the same command to resume" in err) == resumes, err


def test_figures_help_names_every_figure(capsys):
    from replication import figures
    assert cli.main(["figures", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    first, last = min(figures.NUMBERS), max(figures.NUMBERS)
    assert f"figures {first}-{last}" in text, text
