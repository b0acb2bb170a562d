"""Run and sweep logs (replication.logs) and ``python -m replication inspect``."""
import json
import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, strategies as st
from hypothesis.extra import numpy as hnp

import replication as r
from replication import logs
from replication.integrate import Result
from replication.logs import LogError, load_run, load_sweep, write_run, write_sweep

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# ----------------------------------------------------------------------------- helpers

EXTREMES = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
            -1.7976931348623157e308, 1e-300, -1e300, 0.1, 1 / 3]
finite = st.floats(allow_nan=False, allow_infinity=False, width=64) | st.sampled_from(EXTREMES)
times = st.floats(0.0, 1e6, allow_nan=False) | st.sampled_from([0.0, -0.0, 5e-324, 1e-12, 1e6])


def same(a, b):
    """Same shape, dtype and bits."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and \
        np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()


def assert_same_run(log, res):
    assert log.batched == res.batched
    for name in ("t", "X", "V", "vbar", "x_final", "v_final"):
        assert same(getattr(log, name), getattr(res, name)), name
    for name in ("x", "v"):
        if getattr(res, name) is None:
            assert getattr(log, name) is None
        else:
            assert same(getattr(log, name), getattr(res, name)), name


def synthetic(B=None, T=3, N=4, d=2, store=True, seed=0):
    rng = np.random.default_rng(seed)
    lead = () if B is None else (B,)
    x, v = rng.standard_normal(lead + (T, N, d)), rng.standard_normal(lead + (T, N, d))
    return Result(t=np.arange(T) * 0.1, x=x if store else None, v=v if store else None,
                  X=rng.random(lead + (T,)), V=rng.random(lead + (T,)),
                  vbar=rng.standard_normal(lead + (T, d)),
                  x_final=x[..., -1, :, :].copy(), v_final=v[..., -1, :, :].copy(),
                  control=r.controls.Total(1.0), kernel=r.kernels.CuckerSmale(1.0), dt=0.1)


@st.composite
def results(draw):
    B = draw(st.sampled_from([None, 1, 2, 3]))
    T, N, d = draw(st.integers(1, 5)), draw(st.integers(2, 6)), draw(st.integers(1, 3))
    store = draw(st.booleans())
    lead = () if B is None else (B,)

    def arr(shape):
        return draw(hnp.arrays(np.float64, shape, elements=finite))

    t = np.sort(draw(hnp.arrays(np.float64, T, elements=times)))
    x, v = arr(lead + (T, N, d)), arr(lead + (T, N, d))
    xf, vf = ((x[..., -1, :, :].copy(), v[..., -1, :, :].copy()) if store
              else (arr(lead + (N, d)), arr(lead + (N, d))))
    return Result(t=t, x=x if store else None, v=v if store else None, X=arr(lead + (T,)),
                  V=arr(lead + (T,)), vbar=arr(lead + (T, d)), x_final=xf, v_final=vf,
                  control=r.controls.Total(1.0), kernel=r.kernels.CuckerSmale(1.0),
                  dt=draw(st.sampled_from([0.05, 0.1, 1e-3])),
                  save_every=draw(st.integers(1, 3)))


@pytest.fixture(scope="module")
def good_log(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("logs") / "run.mcap")
    write_run(path, synthetic(B=2, T=40, N=5, d=2), meta={"seed": 3, "experiment": "test"})
    return path


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "replication", *args], capture_output=True,
                          text=True, cwd=REPO, timeout=120)


# ----------------------------------------------------------------------------- round trips

@given(res=results(), seed=st.integers(0, 2**63), name=st.text(max_size=8))
def test_round_trip_is_bit_exact(tmp_path_factory, res, seed, name):
    path = str(tmp_path_factory.mktemp("rt") / "run.mcap")
    meta = {"seed": seed, "experiment": name, "X0": 1.0, "V0": -0.0, "tags": [1, "a"]}
    write_run(path, res, meta=meta)
    log = load_run(path)
    assert_same_run(log, res)
    assert log.params == json.loads(json.dumps({**res.params(), **meta}))
    assert log.meta == meta
    assert math.copysign(1.0, log.params["V0"]) == -1.0
    assert log.provenance["version"] == r.__version__


def test_round_trip_of_a_simulation(tmp_path):
    x, v = r.initial_conditions(0, 3, 5, 2, 1.0, 0.5)
    res = r.simulate(x, v, r.controls.Total(1.0), t_end=1.0, dt=0.05)
    write_run(tmp_path / "batch.mcap", res, meta={"seed": 0, "X0": 1.0, "V0": 0.5})
    log = load_run(tmp_path / "batch.mcap")
    assert_same_run(log, res)
    assert log.params["control"] == {"name": "Total", "gamma": 1.0}
    assert log.params["batch"] == 3 and log.params["seed"] == 0
    # single run, observables only
    res1 = r.simulate(x[0], v[0], r.controls.Total(1.0), t_end=1.0, dt=0.05,
                      store="observables")
    write_run(tmp_path / "obs.mcap", res1)
    log1 = load_run(tmp_path / "obs.mcap")
    assert_same_run(log1, res1)
    assert log1.x is None and not log1.batched


def test_writer_rejects_malformed_input(tmp_path):
    res = synthetic()
    with pytest.raises(ValueError, match="clash"):
        write_run(tmp_path / "a.mcap", res, meta={"dt": 1})
    with pytest.raises(ValueError, match="JSON"):
        write_run(tmp_path / "a.mcap", res, meta={"f": object()})
    bad = Result(**{**res.__dict__, "t": -res.t - 1})
    with pytest.raises(ValueError, match="result.t"):
        write_run(tmp_path / "a.mcap", bad)
    assert os.listdir(tmp_path) == []


# ----------------------------------------------------------------------------- determinism

DETERMINISM_SCRIPT = textwrap.dedent("""
    import sys, replication as r, replication.logs as L
    x, v = r.initial_conditions(7, 2, 4, 3, 1.0, 0.5)
    res = r.simulate(x, v, r.controls.Total(0.5), t_end=0.5, dt=0.05, backend="numpy")
    L.write_run(sys.argv[1], res, meta={"seed": 7, "name": "det"})
    L.write_sweep(sys.argv[2], [{"seed": 7, "V_final": float(res.V[0, -1]), "ok": True},
                                {"seed": 8, "V_final": float("nan"), "ok": False}],
                  meta={"grid": [1, 2]})
""")


def test_files_are_byte_identical_across_processes(tmp_path):
    out = []
    for i in range(2):
        d = tmp_path / f"p{i}"
        d.mkdir()
        subprocess.run([sys.executable, "-c", DETERMINISM_SCRIPT, str(d / f"run{i}.mcap"),
                        str(d / f"sweep{i}.mcap")], check=True, cwd=REPO, timeout=120)
        out.append(((d / f"run{i}.mcap").read_bytes(), (d / f"sweep{i}.mcap").read_bytes()))
    assert out[0][0] == out[1][0]
    assert out[0][1] == out[1][1]


# ----------------------------------------------------------------------------- bad files

def test_truncated_files_raise(good_log, tmp_path):
    data = open(good_log, "rb").read()
    n = len(data)
    for cut in sorted({0, 1, 7, 8, 9, 30, 100, n // 3, n // 2, n - 200, n - 38, n - 37,
                       n - 20, n - 9, n - 8, n - 1}):
        p = str(tmp_path / f"cut{cut}.mcap")
        with open(p, "wb") as f:
            f.write(data[:cut])
        with pytest.raises(LogError) as e:
            load_run(p)
        assert p in str(e.value)
        assert isinstance(e.value, ValueError)
    assert "truncated" in str(e.value)


def test_bit_flip_inside_a_chunk_raises(good_log, tmp_path):
    from mcap.reader import make_reader
    with open(good_log, "rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[0]
    data = bytearray(open(good_log, "rb").read())
    pos = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[pos] ^= 0x10
    p = str(tmp_path / "flipped.mcap")
    open(p, "wb").write(data)
    with pytest.raises(LogError, match="CRC mismatch|corrupt") as e:
        load_run(p)
    assert p in str(e.value)
    # without a data-section CRC (other writers' default) the chunk CRC catches it
    from mcap.writer import CompressionType, Writer
    plain = tmp_path / "plain.mcap"
    with open(plain, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE)
        w.start()
        ch = w.register_channel("/c", "json", w.register_schema("s", "jsonschema", b"{}"))
        w.add_message(ch, log_time=0, publish_time=0, data=b'{"a": 1.0}' * 10)
        w.finish()
    logs.validate(plain)
    data = bytearray(plain.read_bytes())
    pos = data.index(b'{"a": 1.0}') + 3
    data[pos] ^= 0x01
    plain.write_bytes(bytes(data))
    with pytest.raises(LogError, match="CRC mismatch in Chunk") as e:
        logs.validate(plain)
    assert str(plain) in str(e.value)


@pytest.fixture(scope="module")
def small_log(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("small") / "small.mcap")
    write_run(path, synthetic(B=None, T=3, N=2, d=1), meta={"seed": 1})
    return path, open(path, "rb").read()


@given(data=st.data())
def test_any_single_bit_flip_or_truncation_is_detected(small_log, tmp_path_factory, data):
    path, raw = small_log
    buf = bytearray(raw)
    if data.draw(st.booleans(), label="flip"):
        pos = data.draw(st.integers(0, len(raw) - 1), label="byte")
        buf[pos] ^= 1 << data.draw(st.integers(0, 7), label="bit")
    else:
        buf = buf[:data.draw(st.integers(0, len(raw) - 1), label="cut")]
    p = str(tmp_path_factory.mktemp("bad") / "bad.mcap")
    open(p, "wb").write(buf)
    with pytest.raises(LogError) as e:
        load_run(p)
    assert str(e.value).startswith(p + ": ")


def test_foreign_files_raise(tmp_path, good_log):
    png = tmp_path / "image.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4)
    noise = tmp_path / "noise.mcap"
    noise.write_bytes(np.random.default_rng(0).bytes(5000))
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    for p in (png, noise, empty):
        with pytest.raises(LogError, match="magic|empty") as e:
            load_run(p)
        assert str(p) in str(e.value)
    with pytest.raises(LogError, match="no such file"):
        load_run(tmp_path / "missing.mcap")
    # a valid MCAP file that is not a replication log
    from mcap.writer import Writer
    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start()
        ch = w.register_channel("/chatter", "json", w.register_schema("s", "jsonschema", b"{}"))
        w.add_message(ch, log_time=0, publish_time=0, data=b"{}")
        w.finish()
    with pytest.raises(LogError, match="layout"):
        load_run(other)
    with pytest.raises(LogError, match="not a replication.sweep/1 log"):
        load_sweep(good_log)


def test_missing_step_or_channel_is_detected(tmp_path, monkeypatch):
    from mcap.writer import Writer
    real = Writer.add_message

    def skip_step_1(self, channel_id, log_time, data, publish_time, sequence=0):
        if sequence != 1 or channel_id != 1:
            real(self, channel_id, log_time, data, publish_time, sequence)

    monkeypatch.setattr(Writer, "add_message", skip_step_1)
    p = str(tmp_path / "gap.mcap")
    write_run(p, synthetic(T=3))
    monkeypatch.undo()
    logs.validate(p)  # a well-formed MCAP file ...
    with pytest.raises(LogError, match="missing steps \\[1\\]") as e:
        load_run(p)  # ... but not a complete run log
    assert p in str(e.value)


def test_interrupted_write_leaves_no_file(tmp_path, monkeypatch):
    from mcap.writer import Writer
    real, calls = Writer.add_message, []

    def crash(self, *a, **k):
        calls.append(1)
        if len(calls) > 5:
            raise KeyboardInterrupt("simulated interrupt")
        return real(self, *a, **k)

    monkeypatch.setattr(Writer, "add_message", crash)
    p = tmp_path / "run.mcap"
    with pytest.raises(KeyboardInterrupt):
        write_run(p, synthetic(T=10))
    assert os.listdir(tmp_path) == []
    # an existing log is left untouched by a failed overwrite
    monkeypatch.undo()
    write_run(p, synthetic(T=10, seed=1))
    before = p.read_bytes()
    monkeypatch.setattr(Writer, "add_message", crash)
    with pytest.raises(KeyboardInterrupt):
        write_run(p, synthetic(T=10, seed=2))
    assert os.listdir(tmp_path) == ["run.mcap"] and p.read_bytes() == before


# ----------------------------------------------------------------------------- plain decoding

def test_plain_mcap_and_protobuf_decoding_gives_the_same_arrays(good_log):
    """Read a log with only ``mcap``, ``google.protobuf`` and ``json`` (as in the docs)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    from mcap.reader import make_reader

    classes, clouds, obs, meta = {}, {}, {}, {}
    with open(good_log, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for m in reader.iter_metadata():
            meta[m.name] = m.metadata
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            run = channel.topic.split("/")[2]
            if channel.topic.endswith("/arrows"):     # velocity arrows, derived from v
                assert schema.name == "foxglove.SceneUpdate"
                continue
            if schema.encoding == "protobuf":
                if schema.id not in classes:
                    pool = descriptor_pool.DescriptorPool()
                    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
                    for fd in fds.file:  # dependencies come first
                        pool.Add(fd)
                    classes[schema.id] = message_factory.GetMessageClass(
                        pool.FindMessageTypeByName(schema.name))
                pc = classes[schema.id].FromString(message.data)
                assert [fl.name for fl in pc.fields] == ["x", "y", "vx", "vy"]
                assert pc.frame_id == "world" and pc.point_stride == 32
                clouds.setdefault(run, {})[message.sequence] = np.frombuffer(
                    pc.data, "<f8").reshape(-1, 4)
            else:
                obs.setdefault(run, {})[message.sequence] = json.loads(message.data)
    log = load_run(good_log)
    runs = sorted(clouds)
    assert runs == ["0000", "0001"]
    pts = np.stack([np.stack([clouds[b][s] for s in sorted(clouds[b])]) for b in runs])
    assert same(pts[..., :2], log.x) and same(pts[..., 2:], log.v)
    for key in ("X", "V", "vbar"):
        plain = np.array([[obs[b][s][key] for s in sorted(obs[b])] for b in runs])
        assert same(plain, getattr(log, key))
    assert same(np.array([obs["0000"][s]["t"] for s in sorted(obs["0000"])]), log.t)
    assert json.loads(meta["params"]["control.gamma"]) == 1.0
    assert json.loads(meta["params"]["seed"]) == 3


# ----------------------------------------------------------------------------- sweeps

def test_sweep_round_trip_with_mixed_dtypes(tmp_path):
    df = pd.DataFrame({
        "X0": [1.0, 0.5, 2.0, 1e300],
        "V0": [-0.0, 5e-324, float("inf"), -float("inf")],
        "seed": np.array([0, 1, -2, 2**62], dtype=np.int64),
        "n32": np.array([1, 2, 3, 4], dtype=np.int32),
        "big": np.array([0, 1, 2, 2**64 - 1], dtype=np.uint64),
        "f32": np.array([0.1, -0.0, 3.5, 1e30], dtype=np.float32),
        "V_final": [1 / 3, float("nan"), 0.1, 2.0],
        "consensus": [True, False, True, False],
        "reason": ["V<eps", "timeout", "ünïcode \"q\"", None],
        "t_decided": [1.25, float("nan"), 3.0, 0.0],
        "maybe": pd.array([1, None, 3, 4], dtype="Int64"),
    })
    p = tmp_path / "sweep.mcap"
    write_sweep(p, df, meta={"experiment": "fig3", "grid": {"X0": [0.5, 1.0]}})
    back = load_sweep(p)
    pd.testing.assert_frame_equal(back, df)
    for c in df.columns:
        if df[c].dtype.kind == "f":
            assert same(back[c].to_numpy(), df[c].to_numpy()), c
    assert back.attrs["params"] == {"experiment": "fig3", "grid": {"X0": [0.5, 1.0]}}
    assert back.attrs["provenance"]["format"] == "replication.sweep/1"


@given(rows=st.lists(st.fixed_dictionaries({
    "X0": finite, "seed": st.integers(-2**63, 2**63 - 1), "consensus": st.booleans(),
    "reason": st.text(max_size=5), "t_decided": st.floats(width=64)}), max_size=6))
def test_sweep_round_trip_from_records(tmp_path_factory, rows):
    p = tmp_path_factory.mktemp("sw") / "sweep.mcap"
    write_sweep(p, rows)
    back = load_sweep(p)
    expected = pd.DataFrame(rows)
    assert list(back.columns) == list(expected.columns)
    assert list(back.dtypes) == list(expected.dtypes)
    pd.testing.assert_frame_equal(back, expected)
    for c in ("X0", "t_decided"):
        if c in expected:
            a, b = back[c].to_numpy(), expected[c].to_numpy()
            nan = np.isnan(b)
            assert same(a[~nan], b[~nan]) and np.isnan(a[nan]).all()


def test_empty_sweep(tmp_path):
    p = tmp_path / "empty.mcap"
    df = pd.DataFrame({"a": pd.Series([], dtype=float), "b": pd.Series([], dtype=bool)})
    write_sweep(p, df)
    pd.testing.assert_frame_equal(load_sweep(p), df)


# ----------------------------------------------------------------------------- CLI

def test_cli_inspect(good_log, tmp_path):
    ok = run_cli("inspect", good_log)
    assert ok.returncode == 0, ok.stderr
    for text in ("/run/0001/agents", "foxglove.PointCloud", "replication.Observables",
                 "40", "config_sha256", "control.gamma = 1.0", "seed = 3"):
        assert text in ok.stdout
    val = run_cli("inspect", good_log, "--validate")
    assert val.returncode == 0, val.stderr
    assert val.stdout.strip().splitlines()[-1] == "OK"

    data = bytearray(open(good_log, "rb").read())
    data[len(data) // 2] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    res = run_cli("inspect", str(bad), "--validate")
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and str(bad) in res.stderr
    assert "Traceback" not in res.stderr

    trunc = tmp_path / "trunc.mcap"
    trunc.write_bytes(bytes(data[:1000]))
    res = run_cli("inspect", str(trunc))
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "truncated" in res.stderr and str(trunc) in res.stderr


def test_cli_usage_errors():
    res = run_cli("frobnicate")
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and "inspect" in res.stderr
    from replication import cli
    assert cli.main([]) == 2
    assert cli.main(["inspect"]) == 2
    assert cli.main(["inspect", "a", "b"]) == 2


def test_cli_main_in_process(good_log, capsys):
    from replication import cli
    assert cli.main(["inspect", good_log, "--validate"]) == 0
    assert capsys.readouterr().out.strip().endswith("OK")
    assert cli.main(["inspect", os.devnull]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and os.devnull in err[0]
