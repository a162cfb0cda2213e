"""Training: the small loop that couples the learner core with the plant (paper section 4).

Per gait step n: the network reads the leg positions, commands a configuration, the plant applies
it, the reward of Eq. 13 is credited to that decision.  Learning stops when the last 50 steps were
all stable and furthered the body by v_d (to 1e-9); it gives up after 3000 steps.

Hooks for other modes (paper mode takes none of them, bit for bit the paper loop): parameters are
resolved for the speed (``LearnerParams.for_speed``); a ``reward="per_leg"`` learner gets its
per-leg credit from ``GaitLearner.outcome_reward`` (the history still records Eq. 13); and
``converge_legs_fraction`` also demands that many legs down (a share of 6k/(k+1)) over the window.

Turning (``turn`` = kappa, the plant's differential strides): the task is the pair (v_d, kappa),
as v_d alone is when going straight.  The network input stays the six leg travels (the paper's
network, unchanged; a network is trained for one (v_d, kappa), as for one v_d); the plant steps
with the turn, the per-leg credit counts each leg's travel in its side's stride, and the stopping
rule is the same: the last 50 steps stable with dx = v_d (to 1e-9).  With a turn dx = sigma v_d, so
that means sigma = 1: both commanded strides reached.  kappa = 0 is the straight loop, bit for bit.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

from plant_models import HexapodPlant

from ..core.learner import PAPER, GaitLearner, LearnerParams
from ..core.metrics import legs_down_bound, turning_legs_down_bound
from ..core.network import RBFNetwork
from ..core.reward import DX_TOLERANCE, reward
from ..core.rng import RandomSource, SeededRandom

CONVERGENCE_WINDOW = 50
MAX_STEPS = 3000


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
    turn: float = 0.0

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


def check_turn(turn: float) -> float:
    try:
        k = float(turn)
    except (TypeError, ValueError):
        raise TrainingError(f"turn must be a number in [-1, 1], got {turn!r}") from None
    if not math.isfinite(k) or not -1.0 <= k <= 1.0:
        raise TrainingError(f"turn must be a finite value in [-1, 1] (0 = straight, > 0 = left), got {turn!r}")
    return k


@functools.lru_cache(maxsize=256)
def _turning_optimum(v_d: float, turn: float) -> float | None:
    try:
        from ..policy.optimal import legs_down_optimum
    except ImportError:  # the exact search needs numpy; without it the per-side bound stands
        return None
    return legs_down_optimum(v_d, turn=turn)


def legs_target_bound(v_d: float, turn: float = 0.0) -> float:
    """The mean legs down the stricter stopping rule (``converge_legs_fraction``) asks a share of.

    Straight: the plant-independent bound 6k/(k+1).  Turning: the per-side bound
    3k_L/(k_L+1) + 3k_R/(k_R+1), or the exact optimum at (v_d, kappa) where that is lower (the
    per-side bound counts each side alone; where the two sides must lift legs early to keep each
    other stable, e.g. v_d 0.5, kappa 0.25: optimum 3, bound 3.5, no gait reaches the bound).
    """
    if turn == 0.0:
        return legs_down_bound(v_d)
    bound = turning_legs_down_bound(v_d, turn)
    opt = _turning_optimum(float(v_d), float(turn))
    return opt if opt is not None and opt < bound else bound


def task_params(params: LearnerParams, v_d: float, turn: float = 0.0) -> LearnerParams:
    """The parameters a run at (v_d, kappa) uses: ``params.for_speed(v_d, turn)``, and at a turn:

    - where the exact optimum is below the per-side bound (the best gait must lift a leg that still
      has travel): the look-back credit as first written (``lookback_pick = "all"``, no
      ``early_lift_penalty``, no ``fall_flip``, the ``forced_blame_pick`` share, no
      ``turn_stance_bonus``) and the failure trace (``trace_steps``, ``trace_penalty``);
    - elsewhere (the optimum is the per-side bound): :func:`bound_cell_params`, no failure trace.

    Going straight the parameters are left as given (all of these act only at a turn).  The
    stagnant-lift credit (``stagnant_lift_penalty``) is left on at every turn: it acts only when a
    stable gait keeps fewer legs down than the stopping rule asks of the per-side bound.
    """
    run = params.for_speed(v_d, turn)
    traced = run.trace_steps > 0 and run.trace_penalty < 0.0
    dead_end = run.fall_flip > 0.0 or run.forced_blame_pick != "share" or run.turn_stance_bonus > 0.0
    if turn == 0.0 or not (run.lookback_penalty < 0.0 or run.early_lift_penalty < 0.0 or traced or dead_end):
        return run
    if legs_target_bound(v_d, turn) < turning_legs_down_bound(v_d, turn):
        if run.lookback_pick != "all" or run.early_lift_penalty != 0.0 or dead_end:
            run = replace(run, lookback_pick="all", early_lift_penalty=0.0, fall_flip=0.0, forced_blame_pick="share",
                          turn_stance_bonus=0.0)
        return run
    if traced:
        run = replace(run, trace_steps=0, trace_penalty=0.0)
    return bound_cell_params(run)


def bound_cell_params(run: LearnerParams) -> LearnerParams:
    """A turning cell whose optimum is the per-side bound (each leg down while it has travel): the
    look-back credit only with a one-leg pick (``lookback_pick`` "one" / "sync", with the
    ``early_lift_penalty`` that lets an early lift fade); charging every leg it finds (``"all"``)
    made these cells worse, so there it is off (``lookback_penalty`` 0), as before ``lookback_pick``."""
    if run.lookback_penalty < 0.0 and run.lookback_pick == "all":
        run = replace(run, lookback_penalty=0.0)
    return run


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
    turn: float = 0.0,
) -> TrainResult:
    """Learn a gait for speed v_d and turn kappa from two random rules; deterministic for a given seed."""
    v_d = check_speed(v_d)
    turn = check_turn(turn)
    if v_d == 0.0:
        raise TrainingError("v_d = 0 is standing still: there is no gait to learn (the controller keeps all legs down)")
    rng = rng if rng is not None else SeededRandom(seed)
    params = task_params(params, v_d, turn)  # paper mode: the same object
    learner = GaitLearner(params, rng)
    plant = plant if plant is not None else HexapodPlant()
    history: list[StepRecord] = []
    run = 0
    converged = False
    paper_reward = params.reward == "paper"
    # Optional stricter stopping rule (improved mode): the window must also hold a good gait, at
    # least this many legs down on average (a share of the plant-independent bound 6k/(k+1)).
    # Turning: the bound counts each side's stride (turning_legs_down_bound).
    legs_needed = params.converge_legs_fraction * legs_target_bound(v_d, turn) * window if params.converge_legs_fraction else 0.0
    down_in_window = 0
    for _n in range(max_steps):
        x = plant.leglim
        stance = learner.decide(x)
        res = plant.step(stance, v_d) if turn == 0.0 else plant.step(stance, v_d, turn)
        if paper_reward:
            r = reward(res.stable, res.dx, v_d, stance)
            learner.reinforce(r)
        else:
            credit = learner.outcome_reward(res.stable, res.dx, v_d, turn)
            learner.reinforce(credit)
            r = reward(res.stable, res.dx, v_d, stance)  # the record keeps Eq. 13 for comparison
        history.append(StepRecord(x, stance, res.stable, res.dx, r, learner.network.rule_count))
        run = run + 1 if good_step(res.stable, res.dx, v_d) else 0
        if legs_needed:
            down_in_window += sum(stance)
            if len(history) > window:
                down_in_window -= sum(history[-window - 1].stance)
            if run >= window and down_in_window >= legs_needed - 1e-9:
                converged = True
                break
        elif run >= window:
            converged = True
            break
    return TrainResult(v_d, seed, params, learner.network, converged, len(history), history, turn)
