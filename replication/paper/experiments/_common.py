"""Shared machinery of the experiments: config hashing and log reuse.

Compute once, plot many: every log an experiment writes carries, in its
metadata, the reuse key of the experiment's inputs
(:func:`replication.engine.keys.reuse_key`): its frozen config and the content
of all the code that runs from the module defining the config's class (the
experiment's runner, and through its imports the engine and the bounds it
uses).  ``up_to_date`` reuses the recorded logs only while all of them carry
the current key, so a code change that can alter the numbers makes them stale,
while a comment or docstring edit does not.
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
    """:func:`keys.code_key` of the config's module and everything it imports."""
    return keys.code_key(type(config))


def config_hash(config) -> str:
    """The reuse key of an experiment's logs: its config and the code that runs."""
    return keys.reuse_key(describe(config), type(config))


def recorded_hash(path: Path):
    """The config hash stored in a log, or None if the file is missing or unreadable."""
    try:
        info = logs.read_index(str(path))
        return json.loads(info.metadata["params"]["config_hash"])
    except (logs.LogError, KeyError, ValueError, OSError):
        return None


def up_to_date(paths, config) -> bool:
    want = config_hash(config)
    return all(recorded_hash(p) == want for p in paths)


def log_meta(config) -> dict:
    """What every log of an experiment records about its inputs (see the module docstring)."""
    return {"config_hash": config_hash(config), "experiment_code": code_version(config)}
