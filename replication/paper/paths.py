"""The one place for paths: recorded data, figures and the report.

Defaults are ``data/``, ``figures/`` and ``REPLICATION.md`` at the repository
root; ``REPLICATION_ROOT`` moves all three (the tests use a temporary folder).
Only the paper layer has such folders: the engine writes where it is told.  A package
installed from a wheel has no checkout around it, so :func:`root` refuses (one line,
a ``ValueError``) rather than fill ``site-packages`` with the paper's logs.
"""
from __future__ import annotations

import os
from pathlib import Path

from ..engine.files import check_regular


def root() -> Path:
    """``REPLICATION_ROOT`` if set, else the checkout holding this package, recognised
    by its ``data/`` folder (tracked in git, so every clone has it)."""
    env = os.environ.get("REPLICATION_ROOT")
    if env:
        return Path(env)
    checkout = Path(__file__).resolve().parents[2]
    if not (checkout / "data").is_dir():
        raise ValueError(f"no data/ folder beside the installed package (in {str(checkout)!r}): "
                         f"the paper's data/, figures/ and report live in a checkout of the "
                         f"repository; run from one, or set REPLICATION_ROOT to a folder to "
                         f"hold them")
    return checkout


def data_dir(quick: bool = False) -> Path:
    return root() / "data" / ("quick" if quick else "")


def figures_dir(quick: bool = False) -> Path:
    return root() / "figures" / ("quick" if quick else "")


def report_path(quick: bool = False) -> Path:
    return (root() / "figures" / "quick" / "REPLICATION.md") if quick else root() / "REPLICATION.md"


def checkpoint_dir(quick: bool = False) -> Path:
    """Finished sweep chunks of an interrupted run live here until it completes."""
    return data_dir(quick) / ".partial"


def check_writable(path, what: str = "output") -> Path:
    """Refuse, before any work is done, an output path that cannot be written:
    empty, a directory, a device, FIFO or socket (only regular files are written),
    in a missing folder or in a folder that refuses new files.  A symbolic link is
    judged by its target, which is what gets replaced.  Raises ``ValueError`` naming
    ``what``; returns the path."""
    text = os.fspath(path)
    if not text.strip():
        raise ValueError(f"{what} must be a file path, got {text!r}")
    p = Path(text)
    if p.is_dir():
        raise ValueError(f"{what} {text!r} is a directory; give a file path")
    folder = Path(check_regular(text, what)).parent
    if not folder.exists():
        raise ValueError(f"{what} {text!r}: folder {str(folder)!r} does not exist")
    if not folder.is_dir():
        raise ValueError(f"{what} {text!r}: {str(folder)!r} is not a folder")
    try:
        _probe(folder)
    except OSError as e:
        raise ValueError(f"{what} {text!r}: cannot write in folder {str(folder)!r} "
                         f"({e.strerror or e})") from None
    return p


def _probe(folder: Path) -> None:
    """Create and remove a file in ``folder`` (permissions alone do not tell, e.g. for
    root or on a read-only file system)."""
    import tempfile
    fd, name = tempfile.mkstemp(dir=folder, prefix=".write-probe-")
    os.close(fd)
    os.unlink(name)
