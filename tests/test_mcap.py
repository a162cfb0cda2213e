"""The MCAP log (scenarios/mcaplog.py), written by the runner from an in-process co-simulation
(plant_models + bank networks, the stand-in for the FMUs): schemas, times, NaN, determinism,
failed and interrupted runs, and the scene geometry of DESIGN section 2."""

import json
import math

import jsonschema
import pytest
from mcap.reader import make_reader

from gait_controller.core.bank import NetworkRecord
from gait_controller.core.learner import PAPER
from gait_controller.core.reward import reward
from gait_controller.training.loop import train
from scenarios.mcaplog import (
    HIP_X,
    LAYOUT_PATH,
    STANCE_COLOR,
    SWING_COLOR,
    foot_positions,
    read_log,
    scene_update,
    schemas,
)
from scenarios.runner import InProcessCoSimulation, RunError, run_scenario
from scenarios.scenario import loads_scenario

SCENARIO = """
name = "mcap-test"
description = "two speeds and a leg fault"
steps = 90
faults = [[70, 2, false], [80, 2, true]]
[speed]
steps = [[1, 0.8], [41, 0.4]]
[controller]
seed = 7
[expect]
max_falls = 100
[[expect.segment]]
at = 60
gait = "tetrapod-like"
"""


@pytest.fixture(scope="module")
def bank():
    """Two converged paper-mode networks that walk from the plant's start state."""
    out = []
    for v_d, seed in ((0.8, 0), (0.4, 1)):
        r = train(v_d, seed)
        assert r.converged
        out.append(NetworkRecord(r.network, v_d, seed, r.steps, r.converged, PAPER))
    return out


@pytest.fixture(scope="module")
def logged(bank, tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    sc = loads_scenario(SCENARIO, "mcap-test.toml")
    result = run_scenario(sc, InProcessCoSimulation(bank), out=path)
    return path, result


def messages(path):
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            yield schema, channel, message


def no_nan(text: str):
    def refuse(c):
        raise AssertionError(f"non-finite constant {c} in a message")

    return json.loads(text, parse_constant=refuse)


def test_every_message_validates_against_its_schema_and_has_no_nan(logged):
    path, _ = logged
    want = schemas()
    validators = {topic: jsonschema.Draft202012Validator(s) for topic, s in want.items()}
    seen = {}
    for schema, channel, message in messages(path):
        assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
        # The embedded schema is the shipped one (minified), named as Foxglove expects.
        assert json.loads(schema.data) == want[channel.topic]
        assert schema.name == want[channel.topic]["title"]
        msg = no_nan(message.data.decode())
        validators[channel.topic].validate(msg)
        seen[channel.topic] = seen.get(channel.topic, 0) + 1
    assert seen["/hexapod/step"] == 90
    assert seen["/tf"] == seen["/scene"] == 91  # t = 0 plus every step
    assert seen["/log"] >= 4
    assert {"foxglove.SceneUpdate", "foxglove.FrameTransform", "foxglove.Log"} <= {s["title"] for s in want.values()}


def test_a_straight_run_logs_its_pose_as_x_and_its_tf_unrotated(logged):
    """DESIGN 2b: walking straight, world_x = x, world_y = heading = 0; /tf has no rotation and the
    path strip is one stretch from the origin to the body."""
    path, result = logged
    assert [s.pose for s in result.steps] == [(s.x, 0.0, 0.0) for s in result.steps]
    assert all(s.world_x is not None for s in read_log(path)["steps"])
    last = None
    for _s, channel, message in messages(path):
        m = json.loads(message.data)
        if channel.topic == "/tf":
            assert m["rotation"] == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0} and m["translation"]["y"] == 0.0
        elif channel.topic == "/scene":
            last = m
    assert [e["id"] for e in last["entities"]] == ["hexapod", "path"]
    strip = last["entities"][1]["lines"][0]["points"]
    assert [(p["x"], p["y"]) for p in strip] == [(0.0, 0.0), (round(result.steps[-1].x * 0.05, 4), 0.0)]


def test_log_times_are_simulation_time_and_never_decrease(logged):
    path, _ = logged
    last = -1
    for _s, channel, message in messages(path):  # file order, not sorted by the reader
        assert message.log_time >= last
        assert message.publish_time == message.log_time
        last = message.log_time
        if channel.topic == "/hexapod/step":
            m = json.loads(message.data)
            assert message.log_time == m["step"] * 1_000_000_000  # gait step n ends at n * T
            assert m["t"] == m["step"] * 1.0
    assert last == 90 * 1_000_000_000


def test_sequence_numbers_count_1_2_3_per_channel(logged):
    path, _ = logged
    seqs: dict[str, list[int]] = {}
    for _s, channel, message in messages(path):  # file order = write order
        seqs.setdefault(channel.topic, []).append(message.sequence)
    assert set(seqs) == {"/hexapod/step", "/tf", "/scene", "/log"}
    for topic, got in seqs.items():
        assert got == list(range(1, len(got) + 1)), topic


def test_step_messages_carry_the_closed_loop(logged):
    """v_cmd, decided_by and applied ride along in /hexapod/step (the in-process stand-in shows them)."""
    path, _ = logged
    steps = read_log(path)["steps"]
    assert [s.applied for s in steps] == [s.step for s in steps]
    assert all(s.v_cmd == s.v_d for s in steps)  # no failure the policy knows of caps the speed here
    assert {s.decided_by for s in steps} <= {0, 1, 2, 3, 4, 5} and 1 in {s.decided_by for s in steps}


def test_step_messages_are_the_run_and_reward_is_eq13(logged):
    path, result = logged
    log = read_log(path)
    assert log["steps"] == result.steps
    prev_down = 6  # start: all legs down
    for s in log["steps"]:
        assert s.reward == reward(s.stable, s.dx, s.v_d, s.p)  # Eq. 13 from the logged step
        # legs down from the plant: the tried configuration if stable; after a fall the state is
        # unchanged (DESIGN 2), so the count of the configuration it stayed in.
        assert s.legs_down == (sum(s.stance) if s.stable else prev_down)
        prev_down = s.legs_down
        assert s.v_d == (0.8 if s.step <= 40 else 0.4)
        assert s.leg_ok[1] == (not 70 <= s.step < 80)
    falls = [s.falls for s in log["steps"]]
    assert falls == sorted(falls) and falls[-1] == sum(1 for s in log["steps"] if not s.stable)


def test_log_channel_names_speed_changes_faults_and_falls(logged):
    path, result = logged
    log = read_log(path)
    text = [(t, level, m) for t, level, m in log["logs"]]
    assert text[0][2].startswith("run 'mcap-test' started: 90 gait steps")
    assert (40_000_000_000, 2, "speed change at gait step 41: v_d 0.8 -> 0.4") in text
    assert (69_000_000_000, 3, "leg 2 failed at gait step 70 (leg_ok_2 = false)") in text
    assert (79_000_000_000, 2, "leg 2 restored at gait step 80 (leg_ok_2 = true)") in text
    # With this bank the 0.4 network, entered from the 0.8 gait's leg positions, stands still: the
    # log warns once, and the failed expectation is logged too.
    still = [(t, level, m) for t, level, m in text if "the robot stands still" in m]
    assert len(still) == 1 and still[0][1] == 3
    assert any(level == 3 and m.startswith("expectation failed: expect.segment[0] steps 41-69 (v_d 0.4) gait: gait standing")
               for _t, level, m in text)
    fall_lines = [m for _t, level, m in text if m.startswith("fall at gait step")]
    assert len(fall_lines) == sum(1 for s in result.steps if not s.stable) > 0
    assert text[-1][2].startswith("run finished: scenario mcap-test, steps 90")


def test_metadata_and_scenario_attachment(logged):
    path, _ = logged
    log = read_log(path)
    meta = log["metadata"]["hexgait"]
    assert meta["scenario"] == "mcap-test" and meta["seed"] == "7" and meta["steps"] == "90"
    assert meta["algorithm"] == "gauss-seidel" and meta["cosimulation"] == "in-process (no FMUs)"
    assert log["attachments"] == {"mcap-test.toml": SCENARIO.encode()}


def test_same_scenario_twice_gives_byte_identical_files(bank, tmp_path):
    sc = loads_scenario(SCENARIO, "mcap-test.toml")
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    run_scenario(sc, InProcessCoSimulation(bank), out=a)
    run_scenario(sc, InProcessCoSimulation(bank), out=b)
    assert a.read_bytes() == b.read_bytes()


class Failing:
    """Wraps a co-simulation and fails inside one gait step, as a crashing FMU would."""

    def __init__(self, inner, at: int, exc: BaseException):
        self.inner, self.at, self.exc = inner, at, exc
        self.metadata = inner.metadata

    def run(self, steps, inputs, on_start, on_step):
        def failing_inputs(k):
            if k == self.at:
                raise self.exc
            return inputs(k)

        self.inner.run(steps, failing_inputs, on_start, on_step)


def test_a_run_that_fails_midway_leaves_a_finished_log_that_says_what_failed(bank, tmp_path):
    path = tmp_path / "failed.mcap"
    sc = loads_scenario(SCENARIO, "mcap-test.toml")
    cosim = Failing(InProcessCoSimulation(bank), 25, RuntimeError("fmi2DoStep of HexapodPlant returned fmi2Error"))
    with pytest.raises(RunError, match="gait step 25") as info:
        run_scenario(sc, cosim, out=path)
    assert len(info.value.result.steps) == 24
    log = read_log(path)  # the summary section is there: the file was finished
    assert len(log["steps"]) == 24
    t, level, message = log["logs"][-1]
    assert level == 4  # ERROR
    assert message == ("co-simulation failed at gait step 25 (t = 24 s): RuntimeError: "
                       "fmi2DoStep of HexapodPlant returned fmi2Error")
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count > 0


def test_ctrl_c_also_leaves_a_finished_log(bank, tmp_path):
    path = tmp_path / "interrupted.mcap"
    sc = loads_scenario(SCENARIO, "mcap-test.toml")
    with pytest.raises(KeyboardInterrupt):
        run_scenario(sc, Failing(InProcessCoSimulation(bank), 10, KeyboardInterrupt()), out=path)
    log = read_log(path)
    assert len(log["steps"]) == 9
    assert log["logs"][-1][1:] == (4, "interrupted (Ctrl-C) after gait step 9 of 90")


def test_scene_geometry_follows_design_2():
    """Foot x = hip x + leglim * max_leglim - max_leglim / 2; hips at +12, 0, -12, -12, 0, +12."""
    assert HIP_X == (12.0, 0.0, -12.0, -12.0, 0.0, 12.0)
    feet = foot_positions((0.5,) * 6, (True,) * 6)
    assert [f[0] for f in feet] == [12.0, 0.0, -12.0, -12.0, 0.0, 12.0]
    assert [f[1] for f in feet] == [6.0, 6.0, 6.0, -6.0, -6.0, -6.0]
    feet = foot_positions((1.0, 0.0, 1.0, 1.0, 0.2, 1.0), (False, True, False, False, True, False))
    assert [f[0] for f in feet] == [17.0, -5.0, -7.0, -7.0, -3.0, 17.0]
    assert [f[2] > 0 for f in feet] == [True, False, True, True, False, True]  # swing feet lifted

    stance = (True, False, True, False, True, False)
    msg = scene_update(3_000_000_000, (0.6, 1.0, 0.6, 1.0, 0.6, 1.0), stance, (True,) * 6)
    jsonschema.validate(msg, schemas()["/scene"])
    (entity,) = msg["entities"]
    assert entity["frame_id"] == "body" and entity["timestamp"] == {"sec": 3, "nsec": 0}
    feet_spheres = entity["spheres"][:6]
    assert [s["color"] == STANCE_COLOR for s in feet_spheres] == list(stance)
    assert [s["color"] == SWING_COLOR for s in feet_spheres] == [not s for s in stance]
    polygon = [ln for ln in entity["lines"] if ln["type"] == 1]
    assert len(polygon) == 1 and len(polygon[0]["points"]) == 3  # the tripod's support triangle


def test_shipped_layout_shows_gait_diagram_plots_3d_and_log():
    layout = json.loads(LAYOUT_PATH.read_text())
    panels = layout["configById"]
    st = [v for k, v in panels.items() if k.startswith("StateTransitions!")]
    assert [p["value"] for p in st[0]["paths"]] == [f"/hexapod/step.p_{i}" for i in range(1, 7)]
    plotted = {p["value"] for k, v in panels.items() if k.startswith("Plot!") for p in v["paths"]}
    assert {"/hexapod/step.v_d", "/hexapod/step.dx", "/hexapod/step.x"} <= plotted
    assert any(k.startswith("3D!") for k in panels) and any(k.startswith("RosOut!") for k in panels)

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    # Every path the layout plots is a field of the step schema.
    fields = set(schemas()["/hexapod/step"]["properties"])
    for value in plotted | {p["value"] for p in st[0]["paths"]}:
        assert value.split(".", 1)[1] in fields
    assert not math.isnan(layout["playbackConfig"]["speed"])


def test_shipped_layout_has_a_3d_view_that_follows_the_robot_and_plots_the_pose():
    """Issue 13 point 6: a 3D panel riding with the robot (its /tf child frame, turning with it)
    showing /scene and /tf; the X-Y path and the heading as plots of /hexapod/step fields."""
    from scenarios.mcaplog import frame_transform

    panels = json.loads(LAYOUT_PATH.read_text())["configById"]
    follow = panels["3D!follow"]
    assert follow["followMode"] == "follow-pose"
    assert follow["followTf"] == frame_transform(0, 0.0)["child_frame_id"] == "body"
    assert all(follow["topics"][t]["visible"] for t in ("/scene", "/tf"))
    assert panels["3D!hexapod"]["followMode"] == "follow-position"  # the other view keeps the world's axes
    xy = panels["Plot!xy"]
    assert xy["xAxisVal"] == "custom" and xy["xAxisPath"]["value"] == "/hexapod/step.world_x"
    assert [p["value"] for p in xy["paths"]] == ["/hexapod/step.world_y"]
    assert {p["value"] for p in panels["Plot!pose"]["paths"]} == {"/hexapod/step.world_y", "/hexapod/step.heading"}
    assert {p["value"] for p in panels["Plot!turn"]["paths"]} == {"/hexapod/step.turn", "/hexapod/step.turn_cmd"}
    fields = set(schemas()["/hexapod/step"]["properties"])
    assert {"world_x", "world_y", "heading", "turn", "turn_cmd"} <= fields


class Scripted:
    """A co-simulation that replays a script of dx per gait step (0 = no furthering, None = a fall)."""

    metadata = {"cosimulation": "scripted"}

    def __init__(self, script):
        self.script = script

    def run(self, steps, inputs, on_start, on_step):
        from scenarios.runner import StepOutputs

        on_start((0.5,) * 6, 0.0)
        x = falls = 0
        for k in range(1, steps + 1):
            v_d, _ok = inputs(k)
            dx = self.script(k, v_d)
            falls += dx is None
            x += dx or 0.0
            on_step(StepOutputs((True,) * 6, (0.5,) * 6, x, dx or 0.0, dx is not None, falls, 3))


def test_standing_still_is_warned_once_falls_included_and_the_recovery_logged(tmp_path):
    """Issue 11 point 6: a braced robot that probes (and falls) every 10 steps stands still too."""
    sc = loads_scenario('name = "pause"\nsteps = 80\n[speed]\nsteps = [[1, 0.5], [41, 0.0], [61, 0.5]]\n', "pause.toml")

    def script(k, v_d):
        if 6 <= k <= 30:
            return None if k % 10 == 0 else 0.0  # standing, a probe fall every 10 steps
        if v_d == 0.0 or 61 <= k <= 65:
            return 0.0  # standing as asked (v_d 0), then a short stop: no warning for either
        return v_d

    out = tmp_path / "still.mcap"
    run_scenario(sc, Scripted(script), out=out)
    lines = [(t, level, m) for t, level, m in read_log(out)["logs"] if "still" in m or "walks again" in m]
    assert lines == [
        (15_000_000_000, 3, "no furthering in gait steps 6-15 (v_d now 0.5): the robot stands still"),
        (31_000_000_000, 2, "walks again at gait step 31 (dx 0.5) after 25 gait steps without furthering (steps 6-30)"),
    ]
