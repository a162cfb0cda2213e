"""The pure-pursuit law of [path] scenarios (scenarios/pursuit.py), against hand-computed cases."""

from __future__ import annotations

import math

import pytest

from scenarios.pursuit import HALF_WIDTH, PathFollower, Polyline, pursuit_turn


def test_a_target_straight_ahead_gives_no_turn():
    assert pursuit_turn((0.0, 0.0, 0.0), (12.0, 0.0), 12.0) == 0.0
    # Heading and bearing agree whatever the direction.
    assert pursuit_turn((5.0, 5.0, math.pi / 2), (5.0, 17.0), 12.0) == pytest.approx(0.0, abs=1e-15)


def test_a_target_to_the_left_turns_left_by_the_circle_through_it():
    # Target 30 degrees to the left at L_d = 12: c = 2 sin(30 deg) / 12 = 1/12, kappa = c * w = 0.5.
    t = (12 * math.cos(math.radians(30)), 12 * math.sin(math.radians(30)))
    k = pursuit_turn((0.0, 0.0, 0.0), t, 12.0)
    assert k > 0.0 and k == pytest.approx(2 * 0.5 / 12 * HALF_WIDTH)
    # The mirror image turns right by as much.
    assert pursuit_turn((0.0, 0.0, 0.0), (t[0], -t[1]), 12.0) == pytest.approx(-k)
    # At full stride the robot then walks a circle of radius w / kappa = 12 = 1 / c: the circle
    # through the pose, tangent to the heading, through the target (centre (0, 12)).
    r = HALF_WIDTH / k
    assert math.hypot(t[0] - 0.0, t[1] - r) == pytest.approx(r)


def test_the_turn_is_clamped_to_one():
    # 60 degrees left at L_d = 4: c * w = 2 sin(60) / 4 * 6 = 2.6 -> 1.
    t = (4 * math.cos(math.radians(60)), 4 * math.sin(math.radians(60)))
    assert pursuit_turn((0.0, 0.0, 0.0), t, 4.0) == 1.0
    assert pursuit_turn((0.0, 0.0, 0.0), (t[0], -t[1]), 4.0) == -1.0


def test_a_target_behind_turns_fully_towards_its_side():
    # 150 degrees left: sin is only 0.5, but the target is behind: the tightest turn left.
    t = (12 * math.cos(math.radians(150)), 12 * math.sin(math.radians(150)))
    assert pursuit_turn((0.0, 0.0, 0.0), t, 12.0) == 1.0
    assert pursuit_turn((0.0, 0.0, 0.0), (t[0], -t[1]), 12.0) == -1.0


def test_bad_lookahead_is_refused():
    with pytest.raises(ValueError, match="lookahead must be positive, got 0"):
        pursuit_turn((0.0, 0.0, 0.0), (1.0, 0.0), 0.0)


def test_polyline_arc_length_closest_point_and_distance():
    line = Polyline([(0, 0), (10, 0), (10, 10)])
    assert line.length == 20.0
    assert line.point_at(15.0) == (10.0, 5.0)
    assert line.point_at(-3.0) == (0.0, 0.0) and line.point_at(99.0) == (10.0, 10.0)
    assert line.closest(4.0, 3.0) == (4.0, 3.0)
    assert line.distance(12.0, 5.0) == 2.0
    # Restricted to a window, the closest point stays in it.
    assert line.closest(4.0, 3.0, 12.0, 20.0) == (13.0, 6.0)  # (10, 3) on the second stretch
    assert line.closest(4.0, 0.0, 12.0, 20.0) == (12.0, math.hypot(6.0, 2.0))  # the window's start
    square = Polyline([(0, 0), (10, 0), (10, 10), (0, 10)], closed=True)
    assert square.length == 40.0 and square.end == (0.0, 0.0)
    assert square.distance(-1.0, 5.0) == 1.0  # the closing side counts


def test_repeated_waypoints_are_refused():
    with pytest.raises(ValueError, match=r"neighbouring waypoints must differ, got \(1, 2\) twice"):
        Polyline([(0, 0), (1, 2), (1, 2)])


def test_the_follower_walks_a_straight_path_straight_and_ends_at_its_end():
    f = PathFollower([(0, 0), (100, 0)], lookahead=12.0, tolerance=5.0)
    assert f.turn((0.0, 0.0, 0.0)) == 0.0
    assert f.target == (12.0, 0.0)
    assert not f.reached((50.0, 0.0, 0.0))
    for x in range(10, 96, 10):  # a gait step walks at most 10 units
        assert f.turn((float(x), 0.0, 0.0)) == 0.0
    assert f.turn((96.0, 0.0, 0.0)) == 0.0 and f.target == (100.0, 0.0)
    assert f.reached((96.0, 0.0, 0.0))
    # Off the line to the right, facing along it: turn left, back towards it.
    g = PathFollower([(0, 0), (100, 0)], lookahead=12.0)
    assert g.turn((20.0, -3.0, 0.0)) > 0.0


def test_progress_never_goes_back_and_a_closed_loop_is_not_done_at_its_start():
    f = PathFollower([(0, 0), (40, 0), (40, 40), (0, 40)], lookahead=10.0, closed=True, tolerance=5.0)
    assert not f.reached((0.0, 0.0, 0.0))  # the start is the end of a closed loop, but not yet
    for pose in [(10.0, 0.0, 0.0), (20.0, 0.0, 0.0), (30.0, 0.0, 0.0), (40.0, 0.0, 0.0), (40.0, 10.0, 1.6),
                 (40.0, 20.0, 1.6)]:
        f.update(pose)
    assert f.progress == 60.0
    f.update((30.0, 1.0, 0.0))  # nearest an earlier stretch: the progress does not go back
    assert f.progress == 60.0
    assert not f.reached((0.0, 3.0, 0.0))  # near the end point, but not round the loop yet
    for pose in [(40.0, 30.0, 1.6), (40.0, 40.0, 1.6), (30.0, 40.0, 3.1), (20.0, 40.0, 3.1), (10.0, 40.0, 3.1),
                 (0.0, 40.0, 3.1), (0.0, 30.0, -1.6), (0.0, 20.0, -1.6), (0.0, 10.0, -1.6), (0.0, 3.0, -1.6)]:
        f.update(pose)
    assert f.progress == 157.0 and f.reached((0.0, 3.0, -1.6))


def test_on_a_figure_eight_the_crossing_keeps_the_branch():
    """At the crossing both loops pass the same point; the window keeps the progress on the loop
    being walked (the other one is a whole loop further along the path)."""
    r = 30.0
    lobe1 = [(r * math.sin(a), r - r * math.cos(a)) for a in (math.radians(t) for t in range(0, 360, 30))]
    lobe2 = [(r * math.sin(a), -r + r * math.cos(a)) for a in (math.radians(t) for t in range(0, 360, 30))]
    f = PathFollower(lobe1 + lobe2, lookahead=12.0, closed=True)
    half = f.path.length / 2
    f.progress = half - 3.0  # nearly round the first loop
    f.update((0.0, 0.0, 0.0))
    assert abs(f.progress - half) < 1e-9  # at the crossing, not back at the start of the first loop
    assert f.turn((0.0, 0.0, 0.0)) < 0.0  # the second loop turns right
