"""Lossless, self-describing run and sweep logs in MCAP, readable in Foxglove.

``write_run(path, result)`` stores a :class:`~replication.integrate.Result`;
``load_run(path)`` gives back the same arrays bit for bit.  ``write_sweep`` /
``load_sweep`` do the same for a table of runs (one row per run).

File layout (the README's "Reading the logs" reads them with other tools)
--------------------------------------------------------------------------
Run log, one channel pair per run (``/agents`` + ``/observables`` for a single
run, ``/run/0000/agents`` + ``/run/0000/observables``, ... for a batch), plus the
velocity arrows (``/arrows``, ``/run/0000/arrows``, ...) when every state was kept:

* ``.../agents``: schema ``foxglove.PointCloud`` (protobuf, the embedded schema
  is a ``FileDescriptorSet``), one message per saved step.  ``data`` holds the
  N agents packed as little-endian float64 ``x, y, (z), vx, vy, (vz)``
  (``point_stride = 16 d`` bytes); ``frame_id`` is ``"world"`` and
  ``timestamp`` the simulation time.  For d = 1 only ``x`` and ``vx`` are
  written (lossless); Foxglove's 3D panel needs at least ``x`` and ``y``, so it
  shows d = 1 runs only in the Plot/Raw panels.  When the run kept only
  observables (``store="observables"``) the channel holds a single message,
  the final state at ``t[-1]``, and the ``layout`` metadata says
  ``"states": "final"``.
* ``.../arrows``: schema ``foxglove.SceneUpdate`` (protobuf), one message per saved
  step: one entity ``velocities`` in frame ``world`` with an arrow per agent from
  ``x_i`` along ``v_i``, of length ``|v_i|`` (the displacement in one time unit), for
  Foxglove's 3D panel.  Derived from the states, so the loader checks them but does
  not return them.
* ``.../observables``: schema ``replication.Observables`` (``jsonschema``),
  JSON messages ``{"t": ..., "X": ..., "V": ..., "vbar": [...]}``, one per
  saved step.  Python's float repr is shortest-round-trip, so the numbers are
  exact.

Every message has ``log_time = publish_time = round(t * 1e9)`` ns of
*simulation* time and ``sequence`` = the saved-step index.  The loader orders
by ``sequence`` and takes ``t`` from the JSON (the nanosecond clock is lossy).

Sweep log: channel ``/sweep`` (schema ``replication.SweepRow``, JSON), one
message per row, ``log_time = sequence = row index``.

Metadata records (string maps):

* ``params``: the run parameters (:meth:`~replication.engine.integrate.Result.params`) plus
  the caller's ``meta``, nested dicts flattened to dotted keys (``control.gamma``), every
  value JSON-encoded (``"1.0"``, ``"\\"Total\\""``, ``"null"``).
* ``provenance``: ``package``, ``version``, ``library``, ``mcap`` (writer
  library version), ``format`` and ``config_sha256`` = SHA-256 of the canonical
  JSON (sorted keys, no spaces) of the nested ``params`` dict.  Nothing comes
  from the clock or the host, so equal inputs give byte-identical files.
* ``layout``: what the loader checks the file against (format, runs, steps,
  agents, dim, states, topics, meta keys, ``"cost": true`` when there is a
  ``cost`` record; for sweeps the ordered columns and their dtypes),
  JSON-encoded values.
* ``cost`` (only for a run simulated with ``cost=True``): keys ``V``, ``u2``,
  ``u1``, each the JSON list of the run's cost integrals (one per run,
  ``integrate.Cost``), exact float reprs.

Chunks are zstd-compressed; chunk, data-section and summary CRCs are all
written and all checked on load, along with the summary statistics and the
presence of every step.  A damaged or foreign file raises :class:`LogError`.
Writes go through :func:`replication.engine.files.atomic_write` (temporary
file, fsync, rename): an interrupted write never leaves a file at ``path``, the
next write removes the partial files of writers that were killed, a symbolic
link is kept (its target is replaced) and a device or FIFO is refused.

:data:`FOXGLOVE_LAYOUT` is a Foxglove layout for these topics (a 3D panel on
``/agents`` and ``/arrows``, a Plot of ``log10 X`` and ``log10 V``), shipped with the
package: **Layout > Import from file...** in Foxglove.
"""
from pathlib import Path

from .container import (FileIndex, LogError, OBSERVABLES_SCHEMA, POINTCLOUD_SCHEMA,  # noqa: F401
                        RUN_FORMAT, SCENE_SCHEMA, SWEEP_FORMAT, SWEEP_SCHEMA, config_sha256,
                        read_index, validate)
from .runs import RunLog, load_run, load_run_from, write_run  # noqa: F401
from .sweeps import load_sweep, load_sweep_from, write_sweep  # noqa: F401
from .reencode import reencode  # noqa: F401

#: the Foxglove layout file (JSON) for a single run's topics, installed with the package
FOXGLOVE_LAYOUT: Path = Path(__file__).with_name("foxglove-layout.json")

__all__ = ["LogError", "RunLog", "write_run", "load_run", "write_sweep", "load_sweep", "reencode",
           "validate", "read_index", "config_sha256", "RUN_FORMAT", "SWEEP_FORMAT",
           "FOXGLOVE_LAYOUT"]
