"""The MCAP log of a scenario run, for Foxglove and for ``hexgait review``.

:class:`McapLogger` is an observer of the runner (see :class:`scenarios.steps.RunObserver`); it
writes one MCAP file, JSON-encoded, every channel with a JSON Schema:

=================  =========================  =================================================
topic              schema                     content
=================  =========================  =================================================
``/hexapod/step``  ``hexgait.GaitStep``       one flat message per gait step (steps.STEP_SCHEMA)
``/tf``            ``foxglove.FrameTransform``  world -> body: the plant's pose (world_x, world_y
                                              and the heading as a rotation about z)
``/scene``         ``foxglove.SceneUpdate``   in the ``body`` frame: body, legs, feet (stance feet
                                              coloured), the support polygon and the centre of
                                              gravity; in the ``world`` frame: the path walked so
                                              far (a line strip) and the scenario's waypoints
``/log``           ``foxglove.Log``           run start/end, speed and turn changes, leg faults,
                                              falls, the path pursuit's turn at its limit, turns
                                              the controller caps, warnings and errors
=================  =========================  =================================================

Log times are simulation time in integer nanoseconds (gait step n at ``n * gait_period``), never
wall-clock time: the same scenario run twice gives byte-identical files.  The MCAP metadata
record ``hexgait`` holds the scenario, FMU GUIDs and sha256, versions and seed (and, when the
scenario has a path, its waypoints as JSON in ``path_waypoints`` and ``path_closed``); the scenario
file itself is an attachment.  A run that finishes adds the record ``hexgait_result``: the run's
summary (falls, final pose, whether a path's end was reached...), as the last ``/log`` line says it.

:meth:`McapLogger.close` finishes the file (summary, indexes) and is safe to call from a
``finally`` block after a failure or Ctrl-C: the file is then still complete and readable, and
its ``/log`` ends with the error that stopped the run.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

from .steps import NUM_LEGS, STEP_SCHEMA, GaitStep, RunStart

FOXGLOVE_DIR = Path(__file__).parent / "foxglove"
LAYOUT_PATH = FOXGLOVE_DIR / "hexgait-layout.json"

TOPIC_STEP = "/hexapod/step"
TOPIC_TF = "/tf"
TOPIC_SCENE = "/scene"
TOPIC_LOG = "/log"

# Plant geometry for drawing (DESIGN 2): hips at x = +H, 0, -H, -H, 0, +H; left legs at y = +w,
# right legs at y = -w; foot x = hip x + leglim_units - max_leglim / 2.
HIP_SPACING = 12.0
HALF_WIDTH = 6.0
MAX_LEGLIM = 10.0
HIP_X = (HIP_SPACING, 0.0, -HIP_SPACING, -HIP_SPACING, 0.0, HIP_SPACING)
SIDE_Y = (HALF_WIDTH,) * 3 + (-HALF_WIDTH,) * 3
# Drawing only: 1 plant unit = 5 cm, so the robot is about 1.4 m long in Foxglove's 3D panel.
SCENE_SCALE = 0.05
BODY_Z = 4.0  # hip height, units
SWING_Z = 2.0  # foot height of a leg in return stroke, units

# "Stands still": this many gait steps in a row without furthering while v_d > 0.  Every gait of
# the bank furthers at every step, and a recovery after a fall or a failed leg takes at most 4
# steps (docs/beyond-the-paper.md, failure instants); 10 is well above that, so the warning never fires on a
# recovery, and it equals the period of the lookahead policy's repair probe (R10), so a braced
# robot is reported within one probe cycle (10 s of log time at T = 1 s).
STILL_WARNING_STEPS = 10
LOG_LEVEL = {"debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}
LOG_NAME = "hexgait"


@lru_cache(maxsize=None)
def foxglove_schema(name: str) -> dict:
    """One of the shipped Foxglove schemas ("SceneUpdate", "FrameTransform", "Log") as a dict."""
    return json.loads((FOXGLOVE_DIR / f"{name}.json").read_text(encoding="utf-8"))


def schemas() -> dict[str, dict]:
    """topic -> (schema name, JSON Schema) of every channel, for writers and validating tests."""
    return {
        TOPIC_STEP: STEP_SCHEMA,
        TOPIC_TF: foxglove_schema("FrameTransform"),
        TOPIC_SCENE: foxglove_schema("SceneUpdate"),
        TOPIC_LOG: foxglove_schema("Log"),
    }


def minified(obj: dict | bytes) -> bytes:
    """Compact, key-order-preserving JSON without NaN/inf (allow_nan=False raises on them).
    Bytes are taken as minified already (:func:`scene_bytes`) and returned as they are."""
    if isinstance(obj, bytes):
        return obj
    return json.dumps(obj, separators=(",", ":"), allow_nan=False, ensure_ascii=False).encode("utf-8")


def stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


# -- scene geometry --------------------------------------------------------------------------------

def _vec(x: float, y: float, z: float) -> dict:
    s = SCENE_SCALE
    return {"x": x * s, "y": y * s, "z": z * s}


def _pose(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> dict:
    return {"position": _vec(x, y, z), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict:
    return {"r": r, "g": g, "b": b, "a": a}


STANCE_COLOR = _color(1.0, 0.55, 0.0)
SWING_COLOR = _color(0.7, 0.7, 0.75)
FAILED_COLOR = _color(0.85, 0.1, 0.1)
BODY_COLOR = _color(0.25, 0.35, 0.55, 0.9)
POLYGON_COLOR = _color(0.1, 0.75, 0.3)
FALL_COLOR = _color(0.9, 0.1, 0.1)
PATH_COLOR = _color(1.0, 0.85, 0.2)
WAYPOINT_COLOR = _color(0.2, 0.8, 1.0)
WAYPOINT_LINE_COLOR = _color(0.2, 0.8, 1.0, 0.5)
PATH_Z = 0.1  # the path and the waypoints just above the ground (units), under the support polygon's


def convex_hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Counter-clockwise hull (Andrew's monotone chain), for drawing the support polygon."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def foot_positions(leglim: tuple[float, ...], stance: tuple[bool, ...]) -> list[tuple[float, float, float]]:
    """Feet in the body frame (plant units): stance feet on the ground, swing feet lifted."""
    out = []
    for i in range(NUM_LEGS):
        fx = HIP_X[i] + leglim[i] * MAX_LEGLIM - MAX_LEGLIM / 2.0
        out.append((fx, SIDE_Y[i], 0.0 if stance[i] else SWING_Z))
    return out


def scene_update(t_ns: int, leglim: tuple[float, ...], stance: tuple[bool, ...], leg_ok: tuple[bool, ...],
                 stable: bool = True, path=None, waypoints=(), closed: bool = False) -> dict:
    """The hexapod as one foxglove.SceneUpdate entity in the ``body`` frame (drawn at its pose by
    /tf), then, in the ``world`` frame, the path walked (``path``: (X, Y) points in plant units, a
    :class:`WalkedPath` too; None leaves the entity out) and the ``waypoints`` (none: no entity;
    ``closed``: their route loops back to the first)."""
    entities = [hexapod_entity(t_ns, leglim, stance, leg_ok, stable)]
    if path is not None:
        entities.append(path_entity(t_ns, path.points if isinstance(path, WalkedPath) else path))
    if waypoints:
        entities.append(waypoints_entity(t_ns, waypoints, closed))
    return {"deletions": [], "entities": entities}


def hexapod_entity(t_ns: int, leglim: tuple[float, ...], stance: tuple[bool, ...], leg_ok: tuple[bool, ...],
                   stable: bool = True) -> dict:
    """The robot in the ``body`` frame: body, legs, feet, support polygon, centre of gravity."""
    ts = stamp(t_ns)
    feet = foot_positions(leglim, stance)
    legs_points, legs_colors, spheres = [], [], []
    for i, (fx, fy, fz) in enumerate(feet):
        color = FAILED_COLOR if not leg_ok[i] else (STANCE_COLOR if stance[i] else SWING_COLOR)
        hip_y = SIDE_Y[i] * 0.66
        legs_points += [_vec(HIP_X[i], hip_y, BODY_Z), _vec(fx, fy, fz)]
        legs_colors += [color, color]
        size = 1.6 if stance[i] else 1.0
        spheres.append({"pose": _pose(fx, fy, fz), "size": _vec(size, size, size), "color": color})
    hull = convex_hull([(f[0], f[1]) for f, s in zip(feet, stance) if s])
    lines = [{
        "type": 2, "pose": _pose(), "thickness": 0.03, "scale_invariant": False,
        "points": legs_points, "color": SWING_COLOR, "colors": legs_colors, "indices": [],
    }]
    if len(hull) >= 2:
        lines.append({
            "type": 1, "pose": _pose(), "thickness": 0.02, "scale_invariant": False,
            "points": [_vec(x, y, 0.05) for x, y in hull], "color": POLYGON_COLOR, "colors": [], "indices": [],
        })
    # The centre of gravity's ground projection: green when the step was stable, red on a fall.
    spheres.append({"pose": _pose(0.0, 0.0, 0.05), "size": _vec(1.2, 1.2, 0.3),
                    "color": POLYGON_COLOR if stable else FALL_COLOR})
    body_len = 2 * HIP_SPACING + 4.0
    entity = {
        "timestamp": ts, "frame_id": "body", "id": "hexapod", "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": True,
        "metadata": [{"key": "legs_down", "value": str(sum(stance))}],
        "arrows": [],
        "cubes": [{"pose": _pose(0.0, 0.0, BODY_Z), "size": _vec(body_len, 2 * HALF_WIDTH * 0.66, 1.5),
                   "color": BODY_COLOR}],
        "spheres": spheres, "cylinders": [], "lines": lines, "triangles": [], "texts": [], "models": [],
    }
    return entity


def _world_point(x: float, y: float) -> dict:
    """A point of the path or the waypoints in the world frame, metres rounded to 0.1 mm (the
    path is written whole in every /scene message: short numbers keep the log small)."""
    s = SCENE_SCALE
    return {"x": round(x * s, 4), "y": round(y * s, 4), "z": round(PATH_Z * s, 4)}


def _world_entity(t_ns: int, ident: str, spheres: list, lines: list, texts: list) -> dict:
    return {
        "timestamp": stamp(t_ns), "frame_id": "world", "id": ident, "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": True, "metadata": [], "arrows": [], "cubes": [], "spheres": spheres, "cylinders": [],
        "lines": lines, "triangles": [], "texts": texts, "models": [],
    }


def path_entity(t_ns: int, points) -> dict:
    """The path walked so far, (X, Y) in plant units, as one line strip in the ``world`` frame."""
    line = {"type": 0, "pose": _pose(), "thickness": 0.025, "scale_invariant": False,
            "points": [_world_point(x, y) for x, y in points], "color": PATH_COLOR, "colors": [], "indices": []}
    return _world_entity(t_ns, "path", [], [line], [])


def waypoints_entity(t_ns: int, waypoints, closed: bool = False) -> dict:
    """The scenario's waypoints in the ``world`` frame: a numbered sphere at each, joined in the
    order they are to be reached (a line strip; a line loop when the path is ``closed``)."""
    pts = [_world_point(x, y) for x, y in waypoints]
    spheres = [{"pose": {"position": p, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                "size": _vec(2.0, 2.0, 2.0), "color": WAYPOINT_COLOR} for p in pts]
    texts = [{"pose": {"position": {**p, "z": p["z"] + 3.0 * SCENE_SCALE}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
              "billboard": True, "font_size": 14.0, "scale_invariant": True, "color": WAYPOINT_COLOR, "text": str(i)}
             for i, p in enumerate(pts, 1)]
    line = {"type": 1 if closed else 0, "pose": _pose(), "thickness": 0.012, "scale_invariant": False, "points": pts,
            "color": WAYPOINT_LINE_COLOR, "colors": [], "indices": []}
    return _world_entity(t_ns, "waypoints", spheres, [line], texts)


class WalkedPath:
    """The path walked so far as the points of a line strip, in plant units, with their /scene
    bytes kept as they grow (see :func:`scene_bytes`).

    :meth:`add` takes the pose after each gait step.  A step that does not move (a fall) adds
    nothing; a straight step (heading unchanged) that continues a straight stretch of the same
    heading moves the stretch's end point instead of adding one: the drawn line is the same, and a
    straight walk of a thousand steps stays a strip of two points.  Every turning step adds one.
    """

    def __init__(self, x: float = 0.0, y: float = 0.0, heading: float = 0.0):
        self.points: list[tuple[float, float]] = [(float(x), float(y))]
        self._heading = float(heading)
        self._straight = False  # the segment ending at the last point was walked at one heading
        self._bytes = bytearray(minified(_world_point(x, y)))
        self._last_at = 0  # where the last point's bytes start

    def add(self, x: float, y: float, heading: float) -> None:
        x, y, heading = float(x), float(y), float(heading)
        if (x, y) == self.points[-1]:
            return
        straight = heading == self._heading
        point = minified(_world_point(x, y))
        if straight and self._straight and len(self.points) >= 2:
            self.points[-1] = (x, y)
            del self._bytes[self._last_at:]
        else:
            self.points.append((x, y))
            self._bytes += b","
            self._last_at = len(self._bytes)
        self._bytes += point
        self._straight = straight
        self._heading = heading

    def points_bytes(self) -> bytes:
        """``minified`` of the strip's points list, without its brackets."""
        return bytes(self._bytes)


_SCENE_HEAD = b'{"deletions":[],"entities":[{"timestamp":'
SCENE_MEMO = 4096  # distinct leg configurations whose /scene bytes are kept


def scene_bytes(t_ns: int, leglim: tuple[float, ...], stance: tuple[bool, ...], leg_ok: tuple[bool, ...],
                stable: bool = True, path=None, waypoints=(), closed: bool = False) -> bytes:
    """``minified(scene_update(...))``, byte for byte, without serialising the whole scene each
    step.  The robot: everything but the timestamp depends on the legs only, and a walking gait
    comes back to the same few leg configurations, so that part is kept per configuration.  The
    path: a :class:`WalkedPath` keeps its points' bytes as it grows (a plain list of points is
    serialised here).  The waypoints: everything but the timestamp is kept."""
    leglim, stance, leg_ok = tuple(leglim), tuple(stance), tuple(leg_ok)
    # 0.0 == -0.0 as keys, but they print differently: where a leg is at 0, its sign is key too.
    signs = tuple(math.copysign(1.0, v) for v in leglim) if 0.0 in leglim else None
    ts = minified(stamp(t_ns))
    out = [_SCENE_HEAD, ts, _scene_tail(leglim, stance, leg_ok, bool(stable), signs)]
    if path is not None:
        mid, end = _path_frame()
        pts = path.points_bytes() if isinstance(path, WalkedPath) else b",".join(minified(_world_point(x, y)) for x, y in path)
        out += [b',{"timestamp":', ts, mid, pts, end]
    if waypoints:
        out += [b',{"timestamp":', ts, _waypoints_tail(tuple((float(x), float(y)) for x, y in waypoints), bool(closed))]
    out.append(b"]}")
    return b"".join(out)


def _after_stamp(entity: dict) -> bytes:
    """An entity's bytes after ``{"timestamp":{...}`` (the entity made at t = 0)."""
    full = minified(entity)
    head = b'{"timestamp":' + minified(stamp(0))
    assert full.startswith(head), full[:80]
    return full[len(head):]


@lru_cache(maxsize=SCENE_MEMO)
def _scene_tail(leglim, stance, leg_ok, stable, _signs) -> bytes:
    """The robot entity after its timestamp, without the closing of the entities list."""
    return _after_stamp(hexapod_entity(0, leglim, stance, leg_ok, stable))


@lru_cache(maxsize=1)
def _path_frame() -> tuple[bytes, bytes]:
    """The path entity's bytes around its points: (after the timestamp up to ``"points":[``, from
    the ``]`` that closes them to the end)."""
    tail = _after_stamp(path_entity(0, []))
    key = b'"points":['
    at = tail.index(key) + len(key)
    assert tail[at:at + 1] == b"]" and tail.count(key) == 1
    return tail[:at], tail[at:]


@lru_cache(maxsize=16)
def _waypoints_tail(waypoints, closed) -> bytes:
    return _after_stamp(waypoints_entity(0, waypoints, closed))


def scenario_path_closed(scenario) -> bool:
    """Whether a scenario's path loops back to its first waypoint (``path_closed``/``path.closed``)."""
    closed = getattr(scenario, "path_closed", None)
    if closed is None:
        closed = getattr(getattr(scenario, "path", None), "closed", False)
    return bool(closed)


def scenario_waypoints(scenario) -> tuple[tuple[float, float], ...]:
    """The waypoints of a scenario's path, (X, Y) in plant units, or () when it has none.

    Read from the scenario's ``path_waypoints`` (or ``path.waypoints``) if it has them; a scenario
    without a path, or from before paths existed, has none."""
    wp = getattr(scenario, "path_waypoints", None)
    if wp is None:
        wp = getattr(getattr(scenario, "path", None), "waypoints", None)
    if not wp:
        return ()
    out = []
    for point in wp:
        try:
            x, y = (float(v) for v in point)
        except (TypeError, ValueError):
            raise ValueError(f"a waypoint must be two numbers (X, Y), got {point!r}") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"a waypoint must be finite, got {point!r}")
        out.append((x, y))
    return tuple(out)


def heading_quaternion(heading: float) -> dict:
    """The rotation by ``heading`` radians about z (counter-clockwise seen from above) as a
    quaternion: w = cos(ψ/2), z = sin(ψ/2).  The heading is accumulated, not wrapped, so after a
    full turn the quaternion is (0, 0, 0, -1), the same rotation; consecutive steps never jump
    between the two signs, which keeps Foxglove's interpolation between /tf messages short."""
    half = heading / 2.0
    return {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}


def frame_transform(t_ns: int, x_units: float, y_units: float = 0.0, heading: float = 0.0) -> dict:
    """world -> body at the pose (world_x, world_y, heading); at heading 0 the rotation is the
    identity, (0, 0, 0, 1), exactly."""
    return {
        "timestamp": stamp(t_ns), "parent_frame_id": "world", "child_frame_id": "body",
        "translation": _vec(x_units, y_units, 0.0), "rotation": heading_quaternion(heading),
    }


def log_message(t_ns: int, level: str, message: str) -> dict:
    return {"timestamp": stamp(t_ns), "level": LOG_LEVEL[level], "message": message, "name": LOG_NAME,
            "file": "", "line": 0}


# -- the logger ------------------------------------------------------------------------------------


def _held_value(held: tuple[float, int] | None, value: float | None, step: int):
    """One /log condition that holds a value for a stretch of gait steps (the pursuit's turn at its
    limit, the controller's capped turn_cmd): ``held`` is (its value, the step the stretch began) or
    None, ``value`` this step's value or None when the condition is off.  Returns the new held state,
    "new" (a stretch starts, or its value changes: the first step is kept), "ended" or None, and the
    stretch's first step."""
    if value is not None and (held is None or value != held[0]):
        since = step if held is None else held[1]
        return (value, since), "new", since
    if value is None and held is not None:
        return None, "ended", held[1]
    return held, None, None if held is None else held[1]

class McapLogger:
    """Observer that writes a run to one MCAP file (see the module docstring).

    ``scene=False`` leaves out /tf and /scene (smaller files, faster runs); /hexapod/step and /log
    are always written.
    """

    def __init__(self, path: str | Path, scene: bool = True):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.scene = scene
        self._file = open(self.path, "wb")
        # zstd chunks: deterministic for the same input, and read by Foxglove.
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="hexgait")
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}  # per channel: 1, 2, 3... (the MCAP sequence field)
        self._last_t = 0
        self._prev: GaitStep | None = None
        self._still = 0  # consecutive stable steps without furthering
        self._changing = 0  # consecutive steps whose v_d differs from the step before
        self._turn_changing = 0  # the same for the turn input ([turn] scenarios)
        self._pursuit: float | None = None  # a [path] scenario: the pursuit's lookahead (units)
        self._saturated: tuple[float, int] | None = None  # pursuit turn at ±1: (that value, first step)
        self._capped: tuple[float, int] | None = None  # turn_cmd != turn: (the capped turn_cmd, first step)
        self._path: WalkedPath | None = None  # made at the start (scene logs only)
        self._waypoints: tuple[tuple[float, float], ...] = ()
        self._closed_path = False
        self._closed = False
        self._failed = False
        self.messages = 0
        topics = [TOPIC_STEP, TOPIC_LOG] + ([TOPIC_TF, TOPIC_SCENE] if scene else [])
        all_schemas = schemas()
        for topic in topics:
            schema = all_schemas[topic]
            sid = self._writer.register_schema(schema["title"], "jsonschema", minified(schema))
            self._channels[topic] = self._writer.register_channel(topic, "json", sid)

    # -- writing ---------------------------------------------------------------------------------
    def write(self, topic: str, t_ns: int, message: dict) -> None:
        """Write one message; log times are forced never to go backwards."""
        t_ns = max(int(t_ns), self._last_t)
        self._last_t = t_ns
        seq = self._sequence[topic] = self._sequence.get(topic, 0) + 1
        self._writer.add_message(self._channels[topic], log_time=t_ns, data=minified(message), publish_time=t_ns, sequence=seq)
        self.messages += 1

    def log(self, t_ns: int, level: str, message: str) -> None:
        self.write(TOPIC_LOG, t_ns, log_message(max(t_ns, self._last_t), level, message))

    # -- RunObserver -----------------------------------------------------------------------------
    def simulation_initialized(self, start: RunStart) -> None:
        sc = start.scenario
        meta = {"scenario": sc.name, "scenario_file": Path(sc.source).name, "description": sc.description,
                "steps": str(sc.steps), "gait_period": repr(sc.gait_period), "algorithm": sc.algorithm,
                "step_size": repr(sc.step_size), "learning": str(sc.learning).lower(), "seed": str(sc.seed),
                "transient": str(sc.expect.transient)}
        self._waypoints = scenario_waypoints(sc)
        path = getattr(sc, "path", None)
        self._pursuit = float(path.lookahead) if path is not None else None
        if self._waypoints:
            self._closed_path = scenario_path_closed(sc)
            meta["path_waypoints"] = json.dumps([list(p) for p in self._waypoints], separators=(",", ":"))
            meta["path_closed"] = str(self._closed_path).lower()
        meta.update({k: str(v) for k, v in sorted(start.metadata.items())})
        self._writer.add_metadata("hexgait", meta)
        if sc.text:
            self._writer.add_attachment(create_time=0, log_time=0, name=Path(sc.source).name,
                                        media_type="application/toml", data=sc.text.encode("utf-8"))
        if self.scene:
            # Every plant starts at the world's origin, heading along X (DESIGN 2b).
            self._path = WalkedPath(start.x, 0.0, 0.0)
            self.write(TOPIC_TF, 0, frame_transform(0, start.x))
            self.write(TOPIC_SCENE, 0, scene_bytes(0, start.leglim, (True,) * NUM_LEGS, (True,) * NUM_LEGS,
                                                   path=self._path, waypoints=self._waypoints,
                                                   closed=self._closed_path))
        self.log(0, "info", f"run {sc.name!r} started: {sc.steps} gait steps of {sc.gait_period:g} s, "
                            f"{sc.algorithm} h = {sc.step_size:g} s, learning {'on' if sc.learning else 'off'}, seed {sc.seed}")

    def step_complete(self, s: GaitStep) -> None:
        prev = self._prev
        t0 = max(s.t_ns - (s.t_ns // s.step if s.step else 0), 0)  # start of this gait step
        prev_v = prev.v_d if prev else None
        prev_ok = prev.leg_ok if prev else (True,) * NUM_LEGS
        if prev is not None and s.v_d != prev_v:
            # A ramp changes v_d every step: one line where it starts, one where it settles.
            if self._changing == 0:
                self.log(t0, "info", f"speed change at gait step {s.step}: v_d {prev_v:.4g} -> {s.v_d:.4g}")
            self._changing += 1
        elif prev is not None and self._changing:
            if self._changing > 1:
                self.log(t0, "info", f"ramp done: v_d {s.v_d:.4g} from gait step {s.step - 1} on "
                                     f"({self._changing} steps of changing v_d)")
            self._changing = 0
        if prev is None:
            self.log(t0, "info", f"v_d = {s.v_d:g} from gait step 1")
        if s.turn is not None:
            self._log_turn(prev, s, t0)
        for i, (a, b) in enumerate(zip(prev_ok, s.leg_ok)):
            if a and not b:
                self.log(t0, "warning", f"leg {i + 1} failed at gait step {s.step} (leg_ok_{i + 1} = false)")
            elif b and not a:
                self.log(t0, "info", f"leg {i + 1} restored at gait step {s.step} (leg_ok_{i + 1} = true)")
        self.write(TOPIC_STEP, s.t_ns, s.to_message())
        if self.scene:
            pose = s.pose
            self._path.add(*pose)
            self.write(TOPIC_TF, s.t_ns, frame_transform(s.t_ns, *pose))
            self.write(TOPIC_SCENE, s.t_ns, scene_bytes(s.t_ns, s.leglim, s.stance, s.leg_ok, s.stable,
                                                        path=self._path, waypoints=self._waypoints,
                                                   closed=self._closed_path))
        # A robot that stands still although asked to walk is worth one warning per episode.
        # And one line when it walks again.  Falls count as standing still (a fall does not move
        # the body either): a braced robot probing for a repaired leg falls every 10 steps (policy
        # rule R10), and those falls must not hide the episode.
        if s.v_d > 0.0 and s.dx == 0.0:
            self._still += 1
            if self._still == STILL_WARNING_STEPS:
                self.log(s.t_ns, "warning", f"no furthering in gait steps {s.step - STILL_WARNING_STEPS + 1}-{s.step} "
                                            f"(v_d now {s.v_d:.4g}): the robot stands still")
        else:
            if self._still >= STILL_WARNING_STEPS and s.dx > 0.0:
                self.log(s.t_ns, "info", f"walks again at gait step {s.step} (dx {s.dx:.4g}) after {self._still} gait "
                                         f"steps without furthering (steps {s.step - self._still}-{s.step - 1})")
            self._still = 0
        if not s.stable:
            down = "".join("1" if v else "0" for v in s.p)
            self.log(s.t_ns, "warning", f"fall at gait step {s.step} (fall {s.falls}): configuration p = {down} "
                                        f"is not transition-stable; the robot stays where it was")
        self._prev = s

    def _log_turn(self, prev: GaitStep | None, s: GaitStep, t0: int) -> None:
        """The turn's lines, one per change of the value a reviewer follows (never one per step).

        - ``[turn]`` scenarios: the turn input's changes, like v_d's (a ramp: where it starts and
          where it settles); a turn of 0 throughout writes nothing, so straight logs are unchanged.
        - ``[path]`` scenarios: the pursuit sets the turn every step, so only where it reaches its
          limit ±1 (the path bends more tightly than the robot can turn, or the target is behind)
          and where it comes back inside.
        - Both: where the controller walks another turn than asked (``turn_cmd != turn``: a failed
          leg's cap, policy rule T2, or the last turn held, T5), each new capped value, and where
          the cap ends; a step at ±1 where less was asked, not walked the step before, is a turn on
          the spot out of a trap (T7) or into the turn asked (T8), with the heading it changed.
        """
        turn = s.turn
        prev_turn = prev.turn if prev is not None and prev.turn is not None else 0.0
        if self._pursuit is not None:
            if prev is None:
                self.log(t0, "info", f"turn set every gait step by the path pursuit (lookahead {self._pursuit:g} units)")
            self._saturated, change, since = _held_value(self._saturated, turn if abs(turn) >= 1.0 else None, s.step)
            if change == "new":
                self.log(t0, "info", f"pursuit turn at its limit at gait step {s.step}: turn {turn:+g} (the path bends more "
                                     f"tightly than the robot turns, or the target is behind)")
            elif change == "ended":
                self.log(t0, "info", f"pursuit turn back inside (-1, 1) at gait step {s.step}: turn {turn:.4g} "
                                     f"(after {s.step - since} steps at the limit)")
        elif prev is None:
            if turn != 0.0:
                self.log(t0, "info", f"turn = {turn:g} from gait step 1")
        elif turn != prev_turn:
            if self._turn_changing == 0:
                self.log(t0, "info", f"turn change at gait step {s.step}: turn {prev_turn:.4g} -> {turn:.4g}")
            self._turn_changing += 1
        elif self._turn_changing:
            if self._turn_changing > 1:
                self.log(t0, "info", f"turn ramp done: turn {turn:.4g} from gait step {s.step - 1} on "
                                     f"({self._turn_changing} steps of changing turn)")
            self._turn_changing = 0
        if s.turn_cmd is None:
            return
        self._capped, change, since = _held_value(self._capped, s.turn_cmd if s.turn_cmd != turn else None, s.step)
        if change == "new":
            speed = f" at v_cmd {s.v_cmd:.4g}" if s.v_cmd is not None else ""
            # policy rules T7 and T8: ±1 where less was asked, not walked the step before (T2's caps are
            # nearer 0, and T5 holds a turn walked before)
            if abs(s.turn_cmd) == 1.0 and abs(turn) < 1.0 and (prev is None or prev.turn_cmd != s.turn_cmd):
                heading = ""
                if s.heading is not None and prev is not None and prev.heading is not None:
                    heading = f"; the heading changed by {math.degrees(s.heading - prev.heading):+.1f} degrees"
                self.log(t0, "info", f"turn on the spot at gait step {s.step}: the controller walks turn_cmd {s.turn_cmd:+g}"
                                     f"{speed} (turn asked {turn:.4g}), one side standing, on a way a lost leg needs (out of "
                                     f"a trap, or into the turn asked){heading}")
            else:
                self.log(t0, "info", f"turn capped at gait step {s.step}: the controller walks turn_cmd {s.turn_cmd:.4g}{speed} "
                                     f"(turn asked {turn:.4g})")
        elif change == "ended":
            self.log(t0, "info", f"turn no longer capped at gait step {s.step}: turn_cmd = turn = {turn:.4g} "
                                 f"(after {s.step - since} capped steps)")

    def message(self, t_ns: int, level: str, text: str) -> None:
        """A line from outside the model (an FMU's own log, a warning of the runner)."""
        self.log(t_ns, level, text)

    def simulation_failed(self, t_ns: int, message: str) -> None:
        self._failed = True
        self.log(t_ns, "error", message)

    def simulation_finished(self, t_ns: int, summary: dict) -> None:
        parts = ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in summary.items())
        self.log(t_ns, "info", f"run finished: {parts}")
        # The summary for readers (hexgait review: whether a path's end was reached), exact values.
        self._writer.add_metadata("hexgait_result", {k: (str(v).lower() if isinstance(v, bool) else repr(v) if isinstance(v, float) else str(v))
                                                     for k, v in summary.items()})

    # -- closing -----------------------------------------------------------------------------------
    def close(self) -> None:
        """Finish the MCAP file (summary and indexes) and close it; idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()

    def __enter__(self) -> "McapLogger":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# -- reading ---------------------------------------------------------------------------------------

def read_log(path: str | Path) -> dict:
    """Everything ``hexgait review`` needs from a log: steps, log lines, metadata, attachments.

    Returns ``{"steps": [GaitStep], "logs": [(t_ns, level, message)], "metadata": {...},
    "attachments": {name: bytes}, "messages": {topic: count}}``.
    """
    from mcap.reader import make_reader

    path = Path(path)
    steps: list[GaitStep] = []
    logs: list[tuple[int, int, str]] = []
    counts: dict[str, int] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == TOPIC_STEP:
                steps.append(GaitStep.from_message(json.loads(message.data), message.log_time))
            elif channel.topic == TOPIC_LOG:
                m = json.loads(message.data)
                logs.append((message.log_time, m["level"], m["message"]))
        f.seek(0)
        reader = make_reader(f)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        f.seek(0)
        reader = make_reader(f)
        attachments = {a.name: a.data for a in reader.iter_attachments()}
    return {"steps": steps, "logs": logs, "metadata": metadata, "attachments": attachments, "messages": counts}
