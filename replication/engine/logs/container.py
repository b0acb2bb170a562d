"""The MCAP container of every log: errors, metadata encoding, atomic writing,
reading the index and checking a whole file (:func:`validate`).

Records, chunk CRCs and the data-section CRC are read and checked by the
``mcap`` library (``StreamReader(validate_crcs=True)``, ``breakup_chunk``).
What it does not check is done here, each for a reason: the magic and footer
before anything is parsed and the data-section CRC before any chunk is
decompressed (so that corrupt length fields never ask for huge buffers), the
summary CRC (the reader does not verify it), the data-end record (covered by
no CRC), and that the summary's statistics match the records actually present
(a file cut and re-summarised by another tool).  Our own schemas and layout
are checked by the loaders in ``runs.py`` and ``sweeps.py``.
"""
from __future__ import annotations

import hashlib
import io
import json
import math
import os
import struct
import zlib
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional

import numpy as np

from ..files import NotRegularFile, atomic_write, open_regular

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
    from .. import __version__
    return __version__


def _mcap_version() -> str:
    from mcap import writer as _w
    return _w.__version__


def write_mcap(path, fill: Callable[[Any], None]) -> str:
    """Run ``fill(mcap_writer)`` into a new MCAP file at ``path`` (atomically, through
    :func:`replication.engine.files.atomic_write`)."""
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


def config_sha256(meta: Optional[dict]) -> str:
    """The ``config_sha256`` a log written with ``meta`` (and no run parameters, as a
    sweep log) records in its provenance: SHA-256 of the canonical JSON of the merged
    parameters."""
    return hashlib.sha256(_canon(_merge_meta({}, meta)[0]).encode()).hexdigest()


def _provenance(merged: dict, fmt: str) -> Dict[str, str]:
    return {"package": "replication", "version": _version(),
            "library": f"replication {_version()}", "mcap": f"mcap-python {_mcap_version()}",
            "format": fmt,
            "config_sha256": hashlib.sha256(_canon(merged).encode()).hexdigest()}


def _layout_record(layout: dict) -> Dict[str, str]:
    return {k: _canon(v) for k, v in sorted(layout.items())}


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
    """Open a log for binary reading; a missing or unreadable file, or one that is not a
    regular file (a FIFO would block the read forever), is a LogError."""
    try:
        return open_regular(path)
    except NotRegularFile as e:
        _fail(path, f"is {e.kind}, not a log file (only regular files are read)")
    except FileNotFoundError:
        _fail(path, "no such file")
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
    path = os.fspath(path)
    raw = _read_bytes(path)
    summary_crc = _check_raw(path, raw)
    rec = _read_records(path, raw)
    _check_summary(path, rec)
    info = FileIndex(path=path, library=rec.header.library, profile=rec.header.profile,
                     schemas=rec.s_schemas, channels=rec.s_channels, statistics=rec.stats,
                     metadata=rec.metadata, summary_crc=summary_crc,
                     data_crc=rec.data_end.data_section_crc, messages=rec.messages,
                     chunk_count=rec.n_chunks)
    if summary_crc == 0:
        info.notes.append("no summary CRC recorded")
    if rec.data_end.data_section_crc == 0:
        info.notes.append("no data-section CRC recorded")
    return info


def _check_raw(path, raw: bytes) -> int:
    """Frame, summary CRC, data-end record and data-section CRC, before any record is
    parsed; returns the summary CRC."""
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
    return summary_crc


@dataclass
class _Records:
    """The records of a file as the mcap reader gives them: the data section's (``schemas``,
    ``channels``, ``messages`` per channel, ``metadata``) and the summary's (``s_...``)."""

    header: Any = None
    data_end: Any = None
    stats: Any = None
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    s_schemas: dict = field(default_factory=dict)
    s_channels: dict = field(default_factory=dict)
    messages: Dict[int, list] = field(default_factory=dict)
    metadata: Dict[str, Dict[str, str]] = field(default_factory=dict)
    n_meta: int = 0
    n_chunks: int = 0
    chunk_indexes: list = field(default_factory=list)
    meta_indexes: list = field(default_factory=list)


def _data_record(path, rec: _Records, r) -> None:
    from mcap.records import Channel, Message, Schema
    if isinstance(r, Message):
        if r.channel_id not in rec.channels:
            _fail(path, f"message on channel id {r.channel_id} before its channel record")
        rec.messages[r.channel_id].append(r)
    elif isinstance(r, Channel):
        if r.schema_id and r.schema_id not in rec.schemas:
            _fail(path, f"channel {r.topic!r} refers to missing schema id {r.schema_id}")
        if rec.channels.setdefault(r.id, r) != r:
            _fail(path, f"conflicting records for channel id {r.id}")
        rec.messages.setdefault(r.id, [])
    elif isinstance(r, Schema):
        if rec.schemas.setdefault(r.id, r) != r:
            _fail(path, f"conflicting records for schema id {r.id}")


def _data_section(path, rec: _Records, r) -> None:
    from mcap.records import Channel, Chunk, DataEnd, Header, Message, Metadata, Schema
    from mcap.stream_reader import breakup_chunk
    if isinstance(r, Chunk):
        rec.n_chunks += 1
        if r.uncompressed_size > _MAX_CHUNK:
            _fail(path, f"corrupt chunk: implausible uncompressed size {r.uncompressed_size}")
        for inner in breakup_chunk(r, validate_crc=True):
            _data_record(path, rec, inner)
    elif isinstance(r, (Message, Channel, Schema)):
        _data_record(path, rec, r)
    elif isinstance(r, Header):
        if rec.header is not None:
            _fail(path, "two header records")
        rec.header = r
    elif isinstance(r, Metadata):
        rec.n_meta += 1
        if r.name in rec.metadata:
            _fail(path, f"duplicate metadata record {r.name!r}")
        rec.metadata[r.name] = dict(r.metadata)
    elif isinstance(r, DataEnd):
        rec.data_end = r


def _summary_section(rec: _Records, r) -> None:
    from mcap.records import Channel, ChunkIndex, MetadataIndex, Schema, Statistics
    if isinstance(r, Schema):
        rec.s_schemas[r.id] = r
    elif isinstance(r, Channel):
        rec.s_channels[r.id] = r
    elif isinstance(r, Statistics):
        rec.stats = r
    elif isinstance(r, ChunkIndex):
        rec.chunk_indexes.append(r)
    elif isinstance(r, MetadataIndex):
        rec.meta_indexes.append(r)


def _read_records(path, raw: bytes) -> _Records:
    """Every record, read by the mcap library with its CRC checks."""
    from mcap.stream_reader import StreamReader
    rec = _Records()
    try:
        reader = StreamReader(io.BytesIO(raw), emit_chunks=True, validate_crcs=True,
                              record_size_limit=len(raw))
        for r in reader.records:
            if rec.data_end is None:
                _data_section(path, rec, r)
            else:
                _summary_section(rec, r)
    except LogError:
        raise
    except Exception as e:
        _fail(path, _describe_exc(e))
    if rec.header is None:
        _fail(path, "missing header record")
    if rec.data_end is None:
        _fail(path, "missing data-end record (truncated data section)")
    if rec.stats is None:
        _fail(path, "summary has no statistics record")
    return rec


def _check_summary(path, rec: _Records) -> None:
    """The summary repeats the data section's schemas and channels, and its statistics
    count what the file holds."""
    for rid, r in rec.schemas.items():
        if rec.s_schemas.get(rid) != r:
            _fail(path, f"summary does not repeat schema {r.name!r} (id {rid})")
    for rid, r in rec.channels.items():
        if rec.s_channels.get(rid) != r:
            _fail(path, f"summary does not repeat channel {r.topic!r} (id {rid})")
    for rid, r in rec.s_channels.items():
        if r.schema_id and r.schema_id not in rec.s_schemas:
            _fail(path, f"channel {r.topic!r} refers to missing schema id {r.schema_id}")
        rec.messages.setdefault(rid, [])
    stats, messages = rec.stats, rec.messages

    def mismatch(what, stated, found):
        if stated != found:
            _fail(path, f"{what} count mismatch: the summary says {stated}, "
                        f"the file holds {found}")

    total = sum(len(m) for m in messages.values())
    mismatch("message", stats.message_count, total)
    for cid, msgs in messages.items():
        stated = stats.channel_message_counts.get(cid, 0)
        if stated != len(msgs):
            topic = (rec.s_channels if cid in rec.s_channels else rec.channels)[cid].topic
            _fail(path, f"message count mismatch on {topic!r}: the summary says "
                        f"{stated}, the file holds {len(msgs)}")
    extra = set(stats.channel_message_counts) - set(messages)
    if any(stats.channel_message_counts[c] for c in extra):
        _fail(path, f"summary statistics count messages on unknown channels {sorted(extra)}")
    mismatch("chunk", stats.chunk_count, rec.n_chunks)
    mismatch("chunk index", rec.n_chunks, len(rec.chunk_indexes))
    mismatch("metadata record", stats.metadata_count, rec.n_meta)
    mismatch("metadata index", rec.n_meta, len(rec.meta_indexes))
    mismatch("channel", stats.channel_count, len(rec.s_channels))
    mismatch("schema", stats.schema_count, len(rec.s_schemas))
    if total:
        times = [m.log_time for msgs in messages.values() for m in msgs]
        if (stats.message_start_time, stats.message_end_time) != (min(times), max(times)):
            _fail(path, "summary statistics time range does not match the messages")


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
