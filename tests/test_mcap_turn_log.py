"""The turn in the MCAP ``/log`` channel (scenarios/mcaplog.py), like speed changes and leg faults:
a ``[turn]`` table's changes (a ramp: where it starts and where it settles), a ``[path]`` pursuit's
turn where it reaches its limit ±1 and where it comes back, and every stretch where the controller
walks another turn than asked (``turn_cmd != turn``), one line per change of that capped value,
and a turn on the spot out of a trap (policy rule T7) named as such, with its heading change.
Never one line per gait step.

The walks are scripted (the turning plant of DESIGN 2b under alternating tripods, no controller):
the script chooses ``turn_cmd``, so each line is known in advance.
"""

from __future__ import annotations

import math

import pytest
from conftest_turning import TRIPODS

from scenarios.mcaplog import read_log
from scenarios.runner import StepOutputs, run_scenario
from scenarios.scenario import loads_scenario

NS = 1_000_000_000


class CappingScript:
    """The turning plant under alternating tripods, walking ``cap(k, turn)`` (the controller's
    turn_cmd in a real run) where the scenario asks for ``turn``."""

    metadata = {"cosimulation": "scripted turning plant with a turn cap (test)"}

    def __init__(self, cap=lambda k, turn: turn):
        self.cap = cap
        self.walked: list[tuple[float, float]] = []  # (turn asked, turn walked) per step

    def run(self, steps, inputs, on_start, on_step):
        from plant_models import HexapodPlant

        plant = HexapodPlant()
        on_start(plant.leglim, plant.x)
        for k in range(1, steps + 1):
            got = inputs(k)
            v_d, ok = got
            turn = got.turn
            turn_cmd = self.cap(k, turn)
            self.walked.append((turn, turn_cmd))
            plant.leg_ok = list(ok)
            p = TRIPODS[k % 2]
            res = plant.step(p, v_d, turn_cmd)
            if on_step(StepOutputs(p, plant.leglim, plant.x, res.dx, res.stable, plant.falls, 0, sum(plant.stance),
                                   v_d, 1, k, plant.pose, turn_cmd)):
                break


def turn_lines(path) -> list[tuple[int, int, str]]:
    """The /log lines about the turn: (time in s, level, text)."""
    return [(t // NS, level, m) for t, level, m in read_log(path)["logs"] if "turn" in m and not m.startswith("run ")]


def logged(tmp_path, toml: str, script: CappingScript | None = None):
    sc = loads_scenario(toml, "turn-log.toml")
    out = tmp_path / "run.mcap"
    result = run_scenario(sc, script or CappingScript(), out=out)
    assert result.error is None
    return result, turn_lines(out)


def test_a_turn_table_logs_each_change_and_a_ramp_where_it_starts_and_settles(tmp_path):
    toml = ('name = "turn-log"\nsteps = 60\n[speed]\nconstant = 0.4\n'
            '[turn]\nramp = [[1, 0.0], [11, 0.0], [20, 0.5], [40, 0.5], [41, -0.25]]\n')
    result, lines = logged(tmp_path, toml)
    assert [s.turn for s in result.steps][9:21] == pytest.approx([0.0, 0.0] + [k / 18 for k in range(1, 10)] + [0.5])
    assert lines == [
        (11, 2, "turn change at gait step 12: turn 0 -> 0.05556"),
        (20, 2, "turn ramp done: turn 0.5 from gait step 20 on (9 steps of changing turn)"),
        (40, 2, "turn change at gait step 41: turn 0.5 -> -0.25"),
    ]


def test_a_constant_turn_is_one_line_and_a_straight_run_logs_no_turn(tmp_path):
    _, lines = logged(tmp_path, 'name = "turn-log"\nsteps = 20\n[speed]\nconstant = 0.4\n[turn]\nconstant = 0.25\n')
    assert lines == [(0, 2, "turn = 0.25 from gait step 1")]
    _, lines = logged(tmp_path, 'name = "turn-log"\nsteps = 20\n[speed]\nconstant = 0.4\n')
    assert lines == []


def test_the_controllers_cap_is_one_line_per_capped_value_and_one_where_it_ends(tmp_path):
    toml = 'name = "turn-log"\nsteps = 40\n[speed]\nconstant = 0.4\n[turn]\nsteps = [[1, 0.5], [31, -0.5]]\n'

    def cap(k, turn):  # steps 10-14 capped at 0.25, 15-17 at 0 (one capped stretch), 25-26 at 0.1
        return 0.25 if 10 <= k <= 14 else 0.0 if 15 <= k <= 17 else 0.1 if 25 <= k <= 26 else turn

    _, lines = logged(tmp_path, toml, CappingScript(cap))
    assert lines == [
        (0, 2, "turn = 0.5 from gait step 1"),
        (9, 2, "turn capped at gait step 10: the controller walks turn_cmd 0.25 at v_cmd 0.4 (turn asked 0.5)"),
        (14, 2, "turn capped at gait step 15: the controller walks turn_cmd 0 at v_cmd 0.4 (turn asked 0.5)"),
        (17, 2, "turn no longer capped at gait step 18: turn_cmd = turn = 0.5 (after 8 capped steps)"),
        (24, 2, "turn capped at gait step 25: the controller walks turn_cmd 0.1 at v_cmd 0.4 (turn asked 0.5)"),
        (26, 2, "turn no longer capped at gait step 27: turn_cmd = turn = 0.5 (after 2 capped steps)"),
        (30, 2, "turn change at gait step 31: turn 0.5 -> -0.5"),
    ]


def runs(flags: list[bool]) -> list[tuple[int, int]]:
    """(first, last) 1-based index of each stretch of True."""
    out, start = [], None
    for i, f in enumerate(flags + [False], start=1):
        if f and start is None:
            start = i
        elif not f and start is not None:
            out.append((start, i - 1))
            start = None
    return out


def test_a_paths_pursuit_logs_only_where_its_turn_reaches_the_limit_and_comes_back(tmp_path):
    # The first waypoint lies behind the robot: the pursuit turns at +-1 until it faces it, and
    # at the corners of the square again where they are sharper than the robot's tightest circle.
    toml = ('name = "turn-log"\nsteps = 300\n[path]\nspeed = 0.4\nlookahead = 6\nclosed = true\n'
            'waypoints = [[0, 0], [-40, 0], [-40, 40], [0, 40]]\n')
    result, lines = logged(tmp_path, toml, CappingScript(lambda k, turn: 0.0 if k == 5 else turn))
    turns = [s.turn for s in result.steps]
    assert result.reached and len(set(turns)) > 20  # the pursuit changes the turn nearly every step
    at_limit = runs([abs(t) == 1.0 for t in turns])
    assert at_limit and at_limit[0][0] == 1
    want = [(0, 2, "turn set every gait step by the path pursuit (lookahead 6 units)")]
    for first, last in at_limit:
        want.append((first - 1, 2, f"pursuit turn at its limit at gait step {first}: turn {turns[first - 1]:+g} "
                                   f"(the path bends more tightly than the robot turns, or the target is behind)"))
        if first <= 5 <= last:  # the script caps step 5's turn at 0 (inside the first stretch at the limit)
            want.append((4, 2, f"turn capped at gait step 5: the controller walks turn_cmd 0 at v_cmd 0.4 "
                               f"(turn asked {turns[4]:.4g})"))
            want.append((5, 2, f"turn no longer capped at gait step 6: turn_cmd = turn = {turns[5]:.4g} "
                               f"(after 1 capped steps)"))
        if last < len(turns):
            want.append((last, 2, f"pursuit turn back inside (-1, 1) at gait step {last + 1}: turn {turns[last]:.4g} "
                                  f"(after {last + 1 - first} steps at the limit)"))
    assert at_limit[0][0] <= 5 <= at_limit[0][1]
    assert lines == want
    assert len(lines) < len(set(turns)) / 2  # a few lines, not one per turn the pursuit sets


def test_a_turn_on_the_spot_is_named_with_its_heading_change_and_a_held_full_turn_is_a_cap(tmp_path):
    # step 8: turn_cmd -1 where 0 is asked (T7's spin); steps 21-23: +1 asked, then 0 asked at
    # 24-25 while +1 is still walked (T5 holding the turn walked before: a cap, not a spin)
    toml = 'name = "turn-log"\nsteps = 30\n[speed]\nconstant = 0.4\n[turn]\nsteps = [[1, 0.0], [21, 1.0], [24, 0.0]]\n'

    def cap(k, turn):
        return -1.0 if k == 8 else 1.0 if 24 <= k <= 25 else turn

    result, lines = logged(tmp_path, toml, CappingScript(cap))
    dpsi = result.steps[7].heading - result.steps[6].heading
    assert dpsi < -0.5  # the script's plant turned right on the spot (-1 at v 0.4: 0.8 of travel, w = 6)
    assert lines == [
        (7, 2, "turn on the spot at gait step 8: the controller walks turn_cmd -1 at v_cmd 0.4 (turn asked 0), one "
               "side standing, on a way a lost leg needs (out of a trap, or into the turn asked); the heading "
               f"changed by {math.degrees(dpsi):+.1f} degrees"),
        (8, 2, "turn no longer capped at gait step 9: turn_cmd = turn = 0 (after 1 capped steps)"),
        (20, 2, "turn change at gait step 21: turn 0 -> 1"),
        (23, 2, "turn change at gait step 24: turn 1 -> 0"),
        (23, 2, "turn capped at gait step 24: the controller walks turn_cmd 1 at v_cmd 0.4 (turn asked 0)"),
        (25, 2, "turn no longer capped at gait step 26: turn_cmd = turn = 0 (after 2 capped steps)"),
    ]
