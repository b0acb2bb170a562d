"""Lossless, self-describing run and sweep logs in MCAP, readable in Foxglove.

``write_run(path, result)`` stores a :class:`~replication.integrate.Result`;
``load_run(path)`` gives back the same arrays bit for bit.  ``write_sweep`` /
``load_sweep`` do the same for a table of runs (one row per run).

File layout (see ``docs/reading_logs.md`` for reading the files elsewhere)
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

* ``params``: the run parameters (:meth:`Result.params`) plus the caller's
  ``meta``, nested dicts flattened to dotted keys (``control.gamma``), every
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
"""
from __future__ import annotations

import hashlib
import io
import json
import math
import os
import struct
import time
import zlib
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional

import numpy as np

from .cost import Cost
from .files import atomic_write

__all__ = ["LogError", "RunLog", "write_run", "load_run", "write_sweep", "load_sweep",
           "validate", "read_index", "bench_load", "RUN_FORMAT", "SWEEP_FORMAT"]

RUN_FORMAT = "replication.run/1"
SWEEP_FORMAT = "replication.sweep/1"
OBSERVABLES_SCHEMA = "replication.Observables"
SWEEP_SCHEMA = "replication.SweepRow"
POINTCLOUD_SCHEMA = "foxglove.PointCloud"
SCENE_SCHEMA = "foxglove.SceneUpdate"
_MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
_FOOTER_LEN = 1 + 8 + 8 + 8 + 4          # opcode, length, summary_start, offset_start, crc
_AXES = ("x", "y", "z")
_MAX_CHUNK = 2**32                      # refuse to decompress chunks larger than this
_MAX_T = 9.2e9                          # round(t * 1e9) must fit an int64 of nanoseconds


class LogError(ValueError):
    """A log file is unreadable: not MCAP, truncated, corrupt, or not the expected layout.

    The message starts with the file path and says what is wrong.
    """


def _fail(path, what: str):
    raise LogError(f"{path}: {what}")


# --------------------------------------------------------------------------- JSON helpers

def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def _canon(obj) -> str:
    """Canonical JSON: sorted keys, no spaces, floats as shortest round-trip repr."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                      default=_json_default)


def _jsonable(obj, what: str):
    """``obj`` as plain JSON values (tuples -> lists, numpy scalars -> Python)."""
    try:
        return json.loads(_canon(obj))
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what} must be JSON-serialisable: {e}") from None


def _flatten(d: dict, prefix: str = "") -> Dict[str, str]:
    out = {}
    for k, v in d.items():
        if not isinstance(k, str) or not k or "." in k:
            raise ValueError(f"metadata keys must be non-empty strings without '.', "
                             f"got {prefix + str(k)!r}")
        if isinstance(v, dict) and v:
            out.update(_flatten(v, prefix + k + "."))
        else:
            out[prefix + k] = _canon(v)
    return out


def _unflatten(flat: Dict[str, str], path, record: str) -> dict:
    out: dict = {}
    for key in sorted(flat):
        try:
            value = json.loads(flat[key])
        except ValueError:
            _fail(path, f"metadata record {record!r}: value of {key!r} is not JSON")
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                _fail(path, f"metadata record {record!r}: conflicting key {key!r}")
        node[parts[-1]] = value
    return out


def _enc_float(x) -> Any:
    """A float for JSON: finite -> itself (exact repr), NaN -> null, +-inf -> strings."""
    x = float(x)
    if math.isfinite(x):
        return x
    if math.isnan(x):
        return None
    return "Infinity" if x > 0 else "-Infinity"


_DEC_SPECIAL = {None: math.nan, "Infinity": math.inf, "-Infinity": -math.inf}


def _dec_float(v) -> float:
    if type(v) is float:
        return v
    if type(v) is int:
        return float(v)
    try:
        return _DEC_SPECIAL[v]
    except (KeyError, TypeError):
        raise ValueError(f"expected a number, got {v!r}") from None


# --------------------------------------------------------------------------- writing

def _version() -> str:
    from . import __version__
    return __version__


def _mcap_version() -> str:
    from mcap import writer as _w
    return _w.__version__


def _atomic_write(path, fill: Callable[[Any], None]) -> str:
    """Run ``fill(mcap_writer)`` into a new MCAP file at ``path`` (atomically)."""
    from mcap.writer import CompressionType, Writer

    def write(f):
        writer = Writer(f, compression=CompressionType.ZSTD, enable_crcs=True,
                        enable_data_crcs=True)
        writer.start(profile="", library=f"replication {_version()}")
        fill(writer)
        writer.finish()

    return atomic_write(path, write)


def _merge_meta(params: dict, meta: Optional[dict]) -> tuple:
    meta = {} if meta is None else meta
    if not isinstance(meta, dict):
        raise ValueError(f"meta must be a dict, got {type(meta).__name__}")
    meta = _jsonable(meta, "meta")
    clash = sorted(set(meta) & set(params))
    if clash:
        raise ValueError(f"meta keys {clash} clash with run parameters of the same name")
    merged = {**params, **meta}
    flat = _flatten(merged)
    return merged, flat, sorted(meta)


def _provenance(merged: dict, fmt: str) -> Dict[str, str]:
    return {"package": "replication", "version": _version(),
            "library": f"replication {_version()}", "mcap": f"mcap-python {_mcap_version()}",
            "format": fmt,
            "config_sha256": hashlib.sha256(_canon(merged).encode()).hexdigest()}


def _layout_record(layout: dict) -> Dict[str, str]:
    return {k: _canon(v) for k, v in sorted(layout.items())}


def _observables_schema(d: int) -> bytes:
    num = {"type": "number"}
    schema = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": OBSERVABLES_SCHEMA,
        "description": "Observables of one saved step of a controlled Cucker-Smale run",
        "type": "object",
        "properties": {
            "t": dict(num, description="simulation time"),
            "X": dict(num, description="position spread X(t)"),
            "V": dict(num, description="velocity spread V(t)"),
            "vbar": {"type": "array", "items": num, "minItems": d, "maxItems": d,
                     "description": "mean velocity"},
        },
        "required": ["t", "X", "V", "vbar"],
        "additionalProperties": False,
    }
    return _canon(schema).encode()


def _pointcloud_schema() -> bytes:
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
    from mcap_protobuf.schema import build_file_descriptor_set
    return build_file_descriptor_set(PointCloud).SerializeToString(deterministic=True)


def _field_names(d: int) -> List[str]:
    return list(_AXES[:d]) + ["v" + a for a in _AXES[:d]]


def _cloud_template(d: int):
    from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
    msg = PointCloud(frame_id="world", point_stride=16 * d)
    msg.pose.orientation.w = 1.0
    msg.pose.position.x = 0.0
    for i, name in enumerate(_field_names(d)):
        msg.fields.append(PackedElementField(name=name, offset=8 * i,
                                             type=PackedElementField.FLOAT64))
    return msg


def _scene_schema() -> bytes:
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from mcap_protobuf.schema import build_file_descriptor_set
    return build_file_descriptor_set(SceneUpdate).SerializeToString(deterministic=True)


def _arrow_topics(batched: bool, B: int) -> List[str]:
    return ["/arrows"] if not batched else [f"/run/{b:04d}/arrows" for b in range(B)]


def _arrow_frames(x, v):
    """Per saved step and agent (T, N): arrow base (3,), orientation quaternion
    ``(x, y, z, w)`` turning +x onto ``v_i`` and length ``|v_i|`` (the displacement in
    one time unit), for ``x``, ``v`` of shape (T, N, d), padded to 3-D."""
    T, N, d = x.shape
    pos = np.zeros((T, N, 3))
    vel = np.zeros((T, N, 3))
    pos[..., :d], vel[..., :d] = x, v
    big = np.abs(vel).max(-1)                 # scaled, so that |v| ~ 1e300 does not overflow
    u = vel / np.where(big > 0, big, 1.0)[..., None]
    norm = np.sqrt((u ** 2).sum(-1))
    with np.errstate(over="ignore"):
        length = big * norm
    u /= np.where(norm > 0, norm, 1.0)[..., None]
    u[big == 0] = (1.0, 0.0, 0.0)
    # the half-way rotation: axis e_x x u, w = 1 + u_x; u = -e_x turns about z
    quat = np.stack([np.zeros_like(length), -u[..., 2], u[..., 1], 1.0 + u[..., 0]], -1)
    back = quat[..., 3] < 1e-12
    quat[back] = (0.0, 0.0, 1.0, 0.0)
    quat /= np.sqrt((quat ** 2).sum(-1))[..., None]
    return pos, quat, length


def _scene_bytes(pos, quat, length, ns: int) -> bytes:
    """One ``foxglove.SceneUpdate`` with an arrow per agent (one saved step)."""
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    msg = SceneUpdate()
    ent = msg.entities.add()
    ent.timestamp.seconds, ent.timestamp.nanos = divmod(ns, 10**9)
    ent.frame_id, ent.id = "world", "velocities"
    for p, q, n in zip(pos.tolist(), quat.tolist(), length.tolist()):
        a = ent.arrows.add()
        a.pose.position.x, a.pose.position.y, a.pose.position.z = p
        a.pose.orientation.x, a.pose.orientation.y, a.pose.orientation.z, \
            a.pose.orientation.w = q
        a.shaft_length, a.head_length = 0.75 * n, 0.25 * n
        a.shaft_diameter, a.head_diameter = 0.06 * n, 0.15 * n
        a.color.r, a.color.g, a.color.b, a.color.a = 0.9, 0.3, 0.1, 1.0
    return msg.SerializeToString(deterministic=True)


def _ns(t: float) -> int:
    return int(round(float(t) * 1e9))


def _f64(name, a, shape):
    if a is None:
        raise ValueError(f"result.{name} is missing")
    a = np.asarray(a)
    if a.dtype != np.float64:
        raise ValueError(f"result.{name} must be float64, got {a.dtype}")
    if a.shape != shape:
        raise ValueError(f"result.{name} has shape {a.shape}, expected {shape}")
    return a


def _check_result(result):
    for name in ("t", "X", "V", "vbar", "x_final", "v_final"):
        if not hasattr(result, name):
            raise ValueError(f"write_run needs a replication Result, got {type(result).__name__}")
    t = np.asarray(result.t)
    if t.dtype != np.float64 or t.ndim != 1 or t.size < 1:
        raise ValueError(f"result.t must be a non-empty 1-D float64 array, got "
                         f"{t.dtype} of shape {t.shape}")
    if not (np.all(np.isfinite(t)) and np.all(t >= 0) and np.all(t < _MAX_T)):
        raise ValueError("result.t must be finite, >= 0 and < 9.2e9 (nanosecond timestamps)")
    xf = np.asarray(result.x_final)
    batched = np.asarray(result.X).ndim == 2
    if xf.ndim != (3 if batched else 2):
        raise ValueError(f"result.x_final has shape {xf.shape}, inconsistent with X")
    T = t.size
    N, d = xf.shape[-2:]
    B = xf.shape[0] if batched else 1
    lead = (B,) if batched else ()
    if N < 1 or d not in (1, 2, 3) or B < 1:
        raise ValueError(f"result has N={N}, d={d}, B={B}; need N >= 1, d in 1..3, B >= 1")
    arrays = {"t": t}
    for name, shape in (("X", lead + (T,)), ("V", lead + (T,)), ("vbar", lead + (T, d)),
                        ("x_final", lead + (N, d)), ("v_final", lead + (N, d))):
        arrays[name] = _f64(name, getattr(result, name), shape)
    for name in ("X", "V", "vbar"):
        if not np.all(np.isfinite(arrays[name])):
            raise ValueError(f"result.{name} must be finite")
    if (result.x is None) != (result.v is None):
        raise ValueError("result.x and result.v must both be arrays or both be None")
    cost = getattr(result, "cost", None)
    if cost is not None:
        for name in ("V", "u2", "u1"):
            a = _f64(f"cost.{name}", getattr(cost, name), lead)
            if not np.all(np.isfinite(a)):
                raise ValueError(f"result.cost.{name} must be finite")
            arrays["cost_" + name] = a
    if result.x is not None:
        for name in ("x", "v"):
            a = _f64(name, getattr(result, name), lead + (T, N, d))
            last = np.ascontiguousarray(a[..., -1, :, :])
            if last.tobytes() != np.ascontiguousarray(arrays[name + "_final"]).tobytes():
                raise ValueError(f"result.{name}_final differs from {name} at the last saved "
                                 f"step; the log would not reproduce it")
            arrays[name] = a
    # batch axis everywhere from here on
    if not batched:
        arrays = {k: (v if k == "t" else v[None]) for k, v in arrays.items()}
    return arrays, batched, B, T, N, d


def _run_topics(batched: bool, B: int):
    if not batched:
        return [("/agents", "/observables")]
    return [(f"/run/{b:04d}/agents", f"/run/{b:04d}/observables") for b in range(B)]


def write_run(path, result, *, meta: Optional[dict] = None) -> str:
    """Write ``result`` (a :class:`~replication.integrate.Result`) to the MCAP file ``path``.

    ``meta``: extra JSON-able facts stored with the parameters (seed, X0, V0,
    experiment name, ...); its keys must not clash with ``result.params()``.
    The write is atomic (temporary file, fsync, rename) and deterministic.
    Returns ``path``.  Raises ``ValueError`` for a malformed result or meta.
    """
    arrays, batched, B, T, N, d = _check_result(result)
    params = _jsonable(result.params(), "result.params()")
    merged, flat, meta_keys = _merge_meta(params, meta)
    states = "all" if "x" in arrays else "final"
    topics = _run_topics(batched, B)
    arrows = _arrow_topics(batched, B) if states == "all" else []
    layout = {"format": RUN_FORMAT, "batched": batched, "runs": B, "steps": T, "agents": N,
              "dim": d, "states": states, "meta_keys": meta_keys,
              "point_fields": _field_names(d),
              "topics": [list(p) for p in topics], "arrow_topics": arrows}
    has_cost = "cost_V" in arrays
    if has_cost:
        layout["cost"] = True
    t = arrays["t"]
    ns = [_ns(s) for s in t]
    if states == "all":
        packed = np.concatenate([arrays["x"], arrays["v"]], axis=-1).astype("<f8")
    else:
        packed = np.concatenate([arrays["x_final"], arrays["v_final"]], axis=-1)[:, None]
        packed = packed.astype("<f8")
    cloud = _cloud_template(d)
    tl = t.tolist()
    X, V, vbar = arrays["X"].tolist(), arrays["V"].tolist(), arrays["vbar"].tolist()

    def fill(w):
        w.add_metadata("params", flat)
        w.add_metadata("provenance", _provenance(merged, RUN_FORMAT))
        w.add_metadata("layout", _layout_record(layout))
        if has_cost:
            w.add_metadata("cost", {name: _canon(arrays["cost_" + name].tolist())
                                    for name in ("V", "u2", "u1")})
        pc_schema = w.register_schema(POINTCLOUD_SCHEMA, "protobuf", _pointcloud_schema())
        obs_schema = w.register_schema(OBSERVABLES_SCHEMA, "jsonschema", _observables_schema(d))
        chans = [(w.register_channel(a, "protobuf", pc_schema),
                  w.register_channel(o, "json", obs_schema)) for a, o in topics]
        if arrows:
            scene_schema = w.register_schema(SCENE_SCHEMA, "protobuf", _scene_schema())
            for b, topic in enumerate(arrows):
                ch = w.register_channel(topic, "protobuf", scene_schema)
                frames = _arrow_frames(arrays["x"][b], arrays["v"][b])
                for s in range(T):
                    w.add_message(ch, log_time=ns[s], publish_time=ns[s], sequence=s,
                                  data=_scene_bytes(*(f[s] for f in frames), ns[s]))
        for s in range(T):
            sec, nsec = divmod(ns[s], 10**9)
            cloud.timestamp.seconds, cloud.timestamp.nanos = sec, nsec
            for b, (ca, co) in enumerate(chans):
                if states == "all" or s == T - 1:
                    cloud.data = packed[b, s if states == "all" else 0].tobytes()
                    w.add_message(ca, log_time=ns[s], publish_time=ns[s], sequence=s,
                                  data=cloud.SerializeToString(deterministic=True))
                obs = {"t": tl[s], "X": X[b][s], "V": V[b][s], "vbar": vbar[b][s]}
                w.add_message(co, log_time=ns[s], publish_time=ns[s], sequence=s,
                              data=json.dumps(obs, separators=(",", ":"),
                                              allow_nan=False).encode())

    return _atomic_write(path, fill)


# --------------------------------------------------------------------------- scanning

@dataclass
class FileIndex:
    """What an MCAP file holds: header, schemas, channels, statistics, metadata.

    ``messages`` (channel id -> list of mcap ``Message`` records in file order)
    and ``chunk_count`` are filled only by :func:`validate`.
    """

    path: str
    library: str
    profile: str
    schemas: dict
    channels: dict
    statistics: Any
    metadata: Dict[str, Dict[str, str]]
    summary_crc: int
    data_crc: Optional[int] = None
    messages: Optional[Dict[int, list]] = None
    chunk_count: Optional[int] = None
    notes: List[str] = field(default_factory=list)


def _describe_exc(e: BaseException) -> str:
    from mcap.exceptions import (EndOfFile, InvalidMagic, McapError,
                                 RecordLengthLimitExceeded, UnsupportedCompressionError)
    from mcap.stream_reader import CRCValidationError
    try:
        import zstandard
        zerr = (zstandard.ZstdError,)
    except ImportError:  # pragma: no cover
        zerr = ()
    if isinstance(e, CRCValidationError):
        what = type(e.record).__name__
        where = {"Chunk": "a chunk is corrupt", "DataEnd": "the data section is corrupt"}
        return f"CRC mismatch in {what} record ({where.get(what, 'corrupt data')})"
    if isinstance(e, InvalidMagic):
        return "bad magic: not an MCAP file"
    if isinstance(e, (EndOfFile, struct.error)):
        return "truncated or corrupt record (unexpected end of data)"
    if isinstance(e, RecordLengthLimitExceeded):
        return f"corrupt record length ({e})"
    if isinstance(e, UnsupportedCompressionError):
        return f"corrupt chunk ({e})"
    if zerr and isinstance(e, zerr):
        return f"corrupt compressed chunk (zstd: {e})"
    if isinstance(e, UnicodeDecodeError):
        return "corrupt record (invalid UTF-8 in a string field)"
    if isinstance(e, McapError):
        return f"corrupt MCAP structure ({e})"
    return f"corrupt file ({type(e).__name__}: {e})"


def _read_bytes(path) -> bytes:
    with _open(path) as f:
        return f.read()


def _open(path):
    """Open a log for binary reading; a missing or unreadable file is a LogError."""
    try:
        return open(path, "rb")
    except FileNotFoundError:
        _fail(path, "no such file")
    except IsADirectoryError:
        _fail(path, "is a directory, not a log file")
    except OSError as e:
        _fail(path, f"cannot read file ({e.strerror or e})")


def _check_frame(path, head: bytes, tail: bytes, size: int):
    """Check magic, footer, summary location; return (summary_start, summary_crc)."""
    if size == 0:
        _fail(path, "empty file (not an MCAP file)")
    if size < 8 and head == _MAGIC[:size]:
        _fail(path, f"truncated: {size} bytes is too short for an MCAP file")
    if head[:8] != _MAGIC:
        _fail(path, "bad magic: not an MCAP file")
    if size < 8 + _FOOTER_LEN + 8:
        _fail(path, f"truncated: {size} bytes is too short for an MCAP file")
    if tail[-8:] != _MAGIC:
        _fail(path, "truncated: closing MCAP magic missing (incomplete or cut-off file)")
    ft = tail[-(8 + _FOOTER_LEN):-8]
    opcode, length = struct.unpack_from("<BQ", ft, 0)
    if opcode != 0x02 or length != 20:
        _fail(path, "truncated or corrupt: no footer record before the closing magic")
    summary_start, summary_offset_start, summary_crc = struct.unpack_from("<QQI", ft, 9)
    if summary_start == 0:
        _fail(path, "missing summary section (file not finished by its writer?)")
    if not 8 < summary_start <= size - _FOOTER_LEN - 8:
        _fail(path, "corrupt footer: summary offset outside the file")
    if summary_offset_start and not summary_start <= summary_offset_start <= size - 37:
        _fail(path, "corrupt footer: summary-offset section outside the file")
    return summary_start, summary_crc


def _check_summary_crc(path, summary_and_footer: bytes, summary_crc: int) -> None:
    """``summary_and_footer``: bytes from summary_start to the end of the file."""
    if summary_crc == 0:
        return
    crc = zlib.crc32(summary_and_footer[:-12])
    if crc != summary_crc:
        _fail(path, f"summary CRC mismatch (expected {summary_crc:#010x}, computed "
                    f"{crc:#010x}): summary section or footer corrupt")


def read_index(path) -> FileIndex:
    """Read only the header, summary and metadata of an MCAP file (fast).

    Checks the magic, footer and summary CRC, not the chunks: use
    :func:`validate` for that.  Raises :class:`LogError`.
    """
    from mcap.reader import make_reader

    path = os.fspath(path)
    with _open(path) as f:
        size = os.fstat(f.fileno()).st_size
        head = f.read(8)
        f.seek(max(0, size - 8 - _FOOTER_LEN))
        tail = f.read()
        summary_start, summary_crc = _check_frame(path, head, tail, size)
        f.seek(summary_start)
        _check_summary_crc(path, f.read(), summary_crc)
        try:
            f.seek(0)
            reader = make_reader(f, validate_crcs=True)
            header = reader.get_header()
            summary = reader.get_summary()
            metadata = {}
            for m in reader.iter_metadata():
                metadata[m.name] = dict(m.metadata)
        except LogError:
            raise
        except Exception as e:
            _fail(path, _describe_exc(e))
    if summary is None:
        _fail(path, "missing summary section")
    return FileIndex(path=path, library=header.library, profile=header.profile,
                     schemas=dict(summary.schemas), channels=dict(summary.channels),
                     statistics=summary.statistics, metadata=metadata,
                     summary_crc=summary_crc)


def validate(path) -> FileIndex:
    """Read and check the whole MCAP file ``path``; return its :class:`FileIndex`.

    Checks the magic, footer, summary CRC, every chunk CRC, the data-section
    CRC, that the summary repeats the data section's schemas and channels, and
    that the summary statistics match the messages, chunks and metadata actually
    present.  Layout-level checks (every step present, decodable) are done by
    :func:`load_run` / :func:`load_sweep`.  Raises :class:`LogError`.
    """
    from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Header, Message, Metadata,
                              MetadataIndex, Schema, Statistics)
    from mcap.stream_reader import StreamReader, breakup_chunk

    path = os.fspath(path)
    raw = _read_bytes(path)
    size = len(raw)
    summary_start, summary_crc = _check_frame(path, raw[:8], raw[-(8 + _FOOTER_LEN):], size)
    _check_summary_crc(path, raw[summary_start:], summary_crc)
    # The data-end record sits just before the summary; its opcode and length are
    # covered by no CRC, and the reader would ignore a corrupted (shorter) length.
    if summary_start < 8 + 13 or raw[summary_start - 13] != 0x0F or \
            struct.unpack_from("<Q", raw, summary_start - 12)[0] != 4:
        _fail(path, "corrupt or missing data-end record before the summary section")
    # Check the data-section CRC before parsing, so that corrupt bytes are never
    # decompressed or decoded (a corrupt size field could ask for huge buffers).
    data_crc = struct.unpack_from("<I", raw, summary_start - 4)[0]
    if data_crc:
        crc = zlib.crc32(memoryview(raw)[:summary_start - 13])
        if crc != data_crc:
            _fail(path, f"data-section CRC mismatch (expected {data_crc:#010x}, computed "
                        f"{crc:#010x}): a chunk or record is corrupt")

    header = None
    data_end = None
    schemas, channels, s_schemas, s_channels = {}, {}, {}, {}
    messages: Dict[int, list] = {}
    metadata: Dict[str, Dict[str, str]] = {}
    n_meta = n_chunks = 0
    chunk_indexes, meta_indexes = [], []
    stats = None

    def data_record(r):
        if isinstance(r, Message):
            if r.channel_id not in channels:
                _fail(path, f"message on channel id {r.channel_id} before its channel record")
            messages[r.channel_id].append(r)
        elif isinstance(r, Channel):
            if r.schema_id and r.schema_id not in schemas:
                _fail(path, f"channel {r.topic!r} refers to missing schema id {r.schema_id}")
            if channels.setdefault(r.id, r) != r:
                _fail(path, f"conflicting records for channel id {r.id}")
            messages.setdefault(r.id, [])
        elif isinstance(r, Schema):
            if schemas.setdefault(r.id, r) != r:
                _fail(path, f"conflicting records for schema id {r.id}")

    try:
        reader = StreamReader(io.BytesIO(raw), emit_chunks=True, validate_crcs=True,
                              record_size_limit=size)
        for rec in reader.records:
            if data_end is None:
                if isinstance(rec, Chunk):
                    n_chunks += 1
                    if rec.uncompressed_size > _MAX_CHUNK:
                        _fail(path, f"corrupt chunk: implausible uncompressed size "
                                    f"{rec.uncompressed_size}")
                    for r in breakup_chunk(rec, validate_crc=True):
                        data_record(r)
                elif isinstance(rec, (Message, Channel, Schema)):
                    data_record(rec)
                elif isinstance(rec, Header):
                    if header is not None:
                        _fail(path, "two header records")
                    header = rec
                elif isinstance(rec, Metadata):
                    n_meta += 1
                    if rec.name in metadata:
                        _fail(path, f"duplicate metadata record {rec.name!r}")
                    metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, DataEnd):
                    data_end = rec
            else:
                if isinstance(rec, Schema):
                    s_schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    s_channels[rec.id] = rec
                elif isinstance(rec, Statistics):
                    stats = rec
                elif isinstance(rec, ChunkIndex):
                    chunk_indexes.append(rec)
                elif isinstance(rec, MetadataIndex):
                    meta_indexes.append(rec)
    except LogError:
        raise
    except Exception as e:
        _fail(path, _describe_exc(e))

    if header is None:
        _fail(path, "missing header record")
    if data_end is None:
        _fail(path, "missing data-end record (truncated data section)")
    if stats is None:
        _fail(path, "summary has no statistics record")
    for rid, rec in schemas.items():
        if s_schemas.get(rid) != rec:
            _fail(path, f"summary does not repeat schema {rec.name!r} (id {rid})")
    for rid, rec in channels.items():
        if s_channels.get(rid) != rec:
            _fail(path, f"summary does not repeat channel {rec.topic!r} (id {rid})")
    for rid, rec in s_channels.items():
        if rec.schema_id and rec.schema_id not in s_schemas:
            _fail(path, f"channel {rec.topic!r} refers to missing schema id {rec.schema_id}")
        messages.setdefault(rid, [])

    def mismatch(what, stated, found):
        if stated != found:
            _fail(path, f"{what} count mismatch: the summary says {stated}, "
                        f"the file holds {found}")

    total = sum(len(m) for m in messages.values())
    mismatch("message", stats.message_count, total)
    for cid, msgs in messages.items():
        stated = stats.channel_message_counts.get(cid, 0)
        if stated != len(msgs):
            topic = s_channels[cid].topic if cid in s_channels else channels[cid].topic
            _fail(path, f"message count mismatch on {topic!r}: the summary says "
                        f"{stated}, the file holds {len(msgs)}")
    extra = set(stats.channel_message_counts) - set(messages)
    if any(stats.channel_message_counts[c] for c in extra):
        _fail(path, f"summary statistics count messages on unknown channels {sorted(extra)}")
    mismatch("chunk", stats.chunk_count, n_chunks)
    mismatch("chunk index", n_chunks, len(chunk_indexes))
    mismatch("metadata record", stats.metadata_count, n_meta)
    mismatch("metadata index", n_meta, len(meta_indexes))
    mismatch("channel", stats.channel_count, len(s_channels))
    mismatch("schema", stats.schema_count, len(s_schemas))
    if total:
        times = [m.log_time for msgs in messages.values() for m in msgs]
        if (stats.message_start_time, stats.message_end_time) != (min(times), max(times)):
            _fail(path, "summary statistics time range does not match the messages")
    info = FileIndex(path=path, library=header.library, profile=header.profile,
                     schemas=s_schemas, channels=s_channels, statistics=stats,
                     metadata=metadata, summary_crc=summary_crc,
                     data_crc=data_end.data_section_crc, messages=messages,
                     chunk_count=n_chunks)
    if summary_crc == 0:
        info.notes.append("no summary CRC recorded")
    if data_end.data_section_crc == 0:
        info.notes.append("no data-section CRC recorded")
    return info


# --------------------------------------------------------------------------- loading runs

@dataclass(frozen=True)
class RunLog:
    """A run log read back by :func:`load_run`: arrays shaped like the Result's.

    ``x``, ``v`` are None when the run kept only observables (``x_final``,
    ``v_final`` are always there).  ``params`` holds the run parameters and the
    writer's ``meta`` (decoded JSON), ``meta`` only the latter; ``cost`` the
    :class:`~replication.engine.cost.Cost` integrals when the run had them, else None.
    """

    t: np.ndarray
    x: Optional[np.ndarray]
    v: Optional[np.ndarray]
    X: np.ndarray
    V: np.ndarray
    vbar: np.ndarray
    x_final: np.ndarray
    v_final: np.ndarray
    params: dict
    meta: dict
    provenance: dict
    path: str
    cost: Optional[Any] = None

    @property
    def batched(self) -> bool:
        return self.X.ndim == 2


def _layout(info: FileIndex, fmt: str) -> dict:
    path = info.path
    if "layout" not in info.metadata:
        _fail(path, f"missing 'layout' metadata record: not a {fmt} log")
    layout = {}
    for k, v in info.metadata["layout"].items():
        try:
            layout[k] = json.loads(v)
        except ValueError:
            _fail(path, f"metadata record 'layout': value of {k!r} is not JSON")
    if layout.get("format") != fmt:
        _fail(path, f"not a {fmt} log (layout format is {layout.get('format')!r})")
    for name in ("params", "provenance"):
        if name not in info.metadata:
            _fail(path, f"missing {name!r} metadata record")
    if info.summary_crc == 0 or not info.data_crc:
        _fail(path, "CRCs missing: this file was not written by replication.logs")
    return layout


def _channel(info: FileIndex, topic: str, schema_name: str, schema_enc: str, msg_enc: str,
             count: int, first: int = 0) -> list:
    """The messages of ``topic`` sorted by sequence, checked to be exactly
    ``first .. first + count - 1``."""
    path = info.path
    found = [c for c in info.channels.values() if c.topic == topic]
    if not found:
        _fail(path, f"missing channel {topic!r}")
    if len(found) > 1:
        _fail(path, f"more than one channel on topic {topic!r}")
    ch = found[0]
    schema = info.schemas.get(ch.schema_id)
    if schema is None:
        _fail(path, f"missing schema for channel {topic!r}")
    if (schema.name, schema.encoding, ch.message_encoding) != (schema_name, schema_enc, msg_enc):
        _fail(path, f"channel {topic!r} has schema {schema.name!r} ({schema.encoding}, "
                    f"{ch.message_encoding}), expected {schema_name!r} ({schema_enc}, {msg_enc})")
    msgs = sorted(info.messages[ch.id], key=lambda m: m.sequence)
    seqs = [m.sequence for m in msgs]
    want = range(first, first + count)
    if seqs != list(want):
        missing = sorted(set(want) - set(seqs))
        extra = len(seqs) - len(set(seqs)) + len(set(seqs) - set(want))
        what = [f"missing steps {missing[:5]}" + (" ..." if len(missing) > 5 else "")] \
            if missing else []
        what += [f"{extra} duplicate or unexpected messages"] if extra else []
        _fail(path, f"channel {topic!r} has {len(msgs)} messages, expected {count} "
                    f"({', '.join(what)})")
    return msgs


def _ints(path, layout, *names):
    out = []
    for n in names:
        v = layout.get(n)
        if type(v) is not int or v < 0:
            _fail(path, f"metadata record 'layout': bad {n!r} ({v!r})")
        out.append(v)
    return out


def _decode_observables(path, topic, msgs, d):
    n = len(msgs)
    t, X, V = np.empty(n), np.empty(n), np.empty(n)
    vbar = np.empty((n, d))
    try:
        for i, m in enumerate(msgs):
            o = json.loads(m.data)
            if type(o) is not dict or o.keys() != {"t", "X", "V", "vbar"}:
                raise ValueError("expected an object with keys t, X, V, vbar")
            vb = o["vbar"]
            if type(vb) is not list or len(vb) != d:
                raise ValueError(f"vbar must be a list of {d} numbers")
            t[i], X[i], V[i] = _dec_float(o["t"]), _dec_float(o["X"]), _dec_float(o["V"])
            vbar[i] = [_dec_float(a) for a in vb]
            if m.log_time != _ns(t[i]):
                raise ValueError(f"log_time {m.log_time} does not match t = {t[i]!r}")
    except ValueError as e:  # JSONDecodeError is a ValueError
        _fail(path, f"bad message {i} on {topic!r}: {e}")
    return t, X, V, vbar


def _decode_clouds(path, topic, msgs, N, d):
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
    from google.protobuf.message import DecodeError

    want = [(f.name, f.offset, f.type) for f in _cloud_template(d).fields]
    stride = 16 * d
    nbytes = N * stride
    pc = PointCloud()
    chunks = []
    for i, m in enumerate(msgs):
        try:
            pc.ParseFromString(m.data)
        except DecodeError as e:
            _fail(path, f"bad message {i} on {topic!r}: undecodable PointCloud ({e})")
        if pc.point_stride != stride or len(pc.data) != nbytes or \
                [(f.name, f.offset, f.type) for f in pc.fields] != want:
            _fail(path, f"bad message {i} on {topic!r}: PointCloud layout differs from the "
                        f"{N} agents x {stride}-byte float64 points of the layout record")
        if pc.timestamp.seconds * 10**9 + pc.timestamp.nanos != m.log_time:
            _fail(path, f"bad message {i} on {topic!r}: timestamp differs from log time")
        chunks.append(pc.data)
    a = np.frombuffer(b"".join(chunks), dtype="<f8").reshape(len(msgs), N, 2 * d)
    return a[..., :d].astype(np.float64), a[..., d:].astype(np.float64)


def _check_scenes(path, topic, msgs, N):
    """Every message on an arrow topic is a SceneUpdate with one arrow per agent, stamped
    with its log time (the arrows are derived from the states; they are not loaded)."""
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from google.protobuf.message import DecodeError
    msg = SceneUpdate()
    for i, m in enumerate(msgs):
        try:
            msg.ParseFromString(m.data)
        except DecodeError as e:
            _fail(path, f"bad message {i} on {topic!r}: undecodable SceneUpdate ({e})")
        ent = msg.entities
        if len(ent) != 1 or len(ent[0].arrows) != N or \
                ent[0].timestamp.seconds * 10**9 + ent[0].timestamp.nanos != m.log_time:
            _fail(path, f"bad message {i} on {topic!r}: expected one entity with {N} arrows "
                        f"stamped at the log time")


def load_run(path) -> RunLog:
    """Read a log written by :func:`write_run`, checking everything; see :class:`RunLog`.

    Raises :class:`LogError` (naming the file and the problem) for a file that is
    not such a log, is truncated or corrupt (any CRC), or lacks any step.
    """
    return _load_run(validate(path))


def _load_run(info: FileIndex) -> RunLog:
    path = info.path
    layout = _layout(info, RUN_FORMAT)
    B, T, N, d = _ints(path, layout, "runs", "steps", "agents", "dim")
    batched, states = layout.get("batched"), layout.get("states")
    if type(batched) is not bool or states not in ("all", "final") or T < 1 or B < 1 \
            or d not in (1, 2, 3) or (not batched and B != 1):
        _fail(path, "metadata record 'layout' is inconsistent")
    topics = _run_topics(batched, B)
    if layout.get("topics") != [list(p) for p in topics]:
        _fail(path, "metadata record 'layout' lists unexpected topics")
    # velocity arrows: logs written before they existed have none
    arrows = layout.get("arrow_topics", [])
    if arrows and (states != "all" or arrows != _arrow_topics(batched, B)):
        _fail(path, "metadata record 'layout' lists unexpected arrow topics")
    for topic in arrows:
        _check_scenes(path, topic, _channel(info, topic, SCENE_SCHEMA, "protobuf", "protobuf",
                                            T), N)
    ts, Xs, Vs, vbars, xs, vs = [], [], [], [], [], []
    for agents, observables in topics:
        om = _channel(info, observables, OBSERVABLES_SCHEMA, "jsonschema", "json", T)
        t, X, V, vbar = _decode_observables(path, observables, om, d)
        am = _channel(info, agents, POINTCLOUD_SCHEMA, "protobuf", "protobuf",
                      *((T, 0) if states == "all" else (1, T - 1)))
        x, v = _decode_clouds(path, agents, am, N, d)
        if ts and t.tobytes() != ts[0].tobytes():
            _fail(path, f"channel {observables!r}: times differ from the first run's")
        ts.append(t), Xs.append(X), Vs.append(V), vbars.append(vbar), xs.append(x), vs.append(v)
    params = _unflatten(info.metadata["params"], path, "params")
    meta_keys = layout.get("meta_keys", [])
    meta = {k: params[k] for k in meta_keys if k in params}
    x, v = np.stack(xs), np.stack(vs)
    X, V, vbar = np.stack(Xs), np.stack(Vs), np.stack(vbars)
    x_final, v_final = x[:, -1].copy(), v[:, -1].copy()
    if states == "final":
        x = v = None
    cost = _decode_cost(info, layout, B)
    if not batched:
        x, v = (None, None) if x is None else (x[0], v[0])
        X, V, vbar, x_final, v_final = X[0], V[0], vbar[0], x_final[0], v_final[0]
        cost = None if cost is None else Cost(*(a[0] for a in cost))
    elif cost is not None:
        cost = Cost(*cost)
    return RunLog(t=ts[0], x=x, v=v, X=X, V=V, vbar=vbar, x_final=x_final, v_final=v_final,
                  params=params, meta=meta, provenance=dict(info.metadata["provenance"]),
                  path=path, cost=cost)


def _decode_cost(info: FileIndex, layout: dict, B: int):
    """The (V, u2, u1) arrays (B,) of the ``cost`` record, or None for a log without one."""
    path = info.path
    flag = layout.get("cost", False)
    if flag is not True and flag is not False:
        _fail(path, "metadata record 'layout': bad 'cost'")
    if not flag:
        if "cost" in info.metadata:
            _fail(path, "a 'cost' metadata record that the layout does not list")
        return None
    record = info.metadata.get("cost")
    if record is None or sorted(record) != ["V", "u1", "u2"]:
        _fail(path, "metadata record 'cost' missing or without exactly the keys V, u2, u1")
    out = []
    for name in ("V", "u2", "u1"):
        try:
            values = [_dec_float(a) for a in json.loads(record[name])]
        except (ValueError, TypeError):
            _fail(path, f"metadata record 'cost': {name!r} is not a list of numbers")
        if len(values) != B or not all(math.isfinite(a) for a in values):
            _fail(path, f"metadata record 'cost': {name!r} needs {B} finite numbers")
        out.append(np.array(values))
    return out


# --------------------------------------------------------------------------- sweeps

_NULLABLE = ("Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32", "UInt64",
             "Float32", "Float64", "boolean")


def _column_kind(name, dtype) -> str:
    import pandas as pd
    if isinstance(dtype, np.dtype):
        if dtype.kind in "biuf":
            return {"b": "bool", "i": "int", "u": "int", "f": "float"}[dtype.kind]
        if dtype.kind == "O":
            return "object"
    elif isinstance(dtype, pd.StringDtype):
        return "str"
    elif str(dtype) in _NULLABLE:
        return "nullable"
    raise ValueError(f"column {name!r} has dtype {dtype}, not supported in sweep logs "
                     f"(use bool, int, float or str columns)")


def _enc_scalar(name, v):
    if v is None:
        return None
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float):
        return _enc_float(v)
    if isinstance(v, (bool, int, str)):
        return v
    try:
        import pandas as pd
        if v is pd.NA or v is pd.NaT:
            return None
    except ImportError:  # pragma: no cover
        pass
    raise ValueError(f"column {name!r} holds a {type(v).__name__}; sweep logs take only "
                     f"bool, int, float, str or missing values")


def _encode_column(name, series, kind) -> list:
    if kind == "bool":
        return [bool(a) for a in series.to_numpy()]
    if kind == "int":
        return [int(a) for a in series.to_numpy()]
    if kind == "float":
        return [_enc_float(a) for a in series.to_numpy()]
    if kind == "str":
        return [None if not isinstance(a, str) else a for a in series.astype(object)]
    out = []
    for a in series.astype(object):
        if kind == "nullable" and isinstance(a, float) and math.isnan(a):
            out.append(None)
        else:
            out.append(_enc_scalar(name, a))
    return out


def _sweep_schema(columns) -> bytes:
    jtype = {"bool": "boolean", "int": "integer", "float": ["number", "null", "string"],
             "str": ["string", "null"], "object": ["boolean", "number", "string", "null"],
             "nullable": ["boolean", "number", "null"]}
    schema = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SWEEP_SCHEMA,
        "description": "One run of a parameter sweep. Non-finite floats: NaN is null, "
                       "infinities are the strings \"Infinity\" / \"-Infinity\".",
        "type": "object",
        "properties": {c: {"type": jtype[k], "x-dtype": dt} for c, dt, k in columns},
        "required": [c for c, _, _ in columns],
    }
    return _canon(schema).encode()


def write_sweep(path, records, *, meta: Optional[dict] = None) -> str:
    """Write a sweep table (DataFrame or list of dicts, one row per run) to ``path``.

    Columns may be bool, int, float (NaN / inf allowed), str, pandas nullable or
    object columns of such scalars.  The index is not stored; rows keep their
    order.  ``meta`` is stored as the ``params`` metadata.  Atomic, deterministic.
    """
    import pandas as pd

    df = records if isinstance(records, pd.DataFrame) else pd.DataFrame(list(records))
    names = list(df.columns)
    for c in names:
        if not isinstance(c, str):
            raise ValueError(f"sweep column names must be strings, got {c!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"duplicate sweep column names in {names}")
    columns = [(c, str(df[c].dtype), _column_kind(c, df[c].dtype)) for c in names]
    cols = [_encode_column(c, df[c], k) for c, _, k in columns]
    merged, flat, meta_keys = _merge_meta({}, meta)
    layout = {"format": SWEEP_FORMAT, "rows": len(df),
              "columns": [[c, dt, k] for c, dt, k in columns], "meta_keys": meta_keys}

    def fill(w):
        w.add_metadata("params", flat)
        w.add_metadata("provenance", _provenance(merged, SWEEP_FORMAT))
        w.add_metadata("layout", _layout_record(layout))
        sid = w.register_schema(SWEEP_SCHEMA, "jsonschema", _sweep_schema(columns))
        ch = w.register_channel("/sweep", "json", sid)
        for i in range(len(df)):
            row = {c: col[i] for c, col in zip(names, cols)}
            w.add_message(ch, log_time=i, publish_time=i, sequence=i,
                          data=json.dumps(row, separators=(",", ":"), ensure_ascii=False,
                                          allow_nan=False).encode())

    return _atomic_write(path, fill)


def load_sweep(path):
    """Read a sweep log: a DataFrame with the written columns, dtypes and row order.

    ``df.attrs["params"]`` holds the writer's ``meta``, ``df.attrs["provenance"]``
    the provenance record.  Raises :class:`LogError`.
    """
    return _load_sweep(validate(path))


def _decode_column(path, name, dtype, kind, values):
    import pandas as pd

    def bad(what):
        _fail(path, f"column {name!r}: {what}")
    if kind == "bool":
        if not all(type(a) is bool for a in values):
            bad("expected booleans")
        return np.array(values, dtype=bool).astype(dtype)
    if kind == "int":
        if not all(type(a) is int for a in values):
            bad("expected integers")
        try:
            return np.array(values, dtype=dtype)
        except (OverflowError, TypeError, ValueError):
            bad(f"integers do not fit {dtype}")
    if kind == "float":
        try:
            return np.array([_dec_float(a) for a in values], dtype=np.float64).astype(dtype)
        except (TypeError, ValueError) as e:
            bad(str(e))
    for a in values:
        if a is not None and type(a) not in (bool, int, float, str):
            bad(f"unexpected value {a!r}")
    if kind == "str":
        if not all(a is None or type(a) is str for a in values):
            bad("expected strings")
        return pd.array(values, dtype=dtype)
    if kind == "object":
        return np.array(values + [None], dtype=object)[:-1]
    if kind == "nullable":
        if dtype.startswith("Float"):
            values = [None if a is None else _dec_float(a) for a in values]
        try:
            return pd.array(values, dtype=dtype)
        except (TypeError, ValueError) as e:
            bad(str(e))
    bad(f"unknown column kind {kind!r}")


def _load_sweep(info: FileIndex):
    import pandas as pd

    path = info.path
    layout = _layout(info, SWEEP_FORMAT)
    (n,) = _ints(path, layout, "rows")
    columns = layout.get("columns")
    if type(columns) is not list or not all(type(c) is list and len(c) == 3 and
                                            all(type(a) is str for a in c) for c in columns):
        _fail(path, "metadata record 'layout': bad 'columns'")
    names = [c[0] for c in columns]
    msgs = _channel(info, "/sweep", SWEEP_SCHEMA, "jsonschema", "json", n)
    values = {c: [] for c in names}
    keys = set(names)
    for i, m in enumerate(msgs):
        try:
            row = json.loads(m.data)
        except ValueError as e:
            _fail(path, f"bad row {i} on '/sweep': {e}")
        if type(row) is not dict or row.keys() != keys:
            _fail(path, f"bad row {i} on '/sweep': columns differ from the layout record")
        for c in names:
            values[c].append(row[c])
    data = {}
    for c, dtype, kind in columns:
        data[c] = pd.Series(_decode_column(path, c, dtype, kind, values[c]), name=c)
    df = pd.DataFrame(data, columns=names) if names else pd.DataFrame(index=range(n))
    df = df.reset_index(drop=True)
    for c, dtype, kind in columns:
        if str(df[c].dtype) != dtype:
            try:
                df[c] = df[c].astype(dtype)
            except (TypeError, ValueError):
                _fail(path, f"column {c!r}: cannot restore dtype {dtype}")
    df.attrs["params"] = _unflatten(info.metadata["params"], path, "params")
    df.attrs["provenance"] = dict(info.metadata["provenance"])
    return df


# --------------------------------------------------------------------------- benchmark

def bench_load(N: int = 100, steps: int = 2000, d: int = 2, path=None, repeat: int = 3) -> dict:
    """Write a synthetic ``N``-agent, ``steps``-step log and time :func:`load_run`.

    Returns ``{"seconds": best load time, "bytes": file size, "path": ...}``.
    """
    import tempfile

    from . import controls, kernels
    from .integrate import Result

    rng = np.random.default_rng(0)
    T = steps + 1
    x, v = rng.standard_normal((T, N, d)), rng.standard_normal((T, N, d))
    res = Result(t=np.arange(T) * 0.01, x=x, v=v, X=rng.random(T), V=rng.random(T),
                 vbar=rng.standard_normal((T, d)), x_final=x[-1].copy(), v_final=v[-1].copy(),
                 control=controls.Total(1.0), kernel=kernels.CuckerSmale(1.0), dt=0.01)
    with tempfile.TemporaryDirectory() as tmp:
        p = os.fspath(path) if path is not None else os.path.join(tmp, "bench.mcap")
        t0 = time.perf_counter()
        write_run(p, res)
        t_write = time.perf_counter() - t0
        best = math.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            log = load_run(p)
            best = min(best, time.perf_counter() - t0)
        assert log.x.tobytes() == x.tobytes()
        return {"seconds": best, "write_seconds": t_write, "bytes": os.path.getsize(p),
                "path": p if path is not None else None}
