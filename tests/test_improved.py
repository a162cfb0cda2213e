"""Improved learner mode (gait_controller.core.improved) and the guarantee that paper mode is unchanged."""

from __future__ import annotations

import hashlib
import json
from dataclasses import fields, replace

import pytest

from hexgait.cli import main
from gait_controller.core.improved import IMPROVED
from gait_controller.core.learner import PAPER, GaitLearner, LearnerError, LearnerParams
from gait_controller.core.modes import params_for
from gait_controller.policy.optimal import optimal_gait
from gait_controller.core.reward import reward
from gait_controller.core.rng import SeededRandom
from gait_controller.training.loop import train

# sha256 of a run's full history + final network, computed with the foundation commit 87c5b54
# (before any improved-mode code existed), so paper mode must reproduce them bit for bit.
PAPER_DIGESTS = {
    (0.4, 3, 3000): "20e44a938e941b6ab272dcdb5c8ad7b40e79e14055ceec7074a7fe7eed09f9c6",
    (0.1, 2, 300): "f1a09f5f40075279c4189e3d777db0bfcc1ad18c8d928e33424f6204000ed76b",
    (0.9, 0, 300): "d53be2fffdf756263855eff79f0fd712e1a9ffaa10cc94f4a2603e76bb056060",
}
NEW_FIELDS = {
    "reward", "stance_bonus", "fall_blame_down", "limiter_penalty", "short_step_penalty", "fall_blame_share",
    "gamma_fixed", "new_rule_weight", "converge_legs_fraction", "winner_take_all",
    "quantise_input", "input_speed",
}


def run_digest(v_d: float, seed: int, steps: int, params: LearnerParams = PAPER) -> str:
    r = train(v_d, seed, params, max_steps=steps)
    h = [[list(x.x), list(x.stance), x.stable, x.dx, x.reward, x.rules] for x in r.history]
    blob = json.dumps({"h": h, "c": r.network.centres, "w": r.network.weights, "conv": r.converged, "steps": r.steps})
    return hashlib.sha256(blob.encode()).hexdigest()


@pytest.mark.parametrize("key", sorted(PAPER_DIGESTS))
def test_paper_mode_is_bit_for_bit_the_foundation_code(key):
    """Paper section 4 as the foundation implemented it: same draws, same decisions, same weights."""
    assert run_digest(*key) == PAPER_DIGESTS[key]


def test_new_fields_at_paper_values_change_nothing():
    explicit = {f.name: getattr(PAPER, f.name) for f in fields(LearnerParams) if f.name in NEW_FIELDS}
    assert set(explicit) == NEW_FIELDS  # the test knows every added field
    spelled_out = LearnerParams(**explicit)
    assert spelled_out == PAPER and params_for("paper") is PAPER and PAPER.for_speed(0.4) is PAPER
    assert run_digest(0.9, 0, 300, spelled_out) == PAPER_DIGESTS[(0.9, 0, 300)]


def test_paper_outcome_reward_and_act_are_the_paper_ones():
    """outcome_reward is Eq. 13 and act is network.output (Eq. 10) for paper parameters."""
    learner = GaitLearner(PAPER, SeededRandom(4))
    for x in ([0.5] * 6, [1, 0.1, 1, 0.1, 1, 0.1], [0.3, 0.9, 0.2, 0.7, 0.0, 1.0]):
        assert learner.act(x) == learner.network.output(x)
        stance = learner.decide(x)
        assert learner.outcome_reward(True, 0.35, 0.4) == reward(True, 0.35, 0.4, stance)
        learner.reinforce(learner.outcome_reward(True, 0.35, 0.4))


SPEEDS = [0.9, 0.6, 0.4, 0.25, 0.1, 0.05]


@pytest.mark.parametrize("v_d", SPEEDS)
def test_improved_converges_to_the_optimum(v_d):
    """Issue 5 goals on a handful of seeds: converged within 3000 steps, >= 98 % of the exact optimum."""
    best = optimal_gait(v_d).legs_down_mean
    for seed in range(6):
        r = train(v_d, seed, params_for("improved"))
        assert r.converged, (v_d, seed, r.steps)
        assert r.legs_down_mean() >= 0.98 * best - 1e-12
        assert all(h.stable and abs(h.dx - v_d) <= 1e-9 for h in r.last(50))


def test_improved_is_faster_than_the_paper_reported_runs_at_low_speed():
    """Medians over 20 seeds against the paper's single runs at 0.4 and 0.1 (450 and 162 steps)."""
    import statistics

    for v_d, paper_steps in ((0.4, 450), (0.1, 162)):
        steps = [train(v_d, s, IMPROVED).steps for s in range(20)]
        assert statistics.median(steps) <= paper_steps


def test_improved_state_is_json_and_resumes_exactly():
    """FMU get/set state (DESIGN 6): plain JSON, and a restored learner continues the same run."""
    a = GaitLearner(IMPROVED.for_speed(0.4), SeededRandom(7))
    b_rng = SeededRandom(0)
    xs = [[0.5] * 6, [0.1] * 6, [1, 0.1, 1, 0.1, 1, 0.1], [0.6, 1, 0.2, 1, 0.6, 0.2]]
    a.decide(xs[0])
    a.reinforce(a.outcome_reward(True, 0.4, 0.4))
    a.decide(xs[1])  # leave a decision pending
    state = json.loads(json.dumps(a.get_state()))
    b = GaitLearner(IMPROVED, b_rng)
    b.set_state(state)
    for x in xs[2:] * 3:
        ra, rb = a.outcome_reward(False, 0.0, 0.4), b.outcome_reward(False, 0.0, 0.4)
        assert ra == rb
        a.reinforce(ra)
        b.reinforce(rb)
        assert a.decide(x) == b.decide(x)
    assert a.get_state() == b.get_state()


def per_leg(x, stance, stable, dx, v_d=0.4, **kw):
    learner = GaitLearner(replace(IMPROVED.for_speed(v_d), **kw), SeededRandom(1))
    learner.decide(x)
    learner._pending = (learner._pending[0], tuple(stance))  # force the pattern under test
    return learner.outcome_reward(stable, dx, v_d)


def test_per_leg_credit_blames_the_lim_l_limiter():
    """Eq. 4: dx = lim_l set by leg 1 (travel 0.2 < v_d 0.4): only leg 1 is blamed."""
    x = [0.2, 1.0, 0.6, 0.6, 1.0, 0.6]
    r = per_leg(x, [1, 1, 1, 1, 1, 1], True, 0.2, stance_bonus=0.0)
    assert r == [IMPROVED.limiter_penalty, 0.0, 0.0, 0.0, 0.0, 0.0]


def test_per_leg_credit_in_a_fall_blames_lifted_legs_that_could_have_helped():
    x = [0.2, 1.0, 0.6, 0.6, 1.0, 0.6]
    r = per_leg(x, [0, 0, 1, 0, 1, 0], False, 0.0, stance_bonus=0.0)
    # legs 2, 4 and 6 were lifted with travel for the step; leg 1 had to lift; 3 and 5 were down
    assert r[1] < 0 and r[3] < 0 and r[5] < 0 and r[0] == 0.0 and r[2] == 0.0 and r[4] == 0.0


def test_per_leg_credit_stance_bonus_and_good_step():
    """Eq. 13's main term for every leg of a good step, plus the bonus for legs kept down with travel."""
    x = [0.2, 1.0, 0.6, 0.6, 1.0, 0.6]
    r = per_leg(x, [0, 1, 1, 1, 1, 1], True, 0.4)
    assert r[0] == pytest.approx(3.0) and r[1] == pytest.approx(3.0 + IMPROVED.stance_bonus)
    r = per_leg(x, [0, 0, 1, 1, 1, 1], True, 0.4)
    assert r[1] == pytest.approx(3.0 - IMPROVED.stance_bonus)  # lifted with full travel: early lift


def test_bad_per_leg_reward_is_refused():
    learner = GaitLearner(IMPROVED.for_speed(0.4), SeededRandom(1))
    learner.decide([0.5] * 6)
    with pytest.raises(LearnerError, match="six values"):
        learner.reinforce([1.0, 2.0])
    with pytest.raises(LearnerError, match="finite"):
        learner.reinforce([float("nan")] * 6)


def test_act_does_not_learn():
    r = train(0.4, 0, IMPROVED)
    learner = GaitLearner(r.params, SeededRandom(0), r.network)
    before = learner.get_state()
    pats = [learner.act(h.x) for h in r.last(50)]
    assert pats == [h.stance for h in r.last(50)]  # the converged gait, replayed from the network
    assert learner.get_state() == before


def test_reproduce_cli_improved_json(capsys):
    assert main(["reproduce", "--mode", "improved", "--vd", "0.5,0.2", "--seeds", "3", "--workers", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["mode"] == "improved" and [s["converged"] for s in out["speeds"]] == [3, 3]


def test_act_needs_a_speed_for_quantised_input():
    r = train(0.4, 1, IMPROVED)
    bare = GaitLearner(IMPROVED, SeededRandom(0), r.network)  # mode params: no input_speed stored
    with pytest.raises(LearnerError, match="speed"):
        bare.act([0.5] * 6)
    assert [bare.act(h.x, 0.4) for h in r.last(10)] == [h.stance for h in r.last(10)]


def test_leg_level_new_rule_learns_from_rules_with_the_same_leg_travel():
    """A new rule's weight for leg j = mean weight of leg j over rules that see leg j at the same level."""
    from gait_controller.core.network import RBFNetwork

    params = IMPROVED.for_speed(0.5)  # k = 2: levels 0, 0.5, 1
    net = RBFNetwork([[0.0, 1.0, 0.5, 0.5, 1.0, 0.0], [0.0, 0.5, 0.5, 1.0, 1.0, 1.0]],
                     [[-0.4, 0.2, 0.6, 0.1, 0.3, -0.2], [-0.2, 0.9, 0.4, 0.7, 0.5, 0.8]])
    learner = GaitLearner(params, SeededRandom(0), net)
    learner.decide([0.2, 1.0, 0.6, 0.1, 1.0, 0.9])  # levels 0, 1, 0.5, 0, 1, 0.5: a new state
    assert net.rule_count == 3 and net.centres[2] == [0.0, 1.0, 0.5, 0.0, 1.0, 0.5]
    assert net.weights[2] == pytest.approx([-0.3, 0.2, 0.5, IMPROVED.new_rule_weight, 0.4, IMPROVED.new_rule_weight])
