"""The turning plant: differential strides (tank-like), one scale factor σ, the world pose.

Hand-computed cases (a circle, σ bound by each side and by lim_p, κ = ±1, falls), and κ = 0
against a copy of the straight step as it was before turning existed, bit for bit.
"""

import math
import random

import pytest

from plant_models import HALF_WIDTH, HexapodPlant, PlantError, centre_line_trace
from plant_models.hexapod import LEFT_LEGS, NUM_LEGS, RIGHT_LEGS, transition

TRIPOD_A = (True, False, True, False, True, False)  # legs 1, 3, 5
TRIPOD_B = (False, True, False, True, False, True)  # legs 2, 4, 6
ALL_DOWN = (True,) * 6
PAPER_START_X = [1.0, 0.1, 1.0, 0.1, 1.0, 0.1]
PAPER_PREVIOUS_STANCE = [False, True, False, True, False, True]


def hexf(v: float) -> str:
    return float(v).hex()


def paper_start() -> HexapodPlant:
    plant = HexapodPlant()
    plant.set_state(PAPER_START_X, PAPER_PREVIOUS_STANCE)
    return plant


# -- the circle -----------------------------------------------------------------------------------


def test_tripod_at_half_speed_and_half_turn_walks_a_circle():
    """v_d 0.5, κ 0.5: s_L = 0.25, s_R = 0.75, σ = 1 every step (both tripods are placed fresh),
    Δψ = (0.75 - 0.25) * 10 / 12 = 5/12 rad per step, 5 units walked per step: the heading turns
    κ / w = 1/12 rad per unit walked (turning radius w / κ = 12).  The points are the vertices of
    a regular polygon of side 5 and exterior angle 5/12, so they lie on the circle through the
    origin, tangent to the x axis there, of radius 5 / (2 sin(5/24))."""
    plant = paper_start()
    dpsi = 0.5 * 10.0 / (2.0 * HALF_WIDTH)
    assert dpsi == 5.0 / 12.0
    rho = 5.0 / (2.0 * math.sin(dpsi / 2.0))
    assert 12.08 < rho < 12.09  # the turning radius w / κ = 12, seen through the chords
    points = [plant.pose[:2]]
    n_steps = 31  # just over two full turns (2π / (5/12) = 15.08 steps a turn)
    for n in range(n_steps):
        before = plant.heading
        res = plant.step(TRIPOD_A if n % 2 == 0 else TRIPOD_B, 0.5, 0.5)
        assert res.stable
        assert (res.dx, res.d_left, res.d_right) == (0.5, 0.25, 0.75)
        assert res.lim_l == 1.0
        assert plant.heading - before == pytest.approx(dpsi, abs=1e-12)
        points.append(plant.pose[:2])
    for k, (x, y) in enumerate(points):
        assert math.hypot(x, y - rho) == pytest.approx(rho, abs=1e-9), f"point {k}"
    assert plant.heading == pytest.approx(n_steps * dpsi, abs=1e-12)  # accumulated, not wrapped
    assert plant.heading > 4 * math.pi
    assert plant.x == pytest.approx(n_steps * 5.0)  # x stays the distance walked
    assert plant.x / plant.heading == pytest.approx(HALF_WIDTH / 0.5, abs=1e-9)
    # a full turn back near the start: 15 steps leave 2π - 15 * 5/12 = 0.0332 rad to go
    assert math.hypot(*points[15]) < 0.5


def test_right_turn_is_the_mirror_of_the_left_turn():
    left, right = paper_start(), paper_start()
    for n in range(20):
        cmd = TRIPOD_A if n % 2 == 0 else TRIPOD_B
        a, b = left.step(cmd, 0.5, 0.5), right.step(cmd, 0.5, -0.5)
        assert (a.d_left, a.d_right) == (b.d_right, b.d_left)
        assert hexf(left.world_x) == hexf(right.world_x)
        assert hexf(left.world_y) == hexf(-right.world_y)
        assert hexf(left.heading) == hexf(-right.heading)
    assert left.world_y > 1.0 and left.heading > 0.0  # κ > 0 turns left (counter-clockwise)


# -- σ: one scale factor, bound by the tightest of lim_p and each side -----------------------------


def four_down(leglim):
    plant = HexapodPlant()
    plant.set_state(leglim, [True] * 6)
    return plant


def test_sigma_bound_by_the_left_side():
    """All six down, leg 2 at 0.375: v_d 0.5, κ -0.5 gives s_L = 0.75, s_R = 0.25;
    lim_p = 1.2, lim_L = 0.375, lim_R = 0.5, so σ = min(1, 2.4, 0.5, 2) = 0.5:
    d_L = 0.375, d_R = 0.125, dx = 0.25 (straight, lim_l would give dx = 0.375)."""
    plant = four_down([0.5, 0.375, 0.5, 0.5, 0.5, 0.5])
    res = plant.step(ALL_DOWN, 0.5, -0.5)
    assert res.stable
    assert (res.dx, res.d_left, res.d_right, res.lim_p, res.lim_l) == (0.25, 0.375, 0.125, 1.2, 0.375)
    assert plant.leglim == (0.125, 0.0, 0.125, 0.375, 0.375, 0.375)
    assert plant.heading == (0.125 - 0.375) * 10.0 / 12.0 < 0.0
    straight = four_down([0.5, 0.375, 0.5, 0.5, 0.5, 0.5]).step(ALL_DOWN, 0.5)
    assert straight.dx == 0.375


def test_sigma_bound_by_the_right_side():
    """The mirror image: leg 5 at 0.375, κ +0.5: σ = 0.5, d_L = 0.125, d_R = 0.375, dx = 0.25."""
    plant = four_down([0.5, 0.5, 0.5, 0.5, 0.375, 0.5])
    res = plant.step(ALL_DOWN, 0.5, 0.5)
    assert (res.dx, res.d_left, res.d_right, res.lim_l) == (0.25, 0.125, 0.375, 0.375)
    assert plant.leglim == (0.375, 0.375, 0.375, 0.125, 0.0, 0.125)


def test_the_side_that_pushes_less_does_not_bind():
    """Leg 2 at 0.375 but κ +0.5 (the left side pushes only 0.25): lim_L / s_L = 1.5 does not
    bind, lim_R / s_R = 0.5 / 0.75 does: σ = 2/3."""
    plant = four_down([0.5, 0.375, 0.5, 0.5, 0.5, 0.5])
    res = plant.step(ALL_DOWN, 0.5, 0.5)
    sigma = 0.5 / 0.75
    assert res.d_right == sigma * 0.75 and res.d_left == sigma * 0.25 and res.dx == sigma * 0.5
    assert res.d_right == pytest.approx(0.5) and res.d_left == pytest.approx(1.0 / 6.0)
    assert min(plant.leglim[i] for i in RIGHT_LEGS) == 0.0


def test_sigma_bound_by_lim_p():
    """Legs 2-5 down at full travel, 1 and 6 up: the trace is [-7, 5], lim_p = 0.5.  v_d 1,
    κ 0.5: s_L = 0.5, s_R = 1.5, σ = min(1, 0.5, 2, 2/3) = 0.5: d_L = 0.25, d_R = 0.75, dx = 0.5."""
    plant = HexapodPlant()
    stance = [False, True, True, True, True, False]
    plant.set_state([1.0] * 6, stance)
    res = plant.step(stance, 1.0, 0.5)
    assert res.stable
    assert (res.lim_p, res.dx, res.d_left, res.d_right) == (0.5, 0.5, 0.25, 0.75)
    assert plant.leglim == (1.0, 0.75, 0.75, 0.25, 0.25, 1.0)


def test_zero_speed_gives_sigma_zero():
    plant = paper_start()
    res = plant.step(TRIPOD_A, 0.0, 0.7)
    assert res.stable and (res.dx, res.d_left, res.d_right) == (0.0, 0.0, 0.0)
    assert plant.pose == (0.0, 0.0, 0.0)


# -- κ = ±1: one side holds still ------------------------------------------------------------------


@pytest.mark.parametrize("turn", [1.0, -1.0])
def test_full_turn_holds_one_side_still(turn):
    """κ = 1: s_L = 0, s_R = 2 v_d; the left legs keep their travel to the bit, and a left leg with
    no travel left does not stop the step (its term of σ has a zero denominator, left out)."""
    still, moving = (LEFT_LEGS, RIGHT_LEGS) if turn > 0 else (RIGHT_LEGS, LEFT_LEGS)
    leglim = [0.5] * 6
    leglim[still[1]] = 0.0  # the still side's middle leg has run out
    plant = four_down(leglim)
    res = plant.step(ALL_DOWN, 0.25, turn)
    assert res.stable and res.lim_l == 0.0
    d_still, d_moving = (res.d_left, res.d_right) if turn > 0 else (res.d_right, res.d_left)
    assert (res.dx, d_still, d_moving) == (0.25, 0.0, 0.5)
    for i in still:
        assert plant.leglim[i] == leglim[i]
    for i in moving:
        assert plant.leglim[i] == 0.0
    assert plant.heading == math.copysign(0.5 * 10.0 / 12.0, turn)
    assert plant.x == 2.5
    # the straight plant would not move at all (lim_l = 0)
    assert four_down(leglim).step(ALL_DOWN, 0.25).dx == 0.0


# -- falls keep the pose ------------------------------------------------------------------------------


def test_a_fall_keeps_the_pose_and_reports_no_strides():
    plant = paper_start()
    for n in range(5):
        plant.step(TRIPOD_A if n % 2 == 0 else TRIPOD_B, 0.6, 0.3)
    pose, x, leglim = plant.pose, plant.x, plant.leglim
    assert pose[2] > 0.0 and pose[1] > 0.0
    res = plant.step((True, True, True, False, False, False), 0.6, 0.3)  # no right leg: falls
    assert res.fell and (res.dx, res.d_left, res.d_right) == (0.0, 0.0, 0.0)
    assert plant.pose == pose and plant.x == x and plant.leglim == leglim and plant.falls == 1


def test_reset_and_state_carry_the_pose():
    plant = paper_start()
    for n in range(7):
        plant.step(TRIPOD_A if n % 2 == 0 else TRIPOD_B, 0.5, -0.8)
    saved = plant.get_state()
    pose = plant.pose
    other = HexapodPlant()
    other.restore_state(saved)
    assert other.pose == pose and other.get_state() == saved
    old = {k: v for k, v in saved.items() if k not in ("world_x", "world_y", "heading")}
    other.restore_state(old)  # saved before the pose existed: it walked straight
    assert other.pose == (saved["x"], 0.0, 0.0)
    plant.reset()
    assert plant.pose == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("bad", [1.5, -1.0000001, float("nan"), float("inf"), "left", None])
def test_bad_turn_is_refused_with_its_value(bad):
    plant = paper_start()
    with pytest.raises(PlantError, match="turn") as err:
        plant.step(TRIPOD_A, 0.5, bad)
    assert repr(bad) in str(err.value) or str(bad) in str(err.value)
    assert plant.steps == 0 and plant.pose == (0.0, 0.0, 0.0)


# -- κ = 0 is the straight plant, bit for bit -------------------------------------------------------


def straight_transition(hip_x, max_leglim, leglim, stance_now, leg_ok, command, v_d):
    """The straight step as it stood before turning was added (a copy, the reference)."""
    new = [bool(s) and ok for s, ok in zip(command, leg_ok)]
    m = max_leglim
    half = m / 2.0
    feet = [hx + lim - half for hx, lim in zip(hip_x, leglim)]
    old_trace = centre_line_trace(feet, stance_now)
    new_trace = centre_line_trace(feet, new)
    sply = new_trace is not None and new_trace[0] <= 0.0 <= new_trace[1]
    overlap = (
        old_trace is not None
        and new_trace is not None
        and max(old_trace[0], new_trace[0]) <= min(old_trace[1], new_trace[1])
    )
    lim_p = max(new_trace[1], 0.0) / m if new_trace is not None else 0.0
    down = [leglim[i] for i in range(NUM_LEGS) if new[i]]
    lim_l = min(down) / m if down else 0.0
    if not (sply and overlap):
        return (False, 0.0, lim_p, lim_l, sply, overlap, tuple(new)), leglim
    dx = min(v_d, lim_p, lim_l)
    travel = dx * m
    after = [max(leglim[i] - travel, 0.0) if new[i] else m for i in range(NUM_LEGS)]
    return (True, dx, lim_p, lim_l, sply, overlap, tuple(new)), after


def random_walk(rng: random.Random, steps: int):
    for _ in range(steps):
        v_d = rng.choice([rng.random(), rng.random(), 0.0, 1.0, 1e-9, round(rng.random(), 1)])
        leg_ok = [rng.random() > 0.05 for _ in range(6)]
        stance = [rng.random() < 0.6 for _ in range(6)]
        yield stance, v_d, leg_ok


@pytest.mark.parametrize("hip_spacing,max_leglim,seed", [(12.0, 10.0, 1), (7.5, 3.3, 2)])
def test_zero_turn_is_the_straight_plant_bit_for_bit(hip_spacing, max_leglim, seed):
    rng = random.Random(seed)
    plant = HexapodPlant(hip_spacing, max_leglim)
    leglim, stance, x = list(plant.leglim_units), list(plant.stance), 0.0
    stable = 0
    for n, (command, v_d, leg_ok) in enumerate(random_walk(rng, 4000)):
        plant.leg_ok = leg_ok
        turn = rng.choice([0.0, -0.0])
        res = plant.step(command, v_d, turn)
        want, after = straight_transition(plant.hip_x, max_leglim, leglim, stance, leg_ok, command, v_d)
        got = (res.stable, res.dx, res.lim_p, res.lim_l, res.sply, res.traces_overlap, res.stance)
        assert [hexf(v) if isinstance(v, float) else v for v in got] == [
            hexf(v) if isinstance(v, float) else v for v in want], f"step {n + 1}"
        if res.stable:
            leglim, stance = after, list(res.stance)
            x += res.dx * max_leglim
            assert hexf(res.d_left) == hexf(res.dx) == hexf(res.d_right)
            stable += 1
        else:
            assert (res.d_left, res.d_right) == (0.0, 0.0)
        assert [hexf(v) for v in plant.leglim_units] == [hexf(v) for v in leglim]
        assert hexf(plant.x) == hexf(x) == hexf(plant.world_x)
        assert hexf(plant.world_y) == hexf(0.0) and hexf(plant.heading) == hexf(0.0)
    assert 300 < stable < 3900


def test_zero_turn_after_turning_walks_straight_along_the_heading():
    plant = paper_start()
    for n in range(4):
        plant.step(TRIPOD_A if n % 2 == 0 else TRIPOD_B, 0.5, 0.5)
    x0, y0, psi = plant.pose
    res = plant.step(TRIPOD_A, 0.5, 0.0)
    assert res.d_left == res.d_right == res.dx == 0.5
    assert plant.heading == psi
    assert plant.world_x == x0 + 5.0 * math.cos(psi) and plant.world_y == y0 + 5.0 * math.sin(psi)


def test_transition_default_turn_is_zero():
    plant = paper_start()
    args = (plant.hip_x, plant.max_leglim, plant.leglim_units, plant.stance, plant.leg_ok, TRIPOD_A, 0.9)
    assert transition(*args) == transition(*args, 0.0)
