"""The one way the package writes a file: atomically, only over regular files.

:func:`atomic_write` runs ``write(file)`` into ``<target>.partial-<pid>-<thread>``
beside the target, fsyncs it and renames it over the target, so a reader sees
the old file or the whole new one, never a part.  The target is the path with
its symbolic links resolved: a link stays a link and the file it points to is
replaced.  A target that exists and is not a regular file (a device such as
``/dev/null``, a FIFO, a socket, a folder) is refused with ``ValueError`` before
anything is written: renaming over it would replace what is not ours.  So is a
target in a missing folder (the message names the folder, not the temporary file).

Temporary files of writers that were killed (their process is gone) are removed
the next time the same target is written (:func:`remove_orphans`).

Inputs are read the same way round: :func:`open_regular` refuses a FIFO, device,
socket or folder before opening it (opening a FIFO for reading blocks until a
writer comes, so a reader that opened first would hang forever).
"""
from __future__ import annotations

import json
import os
import stat
import threading
from typing import Any, Callable

__all__ = ["atomic_write", "write_json", "check_regular", "open_regular", "NotRegularFile",
           "remove_orphans"]


def _kind(mode: int) -> str:
    """What a path that is not a regular file is, for a message."""
    return ("a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
            else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
            else "a socket" if stat.S_ISSOCK(mode) else "not a regular file")


class NotRegularFile(ValueError):
    """An input path that is a FIFO, device, socket or folder; ``kind`` says which."""

    def __init__(self, path: str, kind: str):
        super().__init__(f"{path!r} is {kind}; only regular files are read (give a file path)")
        self.path, self.kind = path, kind


def open_regular(path):
    """``path`` opened for binary reading, if it is a regular file (symbolic links
    followed); :class:`NotRegularFile` otherwise, before it is opened.  A missing or
    unreadable file raises the ``OSError`` of ``open``."""
    text = os.fspath(path)
    mode = os.stat(text).st_mode
    if not stat.S_ISREG(mode):
        raise NotRegularFile(text, _kind(mode))
    # non-blocking, so that a FIFO swapped in after the check cannot hang the open
    fd = os.open(text, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise NotRegularFile(text, _kind(mode))
        if getattr(os, "O_NONBLOCK", 0):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def check_regular(path, what: str = "output") -> str:
    """The path a write to ``path`` replaces (symbolic links resolved), after checking
    that it is a regular file or does not exist yet; ``ValueError`` naming ``what``."""
    text = os.fspath(path)
    target = os.path.realpath(text)
    try:
        mode = os.stat(target).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return target  # a new file (a missing folder is the caller's to report)
    except OSError as e:
        raise ValueError(f"{what} {text!r}: cannot inspect it ({e.strerror or e})") from None
    if not stat.S_ISREG(mode):
        kind = _kind(mode)
        shown = text if target == os.path.abspath(text) else f"{text} -> {target}"
        raise ValueError(f"{what} {shown!r} is {kind}; only regular files are written "
                         f"(give a file path)")
    return target


def _owner_pid(entry: str, prefix: str):
    try:
        return int(entry[len(prefix):].split("-")[0])
    except ValueError:
        return None


def remove_orphans(path) -> None:
    """Delete the temporary files of ``path`` (``name.partial-<pid>-*``, and the hidden
    ``.name.partial-<pid>`` of older figure writers) whose process no longer exists; a
    live writer's file is left alone."""
    folder, name = os.path.split(os.path.abspath(os.fspath(path)))
    try:
        entries = os.listdir(folder)
    except OSError:
        return
    for prefix in (name + ".partial-", "." + name + ".partial-"):
        for entry in entries:
            if not entry.startswith(prefix):
                continue
            pid = _owner_pid(entry, prefix)
            if pid is None:
                continue  # not one of ours
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                try:
                    os.unlink(os.path.join(folder, entry))
                except OSError:
                    pass
            except OSError:
                pass  # the process exists (owned by someone else)


def atomic_write(path, write: Callable[[Any], None], mode: str = "wb", *,
                 what: str = "output") -> str:
    """Run ``write(file)`` into a temporary file beside ``path``'s target, fsync and
    rename it over the target (module docstring); returns ``path``.  Removes the
    temporary file on any failure, and those of killed writers of the same target."""
    path = os.fspath(path)
    target = check_regular(path, what)
    folder = os.path.dirname(target)
    if not os.path.isdir(folder):
        # said here, or open() would name the temporary file, which the caller never gave
        raise ValueError(f"{what} {path!r}: folder {folder!r} does not exist (create it "
                         f"first, or give a path in an existing folder)")
    remove_orphans(target)
    tmp = f"{target}.partial-{os.getpid()}-{threading.get_ident()}"
    try:
        with open(tmp, mode) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    try:  # make the rename durable; not possible everywhere (e.g. Windows)
        fd = os.open(os.path.dirname(target), os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass
    return path


def write_json(path, obj) -> str:
    """:func:`atomic_write` of ``obj`` as JSON."""
    return atomic_write(path, lambda f: json.dump(obj, f), mode="w")
