"""GaitController.fmu: the learned RBF gait generator (paper sections 3-4, DESIGN section 4) as an
FMI 2.0 co-simulation slave.

An adapter only: network, reward, learner, bank, look-ahead and policy are ``gait_controller/
{network,reward,learner,bank,rng,lookahead,policy}.py``, packed into the FMU as
``hexgait_gc_runtime`` together with ``plant_models/hexapod.py`` (the look-ahead's model of the
plant); the trained networks are the JSON resource ``gait_bank.json``.

Timing (DESIGN section 5): in the doStep that *starts* at gait boundary k*T the controller reads
v_d and leglim_1..6 and decides the strokes p_1..p_6 of gait step k+1, with the speed the plant is
to walk it at (v_cmd: v_d, or a failed leg's capped speed) and who decided (decided_by); they show
from the end of that doStep on and are held in every other doStep.  Before deciding it checks the
handshake: a connected ``applied`` input (not -1) must be the decision number shown since boundary
k-1 (and at boundary 0, no step yet), else the master delivered the command a macro step late and
the step is refused naming the cause and the fix.  A ``hip_spacing``/``max_leglim`` other than the
bank's geometry is refused.

Turning: ``turn`` = κ in [-1, 1] asks for differential strides (left stance legs push
``v_d (1 - κ)``, right ones ``v_d (1 + κ)``).  The policy plays it (rules T1-T4 of
``gait_controller/policy/gait_policy.py``: the bank's networks of the nearest trained turn propose, the
look-ahead's model steps the turning plant) and commands the plant ``v_cmd`` and ``turn_cmd``:
the speed is capped where the strides cannot be held (``v_d / (1 + |κ|)`` on six legs, the bank's
``turn_limits`` with a leg lost), the turn only where no speed can hold it with a leg lost.  The
online learner (``learning = true``) commands the turn it is given.

- ``learning = false`` (default): the bank's policy (``gait_controller/policy/gait_policy.py``) picks the
  network that decides from v_d, leglim and the stable/dx of the last step: ``nearest`` (banks
  without a policy: the network trained nearest to v_d, ties to the slower), ``adaptive`` (rules
  R1-R6 for speed changes and failed legs) or ``lookahead`` (the bank ``hexgait build`` makes:
  R1-R6 plus a model of the plant that vets and plans each step, R7-R10); v_d = 0 means stand
  still, all legs down.
- ``learning = true``: online reinforcement learning from scratch, the same core as ``hexgait
  train``: the learner starts from two random rules drawn from ``SeededRandom(seed)``; at each
  boundary k > 0 it first credits the previous decision with the Eq. 13 reward of the ``stable`` and
  ``dx`` inputs (and the v_d and strokes of that decision), then decides.  The random draws come in
  the order of in-process training, so the decisions equal ``train(v_d, seed)`` step by step.
"""

from __future__ import annotations

import os

from pythonfmu import Fmi2Slave

from hexgait_gc_runtime.core.bank import TRAINED_HIP_SPACING as BANK_HIP_SPACING
from hexgait_gc_runtime.core.bank import TRAINED_MAX_LEGLIM as BANK_MAX_LEGLIM
from hexgait_gc_runtime.core.bank import BankError, bank_from_dict, bank_policy
from hexgait_gc_runtime.fmu_support import STEPPING, GuardedSlave, Refusal, VarSpec
from hexgait_gc_runtime.hexapod import transition
from hexgait_gc_runtime.core.learner import GaitLearner, LearnerParams
from hexgait_gc_runtime.policy.lookahead import KinematicModel
from hexgait_gc_runtime.core.network import RBFNetwork
from hexgait_gc_runtime.policy.gait_policy import DECIDED_BY, GaitPolicy, PolicyError
from hexgait_gc_runtime.core.reward import reward
from hexgait_gc_runtime.core.rng import SeededRandom

LEGS = range(1, 7)
BANK_RESOURCE = "gait_bank.json"
STAND_STILL = (True,) * 6
NOT_CONNECTED = -1  # the applied input's default: no plant reports back, the handshake is off
DECIDED_BY_TEXT = (
    "who made the decision now shown: 0 stand still (v_d = 0, all legs down), 1 a network (the bank's or the online "
    "learner's), 2 a step the look-ahead planned, 3 a recovery step of the look-ahead, 4 a brace (all legs down or "
    "the legs with travel, after a fall or where nothing else is safe), 5 a probe for a repaired leg"
)

# The one variable table of this FMU: registration, checks, docstrings and docs/fmus.md are driven by it.
CONTROLLER_TABLE: list[VarSpec] = (
    [VarSpec("v_d", "Real", "input", 0.0, "desired furthering per gait step as a fraction of max_leglim; 0 = stand still, all legs down", "1", 0.0, 1.0)]
    + [VarSpec("turn", "Real", "input", 0.0, "desired turn kappa (left stance legs push v_d (1 - kappa), right ones v_d (1 + kappa)); > 0 turns left (a circle of radius 6 / kappa length units at full strides)", "1", -1.0, 1.0)]
    + [VarSpec(f"leglim_{i}", "Real", "input", 0.5, f"leg {i} remaining backward travel from the plant, normalised by max_leglim", "1", 0.0, 1.0) for i in LEGS]
    + [
        VarSpec("stable", "Boolean", "input", True, "the plant's last transition was stable (for the online-learning reward, Eq. 13)", "boolean"),
        VarSpec("dx", "Real", "input", 0.0, "the plant's furthering of the last gait step, normalised by max_leglim (for the reward, Eq. 13)", "1", 0.0, 1.0),
        VarSpec("applied", "Integer", "input", NOT_CONNECTED, "the plant's applied output: the decision number it carried out in its last gait step; -1 = not connected (no late-command check)", "count"),
    ]
    + [VarSpec(f"p_{i}", "Boolean", "output", True, f"stroke of leg {i} in the next configuration: true = power stroke (stance), false = return stroke", "boolean") for i in LEGS]
    + [
        VarSpec("v_cmd", "Real", "output", 0.0, "speed commanded to the plant (its v_d input): v_d, or less where the policy caps it (the fastest speed that holds the strides at this turn, a failed leg's best walkable speed), fraction of max_leglim", "1", 0.0, 1.0),
        VarSpec("turn_cmd", "Real", "output", 0.0, "turn commanded to the plant (its turn input): turn, or nearer 0 where a failed leg cannot walk that turn at any speed; with a leg lost, for some steps on the way out of a trap or into the turn asked, also the turn walked before, straight (0) or +-1 (a step on the spot)", "1", -1.0, 1.0),
        VarSpec("rule_count", "Integer", "output", 0, "rules in the network that made the decision; 0 where no network decided (standing still, a brace, a step the look-ahead planned, a probe)", "count"),
        VarSpec("decided_by", "Integer", "output", DECIDED_BY["stand"], DECIDED_BY_TEXT, "1"),
        VarSpec("decisions", "Integer", "output", 0, "gait decisions made so far (the number of the command now shown; the plant's decision input)", "count"),
        VarSpec("reward", "Real", "output", 0.0, "Eq. 13 reward of the previous decision, from the stable and dx inputs", "1"),
        VarSpec("gait_period", "Real", "parameter", 1.0, "duration T of one gait step (must be positive)", "s", 0.0, None),
        VarSpec("learning", "Boolean", "parameter", False, "true: online reinforcement learning from scratch; false: play the trained bank", "boolean"),
        VarSpec("seed", "Integer", "parameter", 0, "seed of the learner's random numbers (initial rules, new-rule jitter, exploration)", "1"),
        VarSpec("hip_spacing", "Real", "parameter", BANK_HIP_SPACING, "distance between neighbouring hips the controller's model of the plant assumes (set it to the plant's)", "length units", 0.0, None),
        VarSpec("max_leglim", "Real", "parameter", BANK_MAX_LEGLIM, "full backward travel of a leg the controller's model of the plant assumes (set it to the plant's)", "length units", 0.0, None),
    ]
)


def geometry_refusal(hip_spacing: float, max_leglim: float) -> str | None:
    """Why the controller cannot play its bank for this plant geometry (None: it can)."""
    if hip_spacing == BANK_HIP_SPACING and max_leglim == BANK_MAX_LEGLIM:
        return None
    return (
        f"geometry hip_spacing = {hip_spacing!r}, max_leglim = {max_leglim!r} refused: the bank was trained on "
        f"hip_spacing = {BANK_HIP_SPACING!r}, max_leglim = {BANK_MAX_LEGLIM!r}, and its networks and the look-ahead's "
        f"model of the plant hold only for that geometry; use a plant with it (and these parameters at their defaults)"
    )


def late_command_refusal(k: int, applied: int, expected: int) -> str:
    """The handshake of DESIGN 5: the plant reported a decision other than the last one made."""
    fix = "use h <= T/2 with Jacobi, or Gauss-Seidel with the controller stepped first"
    if k == 0:
        return (
            f"late command at gait boundary 0: the plant's applied = {applied}, but no gait step can have ended before "
            f"the first decision (its start value is -1): the plant was stepped before the controller, or the master "
            f"did not pass the plant's start outputs on; {fix}, and pass every output on before the first step"
        )
    return (
        f"late command at gait boundary {k}: the plant's applied = {applied}, but the decision it had to carry out in "
        f"the gait step just ended is number {expected}: the master delivered the command one macro step late "
        f"(Jacobi with h = T, or Gauss-Seidel with the plant stepped first); {fix}"
    )


def load_bank_resource(resources: str | None):
    """(policy, None) or (None, message): the bank is read once per instance and never trusted blindly."""
    import json

    path = os.path.join(resources or ".", BANK_RESOURCE)
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except FileNotFoundError:
        return None, f"weights resource {BANK_RESOURCE} is missing (looked for {path})"
    except OSError as e:
        return None, f"weights resource {path} cannot be read: {e.strerror}"
    try:
        data = json.loads(text)
    except ValueError as e:
        return None, f"weights resource {path} is corrupt: not valid JSON ({e})"
    try:
        bank = bank_from_dict(data, path)
        records = sorted(bank, key=lambda r: r.v_d)
        name = bank_policy(data, path)
        # The look-ahead's model of the plant is the plant module itself, packed with this FMU.
        policy = GaitPolicy(records, name, KinematicModel(transition) if name == "lookahead" else None, bank.turn_limits)
    except (BankError, PolicyError) as e:
        return None, f"weights resource is corrupt: {e}"
    modes = {r.params.mode for r in records}
    if len(modes) != 1:
        return None, f"weights resource {path} mixes learner modes {sorted(modes)}"
    policy.params = records[0].params
    return policy, None


class GaitController(GuardedSlave, Fmi2Slave):
    """RBF-network gait generator with optional online learning.  Variables: ``CONTROLLER_TABLE``."""

    MODEL = "GaitController"
    TABLE = CONTROLLER_TABLE
    description = "Learned gait generator of Dynamic gait pattern generation with reinforcement learning (IFAC 2005): RBF network, bank of trained networks, optional online RL"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.policy, self.bank_error = load_bank_resource(self.resources)
        self.learner: GaitLearner | None = None
        # (v_d, strokes) of the decision being carried out now: the reward read at the next
        # boundary belongs to it (DESIGN 5).
        self.last_decision: tuple[float, tuple[bool, ...]] | None = None

    def _exit_initialization(self) -> None:
        core = self.core
        core.phase = STEPPING
        if self.bank_error is not None:
            core.latch(self.bank_error)
            return
        try:
            core.check_parameters()
            clock = self.gait_clock(core.get("gait_period"))
        except Refusal as e:
            core.latch(str(e))
            return
        refusal = None if core.get("learning") else geometry_refusal(float(core.get("hip_spacing")), float(core.get("max_leglim")))
        if refusal is not None:
            core.latch(refusal)
            return
        self.clock = clock
        if self.policy.model is not None:
            # The look-ahead's model of the plant has the geometry of the parameters (equal to the
            # bank's, checked above).
            self.policy.model = KinematicModel(transition, float(core.get("hip_spacing")), float(core.get("max_leglim")))
        if core.get("learning"):
            self.learner = GaitLearner(self.params, SeededRandom(int(core.get("seed"))))
            core.log(f"GaitController: learning from scratch, {self.params.mode} mode, seed {int(core.get('seed'))}")

    @property
    def params(self) -> LearnerParams:
        """The learner constants the bank was trained with (one mode per bank)."""
        return self.policy.params

    # -- stepping -------------------------------------------------------------------------------
    def _gait_step(self, starts: bool, _ends: bool, k: int) -> None:
        core = self.core
        if starts:
            # DESIGN 5's handshake: at boundary k >= 1 the plant must report the decision shown
            # since boundary k-1; at boundary 0 it must not have stepped yet (a plant stepped
            # before the controller would report the start outputs, decision 0, as applied).
            applied, shown = int(core.get("applied")), int(core.get("decisions"))
            if applied != NOT_CONNECTED and (k == 0 or applied != shown):
                raise Refusal(late_command_refusal(k, applied, shown))
            self._decide(k)

    def _decide(self, k: int) -> None:
        core = self.core
        v_d = float(core.get("v_d"))
        turn = float(core.get("turn"))
        x = tuple(float(core.get(f"leglim_{i}")) for i in LEGS)
        if self.last_decision is not None:
            prev_vd, prev_stance = self.last_decision
            r = reward(bool(core.get("stable")), float(core.get("dx")), prev_vd, prev_stance)
            core.set_output("reward", r)
            if self.learner is not None and self.learner.has_pending_decision:
                self.learner.reinforce(r)
        turn_cmd = turn  # the online learner commands the turn it is given
        if v_d == 0.0 and self.learner is not None:
            stance, rules, v_cmd, source = STAND_STILL, self.learner.network.rule_count, 0.0, "stand"
        elif self.learner is not None:
            stance = self.learner.decide(x)
            rules, v_cmd, source = self.learner.network.rule_count, v_d, "network"
        else:
            d = self.policy.decide(v_d, x, bool(core.get("stable")), float(core.get("dx")), turn)
            stance, rules, v_cmd, turn_cmd, source = d.stance, d.rule_count, d.v_cmd, d.turn_cmd, d.source
        self.last_decision = (v_d, tuple(stance))
        for i, s in zip(LEGS, stance):
            core.set_output(f"p_{i}", bool(s))
        core.set_output("rule_count", rules)
        core.set_output("v_cmd", v_cmd)
        core.set_output("turn_cmd", turn_cmd)
        core.set_output("decided_by", DECIDED_BY[source])
        core.set_output("decisions", k + 1)

    # -- FMU state: network, RNG, phase, counters, pending decision, as plain JSON ---------------------
    def _snapshot(self) -> dict:
        last = None if self.last_decision is None else {"v_d": self.last_decision[0], "stance": list(self.last_decision[1])}
        return self.state_of(
            learner=None if self.learner is None else self.learner.get_state(),
            last_decision=last,
            policy=self.policy.get_state() if self.policy is not None else None,
        )

    def _restore(self, state) -> None:
        s = self.checked_state(state)
        learner = None
        if s["learner"] is not None:
            ls = s["learner"]
            params = LearnerParams.from_dict(ls["params"])
            net = RBFNetwork(ls["centres"], ls["weights"], params.activation_floor)
            learner = GaitLearner(params, SeededRandom(0), network=net)
            learner.set_state(ls)
        self.core.set_state(s["core"])
        self.clock.set_state(s["clock"])
        self.learner = learner
        last = s["last_decision"]
        self.last_decision = None if last is None else (float(last["v_d"]), tuple(bool(v) for v in last["stance"]))
        if s.get("policy") is not None and self.policy is not None:
            self.policy.set_state(s["policy"])

