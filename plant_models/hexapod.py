"""Kinematic static-stability model of the six-legged robot (paper section 2), with turning.

Geometry (body frame, x forward along the centre line, centre of gravity at the origin):

===  ============  =========  ======
leg  name          hip x      side
===  ============  =========  ======
1    left-front    +H         y = +w
2    left-middle   0          y = +w
3    left-rear     -H         y = +w
4    right-rear    -H         y = -w
5    right-middle  0          y = -w
6    right-front   +H         y = -w
===  ============  =========  ======

``H = hip_spacing`` (12 units), ``w = HALF_WIDTH`` (6 units; it matters only for turning).  Each leg has ``leglim`` units of backward travel left; its foot
stands at ``hip x + leglim - max_leglim / 2``.  A leg in return stroke (swing) is carried forward to
``leglim = max_leglim``, so a leg newly put down touches ground at its foremost position.

One call of :meth:`HexapodPlant.step` is one gait step (Eq. 2-6):

1. the commanded stance set forms the new support polygon (swing legs at their foremost position);
2. ``sply``: the centre of gravity lies in the new polygon (boundary counts as inside);
3. ``str``: ``sply`` and the old and new polygons' traces on the centre line overlap (Eq. 3);
4. stable: the body advances ``dx = min(v_d, lim_p, lim_l)`` (Eq. 4-5) and the stance legs lose
   ``dx * max_leglim`` of travel (Eq. 6); unstable: the robot falls, ``dx = 0`` and the state is
   left exactly as it was, so the next step starts again from the previous configuration.

Turning (the paper's third direction of future work).  The legs travel only along x, so the robot
turns like a tank: ``turn = κ`` in [-1, 1] asks the left stance legs to push back
``s_L = v_d (1 - κ)`` and the right ones ``s_R = v_d (1 + κ)`` (fractions of ``max_leglim``);
κ > 0 turns left (counter-clockwise), κ = ±1 holds one side still.  Stability and ``lim_p`` are
decided exactly as above, before the motion.  With κ ≠ 0 one scale factor

    σ = min(1, lim_p / v_d, lim_L / s_L, lim_R / s_R)

(``lim_L``, ``lim_R`` = least travel left of the left / right stance legs, normalised; a term with
a zero denominator is left out; ``v_d = 0`` gives σ = 0) shrinks both strides alike, so the turn
keeps its shape when a leg runs short: the realised strides are ``d_L = σ s_L``, ``d_R = σ s_R``,
the body advances ``dx = σ v_d`` (their mean, which is what the centre of gravity does on the
centre line), and the left / right stance legs lose ``d_L``, ``d_R`` times ``max_leglim`` of
travel (clamped at 0).  κ = 0 is the straight step above, the very same operations.

The plant also keeps a pose in the world: heading ψ (radians, counter-clockwise, accumulated, not
wrapped to ±π) and position (X, Y), all zero at the start.  Per stable step

    Δψ = (d_R - d_L) max_leglim / (2 w)
    X += dx max_leglim cos(ψ + Δψ / 2),   Y += dx max_leglim sin(ψ + Δψ / 2),   ψ += Δψ

so at σ = 1 the robot walks a circle of radius ``w / κ``; a fall leaves the pose as it was.  ``x``
stays the distance walked (the sum of ``dx max_leglim``); on a straight walk X equals x exactly
and Y and ψ stay 0.

The polygon's trace on the centre line has a closed form here: every left foot has ``y = +w`` and
every right foot ``y = -w``, so a point of the convex hull lies on ``y = 0`` exactly when it mixes
left and right feet half and half.  The trace is therefore
``[(min left x + min right x) / 2, (max left x + max right x) / 2]`` and does not depend on ``w``;
with no stance foot on one side there is no trace (and no stability).  ``tests/test_plant.py``
checks this against a general convex-hull containment test.
"""

from __future__ import annotations

import math
from typing import NamedTuple

LEG_NAMES = ("left-front", "left-middle", "left-rear", "right-rear", "right-middle", "right-front")
LEFT_LEGS = (0, 1, 2)
RIGHT_LEGS = (3, 4, 5)
NUM_LEGS = 6
HALF_WIDTH = 6.0  # w: the feet's distance from the centre line (units); sets the turning radius


class PlantError(ValueError):
    """A command or parameter the plant refuses; the message names the value."""


class StepResult(NamedTuple):
    """Outcome of one gait step (an immutable record; a named tuple because the controller's
    look-ahead makes millions of them, and a frozen dataclass costs about three times as much to
    build).

    ``dx``, ``lim_p`` and ``lim_l`` are normalised by ``max_leglim``.  Where a limit is undefined
    (no trace, no stance leg) it is reported as 0.0 rather than NaN, so that logs stay finite.
    ``lim_l`` is the least travel left over all stance legs, whatever the turn.  ``d_left`` and
    ``d_right`` are the strides the left and right stance legs realised (normalised; both equal
    ``dx`` when going straight, 0.0 after a fall).
    """

    stable: bool
    dx: float
    lim_p: float
    lim_l: float
    sply: bool  # configuration stability of the new polygon (Eq. 2)
    traces_overlap: bool  # old and new centre-line traces intersect (Eq. 3, second clause)
    stance: tuple[bool, ...]  # the stance set that was tried (commanded and able to bear load)
    d_left: float = 0.0  # realised stride of the left stance legs (normalised)
    d_right: float = 0.0  # realised stride of the right stance legs (normalised)

    @property
    def fell(self) -> bool:
        return not self.stable

    @property
    def legs_down(self) -> int:
        return sum(self.stance)


def _side_span(a: float, b: float, c: float, sa, sb, sc):
    """(min, max) of those of one side's three values a, b, c (feet or travels, in leg order) whose
    flag is set, or None: ``min()``/``max()`` of them (the first of equal values), written out
    because the controller's look-ahead steps the plant millions of times."""
    if sa:
        lo = hi = a
        if sb:
            if b < lo:
                lo = b
            if b > hi:
                hi = b
    elif sb:
        lo = hi = b
    elif sc:
        return c, c
    else:
        return None
    if sc:
        if c < lo:
            lo = c
        if c > hi:
            hi = c
    return lo, hi


def centre_line_trace(foot_x: list[float], stance: list[bool] | tuple[bool, ...]):
    """Interval ``(lo, hi)`` where the stance feet's convex hull crosses the centre line, or None."""
    left = _side_span(foot_x[0], foot_x[1], foot_x[2], stance[0], stance[1], stance[2])
    if left is None:
        return None
    right = _side_span(foot_x[3], foot_x[4], foot_x[5], stance[3], stance[4], stance[5])
    if right is None:
        return None
    return ((left[0] + right[0]) / 2.0, (left[1] + right[1]) / 2.0)


def _check_real(name: str, value: float, lo: float | None = None, hi: float | None = None) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise PlantError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(value):
        raise PlantError(f"{name} must be finite, got {value!r}")
    if lo is not None and value < lo or hi is not None and value > hi:
        raise PlantError(f"{name} must lie in [{lo}, {hi}], got {value!r}")
    return value


class HexapodPlant:
    """The paper's simplified hexapod (section 2), able to turn (see the module docstring).

    State: per leg the backward travel left (units) and whether it is in power stroke, the body
    position ``x`` (units, distance walked), the world pose ``world_x``, ``world_y`` (units) and
    ``heading`` (radians), step and fall counters, and which legs can bear load (``leg_ok``).
    Start state: all six legs in power stroke with ``leglim = max_leglim / 2``, pose zero.
    """

    def __init__(self, hip_spacing: float = 12.0, max_leglim: float = 10.0):
        self.hip_spacing = _check_real("hip_spacing", hip_spacing, 0.0)
        self.max_leglim = _check_real("max_leglim", max_leglim)
        if self.max_leglim <= 0.0:
            raise PlantError(f"max_leglim must be positive, got {max_leglim!r}")
        h = self.hip_spacing
        self.hip_x = (h, 0.0, -h, -h, 0.0, h)
        self.reset()

    def reset(self) -> None:
        """Back to the start state: all legs down at half travel, all legs able to bear load."""
        self._leglim = [self.max_leglim / 2.0] * NUM_LEGS
        self._stance = [True] * NUM_LEGS
        self.leg_ok = [True] * NUM_LEGS
        self.x = 0.0
        self.world_x = 0.0
        self.world_y = 0.0
        self.heading = 0.0
        self.steps = 0
        self.falls = 0

    # -- state -------------------------------------------------------------------------------
    @property
    def leglim(self) -> tuple[float, ...]:
        """Backward travel left per leg, normalised to [0, 1]: the network input (Eq. 9)."""
        m = self.max_leglim
        return tuple(v / m for v in self._leglim)

    @property
    def leglim_units(self) -> tuple[float, ...]:
        return tuple(self._leglim)

    @property
    def stance(self) -> tuple[bool, ...]:
        return tuple(self._stance)

    @property
    def pose(self) -> tuple[float, float, float]:
        """``(X, Y, heading)``: position in the world (units) and heading (radians, not wrapped)."""
        return (self.world_x, self.world_y, self.heading)

    def foot_x(self) -> list[float]:
        half = self.max_leglim / 2.0
        return [hx + lim - half for hx, lim in zip(self.hip_x, self._leglim)]

    def set_state(self, leglim: list[float], stance: list[bool]) -> None:
        """Put the legs in a given configuration (normalised leglim), e.g. the paper's start vector.

        A leg in return stroke always has full travel left; a swing leg given less is refused.
        """
        if len(leglim) != NUM_LEGS or len(stance) != NUM_LEGS:
            raise PlantError("set_state needs six leglim values and six stance flags")
        units = []
        for i, (v, s) in enumerate(zip(leglim, stance)):
            v = _check_real(f"leglim_{i + 1}", v, 0.0, 1.0)
            if not s and v != 1.0:
                raise PlantError(f"leg {i + 1} is in return stroke, so its leglim must be 1, got {v!r}")
            units.append(v * self.max_leglim)
        self._leglim = units
        self._stance = [bool(s) for s in stance]

    def get_state(self) -> dict:
        """Everything that defines the plant, as plain JSON types (for FMU state save/restore)."""
        return {
            "leglim": list(self._leglim),
            "stance": list(self._stance),
            "leg_ok": list(self.leg_ok),
            "x": self.x,
            "world_x": self.world_x,
            "world_y": self.world_y,
            "heading": self.heading,
            "steps": self.steps,
            "falls": self.falls,
        }

    def restore_state(self, state: dict) -> None:
        """Put back a :meth:`get_state` dict; one saved before the pose existed walked straight,
        so its pose is ``(x, 0, 0)``."""
        self._leglim = [float(v) for v in state["leglim"]]
        self._stance = [bool(v) for v in state["stance"]]
        self.leg_ok = [bool(v) for v in state["leg_ok"]]
        self.x = float(state["x"])
        self.world_x = float(state.get("world_x", self.x))
        self.world_y = float(state.get("world_y", 0.0))
        self.heading = float(state.get("heading", 0.0))
        self.steps = int(state["steps"])
        self.falls = int(state["falls"])

    # -- dynamics ----------------------------------------------------------------------------
    def step(self, stance, v_d: float, turn: float = 0.0) -> StepResult:
        """Apply one commanded configuration (six booleans, True = power stroke) at speed v_d and
        turn κ in [-1, 1] (0 = straight, > 0 = left).

        A leg whose ``leg_ok`` is False cannot bear load: commanded down, it stays in the air.
        """
        if len(stance) != NUM_LEGS:
            raise PlantError(f"stance needs six values, got {len(stance)}")
        v_d = _check_real("v_d", v_d, 0.0, 1.0)
        turn = _check_real("turn", turn, -1.0, 1.0)
        self.steps += 1
        res, leglim = transition(self.hip_x, self.max_leglim, self._leglim, self._stance, self.leg_ok, stance, v_d, turn)
        if not res.stable:
            self.falls += 1
            return res
        self._leglim = leglim
        self._stance = list(res.stance)
        m = self.max_leglim
        self.x += res.dx * m
        self.world_x, self.world_y, self.heading = advance_pose(
            self.world_x, self.world_y, self.heading, res.dx, res.d_left, res.d_right, m)
        return res


def advance_pose(world_x: float, world_y: float, heading: float, dx: float, d_left: float, d_right: float,
                 max_leglim: float):
    """The world pose after one stable step of strides ``d_left``, ``d_right`` and furthering ``dx``
    (normalised): ``(X, Y, heading)``.

    The heading turns by ``(d_right - d_left) max_leglim / (2 HALF_WIDTH)`` and the body moves
    ``dx max_leglim`` along the mean heading of the step.  Where that mean heading is zero its
    cosine and sine are 1 and the (signed) zero itself, exactly what ``math.cos``/``math.sin`` give,
    so a straight walk needs no trigonometry.
    """
    dpsi = (d_right - d_left) * max_leglim / (2.0 * HALF_WIDTH)
    mid = heading + dpsi / 2.0
    if mid == 0.0:
        c, s = 1.0, mid
    else:
        c, s = math.cos(mid), math.sin(mid)
    travel = dx * max_leglim
    return world_x + travel * c, world_y + travel * s, heading + dpsi


def transition(hip_x, max_leglim: float, leglim, stance_now, leg_ok, command, v_d: float, turn: float = 0.0):
    """One gait step (Eq. 2-6, and the turning step of the module docstring) as a pure function:
    ``(StepResult, new leglim in units)``.

    ``leglim`` (units) and ``stance_now`` are the configuration before the step, ``command`` the
    commanded strokes; ``v_d`` and ``turn`` are not checked here (:meth:`HexapodPlant.step` does);
    ``turn == 0`` is the straight step, operation for operation.  After a fall
    the returned leglim is the given one, unchanged.  :meth:`HexapodPlant.step` is this function
    plus its counters; the controller's look-ahead (:mod:`gait_controller.policy.gait_policy`) calls it too, so
    the plant and the controller's model of it are one code.
    """
    # Written out leg by leg (the look-ahead steps it millions of times); the operations and their
    # order are those of Eq. 2-6 as stated, min/max taking the first of equal values.
    c0, c1, c2, c3, c4, c5 = command
    o0, o1, o2, o3, o4, o5 = leg_ok
    n0, n1, n2, n3, n4, n5 = (bool(c0) and o0, bool(c1) and o1, bool(c2) and o2, bool(c3) and o3, bool(c4) and o4, bool(c5) and o5)
    new = (n0, n1, n2, n3, n4, n5)
    m = max_leglim
    half = m / 2.0
    l0, l1, l2, l3, l4, l5 = leglim
    h0, h1, h2, h3, h4, h5 = hip_x
    # swing legs sit at their foremost position
    feet = (h0 + l0 - half, h1 + l1 - half, h2 + l2 - half, h3 + l3 - half, h4 + l4 - half, h5 + l5 - half)
    old_trace = centre_line_trace(feet, stance_now)
    new_trace = centre_line_trace(feet, new)

    sply = new_trace is not None and new_trace[0] <= 0.0 <= new_trace[1]
    overlap = (
        old_trace is not None
        and new_trace is not None
        and max(old_trace[0], new_trace[0]) <= min(old_trace[1], new_trace[1])
    )
    lim_p = max(new_trace[1], 0.0) / m if new_trace is not None else 0.0
    down_left = _side_span(l0, l1, l2, n0, n1, n2)
    down_right = _side_span(l3, l4, l5, n3, n4, n5)
    if down_left is None:
        lim_l = down_right[0] / m if down_right is not None else 0.0
    elif down_right is None:
        lim_l = down_left[0] / m
    else:
        lim_l = min(down_left[0], down_right[0]) / m

    if not (sply and overlap):
        return StepResult(False, 0.0, lim_p, lim_l, sply, overlap, new, 0.0, 0.0), leglim

    if turn == 0.0:
        dx = d_left = d_right = min(v_d, lim_p, lim_l)
        travel_left = travel_right = dx * m
    else:
        # Turning: one scale factor sigma on both sides' strides (a stable step has stance legs on
        # both sides, so lim_L and lim_R exist).
        s_left = v_d * (1.0 - turn)
        s_right = v_d * (1.0 + turn)
        lim_left = down_left[0] / m
        lim_right = down_right[0] / m
        if v_d == 0.0:
            sigma = 0.0
        else:
            sigma = min(1.0, lim_p / v_d)
            if s_left != 0.0:
                sigma = min(sigma, lim_left / s_left)
            if s_right != 0.0:
                sigma = min(sigma, lim_right / s_right)
        d_left = sigma * s_left
        d_right = sigma * s_right
        dx = sigma * v_d
        travel_left = d_left * m
        travel_right = d_right * m
    # Eq. 6; the clamp absorbs the last-bit rounding of (lim_l * m) when dx == lim_l.
    after = [
        max(l0 - travel_left, 0.0) if n0 else m,
        max(l1 - travel_left, 0.0) if n1 else m,
        max(l2 - travel_left, 0.0) if n2 else m,
        max(l3 - travel_right, 0.0) if n3 else m,
        max(l4 - travel_right, 0.0) if n4 else m,
        max(l5 - travel_right, 0.0) if n5 else m,
    ]
    return StepResult(True, dx, lim_p, lim_l, sply, overlap, new, d_left, d_right), after
