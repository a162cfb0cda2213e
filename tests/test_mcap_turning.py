"""The MCAP log of a turning walk (issue 13 point 6): /tf carries the pose with the heading as a
quaternion, /scene the robot at its pose, the path walked so far as a line strip and the waypoints,
and the whole log validates against the Foxglove schemas.  The walk is the turning plant of
DESIGN 2b under a fixed command script (tests/conftest_turning.py)."""

import json
import math

import pytest
from conftest_turning import FALL_STEP, WAYPOINTS, assert_log_validates, run_turning_log
from mcap.reader import make_reader

from scenarios.mcaplog import (
    SCENE_SCALE,
    WalkedPath,
    frame_transform,
    heading_quaternion,
    minified,
    read_log,
    scene_update,
)
from scenarios.steps import GaitStep


@pytest.fixture(scope="module")
def turning(tmp_path_factory):
    path = tmp_path_factory.mktemp("turning") / "turning.mcap"
    result, cosim = run_turning_log(path)
    return path, result, cosim


def topic_messages(path, topic):
    with open(path, "rb") as f:
        return [(m.log_time, json.loads(m.data)) for _s, c, m in make_reader(f).iter_messages() if c.topic == topic]


def rotate_x_axis(q) -> tuple[float, float, float]:
    """Where the quaternion (x, y, z, w) turns the unit x axis: the first column of its matrix."""
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    return (1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y))


@pytest.mark.parametrize("heading, w, z", [
    (0.0, 1.0, 0.0),
    (math.pi / 2, math.sqrt(0.5), math.sqrt(0.5)),
    (math.pi, 0.0, 1.0),
    (-math.pi / 2, math.sqrt(0.5), -math.sqrt(0.5)),
    (2 * math.pi + math.pi / 2, -math.sqrt(0.5), -math.sqrt(0.5)),  # accumulated past a full turn
    (4 * math.pi, 1.0, 0.0),  # two full turns: the identity again
])
def test_heading_quaternion_for_known_headings(heading, w, z):
    q = heading_quaternion(heading)
    assert q["x"] == q["y"] == 0.0
    assert q["w"] == pytest.approx(w, abs=1e-15) and q["z"] == pytest.approx(z, abs=1e-15)
    assert math.hypot(q["w"], q["z"]) == pytest.approx(1.0, abs=1e-15)
    # The body's x axis (its walking direction) points along the heading in the world.
    ex = rotate_x_axis(q)
    assert ex == pytest.approx((math.cos(heading), math.sin(heading), 0.0), abs=1e-15)


def test_heading_zero_is_the_identity_exactly_and_the_straight_tf_is_unchanged():
    assert heading_quaternion(0.0) == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    # The /tf of a straight walk is what it was before the pose existed, byte for byte.
    assert minified(frame_transform(5_000_000_000, 37.5)) == (
        b'{"timestamp":{"sec":5,"nsec":0},"parent_frame_id":"world","child_frame_id":"body",'
        b'"translation":{"x":1.875,"y":0.0,"z":0.0},"rotation":{"x":0.0,"y":0.0,"z":0.0,"w":1.0}}')


def test_the_script_turns_falls_and_keeps_the_pose_through_the_fall(turning):
    _path, result, _cosim = turning
    steps = result.steps
    assert [s.step for s in steps if not s.stable] == [FALL_STEP]
    assert steps[FALL_STEP - 1].pose == steps[FALL_STEP - 2].pose
    headings = [s.heading for s in steps]
    assert headings[39] > 2 * math.pi  # more than a full left turn in the first 40 steps
    assert len({round(h, 12) for h in headings[40:55]}) == 1  # straight: the heading held
    assert headings[-1] < headings[55]  # then turning right


def test_tf_carries_the_pose_of_every_step_as_translation_and_quaternion(turning):
    path, result, _cosim = turning
    tfs = topic_messages(path, "/tf")
    assert len(tfs) == len(result.steps) + 1
    t0, first = tfs[0]
    assert t0 == 0 and first["translation"] == {"x": 0.0, "y": 0.0, "z": 0.0}
    assert first["rotation"] == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    prev = first["rotation"]
    for (t, tf), s in zip(tfs[1:], result.steps):
        assert t == s.t_ns
        assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "body")
        x, y, heading = s.pose
        assert tf["translation"] == {"x": x * SCENE_SCALE, "y": y * SCENE_SCALE, "z": 0.0}
        assert tf["rotation"] == {"x": 0.0, "y": 0.0, "z": math.sin(heading / 2), "w": math.cos(heading / 2)}
        # The heading is accumulated, so consecutive rotations never flip sign (short interpolation).
        assert prev["w"] * tf["rotation"]["w"] + prev["z"] * tf["rotation"]["z"] > 0.0
        prev = tf["rotation"]


def distance_to_strip(p, strip) -> float:
    best = math.inf
    for a, b in zip(strip, strip[1:]):
        ax, ay, px, py = b[0] - a[0], b[1] - a[1], p[0] - a[0], p[1] - a[1]
        t = max(0.0, min(1.0, (px * ax + py * ay) / (ax * ax + ay * ay))) if (ax or ay) else 0.0
        best = min(best, math.hypot(px - t * ax, py - t * ay))
    return best


def test_scene_draws_the_robot_at_its_pose_and_the_path_walked_so_far(turning):
    path, result, _cosim = turning
    scenes = topic_messages(path, "/scene")
    assert len(scenes) == len(result.steps) + 1
    walked = [(0.0, 0.0)] + [s.pose[:2] for s in result.steps]
    for n, (t, scene) in enumerate(scenes):
        robot, strip_entity, waypoints = scene["entities"]
        assert (robot["id"], robot["frame_id"], robot["frame_locked"]) == ("hexapod", "body", True)  # placed by /tf
        assert (strip_entity["id"], strip_entity["frame_id"]) == ("path", "world")
        assert strip_entity["timestamp"] == robot["timestamp"] == {"sec": t // 10**9, "nsec": t % 10**9}
        (line,) = strip_entity["lines"]
        assert line["type"] == 0  # LINE_STRIP
        strip = [(p["x"] / SCENE_SCALE, p["y"] / SCENE_SCALE) for p in line["points"]]
        # Starts at the origin, ends at the pose after step n, every point walked so far on it
        # (to the 0.1 mm of the drawing = 0.002 units), its vertices among those points.
        assert strip[0] == (0.0, 0.0)
        assert strip[-1] == pytest.approx(walked[n], abs=0.0021)
        if n:
            assert max(distance_to_strip(p, strip) for p in walked[:n + 1]) < 0.0021
        for v in strip:
            assert min(math.dist(v, p) for p in walked[:n + 1]) < 0.0021
        assert waypoints["id"] == "waypoints" and waypoints["frame_id"] == "world"
    # The final strip: every turning step is a vertex, the straight steps 41-55 one stretch, the
    # fall none.
    final = scenes[-1][1]["entities"][1]["lines"][0]["points"]
    assert len(final) == 1 + 40 + 1 + (80 - 55 - 1)


def test_scene_shows_the_waypoints_numbered_and_joined(turning, tmp_path):
    path, _result, _cosim = turning
    _t, scene = topic_messages(path, "/scene")[-1]
    wp = scene["entities"][2]
    want = [{"x": round(x * SCENE_SCALE, 4), "y": round(y * SCENE_SCALE, 4)} for x, y in WAYPOINTS]  # to 0.1 mm
    assert [{"x": s["pose"]["position"]["x"], "y": s["pose"]["position"]["y"]} for s in wp["spheres"]] == want
    assert [t["text"] for t in wp["texts"]] == ["1", "2", "3", "4"]
    (line,) = wp["lines"]
    assert line["type"] == 0 and [{"x": p["x"], "y": p["y"]} for p in line["points"]] == want
    meta = read_log(path)["metadata"]["hexgait"]
    assert json.loads(meta["path_waypoints"]) == [list(p) for p in WAYPOINTS] and meta["path_closed"] == "false"
    # A closed path is drawn as a loop; a scenario without a path has no waypoints entity.
    closed = tmp_path / "closed.mcap"
    run_turning_log(closed, closed=True)
    assert topic_messages(closed, "/scene")[-1][1]["entities"][2]["lines"][0]["type"] == 1  # LINE_LOOP
    none = tmp_path / "none.mcap"
    run_turning_log(none, waypoints=())
    assert [e["id"] for e in topic_messages(none, "/scene")[-1][1]["entities"]] == ["hexapod", "path"]
    assert "path_waypoints" not in read_log(none)["metadata"]["hexgait"]


def test_a_turning_log_validates_against_the_foxglove_schemas(turning, tmp_path):
    path, result, _cosim = turning
    seen = assert_log_validates(path)
    assert seen["/hexapod/step"] == len(result.steps) == 80
    assert seen["/tf"] == seen["/scene"] == 81
    closed = tmp_path / "closed.mcap"
    run_turning_log(closed, closed=True)
    assert assert_log_validates(closed)["/scene"] == 81


def test_step_messages_carry_the_pose_and_old_messages_read_as_straight(turning):
    path, result, _cosim = turning
    log = read_log(path)
    assert log["steps"] == result.steps
    assert all(s.world_x is not None for s in log["steps"])
    m = result.steps[10].to_message()
    assert (m["world_x"], m["world_y"], m["heading"]) == result.steps[10].pose
    # A log written before the pose existed: the step reads back as walking straight along X.
    for k in ("world_x", "world_y", "heading"):
        del m[k]
    old = GaitStep.from_message(m, result.steps[10].t_ns)
    assert old.world_x is None and old.pose == (old.x, 0.0, 0.0)


def test_the_same_turning_run_twice_gives_byte_identical_logs(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    run_turning_log(a)
    run_turning_log(b)
    assert a.read_bytes() == b.read_bytes()


def test_walked_path_merges_straight_stretches_only():
    p = WalkedPath()
    for k in range(1, 11):  # ten straight steps: one stretch
        p.add(5.0 * k, 0.0, 0.0)
    assert p.points == [(0.0, 0.0), (50.0, 0.0)]
    p.add(50.0, 0.0, 0.0)  # a fall: nothing
    assert p.points == [(0.0, 0.0), (50.0, 0.0)]
    p.add(54.0, 1.0, 0.4)  # a turning step: a new vertex
    p.add(57.0, 3.0, 0.8)  # and another
    p.add(60.0, 5.0, 0.8)  # straight at the new heading: a new stretch starts...
    p.add(63.0, 7.0, 0.8)  # ...and grows
    assert p.points == [(0.0, 0.0), (50.0, 0.0), (54.0, 1.0), (57.0, 3.0), (63.0, 7.0)]
    assert b"[" + p.points_bytes() + b"]" == minified(scene_update(0, (0.5,) * 6, (True,) * 6, (True,) * 6,
                                                                    path=p.points)["entities"][1]["lines"][0]["points"])


def test_a_library_path_scenario_end_to_end_log_scene_and_review(tmp_path_factory):
    """figure-eight from the library, through the runner's pure pursuit, on the in-process
    stand-in (one paper-mode network at v_d 0.5 under the lookahead policy, the turning Python
    plant): the log validates, names the scenario's waypoints, draws the walk; review measures
    what the runner measured, and draws the path."""
    import matplotlib.pyplot as plt

    from gait_controller.core.bank import NetworkRecord
    from gait_controller.core.learner import PAPER
    from gait_controller.training.loop import train
    from scenarios.review import format_review, review, review_figure
    from scenarios.runner import InProcessCoSimulation, run_scenario
    from scenarios.scenario import library_dir, load_scenario

    r = train(0.5, 0)
    assert r.converged
    bank = [NetworkRecord(r.network, 0.5, 0, r.steps, r.converged, PAPER)]
    sc = load_scenario(library_dir() / "figure-eight.toml")
    out = tmp_path_factory.mktemp("figure-eight") / "figure-eight.mcap"
    result = run_scenario(sc, InProcessCoSimulation(bank, policy="lookahead"), out=out)
    steps = result.steps
    summary = result.summary()
    assert max(abs(s.heading) for s in steps) > 1.0 and min(s.world_y for s in steps) < -20 < 20 < max(s.world_y for s in steps)

    seen = assert_log_validates(out)
    assert seen["/scene"] == seen["/tf"] == len(steps) + 1
    log = read_log(out)
    meta = log["metadata"]["hexgait"]
    assert json.loads(meta["path_waypoints"]) == [list(p) for p in sc.path_waypoints] and meta["path_closed"] == "true"
    assert log["metadata"]["hexgait_result"]["path_reached"] == str(summary["path_reached"]).lower()
    _t, scene = topic_messages(out, "/scene")[-1]
    robot, walked, waypoints = scene["entities"]
    strip = [(p["x"] / SCENE_SCALE, p["y"] / SCENE_SCALE) for p in walked["lines"][0]["points"]]
    assert max(distance_to_strip(s.pose[:2], strip) for s in steps) < 0.0021
    assert len(waypoints["spheres"]) == len(sc.path_waypoints) and waypoints["lines"][0]["type"] == 1  # closed

    rep = review(out)
    assert rep["max_path_error"] == summary["max_path_error"]  # one measure: the pursuit's polyline
    assert rep["path_reached"] == summary["path_reached"]
    assert (rep["pose"]["world_x"], rep["pose"]["world_y"], rep["pose"]["heading"]) == steps[-1].pose
    if summary["path_reached"] and len(steps) < sc.steps:
        assert "(the path's end was reached)" in format_review(rep) and "stopped early" not in format_review(rep)
    fig = review_figure(out)
    try:
        xy = fig.axes[-1]
        assert xy.get_aspect() == 1.0
        lines = {ln.get_label(): ln for ln in xy.lines}
        assert len(lines["waypoints"].get_xdata()) == len(sc.path_waypoints) + 1  # closed: back to the first
        assert list(lines["path walked"].get_ydata()) == [0.0] + [s.world_y for s in steps]
    finally:
        plt.close(fig)


@pytest.mark.parametrize("build", ["pythonfmu", "native"])
def test_the_turning_log_through_a_plant_fmu_is_the_in_process_log_byte_for_byte(fmus, native, build, turning, tmp_path):
    """The same command script through HexapodPlant.fmu (both builds): the same pose every step,
    bit for bit, so the same /tf, /scene and /hexapod/step, the very same MCAP bytes."""
    path, result, _cosim = turning
    out = tmp_path / f"{build}.mcap"
    fmu_result, _ = run_turning_log(out, plant_fmu=(fmus if build == "pythonfmu" else native)["HexapodPlant"])
    assert [s.pose for s in fmu_result.steps] == [s.pose for s in result.steps]
    assert fmu_result.steps[-1].heading > 2 * math.pi and not fmu_result.steps[FALL_STEP - 1].stable
    assert out.read_bytes() == path.read_bytes()
