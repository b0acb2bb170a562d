"""Sweep logs: :func:`write_sweep` stores a table of runs, one JSON message per
row with typed columns, and :func:`load_sweep` gives back the same frame."""
from __future__ import annotations

import json
import math
from typing import Optional

import numpy as np

from . import container
from .container import (
    FileIndex, SWEEP_FORMAT, SWEEP_SCHEMA, _canon, _channel,
    _dec_float, _enc_float, _fail, _ints, _layout, _layout_record, _merge_meta,
    _provenance, _unflatten, validate)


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

    return container.write_mcap(path, fill)


def load_sweep(path):
    """Read a sweep log: a DataFrame with the written columns, dtypes and row order.

    ``df.attrs["params"]`` holds the writer's ``meta``, ``df.attrs["provenance"]``
    the provenance record.  Raises :class:`~replication.engine.logs.LogError`.
    """
    return load_sweep_from(validate(path))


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


def load_sweep_from(info: FileIndex):
    """The sweep log of an already validated
    :class:`~replication.engine.logs.container.FileIndex` (``inspect --validate``
    validates once, then loads)."""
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
