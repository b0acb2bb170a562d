"""Where compiled code is kept between processes, and what happens when nothing can be written.

One folder, :func:`folder`: ``REPLICATION_CACHE_DIR`` if set and not empty, else
``$XDG_CACHE_HOME/replication/rk4`` (``~/.cache/replication/rk4``).  It holds the
generated integrator modules of ``compiled.py`` with their numba cache, and the passing
guarantee audits of ``audit.py``; ``make clean-cache`` removes it.  The folder is
defined only here: ``make clean-cache`` runs this file as a script (``python3
replication/engine/cache.py --clean``, with nothing installed), ``python3
replication/engine/cache.py`` and ``replication cache --path`` print it.

Removing is guarded (:func:`clean`), since the variable can name any folder
(``REPLICATION_CACHE_DIR=.`` is the working folder): only a folder the package
recognises is removed, one holding its marker file :data:`MARKER` and nothing but the
entries the package writes (``ours``).  The marker is written when the package
first uses a folder that holds nothing else (new, empty, or a cache of an earlier
version), so a folder with other files in it is never marked, and never removed.  A
symbolic link, a regular file or a FIFO at the folder's name is an error.

numba caches the package's own compiled functions beside their source
(``__pycache__``).  Where that folder cannot be written (a read-only install) they are
cached in ``<folder>/numba`` instead.  Where neither can be written, every function is
compiled without a cache (:data:`NUMBA_CACHES` is False; numba would otherwise refuse
to define them, and ``import replication`` would fail, even for ``--version``), the
integrators are built in memory, and :func:`warn_uncached` says so once, when the
first one is built: the package works, it only compiles again in every process.
"""
from __future__ import annotations

import os
import re
import shutil
import stat
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Optional

__all__ = ["folder", "writable", "NUMBA_CACHES", "CacheWarning", "warn_uncached", "clean",
           "CacheFolderError", "MARKER"]

#: the file that marks a folder as this package's cache (``make clean-cache`` needs it)
MARKER = ".replication-cache"
#: the names the package writes in its cache folder: the marker, the generated modules
#: (``compiled.py``) and their temporary files, their bytecode, the audits, numba's cache
#: of the package's functions, and the probe of ``_unwritable``
OURS = re.compile(r"(\.replication-cache|rk4_[0-9a-f]+\.py(\.tmp-\d+)?|__pycache__|audit|numba"
                  r"|\.probe-.*)")


class CacheWarning(UserWarning):
    """Compiled code cannot be cached (no writable folder): it is compiled in every process."""


def folder() -> Path:
    """The cache folder the environment names (it may not exist yet)."""
    root = os.environ.get("REPLICATION_CACHE_DIR") or None   # set but empty: unset
    if root is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                                ".cache")
        root = os.path.join(base, "replication", "rk4")
    return Path(root)


def _unwritable(path: Path) -> Optional[str]:
    """Why files cannot be created in ``path`` (created if missing), or None if they can.
    A file is written and removed: permissions alone do not tell (root, a read-only
    file system)."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=path, prefix=".probe-")
        os.close(fd)
        os.unlink(name)
        if not (path / MARKER).exists() and ours(path):
            (path / MARKER).write_text("the cache folder of the replication package: "
                                       "make clean-cache may remove it\n")
    except OSError as e:
        return f"{path}: {e.strerror or e}"
    return None


class CacheFolderError(ValueError):
    """The cache folder's name is taken by something :func:`clean` must not remove."""


def ours(path: Path) -> bool:
    """Whether every entry of the folder ``path`` is one the package writes there."""
    return all(OURS.fullmatch(name) for name in os.listdir(path))


def clean(path: Optional[Path] = None) -> str:
    """Remove the cache folder ``path`` (default :func:`folder`) if the package
    recognises it (module docstring); returns what was done, in one line.  Raises
    :class:`CacheFolderError` for a folder it does not recognise, a symbolic link, or a
    file (regular, FIFO, ...) at that name; nothing is removed then."""
    path = folder() if path is None else Path(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return f"{path}: no cache folder, nothing to remove"
    if stat.S_ISLNK(mode):
        raise CacheFolderError(f"{path} is a symbolic link, not removed: name the folder "
                               f"itself in REPLICATION_CACHE_DIR")
    if not stat.S_ISDIR(mode):
        kind = "a regular file" if stat.S_ISREG(mode) else \
            "a FIFO" if stat.S_ISFIFO(mode) else "not a folder"
        raise CacheFolderError(f"{path} is {kind}, not a cache folder: not removed")
    names = sorted(os.listdir(path))
    foreign = [n for n in names if not OURS.fullmatch(n)]
    if foreign or MARKER not in names:
        why = (f"it holds files the package does not write ({', '.join(foreign[:3])}"
               f"{', ...' if len(foreign) > 3 else ''})" if foreign else
               f"it has no marker file {MARKER}")
        raise CacheFolderError(f"{path} is not a cache folder of the replication package: "
                               f"{why}; not removed")
    files = [os.path.join(d, f) for d, _, fs in os.walk(path) for f in fs]
    size = sum(os.lstat(f).st_size for f in files)
    shutil.rmtree(path)
    return f"removed {path} ({len(files)} files, {size / 2**20:.1f} MiB)"


def writable() -> Optional[Path]:
    """:func:`folder`, created if needed, if files can be written in it; else None."""
    path = folder()
    return None if _unwritable(path) else path


def _probe(x):
    return x


def _numba_caches() -> bool:
    """Whether numba can cache this package's functions (all in this folder): beside
    their source, or else in ``<folder>/numba`` (numba's ``CACHE_DIR`` is pointed there)."""
    import numba
    from numba import njit
    try:
        njit(cache=True)(_probe)
        return True
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        pass
    here = writable()
    if here is None:
        return False
    numba.config.CACHE_DIR = str(here / "numba")
    try:
        njit(cache=True)(_probe)
        return True
    except RuntimeError:
        return False


if __name__ == "__main__":  # make clean-cache: without numba or the package installed
    if sys.argv[1:] == ["--clean"]:
        try:
            print(clean())
        except (CacheFolderError, OSError) as e:
            print(f"clean-cache: error: {e}", file=sys.stderr)
            raise SystemExit(2)
    else:
        print(folder())
else:
    #: numba caches the package's compiled functions (their ``cache=`` flag)
    NUMBA_CACHES = _numba_caches()
_warned = []


def warn_uncached() -> None:
    """Warn, once per process, when compiled code cannot be cached on disk."""
    if _warned:
        return
    why = _unwritable(folder())
    if why is None and NUMBA_CACHES:
        return
    _warned.append(True)
    where = why or f"numba cannot write beside {Path(__file__).parent} nor in {folder()}"
    warnings.warn(CacheWarning(
        f"no writable cache folder ({where}): running uncached, so every process compiles "
        f"its integrators again (seconds each); set REPLICATION_CACHE_DIR to a writable "
        f"folder"), stacklevel=3)
