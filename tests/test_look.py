"""Issue 15, item 9: looking at a run.  The Foxglove layout parses and names only topics
and fields the run logs have; the velocity arrows point along v with length |v|; the
animation has one frame per drawn step and is reproducible."""
import json

import numpy as np
import pytest
from PIL import Image

import replication as rp
from replication import cli, logs

LAYOUT = logs.FOXGLOVE_LAYOUT


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    x, v = rp.initial_conditions(seed=2, batch=None, N=6, d=2, X0=0.5, V0=0.3)
    res = rp.simulate(x, v, rp.controls.Total(0.5), dt=0.05, t_end=1.0, save_every=2)
    path = tmp_path_factory.mktemp("look") / "run.mcap"
    logs.write_run(str(path), res)
    return path, res


def _topics(path):
    info = logs.read_index(str(path))
    return {c.topic: info.schemas[c.schema_id].name for c in info.channels.values()}


def test_layout_names_only_topics_the_logs_have(run_log):
    path, _ = run_log
    layout = json.loads(LAYOUT.read_text())
    panels = layout["configById"]
    assert {layout["layout"]["first"], layout["layout"]["second"]} == set(panels)
    three_d = [c for k, c in panels.items() if k.startswith("3D!")]
    plots = [c for k, c in panels.items() if k.startswith("Plot!")]
    assert len(three_d) == 1 and len(plots) == 1
    have = _topics(path)
    assert set(three_d[0]["topics"]) == {"/agents", "/arrows"} <= set(have)
    assert have["/agents"] == "foxglove.PointCloud" and have["/arrows"] == "foxglove.SceneUpdate"
    assert three_d[0]["topics"]["/agents"]["colorField"] in ("x", "y", "vx", "vy")
    # the Plot panel: X(t) and V(t) of /observables, on a log scale (log10 modifier)
    series = [p["value"] for p in plots[0]["paths"]]
    assert series == ["/observables.X.@log10", "/observables.V.@log10"]
    fields = json.loads(logs.read_index(str(path)).schemas[
        next(c.schema_id for c in logs.read_index(str(path)).channels.values()
             if c.topic == "/observables")].data)["properties"]
    for s in series:
        topic, field, modifier = s.split(".")
        assert topic in have and field in fields and modifier == "@log10"


def _rotate(q, p):
    """Rotate the vector p by the unit quaternion q = (x, y, z, w)."""
    u, w = np.array(q[:3]), q[3]
    return p + 2 * w * np.cross(u, p) + 2 * np.cross(u, np.cross(u, p))


def test_arrows_point_along_the_velocities(run_log):
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    path, res = run_log
    info = logs.validate(str(path))
    ch = next(c for c in info.channels.values() if c.topic == "/arrows")
    msgs = sorted(info.messages[ch.id], key=lambda m: m.sequence)
    assert len(msgs) == res.t.size
    for s, m in enumerate(msgs):
        ent = SceneUpdate.FromString(m.data).entities[0]
        assert ent.frame_id == "world" and len(ent.arrows) == 6
        for i, a in enumerate(ent.arrows):
            o = a.pose.orientation
            direction = _rotate((o.x, o.y, o.z, o.w), np.array([1.0, 0.0, 0.0]))
            v = np.append(res.v[s, i], 0.0)
            speed = np.linalg.norm(v)
            np.testing.assert_allclose(direction * speed, v, atol=1e-12)
            np.testing.assert_allclose(a.shaft_length + a.head_length, speed, rtol=1e-12)
            p = a.pose.position
            assert (p.x, p.y, p.z) == (res.x[s, i, 0], res.x[s, i, 1], 0.0)


def test_antiparallel_velocity_arrow():
    pos, quat, length = logs.runs._arrow_frames(np.zeros((1, 1, 3)), np.array([[[-2.0, 0, 0]]]))
    np.testing.assert_allclose(_rotate(quat[0, 0], np.array([1.0, 0, 0])), [-1.0, 0, 0],
                               atol=1e-15)
    assert length[0, 0] == 2.0


def test_inspect_validate_accepts_the_arrows(run_log, capsys):
    path, _ = run_log
    assert cli.main(["inspect", str(path), "--validate"]) == 0
    out = capsys.readouterr().out
    assert "/arrows" in out and "foxglove.SceneUpdate" in out and "\nOK" in out


def test_a_damaged_arrow_message_is_detected(run_log, tmp_path):
    path, res = run_log
    bad = tmp_path / "bad.mcap"
    # rewrite the log with one arrow missing from the first SceneUpdate
    real = logs.runs._scene_bytes

    def short(pos, quat, length, ns):
        return real(pos[:-1], quat[:-1], length[:-1], ns) if ns == 0 else real(pos, quat, length, ns)
    logs.runs._scene_bytes = short
    try:
        logs.write_run(str(bad), res)
    finally:
        logs.runs._scene_bytes = real
    with pytest.raises(logs.LogError, match="arrows"):
        logs.load_run(str(bad))


@pytest.mark.parametrize("every, frames", [(1, 11), (3, 5)])   # steps 0,3,6,9 and the last
def test_animation_has_one_frame_per_drawn_step(run_log, tmp_path, capsys, every, frames):
    path, res = run_log
    assert res.t.size == 11
    gif = tmp_path / "run.gif"
    assert cli.main(["animate", str(path), "--out", str(gif), "--every", str(every)]) == 0, \
        capsys.readouterr().err
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == frames
    again = tmp_path / "again.gif"
    assert cli.main(["animate", str(path), "--out", str(again), "--every", str(every)]) == 0
    assert again.read_bytes() == gif.read_bytes()


def test_animate_refuses_a_log_without_states(tmp_path, capsys):
    x, v = rp.initial_conditions(seed=2, batch=None, N=4, d=2, X0=0.5, V0=0.3)
    res = rp.simulate(x, v, dt=0.05, t_end=0.5, store="observables")
    path = tmp_path / "obs.mcap"
    logs.write_run(str(path), res)
    assert "/arrows" not in _topics(path)          # no states, no arrows
    for argv, word in ((["--out", str(tmp_path / "a.gif")], "final state"),
                       (["--out", str(tmp_path / "a.png")], ".gif"),
                       (["--out", str(tmp_path / "a.gif"), "--run", "3"], "final state")):
        assert cli.main(["animate", str(path), *argv]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and word in err, err
