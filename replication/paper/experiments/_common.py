"""Shared machinery of the experiments: config hashing and log reuse.

Compute once, plot many: every log an experiment writes carries, in its
metadata, two keys (:mod:`replication.engine.keys`):

* ``config_hash``, the *numbers key* of the experiment's inputs
  (:func:`~replication.engine.keys.numbers_key`): its frozen config and the
  code that computes its numbers, found from the module defining the config's
  class (the experiment's runner, and through what it imports the engine and
  the bounds it uses; not the log writer);
* ``file_key``, which adds the code that writes the file
  (:func:`~replication.engine.keys.file_key`).

``up_to_date`` reuses the recorded logs only while all of them carry both
current keys.  :func:`reencode` rewrites, from its recorded arrays and with no
simulation, a log whose numbers are current but whose writer changed; a log
that no longer loads is left to be recomputed.  A code change that can alter
the numbers makes the logs stale, while a comment or docstring edit does not.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from ...engine import keys, logs


def describe(obj):
    """JSON-able description of a config value (controls and kernels describe themselves)."""
    if hasattr(obj, "describe"):
        return obj.describe()
    if dataclasses.is_dataclass(obj):
        return {f.name: describe(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [describe(a) for a in obj]
    if isinstance(obj, dict):
        return {str(k): describe(v) for k, v in obj.items()}
    return obj


def code_version(config) -> str:
    """:func:`~replication.engine.keys.code_key` of the config's module and the code it takes, transitively."""
    return keys.code_key(type(config))


def config_hash(config) -> str:
    """The numbers key of an experiment's logs: its config and the code that computes."""
    return keys.numbers_key(describe(config), type(config))


def file_key(config) -> str:
    """The file key of an experiment's logs: the numbers key and the log writer's code."""
    return keys.file_key(config_hash(config))


def _recorded(path: Path, name: str):
    try:
        info = logs.read_index(str(path))
        return json.loads(info.metadata["params"][name])
    except (logs.LogError, KeyError, ValueError, OSError):
        return None


def recorded_hash(path: Path):
    """The numbers key stored in a log, or None if the file is missing or unreadable."""
    return _recorded(path, "config_hash")


def current(path: Path, config) -> bool:
    """Whether the log at ``path`` carries the current numbers key and file key."""
    return (recorded_hash(path) == config_hash(config)
            and _recorded(path, "file_key") == file_key(config))


def up_to_date(paths, config) -> bool:
    return all(current(p, config) for p in paths)


def require_current(path: Path, config, reader: str) -> Path:
    """``path``, a log of experiment ``config.name`` that experiment ``reader`` reads;
    FileNotFoundError naming the command that records it if it is missing or not
    current for ``config``."""
    if not up_to_date([path], config):
        raise FileNotFoundError(f"{reader} reads {Path(path).name}, which is missing or not "
                                f"current for experiment {config.name!r}: record it first "
                                f"(`replication run {config.name}`)")
    return path


def reencode(paths, config) -> list[Path]:
    """Rewrite, with the current writer and from their recorded arrays, the logs among
    ``paths`` whose numbers key is current and file key is not; the logs rewritten.
    A log that does not load is left as it is (:func:`up_to_date` then says stale)."""
    want, done = file_key(config), []
    for p in paths:
        if recorded_hash(p) != config_hash(config) or _recorded(p, "file_key") == want:
            continue
        try:
            logs.reencode(str(p), {"file_key": want})
        except (logs.LogError, OSError, ValueError):
            continue
        done.append(Path(p))
    return done


def log_meta(config) -> dict:
    """What every log of an experiment records about its inputs (see the module docstring)."""
    return {"config_hash": config_hash(config), "file_key": file_key(config),
            "experiment_code": code_version(config)}
