"""Where compiled code is kept between processes, and what happens when nothing can be written.

One folder, :func:`folder`: ``REPLICATION_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/replication/rk4`` (``~/.cache/replication/rk4``).  It holds the
generated integrator modules of ``compiled.py`` with their numba cache, and the passing
guarantee audits of ``audit.py``; ``make clean-cache`` removes it.  The folder is
defined only here: ``make clean-cache`` runs this file as a script (``python3
replication/engine/cache.py`` prints it, with nothing installed), and
``replication cache --path`` prints the same.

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
import tempfile
import warnings
from pathlib import Path
from typing import Optional

__all__ = ["folder", "writable", "NUMBA_CACHES", "CacheWarning", "warn_uncached"]


class CacheWarning(UserWarning):
    """Compiled code cannot be cached (no writable folder): it is compiled in every process."""


def folder() -> Path:
    """The cache folder the environment names (it may not exist yet)."""
    root = os.environ.get("REPLICATION_CACHE_DIR")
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
    except OSError as e:
        return f"{path}: {e.strerror or e}"
    return None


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


if __name__ == "__main__":  # make clean-cache: the folder, without numba or the package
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
