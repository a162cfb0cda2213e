"""The plant of paper section 2 as resolved in DESIGN section 2 (Eq. 2-6)."""

import math
import random

import pytest

from plant_models import HexapodPlant, PlantError, centre_line_trace

TRIPOD_A = (True, False, True, False, True, False)  # legs 1, 3, 5
TRIPOD_B = (False, True, False, True, False, True)  # legs 2, 4, 6
PAPER_START_X = [1.0, 0.1, 1.0, 0.1, 1.0, 0.1]
PAPER_PREVIOUS_STANCE = [False, True, False, True, False, True]


def paper_start() -> HexapodPlant:
    plant = HexapodPlant()
    plant.set_state(PAPER_START_X, PAPER_PREVIOUS_STANCE)
    return plant


def test_start_state_all_legs_down_at_half_travel():
    plant = HexapodPlant()
    assert plant.stance == (True,) * 6
    assert plant.leglim == (0.5,) * 6
    assert plant.foot_x() == [12.0, 0.0, -12.0, -12.0, 0.0, 12.0]


def test_tripod_at_0_9_from_paper_start_walks_dx_0_9_every_step():
    """Paper Fig. 6: from [1 .1 1 .1 1 .1] with previous stance [0 1 0 1 0 1] the tripod walks 0.9."""
    plant = paper_start()
    for n in range(200):
        res = plant.step(TRIPOD_A if n % 2 == 0 else TRIPOD_B, 0.9)
        assert res.stable and res.sply and res.traces_overlap
        assert res.dx == pytest.approx(0.9, abs=1e-12)
        assert res.lim_l == 1.0  # both tripods are placed fresh every step (Eq. 4)
    assert plant.x == pytest.approx(200 * 9.0)
    assert plant.falls == 0


def test_leg_kept_down_past_its_range_is_limited_by_lim_l():
    """Eq. 4-5: keeping the same tripod down at 0.9 leaves 0.1 of travel, so dx = lim_l = 0.1."""
    plant = paper_start()
    first = plant.step(TRIPOD_A, 0.9)
    assert first.dx == pytest.approx(0.9)
    second = plant.step(TRIPOD_A, 0.9)
    assert second.stable
    assert second.lim_l == pytest.approx(0.1)
    assert second.dx == pytest.approx(0.1)
    third = plant.step(TRIPOD_A, 0.9)
    assert third.stable and third.lim_l == pytest.approx(0.0, abs=1e-12) and third.dx == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("v_d, k", [(0.9, 1), (0.4, 2), (0.1, 10), (0.05, 20)])
def test_a_fresh_leg_pushes_k_steps_at_full_speed(v_d, k):
    """DESIGN 2 check: at 0.4 a leg can stay in stance two steps, at 0.1 ten (all legs down)."""
    plant = HexapodPlant()
    plant.set_state([1.0] * 6, [True] * 6)  # all six legs just put down at their foremost position
    full = 0
    for _ in range(k + 2):
        res = plant.step((True,) * 6, v_d)
        assert res.stable
        if abs(res.dx - v_d) <= 1e-9:
            full += 1
        else:
            break
    assert full == k


def test_no_leg_on_one_side_is_unstable_and_keeps_the_state():
    """Eq. 3: with no stance leg on one side the polygon has no trace on the centre line."""
    plant = HexapodPlant()
    plant.step(TRIPOD_A, 0.5)
    before = plant.get_state()
    res = plant.step((True, True, True, False, False, False), 0.5)
    assert not res.stable and res.fell
    assert res.dx == 0.0
    after = plant.get_state()
    assert after.pop("falls") == before.pop("falls") + 1
    assert after.pop("steps") == before.pop("steps") + 1
    assert after == before  # a fall leaves the configuration and positions unchanged


def test_cg_outside_new_polygon_is_unstable():
    """Eq. 2: two front legs only: their trace lies ahead of the cg."""
    plant = HexapodPlant()
    res = plant.step((True, False, False, False, False, True), 0.5)
    assert not res.sply and not res.stable


def test_non_overlapping_traces_are_unstable():
    """Eq. 3, second clause: sply holds for the new polygon but the old and new traces are disjoint."""
    plant = HexapodPlant()
    plant.set_state([0.0, 1.0, 1.0, 1.0, 1.0, 0.0], [True, False, False, False, False, True])
    # old polygon: the two front feet at x = 12 - 5 = 7 -> trace [7, 7] (it was the cg's support only in
    # this artificial state); new: the four other legs, trace [-7, 5] -> overlap is empty.
    res = plant.step((False, True, True, True, True, False), 0.3)
    assert res.sply and not res.traces_overlap and not res.stable


def test_stance_legs_lose_dx_and_swing_legs_return_to_full_travel():
    """Eq. 6."""
    plant = HexapodPlant()
    res = plant.step(TRIPOD_B, 0.3)
    assert res.stable and res.dx == pytest.approx(0.3)
    assert plant.leglim == pytest.approx((1.0, 0.2, 1.0, 0.2, 1.0, 0.2))


def test_failed_leg_cannot_bear_load():
    plant = HexapodPlant()
    plant.leg_ok[0] = False
    res = plant.step((True,) * 6, 0.2)
    assert res.stance == (False, True, True, True, True, True)
    assert plant.stance[0] is False and plant.leglim[0] == 1.0


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -0.1, 1.5])
def test_bad_speed_is_refused_with_its_value(bad):
    with pytest.raises(PlantError, match="v_d"):
        HexapodPlant().step(TRIPOD_A, bad)


def _inside_hull(points, q=(0.0, 0.0), eps=1e-9):
    """General test: q inside the convex hull of points (boundary inside), by half-planes of the hull."""
    pts = sorted(set(points))
    if len(pts) == 1:
        return math.dist(pts[0], q) <= eps

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    hull = lower[:-1] + upper[:-1]
    if len(hull) == 2:  # a segment
        a, b = hull
        if abs(cross(a, b, q)) > eps:
            return False
        return min(a[0], b[0]) - eps <= q[0] <= max(a[0], b[0]) + eps and min(a[1], b[1]) - eps <= q[1] <= max(a[1], b[1]) + eps
    return all(cross(hull[i], hull[(i + 1) % len(hull)], q) >= -eps for i in range(len(hull)))


def test_centre_line_trace_matches_general_convex_hull_containment():
    """The closed-form trace gives the same sply as a general convex-hull test, for any w."""
    rng = random.Random(7)
    checked = 0
    for _ in range(3000):
        w = rng.choice([1.0, 6.0, 20.0])
        foot_x = [rng.uniform(-18, 18) for _ in range(6)]
        stance = [rng.random() < 0.6 for _ in range(6)]
        pts = [(foot_x[i], w if i < 3 else -w) for i in range(6) if stance[i]]
        if not pts:
            continue
        trace = centre_line_trace(foot_x, stance)
        closed_form = trace is not None and trace[0] <= 0.0 <= trace[1]
        assert closed_form == _inside_hull(pts), (foot_x, stance, w)
        checked += 1
    assert checked > 2500
