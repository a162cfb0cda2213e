"""Turning in the bank and the policy (gait_controller/policy/gait_policy.py rules T1-T5, lookahead at a turn).

Format: ``turn`` on networks and ``turn_limits`` on banks, old files loading as straight.  Rules:
the nearest trained turn, the caps (six legs exact, a failed leg by the table, the turn capped
only where no speed holds it), straight decisions unchanged by turning networks in the bank.
Behaviour: the default bank with the look-ahead, in process with the Python plant, through turn
steps and ramps, on six legs and with a leg lost: zero falls, strides reached within 3 steps, at
the turn asked; with a rear leg lost the same walk on the native controller (the C twin, which
tests/test_native_turning_policy.py holds to the Python policy), whose T10 searches take a minute
a walk in Python; two random walks of benchmarks/rear_leg_turns.py that fell and stood braced before
T9.
"""

from __future__ import annotations

import json
import random
from types import SimpleNamespace

import pytest

from benchmarks import rear_leg_turns
from gait_controller.core.bank import BankError, NetworkRecord, bank_from_dict, bank_to_dict, load_bank
from gait_controller.training.bankbuild import MIRROR, mirror_network
from gait_controller.training.bankbuild_turn import cell_speeds
from gait_controller.core.learner import PAPER
from gait_controller.policy.lookahead import KinematicModel, Search, horizon
from gait_controller.core.network import RBFNetwork
from gait_controller.policy.gait_policy import GaitPolicy, PolicyError, nearest_turn, speed_limit
from gait_controller.policy.turn_limits import FAILURE_TURN_LIMITS, turn_limits
from plant_models import HexapodPlant
from plant_models.hexapod import transition

TRI_A = (True, False, True, False, True, False)
TRI_B = (False, True, False, True, False, True)


def constant_net(stance) -> RBFNetwork:
    return RBFNetwork([[0.5] * 6], [[1.0 if s else -1.0 for s in stance]], activation_floor=-1.0)


def rec(stance, v_d, failed_leg=None, turn=0.0) -> NetworkRecord:
    return NetworkRecord(constant_net(stance), v_d, 0, 1, True, PAPER, None, failed_leg, turn)


# -- the format --------------------------------------------------------------------------------------


def test_a_straight_network_is_written_as_before_and_files_without_turn_load_as_straight():
    d = rec(TRI_A, 0.5).to_dict()
    assert "turn" not in d
    assert NetworkRecord.from_dict(d).turn == 0.0
    t = rec(TRI_A, 0.5, turn=-0.25).to_dict()
    assert t["turn"] == -0.25 and NetworkRecord.from_dict(t).turn == -0.25
    bank = bank_from_dict(bank_to_dict([rec(TRI_A, 0.5)]))
    assert bank.turn_limits == () and bank[0].turn == 0.0


def test_the_shipped_straight_bank_files_load_unchanged(tmp_path):
    """A bank written before turning (no turn, no turn_limits) loads, and writes back byte for byte."""
    old = bank_to_dict([rec(TRI_A, 0.3), rec(TRI_B, 0.9), rec(TRI_A, 0.25, failed_leg=3)], policy="lookahead")
    text = json.dumps(old, indent=1) + "\n"
    p = tmp_path / "old.json"
    p.write_text(text)
    bank = load_bank(p)
    assert [r.turn for r in bank] == [0.0, 0.0, 0.0] and bank.turn_limits == ()
    assert json.dumps(bank_to_dict(list(bank), policy="lookahead"), indent=1) + "\n" == text


@pytest.mark.parametrize("bad", [1.5, -1.01, "0.5", True, float("nan")])
def test_a_bad_turn_is_refused_naming_the_value(bad):
    d = rec(TRI_A, 0.5).to_dict()
    d["turn"] = bad
    with pytest.raises(BankError, match="turn must be a number in \\[-1, 1\\]"):
        NetworkRecord.from_dict(d)


def test_turn_limits_round_trip_and_bad_entries_are_refused():
    d = bank_to_dict([rec(TRI_A, 0.5)], turn_limits=[(2, -0.5, 0.13), (1, 0.25, 0.36)])
    assert bank_from_dict(d).turn_limits == ((1, 0.25, 0.36), (2, -0.5, 0.13))
    for entry, msg in (({"failed_leg": 7, "turn": 0.5, "v_max": 0.1}, "failed_leg must be"),
                       ({"failed_leg": 1, "turn": 2.0, "v_max": 0.1}, "turn must lie in"),
                       ({"failed_leg": 1, "turn": 0.5, "v_max": -0.1}, "v_max must lie in")):
        d2 = dict(d, turn_limits=[entry])
        with pytest.raises(BankError, match=msg):
            bank_from_dict(d2)
    with pytest.raises(BankError, match="twice"):
        bank_from_dict(dict(d, turn_limits=[{"failed_leg": 1, "turn": 0.5, "v_max": 0.1}] * 2))


# -- rules T1, T2 ------------------------------------------------------------------------------------


def test_t1_the_nearest_trained_turn_decides_ties_to_the_smaller_turn():
    turns = (-1.0, -0.5, 0.0, 0.25, 0.5)
    assert nearest_turn(turns, 0.1) == 0.0
    assert nearest_turn(turns, 0.125) == 0.0  # tie between 0 and 0.25
    assert nearest_turn(turns, -0.75) == -0.5  # tie between -1 and -0.5
    assert nearest_turn(turns, 0.9) == 0.5
    bank = [rec(TRI_A, 0.5), rec(TRI_B, 0.5, turn=0.5)]
    pol = GaitPolicy(bank, "nearest")
    assert pol.decide(0.5, (0.5,) * 6, turn=0.3).stance == TRI_B
    assert pol.decide(0.5, (0.5,) * 6, turn=0.2).stance == TRI_A
    assert pol.decide(0.5, (0.5,) * 6, turn=0.3).turn_cmd == 0.3


def test_t1_a_bank_needs_straight_networks_and_failure_networks_trained_straight():
    with pytest.raises(PolicyError, match="walking straight"):
        GaitPolicy([rec(TRI_A, 0.5, turn=0.5)], "adaptive")
    with pytest.raises(PolicyError, match="failed leg 2 trained at turn"):
        GaitPolicy([rec(TRI_A, 0.5), rec(TRI_A, 0.3, failed_leg=2, turn=0.5)], "adaptive")


def test_t2_six_legs_are_capped_exactly_where_the_faster_side_runs_out_of_travel():
    for k in (-1.0, -0.5, -0.25, 0.25, 0.5, 1.0):
        v = speed_limit(1.0, k)
        assert v == 1.0 / (1.0 + abs(k))
        # the tripod holds sigma = 1 at that speed ...
        p = HexapodPlant()
        for n in range(12):
            res = p.step(TRI_A if n % 2 == 0 else TRI_B, v, k)
        assert res.stable and abs(res.dx - v) <= 1e-9
        # ... and no stance leg can give a stride above one full travel
        assert v * (1 + abs(k)) <= 1.0 + 1e-15
    assert speed_limit(1.0, 0.0) == 1.0 and speed_limit(0.33, 0.0) == 0.33
    pol = GaitPolicy([rec(TRI_A, 0.9)], "adaptive")
    d = pol.decide(0.9, (0.5,) * 6, turn=0.5)
    assert d.v_cmd == 1.0 / 1.5 and d.turn_cmd == 0.5
    assert pol.decide(0.4, (0.5,) * 6, turn=0.5).v_cmd == 0.4


def test_t2_a_failed_leg_is_capped_by_the_table_and_turns_less_only_where_no_speed_can():
    bank = [rec(TRI_A, 0.5), rec(TRI_A, 0.5, failed_leg=2)]
    pol = GaitPolicy(bank, "adaptive", turn_limits=turn_limits([2]))
    assert pol._limit(2, 0.0) == (0.5, 0.0)
    assert pol._limit(2, 0.25) == (0.33, 0.25)
    assert pol._limit(2, -0.25) == (0.26, -0.25)
    assert pol._limit(2, 0.1) == (0.33, 0.1)  # between 0 (0.5) and 0.25 (0.33): the smaller
    assert pol._limit(2, -0.75) == (0.13, -0.5)  # -1 cannot be walked: the turn is capped inwards
    assert pol._limit(2, -1.0) == (0.13, -0.5)
    # without a table: the formula on the failure's straight speed
    plain = GaitPolicy(bank, "adaptive")
    assert plain._limit(2, 0.5) == (speed_limit(0.5, 0.5), 0.5)


def test_the_table_is_mirror_symmetric_and_matches_the_exact_search_where_it_is_quick():
    from gait_controller.policy.turn_limits import exact_limit

    lim = {(leg, k): v for leg, k, v in turn_limits()}
    for (leg, k), v in lim.items():
        assert lim[7 - leg, -k] == v
    # the cells the search answers within seconds (the rest: python -m benchmarks.turn_limits --check)
    for leg, k in ((1, 0.25), (1, 1.0), (2, 0.5), (2, -0.25), (2, 1.0)):
        assert exact_limit(leg, k) == FAILURE_TURN_LIMITS[leg, k], (leg, k)
    # T2's speeds: the exact table's, except with a rear leg lost (3, and 4 as its mirror), about
    # 3/4 of the fastest at +-0.25 and +-0.5
    from gait_controller.policy.turn_limits import REAR_LEG_TURN_SPEEDS

    for (leg, k), v in lim.items():
        src = (leg, k) if leg <= 3 else (7 - leg, -k)
        if leg in (3, 4) and abs(k) in (0.25, 0.5):
            assert v == REAR_LEG_TURN_SPEEDS[src] < FAILURE_TURN_LIMITS[src], (leg, k, v)
        else:
            assert v == FAILURE_TURN_LIMITS[src], (leg, k, v)
    assert lim[3, 0.5] == lim[4, -0.5] == 0.08 and lim[3, -0.25] == lim[4, 0.25] == 0.12


def test_r2_at_full_turn_the_still_side_tells_nothing_about_failures():
    """At turn 1 the left stance legs do not push: full travel there is no sign of a failure."""
    pol = GaitPolicy([rec(TRI_A, 0.3), rec(TRI_A, 0.3, failed_leg=1)], "adaptive")
    x0 = (1.0, 1.0, 1.0, 0.6, 0.6, 0.6)
    pol.decide(0.3, x0, turn=1.0)
    # TRI_A: legs 1, 3 (left, still at turn 1) and 5 (right, pushed) down
    pol.decide(0.3, (1.0, 1.0, 1.0, 1.0, 0.0, 1.0), True, 0.3, turn=1.0)
    assert pol.failed_leg is None
    pol.decide(0.3, x0, turn=0.0)
    pol.decide(0.3, (1.0, 1.0, 0.7, 1.0, 0.3, 1.0), True, 0.3, turn=0.0)
    assert pol.failed_leg == 1  # straight, leg 1 down and still at full travel: failed


# -- the look-ahead at a turn ------------------------------------------------------------------------


def test_the_model_steps_the_turning_plant_and_a_good_step_is_sigma_one():
    model = KinematicModel(transition)
    state = ((5.0,) * 6, (True,) * 6)
    st, dx, nxt = model.step(state, TRI_A, 0.3, (True,) * 6, 0.5)
    res, after = transition(model.hip_x, 10.0, state[0], state[1], (True,) * 6, TRI_A, 0.3, 0.5)
    assert (st, dx, nxt[0]) == (res.stable, res.dx, tuple(after))
    s = Search(model, 0.3, 0.3, (True,) * 6, None, 0.5)
    assert s.good(state, TRI_A) == nxt and res.d_left == 0.3 * 0.5 and res.d_right == 0.3 * 1.5
    # a right leg with less travel than the right stride stays up in every good command
    short = ((10.0, 10.0, 10.0, 4.0, 10.0, 10.0), (True,) * 6)
    assert all(not c[3] for c in s.good_commands(short))
    assert any(c[3] for c in Search(model, 0.3, 0.3, (True,) * 6, None, -0.5).good_commands(short))


def test_the_horizon_is_that_of_the_slower_side():
    assert horizon(0.5, 0.0) == horizon(0.5) == 4
    assert horizon(0.5, 0.5) == horizon(0.25) == 6
    assert horizon(0.5, -1.0) == 12 and horizon(0.9, 1.0) == 12


def test_mirrored_networks_at_the_opposite_turn_walk_the_mirrored_trajectory_bit_for_bit():
    rng = random.Random(4)
    net = RBFNetwork([[rng.random() for _ in range(6)] for _ in range(8)],
                     [[rng.uniform(-1, 1) for _ in range(6)] for _ in range(8)])
    twin = mirror_network(net)
    a, b = HexapodPlant(), HexapodPlant()
    for _ in range(200):
        v, k = rng.choice((0.2, 0.3, 0.45)), rng.choice((0.25, 0.5, 1.0))
        ra = a.step(net.output(a.leglim), v, k)
        rb = b.step(twin.output(b.leglim), v, -k)
        assert (ra.stable, ra.dx, ra.d_left, ra.d_right) == (rb.stable, rb.dx, rb.d_right, rb.d_left)
        assert a.leglim == tuple(b.leglim[MIRROR[j]] for j in range(6))
        assert (a.world_x, a.world_y, a.heading) == (b.world_x, -b.world_y, -b.heading)


def test_the_grid_cells_are_where_the_strides_can_be_held():
    grid = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
    assert cell_speeds(0.25, grid) == (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
    assert cell_speeds(0.5, grid) == (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    assert cell_speeds(1.0, grid) == (0.1, 0.2, 0.3, 0.4, 0.5)


# -- behaviour with the default bank -----------------------------------------------------------------


@pytest.fixture(scope="module")
def default_policy(tmp_path_factory):
    from conftest_fmu import adaptive_bank_cache

    from gait_controller.training.bankbuild_adapt import AdaptConfig

    bank = load_bank(adaptive_bank_cache(tmp_path_factory) / f"bank-{AdaptConfig().key()}.json")
    return bank, GaitPolicy(bank, bank.policy, KinematicModel(transition))


def walk(policy, segments, leg=None, leg_at=0):
    """Play ``segments`` [(steps, v_d, turn)] in process (policy + Python plant), leg ``leg`` lost
    from step ``leg_at`` on.  Per segment: (v_cmd, turn_cmd, falls, steps until every step to the
    segment's end is good, i.e. sigma = 1 at the commanded (v, turn); None if never).  ``policy``
    is a GaitPolicy or a :class:`NativeController`."""
    policy.reset()
    p = HexapodPlant()
    last = (True, 0.0)
    k = 0
    out = []
    for n, v, kap in segments:
        falls0, run = p.falls, 0
        for _ in range(n):
            p.leg_ok = [not (leg is not None and k >= leg_at and j + 1 == leg) for j in range(6)]
            d = policy.decide(v, p.leglim, *last, turn=kap)
            res = p.step(d.stance, d.v_cmd, d.turn_cmd)
            last = (res.stable, res.dx)
            k += 1
            good = res.stable and abs(res.dx - d.v_cmd) <= 1e-9 and d.v_cmd > 0.0
            run = run + 1 if good else 0
        out.append((d.v_cmd, d.turn_cmd, p.falls - falls0, n - run + 1 if run else None))
    return out


STEPS = [(0.0, 0.5, -0.5, 1.0, 0.0, -1.0, 0.25, -0.25, 0.0)]


class NativeController(rear_leg_turns.NativeController):
    """The native controller FMU (the C twin of the policy) driven as :func:`walk` drives a
    GaitPolicy: ``decide`` is one gait step (set the inputs, doStep, read the outputs)."""

    def decide(self, v_d, leglim, stable, dx, turn=0.0):
        stance, v_cmd, turn_cmd, _source = super().decide(v_d, leglim, stable, dx, turn)
        return SimpleNamespace(stance=stance, v_cmd=v_cmd, turn_cmd=turn_cmd)


@pytest.fixture
def native_controller(default_native):
    """The native controller FMU of the same default bank as ``default_policy``."""
    c = NativeController(default_native["GaitController"])
    yield c
    c.close()


def test_the_default_bank_holds_turning_networks_and_the_turn_limits(default_policy):
    bank, pol = default_policy
    turns = sorted({r.turn for r in bank if r.failed_leg is None})
    # every trained cell has its mirror image; cells no seed learnt are left out (named in the build)
    assert 0.0 in turns and len(turns) >= 3 and turns == sorted(-k for k in turns)
    assert set(turns) <= {-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0}
    for r in bank:
        if r.turn < 0:
            twin = [t for t in bank if t.turn == -r.turn and t.v_d == r.v_d and t.failed_leg is None]
            assert len(twin) == 1 and mirror_network(twin[0].network).centres == r.network.centres
    assert {(leg, k) for leg, k, _ in bank.turn_limits} == {(leg, k) for leg in range(1, 7) for k in (-1.0, -0.5, -0.25, 0.25, 0.5, 1.0)}
    assert pol.turns == tuple(turns)


@pytest.mark.parametrize("v", [0.3, 0.5])
def test_turn_steps_on_six_legs_reach_the_strides_within_three_steps_without_a_fall(default_policy, v):
    _bank, pol = default_policy
    segs = [(30, v, k) for k in STEPS[0]]
    for (v_cmd, turn_cmd, falls, settle), asked in zip(walk(pol, segs), STEPS[0]):
        assert falls == 0
        assert settle is not None and settle <= 3, (v, turn_cmd, settle)
        # the settle counts each step at its own command: the command must be the turn asked
        assert turn_cmd == asked, (v, asked, turn_cmd)


def test_a_turn_ramp_and_a_turn_beyond_the_speed_limit_are_walked_smoothly(default_policy):
    _bank, pol = default_policy
    ramp = [(20, 0.7, 0.0)] + [(3, 0.7, i / 10) for i in range(11)] + [(20, 0.7, 1.0)] + [(3, 0.7, -i / 10) for i in range(11)]
    res = walk(pol, ramp)
    assert all(f == 0 for _v, _k, f, _s in res)
    assert all(s is not None and s <= 3 for _v, _k, _f, s in res)
    # 0.7 cannot be held beyond turn 3/7: the speed is capped, the turn is not
    assert res[11][0] == 1.0 / 2.0 and res[11][1] == 1.0


@pytest.mark.parametrize("leg", [1, 2, 5, 6])
def test_turn_steps_with_a_leg_lost_reach_the_strides_within_three_steps_without_a_fall(default_policy, leg):
    """The leg fails at step 60 (straight, as in the leg-failure scenarios); every turn step after
    that: no fall, the capped strides reached within 3 steps."""
    _bank, pol = default_policy
    segs = [(60, 0.5, 0.0)] + [(30, 0.5, k) for k in STEPS[0]]
    res = walk(pol, segs, leg=leg, leg_at=60)
    for i, ((v_cmd, turn_cmd, falls, settle), asked) in enumerate(zip(res[1:], STEPS[0])):
        if i > 0:  # res[1], the segment the leg is lost in, may fall
            assert falls == 0, (leg, turn_cmd)
            assert settle is not None and settle <= 3, (leg, v_cmd, turn_cmd, settle)
        # walked at the turn asked (a held straight walk would settle at once too); T2 halves
        # +-1 where the table says that no speed holds it with this leg lost
        assert turn_cmd == asked or (abs(asked) == 1.0 and turn_cmd == asked / 2), (leg, asked, turn_cmd)


def test_straight_decisions_do_not_see_the_turning_networks(default_policy):
    """T1: with the turn at 0 the policy decides exactly as on the same bank without its turning
    networks and turn table (speed changes, and a leg lost)."""
    from gait_controller.core.bank import Bank

    bank, pol = default_policy
    straight = GaitPolicy(Bank([r for r in bank if r.turn == 0.0], bank.policy), bank.policy, KinematicModel(transition))
    assert len(straight.turns) == 1 and len(pol.turns) > 1
    for leg in (None, 2):
        segs = [(25, v, 0.0) for v in (0.9, 0.4, 0.1, 0.7, 0.5)]
        runs = []
        for policy in (pol, straight):
            policy.reset()
            p, last, out = HexapodPlant(), (True, 0.0), []
            for k in range(sum(n for n, _v, _k in segs)):
                v = segs[min(k // 25, len(segs) - 1)][1]
                p.leg_ok = [not (leg is not None and k >= 60 and j + 1 == leg) for j in range(6)]
                d = policy.decide(v, p.leglim, *last)
                res = p.step(d.stance, d.v_cmd, d.turn_cmd)
                last = (res.stable, res.dx)
                out.append((d.stance, d.source, d.v_cmd, d.turn_cmd, res.dx))
            runs.append(out)
        assert runs[0] == runs[1]


def test_policy_state_round_trip_keeps_the_turn(default_policy):
    _bank, pol = default_policy
    walk(pol, [(10, 0.5, 0.5)])
    state = json.loads(json.dumps(pol.get_state()))
    assert state["turn"] == 0.5 and state["turn_cmd"] == 0.5
    twin = GaitPolicy(_bank, _bank.policy, KinematicModel(transition))
    twin.set_state(state)
    assert twin.get_state() == state
    del state["turn"], state["turn_cmd"]  # a state saved before turning walked straight
    twin.set_state(state)
    assert twin._last_turn == 0.0 and twin._last_turn_cmd == 0.0


@pytest.mark.parametrize("leg", [3, 4])
def test_turn_steps_with_a_rear_leg_lost_walk_on_without_a_fall(native_controller, leg):
    """A rear leg lost at step 101 at its best walkable speed 0.25 (straight, as in leg-failure-3
    and -4), then the turn steps.  T6's longer horizon: zero falls after the loss (before it: 5
    falls for leg 3, 14 for leg 4, braced from the first turn on), and every segment ends walking the
    strides it commands, at T2's speed of the turn asked: ±0.25 at 0.12, ±0.5 and the capped ±1 at
    0.08 (3/4 of the fastest, 0.16 and 0.11), within 3 steps of each turn change.  No five-legged
    gait at the fastest (0.11, ±0.5) starts from the straight gait's states within 3 steps at that
    turn (benchmarks/turn_entry.py): there T10 (T8 before it) walked a way into it (steps at the
    turn, straight or on the spot), which T5 alone held straight (that failed with T8 off).

    Walked by the native controller, the policy's C twin (about 1.3 s a walk, against about a
    minute for the Python policy's T10 searches); that the Python policy decides the same, T10
    included, is checked on the rear-leg profiles of tests/test_native_turning_policy.py."""
    segs = [(101, 0.25, 0.0)] + [(30, 0.25, k) for k in STEPS[0]]
    res = walk(native_controller, segs, leg=leg, leg_at=101)
    assert all(falls == 0 for _v, _k, falls, _s in res[2:]), res
    for n, ((v_cmd, turn_cmd, falls, settle), asked) in enumerate(zip(res[1:], STEPS[0])):
        # the first segment holds the loss (its fall at step 101); every turn change after it
        # reaches the strides within 3 steps (up to 14 when T2 turned at the fastest speeds)
        assert settle is not None and settle <= (4 if n == 0 else 3), (leg, v_cmd, turn_cmd, settle)
        # the strides commanded are T2's at the turn asked: straight 0.25, or the table's speed
        # (3/4 of the fastest with a rear leg lost: REAR_LEG_TURN_SPEEDS)
        want = {0.0: (0.25, 0.0), 0.25: (0.12, 0.25), -0.25: (0.12, -0.25)}.get(asked, (0.08, 0.5 if asked > 0 else -0.5))
        assert (v_cmd, turn_cmd) == want, (asked, res)


def test_the_exact_entry_check_finds_where_a_rear_leg_can_start_a_turn(default_policy):
    """benchmarks/turn_entry.py on leg 3's straight gait at 0.25: κ 0.25 at 0.16 is entered at once
    from some of its states and not within 2 stable steps from others; at (0.11, 0.5) no good walk
    of the float plant without end starts from any of them directly (the docs' 2-step figure is the
    same check with depth 2)."""
    from benchmarks.turn_entry import entry_steps, straight_states

    bank, _pol = default_policy
    model = KinematicModel(transition)
    ok = (True, True, False, True, True, True)
    starts = straight_states(bank, 3)
    assert len(starts) == 5
    steps, size, alive = entry_steps(model, starts, 0.16, 0.25, ok, 1)
    assert alive > 0 and 0 in steps and None in steps, (steps, size, alive)
    steps, size, alive = entry_steps(model, starts, 0.11, 0.5, ok, 0)
    assert size > len(starts) and alive == 0 and steps == [None] * 5, (steps, size, alive)


def test_the_entry_check_with_other_moves_finds_the_two_states_t8_enters_from(default_policy):
    """benchmarks/turn_entry.py --moves (the docs' evidence for T8): from leg 3's straight gait at
    0.25, with stable steps at (0.11, 0.5), straight or on the spot, 2 of its 5 states reach a state
    with a good walk without end at (0.11, 0.5) within 2 steps, and none within 1 (at the turn alone
    none does at once: the test above)."""
    from benchmarks.turn_entry import entry_steps, straight_states

    bank, _pol = default_policy
    model = KinematicModel(transition)
    ok = (True, True, False, True, True, True)
    starts = straight_states(bank, 3)
    steps, size, alive = entry_steps(model, starts, 0.11, 0.5, ok, 2, moves=(0.5, 0.0, 1.0, -1.0))
    assert sorted(steps, key=lambda s: -1 if s is None else s) == [None, None, None, 2, 2], (steps, size, alive)
    assert alive > 0 and size > alive


def _random_walk(native_controller, seed):
    """benchmarks/rear_leg_turns.py's walk ``seed`` on the native controller: (walk, its summary)."""
    c = rear_leg_turns.NativeController(native_controller.path)
    try:
        w = rear_leg_turns.walk(c, seed)
    finally:
        c.close()
    return w, rear_leg_turns.summary([w])


@pytest.mark.parametrize("seed", [1013, 1015])
def test_a_rear_leg_lost_then_random_turns_never_stands_braced_nor_falls(native_controller, seed):
    """benchmarks/rear_leg_turns.py's random walks 1013 and 1015 (leg 4 lost at 108 at 0.3, leg 3 at
    108 at 0.3, then 8 turns): before T9 and R10's wait for a stuck robot, 3 and 5 probe falls after
    the loss segment and 1 and 3 segments that ended standing braced; with them, none."""
    w, s = _random_walk(native_controller, seed)
    assert s["segments"] == rear_leg_turns.SEGMENTS == len(w["segments"])
    assert s["falls"] == 0 and s["fall_sources"] == {}, w
    assert s["never"] == 0, w
    assert all(seg["at_the_turn"] is None or seg["at_the_turn"] >= seg["steps_to_strides"] for seg in w["segments"]), w


@pytest.mark.parametrize("seed,segment,within", [(1002, 4, 3), (1003, 4, 3), (1051, 1, 4), (1013, 1, 3)])
def test_a_way_by_any_move_walks_the_turn_asked_with_a_rear_leg_lost(native_controller, seed, segment, within):
    """benchmarks/rear_leg_turns.py's walks 1002 and 1003 (leg 4 lost at 0.25 and 0.3; their 4th
    turn segments, -0.5 after +0.5), 1051 (leg 3 lost at 0.25; its 1st, +0.5 from straight) and
    1013 (leg 4 lost at 0.3; its 1st, -1 from straight).  1013's could be at the turn from step 3
    (benchmarks/rear_leg_exact.py, a way of 2 stable steps); T10's first pass, checks of 100 000,
    spends its whole total on the states one step out and finds no way (T5 held the straight walk:
    7 steps at the turn); its second pass, checks of 10 000, finds it: 3.
    1051's: before T10 it never walked the turn asked (T5 held the straight walk for 30 steps): T8's
    ways, all at the turn's speed and without a straight step, came late or not at all; T10's moves
    also step straight at the failure's speed and at the held walk's: within 4 steps.  1002's and
    1003's could be at the turn from step 3 (benchmarks/rear_leg_exact.py); with T10's checks of
    20 000 model steps they took 9 and 7 (T5 held +0.5 while T10 found no way), with checks of
    100 000 but the way not kept 1002's never got there (the robot stood, stepping between two
    states, each a way's first step from the other), and with the way kept they take 3.  Every
    segment of the three walks walks its turn, none falls."""
    w, s = _random_walk(native_controller, seed)
    assert s["falls"] == 0 and s["never_at_the_turn"] == 0, w
    at = w["segments"][segment - 1]["at_the_turn"]
    assert at is not None and at <= within, w


@pytest.mark.parametrize("seed,segment", [(1015, 5), (1021, 2)])
def test_a_kept_walk_is_renewed_halfway_so_that_it_does_not_run_into_its_end(native_controller, seed, segment):
    """benchmarks/rear_leg_turns.py's walks 1015 (leg 3 lost at 0.3; its 5th segment, +0.5 after
    +1) and 1021 (leg 3 lost at 0.25; its 2nd, +1 after +0.5): the robot walks T2's (0.11, 0.5) into
    the segment on a walk T10 kept, from a state with a good walk at (0.11, 0.5) without end
    (benchmarks/rear_leg_exact.py: 1 step).  Before the renewal the kept walk of two slow cycles
    ran to its end, into a state from which R7 and T10's checks found no good walk, and T10's next
    way stepped twice on the spot: 17 steps at the turn asked in both.  Renewed halfway (a fresh
    walk from where the robot is), it walks on at the turn from the segment's first step."""
    w, s = _random_walk(native_controller, seed)
    assert s["falls"] == 0 and s["never_at_the_turn"] == 0, w
    at = w["segments"][segment - 1]["at_the_turn"]
    assert at is not None and at <= 3, w


@pytest.mark.parametrize("seed", [1005, 1073])
def test_a_wrong_first_explanation_of_a_rear_leg_loss_costs_no_second_fall(default_policy, native_controller, seed):
    """benchmarks/rear_leg_turns.py's walks 1005 and 1073 (leg 4 lost at 0.3 and at 0.25): the
    loss's fall has several explanations (R2) and the belief, the first of them, is the wrong leg.
    The step after it was good under the belief and fell under the truth (2 falls in the loss
    segment); R9's step that cannot fall under any of the explanations and moves the robot under
    each tells them apart instead: 1 fall, and after that step the lost leg is believed.
    The native controller decides the same."""
    bank, pol = default_policy
    leg, at, v, _turns = rear_leg_turns.draw(seed)
    n = at + rear_leg_turns.SEGMENT_STEPS
    pol.reset()
    p = HexapodPlant()
    last, fell_at, seen = (True, 0.0), None, []
    for k in range(n):
        p.leg_ok = [not (k >= at and j + 1 == leg) for j in range(6)]
        d = pol.decide(v, p.leglim, *last, turn=0.0)
        if fell_at is not None and k <= fell_at + 2:
            seen.append((pol.failed_leg, pol._suspects))
        res = p.step(d.stance, d.v_cmd, d.turn_cmd)
        last = (res.stable, res.dx)
        if not res.stable and fell_at is None:
            fell_at = k
    assert fell_at is not None and at <= fell_at <= at + 1
    (belief, suspects), *_rest = seen
    assert belief != leg and leg in suspects, seen  # the situation: the first explanation is wrong
    assert seen[-1][0] == leg, seen  # after the one step, the lost leg is believed
    assert p.falls == 1
    assert walk(native_controller, [(n, v, 0.0)], leg=leg, leg_at=at) == walk(pol, [(n, v, 0.0)], leg=leg, leg_at=at)


@pytest.mark.parametrize("leg", [5, 6])
def test_a_step_that_shows_the_belief_wrong_passes_it_to_a_suspect(default_policy, native_controller, leg):
    """Leg 5 or 6 lost at step 60 at v_d 0.3 (the turn-step runs' loss segment): the fall's first
    explanation is a leg that bears load at the next furthering step, while the lost leg, lifted
    then, fits that step as "no leg failed" does.  Before R2 put the fall's other explanations
    first (and passed a refuted belief to them) the belief became "no leg failed" there and the
    robot fell 3 (leg 5) and 2 (leg 6) times in the 30 steps; now once.  Native decides the same."""
    _bank, pol = default_policy
    segs = [(60, 0.3, 0.0), (30, 0.3, 0.0)]
    res = walk(pol, segs, leg=leg, leg_at=60)
    assert res[0][2] == 0 and res[1][2] == 1, res
    assert res[1][3] is not None and res[1][3] <= 5, res
    assert pol.failed_leg == leg
    assert walk(native_controller, segs, leg=leg, leg_at=60) == res


def test_a_kept_way_survives_the_policy_state_round_trip(default_policy):
    """T10 keeps its way (the way's steps, then the walk its check found) across decisions, so the
    controller's FMU state must carry it: benchmarks/rear_leg_turns.py's walk 1000 in process
    until a way is kept and under way, its state through JSON into a fresh policy, then both go
    on alike, keeping to the way, with the kept way read back field by field."""
    bank, pol = default_policy
    leg, at, v, turns = rear_leg_turns.draw(1000)
    asked = [0.0] * (at + rear_leg_turns.SEGMENT_STEPS) + [k for k in turns for _ in range(rear_leg_turns.SEGMENT_STEPS)]
    pol.reset()
    p = HexapodPlant()
    last, k = (True, 0.0), 0
    while pol._kept is None or pol._kept.step < 2:
        assert k < len(asked), "no way was kept in walk 1000"
        p.leg_ok = [not (k >= at and j + 1 == leg) for j in range(6)]
        d = pol.decide(v, p.leglim, *last, turn=asked[k])
        r = p.step(d.stance, d.v_cmd, d.turn_cmd)
        last, k = (r.stable, r.dx), k + 1
    saved = json.loads(json.dumps(pol.get_state()))
    assert saved["kept"]["step"] == 2 and len(saved["kept"]["steps"]) > 2
    other = GaitPolicy(bank, bank.policy, KinematicModel(transition))
    was = saved["kept"]["renewed"]
    for renewed in (not was, was):  # the renewal's flag read back too
        other.set_state({**saved, "kept": {**saved["kept"], "renewed": renewed}})
        assert other._kept.renewed is renewed
    assert other.get_state() == saved
    plants = []
    for _ in range(2):
        q = HexapodPlant()
        q.restore_state(p.get_state())
        plants.append(q)
    runs, kept_steps = [], 0
    for policy, q in zip((pol, other), plants):
        out, lst = [], last
        for n in range(k, k + 8):
            q.leg_ok = [not (n >= at and j + 1 == leg) for j in range(6)]
            before = policy._kept
            d = policy.decide(v, q.leglim, *lst, turn=asked[n])
            kept_steps += before is not None and policy._kept is not None and policy._kept.step == before.step + 1
            r = q.step(d.stance, d.v_cmd, d.turn_cmd)
            lst = (r.stable, r.dx)
            out.append((d.stance, d.v_cmd, d.turn_cmd, d.source, r.stable, r.dx))
        runs.append(out)
    assert runs[0] == runs[1]
    assert kept_steps >= 2, kept_steps  # both took the way's next step at least once
    assert pol.get_state() == other.get_state()
