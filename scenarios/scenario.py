"""Scenario files: what to run, for how long, at which speeds, with which faults, and what to expect.

A scenario is a TOML file.  Every key, its type and its default (gait steps are numbered from 1;
step ``n`` runs from ``t = (n-1) T`` to ``t = n T``)::

    name = "tripod-0.9"            # required, text: names the run and its default log file
    description = "..."            # text, default ""
    gait_period = 1.0              # T in seconds, > 0 (default 1.0); sent to both FMUs
    steps = 300                    # required, gait steps to run, integer >= 1

    [master]                       # how fmpy couples the two FMUs (DESIGN section 5)
    algorithm = "gauss-seidel"     # "gauss-seidel" (default) or "jacobi"
    step_size = 1.0                # communication step h in s; default T (gauss-seidel), T/2 (jacobi);
                                   # 0 < h <= T and T/h an integer

    [speed]                        # the v_d profile, exactly one of the three keys:
    constant = 0.9                 #   v_d for the whole run
    steps = [[1, 0.1], [101, 0.5]] #   [step, v_d]: from that gait step on, v_d holds (first step = 1)
    ramp = [[1, 0.1], [50, 0.1], [90, 0.9]]
                                   #   [step, v_d] points joined linearly, held after the last one;
                                   #   equal neighbouring values give a constant stretch
                                   # every v_d lies in [0, 1] (0 = stand still); steps ascend, <= steps

    [turn]                         # the controller's turn input kappa, like [speed] (one of three keys):
    constant = 0.25                #   kappa for the whole run; > 0 turns left (counter-clockwise); at
    steps = [[1, 0.0], [51, 0.3]]  #   full stride the path is a circle of radius 6 / kappa units
    ramp = [[1, 0.0], [40, -0.5]]  #   every turn lies in [-1, 1]; without [turn] (or [path]) turn = 0

    [path]                         # instead of [turn]: waypoints the runner follows (scenarios.pursuit)
    waypoints = [[0, 0], [60, 0], [60, 60]]
                                   #   [X, Y] in plant units, world frame; the robot starts at [0, 0]
                                   #   facing +X; >= 2 points (>= 3 when closed), neighbours differ
    speed = 0.5                    #   v_d for the whole run (or a [speed] table, not both)
    lookahead = 12.0               #   pure-pursuit lookahead distance L_d in units (default 12)
    closed = false                 #   true: a loop back to the first point (do not repeat it)
    tolerance = 5.0                #   the run ends when the pose comes this close (units) to the last
                                   #   waypoint (the first one again when closed), else after `steps`

    faults = [[150, 3, false]]     # [step, leg, ok]: from gait step `step` on, the plant's leg_ok_<leg>
                                   # is `ok`; leg 1..6 (1-3 left front to rear, 4-6 right rear to front).
                                   # A top-level key: it must come before the first [table] header

    [controller]
    learning = false               # online reinforcement learning inside the controller FMU
    seed = 0                       # integer >= 0: the controller's random seed

    [log]
    scene = true                   # write /tf and /scene for Foxglove's 3D panel (default true)

    [expect]                       # all optional; `hexgait run` exits non-zero when one fails
    max_falls = 0                  # falls over the whole run at most this
    transient = 5                  # gait steps skipped after every change of v_d or leg_ok (default 5)
    min_dx_ratio = 0.99            # in every constant stretch: mean dx >= ratio * v_d
    settle_within = 3              # after every change of v_d (at step c, not the start), every
                                   # step from c + settle_within - 1 until the next change is good:
                                   # stable with |dx - v_d| <= 1e-9 ("dx = v_d again within 3 steps")
    max_path_error = 3.0           # [path] only: the pose after every gait step within this distance
                                   # (units) of the path's polyline
    returns_within = 2.0           # the final pose within this distance (units) of the start (0, 0)

    [[expect.segment]]             # expectations for one constant stretch ("segment")
    at = 100                       # required: the segment that contains gait step 100
    gait = "tripod"                # name_gait over the segment: tripod, tetrapod-like, wave-like,
                                   # standing, irregular
    min_mean_dx = 0.89             # mean dx over the segment at least this
    legs_down = 3.0                # mean legs in power stroke (borne by the plant) expected ...
    legs_down_tolerance = 0.25     # ... to within this (default 0.25)
    max_falls = 0                  # falls inside the segment at most this

A [path] scenario's ``steps`` is the most it may take: the run ends early when the goal is
reached, and not reaching it within ``steps`` is a failed expectation (``path_end``).

Segments are the stretches where v_d and every leg_ok stay constant (at least two steps); the
changing part of a ramp forms one "ramp" segment.  Expectations on a segment skip its first
``transient`` steps, the controller's settling time after a change.

:func:`load_scenario` reports every problem in a file at once, each naming its key, as a
:class:`ScenarioError`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

NUM_LEGS = 6
ALGORITHMS = ("gauss-seidel", "jacobi")
GAIT_NAMES = ("tripod", "tetrapod-like", "wave-like", "standing", "irregular")
DEFAULT_TRANSIENT = 5
DEFAULT_LEGS_DOWN_TOLERANCE = 0.25
DEFAULT_LOOKAHEAD = 12.0  # [path] lookahead L_d, plant units
DEFAULT_GOAL_TOLERANCE = 5.0  # [path] tolerance: the run ends this close to the last waypoint
# T/h must be an integer; allow for the rounding of decimal step sizes such as 0.1.
_RATIO_TOLERANCE = 1e-9


class ScenarioError(ValueError):
    """A scenario file with problems; ``problems`` lists them all, each starting with its key."""

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{source}: {len(self.problems)} problem(s) in the scenario:\n{lines}")


@dataclass(frozen=True)
class SegmentExpectation:
    at: int
    gait: str | None = None
    min_mean_dx: float | None = None
    legs_down: float | None = None
    legs_down_tolerance: float = DEFAULT_LEGS_DOWN_TOLERANCE
    max_falls: int | None = None


@dataclass(frozen=True)
class Expectations:
    max_falls: int | None = None
    transient: int = DEFAULT_TRANSIENT
    min_dx_ratio: float | None = None
    segments: tuple[SegmentExpectation, ...] = ()
    settle_within: int | None = None
    max_path_error: float | None = None  # units: the walked pose never farther from the path
    returns_within: float | None = None  # units: the final pose this close to the start (0, 0)


@dataclass(frozen=True)
class PathSpec:
    """The ``[path]`` table: waypoints (X, Y) in plant units, world frame (the robot starts at the
    origin facing +X), the pursuit's lookahead distance, a closed loop or not, and how close to
    the last waypoint (the first one again for a closed path) the run ends."""

    waypoints: tuple[tuple[float, float], ...]
    lookahead: float = DEFAULT_LOOKAHEAD
    closed: bool = False
    tolerance: float = DEFAULT_GOAL_TOLERANCE


@dataclass(frozen=True)
class Segment:
    """Gait steps ``first``..``last`` (inclusive) with one leg_ok state.

    ``kind`` is "constant" (one v_d throughout) or "ramp" (v_d changes every step).
    """

    first: int
    last: int
    v_d_first: float
    v_d_last: float
    leg_ok: tuple[bool, ...]
    kind: str

    @property
    def length(self) -> int:
        return self.last - self.first + 1

    def evaluated(self, transient: int) -> range:
        """The steps expectations look at: the segment without its first ``transient`` steps."""
        return range(self.first + transient, self.last + 1)

    def label(self) -> str:
        v = f"v_d {self.v_d_first:g}" if self.kind == "constant" else f"ramp v_d {self.v_d_first:.3g} -> {self.v_d_last:.3g}"
        failed = [str(i + 1) for i, ok in enumerate(self.leg_ok) if not ok]
        legs = f", leg {'/'.join(failed)} failed" if failed else ""
        return f"steps {self.first}-{self.last} ({v}{legs})"


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see the module docstring for the file format)."""

    name: str
    steps: int
    description: str = ""
    gait_period: float = 1.0
    algorithm: str = "gauss-seidel"
    step_size: float = 1.0
    speed_kind: str = "constant"  # constant | steps | ramp
    speed_points: tuple[tuple[int, float], ...] = ((1, 0.0),)
    turn_kind: str = "constant"  # constant | steps | ramp ([turn]; constant 0 without one)
    turn_points: tuple[tuple[int, float], ...] = ((1, 0.0),)
    path: PathSpec | None = None  # [path]: the runner sets turn each gait step (scenarios.pursuit)
    faults: tuple[tuple[int, int, bool], ...] = ()
    learning: bool = False
    seed: int = 0
    log_scene: bool = True
    expect: Expectations = field(default_factory=Expectations)
    source: str = "<scenario>"
    text: str = ""  # the file as written, attached to the log

    # -- the profile ---------------------------------------------------------------------------
    def v_d_at(self, step: int) -> float:
        """Desired furthering during gait step ``step`` (1-based)."""
        return profile_value(self.speed_kind, self.speed_points, step)

    def turn_at(self, step: int) -> float:
        """The ``[turn]`` profile's turn during gait step ``step`` (0 without one; a [path]
        scenario's turn comes from the pursuit at run time, :mod:`scenarios.pursuit`)."""
        return profile_value(self.turn_kind, self.turn_points, step)

    @property
    def path_waypoints(self) -> tuple[tuple[float, float], ...]:
        """The [path]'s waypoints (X, Y) in plant units, world frame; () without a path.  For a
        closed path the first point is not repeated at the end (the loop closes itself)."""
        return self.path.waypoints if self.path is not None else ()

    @property
    def path_closed(self) -> bool:
        return self.path is not None and self.path.closed

    def leg_ok_at(self, step: int) -> tuple[bool, ...]:
        ok = [True] * NUM_LEGS
        for s, leg, state in self.faults:  # sorted by step at load time
            if s <= step:
                ok[leg - 1] = state
        return tuple(ok)

    def profile(self) -> list[tuple[float, tuple[bool, ...]]]:
        """(v_d, leg_ok) for gait steps 1..steps."""
        return [(self.v_d_at(n), self.leg_ok_at(n)) for n in range(1, self.steps + 1)]

    def segments(self) -> list[Segment]:
        v, ok = zip(*self.profile())
        return find_segments(list(v), list(ok))

    @property
    def sim_time(self) -> float:
        return self.steps * self.gait_period


def profile_value(kind: str, pts: tuple[tuple[int, float], ...], step: int) -> float:
    """The value of a ``[speed]``/``[turn]`` profile during gait step ``step`` (1-based)."""
    if kind == "constant":
        return pts[0][1]
    if step <= pts[0][0]:
        return pts[0][1]
    if kind == "steps":
        value = pts[0][1]
        for s, v in pts:
            if s <= step:
                value = v
        return value
    for (s0, v0), (s1, v1) in zip(pts, pts[1:]):
        if s0 <= step <= s1:
            if step == s1 or v0 == v1:
                return v1 if step == s1 else v0
            # Interpolate in step counts (integers) so that the value does not depend on how
            # floating point accumulates; round to 12 digits so 0.1 -> 0.9 hits 0.5 exactly.
            return round(v0 + (v1 - v0) * (step - s0) / (s1 - s0), 12)
    return pts[-1][1]


def find_segments(v_d: list[float], leg_ok: list[tuple[bool, ...]], first_step: int = 1) -> list[Segment]:
    """Cut a run into segments: v_d and leg_ok constant for >= 2 steps, or a ramp between them.

    Used on the scenario's profile before a run and on the logged steps by ``hexgait review``,
    so both agree on what "segment 3" is.
    """
    n = len(v_d)
    # Maximal runs of identical (v_d, leg_ok).
    runs: list[tuple[int, int]] = []
    i = 0
    while i < n:
        j = i
        while j + 1 < n and v_d[j + 1] == v_d[i] and leg_ok[j + 1] == leg_ok[i]:
            j += 1
        runs.append((i, j))
        i = j + 1
    segments: list[Segment] = []
    pending: tuple[int, int] | None = None  # single-step runs collected into a ramp

    def flush_ramp() -> None:
        nonlocal pending
        if pending is not None:
            a, b = pending
            segments.append(Segment(a + first_step, b + first_step, v_d[a], v_d[b], tuple(leg_ok[a]), "ramp"))
            pending = None

    for a, b in runs:
        if b > a:
            flush_ramp()
            segments.append(Segment(a + first_step, b + first_step, v_d[a], v_d[a], tuple(leg_ok[a]), "constant"))
        elif pending is not None and leg_ok[a] == leg_ok[pending[0]]:
            pending = (pending[0], b)
        else:
            flush_ramp()
            pending = (a, b)
    flush_ramp()
    return segments


# -- loading and validation --------------------------------------------------------------------

TOP_KEYS = ("name", "description", "gait_period", "steps", "master", "speed", "turn", "path", "faults", "controller",
            "log", "expect")
MASTER_KEYS = ("algorithm", "step_size")
SPEED_KEYS = ("constant", "steps", "ramp")
PATH_KEYS = ("waypoints", "speed", "lookahead", "closed", "tolerance")
CONTROLLER_KEYS = ("learning", "seed")
LOG_KEYS = ("scene",)
EXPECT_KEYS = ("max_falls", "transient", "min_dx_ratio", "settle_within", "max_path_error", "returns_within", "segment")
SEGMENT_KEYS = ("at", "gait", "min_mean_dx", "legs_down", "legs_down_tolerance", "max_falls")


def _type_name(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "text", list: "a list", dict: "a table"}.get(
        type(value), type(value).__name__
    )


class _Checker:
    """Collects problems instead of stopping at the first, each prefixed with the key's path."""

    def __init__(self) -> None:
        self.problems: list[str] = []

    def add(self, key: str, message: str) -> None:
        self.problems.append(f"{key}: {message}")

    def unknown(self, table: dict, known: tuple[str, ...], prefix: str) -> None:
        for k in table:
            if k not in known:
                hint = ""
                if prefix and k in TOP_KEYS:
                    # TOML puts every key after a [table] header into that table.
                    hint = f"; top-level key {k!r} must come before the first [table] header"
                self.add(f"{prefix}{k}", f"unknown key (known here: {', '.join(known)}){hint}")

    def number(self, key: str, value: Any, lo: float | None = None, hi: float | None = None, positive: bool = False) -> float | None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.add(key, f"must be a number, got {_type_name(value)} ({value!r})")
            return None
        value = float(value)
        if not math.isfinite(value):
            self.add(key, f"must be finite, got {value!r}")
            return None
        if positive and value <= 0.0:
            self.add(key, f"must be positive, got {value!r}")
            return None
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            if hi is None:
                self.add(key, f"must be at least {lo:g}, got {value!r}")
            elif lo is None:
                self.add(key, f"must be at most {hi:g}, got {value!r}")
            else:
                self.add(key, f"must lie in [{lo:g}, {hi:g}], got {value!r}")
            return None
        return value

    def integer(self, key: str, value: Any, lo: int | None = None, hi: int | None = None) -> int | None:
        if isinstance(value, bool) or not isinstance(value, int):
            self.add(key, f"must be an integer, got {_type_name(value)} ({value!r})")
            return None
        if lo is not None and value < lo:
            self.add(key, f"must be at least {lo}, got {value}")
            return None
        if hi is not None and value > hi:
            self.add(key, f"must be at most {hi}, got {value}")
            return None
        return value

    def entry(self, key: str, value: Any, shape: str, *readers: Callable[[Any], Any]) -> tuple | None:
        """A list entry of ``len(readers)`` values (``shape`` names it: "a [step, v_d] pair"), each read
        and checked by its reader (which adds its own problems); None where the entry is not such a
        list or a value is bad."""
        if not isinstance(value, list) or len(value) != len(readers):
            self.add(key, f"must be {shape}, got {value!r}")
            return None
        got = tuple(read(v) for read, v in zip(readers, value))
        return None if any(g is None for g in got) else got

    def boolean(self, key: str, value: Any) -> bool | None:
        if not isinstance(value, bool):
            self.add(key, f"must be true or false, got {_type_name(value)} ({value!r})")
            return None
        return value

    def text(self, key: str, value: Any) -> str | None:
        if not isinstance(value, str):
            self.add(key, f"must be text, got {_type_name(value)} ({value!r})")
            return None
        return value

    def table(self, key: str, value: Any) -> dict:
        if not isinstance(value, dict):
            self.add(key, f"must be a table ([{key}]), got {_type_name(value)}")
            return {}
        return value


def _profile(c: _Checker, raw: Any, steps: int | None, table: str, value: str, lo: float, hi: float,
             what: str) -> tuple[str, tuple[tuple[int, float], ...]] | None:
    """A ``[speed]``-like table (``[speed]``, ``[turn]``): exactly one of constant, steps, ramp.

    ``value`` names the quantity in messages (v_d, turn), every value must lie in [lo, hi]."""
    prof = c.table(table, raw)
    if not prof and isinstance(raw, dict):
        c.add(table, "needs one of constant, steps, ramp")
        return None
    c.unknown(prof, SPEED_KEYS, f"{table}.")
    given = [k for k in SPEED_KEYS if k in prof]
    if len(given) > 1:
        c.add(table, f"give exactly one of constant, steps, ramp (got {', '.join(given)})")
        return None
    if not given:
        if prof:
            c.add(table, "needs one of constant, steps, ramp")
        return None
    kind = given[0]
    if kind == "constant":
        v = c.number(f"{table}.constant", prof["constant"], lo, hi)
        return None if v is None else ("constant", ((1, v),))
    pts = prof[kind]
    if not isinstance(pts, list) or not pts:
        c.add(f"{table}.{kind}", f"must be a non-empty list of [step, {value}] pairs, got {pts!r}")
        return None
    out: list[tuple[int, float]] = []
    ok = True
    for i, p in enumerate(pts):
        key = f"{table}.{kind}[{i}]"
        got = c.entry(key, p, f"a [step, {value}] pair",
                      lambda a: c.integer(f"{key} step", a, 1, steps), lambda b: c.number(f"{key} {value}", b, lo, hi))
        if got is None:
            ok = False
            continue
        s, v = got
        if out and s <= out[-1][0]:
            c.add(f"{key} step", f"steps must ascend, got {s} after {out[-1][0]}")
            ok = False
        out.append((s, v))
    if not ok:
        return None
    if kind == "steps" and out[0][0] != 1:
        c.add(f"{table}.steps[0] step", f"the first entry must be at step 1 ({what} from the start), got {out[0][0]}")
        return None
    return kind, tuple(out)


def _speed(c: _Checker, raw: Any, steps: int | None) -> tuple[str, tuple[tuple[int, float], ...]] | None:
    return _profile(c, raw, steps, "speed", "v_d", 0.0, 1.0, "v_d")


def _turn(c: _Checker, raw: Any, steps: int | None) -> tuple[str, tuple[tuple[int, float], ...]] | None:
    return _profile(c, raw, steps, "turn", "turn", -1.0, 1.0, "turn")


def _path(c: _Checker, raw: Any) -> tuple["PathSpec | None", float | None]:
    """The ``[path]`` table: (the path, its ``speed`` if given)."""
    t = c.table("path", raw)
    c.unknown(t, PATH_KEYS, "path.")
    speed = c.number("path.speed", t["speed"], 0.0, 1.0) if "speed" in t else None
    lookahead = DEFAULT_LOOKAHEAD
    if "lookahead" in t:
        lookahead = c.number("path.lookahead", t["lookahead"], positive=True)
    tolerance = DEFAULT_GOAL_TOLERANCE
    if "tolerance" in t:
        tolerance = c.number("path.tolerance", t["tolerance"], positive=True)
    closed = c.boolean("path.closed", t.get("closed", False))
    if "waypoints" not in t:
        if isinstance(raw, dict):
            c.add("path.waypoints", "missing (a list of [X, Y] points in plant units, the robot starts at [0, 0] facing +X)")
        return None, speed
    raw_pts = t["waypoints"]
    if not isinstance(raw_pts, list):
        c.add("path.waypoints", f"must be a list of [X, Y] points, got {_type_name(raw_pts)}")
        return None, speed
    pts: list[tuple[float, float]] = []
    ok = True
    for i, p in enumerate(raw_pts):
        key = f"path.waypoints[{i}]"
        got = c.entry(key, p, "an [X, Y] point", lambda a: c.number(f"{key} X", a), lambda b: c.number(f"{key} Y", b))
        if got is None:
            ok = False
            continue
        x, y = got
        if pts and (x, y) == pts[-1]:
            c.add(key, f"repeats the point before it ({x:g}, {y:g}); neighbouring waypoints must differ")
            ok = False
        pts.append((x, y))
    need = 3 if closed else 2
    if ok and len(pts) < need:
        c.add("path.waypoints", f"needs at least {need} points{' for a closed path' if closed else ''}, got {len(pts)}")
        ok = False
    if ok and closed and pts[0] == pts[-1]:
        c.add("path.waypoints", "with closed = true leave out the repeated first point at the end (the path closes itself)")
        ok = False
    if not ok or lookahead is None or tolerance is None or closed is None:
        return None, speed
    return PathSpec(tuple(pts), lookahead, bool(closed), tolerance), speed


def _faults(c: _Checker, raw: Any, steps: int | None) -> tuple[tuple[int, int, bool], ...]:
    if not isinstance(raw, list):
        c.add("faults", f"must be a list of [step, leg, ok] triples, got {_type_name(raw)}")
        return ()
    def leg_number(key: str, leg: Any) -> int | None:
        if isinstance(leg, bool) or not isinstance(leg, int) or not 1 <= leg <= NUM_LEGS:
            c.add(key, f"must be a leg number 1..6 (the hexapod has six legs), got {leg!r}")
            return None
        return leg

    out = []
    for i, f in enumerate(raw):
        key = f"faults[{i}]"
        got = c.entry(key, f, "a [step, leg, ok] triple", lambda a: c.integer(f"{key} step", a, 1, steps),
                      lambda b: leg_number(f"{key} leg", b), lambda d: c.boolean(f"{key} ok", d))
        if got is not None:
            out.append(got)
    # Stable sort: entries at the same step apply in file order.
    return tuple(sorted(out, key=lambda f: f[0]))


def _expect(c: _Checker, raw: Any, steps: int | None) -> tuple[Expectations, list[tuple[str, int]]]:
    e = c.table("expect", raw)
    c.unknown(e, EXPECT_KEYS, "expect.")
    max_falls = c.integer("expect.max_falls", e["max_falls"], 0) if "max_falls" in e else None
    transient = DEFAULT_TRANSIENT
    if "transient" in e:
        t = c.integer("expect.transient", e["transient"], 0)
        transient = t if t is not None else DEFAULT_TRANSIENT
    ratio = c.number("expect.min_dx_ratio", e["min_dx_ratio"], 0.0, 1.0) if "min_dx_ratio" in e else None
    settle = c.integer("expect.settle_within", e["settle_within"], 1) if "settle_within" in e else None
    path_error = c.number("expect.max_path_error", e["max_path_error"], 0.0) if "max_path_error" in e else None
    returns = c.number("expect.returns_within", e["returns_within"], 0.0) if "returns_within" in e else None
    segs: list[SegmentExpectation] = []
    ats: list[tuple[str, int]] = []
    raw_segs = e.get("segment", [])
    if not isinstance(raw_segs, list):
        c.add("expect.segment", "must be an array of tables ([[expect.segment]])")
        raw_segs = []
    for i, s in enumerate(raw_segs):
        key = f"expect.segment[{i}]"
        if not isinstance(s, dict):
            c.add(key, f"must be a table, got {_type_name(s)}")
            continue
        c.unknown(s, SEGMENT_KEYS, f"{key}.")
        if "at" not in s:
            c.add(f"{key}.at", "missing: which gait step's segment these expectations are for")
            continue
        at = c.integer(f"{key}.at", s["at"], 1, steps)
        gait = None
        if "gait" in s:
            gait = c.text(f"{key}.gait", s["gait"])
            if gait is not None and gait not in GAIT_NAMES:
                c.add(f"{key}.gait", f"unknown gait {gait!r} (known: {', '.join(GAIT_NAMES)})")
                gait = None
        mdx = c.number(f"{key}.min_mean_dx", s["min_mean_dx"], 0.0, 1.0) if "min_mean_dx" in s else None
        ld = c.number(f"{key}.legs_down", s["legs_down"], 0.0, 6.0) if "legs_down" in s else None
        tol = DEFAULT_LEGS_DOWN_TOLERANCE
        if "legs_down_tolerance" in s:
            t = c.number(f"{key}.legs_down_tolerance", s["legs_down_tolerance"], 0.0, 6.0)
            tol = t if t is not None else tol
        mf = c.integer(f"{key}.max_falls", s["max_falls"], 0) if "max_falls" in s else None
        if at is not None:
            segs.append(SegmentExpectation(at, gait, mdx, ld, tol, mf))
            ats.append((f"{key}.at", at))
    return Expectations(max_falls, transient, ratio, tuple(segs), settle, path_error, returns), ats


def parse_scenario(data: dict, source: str = "<scenario>", text: str = "") -> Scenario:
    """Validate a parsed TOML document; raise :class:`ScenarioError` listing every problem."""
    c = _Checker()
    c.unknown(data, TOP_KEYS, "")
    name = c.text("name", data["name"]) if "name" in data else c.add("name", "missing (a short name for the run)")
    if isinstance(name, str) and not name.strip():
        c.add("name", "must not be empty")
    description = c.text("description", data.get("description", "")) or ""
    period = c.number("gait_period", data.get("gait_period", 1.0), positive=True)
    steps = None
    if "steps" in data:
        steps = c.integer("steps", data["steps"], 1)
    else:
        c.add("steps", "missing (how many gait steps to run)")

    master = c.table("master", data.get("master", {}))
    c.unknown(master, MASTER_KEYS, "master.")
    algorithm = master.get("algorithm", "gauss-seidel")
    if c.text("master.algorithm", algorithm) is not None and algorithm not in ALGORITHMS:
        c.add("master.algorithm", f"must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    step_size = None
    if "step_size" in master:
        step_size = c.number("master.step_size", master["step_size"], positive=True)
        if step_size is not None and period is not None:
            ratio = period / step_size
            if step_size > period * (1 + _RATIO_TOLERANCE):
                c.add("master.step_size", f"must not exceed gait_period {period:g} s (h = T/n: docs/fmus.md, Behaviour), got {step_size:g}")
            elif abs(ratio - round(ratio)) > _RATIO_TOLERANCE * max(1.0, ratio):
                c.add("master.step_size", f"gait_period / step_size must be an integer (h = T/n: docs/fmus.md, Behaviour), got {period:g} / {step_size:g} = {ratio:g}")
            elif algorithm == "jacobi" and round(ratio) < 2:
                c.add("master.step_size", f"jacobi needs step_size <= gait_period / 2 (h = T/n: docs/fmus.md, Behaviour), got {step_size:g}")
    elif period is not None:
        step_size = period / 2.0 if algorithm == "jacobi" else period

    path, path_speed = (None, None)
    if "path" in data:
        path, path_speed = _path(c, data["path"])
        if "turn" in data:
            c.add("path", "give [turn] or [path], not both: with a [path] the runner sets turn every gait step")
    speed = None
    if "speed" in data:
        if "path" in data and isinstance(data["path"], dict) and "speed" in data["path"]:
            c.add("path.speed", "give the speed in [path] speed or in a [speed] table, not both")
        speed = _speed(c, data["speed"], steps)
    elif path_speed is not None:
        speed = ("constant", ((1, path_speed),))
    elif not ("path" in data and isinstance(data["path"], dict) and "speed" in data["path"]):
        c.add("speed", "missing (the v_d profile: [speed] with constant, steps or ramp"
                       + (", or [path] speed)" if "path" in data else ")"))
    turn = ("constant", ((1, 0.0),))
    if "turn" in data:
        turn = _turn(c, data["turn"], steps)
    faults = _faults(c, data.get("faults", []), steps)

    ctl = c.table("controller", data.get("controller", {}))
    c.unknown(ctl, CONTROLLER_KEYS, "controller.")
    learning = c.boolean("controller.learning", ctl.get("learning", False))
    seed = c.integer("controller.seed", ctl.get("seed", 0), 0, 2**31 - 1)

    log = c.table("log", data.get("log", {}))
    c.unknown(log, LOG_KEYS, "log.")
    scene = c.boolean("log.scene", log.get("scene", True))

    expect, ats = _expect(c, data.get("expect", {}), steps)
    if expect.max_path_error is not None and "path" not in data:
        c.add("expect.max_path_error", "needs a [path] (the distance is measured from the path's polyline)")

    if steps is not None and speed is not None:
        # Checks that need the whole profile: each expected segment must exist and be long enough.
        # Run even when other keys have problems, so that the user sees everything at once.
        profile = Scenario(name="", steps=steps, speed_kind=speed[0], speed_points=speed[1], faults=faults)
        segments = profile.segments()
        for key, at in ats:
            seg = next(g for g in segments if g.first <= at <= g.last)
            if seg.kind != "constant":
                c.add(key, f"step {at} lies in a ramp ({seg.label()}); pick a step in a constant stretch")
            elif not seg.evaluated(expect.transient):
                c.add(key, f"the segment of step {at} ({seg.label()}) is not longer than expect.transient = {expect.transient}")
    if c.problems:
        raise ScenarioError(source, c.problems)
    return Scenario(
        name=name, steps=steps, description=description, gait_period=period, algorithm=algorithm,
        step_size=step_size, speed_kind=speed[0], speed_points=speed[1], turn_kind=turn[0], turn_points=turn[1],
        path=path, faults=faults,
        learning=learning, seed=seed, log_scene=scene, expect=expect, source=source, text=text,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; :class:`ScenarioError` lists every problem found."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(str(path), ["file not found"]) from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(str(path), [f"cannot read the file ({e})"]) from None
    return loads_scenario(text, str(path))


def loads_scenario(text: str, source: str = "<scenario>") -> Scenario:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(source, [f"not valid TOML: {e}"]) from None
    return parse_scenario(data, source, text)


def library_dir() -> Path:
    """The scenario library shipped with hexgait."""
    return Path(__file__).parent / "library"


class ScenarioNotFound(ScenarioError):
    """Neither a file nor a library scenario of that name; the message lists the library and
    suggests the nearest names."""

    def __init__(self, name: str, library: list[str]):
        import difflib

        self.source, self.library = name, library
        stem = Path(name).name.removesuffix(".toml")
        self.suggestions = difflib.get_close_matches(stem, library, n=3, cutoff=0.6)
        self.problems = ["no such file, and no library scenario of that name"]
        near = self.suggestions
        hint = f"; did you mean {', '.join(near[:-1]) + ' or ' if len(near) > 1 else ''}{near[-1]}?" if near else ""
        ValueError.__init__(self, f"{name}: no such file, and no library scenario of that name{hint}\n"
                                  f"library scenarios ({library_dir()}): {', '.join(library)}")


def library_names() -> list[str]:
    return sorted(p.stem for p in library_dir().glob("*.toml"))


def resolve_scenario_path(name: str | Path) -> Path:
    """A path as given, or the name of a library scenario ("speed-ramp" or "speed-ramp.toml").

    Raises :class:`ScenarioNotFound` (a :class:`ScenarioError`) when it is neither."""
    p = Path(name)
    if p.exists():
        return p
    lib = library_dir() / (p.name if p.suffix == ".toml" else f"{p.name}.toml")
    if lib.exists():
        return lib
    raise ScenarioNotFound(str(name), library_names())
