"""Training: the small loop that couples the learner core with the plant (paper section 4).

Per gait step n: the network reads the leg positions, commands a configuration, the plant applies
it, the reward of Eq. 13 is credited to that decision.  Learning stops when the last 50 steps were
all stable and furthered the body by v_d (to 1e-9); it gives up after 3000 steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from plant_models import HexapodPlant

from .learner import PAPER, GaitLearner, LearnerParams
from .network import RBFNetwork
from .reward import reward
from .rng import RandomSource, SeededRandom

CONVERGENCE_WINDOW = 50
MAX_STEPS = 3000
DX_TOLERANCE = 1e-9


class TrainingError(ValueError):
    pass


@dataclass(frozen=True)
class StepRecord:
    x: tuple[float, ...]  # network input before the step
    stance: tuple[bool, ...]  # configuration commanded
    stable: bool
    dx: float
    reward: float
    rules: int


@dataclass
class TrainResult:
    v_d: float
    seed: int
    params: LearnerParams
    network: RBFNetwork
    converged: bool
    steps: int
    history: list[StepRecord] = field(default_factory=list)

    @property
    def rules(self) -> int:
        return self.network.rule_count

    def last(self, n: int) -> list[StepRecord]:
        return self.history[-n:]

    def legs_down_mean(self, n: int = CONVERGENCE_WINDOW) -> float:
        tail = self.last(n)
        return sum(sum(r.stance) for r in tail) / len(tail) if tail else 0.0


def check_speed(v_d: float) -> float:
    v = float(v_d)
    if not math.isfinite(v) or not 0.0 <= v <= 1.0:
        raise TrainingError(f"v_d must be a finite value in [0, 1], got {v_d!r}")
    return v


def good_step(stable: bool, dx: float, v_d: float) -> bool:
    """A step that counts towards convergence: stable and dx equal to v_d."""
    return stable and abs(dx - v_d) <= DX_TOLERANCE


def train(
    v_d: float,
    seed: int,
    params: LearnerParams = PAPER,
    max_steps: int = MAX_STEPS,
    window: int = CONVERGENCE_WINDOW,
    rng: RandomSource | None = None,
    plant: HexapodPlant | None = None,
) -> TrainResult:
    """Learn a gait for speed v_d from two random rules; deterministic for a given seed."""
    v_d = check_speed(v_d)
    if v_d == 0.0:
        raise TrainingError("v_d = 0 is standing still: there is no gait to learn (the controller keeps all legs down)")
    rng = rng if rng is not None else SeededRandom(seed)
    learner = GaitLearner(params, rng)
    plant = plant if plant is not None else HexapodPlant()
    history: list[StepRecord] = []
    run = 0
    converged = False
    for _n in range(max_steps):
        x = plant.leglim
        stance = learner.decide(x)
        res = plant.step(stance, v_d)
        r = reward(res.stable, res.dx, v_d, stance)
        learner.reinforce(r)
        history.append(StepRecord(x, stance, res.stable, res.dx, r, learner.network.rule_count))
        run = run + 1 if good_step(res.stable, res.dx, v_d) else 0
        if run >= window:
            converged = True
            break
    return TrainResult(v_d, seed, params, learner.network, converged, len(history), history)
