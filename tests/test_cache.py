"""Issue 21.5: with no writable cache folder the package runs uncached and says so once;
issue 22.2: the cache folder is defined once, in the package (``make clean-cache`` asks it).

Tests may run as root, which writes into any folder whatever its mode, so "cannot be
written" is made real in two ways that hold for every user: ``REPLICATION_CACHE_DIR``
below a regular file (no folder can be created there), and, in the child process only,
numba's check of its cache folders failing the way it does on a read-only file system
(outside the folders listed in ``WRITABLE``).  Nothing outside the test's folder is
touched.
"""
import os
import subprocess
import sys
import textwrap

from replication import cli

# numba's cache folders are read-only, except below the folders in $WRITABLE
PRELUDE = textwrap.dedent("""
    import os, sys
    from numba.core import caching

    def ensure_cache_path(self):
        path = os.path.abspath(self.get_cache_path())
        if not any(path.startswith(w) for w in os.environ["WRITABLE"].split(os.pathsep) if w):
            raise PermissionError(30, "Read-only file system", path)
        return real(self)

    real = caching._CacheLocator.ensure_cache_path
    caching._CacheLocator.ensure_cache_path = ensure_cache_path
""")


def _run(tmp_path, code, *, cache_dir, writable=()):
    env = dict(os.environ, REPLICATION_CACHE_DIR=str(cache_dir),
               WRITABLE=os.pathsep.join(str(w) for w in writable))
    env.pop("NUMBA_CACHE_DIR", None)
    return subprocess.run([sys.executable, "-c", PRELUDE + textwrap.dedent(code)],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)


def _unwritable(tmp_path):
    (tmp_path / "a-file").write_text("")
    return tmp_path / "a-file" / "cache"


def test_version_works_with_no_writable_cache(tmp_path):
    """Was numba's RuntimeError ("cannot cache function ...") on ``import replication``."""
    done = _run(tmp_path, """
        sys.argv = ["replication", "--version"]
        from replication.paper.cli import main
        raise SystemExit(main())
    """, cache_dir=_unwritable(tmp_path))
    assert done.returncode == 0 and done.stdout.startswith("replication "), done.stderr
    assert done.stderr == ""          # nothing compiled yet: nothing to warn about


def test_a_sweep_runs_uncached_and_warns_once_in_one_line(tmp_path):
    out = tmp_path / "s.mcap"
    done = _run(tmp_path, f"""
        sys.argv = ["replication", "sweep", "--control", "total", "--N", "3", "--X0", "0.1",
                    "--V0", "0.1,0.2", "--per-point", "2", "--t-end", "1", "--no-early-stop",
                    "--out", {str(out)!r}]
        from replication.paper.cli import main
        raise SystemExit(main())
    """, cache_dir=_unwritable(tmp_path))
    assert done.returncode == 0, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "warning: no writable cache folder" in lines[0], done.stderr
    assert "a-file" in lines[0] and "REPLICATION_CACHE_DIR" in lines[0]
    assert out.exists() and sorted(os.listdir(tmp_path)) == ["a-file", "s.mcap"]


def test_a_read_only_install_caches_in_the_cache_folder(tmp_path):
    """The package's own folder cannot take numba's cache: it goes to <folder>/numba,
    with no warning."""
    folder = tmp_path / "cache"
    done = _run(tmp_path, """
        import warnings
        import numpy as np
        warnings.simplefilter("error")
        from replication.engine import cache, controls
        assert cache.NUMBA_CACHES
        print(controls._mean_velocity(np.array([[1.0, 3.0]]), 0))
    """, cache_dir=folder, writable=[folder])
    assert done.returncode == 0 and done.stdout.split() == ["2.0"], done.stderr
    indexes = [f for _, _, fs in os.walk(folder / "numba") for f in fs if f.endswith(".nbi")]
    assert any(f.startswith("controls._mean_velocity") for f in indexes), indexes


def test_cache_path_is_the_folder_the_package_uses(tmp_path, monkeypatch, capsys):
    from replication.engine import cache
    monkeypatch.setenv("REPLICATION_CACHE_DIR", str(tmp_path / "mine"))
    assert cli.main(["cache", "--path"]) == 0
    assert capsys.readouterr().out == f"{tmp_path / 'mine'}\n"
    monkeypatch.delenv("REPLICATION_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.folder() == tmp_path / "xdg" / "replication" / "rk4"
    assert cli.main(["cache", "--path"]) == 0
    assert capsys.readouterr().out == f"{tmp_path / 'xdg' / 'replication' / 'rk4'}\n"
    assert not (tmp_path / "xdg").exists()      # asking creates nothing
