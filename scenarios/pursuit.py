"""Following a path of waypoints: the pure-pursuit law the runner uses for ``[path]`` scenarios.

The controller FMU takes a turn input κ in [-1, 1]: left stance legs push back v_d (1 - κ), right
ones v_d (1 + κ), so at full stride the body walks a circle of radius w / κ (w = 6 units, the
half-width of the hips; κ > 0 turns left).  Nothing inside the FMUs knows about paths: before every
gait step the runner reads the plant's pose (world_x, world_y, heading) after the last step and
sets ``turn`` from it with this law:

1. **Closest point.**  Find the point of the path's polyline closest to the pose, searching only
   from the progress reached so far (arc length s along the path) up to ``search`` units further
   on; the progress never goes back.  The window keeps a figure-eight on its branch where the path
   crosses itself, and keeps a closed loop from counting as finished at its start.
2. **Target.**  The point L_d further along the path (arc length s + L_d, the lookahead
   distance), or the path's end where less than L_d is left.
3. **Bearing.**  α = (bearing from the pose to the target) - heading.
4. **Curvature.**  c = 2 sin α / L_d: the curvature of the circle through the pose, tangent to the
   heading, through a target at distance L_d.
5. **Turn.**  κ = clamp(c · w, -1, 1) with w = 6, since the curvature at full stride is κ / w.
   When the target lies behind the robot (cos α < 0) sin α would shrink as the error grows, so
   then κ = ±1 (the side of the target) instead: turn on the spot's tightest circle towards it.

The run ends when the pose comes within ``tolerance`` of the path's last point (for a closed
path: the first point again, after the progress has gone round to the last stretch).

The module imports only the standard library: the same law could run in any host.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

HALF_WIDTH = 6.0  # w: the hips' distance from the centre line (units); at full stride radius = w / κ


def clamp(value: float, lo: float = -1.0, hi: float = 1.0) -> float:
    return lo if value < lo else hi if value > hi else value


def pursuit_turn(pose: tuple[float, float, float], target: tuple[float, float], lookahead: float,
                 half_width: float = HALF_WIDTH) -> float:
    """κ that steers the pose (X, Y, heading in radians) towards ``target`` (steps 3-5 above)."""
    if not lookahead > 0.0:
        raise ValueError(f"lookahead must be positive, got {lookahead!r}")
    x, y, heading = pose
    tx, ty = target
    if tx == x and ty == y:
        return 0.0
    alpha = math.atan2(ty - y, tx - x) - heading
    s = math.sin(alpha)
    if math.cos(alpha) < 0.0:  # behind: the tightest turn towards it
        return 1.0 if s >= 0.0 else -1.0
    return clamp(2.0 * s / lookahead * half_width)


class Polyline:
    """A path through waypoints (open, or closed back to the first point) with arc lengths."""

    def __init__(self, waypoints: Sequence[Sequence[float]], closed: bool = False):
        pts = [(float(x), float(y)) for x, y in waypoints]
        if len(pts) < 2:
            raise ValueError(f"a path needs at least 2 waypoints, got {len(pts)}")
        if closed:
            pts.append(pts[0])
        self.points = pts
        self.closed = closed
        self.starts = [0.0]  # arc length at each point
        for (ax, ay), (bx, by) in zip(pts, pts[1:]):
            length = math.hypot(bx - ax, by - ay)
            if length == 0.0:
                raise ValueError(f"neighbouring waypoints must differ, got ({ax:g}, {ay:g}) twice")
            self.starts.append(self.starts[-1] + length)
        self.length = self.starts[-1]

    @property
    def end(self) -> tuple[float, float]:
        return self.points[-1]

    def point_at(self, s: float) -> tuple[float, float]:
        """The point at arc length s (clamped to the path)."""
        if s <= 0.0:
            return self.points[0]
        if s >= self.length:
            return self.points[-1]
        i = self._segment_of(s)
        (ax, ay), (bx, by) = self.points[i], self.points[i + 1]
        f = (s - self.starts[i]) / (self.starts[i + 1] - self.starts[i])
        return ax + f * (bx - ax), ay + f * (by - ay)

    def _segment_of(self, s: float) -> int:
        for i in range(len(self.points) - 1):
            if s < self.starts[i + 1]:
                return i
        return len(self.points) - 2

    def closest(self, x: float, y: float, s_from: float = 0.0, s_to: float | None = None) -> tuple[float, float]:
        """(arc length, distance) of the point of the path closest to (x, y), among the points
        with arc length in [s_from, s_to] (default: the whole path)."""
        s_to = self.length if s_to is None else min(s_to, self.length)
        s_from = max(0.0, min(s_from, s_to))
        best_s, best_d = s_from, math.inf
        for i in range(len(self.points) - 1):
            a, b = self.starts[i], self.starts[i + 1]
            if b < s_from or a > s_to:
                continue
            (ax, ay), (bx, by) = self.points[i], self.points[i + 1]
            seg = b - a
            # Projection onto the segment, as an arc length, kept inside the window.
            t = ((x - ax) * (bx - ax) + (y - ay) * (by - ay)) / (seg * seg)
            # Kept inside the window (still on this segment, which overlaps the window): the
            # distance is convex along the segment, so this is the window's closest point on it.
            s = min(max(a + clamp(t, 0.0, 1.0) * seg, s_from), s_to)
            f = (s - a) / seg
            px, py = ax + f * (bx - ax), ay + f * (by - ay)
            d = math.hypot(x - px, y - py)
            if d < best_d:
                best_s, best_d = s, d
        return best_s, best_d

    def distance(self, x: float, y: float) -> float:
        """Distance from (x, y) to the whole polyline (the path error)."""
        return self.closest(x, y)[1]


class PathFollower:
    """The pursuit of one run: call :meth:`turn` with the pose before every gait step."""

    def __init__(self, waypoints: Sequence[Sequence[float]], lookahead: float, closed: bool = False,
                 tolerance: float = 5.0, half_width: float = HALF_WIDTH, search: float | None = None):
        if not lookahead > 0.0:
            raise ValueError(f"lookahead must be positive, got {lookahead!r}")
        if not tolerance > 0.0:
            raise ValueError(f"tolerance must be positive, got {tolerance!r}")
        self.path = Polyline(waypoints, closed)
        self.lookahead = float(lookahead)
        self.tolerance = float(tolerance)
        self.half_width = float(half_width)
        # How far ahead of the progress the closest point is looked for: more than a gait step's
        # walk (at most max_leglim = 10 units) beyond the target.
        self.search = float(search) if search is not None else 2.0 * self.lookahead + 10.0
        self.progress = 0.0  # arc length of the closest point so far (never decreases)
        self.target = self.path.point_at(self.lookahead)

    def update(self, pose: tuple[float, float, float]) -> None:
        x, y, _ = pose
        s, _d = self.path.closest(x, y, self.progress, self.progress + self.search)
        self.progress = max(self.progress, s)
        self.target = self.path.point_at(self.progress + self.lookahead)

    def turn(self, pose: tuple[float, float, float]) -> float:
        """κ for the next gait step from the pose after the last one (moves the progress on)."""
        self.update(pose)
        return pursuit_turn(pose, self.target, self.lookahead, self.half_width)

    def reached(self, pose: tuple[float, float, float]) -> bool:
        """The pose is within ``tolerance`` of the path's end, on its last stretch."""
        ex, ey = self.path.end
        near_end = self.progress >= self.path.length - self.lookahead - self.tolerance
        return near_end and math.hypot(pose[0] - ex, pose[1] - ey) <= self.tolerance
