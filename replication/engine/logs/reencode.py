"""Re-encoding: a log written again by the current writer from its recorded arrays.

When only the code that writes logs changed (the file key, not the numbers key,
:mod:`replication.engine.keys`), a log is rewritten from what it holds instead of
recomputed: same parameters, same numbers bit for bit, the current layout.
"""
from __future__ import annotations

from .container import RUN_FORMAT, SWEEP_FORMAT, _fail, validate
from .runs import load_run_from, write_arrays
from .sweeps import load_sweep_from, write_sweep


def reencode(path, update: dict) -> str:
    """Load the log at ``path`` (whole-file validation) and write it again, atomically,
    with the writer's meta updated by ``update``.  Returns ``path``.  Raises
    :class:`~replication.engine.logs.LogError` if it does not load."""
    info = validate(path)
    fmt = info.metadata["provenance"].get("format")
    if fmt == SWEEP_FORMAT:
        frame = load_sweep_from(info)
        meta = {**frame.attrs["params"], **update}
        frame.attrs = {}
        return write_sweep(path, frame, meta=meta)
    if fmt == RUN_FORMAT:
        log = load_run_from(info)
        run = {k: v for k, v in log.params.items() if k not in log.meta}
        return write_arrays(path, log, run, meta={**log.meta, **update})
    _fail(path, f"unknown log format {fmt!r}")
