"""The bank policy (gait_controller/policy/gait_policy.py): rules R1-R4, the 'nearest' policy of the foundation,
state round trip, the bank's optional fields, and that the FMU packs the module.

No trained bank is needed: small hand-made networks whose output is known make every rule visible.
"""

from __future__ import annotations

import ast
import random

import pytest

from gait_controller.core.bank import BankError, NetworkRecord, bank_from_dict, bank_to_dict
from gait_controller.training.bankbuild_adapt import MIRROR, mirror_network
from gait_controller.core.learner import PAPER
from gait_controller.core.network import RBFNetwork
from gait_controller.policy.gait_policy import ALL_DOWN, GaitPolicy, PolicyError
from plant_models import HexapodPlant

TRI_A = (True, False, True, False, True, False)
TRI_B = (False, True, False, True, False, True)


def constant_net(stance) -> RBFNetwork:
    """One rule that is active for every input (floor below any activation): commands ``stance``."""
    return RBFNetwork([[0.5] * 6], [[1.0 if s else -1.0 for s in stance]], activation_floor=-1.0)


def rec(stance, v_d, failed_leg=None) -> NetworkRecord:
    return NetworkRecord(constant_net(stance), v_d, 0, 1, True, PAPER, None, failed_leg)


X = (0.5, 0.45, 0.55, 0.5, 0.6, 0.4)


def test_nearest_policy_is_the_foundations_rule_with_ties_to_the_slower_network():
    bank = [rec(TRI_A, 0.2), rec(TRI_B, 0.4)]
    pol = GaitPolicy(bank, "nearest")
    assert pol.decide(0.29, X).stance == TRI_A
    assert pol.decide(0.3, X).stance == TRI_A  # tie: the slower
    assert pol.decide(0.31, X).stance == TRI_B
    assert pol.decide(0.0, X).stance == ALL_DOWN and pol.decide(0.0, X).rule_count == 0
    # Stateless: a fall does not change what it commands.
    assert pol.decide(0.31, X, stable=False, dx=0.0).stance == TRI_B


def test_r1_the_slowest_network_at_or_above_v_d_decides():
    bank = [rec(TRI_A, 0.2), rec(TRI_B, 0.4), rec(ALL_DOWN, 0.9)]
    pol = GaitPolicy(bank, "adaptive")
    assert pol.decide(0.21, X).v_d_network == 0.4  # nearest would be 0.2
    assert pol.decide(0.2, X).v_d_network == 0.2
    assert pol.decide(0.95, X).v_d_network == 0.9  # above the grid: the fastest
    assert pol.counts == {"network": 3, "brace": 0, "stand": 0, "alternative": 0, "plan": 0, "recover": 0, "probe": 0}


def test_r3_after_a_fall_all_legs_go_down_and_r4_never_repeats_a_command_that_fell():
    bank = [rec(TRI_A, 0.4), rec(TRI_B, 0.6)]
    pol = GaitPolicy(bank, "adaptive")
    assert pol.decide(0.4, X).stance == TRI_A
    # That command fell: the state (X) is unchanged.  R3: brace.
    d = pol.decide(0.4, X, stable=False, dx=0.0)
    assert d.source == "brace" and d.stance == ALL_DOWN
    # Back at X after the brace (stable, dx = 0): R1 would pick TRI_A again, which fell here; R4
    # asks the next network instead.
    d = pol.decide(0.4, X, stable=True, dx=0.0)
    assert d.source == "network" and d.stance == TRI_B and d.v_d_network == 0.6
    pol.decide(0.4, X, stable=False, dx=0.0)  # that fell too: brace
    d = pol.decide(0.4, X, stable=True, dx=0.0)
    assert d.source == "brace", "every network's command fell at X: brace"
    assert pol.counts == {"network": 2, "brace": 3, "stand": 0, "alternative": 1, "plan": 0, "recover": 0, "probe": 0}


def test_the_brace_is_always_stable_on_the_plant_with_any_one_leg_failed():
    """DESIGN 2 / Eq. 2-3: all able legs down puts the cg in both polygons, whatever the state."""
    rng = random.Random(3)
    for _ in range(3000):
        p = HexapodPlant()
        stance = [rng.random() < 0.6 for _ in range(6)]
        if not any(stance[:3]) or not any(stance[3:]):
            continue
        leglim = [rng.random() if s else 1.0 for s in stance]
        p.set_state(leglim, stance)
        if not p.step(stance, 0.0).stable:  # only states the plant can be in: a stable stance
            continue
        p.set_state(leglim, stance)
        failed = rng.randrange(7)
        if failed < 6:
            p.leg_ok[failed] = False
        assert p.step(ALL_DOWN, rng.random()).stable, (leglim, stance, failed)


def test_r2_infers_a_failed_leg_and_its_repair_from_leglim_alone():
    bank = [rec(TRI_A, 0.4), rec(TRI_B, 0.25, failed_leg=3)]
    pol = GaitPolicy(bank, "adaptive")
    pol.decide(0.4, X)  # commands TRI_A: legs 1, 3, 5 down
    # After a stable step with dx > 0 leg 3 still shows full travel: it bore no load.
    x = (0.6, 1.0, 1.0, 1.0, 0.6, 1.0)
    d = pol.decide(0.4, x, stable=True, dx=0.4)
    assert pol.failed_leg == 3 and d.failed_leg == 3
    # The failure network decides, v_d capped at its speed, and leg 3 is commanded down (probe).
    assert d.v_d_network == 0.25 and d.stance == (False, True, True, True, False, True)
    # A stable step with dx > 0 where leg 3 shows less than full travel: repaired.
    d = pol.decide(0.4, (1.0, 0.8, 0.8, 0.8, 1.0, 0.8), stable=True, dx=0.2)
    assert pol.failed_leg is None and d.v_d_network == 0.4
    # No inference from a step without furthering (legs that bore load keep their travel then).
    pol.decide(0.4, X, stable=True, dx=0.0)
    assert pol.failed_leg is None


def test_policy_state_round_trips_and_a_restored_policy_decides_the_same():
    bank = [rec(TRI_A, 0.4), rec(TRI_B, 0.6), rec(TRI_B, 0.25, failed_leg=2)]
    a = GaitPolicy(bank, "adaptive")
    a.decide(0.4, X)
    a.decide(0.4, X, stable=False, dx=0.0)
    b = GaitPolicy(bank, "adaptive")
    b.set_state(a.get_state())
    assert b.get_state() == a.get_state()
    assert b.decide(0.4, X, True, 0.0) == a.decide(0.4, X, True, 0.0)


def test_policy_refuses_banks_it_cannot_play():
    with pytest.raises(PolicyError, match="no network for six working legs"):
        GaitPolicy([rec(TRI_A, 0.3, failed_leg=1)], "adaptive")
    with pytest.raises(PolicyError, match="policy 'nearest' cannot use it"):
        GaitPolicy([rec(TRI_A, 0.3), rec(TRI_A, 0.3, failed_leg=1)], "nearest")
    with pytest.raises(PolicyError, match="unknown bank policy 'best'"):
        GaitPolicy([rec(TRI_A, 0.3)], "best")


def test_bank_optional_fields_round_trip_and_old_banks_read_as_nearest():
    records = [rec(TRI_A, 0.4), rec(TRI_B, 0.25, failed_leg=4)]
    d = bank_to_dict(records, policy="adaptive")
    back = bank_from_dict(d)
    assert back.policy == "adaptive" and [r.failed_leg for r in back] == [None, 4]
    old = bank_to_dict(records[:1])
    assert "policy" not in old and "failed_leg" not in old["networks"][0]
    assert bank_from_dict(old).policy == "nearest"
    d["networks"][1]["failed_leg"] = 7
    with pytest.raises(BankError, match="failed_leg must be a leg number 1..6, got 7"):
        bank_from_dict(d)
    d["networks"][1]["failed_leg"] = 4
    d["policy"] = "magic"
    with pytest.raises(BankError, match="unknown policy 'magic'"):
        bank_from_dict(d)


def test_mirror_network_swaps_left_and_right_exactly():
    rng = random.Random(1)
    net = RBFNetwork([[rng.random() for _ in range(6)] for _ in range(5)], [[rng.uniform(-1, 1) for _ in range(6)] for _ in range(5)])
    m = mirror_network(net)
    for _ in range(500):
        x = [rng.random() for _ in range(6)]
        mx = [x[MIRROR[j]] for j in range(6)]
        out = net.output(x)
        assert m.output(mx) == tuple(out[MIRROR[j]] for j in range(6))


def test_policy_module_is_stdlib_only_and_packed_into_the_controller_fmu():
    """DESIGN 6: the FMU runtime imports only the standard library and sibling core modules."""
    from pathlib import Path

    from fmu_src.packaging import CONTROLLER

    assert "gait_controller/policy/gait_policy.py" in CONTROLLER.modules
    src = Path(__file__).resolve().parent.parent / "gait_controller" / "policy" / "gait_policy.py"
    for node in ast.walk(ast.parse(src.read_text())):
        if isinstance(node, ast.ImportFrom):
            assert node.level >= 1 or node.module in ("__future__", "dataclasses"), node.module
            if node.level >= 1:  # a sibling (.lookahead) or the core (..core.network), packed beside it
                target = Path("gait_controller/policy").parents[node.level - 2] if node.level > 1 else Path("gait_controller/policy")
                assert (target / (node.module.replace(".", "/") + ".py")).as_posix() in CONTROLLER.modules
        elif isinstance(node, ast.Import):
            pytest.fail(f"policy.py imports {[a.name for a in node.names]}")


def test_r5_a_network_with_no_active_rule_does_not_decide():
    """Eq. 10: with every activation at or below the floor the output is all legs up, no decision."""
    far = NetworkRecord(RBFNetwork([[0.0] * 6], [[1.0] * 6]), 0.4, 0, 1, True, PAPER)  # centre far from X
    assert far.network.activations(X) == [0.0]
    pol = GaitPolicy([far, rec(TRI_B, 0.6)], "adaptive")
    d = pol.decide(0.4, X)
    assert d.v_d_network == 0.6 and d.stance == TRI_B


def test_r6_a_command_without_a_leg_down_on_one_side_is_never_sent():
    """DESIGN 2: no stance leg on a side, no trace on the centre line, a fall in any geometry."""
    left_only = (True, True, True, False, False, False)
    pol = GaitPolicy([rec(left_only, 0.4), rec(TRI_A, 0.6)], "adaptive")
    assert pol.decide(0.4, X).stance == TRI_A
    # With leg 2 believed failed, TRI_B (2, 4, 6) leaves the left side without a working leg.
    pol = GaitPolicy([rec(TRI_B, 0.4), rec(TRI_A, 0.6), rec(TRI_B, 0.3, failed_leg=2)], "adaptive")
    pol.failed_leg = 2
    d = pol.decide(0.3, X)
    assert d.stance == (True, True, True, False, True, False) and d.v_d_network == 0.6


def test_r4_a_standstill_is_not_repeated_the_exhausted_legs_are_lifted_and_memory_expires():
    from gait_controller.policy.gait_policy import FORGET_AFTER

    x = (0.5, 0.0, 0.5, 0.5, 0.5, 0.5)  # leg 2 has no travel: any stance with it stands still
    pol = GaitPolicy([rec(ALL_DOWN, 0.4)], "adaptive")
    assert pol.decide(0.4, x).stance == ALL_DOWN
    d = pol.decide(0.4, x, stable=True, dx=0.0)  # nothing moved: unload, lift leg 2
    assert d.source == "brace" and d.stance == (True, False, True, True, True, True)
    # Back at x later: ALL_DOWN stood still here, so unload again ...
    assert pol.decide(0.4, x, stable=True, dx=0.05).stance == (True, False, True, True, True, True)
    for _ in range(FORGET_AFTER):
        pol.decide(0.4, (0.6,) * 6, stable=True, dx=0.1)
    # ... until R4 forgets (the plant may have changed since): the network decides again.
    assert pol.decide(0.4, x, stable=True, dx=0.1).source == "network"
