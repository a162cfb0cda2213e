"""A turning run for the log and review tests: the Python plant (plant_models, the turning plant
of DESIGN 2b), or a HexapodPlant FMU, driven by a fixed command sequence through the runner, no
controller in the loop.

The script alternates the two tripods at v_d 0.5 and sets the turn per gait step; one step
commands every leg up, which the plant refuses as a fall (no support polygon), so the log holds a
fall that must leave the pose alone.  Also: the check that every message of a log validates
against its channel's schema (the Foxglove schemas shipped in scenarios/foxglove/).
"""

from __future__ import annotations

import json

import jsonschema
from mcap.reader import make_reader

from scenarios.mcaplog import schemas
from scenarios.scenario import loads_scenario

TRIPODS = ((True, False, True, False, True, False), (False, True, False, True, False, True))
ALL_UP = (False,) * 6
FALL_STEP = 62  # the step that commands every leg up


def turn_at(k: int) -> float:
    """Left at half turn for 40 steps (a circle of radius 12 units at full stride), straight for
    15, then right at a quarter turn."""
    if k <= 40:
        return 0.5
    if k <= 55:
        return 0.0
    return -0.25


class TurningScript:
    """A co-simulation (the runner's interface) of the turning plant under a fixed command script."""

    metadata = {"cosimulation": "scripted turning plant (test)"}

    def __init__(self, turn=turn_at, fall_step: int | None = FALL_STEP):
        self.turn = turn
        self.fall_step = fall_step
        self.commands: list[tuple] = []
        self.plant = None

    def run(self, steps, inputs, on_start, on_step):
        from plant_models import HexapodPlant
        from scenarios.runner import StepOutputs

        plant = self.plant = HexapodPlant()
        on_start(plant.leglim, plant.x)
        for k in range(1, steps + 1):
            v_d, ok = inputs(k)
            plant.leg_ok = list(ok)
            p = ALL_UP if k == self.fall_step else TRIPODS[k % 2]
            turn = self.turn(k)
            self.commands.append((p, v_d, turn))
            res = plant.step(p, v_d, turn)
            on_step(StepOutputs(p, plant.leglim, plant.x, res.dx, res.stable, plant.falls, 0, sum(plant.stance),
                                v_d, 1, k, plant.pose))


class PlantFmuScript(TurningScript):
    """The same command script through a HexapodPlant FMU (pythonfmu or native), Gauss-Seidel-free:
    the plant alone, its inputs set at each gait boundary, its outputs read after the step."""

    def __init__(self, plant_fmu, **script):
        super().__init__(**script)
        self.plant_fmu = plant_fmu

    def run(self, steps, inputs, on_start, on_step):
        from scenarios.master import FmuInstance
        from scenarios.runner import StepOutputs

        with FmuInstance(self.plant_fmu, "plant") as fmu:
            fmu.initialize({})
            names = fmu.names("output")
            out = fmu.get(names)
            on_start(tuple(out[f"leglim_{i}"] for i in range(1, 7)), out["x"])
            for k in range(1, steps + 1):
                v_d, ok = inputs(k)
                p = ALL_UP if k == self.fall_step else TRIPODS[k % 2]
                turn = self.turn(k)
                self.commands.append((p, v_d, turn))
                fmu.set({**{f"p_{i + 1}": p[i] for i in range(6)}, **{f"leg_ok_{i + 1}": ok[i] for i in range(6)},
                         "v_d": v_d, "turn": turn})
                fmu.do_step(k - 1.0, 1.0)
                o = fmu.get(names)
                on_step(StepOutputs(p, tuple(o[f"leglim_{i}"] for i in range(1, 7)), o["x"], o["dx"], bool(o["stable"]),
                                    o["falls"], 0, o["legs_down"], v_d, 1, k, (o["world_x"], o["world_y"], o["heading"])))


class WithPath:
    """A scenario with waypoints, as a [path] scenario shows them to the logger (its
    ``path_waypoints`` and ``path_closed``), without the runner following them."""

    def __init__(self, scenario, waypoints, closed: bool = False):
        self._scenario = scenario
        self.path_waypoints = tuple(waypoints)
        self.path_closed = closed

    def __getattr__(self, name):
        return getattr(self._scenario, name)


WAYPOINTS = ((0.0, 0.0), (12.0, 12.0), (0.0, 24.0), (-30.0, 0.0))
TURNING_SCENARIO = 'name = "turning-log"\ndescription = "a scripted turning walk"\nsteps = 80\n[speed]\nconstant = 0.5\n'


def turning_scenario(waypoints=WAYPOINTS, closed: bool = False):
    sc = loads_scenario(TURNING_SCENARIO, "turning-log.toml")
    return WithPath(sc, waypoints, closed) if waypoints else sc


def run_turning_log(path, waypoints=WAYPOINTS, closed: bool = False, plant_fmu=None, **script):
    """The scripted turning walk logged to ``path``: on the Python plant, or on ``plant_fmu``."""
    from scenarios.runner import run_scenario

    cosim = TurningScript(**script) if plant_fmu is None else PlantFmuScript(plant_fmu, **script)
    result = run_scenario(turning_scenario(waypoints, closed), cosim, out=path)
    return result, cosim


def assert_log_validates(path) -> dict[str, int]:
    """Every message of the log against its channel's schema (embedded = shipped, named as
    Foxglove expects), no NaN or infinity anywhere; returns the message count per topic."""
    want = schemas()
    validators = {topic: jsonschema.Draft202012Validator(s) for topic, s in want.items()}

    def refuse(c):
        raise AssertionError(f"non-finite constant {c} in a message")

    seen: dict[str, int] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            assert json.loads(schema.data) == want[channel.topic]
            assert schema.name == want[channel.topic]["title"]
            validators[channel.topic].validate(json.loads(message.data.decode(), parse_constant=refuse))
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
    return seen
