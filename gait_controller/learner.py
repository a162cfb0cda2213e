"""The reinforcement learner of paper section 4 (rule growth, Eq. 11-12), one core for every user.

In-process training (:mod:`gait_controller.training`) and the controller FMU both drive this class:
``decide(x)`` picks the next configuration (growing a rule when ``x`` is new), and
``reinforce(r)`` credits the reward of that decision.  The plant sits outside: in training it is a
Python object, in the FMU it is on the other side of the FMI connection.

Every choice the paper leaves open is a field of :class:`LearnerParams`, named and argued there
(the README repeats the list).  Standard library only: this module runs inside the FMU.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from .network import NUM_LEGS, RBFNetwork, largest_singular_value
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

    def decide(self, x) -> tuple[bool, ...]:
        """Next configuration for leg positions x, adding a rule first if no rule covers x."""
        x = check_input(x)
        net = self.network
        raw = net.raw_activations(x)
        if not raw or max(raw) < self.params.new_rule_below:
            centre = [v + self.rng.normal(self.params.centre_noise_sd) for v in x]
            net.add_rule(centre, [0.0] * NUM_LEGS)
            raw = net.raw_activations(x)
        floor = self.params.activation_floor
        acts = [a if a > floor else 0.0 for a in raw]
        stance = tuple(s > 0.0 for s in net.leg_sums(acts))
        self._pending = (acts, stance)
        return stance

    @property
    def has_pending_decision(self) -> bool:
        return self._pending is not None

    def reinforce(self, r: float) -> None:
        """Eq. 11-12 for the last decision: w_ij += gamma r sign(p_j - 1/2) a_i + N(0, 0.01^2), clip."""
        if self._pending is None:
            raise LearnerError("reinforce() called without a decision to credit")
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

    # -- state (FMU get/set state, saved runs) ----------------------------------------------
    def get_state(self) -> dict:
        pend = None
        if self._pending is not None:
            pend = {"activations": list(self._pending[0]), "stance": list(self._pending[1])}
        return {
            "params": self.params.to_dict(),
            "centres": [list(c) for c in self.network.centres],
            "weights": [list(w) for w in self.network.weights],
            "rng": self.rng.get_state(),
            "pending": pend,
        }

    def set_state(self, state: dict) -> None:
        self.params = LearnerParams.from_dict(state["params"])
        self.network = RBFNetwork(state["centres"], state["weights"], self.params.activation_floor)
        self.rng.set_state(state["rng"])
        pend = state["pending"]
        self._pending = None if pend is None else (list(pend["activations"]), tuple(pend["stance"]))
