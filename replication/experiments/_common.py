"""Shared machinery of the experiments: config hashing and log reuse.

Compute once, plot many: every log an experiment writes carries the hash of
the experiment's frozen config in its metadata; ``up_to_date`` reuses the
recorded logs only while all of them carry the current hash.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from .. import logs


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


def config_hash(config) -> str:
    text = json.dumps(describe(config), sort_keys=True, separators=(",", ":"))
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
