"""HexapodPlant.fmu: the paper's static-stability hexapod, able to turn, as an FMI 2.0
co-simulation slave.

An adapter only: the model is ``plant_models/hexapod.py``, packed into the FMU as
``hexgait_plant_runtime.hexapod``; this file maps FMI variables and the timing protocol onto it.

Timing: gait step k+1 happens in the communication step that *ends* at the gait boundary
(k+1)*T; it applies the strokes p_1..p_6, v_d, turn and leg_ok_1..6 present at the inputs during
that doStep.  Every other doStep holds the outputs.  The step size h must divide T.
"""

from __future__ import annotations

from pythonfmu import Fmi2Slave

from hexgait_plant_runtime.fmu_support import STEPPING, GuardedSlave, Refusal, VarSpec
from hexgait_plant_runtime.hexapod import HexapodPlant as PlantModel

LEGS = range(1, 7)
NOT_CONNECTED = -1  # the decision input's default (and applied's value before any step)
LEG_WORDS = ("left-front", "left-middle", "left-rear", "right-rear", "right-middle", "right-front")

# The one variable table of this FMU: registration, checks, docstrings and docs/fmus.md are driven by it.
PLANT_TABLE: list[VarSpec] = (
    [VarSpec(f"p_{i}", "Boolean", "input", True, f"commanded stroke of leg {i} ({LEG_WORDS[i - 1]}): true = power stroke (stance), false = return stroke", "boolean") for i in LEGS]
    + [VarSpec("v_d", "Real", "input", 0.0, "desired furthering per gait step as a fraction of max_leglim (Eq. 5)", "1", 0.0, 1.0)]
    + [
        VarSpec("turn", "Real", "input", 0.0, "turn kappa to walk (the controller's turn_cmd): left stance legs push v_d (1 - kappa), right ones v_d (1 + kappa); > 0 turns left", "1", -1.0, 1.0),
        VarSpec("decision", "Integer", "input", NOT_CONNECTED, "number of the command at the p inputs (the controller's decisions output); -1 = not connected", "count"),
    ]
    + [VarSpec(f"leg_ok_{i}", "Boolean", "input", True, f"leg {i} can bear load; false = commanded down, it stays in the air", "boolean") for i in LEGS]
    + [VarSpec(f"leglim_{i}", "Real", "output", 0.5, f"leg {i} remaining backward travel, normalised by max_leglim (1 = foremost position)", "1", 0.0, 1.0) for i in LEGS]
    + [
        VarSpec("x", "Real", "output", 0.0, "body position along the walk (units of max_leglim)", "length units"),
        VarSpec("dx", "Real", "output", 0.0, "furthering of the last gait step, normalised by max_leglim (Eq. 4)", "1", 0.0, 1.0),
        VarSpec("stable", "Boolean", "output", True, "the last transition was stable (str, Eq. 3); false = the robot fell and did not move", "boolean"),
        VarSpec("falls", "Integer", "output", 0, "unstable transitions since the start", "count"),
        VarSpec("steps", "Integer", "output", 0, "gait steps since the start", "count"),
        VarSpec("lim_p", "Real", "output", 0.0, "front end of the new support polygon's centre-line trace, normalised by max_leglim; 0 if none (Eq. 5)", "1"),
        VarSpec("lim_l", "Real", "output", 0.0, "least remaining travel of the stance legs, normalised by max_leglim; 0 if none (Eq. 5)", "1"),
        VarSpec("legs_down", "Integer", "output", 6, "legs in power stroke after the last gait step", "count"),
        VarSpec("applied", "Integer", "output", NOT_CONNECTED, "the decision input carried out in the last gait step (for the controller's late-command check); -1 before the first step", "count"),
        VarSpec("world_x", "Real", "output", 0.0, "position in the world along the start heading (equals x until the robot turns)", "length units"),
        VarSpec("world_y", "Real", "output", 0.0, "position in the world to the left of the start heading (0 until the robot turns)", "length units"),
        VarSpec("heading", "Real", "output", 0.0, "heading in the world, counter-clockwise from the start heading, accumulated (not wrapped)", "rad"),
        VarSpec("sply", "Boolean", "output", True, "the centre of gravity lies in the last tried support polygon (configuration stability, Eq. 2)", "boolean"),
        VarSpec("hip_spacing", "Real", "parameter", 12.0, "distance between neighbouring hips along the body", "length units", 0.0, None),
        VarSpec("max_leglim", "Real", "parameter", 10.0, "full backward travel of a leg (must be positive)", "length units", 0.0, None),
        VarSpec("gait_period", "Real", "parameter", 1.0, "duration T of one gait step (must be positive)", "s", 0.0, None),
    ]
)


class HexapodPlant(GuardedSlave, Fmi2Slave):
    """Six-legged robot, one gait step per gait period.  Variables: ``PLANT_TABLE``."""

    MODEL = "HexapodPlant"
    TABLE = PLANT_TABLE
    description = "Static-stability hexapod of Dynamic gait pattern generation with reinforcement learning (IFAC 2005), one gait step per gait_period"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.plant = PlantModel()

    def _exit_initialization(self):
        core = self.core
        core.phase = STEPPING
        try:
            core.check_parameters()
            self.plant = PlantModel(core.get("hip_spacing"), core.get("max_leglim"))
            self.clock = self.gait_clock(core.get("gait_period"))
        except (Refusal, ValueError) as e:
            core.latch(str(e))

    # -- stepping -------------------------------------------------------------------------------
    def _gait_step(self, _starts: bool, ends: bool, _k: int) -> None:
        core = self.core
        if ends:
            stance = [bool(core.get(f"p_{i}")) for i in LEGS]
            self.plant.leg_ok = [bool(core.get(f"leg_ok_{i}")) for i in LEGS]
            res = self.plant.step(stance, float(core.get("v_d")), float(core.get("turn")))
            core.set_output("applied", int(core.get("decision")))
            self._show(res)

    def _show(self, res) -> None:
        core, plant = self.core, self.plant
        for i, v in zip(LEGS, plant.leglim):
            core.set_output(f"leglim_{i}", v)
        core.set_output("x", plant.x)
        world_x, world_y, heading = plant.pose
        core.set_output("world_x", world_x)
        core.set_output("world_y", world_y)
        core.set_output("heading", heading)
        core.set_output("dx", res.dx)
        core.set_output("stable", res.stable)
        core.set_output("falls", plant.falls)
        core.set_output("steps", plant.steps)
        core.set_output("lim_p", res.lim_p)
        core.set_output("lim_l", res.lim_l)
        core.set_output("legs_down", sum(plant.stance))
        core.set_output("sply", res.sply)

    # -- FMU state: everything, as plain JSON ----------------------------------------------------------
    def _snapshot(self) -> dict:
        return self.state_of(plant=self.plant.get_state())

    def _restore(self, state) -> None:
        s = self.checked_state(state)
        self.core.set_state(s["core"])
        self.plant = PlantModel(self.core.get("hip_spacing"), self.core.get("max_leglim"))
        self.plant.restore_state(s["plant"])
        self.clock.set_state(s["clock"])


