"""The reinforcement learner of paper section 4 (rule growth, Eq. 11-12), one core for every user.

In-process training (:mod:`gait_controller.training.loop`) and the controller FMU both drive this class:
``decide(x)`` picks the next configuration (growing a rule when ``x`` is new), and
``reinforce(r)`` credits the reward of that decision.  The plant sits outside: in training it is a
Python object, in the FMU it is on the other side of the FMI connection.

Every choice the paper leaves open is a field of :class:`LearnerParams`, named and argued there
(docs/model.md repeats the list).  Standard library only: this module runs inside the FMU.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

from .metrics import turning_legs_down_bound
from .network import NUM_LEGS, RBFNetwork, largest_singular_value
from .reward import DX_TOLERANCE
from .reward import main_term as _paper_main_term
from .reward import reward as _paper_reward
from .rng import RandomSource


class LearnerError(ValueError):
    """A bad input to the learner (wrong length, NaN...); the message names the value."""


@dataclass(frozen=True)
class LearnerParams:
    """The learner's constants.  Paper mode uses the defaults; each line says where it comes from."""

    mode: str = "paper"
    # Eq. 10: rules with activation not above this floor are ignored ("~0.78").
    activation_floor: float = 0.78
    # Section 4: a rule is added when every activation is below this ("~0.8").
    new_rule_below: float = 0.8
    # Section 4: c_new = x + N(0, s^2).  The paper says "variance 0.05" but also that the new rule's
    # activation is "very close to 1"; sd 0.05 gives about 0.96, sd sqrt(0.05) = 0.22 about 0.82.
    # We take 0.05 as the standard deviation (DESIGN 3).
    centre_noise_sd: float = 0.05
    # Eq. 11: normrnd(0, 0.01), the paper says "standard deviation 0.01".
    weight_noise_sd: float = 0.01
    # Eq. 11: gamma = 0.01 * norm(W), the largest singular value of W.
    gamma_factor: float = 0.01
    # Eq. 12 clips to [-1, 1]: the printed W has entries of -1.0000, so "between 1 and 0" is a slip.
    weight_clip: float = 1.0
    # Section 4: "Learning starts with two initial random rules and their initial random weights."
    # Not said how random: centres uniform in [0, 1] (the input range), weights uniform in
    # [-clip, clip] (the weight range).
    initial_rules: int = 2
    # Section 4: "w_new ... such that the output of the network with that input will be just the
    # same as before".  A zero row keeps every leg's weighted sum, not only its sign, unchanged.
    # Evidence: in the printed W the rules that never learnt much (rows 3-5, 8, 10-12) hold small
    # weights of both signs, as a zero start plus the N(0, 0.01) noise of Eq. 11 would leave.
    new_rule_weights: str = "zero"
    # Eq. 11 adds the exploration noise to every weight w_ij, active rule or not (as printed).
    noise_on_inactive_rules: bool = True

    # -- beyond the paper (gait_controller.core.improved argues each one); defaults = paper behaviour --
    # Reward fed to Eq. 11: "paper" = Eq. 13, one number for all legs; "per_leg" = Eq. 13's terms
    # credited leg by leg (see GaitLearner.outcome_reward).
    reward: str = "paper"
    # per_leg: extra credit for a leg kept down that still had travel for the step, and the same
    # amount withheld from such a leg lifted early (the leg-level form of Eq. 13's 0.35 per leg).
    stance_bonus: float = 0.0
    # per_leg: share of a fall's penalty given to the legs that were down (1 = global, as Eq. 13).
    fall_blame_down: float = 1.0
    # per_leg: reward for a leg down whose travel limited dx below v_d (Eq. 4's lim_l limiter).
    limiter_penalty: float = -2.5
    # per_leg, < 0: reward for every leg of a stable step short of v_d that no leg's travel limited
    # (lim_p, Eq. 5), instead of Eq. 13's Gaussian, which pays a near miss (0.84 at 0.05 short).
    short_step_penalty: float = 0.0
    # per_leg, < 1: in a fall that no lifted leg could have prevented, each lifted leg is blamed
    # with this probability (at least one), so they do not all come down and go up together.
    fall_blame_share: float = 1.0
    # > 0: a fixed learning step instead of gamma = gamma_factor * norm(W) (which grows with rules).
    gamma_fixed: float = 0.0
    # new_rule_weights may also be "stance" (every leg new_rule_weight, i.e. all legs down),
    # "nearest" (a copy of the most active rule's row) or "leg_level" (per leg, the mean weight of
    # the rules that see this leg at the same input value; new_rule_weight where none does).
    new_rule_weight: float = 0.0
    # Convergence also needs mean legs down over the window >= this share of 6k/(k+1) (0 = paper).
    converge_legs_fraction: float = 0.0
    # True: only the most active rule decides and learns (no tug of war between overlapping rules).
    winner_take_all: bool = False
    # True: the network sees each leg's travel in whole steps at the training speed, min(floor(x /
    # v_d), k) / k with k = floor(1 / v_d), instead of x; for_speed(v_d) stores v_d in input_speed.
    quantise_input: bool = False
    input_speed: float = 0.0
    # The turn kappa the whole steps are counted at (for_speed(v_d, turn) stores it): a side's
    # legs push back by their own stride, v_d (1 - kappa) left and v_d (1 + kappa) right (see
    # stride_per_leg), so a leg's whole steps are counted in its side's stride.  0 = straight.
    input_turn: float = 0.0
    # per_leg, turning only (kappa != 0), < 0: look-back credit.  When a step fails because legs ran
    # out of travel together (a fall no lifted leg could have prevented, or a short step set by a
    # leg down without travel), the previous decision's winning rule is charged for those legs that
    # it kept down while they still had travel: their credit of that step is replaced by this one.
    lookback_penalty: float = 0.0
    # per_leg, turning only (kappa != 0): the failure trace.  With trace_steps > 0 and
    # trace_penalty < 0, a fall or a short step also charges the winning rules of the last
    # trace_steps decisions (the one before first) for every leg each kept down part-way through its
    # stance (s_j <= x_j < full travel): gamma * trace_penalty * trace_decay^(back - 1) * activation
    # on that leg's weight, towards "lift".  0 = off.
    trace_steps: int = 0
    trace_penalty: float = 0.0
    trace_decay: float = 1.0
    # Which steps start the trace: "failure" (a fall or a short step), "fall", or "forced" (legs ran
    # out of travel together, the look-back credit's condition).
    trace_on: str = "failure"
    # True: leg j's trace credit is divided by k_j - 1, the mid-stance decisions a stance of k_j =
    # floor(1 / s_j) steps has (a side with long stances is charged per stance, not per decision).
    trace_spread: bool = False
    # per_leg, turning only, < 0: in a good step (stable, dx = v_d) a leg lifted that still had
    # travel for the step gets this credit instead of the main term minus stance_bonus, so that
    # a stable gait that lifts legs early keeps trying longer stances.  0 = off.
    stagnant_lift_penalty: float = 0.0
    stagnant_lift_window: int = 50
    # lookback_penalty: which of the legs it finds are charged.  "all" (as the look-back was first
    # written); "one": one of them, drawn at random (uniform(0, n), only when there are two or more);
    # "sync": one of those in step with another of them on their own side (the same whole steps of
    # travel in the previous decision), or of all of them when none is.  Two legs that run out of
    # travel together ran out together because they were in step; charging both keeps them in step
    # (both lift early, together), charging one puts them out of step for good.  (LOOKBACK_PICKS.)
    lookback_pick: str = "all"
    # per_leg, turning only (kappa != 0), < 0: on a full step (stable, dx = v_d), a leg lifted while it
    # still had travel for the step gets this instead of Eq. 13's main term (the stance bonus still
    # applies).  Without it the sign rule reinforces an early lift on every good step (+3, less the
    # stance bonus 1), so an early lift the look-back credit set stays for ever, below the legs-down
    # bound; with it, an early lift no longer needed fades, and a needed one is set again.
    early_lift_penalty: float = 0.0
    # per_leg, turning only (kappa != 0), > 0: the fall flip.  After a fall, each leg the credit
    # blamed (credit < 0) whose weight in the winning rule still gives the stroke it tried is set to
    # this value on the other side of 0, so that the next decision from the same state (a fall leaves
    # the plant as it was) differs in that leg at once instead of repeating the fall until the
    # weights have moved far enough.  0 = off.
    fall_flip: float = 0.0
    # per_leg, turning only: who takes the blame of a forced fall (no lifted leg had travel for the
    # step).  "share": a random share of the lifted legs (fall_blame_share); "one": one lifted leg,
    # drawn with uniform(0, n); "sync": the same, drawn among the lifted legs in step with another
    # lifted leg of their side (the same travel, to 1e-9) when there are such legs, so that one of
    # the legs that ran out together stays down and the others lift: they leave the dead end out of
    # step.  "front": the legs "sync" would draw among, of which only the front-most of each side
    # (legs 1, 2, 3 on the left and 6, 5, 4 on the right, front to rear) is kept, then the draw (a
    # side's spent legs stand at the rear end of their travel: the front one's foot is still ahead
    # of the others, the rear ones' behind).  The blamed leg is pushed to stay down; the others keep
    # their lift.  (FORCED_BLAME_PICKS.)
    forced_blame_pick: str = "share"
    # per_leg, turning only (kappa != 0), > 0: the stance bonus at a turn, instead of stance_bonus
    # (a leg down with travel for the step gets it, such a leg lifted loses it).  0 = stance_bonus.
    turn_stance_bonus: float = 0.0

    def for_speed(self, v_d: float, turn: float = 0.0) -> "LearnerParams":
        """The parameters a run at speed v_d and turn kappa uses (paper mode: itself, unchanged)."""
        if self.quantise_input and (self.input_speed != v_d or self.input_turn != turn):
            return replace(self, input_speed=float(v_d), input_turn=float(turn))
        return self

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "LearnerParams":
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise LearnerError(f"unknown learner parameter(s): {', '.join(sorted(unknown))}")
        return cls(**d)


PAPER = LearnerParams()

LOOKBACK_PICKS = ("all", "one", "sync")
"""The values of LearnerParams.lookback_pick (the C core numbers them 0, 1, 2 in this order)."""

FORCED_BLAME_PICKS = ("share", "sync", "one", "front")
"""The values of LearnerParams.forced_blame_pick (the C core numbers them 0, 1, 2, 3 in this order)."""


def stride_per_leg(v_d: float, turn: float = 0.0) -> tuple[float, ...]:
    """The stride each leg's side is asked for at (v_d, kappa), legs 1-6: v_d (1 - kappa) for the
    left legs 1-3, v_d (1 + kappa) for the right legs 4-6 (the turning plant's s_L, s_R).

    kappa = 0 gives v_d itself for every leg (the straight plant's stride, the same number).
    """
    if turn == 0.0:
        return (v_d,) * NUM_LEGS
    left, right = v_d * (1.0 - turn), v_d * (1.0 + turn)
    return (left, left, left, right, right, right)


def initial_network(params: LearnerParams, rng: RandomSource) -> RBFNetwork:
    """Two random rules (paper section 4): per rule six centre values, then six weights."""
    centres, weights = [], []
    for _ in range(params.initial_rules):
        centres.append([rng.uniform(0.0, 1.0) for _ in range(NUM_LEGS)])
        weights.append([rng.uniform(-params.weight_clip, params.weight_clip) for _ in range(NUM_LEGS)])
    return RBFNetwork(centres, weights, params.activation_floor)


def check_input(x) -> tuple[float, ...]:
    """Six finite values in [0, 1], or a LearnerError naming the first bad one."""
    if len(x) != NUM_LEGS:
        raise LearnerError(f"the network input needs six leglim values, got {len(x)}")
    out = []
    for i, v in enumerate(x):
        v = float(v)
        if not math.isfinite(v) or v < 0.0 or v > 1.0:
            raise LearnerError(f"leglim_{i + 1} must be a finite value in [0, 1], got {v!r}")
        out.append(v)
    return tuple(out)


class GaitLearner:
    """Network plus learning rule.  ``decide`` then ``reinforce``, once per gait step."""

    def __init__(self, params: LearnerParams, rng: RandomSource, network: RBFNetwork | None = None):
        self.params = params
        self.rng = rng
        self.network = network if network is not None else initial_network(params, rng)
        self._pending: tuple[list[float], tuple[bool, ...]] | None = None
        self._pending_x: tuple[float, ...] | None = None  # input of the pending decision (per_leg reward)
        # lookback_penalty: the last credited decision (winning rule, its activation, stance, input,
        # credit) and the look-back correction the pending credit carries for it.
        self._prev: tuple[int, float, tuple[bool, ...], tuple[float, ...], list[float]] | None = None
        self._lookback: list[float] | None = None
        # trace_steps: the last decisions (winning rule, its activation, stance, input), oldest
        # first, and the task (v_d, kappa) of a pending step that starts the trace (else None).
        self._trace: list[tuple[int, float, tuple[bool, ...], tuple[float, ...]]] = []
        self._trace_due: tuple[float, float] | None = None
        # stagnant_lift_penalty: the current run of good steps and the legs down of the last steps.
        self._good_run = 0
        self._recent_down: list[int] = []
        # fall_flip: the pending credit is a fall's at a turn (the flip follows the update)
        self._flip_due = False

    def decide(self, x) -> tuple[bool, ...]:
        """Next configuration for leg positions x, adding a rule first if no rule covers x."""
        x = check_input(x)
        self._pending_x = x
        if self.params.quantise_input:
            x = self.network_input(x)
        net = self.network
        raw = net.raw_activations(x)
        if not raw or max(raw) < self.params.new_rule_below:
            sd = self.params.centre_noise_sd
            centre = [v + self.rng.normal(sd) for v in x] if sd > 0.0 or not self.params.quantise_input else list(x)
            net.add_rule(centre, self._new_rule_row(raw, x))
            raw = net.raw_activations(x)
        floor = self.params.activation_floor
        if self.params.winner_take_all:
            best = max(range(len(raw)), key=raw.__getitem__)
            acts = [0.0] * len(raw)
            acts[best] = raw[best]
        else:
            acts = [a if a > floor else 0.0 for a in raw]
        stance = tuple(s > 0.0 for s in net.leg_sums(acts))
        self._pending = (acts, stance)
        return stance

    def act(self, x, v_d: float | None = None, turn: float | None = None) -> tuple[bool, ...]:
        """The mode's decision for x without learning: no rule is added, nothing is left pending.

        For playing a trained network (e.g. the controller FMU with learning off).  Paper mode
        gives exactly ``network.output(x)``; improved mode quantises x and lets the nearest rule
        decide, which ``network.output`` does not know about.  ``v_d``: the speed to quantise
        with when the parameters do not carry it (``input_speed`` 0, e.g. a record saved with the
        mode's parameters rather than ``TrainResult.params``); ``turn``: the turn to quantise with
        in that case (default 0, straight).
        """
        x = check_input(x)
        if self.params.quantise_input:
            x = self.network_input(x, v_d, turn)
        net = self.network
        if not self.params.winner_take_all:
            raw = net.raw_activations(x)
            floor = self.params.activation_floor
            acts = [a if a > floor else 0.0 for a in raw]
        else:
            raw = net.raw_activations(x)
            acts = [0.0] * len(raw)
            if raw:
                best = max(range(len(raw)), key=raw.__getitem__)
                acts[best] = raw[best]
        return tuple(s > 0.0 for s in net.leg_sums(acts))

    def network_input(self, x, v_d: float | None = None, turn: float | None = None) -> tuple[float, ...]:
        """What the rules see for leg travel x: x itself, or whole steps left (quantise_input).

        Whole steps are counted in the leg's own stride (:func:`stride_per_leg`): leg j sees
        min(floor(x_j / s_j), k_j) / k_j with k_j = floor(1 / s_j) (at least 1, so that a stride
        longer than the whole travel, where no leg has a step left, still gives a number).  A side
        asked for no stride (kappa = +-1) never spends travel: its legs see 1, always a step left.
        The speed and turn are the ones the parameters carry (``for_speed``), else the arguments.
        """
        if not self.params.quantise_input:
            return tuple(x)
        p = self.params
        if p.input_speed:
            v, kappa = p.input_speed, p.input_turn
        else:
            v, kappa = (v_d if v_d is not None else 0.0), (turn if turn is not None else 0.0)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 < v <= 1.0):
            raise LearnerError(
                f"quantise_input needs the speed in (0, 1] (LearnerParams.for_speed(v_d) or act(x, v_d)), got {v!r}"
            )
        if kappa == 0.0:
            k = math.floor(1.0 / v + 1e-9)
            return tuple(min(math.floor(xj / v + 1e-9), k) / k for xj in x)
        if not (isinstance(kappa, (int, float)) and -1.0 <= kappa <= 1.0):
            raise LearnerError(f"quantise_input needs the turn in [-1, 1], got {kappa!r}")
        out = []
        for xj, s in zip(x, stride_per_leg(v, kappa)):
            if s == 0.0:
                out.append(1.0)
                continue
            k = max(math.floor(1.0 / s + 1e-9), 1)
            out.append(min(math.floor(xj / s + 1e-9), k) / k)
        return tuple(out)

    def _new_rule_row(self, raw: list[float], x: tuple[float, ...]) -> list[float]:
        kind = self.params.new_rule_weights
        if kind == "zero":
            return [0.0] * NUM_LEGS
        if kind == "stance":
            return [self.params.new_rule_weight] * NUM_LEGS
        if kind == "leg_level":
            return self._leg_level_row(x)
        if kind == "nearest":
            if not raw:
                return [self.params.new_rule_weight] * NUM_LEGS
            best = max(range(len(raw)), key=raw.__getitem__)
            return list(self.network.weights[best])
        raise LearnerError(f"unknown new_rule_weights {kind!r}; known: zero, stance, nearest, leg_level")

    def _leg_level_row(self, z: tuple[float, ...]) -> list[float]:
        """Per leg, the mean weight that rules with this leg at the same input level learnt.

        What the network has learnt about a leg with this much travel, whatever the other legs
        do; a level no rule has seen yet starts at new_rule_weight (stance).
        """
        row = []
        for j in range(NUM_LEGS):
            vals = [w[j] for c, w in zip(self.network.centres, self.network.weights) if abs(c[j] - z[j]) < 1e-9]
            if not vals:
                row.append(self.params.new_rule_weight)
                continue
            # Plain left-to-right accumulation from 0.0 (not sum(): Python 3.12 made float sum()
            # compensated), so every Python version and the C fast path give the same bits.
            total = 0.0
            for v in vals:
                total += v
            row.append(total / len(vals))
        return row

    def outcome_reward(self, stable: bool, dx: float, v_d: float, turn: float = 0.0) -> float | list[float]:
        """The mode's reward for the pending decision, from the plant's answer (stable, dx) at (v_d, kappa).

        Paper mode: Eq. 13, one float (exactly :func:`gait_controller.core.reward.reward`; it sees dx
        and v_d only: with a turn dx = sigma v_d, so a short turning step is already a short step).
        ``reward = "per_leg"``: six floats, Eq. 13's terms credited leg by leg
        (:mod:`gait_controller.core.improved` explains why).  Leg j's stride ``s_j`` is its side's
        (:func:`stride_per_leg`; v_d when going straight) and its realised stride ``d_j`` is
        ``dx (1 -+ kappa)`` (dx when going straight):

        - fall: Eq. 13's penalty for legs that were lifted, ``fall_blame_down`` times it for legs
          that were down (putting a leg down never breaks stability: the polygon only grows);
        - stable, ``dx < v_d`` and some stance legs' travel ``x_j <= d_j`` (they set lim_l, Eq. 4,
          or lim_L / lim_R when turning): ``limiter_penalty`` for those legs, 0 for the others;
        - otherwise the main term of Eq. 13 for every leg;
        - plus ``stance_bonus`` (at a turn ``turn_stance_bonus`` where that is set) for a leg down
          that had travel ``x_j >= s_j`` for the step, minus it for such a leg lifted (a leg lifted
          with less travel is not charged).
        """
        if self._pending is None:
            raise LearnerError("outcome_reward() called without a decision to credit")
        stance = self._pending[1]
        p = self.params
        if p.reward == "paper":
            return _paper_reward(stable, dx, v_d, stance)
        if p.reward != "per_leg":
            raise LearnerError(f"unknown reward {p.reward!r}; known: paper, per_leg")
        x = self._pending_x
        main = _paper_main_term(stable, dx, v_d, stance)
        tol = 1e-9
        need = stride_per_leg(v_d, turn)  # the travel a leg needs for the step
        done = stride_per_leg(dx, turn)  # the stride its side realised
        if not stable:
            # Only a lifted leg that still had travel for the step could have helped; a lifted leg
            # with less travel had to lift.  When no lifted leg could have helped, every lifted leg
            # is blamed (the way out is then a step with a short leg down, not a good step).
            could = [not s and x[j] >= need[j] - tol for j, s in enumerate(stance)]
            if not any(could):
                lifted = [not s for s in stance]
                if turn != 0.0 and self._forced_pick() != "share":
                    could = self._pick_one_lifted(lifted, x)
                else:
                    could = self._share(lifted, p.fall_blame_share)
            out = [main if c else (main * p.fall_blame_down if s else 0.0) for c, s in zip(could, stance)]
        elif dx < v_d - tol and any(s and x[j] <= done[j] + tol for j, s in enumerate(stance)):
            out = [p.limiter_penalty if (s and x[j] <= done[j] + tol) else 0.0 for j, s in enumerate(stance)]
        elif dx < v_d - tol and p.short_step_penalty < 0.0:
            out = [min(main, p.short_step_penalty)] * NUM_LEGS
        elif turn != 0.0 and p.early_lift_penalty < 0.0 and not dx < v_d - tol:
            out = [p.early_lift_penalty if (not s and x[j] >= need[j] - tol) else main for j, s in enumerate(stance)]
        else:
            out = [main] * NUM_LEGS
        bonus = p.turn_stance_bonus if turn != 0.0 and p.turn_stance_bonus > 0.0 else p.stance_bonus
        for j, s in enumerate(stance):
            if x[j] >= need[j] - tol:
                out[j] += bonus if s else -bonus
        if p.stagnant_lift_penalty < 0.0 and turn != 0.0:
            if stable and not dx < v_d - tol and self._stagnating(v_d, turn):
                for j, s in enumerate(stance):
                    if not s and x[j] >= need[j] - tol:
                        out[j] = p.stagnant_lift_penalty
            self._recent_down.append(sum(stance))
            del self._recent_down[: -max(p.stagnant_lift_window, 1)]
            self._good_run = self._good_run + 1 if stable and abs(dx - v_d) <= DX_TOLERANCE else 0
        self._flip_due = p.fall_flip > 0.0 and turn != 0.0 and not stable
        self._lookback = None
        if p.lookback_penalty < 0.0 and turn != 0.0 and self._prev is not None:
            spent = self._spent_together(stable, dx, v_d, turn, stance, x)
            _, _, pst, px, pr = self._prev
            if p.lookback_pick != "all":
                spent = self._lookback_pick(spent, pst, px, need, tol)
            lb = [
                (p.lookback_penalty - pr[j]) if (spent[j] and pst[j] and need[j] - tol <= px[j] < 1.0 - tol) else 0.0
                for j in range(NUM_LEGS)
            ]
            if any(v != 0.0 for v in lb):
                self._lookback = lb
        self._trace_due = None
        if p.trace_penalty < 0.0 and p.trace_steps > 0 and turn != 0.0 and self._trace_starts(stable, dx, v_d, turn, stance, x):
            self._trace_due = (v_d, turn)
        return out

    def _forced_pick(self) -> str:
        kind = self.params.forced_blame_pick
        if kind not in FORCED_BLAME_PICKS:
            raise LearnerError(f"unknown forced_blame_pick {kind!r}; known: {', '.join(FORCED_BLAME_PICKS)}")
        return kind

    def _pick_one_lifted(self, legs: list[bool], x) -> list[bool]:
        """forced_blame_pick "sync" / "one" / "front": of the given legs, one, drawn with uniform(0, n)
        (only when n >= 2) among those in step with another of them on their own side (the same
        travel, to 1e-9; "sync" and "front", when there are such legs), else among all of them;
        "front" keeps of these only the front-most leg of each side before the draw."""
        kind = self._forced_pick()
        synced = [False] * NUM_LEGS
        if kind in ("sync", "front"):
            for j in range(NUM_LEGS):
                side = range(0, 3) if j < 3 else range(3, 6)
                synced[j] = legs[j] and any(m != j and legs[m] and abs(x[m] - x[j]) <= 1e-9 for m in side)
        cand = synced if any(synced) else list(legs)
        if kind == "front":
            for side in ((0, 1, 2), (5, 4, 3)):  # each side front to rear
                first = next((j for j in side if cand[j]), None)
                for j in side:
                    cand[j] = j == first
        return self._draw_one(cand)

    def _stagnating(self, v_d: float, turn: float) -> bool:
        """stagnant_lift_penalty: were the last stagnant_lift_window steps all good, with fewer legs down
        than converge_legs_fraction of the per-side bound?  (A stable gait that lifts legs early.)"""
        p = self.params
        w = p.stagnant_lift_window
        if w <= 0 or self._good_run < w:
            return False
        down = 0
        for d in self._recent_down[-w:]:
            down += d
        return down < p.converge_legs_fraction * turning_legs_down_bound(v_d, turn) * w - 1e-9

    def _trace_starts(self, stable: bool, dx: float, v_d: float, turn: float, stance, x) -> bool:
        """Does this step start the failure trace (``trace_on``)?"""
        tol = 1e-9
        kind = self.params.trace_on
        if kind == "failure":
            return not stable or dx < v_d - tol
        if kind == "fall":
            return not stable
        if kind != "forced":
            raise LearnerError(f"unknown trace_on {kind!r}; known: failure, fall, forced")
        return any(self._spent_together(stable, dx, v_d, turn, stance, x))

    @staticmethod
    def _spent_together(stable: bool, dx: float, v_d: float, turn: float, stance, x) -> list[bool]:
        """The legs that ran out of travel together in a failed step, else none: in a fall that no
        lifted leg with travel could have prevented, the lifted legs without travel; in a short
        step, the legs down whose travel set it.  The look-back's and the "forced" trace's condition."""
        tol = 1e-9
        need = stride_per_leg(v_d, turn)
        if not stable:
            spent = [not s and x[j] < need[j] - tol for j, s in enumerate(stance)]
            if any(not s and not sp for s, sp in zip(stance, spent)):
                spent = [False] * NUM_LEGS  # some lifted leg could have helped: its own fault
            return spent
        if dx < v_d - tol:
            done = stride_per_leg(dx, turn)
            return [s and x[j] <= done[j] + tol for j, s in enumerate(stance)]
        return [False] * NUM_LEGS

    def _lookback_pick(self, spent, pst, px, need, tol) -> list[bool]:
        """lookback_pick "one" / "sync": of the legs the look-back would charge, one (a draw when two or more)."""
        if self.params.lookback_pick not in LOOKBACK_PICKS:
            raise LearnerError(f"unknown lookback_pick {self.params.lookback_pick!r}; known: {', '.join(LOOKBACK_PICKS)}")
        cand = [spent[j] and pst[j] and need[j] - tol <= px[j] < 1.0 - tol for j in range(NUM_LEGS)]
        if self.params.lookback_pick == "sync":

            def level(j):
                return math.floor(px[j] / need[j] + 1e-9)

            synced = []
            for j in range(NUM_LEGS):
                side = range(0, 3) if j < 3 else range(3, 6)
                synced.append(
                    cand[j] and need[j] > 0.0 and any(m != j and cand[m] and level(m) == level(j) for m in side)
                )
            if any(synced):
                cand = synced
        return self._draw_one(cand)

    def _draw_one(self, legs) -> list[bool]:
        """Of the given legs, one: idx[min(int(uniform(0, n)), n - 1)] (a draw only when there are two
        or more; else the legs as given).  The look-back's and the forced blame's pick."""
        idx = [j for j in range(NUM_LEGS) if legs[j]]
        if len(idx) < 2:
            return list(legs)
        pick = idx[min(int(self.rng.uniform(0.0, len(idx))), len(idx) - 1)]
        return [j == pick for j in range(NUM_LEGS)]

    @property
    def has_pending_decision(self) -> bool:
        return self._pending is not None

    def reinforce(self, r: float | list[float]) -> None:
        """Eq. 11-12 for the last decision: w_ij += gamma r sign(p_j - 1/2) a_i + N(0, 0.01^2), clip.

        ``r`` may also be six floats, one per leg (``reward = "per_leg"``): leg j's column then
        uses r_j.  A float takes exactly the paper's path.
        """
        if self._pending is None:
            raise LearnerError("reinforce() called without a decision to credit")
        if isinstance(r, (list, tuple)):
            self._reinforce_per_leg(r)
            return
        r = float(r)
        if not math.isfinite(r):
            raise LearnerError(f"reward must be finite, got {r!r}")
        acts, stance = self._pending
        self._pending = None
        p = self.params
        gamma = p.gamma_factor * largest_singular_value(self.network.weights)
        signs = [1.0 if s else -1.0 for s in stance]
        clip = p.weight_clip
        sd = p.weight_noise_sd
        normal = self.rng.normal
        for a, w in zip(acts, self.network.weights):
            if a == 0.0 and not p.noise_on_inactive_rules:
                continue
            step = gamma * r * a
            for j in range(NUM_LEGS):
                v = w[j] + step * signs[j] + normal(sd)
                w[j] = clip if v > clip else (-clip if v < -clip else v)

    def _share(self, legs: list[bool], q: float) -> list[bool]:
        """A random part of the given legs: each with probability q, at least one."""
        idx = [j for j, b in enumerate(legs) if b]
        if q >= 1.0 or len(idx) <= 1:
            return legs
        keep = [j for j in idx if self.rng.uniform(0.0, 1.0) < q]
        if not keep:
            keep = [idx[min(int(self.rng.uniform(0.0, len(idx))), len(idx) - 1)]]
        return [j in keep for j in range(NUM_LEGS)]

    def _reinforce_per_leg(self, r) -> None:
        if len(r) != NUM_LEGS:
            raise LearnerError(f"a per-leg reward needs six values, got {len(r)}")
        r = [float(v) for v in r]
        bad = [v for v in r if not math.isfinite(v)]
        if bad:
            raise LearnerError(f"reward must be finite, got {bad[0]!r}")
        acts, stance = self._pending
        self._pending = None
        x_used = self._pending_x
        p = self.params
        if p.gamma_fixed > 0.0:
            gamma = p.gamma_fixed
        else:
            gamma = p.gamma_factor * largest_singular_value(self.network.weights)
        g = [gamma * (rj if s else -rj) for rj, s in zip(r, stance)]
        clip = p.weight_clip
        sd = p.weight_noise_sd
        normal = self.rng.normal
        for a, w in zip(acts, self.network.weights):
            if a == 0.0 and not p.noise_on_inactive_rules:
                continue
            for j in range(NUM_LEGS):
                v = w[j] + g[j] * a + (normal(sd) if sd > 0.0 else 0.0)
                w[j] = clip if v > clip else (-clip if v < -clip else v)
        # the winning rule of this decision (the fall flip, the look-back and the trace remember it)
        best = max(range(len(acts)), key=acts.__getitem__) if acts else -1
        flip, self._flip_due = self._flip_due, False
        if flip and best >= 0 and acts[best] > 0.0:
            # The fall flip: in the winning rule, a blamed leg whose weight still gives the stroke
            # it tried is set just past 0 on the other side; no noise, no draw.
            w = self.network.weights[best]
            for j in range(NUM_LEGS):
                if r[j] < 0.0 and ((w[j] > 0.0) if stance[j] else not (w[j] > 0.0)):
                    w[j] = -p.fall_flip if stance[j] else p.fall_flip
        if p.lookback_penalty < 0.0:
            lb, self._lookback = self._lookback, None
            if lb is not None and self._prev is not None:
                # The previous decision's rule, for legs it kept down (sign +1): no noise, no draw.
                pw = self.network.weights[self._prev[0]]
                pa = self._prev[1]
                for j in range(NUM_LEGS):
                    if lb[j] != 0.0:
                        v = pw[j] + gamma * lb[j] * pa
                        pw[j] = clip if v > clip else (-clip if v < -clip else v)
            self._prev = (best, acts[best], stance, x_used, list(r)) if best >= 0 and acts[best] > 0.0 else None
        if p.trace_steps > 0 and p.trace_penalty < 0.0:
            due, self._trace_due = self._trace_due, None
            if due is not None:
                # The failure trace: the last decisions' winning rules, the one before first, for the
                # legs each kept down part-way through its stance; no noise, no draw.
                need = stride_per_leg(*due)
                tol = 1e-9
                for back, (rule, a, st, px) in enumerate(reversed(self._trace), 1):
                    f = p.trace_penalty
                    for _ in range(back - 1):
                        f = f * p.trace_decay
                    w = self.network.weights[rule]
                    for j in range(NUM_LEGS):
                        if st[j] and need[j] - tol <= px[j] < 1.0 - tol:
                            fj = f
                            if p.trace_spread:  # over the leg's k - 1 mid-stance decisions
                                k = math.floor(1.0 / need[j] + 1e-9)
                                if k > 2:
                                    fj = f / (k - 1)
                            v = w[j] + gamma * fj * a
                            w[j] = clip if v > clip else (-clip if v < -clip else v)
            if best >= 0 and acts[best] > 0.0:
                self._trace.append((best, acts[best], stance, x_used))
                del self._trace[: -p.trace_steps]

    # -- state (FMU get/set state, saved runs) ----------------------------------------------
    def get_state(self) -> dict:
        pend = None
        if self._pending is not None:
            pend = {"activations": list(self._pending[0]), "stance": list(self._pending[1])}
        if pend is not None and self.params.reward != "paper" and self._pending_x is not None:
            pend["x"] = list(self._pending_x)
        state = {
            "params": self.params.to_dict(),
            "centres": [list(c) for c in self.network.centres],
            "weights": [list(w) for w in self.network.weights],
            "rng": self.rng.get_state(),
            "pending": pend,
        }
        if self._prev is not None:  # lookback_penalty: the last credited decision
            best, a, st, px, pr = self._prev
            state["previous"] = {"rule": best, "activation": a, "stance": list(st), "x": list(px), "credit": list(pr)}
        if self._lookback is not None:
            state["lookback"] = list(self._lookback)
        if self._trace:  # trace_steps: the traced decisions
            state["trace"] = [{"rule": b, "activation": a, "stance": list(st), "x": list(px)} for b, a, st, px in self._trace]
        if self._trace_due is not None:
            state["trace_due"] = list(self._trace_due)
        if self._flip_due:  # fall_flip: the pending credit is a fall's
            state["fall_flip_due"] = True
        if self._recent_down:  # stagnant_lift_penalty: the stagnation count
            state["stagnant_lift"] = {"good_run": self._good_run, "down": list(self._recent_down)}
        return state

    def set_state(self, state: dict) -> None:
        self.params = LearnerParams.from_dict(state["params"])
        self.network = RBFNetwork(state["centres"], state["weights"], self.params.activation_floor)
        self.rng.set_state(state["rng"])
        pend = state["pending"]
        self._pending = None if pend is None else (list(pend["activations"]), tuple(pend["stance"]))
        self._pending_x = tuple(pend["x"]) if pend is not None and "x" in pend else None
        prev = state.get("previous")  # absent in older states and without the look-back credit
        self._prev = None if prev is None else (
            int(prev["rule"]), float(prev["activation"]), tuple(prev["stance"]), tuple(prev["x"]), list(prev["credit"])
        )
        lb = state.get("lookback")
        self._lookback = None if lb is None else list(lb)
        # absent in older states and without the failure trace / stagnant-lift credit
        self._trace = [
            (int(t["rule"]), float(t["activation"]), tuple(t["stance"]), tuple(t["x"])) for t in state.get("trace", [])
        ]
        due = state.get("trace_due")
        self._trace_due = None if due is None else (float(due[0]), float(due[1]))
        self._flip_due = bool(state.get("fall_flip_due", False))  # absent in older states
        el = state.get("stagnant_lift")
        self._good_run = 0 if el is None else int(el["good_run"])
        self._recent_down = [] if el is None else [int(d) for d in el["down"]]
