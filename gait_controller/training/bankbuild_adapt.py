"""The adaptive bank ``hexgait build`` makes: the default bank plus networks for a failed leg.

The foundation's bank (:mod:`gait_controller.training.bankbuild`) holds one network per speed, each learnt
from the plant's start state on six legs.  Played by :mod:`gait_controller.policy.gait_policy`'s ``adaptive``
policy (rules R1-R4), it walks through speed changes; for a failed leg it needs networks that
learnt to walk on five legs.  This module adds them, with the paper's learner (the same core,
Eq. 10-13, the same constants):

1. *Base networks*: the default bank (its cache, under ``<cache_dir>/base/``, is reused).
2. *Failure networks* for legs 1, 2, 3, each at the best walkable speed of that failure
   (:func:`gait_controller.policy.optimal.best_walkable_speed`: 0.33, 0.5, 0.25): learnt from two random
   rules with ``leg_ok = false``, from the start state of the optimal gait, in episodes that
   restart there after :data:`STUCK_STEPS` steps without a good step (the five-legged plant has
   trap states in which a learner learns nothing; from the plant's own start state the paper
   learner did not converge for legs 2 and 3 in 6 seeds of 3000 steps).  Then *adaptation*: from
   the states in which the policy, walking at that speed on six legs, infers the failure (R2),
   the frozen network must walk :data:`CHECK_STEPS` steps with no fall and ``dx = v_d`` from the
   :data:`SETTLE`-th step on; where it does not, learning continues in episodes from that state
   (:func:`continue_training`), for :data:`ROUNDS` rounds.  Seeds are tried from ``seed`` on; the
   one whose network fails the fewest checks is kept.
3. Legs 6, 5, 4 get the mirror images (left and right swapped, leg i <-> 7 - i), an exact
   symmetry of the plant.
4. *Which network serves a failed leg* is decided by trial (:func:`choose_failure_network`): the
   network of steps 2-3 and the six-legged networks of the failure speed up to 0.21 above it
   each serve the leg while the robot, walking at the failure speed, loses it at 12 successive
   instants of its gait; fewest falls, then most good steps, wins.  The scenarios
   ``leg-failure-<L>`` use the same speed and fail the leg at one such instant (step 101).

5. *Turning networks* (:mod:`gait_controller.training.bankbuild_turn`): one six-legged network per cell of
   a (v_d, κ) grid, κ in ±0.25, ±0.5, ±1 (the negative ones mirror images), cached on their own
   under ``<cache_dir>/turn/``; and the table of how fast each failed leg can turn
   (:mod:`gait_controller.policy.turn_limits`) as the bank's ``turn_limits``.  The straight networks
   above are untouched by them.

Tried and left out: the same adaptation for the six-legged networks, from the steady states of
the neighbouring speeds' gaits ("transition training").  The paper's update adds N(0, 0.01) noise
to every weight at every step, and the hundreds of thousands of continued steps it took (210 s
for the speeds 0.1..0.9, 3 rounds) damaged the gaits more than they taught the switches: the
speed-steps run fell 9 times instead of 2 with the policy of then, and not one switch check at
0.1 or 0.2 passed afterwards.

Speed: the loops of steps 2 and 4 (learning, adaptation, the detection states, the trials) run in
C (:mod:`gait_controller.training.fastbank`, on the native FMUs' twins of the plant, learner and policy),
operation for operation as the Python functions here, which stay the reference and the fallback;
the six-legged networks train on the learner's fast path (:mod:`gait_controller.training.fastpath`).  A
first build then takes seconds instead of a minute, with the same bank weight for weight.

Everything is seeded: rebuilding gives the same weights bit for bit.  The result is cached as
``<cache_dir>/bank-<key>.json``, the key hashing this config, the base bank's key and the source
of this module, the policy and the optimum search.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

from plant_models import HexapodPlant

from ..core.bank import NetworkRecord, load_bank, save_bank
from .bankbuild import MIRROR, BankConfig, build_bank, fastpath_needs_compiling, mirror_network, progress_bar, source_key
from .bankbuild_turn import TurnConfig, build_turning
from ..core.learner import GaitLearner, LearnerParams
from ..core.modes import params_for
from ..core.network import NUM_LEGS, RBFNetwork
from ..policy.gait_policy import GaitPolicy
from ..core.reward import reward
from ..core.rng import SeededRandom
from .loop import CONVERGENCE_WINDOW, good_step

FAILURE_LEGS = (1, 2, 3)  # 6, 5, 4 by mirror symmetry
SETTLE = 3  # dx = v_d from the SETTLE-th step after a switch on
CHECK_STEPS = 40
STUCK_STEPS = 40
EPISODE_BUDGET = 1500
ROUNDS = 3
FAILURE_SEEDS = 8
FAILURE_BUDGET = 6000
STEADY_STEPS = 150  # steps walked on six legs before the failure, to reach the steady gait
DETECT_PHASES = 12  # failure instants tried per speed when collecting failure start states
DETECT_LIMIT = 25  # steps after the failure within which the policy must infer it
SCORE_STEPS = 100  # steps counted per failure instant when choosing the network that serves a leg
SCORE_LEAD = 50  # steps after the failure before they count

_FINGERPRINT_FILES = (
    "gait_controller/training/bankbuild_adapt.py",
    "gait_controller/policy/gait_policy.py",
    "gait_controller/policy/optimal.py",
    "gait_controller/policy/turn_limits.py",
)


class AdaptBuildError(RuntimeError):
    """The adaptive bank could not be built (a failure speed with no walkable gait...)."""


@dataclass(frozen=True)
class AdaptConfig:
    """Everything that fixes an adaptive bank."""

    base: BankConfig = field(default_factory=BankConfig)
    failure_legs: tuple[int, ...] = FAILURE_LEGS
    seed: int = 0
    rounds: int = ROUNDS
    failure_seeds: int = FAILURE_SEEDS
    policy: str = "lookahead"  # what the controller plays the bank with (gait_controller.policy.gait_policy)
    turning: TurnConfig | None = field(default_factory=TurnConfig)  # None: a straight bank

    def to_dict(self) -> dict:
        d = asdict(self)
        d["base"] = self.base.to_dict()
        d["turning"] = None if self.turning is None else self.turning.to_dict()
        d["failure_legs"] = list(self.failure_legs)
        return d

    def key(self) -> str:
        head = self.base.key() + (self.turning.key() if self.turning is not None else "")
        return source_key(head.encode() + json.dumps(self.to_dict(), sort_keys=True).encode(), _FINGERPRINT_FILES)


# -- small tools ------------------------------------------------------------------------------------


def mirror_state(state: dict) -> dict:
    s = dict(state)
    for k in ("leglim", "stance", "leg_ok"):
        s[k] = [state[k][MIRROR[j]] for j in range(NUM_LEGS)]
    return s


def _plant(state: dict | None, leg_ok: tuple[bool, ...]) -> HexapodPlant:
    p = HexapodPlant()
    if state is not None:
        p.restore_state(state)
    p.leg_ok = list(leg_ok)
    return p


def _key(state: dict) -> tuple:
    return tuple(state["leglim"]) + tuple(state["stance"])


def check_switch(net: RBFNetwork, state: dict, v_d: float, leg_ok: tuple[bool, ...], steps: int = CHECK_STEPS) -> tuple[bool, int]:
    """Play the frozen network from ``state`` at v_d: (passes, falls).

    Passes: no fall in ``steps`` steps and every step from the SETTLE-th on is good.
    """
    p = _plant(state, leg_ok)
    falls, ok = 0, True
    for n in range(1, steps + 1):
        res = p.step(net.output(p.leglim), v_d)
        falls += res.fell
        if res.fell or (n >= SETTLE and not good_step(res.stable, res.dx, v_d)):
            ok = False
    return ok and falls == 0, falls


def continue_training(net: RBFNetwork, params: LearnerParams, rng: SeededRandom, state: dict, v_d: float,
                      leg_ok: tuple[bool, ...], budget: int = EPISODE_BUDGET) -> tuple[RBFNetwork, bool, int]:
    """Paper RL (Eq. 10-13) on a copy of ``net`` in episodes from ``state``: (network, passed, steps).

    An episode is the switch check of :func:`check_switch` played by the learning network: it ends
    at the first fall, or the first step from the SETTLE-th on that is not good, having credited
    that step's reward; the next episode starts again at ``state``.  Training stops when an episode
    walks all CHECK_STEPS steps, or after ``budget`` steps in all.
    """
    learner = GaitLearner(params, rng, network=net.copy())
    used = 0
    while used < budget:
        p = _plant(state, leg_ok)
        for n in range(1, CHECK_STEPS + 1):
            stance = learner.decide(p.leglim)
            res = p.step(stance, v_d)
            learner.reinforce(reward(res.stable, res.dx, v_d, stance))
            used += 1
            if res.fell or (n >= SETTLE and not good_step(res.stable, res.dx, v_d)):
                break
        else:
            return learner.network, True, used
    return learner.network, False, used


def detection_states(policy: GaitPolicy, v_d: float, leg: int, phases: int = DETECT_PHASES) -> list[dict]:
    """States in which the policy, walking at v_d on six legs, has just inferred that ``leg`` failed.

    The leg fails at ``phases`` (DETECT_PHASES) successive steps of the steady gait; the plant
    state at the first step the policy believes the failure is kept (with ``leg_ok`` of the failure).
    """
    out: dict[tuple, dict] = {}
    for phase in range(phases):
        policy.reset()
        p = _plant(None, (True,) * NUM_LEGS)
        stable, dx = True, 0.0
        fail_at = STEADY_STEPS - phases + phase
        for n in range(fail_at + DETECT_LIMIT):
            if n == fail_at:
                p.leg_ok[leg - 1] = False
            d = policy.decide(v_d, p.leglim, stable, dx)
            if n > fail_at and policy.failed_leg == leg:
                st = p.get_state()
                out.setdefault(_key(st), st)
                break
            res = p.step(d.stance, v_d)
            stable, dx = res.stable, res.dx
    return list(out.values())


def adapt_network(net: RBFNetwork, params: LearnerParams, rng: SeededRandom, cases: list[tuple[dict, float]],
                  leg_ok: tuple[bool, ...], rounds: int, budget: int = EPISODE_BUDGET) -> tuple[RBFNetwork, dict]:
    """Transition training: continue learning until every (start state, v_d) case passes check_switch.

    ``budget``: training steps per failing case and round (continue_training's)."""
    report = {"cases": len(cases), "rounds": 0, "training_steps": 0, "failing": None}
    for r in range(rounds):
        failing = [(s, v) for s, v in cases if not check_switch(net, s, v, leg_ok)[0]]
        report["failing"] = len(failing)
        if not failing:
            break
        report["rounds"] = r + 1
        for s, v in failing:
            net, _conv, steps = continue_training(net, params, rng, s, v, leg_ok, budget)
            report["training_steps"] += steps
    else:
        report["failing"] = sum(1 for s, v in cases if not check_switch(net, s, v, leg_ok)[0])
    return net, report


# -- the build ---------------------------------------------------------------------------------------


def _say(progress: bool, line: str) -> None:
    """One line on stderr before a stage's progress bar: what runs and why."""
    if progress:
        print(f"hexgait: {line}", file=sys.stderr, flush=True)


def _fastbank_differs(healthy, params: LearnerParams) -> str | None:
    """None when a short case of every loop of :mod:`.fastbank` agrees with the Python here bit for bit."""
    from . import fastbank as fb

    leg, v = 2, 0.5
    leg_ok = tuple(j != leg - 1 for j in range(NUM_LEGS))
    p = HexapodPlant()
    p.leg_ok = list(leg_ok)
    start = p.get_state()
    py = learn_failure_gait(v, leg, start, params, 0, budget=300)
    c = fb.learn_failure_gait(v, leg_ok, start, params, 0, 300, CONVERGENCE_WINDOW, STUCK_STEPS)
    if (py[0].centres, py[0].weights, py[1:]) != (c[0].centres, c[0].weights, c[1:]):
        return "learn_failure_gait differs"
    det_py = detection_states(GaitPolicy(healthy, "adaptive"), v, leg, phases=2)
    det_c = fb.detection_states(healthy, v, leg, 2, STEADY_STEPS, DETECT_LIMIT)
    if det_py != det_c:
        return "detection_states differs"
    cases = [(start, v)] + [(s, v) for s in det_py]
    a_py = adapt_network(py[0], params, SeededRandom(0), cases, leg_ok, 2, budget=120)
    a_c = fb.adapt_network(py[0], params, 0, cases, leg_ok, 2, CHECK_STEPS, SETTLE, 120)
    if (a_py[0].centres, a_py[0].weights, a_py[1]) != (a_c[0].centres, a_c[0].weights, a_c[1]):
        return "adapt_network differs"
    for net in (a_py[0], healthy[-1].network):
        if check_switch(net, start, v, leg_ok) != fb.check_switch(net, start, v, leg_ok, CHECK_STEPS, SETTLE):
            return "check_switch differs"
    cand = healthy + [NetworkRecord(a_py[0], v, 0, 0, True, params, None, leg)]
    if failure_score(healthy, a_py[0], v, leg, phases=1) != fb.failure_score(cand, v, leg, 1, STEADY_STEPS, 50, SCORE_STEPS):
        return "failure_score differs"
    return None


def _kernel(healthy: list[NetworkRecord], params: LearnerParams):
    """:mod:`gait_controller.training.fastbank` when its C loops may run for params (verified once), else None."""
    from . import fastbank

    return fastbank if fastbank.verified(healthy, params, compare=_fastbank_differs) else None


def learn_failure_gait(v_d: float, leg: int, start: dict, params: LearnerParams, seed: int,
                       budget: int = FAILURE_BUDGET) -> tuple[RBFNetwork, bool, int]:
    """Paper RL from two random rules with leg ``leg`` failed, in episodes from ``start``.

    An episode restarts at ``start`` after STUCK_STEPS steps without a good step: with a leg out
    the plant has trap states (a lone rear leg at zero travel can never be lifted), and a learner
    caught in one learns nothing.  Converged: CONVERGENCE_WINDOW good steps in a row.
    """
    leg_ok = tuple(j != leg - 1 for j in range(NUM_LEGS))
    learner = GaitLearner(params, SeededRandom(seed))
    p = _plant(start, leg_ok)
    run = idle = 0
    for n in range(1, budget + 1):
        stance = learner.decide(p.leglim)
        res = p.step(stance, v_d)
        learner.reinforce(reward(res.stable, res.dx, v_d, stance))
        good = good_step(res.stable, res.dx, v_d)
        run, idle = (run + 1, 0) if good else (0, idle + 1)
        if run >= CONVERGENCE_WINDOW:
            return learner.network, True, n
        if idle >= STUCK_STEPS:
            p, idle = _plant(start, leg_ok), 0
    return learner.network, False, budget


def train_failure_network(leg: int, healthy: list[NetworkRecord], params: LearnerParams, config: "AdaptConfig",
                          fast=None) -> NetworkRecord:
    """Step 2 for one leg: the first seed whose network, after adaptation, passes the most cases.

    ``fast``: :mod:`gait_controller.training.fastbank` to run the loops in C (the same network bit for bit;
    a C run that cannot finish, e.g. more rules than the C learner holds, falls back to Python).
    """
    from .fastbank import FastBankError
    from ..policy.optimal import best_walkable_speed

    best = best_walkable_speed(leg)
    if best is None:
        raise AdaptBuildError(f"no speed is walkable with leg {leg} failed")
    v = best.v_d
    leg_ok = tuple(j != leg - 1 for j in range(NUM_LEGS))
    opt = HexapodPlant()
    opt.set_state(list(best.start_leglim), list(best.start_stance))
    opt.leg_ok = list(leg_ok)
    start = opt.get_state()
    starts = {_key(start): start}
    detected = None
    if fast is not None:
        try:
            detected = fast.detection_states(healthy, v, leg, DETECT_PHASES, STEADY_STEPS, DETECT_LIMIT)
        except FastBankError:
            detected = None
    if detected is None:
        detected = detection_states(GaitPolicy(healthy, "adaptive"), v, leg)
    for st in detected:
        starts.setdefault(_key(st), st)
    cases = [(st, v) for st in starts.values()]
    chosen = None
    tried = []
    for seed in range(config.seed, config.seed + config.failure_seeds):
        learnt = adapted = None
        if fast is not None:
            try:
                learnt = fast.learn_failure_gait(v, leg_ok, start, params, seed, FAILURE_BUDGET, CONVERGENCE_WINDOW, STUCK_STEPS)
                if learnt[1]:
                    adapted = fast.adapt_network(learnt[0], params, seed, cases, leg_ok, config.rounds, CHECK_STEPS, SETTLE,
                                                 EPISODE_BUDGET)
            except FastBankError:
                learnt = adapted = None
        if learnt is None:
            learnt = learn_failure_gait(v, leg, start, params, seed)
        net, conv, steps = learnt
        if not conv:
            tried.append({"seed": seed, "converged": False, "steps": steps})
            continue
        if adapted is None:
            adapted = adapt_network(net, params, SeededRandom(seed), cases, leg_ok, config.rounds)
        net, report = adapted
        tried.append({"seed": seed, "converged": True, "steps": steps, **report})
        if chosen is None or report["failing"] < chosen[3]["failing"]:
            chosen = (net, seed, steps, report)
        if report["failing"] == 0:
            break
    if chosen is None:
        raise AdaptBuildError(f"leg {leg} failed at v_d = {v:g}: no seed of {config.seed}..{config.seed + config.failure_seeds - 1} learnt a gait")
    net, seed, steps, report = chosen
    extra = {"failure": {"best_walkable_speed": v, "optimal_legs_down": best.legs_down_mean,
                         "detection_states": len(cases) - 1, **report}, "seeds_tried": tried}
    return NetworkRecord(net, v, seed, steps, True, params, extra, leg)


def _with_candidate(healthy: list[NetworkRecord], net: RBFNetwork, v_d: float, leg: int) -> list[NetworkRecord]:
    return healthy + [NetworkRecord(net, v_d, 0, 0, True, healthy[0].params, None, leg)]


def failure_score(healthy: list[NetworkRecord], net: RBFNetwork, v_d: float, leg: int,
                  phases: int = DETECT_PHASES) -> tuple[int, int]:
    """(falls, good steps) of the adaptive policy with ``net`` serving failed ``leg``.

    The robot walks at v_d on six legs, the leg fails at each of ``phases`` (DETECT_PHASES)
    successive steps of the steady gait, and the last SCORE_STEPS of SCORE_STEPS + SCORE_LEAD
    steps after the failure count.
    """
    pol = GaitPolicy(_with_candidate(healthy, net, v_d, leg), "adaptive")
    falls = good = 0
    for phase in range(phases):
        pol.reset()
        p = _plant(None, (True,) * NUM_LEGS)
        stable, dx = True, 0.0
        fail_at = STEADY_STEPS - phases + phase
        for n in range(fail_at + SCORE_LEAD + SCORE_STEPS):
            if n == fail_at:
                p.leg_ok[leg - 1] = False
            d = pol.decide(v_d, p.leglim, stable, dx)
            res = p.step(d.stance, v_d)
            stable, dx = res.stable, res.dx
            if n >= fail_at + SCORE_LEAD:
                falls += res.fell
                good += good_step(res.stable, res.dx, v_d)
    return falls, good


def failure_candidates(trained: NetworkRecord, healthy: list[NetworkRecord]) -> list[tuple[str, RBFNetwork]]:
    """The networks tried for a failed leg (choose_failure_network), named as the bank records them."""
    v = trained.v_d
    cands = [("learnt with the leg failed", trained.network)]
    cands += [(f"six-legged network of v_d {r.v_d:g}", r.network) for r in healthy if v - 1e-9 <= r.v_d <= v + 0.21 + 1e-9]
    return cands


def choose_failure_network(leg: int, trained: NetworkRecord, healthy: list[NetworkRecord], fast=None,
                           bar=None) -> NetworkRecord:
    """Step 4: the network that serves ``leg``: fewest falls, then most good steps (failure_score).

    Candidates (:func:`failure_candidates`): the network learnt on five legs (or its mirror image)
    and the six-legged networks trained at the failure speed up to 0.21 above it (with a middle
    leg out, the six-legged 0.5 gait may keep walking on five legs).  ``fast``: score in C
    (:mod:`gait_controller.training.fastbank`, the same scores); ``bar``: advanced once per candidate.
    """
    from .fastbank import FastBankError

    v = trained.v_d
    cands = failure_candidates(trained, healthy)
    scores = {}
    for name, net in cands:
        score = None
        if fast is not None:
            try:
                score = fast.failure_score(_with_candidate(healthy, net, v, leg), v, leg, DETECT_PHASES, STEADY_STEPS,
                                           SCORE_LEAD, SCORE_STEPS)
            except FastBankError:
                score = None
        scores[name] = score if score is not None else failure_score(healthy, net, v, leg)
        if bar is not None:
            bar.update(1)
    name, net = min(cands, key=lambda c: (scores[c[0]][0], -scores[c[0]][1]))
    extra = dict(trained.extra or {}, serving=name,
                 scores={k: {"falls": f, "good_steps": g} for k, (f, g) in scores.items()},
                 score_protocol={"phases": DETECT_PHASES, "steps_counted": SCORE_STEPS})
    return NetworkRecord(net, v, trained.seed, trained.steps, True, trained.params, extra, leg)


def train_adaptive_bank(config: "AdaptConfig", cache_dir: Path, progress: bool = True) -> list[NetworkRecord]:
    """The base bank plus failure networks and turning networks (module docstring); deterministic
    for a config."""
    from . import fastbank

    params = params_for(config.base.mode)
    from .bankbuild import prebuild_fastpath

    if fastbank.needs_compiling() or fastpath_needs_compiling():
        _say(progress, "compiling the C training kernels, the learner's fast path and the failure networks' loops "
                       f"(once per installation, into {fastbank.library_path().parent})")
    # Both compilers run at once; the failure networks' one also while the six-legged networks train.
    learner_kernel, loops_kernel = prebuild_fastpath(), fastbank.prebuild()
    if learner_kernel is not None:
        learner_kernel.join()
    healthy = sorted(build_bank(config.base, cache_dir / "base", progress=progress).records, key=lambda r: r.v_d)
    if loops_kernel is not None:
        loops_kernel.join()
    fast = _kernel(healthy, params)
    how = "in C (gait_controller/training/fastbank.py)" if fast is not None else "in Python"
    legs = config.failure_legs
    _say(progress, f"failure networks: for legs {', '.join(map(str, legs))} a gait learnt on five legs, adapted to the "
                   f"states where the policy notices the failure ({how}); legs {', '.join(str(7 - l) for l in legs)} "
                   "get their mirror images")
    bar = progress_bar(len(legs), "failure networks", progress, "leg")
    trained: list[tuple[NetworkRecord, NetworkRecord]] = []
    try:
        for leg in legs:
            rec = train_failure_network(leg, healthy, params, config, fast)
            m = 7 - leg
            twin = NetworkRecord(mirror_network(rec.network), rec.v_d, rec.seed, rec.steps, True, params,
                                 dict(rec.extra, mirror_of=leg), m)
            trained.append((rec, twin))
            if bar is not None:
                bar.set_postfix_str(f"legs {leg}/{m} at {rec.v_d:g}, seed {rec.seed}")
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    total = sum(len(failure_candidates(r, healthy)) for pair in trained for r in pair)
    _say(progress, f"choosing which network serves each failed leg: {total} trials, the leg lost at "
                   f"{DETECT_PHASES} instants of the gait each ({how})")
    bar = progress_bar(total, "failed-leg trials", progress, "trial")
    failures: list[NetworkRecord] = []
    try:
        for rec, twin in trained:
            failures += [choose_failure_network(rec.failed_leg, rec, healthy, fast, bar),
                         choose_failure_network(twin.failed_leg, twin, healthy, fast, bar)]
    finally:
        if bar is not None:
            bar.close()
    if config.turning is None:
        return healthy + failures
    turning, _missing, _reused = build_turning(config.turning, cache_dir / "turn", progress=progress)
    return healthy + failures + turning


@dataclass
class AdaptBuild:
    path: Path
    records: list[NetworkRecord]
    reused: bool

    @property
    def replaced_seeds(self) -> dict[float, list[int]]:
        """Six-legged speeds whose first seeds failed (as :class:`gait_controller.training.bankbuild.BankBuild`)."""
        return {r.v_d: list((r.extra or {}).get("failed_seeds", [])) for r in self.records
                if r.failed_leg is None and (r.extra or {}).get("failed_seeds")}


def build_adaptive_bank(config: AdaptConfig | None = None, cache_dir: str | Path = "build/cache", force: bool = False,
                        progress: bool = True) -> AdaptBuild:
    """The adaptive bank for config: from the cache if present (and not forced), else trained and cached."""
    config = config or AdaptConfig()
    cache_dir = Path(cache_dir)
    path = cache_dir / f"bank-{config.key()}.json"
    if path.is_file() and not force:
        return AdaptBuild(path, load_bank(path), True)
    records = train_adaptive_bank(config, cache_dir, progress)
    limits = None
    if config.turning is not None:
        from ..policy.turn_limits import turn_limits

        limits = turn_limits([leg for leg in range(1, 7) if any(r.failed_leg == leg for r in records)])
    tmp = path.with_suffix(".json.partial")
    save_bank(records, tmp, build={"config": config.to_dict(), "key": config.key(), "mode": config.base.mode,
                                   "builder": "bankbuild_adapt"}, policy=config.policy, turn_limits=limits)
    tmp.replace(path)
    return AdaptBuild(path, load_bank(path), False)
