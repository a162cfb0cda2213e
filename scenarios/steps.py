"""One gait step of a run, as the runner sees it, the logger writes it and the review reads it back.

The record is flat on purpose: Foxglove's Plot and State Transitions panels address message fields
by path (``/hexapod/step.p_3``), and flat fields keep those paths short and obvious.

Observers (the MCAP logger, the progress bar, tests) follow the runner through the hooks of
:class:`RunObserver`, in the spirit of libcosim's observers: the co-simulation loop knows nothing
about logging, the logger knows nothing about FMUs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from gait_controller.core.reward import reward as eq13_reward

NUM_LEGS = 6
NS_PER_S = 1_000_000_000


def time_ns(step: int, gait_period: float) -> int:
    """Simulation time of the end of gait step ``step`` in integer nanoseconds.

    Computed from the integer step count (never by adding T again and again), so every log time
    is exact for the usual periods and never decreases.
    """
    return step * round(gait_period * NS_PER_S)


@dataclass(frozen=True)
class GaitStep:
    """The outcome of gait step ``step`` (1-based), known at ``t = step * gait_period``.

    ``p`` is the configuration the controller commanded for this step and :attr:`stance` the part
    of it the plant could try (a failed leg stays in the air); ``legs_down`` is the plant's count
    of legs in power stroke after the step (after a fall: of the configuration it stayed in);
    ``leglim``, ``x`` and ``falls`` are the plant's state after the step; ``reward`` is Eq. 13 for
    the step (with the commanded configuration, as the learner credits it).  ``turn`` is the
    controller's turn input for the step (the [turn] profile's, or the path pursuit's),
    ``turn_cmd`` the turn the plant walked, ``world_x``, ``world_y``, ``heading`` the plant's pose
    after the step (DESIGN 2b); each None where the co-simulation does not show it.
    """

    step: int
    t_ns: int
    v_d: float
    p: tuple[bool, ...]
    leglim: tuple[float, ...]
    x: float
    dx: float
    stable: bool
    falls: int
    legs_down: int
    rule_count: int
    reward: float
    leg_ok: tuple[bool, ...]
    v_cmd: float | None = None  # the speed the plant walked at (the controller's v_cmd), if known
    decided_by: int | None = None  # who made the decision (the controller's decided_by code), if known
    applied: int | None = None  # the decision number the plant carried out (its applied output), if known
    # The plant's pose in the world after the step (DESIGN 2b: world_x, world_y in plant units,
    # heading in radians, accumulated), if the co-simulation shows it; see :attr:`pose`.
    world_x: float | None = None
    world_y: float | None = None
    heading: float | None = None
    turn: float | None = None  # the controller's turn input during the step ([turn] or the path pursuit)
    turn_cmd: float | None = None  # the turn the plant walked (the controller's turn_cmd)

    @property
    def t(self) -> float:
        return self.t_ns / NS_PER_S

    @property
    def pose(self) -> tuple[float, float, float]:
        """``(world_x, world_y, heading)``; a step logged before the plant had a pose walked
        straight along the start heading, so its pose is ``(x, 0, 0)``."""
        if self.world_x is None:
            return (self.x, 0.0, 0.0)
        return (self.world_x, self.world_y or 0.0, self.heading or 0.0)

    @property
    def stance(self) -> tuple[bool, ...]:
        """Legs bearing load: commanded down and able to."""
        return tuple(p and ok for p, ok in zip(self.p, self.leg_ok))

    def to_message(self) -> dict:
        """The flat ``/hexapod/step`` message (see :data:`STEP_SCHEMA`)."""
        m: dict = {"step": self.step, "t": self.t, "v_d": self.v_d}
        for i in range(NUM_LEGS):
            m[f"p_{i + 1}"] = self.p[i]
        for i in range(NUM_LEGS):
            m[f"leglim_{i + 1}"] = self.leglim[i]
        m.update(x=self.x, dx=self.dx, stable=self.stable, falls=self.falls, legs_down=self.legs_down,
                 rule_count=self.rule_count, reward=self.reward)
        for i in range(NUM_LEGS):
            m[f"leg_ok_{i + 1}"] = self.leg_ok[i]
        m["failed_legs"] = sum(1 for ok in self.leg_ok if not ok)
        for key in OPTIONAL_STEP_FIELDS:
            if getattr(self, key) is not None:
                m[key] = getattr(self, key)
        return m

    @classmethod
    def from_message(cls, m: dict, t_ns: int) -> "GaitStep":
        return cls(
            step=int(m["step"]), t_ns=t_ns, v_d=float(m["v_d"]),
            p=tuple(bool(m[f"p_{i + 1}"]) for i in range(NUM_LEGS)),
            leglim=tuple(float(m[f"leglim_{i + 1}"]) for i in range(NUM_LEGS)),
            x=float(m["x"]), dx=float(m["dx"]), stable=bool(m["stable"]), falls=int(m["falls"]),
            legs_down=int(m["legs_down"]), rule_count=int(m["rule_count"]), reward=float(m["reward"]),
            leg_ok=tuple(bool(m[f"leg_ok_{i + 1}"]) for i in range(NUM_LEGS)),
            v_cmd=float(m["v_cmd"]) if "v_cmd" in m else None,
            decided_by=int(m["decided_by"]) if "decided_by" in m else None,
            applied=int(m["applied"]) if "applied" in m else None,
            **{k: float(m[k]) for k in POSE_FIELDS + TURN_FIELDS if k in m},
        )


def make_step(
    step: int, gait_period: float, v_d: float, p, leglim, x: float, dx: float, stable: bool,
    falls: int, rule_count: int, leg_ok, legs_down: int | None = None,
    v_cmd: float | None = None, decided_by: int | None = None, applied: int | None = None,
    pose: tuple[float, float, float] | None = None, turn: float | None = None, turn_cmd: float | None = None,
) -> GaitStep:
    """Assemble a record from co-simulation outputs; refuses NaN/inf so no log ever holds one."""
    p = tuple(bool(v) for v in p)
    leg_ok = tuple(bool(v) for v in leg_ok)
    leglim = tuple(float(v) for v in leglim)
    values = {"v_d": v_d, "x": x, "dx": dx, **{f"leglim_{i + 1}": v for i, v in enumerate(leglim)}}
    if pose is not None:
        pose = tuple(float(v) for v in pose)
        values.update(zip(POSE_FIELDS, pose))
    turns = {k: float(v) for k, v in zip(TURN_FIELDS, (turn, turn_cmd)) if v is not None}
    values.update(turns)
    bad = [f"{k} = {v!r}" for k, v in values.items() if not math.isfinite(float(v))]
    if bad:
        raise ValueError(f"gait step {step}: non-finite output(s) from the co-simulation: {', '.join(bad)}")
    if legs_down is None:
        legs_down = sum(1 for a, ok in zip(p, leg_ok) if a and ok)
    r = eq13_reward(bool(stable), float(dx), float(v_d), p)
    return GaitStep(step, time_ns(step, gait_period), float(v_d), p, leglim, float(x), float(dx), bool(stable),
                    int(falls), int(legs_down), int(rule_count), r, leg_ok,
                    None if v_cmd is None else float(v_cmd), None if decided_by is None else int(decided_by),
                    None if applied is None else int(applied), *(pose if pose is not None else (None, None, None)),
                    **turns)


@dataclass(frozen=True)
class RunStart:
    """What observers learn when the co-simulation has been initialised (t = 0)."""

    scenario: object  # scenarios.scenario.Scenario (kept loose to avoid an import cycle)
    leglim: tuple[float, ...]  # start configuration, all legs down
    x: float
    metadata: dict[str, str]  # FMU GUIDs, sha256, versions...


class RunObserver(Protocol):
    """Hooks the runner calls; all optional to implement in spirit, all called in this order."""

    def simulation_initialized(self, start: RunStart) -> None: ...

    def step_complete(self, step: GaitStep) -> None: ...

    def simulation_failed(self, t_ns: int, message: str) -> None: ...

    def simulation_finished(self, t_ns: int, summary: dict) -> None: ...


STEP_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "hexgait.GaitStep",
    "description": "Outcome of one gait step of the hexapod (paper section 2); legs 1-3 left front to rear, 4-6 right rear to front.",
    "type": "object",
    "properties": {
        "step": {"type": "integer", "minimum": 1, "description": "gait step number, 1-based"},
        "t": {"type": "number", "minimum": 0, "description": "simulation time at the end of the step, s"},
        "v_d": {"type": "number", "minimum": 0, "maximum": 1, "description": "desired furthering per step, fraction of max_leglim"},
        **{f"p_{i}": {"type": "boolean", "description": f"leg {i} commanded in power stroke (stance)"} for i in range(1, 7)},
        **{f"leglim_{i}": {"type": "number", "minimum": 0, "maximum": 1, "description": f"leg {i} backward travel left, normalised"} for i in range(1, 7)},
        "x": {"type": "number", "description": "body position along the walk, plant units"},
        "dx": {"type": "number", "minimum": 0, "maximum": 1, "description": "furthering of this step, fraction of max_leglim"},
        "stable": {"type": "boolean", "description": "transition stability str of this step (false = fall)"},
        "falls": {"type": "integer", "minimum": 0, "description": "falls since the start"},
        "legs_down": {"type": "integer", "minimum": 0, "maximum": 6, "description": "legs in power stroke after the step (plant output; after a fall, of the configuration the robot stayed in)"},
        "rule_count": {"type": "integer", "minimum": 0, "description": "rules in the controller's network"},
        "reward": {"type": "number", "description": "paper Eq. 13 for this step"},
        **{f"leg_ok_{i}": {"type": "boolean", "description": f"leg {i} can bear load (false = failed)"} for i in range(1, 7)},
        "failed_legs": {"type": "integer", "minimum": 0, "maximum": 6, "description": "legs with leg_ok false"},
        # the closed loop (DESIGN 4); left out where the co-simulation does not show them
        "v_cmd": {"type": "number", "minimum": 0, "maximum": 1, "description": "speed the plant walked this step at (the controller's v_cmd: v_d, or a failed leg's capped speed)"},
        "decided_by": {"type": "integer", "minimum": 0, "maximum": 5, "description": "who made the decision: 0 stand, 1 network, 2 plan, 3 recover, 4 brace, 5 probe"},
        "applied": {"type": "integer", "minimum": -1, "description": "decision number the plant carried out (its applied output)"},
        # the pose in the world (DESIGN 2b); left out where the plant does not show it
        "world_x": {"type": "number", "description": "position in the world along the start heading, plant units (equals x while walking straight)"},
        "world_y": {"type": "number", "description": "position in the world to the left of the start heading, plant units"},
        "heading": {"type": "number", "description": "heading, radians counter-clockwise from the start heading, accumulated (not wrapped)"},
        # turning (DESIGN 2b); left out where the co-simulation does not show it
        "turn": {"type": "number", "minimum": -1, "maximum": 1, "description": "turn kappa asked of the controller this step ([turn] profile or path pursuit); > 0 turns left"},
        "turn_cmd": {"type": "number", "minimum": -1, "maximum": 1, "description": "turn kappa the plant walked this step (the controller's turn_cmd)"},
    },
    "additionalProperties": False,
}
POSE_FIELDS = ("world_x", "world_y", "heading")
TURN_FIELDS = ("turn", "turn_cmd")
OPTIONAL_STEP_FIELDS = ("v_cmd", "decided_by", "applied") + POSE_FIELDS + TURN_FIELDS
STEP_SCHEMA["required"] = [k for k in STEP_SCHEMA["properties"] if k not in OPTIONAL_STEP_FIELDS]
