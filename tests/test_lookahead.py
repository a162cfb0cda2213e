"""The lookahead policy (gait_controller/policy/lookahead.py, policy rules R7-R10): the controller's model of
the plant is the plant's own transition function, its search turns bad proposals into good steps,
R2 explains surprises as leg failures, R9 keeps a rear-leg failure recoverable, and the policy's
memory survives a JSON state round trip.

Hand-made networks (one rule active everywhere) propose commands that are known to fall, so every
good step the tests see is the look-ahead's doing.
"""

from __future__ import annotations

import json
import random

import pytest

from gait_controller.core.bank import NetworkRecord
from gait_controller.core.learner import PAPER
from gait_controller.policy.lookahead import COMMANDS, KinematicModel, Search, horizon
from gait_controller.core.network import RBFNetwork
from gait_controller.policy.gait_policy import GaitPolicy, PolicyError
from plant_models import HexapodPlant
from plant_models.hexapod import transition

TRI_A = (True, False, True, False, True, False)
ALL_UP = (False,) * 6
MODEL = KinematicModel(transition)


def constant_net(stance) -> RBFNetwork:
    return RBFNetwork([[0.5] * 6], [[1.0 if s else -1.0 for s in stance]], activation_floor=-1.0)


def rec(stance, v_d, failed_leg=None) -> NetworkRecord:
    return NetworkRecord(constant_net(stance), v_d, 0, 1, True, PAPER, None, failed_leg)


def walk(policy, plant, speeds, leg_ok=lambda k: (True,) * 6, last=(True, 0.0)):
    """Run policy and plant together; returns the plant's StepResults."""
    out = []
    for k, v in enumerate(speeds):
        plant.leg_ok = list(leg_ok(k))
        d = policy.decide(v, plant.leglim, *last)
        r = plant.step(d.stance, v)
        last = (r.stable, r.dx)
        out.append(r)
    return out


def test_the_model_is_the_plant_step_for_step_on_random_walks():
    rng = random.Random(3)
    plant = HexapodPlant()
    state = MODEL.from_inputs(plant.leglim, plant.stance)
    for _ in range(2000):
        cmd = tuple(rng.random() < 0.6 for _ in range(6))
        v = rng.choice([0.1, 0.25, 0.4, 0.9, rng.random()])
        ok = tuple(rng.random() < 0.9 for _ in range(6))
        plant.leg_ok = list(ok)
        stable, dx, state = MODEL.step(state, cmd, v, ok)
        r = plant.step(cmd, v)
        assert (stable, dx) == (r.stable, r.dx)
        assert state == (plant.leglim_units, plant.stance)


def test_policy_lookahead_needs_a_model():
    with pytest.raises(PolicyError, match="needs a model"):
        GaitPolicy([rec(TRI_A, 0.5)], "lookahead")


@pytest.mark.parametrize("proposal", [ALL_UP, TRI_A, (True, True, True, False, False, False)])
def test_networks_that_only_fall_are_vetted_into_a_walk_without_a_fall(proposal):
    """The proposals fall or stand still; the look-ahead never sends one that the model says
    falls, and walks dx = v_d at speeds changing every 40 steps."""
    speeds = [v for v in (0.1, 0.5, 0.9, 0.3, 0.7, 0.2) for _ in range(40)]
    bank = [rec(proposal, 0.5), rec(proposal, 1.0)]
    looked = walk(GaitPolicy(bank, "lookahead", MODEL), HexapodPlant(), speeds)
    assert not any(r.fell for r in looked)
    good = sum(abs(r.dx - v) <= 1e-9 for r, v in zip(looked, speeds))
    assert good >= 0.97 * len(speeds), good
    # Teeth: the same networks without the model (the adaptive policy) fall or walk short more.
    plain = walk(GaitPolicy(bank, "adaptive"), HexapodPlant(), speeds)
    plain_good = sum(abs(r.dx - v) <= 1e-9 for r, v in zip(plain, speeds))
    assert any(r.fell for r in plain) or plain_good < good - 10, (plain_good, good)


def test_search_recovers_where_no_good_step_exists_now():
    """The 0.5 -> 0.6 change of speed-steps: legs 4 and 6 have no travel, only leg 2 has 0.6, so no
    step can give dx = 0.6; the recovery takes two short steps and then walks 0.6."""
    m = MODEL.max_leglim
    state = (tuple(v * m for v in (0.5, 1.0, 0.5, 0.0, 0.5, 0.0)), (True, False, True, True, True, True))
    search = Search(MODEL, 0.6, 0.6, (True,) * 6)
    assert search.walk_from(state) is None
    cmd, how = search.choose(state)
    assert how == "recover"
    plant = HexapodPlant()
    plant.set_state([v / m for v in state[0]], list(state[1]))
    pol = GaitPolicy([rec(ALL_UP, 0.6)], "lookahead", MODEL)
    pol._state = pol._pred = state  # as if the policy had walked there
    pol._last = (plant.leglim, state[1])
    results = walk(pol, plant, [0.6] * 12)
    assert not any(r.fell for r in results)
    first_good = next(i for i, r in enumerate(results) if abs(r.dx - 0.6) <= 1e-9)
    assert first_good <= 2 and all(abs(r.dx - 0.6) <= 1e-9 for r in results[first_good:])


def test_commands_are_ordered_most_legs_down_first_and_the_horizon_covers_a_leg_cycle():
    assert COMMANDS[0] == (True,) * 6 and COMMANDS[-1] == ALL_UP and len(set(COMMANDS)) == 64
    assert [sum(c) for c in COMMANDS] == sorted((sum(c) for c in COMMANDS), reverse=True)
    assert horizon(0.9) == 3 and horizon(0.25) == 6 and horizon(0.05) == 12
    assert horizon(1e-6) == 12 and horizon(5e-324) == 12  # 1/v overflows to inf: no crash


def test_a_lost_leg_is_known_at_the_first_surprise_and_a_wrong_guess_corrected():
    """Tripod at 0.5: leg 2 fails at step 30.  R2 with the model names it within two decisions
    (the fall's explanations are legs 2, 4 and 6; the next surprise rules out a wrong one)."""
    bank = [rec(TRI_A, 0.5), rec(TRI_A, 0.5, failed_leg=2)]
    pol = GaitPolicy(bank, "lookahead", MODEL)
    plant = HexapodPlant()
    beliefs = []
    last = (True, 0.0)
    for k in range(60):
        plant.leg_ok = [not (k >= 30 and j == 1) for j in range(6)]
        d = pol.decide(0.5, plant.leglim, *last)
        r = plant.step(d.stance, 0.5)
        last = (r.stable, r.dx)
        beliefs.append(pol.failed_leg)
    assert beliefs[:31] == [None] * 31
    assert beliefs[33:] == [2] * 27


def test_a_lost_leg_is_walked_out_of_its_trap_and_its_repair_found():
    """Leg 3 lost at 0.7 (steps 60-119), the plant wired as the FMUs are (it walks the controller's
    v_cmd and turn_cmd): the loss leaves a trap that T7 leaves on the spot (turn_cmd 1), the robot
    walks 0.25 with the leg out, and the repair is found at the first step after it (R2: the leg,
    commanded down, bore load); then the tripod at 0.7 again."""
    bank = [rec(TRI_A, 0.7), rec(TRI_A, 0.25, failed_leg=3)]
    pol = GaitPolicy(bank, "lookahead", MODEL)
    plant = HexapodPlant()
    last, res, cmds = (True, 0.0), [], []
    for k in range(200):
        plant.leg_ok = [not (60 <= k < 120 and j == 2) for j in range(6)]
        d = pol.decide(0.7, plant.leglim, *last)
        r = plant.step(d.stance, d.v_cmd, d.turn_cmd)
        last = (r.stable, r.dx)
        res.append(r)
        cmds.append((d.v_cmd, d.turn_cmd, pol.failed_leg))
    assert any(k == 1.0 for _v, k, _f in cmds[60:80]), cmds[60:80]  # a step on the spot
    assert all(r.stable and abs(r.dx - 0.25) <= 1e-9 for r in res[80:120])  # walking with the leg out
    assert [f for _v, _k, f in cmds[110:121]] == [3] * 11 and cmds[121][2] is None
    assert all(r.stable and abs(r.dx - 0.7) <= 1e-9 for r in res[140:])


def test_the_lookahead_memory_survives_a_json_round_trip():
    bank = [rec(TRI_A, 0.5), rec(ALL_UP, 0.9), rec(TRI_A, 0.5, failed_leg=2)]
    a = GaitPolicy(bank, "lookahead", MODEL)
    plant = HexapodPlant()
    last = (True, 0.0)
    for k in range(60):  # until right after a fall with several explanations (suspects)
        plant.leg_ok = [not (k >= 30 and j == 1) for j in range(6)]
        d = a.decide(0.5, plant.leglim, *last)
        if a._suspects:
            break
        r = plant.step(d.stance, 0.5)
        last = (r.stable, r.dx)
    assert a._suspects, "no fall with several explanations happened"
    r = plant.step(d.stance, 0.5)
    last = (r.stable, r.dx)
    saved = json.loads(json.dumps(a.get_state()))
    assert saved["model"]["suspects"]
    b = GaitPolicy(bank, "lookahead", MODEL)
    b.set_state(saved)
    assert b.get_state() == saved  # every field read back, the suspects too
    pa, pb = HexapodPlant(), HexapodPlant()
    pa.restore_state(plant.get_state())
    pb.restore_state(plant.get_state())
    ra = walk(a, pa, [0.5, 0.9, 0.3] * 10, lambda k: (True, False, True, True, True, True), last)
    rb = walk(b, pb, [0.5, 0.9, 0.3] * 10, lambda k: (True, False, True, True, True, True), last)
    assert [(r.stable, r.dx, r.stance) for r in ra] == [(r.stable, r.dx, r.stance) for r in rb]
    assert a.get_state() == b.get_state()
