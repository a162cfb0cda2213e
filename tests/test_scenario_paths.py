"""Scenarios that go somewhere (issue 13 point 5): [turn] and [path] tables, pose expectations.

- Parsing: [turn] in the three forms of [speed], [path] with its keys, every bad value named;
  files without them load as before (turn 0, no path).
- Verdicts: path_end, max_path_error and returns_within judged from the steps' poses; each can
  fail (an impossible max_path_error fails a run that otherwise walks the path).
- End to end in process (the Python plant, the default bank's policy): a [turn] circle and a
  [path] run through the runner, the run ending at the path's end, the turn logged per step.
"""

from __future__ import annotations

import math

import pytest

from scenarios.runner import InProcessCoSimulation, StepInputs, evaluate, run_scenario, step_turn
from scenarios.scenario import ScenarioError, library_dir, load_scenario, loads_scenario
from scenarios.steps import STEP_SCHEMA, GaitStep, make_step

HEAD = 'name = "t"\nsteps = 100\n'


def problems(text: str) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, "bad.toml")
    return info.value.problems


# -- parsing -------------------------------------------------------------------------------------

def test_turn_takes_the_three_forms_of_speed():
    c = loads_scenario(HEAD + "[speed]\nconstant = 0.5\n[turn]\nconstant = -0.25\n")
    assert c.turn_kind == "constant" and {c.turn_at(k) for k in range(1, 101)} == {-0.25}
    s = loads_scenario(HEAD + "[speed]\nconstant = 0.5\n[turn]\nsteps = [[1, 0.0], [51, 0.3]]\n")
    assert [s.turn_at(k) for k in (1, 50, 51, 100)] == [0.0, 0.0, 0.3, 0.3]
    r = loads_scenario(HEAD + "[speed]\nconstant = 0.5\n[turn]\nramp = [[11, 0.0], [21, -0.5]]\n")
    assert [r.turn_at(k) for k in (1, 11, 16, 21, 99)] == [0.0, 0.0, -0.25, -0.5, -0.5]
    assert r.path is None and r.path_waypoints == () and not r.path_closed


def test_a_file_without_turn_or_path_walks_straight():
    sc = load_scenario(library_dir() / "speed-ramp.toml")
    assert sc.turn_kind == "constant" and sc.turn_points == ((1, 0.0),) and sc.path is None
    assert sc.expect.max_path_error is None and sc.expect.returns_within is None


def test_bad_turn_values_are_named():
    got = problems(HEAD + "[speed]\nconstant = 0.5\n[turn]\nconstant = 1.5\n")
    assert got == ["turn.constant: must lie in [-1, 1], got 1.5"]
    got = problems(HEAD + "[speed]\nconstant = 0.5\n[turn]\nramp = [[1, 0.0], [1, -1.2], [200, 0.1]]\n")
    assert got == ["turn.ramp[1] turn: must lie in [-1, 1], got -1.2", "turn.ramp[2] step: must be at most 100, got 200"]
    got = problems(HEAD + "[speed]\nconstant = 0.5\n[turn]\nsteps = [[1, 0.0], [30, 0.2], [20, 0.1]]\n")
    assert got == ["turn.steps[2] step: steps must ascend, got 20 after 30"]
    got = problems(HEAD + "[speed]\nconstant = 0.5\n[turn]\nsteps = [[5, 0.2]]\n")
    assert got == ["turn.steps[0] step: the first entry must be at step 1 (turn from the start), got 5"]
    got = problems(HEAD + "[speed]\nconstant = 0.5\n[turn]\nconstant = 0.1\nsteps = [[1, 0.2]]\n")
    assert got == ["turn: give exactly one of constant, steps, ramp (got constant, steps)"]
    got = problems(HEAD + '[speed]\nconstant = 0.5\n[turn]\nconstant = "left"\nleft = 1\n')
    assert "turn.left: unknown key (known here: constant, steps, ramp)" in got
    assert "turn.constant: must be a number, got text ('left')" in got


def test_path_table():
    sc = loads_scenario(HEAD + "[path]\nspeed = 0.4\nwaypoints = [[0, 0], [30, 0], [30, 30]]\nlookahead = 8\n"
                               "closed = true\ntolerance = 3\n[expect]\nmax_path_error = 2.5\nreturns_within = 4\n")
    assert sc.path_waypoints == ((0.0, 0.0), (30.0, 0.0), (30.0, 30.0)) and sc.path_closed
    assert (sc.path.lookahead, sc.path.tolerance) == (8.0, 3.0)
    assert sc.v_d_at(1) == sc.v_d_at(100) == 0.4 and sc.turn_at(7) == 0.0
    assert (sc.expect.max_path_error, sc.expect.returns_within) == (2.5, 4.0)
    # Defaults; the speed may also come from a [speed] table.
    d = loads_scenario(HEAD + "[path]\nwaypoints = [[0, 0], [30, 0]]\n[speed]\nramp = [[1, 0.2], [20, 0.6]]\n")
    assert (d.path.lookahead, d.path.tolerance, d.path.closed) == (12.0, 5.0, False)
    assert d.v_d_at(20) == 0.6


def test_bad_paths_are_named_all_at_once():
    got = problems(HEAD + "[speed]\nconstant = 0.5\n[turn]\nconstant = 0.1\n[path]\nspeed = 0.3\n"
                          "waypoints = [[0, 0], [0, 0], [1], [2, \"x\"]]\nclosed = 1\nlookahead = -2\nwhere = 1\n")
    assert set(got) >= {
        "path.where: unknown key (known here: waypoints, speed, lookahead, closed, tolerance)",
        "path.lookahead: must be positive, got -2.0",
        "path.closed: must be true or false, got an integer (1)",
        "path.waypoints[1]: repeats the point before it (0, 0); neighbouring waypoints must differ",
        "path.waypoints[2]: must be an [X, Y] point, got [1]",
        "path.waypoints[3] Y: must be a number, got text ('x')",
        "path: give [turn] or [path], not both: with a [path] the runner sets turn every gait step",
        "path.speed: give the speed in [path] speed or in a [speed] table, not both",
    }, got
    assert problems(HEAD + "[path]\nspeed = 0.5\nwaypoints = [[0, 0]]\n") == ["path.waypoints: needs at least 2 points, got 1"]
    assert problems(HEAD + "[path]\nspeed = 0.5\nclosed = true\nwaypoints = [[0, 0], [5, 0], [0, 0]]\n") == [
        "path.waypoints: with closed = true leave out the repeated first point at the end (the path closes itself)"]
    assert problems(HEAD + "[path]\nspeed = 0.5\n") == [
        "path.waypoints: missing (a list of [X, Y] points in plant units, the robot starts at [0, 0] facing +X)"]
    assert problems(HEAD + "[path]\nwaypoints = [[0, 0], [5, 0]]\n") == [
        "speed: missing (the v_d profile: [speed] with constant, steps or ramp, or [path] speed)"]
    assert problems(HEAD + "[path]\nspeed = 1.5\nwaypoints = [[0, 0], [5, 0]]\n") == ["path.speed: must lie in [0, 1], got 1.5"]


def test_pose_expectations_are_checked():
    assert problems(HEAD + "[speed]\nconstant = 0.5\n[expect]\nmax_path_error = 1\n") == [
        "expect.max_path_error: needs a [path] (the distance is measured from the path's polyline)"]
    assert problems(HEAD + "[speed]\nconstant = 0.5\n[expect]\nreturns_within = -1\n") == [
        "expect.returns_within: must be at least 0, got -1.0"]
    sc = loads_scenario(HEAD + "[speed]\nconstant = 0.5\n[turn]\nconstant = 0.5\n[expect]\nreturns_within = 1\n")
    assert sc.expect.returns_within == 1.0


# -- verdicts from poses -------------------------------------------------------------------------

def _steps(poses) -> list[GaitStep]:
    return [make_step(k, 1.0, 0.5, (True,) * 6, (0.5,) * 6, 5.0 * k, 0.5, True, 0, 3, (True,) * 6, pose=pose, turn=0.1)
            for k, pose in enumerate(poses, start=1)]


def test_verdicts_from_the_poses_hold_and_fail():
    sc = loads_scenario(HEAD + "[path]\nspeed = 0.5\nwaypoints = [[0, 0], [20, 0], [20, 20]]\n"
                               "[expect]\nmax_path_error = 1.5\nreturns_within = 3\n")
    on = _steps([(5, 0.5, 0.0), (10, -1, 0.0), (20.5, 10, 1.5), (20, 19, 1.5)])
    by = {c.name: c for c in evaluate(sc, on, reached=True)}
    assert by["max_path_error"].ok and by["max_path_error"].detail == (
        "max distance from the path 1.00 units at gait step 2 (allowed: 1.5)")
    assert by["path_end"].ok and not by["returns_within"].ok
    assert by["returns_within"].detail == "final pose (20.00, 19.00) after gait step 4: 27.59 units from the start (allowed: 3)"
    off = _steps([(5, 0.5, 0.0), (10, -2, 0.0)])
    by = {c.name: c for c in evaluate(sc, off, reached=False)}
    assert not by["max_path_error"].ok and not by["path_end"].ok
    assert by["path_end"].detail == "the path's end (20, 20) not reached within 5 units in 2 gait steps; last pose (10.0, -2.0)"
    # A run that ends at its path's end early is complete; one without a path is not.
    assert "complete" not in by
    straight = loads_scenario(HEAD + "[speed]\nconstant = 0.5\n[expect]\nreturns_within = 3\n")
    by = {c.name: c for c in evaluate(straight, _steps([(1, 0, 0), (2, 1, 0)]))}
    assert not by["complete"].ok and by["returns_within"].ok


def test_turn_and_pose_travel_in_the_step_message():
    import jsonschema

    (step,) = _steps([(3.0, -4.0, 0.25)])
    m = step.to_message()
    assert (m["world_x"], m["world_y"], m["heading"], m["turn"]) == (3.0, -4.0, 0.25, 0.1)
    jsonschema.Draft202012Validator(STEP_SCHEMA).validate(m)
    assert GaitStep.from_message(m, step.t_ns) == step


def test_step_inputs_unpack_as_the_pair_they_were():
    got = StepInputs(0.4, (True,) * 6, -0.3)
    v_d, leg_ok = got
    assert (v_d, leg_ok, got.v_d, got.turn, step_turn(got)) == (0.4, (True,) * 6, 0.4, -0.3, -0.3)
    assert step_turn((0.4, (True,) * 6)) == 0.0


# -- end to end, in process ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def bank(tmp_path_factory):
    from conftest_fmu import adaptive_bank_cache

    from gait_controller.core.bank import load_bank

    (path,) = adaptive_bank_cache(tmp_path_factory).glob("bank-*.json")
    return load_bank(path)


PATH = 'name = "l-path"\nsteps = 200\n[path]\nspeed = 0.5\nwaypoints = [[0, 0], [60, 0], [60, 60]]\n'


def test_a_path_is_followed_to_its_end_in_process(bank):
    sc = loads_scenario(PATH + "[expect]\nmax_falls = 0\nmax_path_error = 6\n", "l-path.toml")
    r = run_scenario(sc, InProcessCoSimulation(bank))
    assert r.ok, [(c.name, c.detail) for c in r.failed_checks]
    assert r.reached and r.completed and len(r.steps) < sc.steps
    x, y, heading = r.steps[-1].pose
    assert math.hypot(x - 60.0, y - 60.0) <= 5.0
    assert heading == pytest.approx(math.pi / 2, abs=0.6)  # walking up the second leg of the L
    # The pursuit steered: straight first, left round the corner, never right of the path by much.
    turns = [s.turn for s in r.steps]
    assert turns[0] == 0.0 and max(turns) > 0.2 and min(turns) > -0.5
    assert r.summary()["path_reached"] and r.summary()["max_path_error"] <= 6


def test_an_impossible_path_error_fails_the_run(bank):
    sc = loads_scenario(PATH + "[expect]\nmax_path_error = 0.0\n", "l-path.toml")
    r = run_scenario(sc, InProcessCoSimulation(bank))
    assert r.reached and not r.ok
    assert [c.name for c in r.failed_checks] == ["max_path_error"]


def test_a_path_not_reached_in_time_fails(bank):
    sc = loads_scenario(PATH.replace("steps = 200", "steps = 10"), "l-path.toml")
    r = run_scenario(sc, InProcessCoSimulation(bank))
    assert len(r.steps) == 10 and not r.reached and not r.ok
    assert [c.name for c in r.failed_checks] == ["path_end"]


def test_a_constant_turn_walks_a_circle_in_process(bank):
    """turn 0.25: heading changes by kappa / w = 1/24 rad per unit walked, whatever the stride."""
    sc = loads_scenario('name = "c"\nsteps = 40\n[speed]\nconstant = 0.5\n[turn]\nconstant = 0.25\n', "c.toml")
    r = run_scenario(sc, InProcessCoSimulation(bank))
    assert all(s.turn == 0.25 for s in r.steps)
    last = r.steps[-1]
    assert last.heading == pytest.approx(last.x / 24.0, rel=1e-9)
    # Every pose on the circle of radius 24 round (0, 24), to within the chord's sagitta.
    for s in r.steps:
        assert math.hypot(s.world_x, s.world_y - 24.0) == pytest.approx(24.0, abs=0.15)
