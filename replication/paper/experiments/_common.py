"""Shared machinery of the experiments: config hashing and log reuse.

Compute once, plot many: every log an experiment writes carries, in its
metadata, the hash of the experiment's inputs: its frozen config, the numerics
version of the engine (:func:`replication.fingerprint.numerics_version`) and a
fingerprint of the code of the module defining the config's class (the
experiment's runner: how it derives seeds, which runs it makes).
``up_to_date`` reuses the recorded logs only while all of them carry the
current hash, so a code change that can alter the numbers makes them stale,
while a comment or docstring edit does not.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from ...engine import logs
from ...engine.keys import module_fingerprint, numerics_version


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
    """Numerics version of the engine plus the fingerprint of the config's module."""
    return f"{numerics_version()}-{module_fingerprint(type(config).__module__)}"


def config_hash(config) -> str:
    """The reuse key of an experiment's logs: config, engine numerics and runner code."""
    key = {"config": describe(config), "code": code_version(config)}
    text = json.dumps(key, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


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
    return {"config_hash": config_hash(config), "numerics": code_version(config)}
