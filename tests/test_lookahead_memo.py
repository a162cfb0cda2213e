"""The look-ahead's memos (issue 11 point 8) are caches of pure functions: with them, without
them, and with them warm from an earlier run, a policy makes the very same decisions."""

import random

import gait_controller.policy.lookahead as la
import gait_controller.policy.gait_policy as pol
from gait_controller.core.bank import NetworkRecord
from gait_controller.core.learner import PAPER
from gait_controller.policy.lookahead import KinematicModel
from gait_controller.core.network import RBFNetwork
from gait_controller.policy.gait_policy import GaitPolicy
from plant_models import HexapodPlant
from plant_models.hexapod import transition

TRI_A = (True, False, True, False, True, False)
TRI_B = tuple(not s for s in TRI_A)


def net(stances) -> RBFNetwork:
    """Two rules: TRI-like stances from different leg positions, so the look-ahead has work."""
    centres = [[0.8, 0.2, 0.8, 0.2, 0.8, 0.2], [0.2, 0.8, 0.2, 0.8, 0.2, 0.8]]
    return RBFNetwork(centres, [[1.0 if s else -1.0 for s in st] for st in stances], activation_floor=-1.0)


def bank():
    rec = lambda stances, v, leg=None: NetworkRecord(net(stances), v, 0, 2, True, PAPER, None, leg)  # noqa: E731
    return [rec((TRI_A, TRI_B), 0.9), rec((TRI_B, TRI_A), 0.5), rec(((True,) * 6, TRI_A), 0.2),
            rec(((True, True, False, True, True, True), (True, True, False, True, False, True)), 0.25, 3)]


def decisions(policy, steps=70, seed=3):
    """A walk with speed changes and leg 3 lost for a while; the policy's decisions."""
    rnd = random.Random(seed)
    plant, last, out = HexapodPlant(), (True, 0.0), []
    speeds = [rnd.choice((0.2, 0.5, 0.9)) for _ in range(7)]
    for k in range(steps):
        plant.leg_ok = [not (j == 2 and 30 <= k < 50) for j in range(6)]
        v = speeds[k // 10]
        d = policy.decide(v, plant.leglim, *last)
        r = plant.step(d.stance, v)
        last = (r.stable, r.dx)
        out.append((d, r.stable, r.dx, plant.leglim))
    return out


def test_decisions_are_the_same_with_memos_warm_cold_and_off(monkeypatch):
    policy = GaitPolicy(bank(), "lookahead", KinematicModel(transition))
    cold = decisions(policy)
    assert len(policy.model._memo) > 0 and policy._recover_memo  # the memos did fill
    policy.reset()
    warm = decisions(policy)  # memos kept across reset
    with monkeypatch.context() as m:
        m.setattr(la, "STEP_MEMO", 1)
        m.setattr(pol, "RECOVER_MEMO", 1)
        m.setattr(pol, "STANCE_MEMO", 1)
        m.setattr(la, "_good_commands", la._good_commands.__wrapped__)
        off = decisions(GaitPolicy(bank(), "lookahead", KinematicModel(transition)))
    assert cold == warm == off
    assert {d.source for d, *_ in cold} - {"network"}, "the walk should make the search plan or brace"


def test_the_step_memo_is_bounded_and_returns_what_the_plant_step_gives(monkeypatch):
    monkeypatch.setattr(la, "STEP_MEMO", 10)
    model = KinematicModel(transition)
    rnd = random.Random(5)
    for _ in range(300):
        state = (tuple(rnd.choice((0.0, 2.5, 5.0, 10.0)) for _ in range(6)), tuple(rnd.random() < 0.5 for _ in range(6)))
        cmd = tuple(rnd.random() < 0.6 for _ in range(6))
        ok = tuple(rnd.random() < 0.9 for _ in range(6))
        v = rnd.choice((0.1, 0.5, 0.9))
        got = model.step(state, list(cmd), v, list(ok))  # lists are keyed as tuples
        assert got == model._step(state, cmd, v, ok)
        assert model.step(state, cmd, v, ok) is got or len(model._memo) == 1
        assert len(model._memo) <= 10


def test_a_fall_is_remembered_for_every_speed_and_turn_and_only_for_its_legs():
    """The step memo's fall set: a command that fell from a state falls there at any speed and
    turn, so later steps at other speeds and turns answer from it; what they answer is what the
    plant's step gives (at every speed and turn, with other legs able to bear load too)."""
    model = KinematicModel(transition)
    rnd = random.Random(9)
    states = [(tuple(rnd.choice((0.0, 1.5, 2.5, 5.0, 10.0)) for _ in range(6)), tuple(rnd.random() < 0.5 for _ in range(6)))
              for _ in range(60)]
    oks = [(True,) * 6, (True, True, False, True, True, True), (True, True, True, True, False, True)]
    remembered = 0
    for state in states:
        for cmd in rnd.sample(la.COMMANDS, 20):
            for ok in oks:
                for v, k in ((0.5, 0.0), (0.11, 0.5), (0.3, -1.0), (0.9, 0.25)):
                    remembered += (state, cmd, ok) in model._falls
                    assert model.step(state, cmd, v, ok, k) == model._step(state, cmd, v, ok, k), (state, cmd, ok, v, k)
    assert remembered > 1000 and model._falls  # falls were answered from the set
