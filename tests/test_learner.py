"""The RBF network (Eq. 7-10), the reward (Eq. 13), the update (Eq. 11-12) and training (section 4)."""

import json
import math
import random

import numpy as np
import pytest

from gait_controller.core.bank import BankError, NetworkRecord, load_network, save_network
from gait_controller.core.learner import PAPER, GaitLearner, LearnerError
from gait_controller.core.network import RBFNetwork, largest_singular_value
from gait_controller.core.reward import reward
from gait_controller.core.rng import RecordingSource, ReplaySource, SeededRandom
from gait_controller.training.loop import train


# -- Eq. 10 ---------------------------------------------------------------------------------
def test_activation_is_one_minus_mean_abs_distance_and_floored_at_0_78():
    net = RBFNetwork([[0.5] * 6, [0.0] * 6], [[1.0] * 6, [-1.0] * 6])
    x = [0.5, 0.5, 0.5, 0.5, 0.5, 0.2]
    raw = net.raw_activations(x)
    assert raw == pytest.approx([1 - 0.3 / 6, 1 - (2.5 + 0.2) / 6])
    assert net.activations(x) == [pytest.approx(0.95), 0.0]
    one = RBFNetwork([[0.0] * 6], [[1.0] * 6])
    assert one.activations([0.0, 0.0, 0.0, 0.0, 0.0, 1.31])[0] == pytest.approx(1 - 1.31 / 6)  # 0.7817 kept
    assert one.activations([0.0, 0.0, 0.0, 0.0, 0.0, 1.33])[0] == 0.0  # 0.7783 ignored


def test_output_is_power_stroke_where_weighted_sum_is_positive():
    net = RBFNetwork([[0.5] * 6], [[0.3, -0.3, 0.0, 1.0, -1.0, 1e-12]])
    assert net.output([0.5] * 6) == (True, False, False, True, False, True)


# -- rule growth (section 4) ----------------------------------------------------------------
def test_new_rule_activation_close_to_one_and_output_unchanged():
    rng = SeededRandom(3)
    learner = GaitLearner(PAPER, rng)
    far = [0.0, 1.0, 0.0, 1.0, 0.0, 1.0]
    before_rules = learner.network.rule_count
    before_sums = learner.network.leg_sums(learner.network.activations(far))
    assert max(learner.network.raw_activations(far)) < 0.8
    stance = learner.decide(far)
    net = learner.network
    assert net.rule_count == before_rules + 1
    a_new = net.raw_activations(far)[-1]
    assert a_new > 0.9  # sd 0.05 per component: mean |noise| 0.04 -> a ~ 0.96
    after_sums = net.leg_sums(net.activations(far))
    assert after_sums == before_sums  # the weighted sums, not only their signs, are unchanged
    assert stance == tuple(s > 0 for s in before_sums)


def test_no_rule_added_when_an_existing_rule_covers_the_input():
    net = RBFNetwork([[0.5] * 6, [0.1] * 6], [[0.5] * 6, [-0.5] * 6])
    learner = GaitLearner(PAPER, ReplaySource([0.0] * 6), network=net)
    learner.decide([0.69] * 6)  # activation 1 - 6 * 0.19 / 6 = 0.81 for rule 1: covered
    assert learner.network.rule_count == 2
    learner.decide([0.71] * 6)  # 0.79 < 0.8: a new rule, centred on x (the replayed jitter is 0)
    assert learner.network.rule_count == 3 and learner.network.centres[-1] == [0.71] * 6


# -- Eq. 13 ---------------------------------------------------------------------------------
def test_reward_unstable_with_a_side_without_legs_is_minus_3_5_plus_legs():
    left_only = (True, True, True, False, False, False)
    assert reward(False, 0.0, 0.9, left_only) == pytest.approx(-3.5 + 3 * 0.35)
    assert reward(False, 0.0, 0.9, (False,) * 6) == pytest.approx(-3.5)


def test_reward_unstable_with_legs_on_both_sides_is_minus_2_5_plus_legs():
    assert reward(False, 0.0, 0.5, (True, False, False, False, False, True)) == pytest.approx(-2.5 + 0.7)


def test_reward_stable_without_furthering_is_minus_2_5():
    assert reward(True, 0.0, 0.5, (True,) * 6) == pytest.approx(-2.5 + 6 * 0.35)


def test_reward_gaussian_peaks_at_the_desired_furthering():
    tri = (True, False, True, False, True, False)
    assert reward(True, 0.9, 0.9, tri) == pytest.approx(3.0 + 1.05)
    off = reward(True, 0.8, 0.9, tri)
    assert off == pytest.approx(5.5 * math.exp(-(0.1**2) / (2 * 0.05**2)) - 2.5 + 1.05)
    assert reward(True, 0.1, 0.9, tri) == pytest.approx(-2.5 + 1.05, abs=1e-6)


# -- Eq. 11-12 ------------------------------------------------------------------------------
def test_update_follows_eq_11_with_gamma_from_the_largest_singular_value():
    w = [[0.2, -0.4, 0.1, 0.0, 0.5, -0.9], [0.3, 0.3, -0.3, 0.6, -0.6, 0.05]]
    c = [[0.5] * 6, [0.4] * 6]
    x = [0.5, 0.5, 0.5, 0.5, 0.5, 0.45]
    net = RBFNetwork(c, w)
    noise = [0.001 * k for k in range(12)]
    learner = GaitLearner(PAPER, ReplaySource(noise), network=net.copy())
    stance = learner.decide(x)
    acts = net.activations(x)
    r = 2.0
    learner.reinforce(r)
    gamma = 0.01 * np.linalg.norm(np.array(w), 2)
    for i in range(2):
        for j in range(6):
            sign = 1.0 if stance[j] else -1.0
            expect = min(max(w[i][j] + gamma * r * sign * acts[i] + noise[6 * i + j], -1.0), 1.0)
            assert learner.network.weights[i][j] == pytest.approx(expect, abs=1e-15)


def test_weights_stay_in_minus_one_to_one():
    """Eq. 12 (clip to [-1, 1]) over whole training runs, at every speed."""
    clipped = 0
    for v_d in (0.9, 0.4, 0.1):
        res = train(v_d, 5, max_steps=600)
        flat = [v for row in res.network.weights for v in row]
        assert max(flat) <= 1.0 and min(flat) >= -1.0
        clipped += sum(1 for v in flat if abs(v) == 1.0)
    assert clipped > 0  # the clip is really exercised, not only never needed


def test_largest_singular_value_matches_numpy():
    rng = random.Random(11)
    for n in (1, 2, 6, 17, 60):
        m = [[rng.uniform(-1, 1) for _ in range(6)] for _ in range(n)]
        assert largest_singular_value(m) == pytest.approx(np.linalg.norm(np.array(m), 2), rel=1e-13)
    assert largest_singular_value([[0.0] * 6]) == 0.0


def test_reinforce_without_decision_and_bad_input_are_refused():
    learner = GaitLearner(PAPER, SeededRandom(0))
    with pytest.raises(LearnerError, match="without a decision"):
        learner.reinforce(1.0)
    with pytest.raises(LearnerError, match="leglim_3"):
        learner.decide([0.5, 0.5, float("nan"), 0.5, 0.5, 0.5])
    with pytest.raises(LearnerError, match="six"):
        learner.decide([0.5] * 5)


# -- training (section 4) -------------------------------------------------------------------
def test_same_seed_same_run_and_different_seed_different_run():
    a, b, c = train(0.9, 4, max_steps=400), train(0.9, 4, max_steps=400), train(0.9, 5, max_steps=400)
    assert a.history == b.history and a.network.weights == b.network.weights
    assert a.history != c.history


def test_converged_run_ends_with_50_steps_at_the_desired_speed():
    for seed in range(10):
        res = train(0.9, seed)
        if res.converged:
            break
    assert res.converged, "none of seeds 0-9 converged at 0.9"
    tail = res.last(50)
    assert all(r.stable and abs(r.dx - 0.9) <= 1e-9 for r in tail)
    assert not (res.history[-51].stable and abs(res.history[-51].dx - 0.9) <= 1e-9) or res.steps == 50
    assert res.legs_down_mean() == 3.0  # at 0.9 the only gait is the tripod


def test_training_state_roundtrip_continues_identically():
    """get_state/set_state (used by the FMU) captures the network, the RNG and the pending decision."""
    from plant_models import HexapodPlant

    def run(learner, plant, n):
        out = []
        for _ in range(n):
            p = learner.decide(plant.leglim)
            res = plant.step(p, 0.4)
            learner.reinforce(reward(res.stable, res.dx, 0.4, p))
            out.append(p)
        return out

    la, pa = GaitLearner(PAPER, SeededRandom(9)), HexapodPlant()
    run(la, pa, 120)
    state = json.loads(json.dumps(la.get_state()))
    plant_state = pa.get_state()
    first = run(la, pa, 120)
    lb, pb = GaitLearner(PAPER, SeededRandom(0)), HexapodPlant()
    lb.set_state(state)
    pb.restore_state(plant_state)
    assert run(lb, pb, 120) == first


def test_replayed_draws_give_the_same_run():
    rec = RecordingSource(SeededRandom(2))
    a = train(0.4, 2, rng=rec, max_steps=300)
    b = train(0.4, 2, rng=ReplaySource(rec.draws), max_steps=300)
    assert a.history == b.history


# -- network JSON ---------------------------------------------------------------------------
def test_network_json_roundtrip_is_exact(tmp_path):
    res = train(0.9, 1, max_steps=300)
    rec = NetworkRecord(res.network, res.v_d, res.seed, res.steps, res.converged, PAPER)
    path = save_network(rec, tmp_path / "n.json")
    back = load_network(path)
    assert back.network.centres == res.network.centres and back.network.weights == res.network.weights
    assert (back.v_d, back.seed, back.steps, back.converged, back.params) == (0.9, 1, res.steps, res.converged, PAPER)
    d = json.loads(path.read_text())
    for key in ("centres", "weights", "v_d", "seed", "steps", "converged", "mode", "format_version"):
        assert key in d


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.update(format="other"), "format"),
        (lambda d: d.update(format_version=99), "format_version"),
        (lambda d: d.pop("weights"), "weights"),
        (lambda d: d["weights"][0].append(0.1), "7 values"),
        (lambda d: d.update(v_d=2.0), "v_d"),
    ],
)
def test_broken_network_files_are_refused_with_a_reason(tmp_path, mutate, message):
    res = train(0.9, 1, max_steps=60)
    path = save_network(NetworkRecord(res.network, 0.9, 1, res.steps, res.converged, PAPER), tmp_path / "n.json")
    d = json.loads(path.read_text())
    mutate(d)
    path.write_text(json.dumps(d))
    with pytest.raises(BankError, match=message):
        load_network(path)


def test_non_json_and_missing_files_are_refused(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(BankError, match="not valid JSON"):
        load_network(bad)
    with pytest.raises(BankError, match="not found"):
        load_network(tmp_path / "missing.json")
