"""Issue 15, items 3 and 6: outputs never replace what is not ours, and temporary files
of killed writers are removed on the next write.  Issue 21.5: an input that is a FIFO is
refused before it is opened (opening it would wait forever for a writer), and a write
into a missing folder names the folder.  Special files are FIFOs and links in a
temporary folder, never real system files."""
import os
import subprocess
import sys

import numpy as np
import pytest

from replication import cli, simulate
from replication.engine import files, logs, sweep

SMALL = ["--N", "3", "--X0", "0.1", "--V0", "0.1", "--per-point", "1", "--t-end", "1"]


@pytest.fixture
def no_compute(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("a run was computed before the output was checked")
    monkeypatch.setattr(sweep, "run_points", boom)


def test_fifo_output_is_refused_before_computing(tmp_path, capsys, no_compute):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    code = cli.main(["sweep", *SMALL, "--out", str(fifo)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "FIFO" in err and "--out" in err
    assert fifo.is_fifo()


def test_link_to_a_fifo_is_refused_and_kept(tmp_path, capsys, no_compute):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    link = tmp_path / "out.mcap"
    link.symlink_to(fifo)
    assert cli.main(["sweep", *SMALL, "--out", str(link)]) == 2
    assert "FIFO" in capsys.readouterr().err
    assert link.is_symlink() and fifo.is_fifo()


def test_python_api_refuses_a_fifo(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    res = simulate(np.zeros((2, 1)) + [[0.0], [1.0]], np.zeros((2, 1)), t_end=0.1, dt=0.05)
    with pytest.raises(ValueError, match="FIFO"):
        logs.write_run(str(fifo), res)
    assert fifo.is_fifo()


def test_symlink_is_followed_and_kept(tmp_path, capsys):
    real = tmp_path / "store" / "run.mcap"
    real.parent.mkdir()
    real.write_bytes(b"old")
    link = tmp_path / "latest.mcap"
    link.symlink_to(real)
    assert cli.main(["sweep", *SMALL, "--out", str(link)]) == 0, capsys.readouterr().err
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert len(logs.load_sweep(str(real))) == 1      # the target was replaced, whole
    assert sorted(os.listdir(real.parent)) == ["run.mcap"]   # no temporary file left


def test_folder_target_is_refused(tmp_path):
    with pytest.raises(ValueError, match="folder"):
        files.atomic_write(tmp_path, lambda f: f.write(b"x"))


def _dead_pid():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_orphans_of_killed_figure_and_log_writers_are_removed(tmp_path):
    dead = _dead_pid()
    target = tmp_path / "figure3.png"
    old_style = tmp_path / f".figure3.png.partial-{dead}"      # figures before this change
    new_style = tmp_path / f"figure3.png.partial-{dead}-7"
    live = tmp_path / f"figure3.png.partial-{os.getpid()}-999"
    other = tmp_path / f"figure4.png.partial-{dead}-1"
    for f in (old_style, new_style, live, other):
        f.write_bytes(b"half")
    files.atomic_write(target, lambda f: f.write(b"png"))
    assert target.read_bytes() == b"png"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["figure3.png", live.name, other.name])


def test_figures_save_goes_through_the_helper(tmp_path, monkeypatch):
    """A killed figure render's temporary file is removed when that figure is saved again."""
    from replication.figures import _style
    monkeypatch.setenv("REPLICATION_ROOT", str(tmp_path))
    out = tmp_path / "figures"
    out.mkdir()
    dead = _dead_pid()
    orphan = out / f".figure1.png.partial-{dead}"
    orphan.write_bytes(b"half")
    fig, _ = _style.new_figure(figsize=(1, 1))
    _style.save(fig, "figure1")
    assert not orphan.exists()
    assert sorted(p.name for p in out.iterdir()) == ["figure1.pdf", "figure1.png"]


def test_make_clean_cache_removes_the_cache_folder(tmp_path):
    from replication.engine.cache import MARKER
    cache = tmp_path / "rk4"
    (cache / "audit").mkdir(parents=True)
    (cache / "rk4_abc.py").write_text("x = 1\n")
    (cache / MARKER).write_text("written by the package with its first file\n")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    # every fallback of the Makefile's CACHE_DIR points into this test's folder too
    env = {k: v for k, v in os.environ.items() if k != "CACHE_DIR"}
    env.update(REPLICATION_CACHE_DIR=str(cache), HOME=str(tmp_path / "home"),
               XDG_CACHE_HOME=str(tmp_path / "xdg"))
    done = subprocess.run(["make", "-s", "-C", root, "clean-cache"], capture_output=True,
                          text=True, env=env, timeout=60)
    assert done.returncode == 0, done.stderr
    assert not cache.exists() and tmp_path.exists()
    assert str(cache) in done.stdout          # its size, printed by du before removal


def test_a_device_is_refused(tmp_path, monkeypatch):
    """A character device (as /dev/null) is never replaced.  No device is created or
    touched: ``os.stat`` reports one for a path in the temporary folder."""
    import stat as st
    fake = tmp_path / "null"
    real_stat = os.stat

    def stat(path, *a, **k):
        if os.fspath(path) == str(fake):
            return os.stat_result((st.S_IFCHR | 0o666,) + tuple(real_stat(tmp_path))[1:])
        return real_stat(path, *a, **k)
    monkeypatch.setattr(files.os, "stat", stat)
    with pytest.raises(ValueError, match="is a device; only regular files are written"):
        files.atomic_write(fake, lambda f: f.write(b"x"))
    assert os.listdir(tmp_path) == []          # nothing written beside it either


# --------------------------------------------------------------------------- inputs

def test_load_run_refuses_a_fifo_without_opening_it(fifo):
    with pytest.raises(logs.LogError, match="is a FIFO, not a log file"):
        logs.load_run(fifo.path)
    assert not fifo.blocked


@pytest.mark.parametrize("argv", [["inspect"], ["inspect", "--validate"],
                                  ["animate", "--out", "OUT"]])
def test_commands_refuse_a_fifo_input_in_one_line(fifo, tmp_path, capsys, argv):
    argv = [str(tmp_path / "a.gif") if a == "OUT" else a for a in argv]
    code = cli.main([argv[0], str(fifo.path), *argv[1:]])
    err = capsys.readouterr().err
    assert not fifo.blocked, "the command opened the FIFO and waited for a writer"
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert str(fifo.path) in err and "FIFO" in err, err
    assert sorted(os.listdir(tmp_path)) == ["pipe.mcap"]


def test_open_regular_follows_links_and_refuses_a_link_to_a_fifo(fifo, tmp_path):
    real = tmp_path / "real.mcap"
    real.write_bytes(b"abc")
    (tmp_path / "to-real").symlink_to(real)
    (tmp_path / "to-fifo").symlink_to(fifo.path)
    with files.open_regular(tmp_path / "to-real") as f:
        assert f.read() == b"abc"
    with pytest.raises(files.NotRegularFile, match="is a FIFO") as e:
        files.open_regular(tmp_path / "to-fifo")
    assert e.value.kind == "a FIFO" and not fifo.blocked
    with pytest.raises(files.NotRegularFile, match="is a folder"):
        files.open_regular(tmp_path)


def test_write_run_into_a_missing_folder_names_the_folder(tmp_path):
    res = simulate(np.zeros((2, 1)) + [[0.0], [1.0]], np.zeros((2, 1)), t_end=0.1, dt=0.05)
    target = tmp_path / "missing" / "run.mcap"
    with pytest.raises(ValueError) as e:
        logs.write_run(str(target), res)
    assert f"folder {str(target.parent)!r} does not exist" in str(e.value)
    assert "partial" not in str(e.value)      # not the temporary file's name
    assert os.listdir(tmp_path) == []
