"""Run logs: :func:`write_run` stores a :class:`~replication.engine.integrate.Result`
(observables, agents as ``foxglove.PointCloud``, velocity arrows as
``foxglove.SceneUpdate``, the run's cost integrals) and :func:`load_run` gives
back the same arrays bit for bit (file layout: the package docstring)."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import List, Optional

import numpy as np

from ..cost import Cost
from ..trajectory import Trajectory
from . import container
from .container import (
    FileIndex, OBSERVABLES_SCHEMA, POINTCLOUD_SCHEMA, RUN_FORMAT,
    SCENE_SCHEMA, _AXES, _MAX_T, _canon, _channel, _dec_float, _fail,
    _ints, _jsonable, _layout, _layout_record, _merge_meta, _provenance, _unflatten,
    validate)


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
    if not callable(getattr(result, "params", None)):
        raise ValueError(f"write_run needs a replication Result, got {type(result).__name__}")
    return write_arrays(path, result, result.params(), meta=meta)


def write_arrays(path, source, params: dict, *, meta: Optional[dict] = None) -> str:
    """:func:`write_run` of the arrays of ``source`` (a Result or a :class:`RunLog`)
    with the run parameters ``params`` (``logs.reencode`` writes a loaded log again)."""
    arrays, batched, B, T, N, d = _check_result(source)
    params = _jsonable(params, "result.params()")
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

    return container.write_mcap(path, fill)


# --------------------------------------------------------------------------- loading runs

@dataclass(frozen=True)
class RunLog(Trajectory):
    """A run log read back by :func:`load_run`: the arrays of the Result written
    (:class:`~replication.engine.trajectory.Trajectory`), bit for bit.

    ``params`` holds the run parameters and the writer's ``meta`` (decoded JSON),
    ``meta`` only the latter, ``provenance`` the provenance record, ``path`` the file.
    """

    params: dict
    meta: dict
    provenance: dict
    path: str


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

    Raises :class:`~replication.engine.logs.LogError` (naming the file and the problem) for
    a file that is not such a log, is truncated or corrupt (any CRC), or lacks any step.
    """
    return load_run_from(validate(path))


def load_run_from(info: FileIndex) -> RunLog:
    """The run log of an already validated
    :class:`~replication.engine.logs.container.FileIndex` (``inspect --validate``
    validates once, then loads)."""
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
