"""The native controller turns as the Python policy does (issue 13 point 4): native/gait_policy.c
and native/lookahead.c against gait_controller/policy/gait_policy.py and lookahead.py, decision for decision,
with a turn.

The bank: the default (lookahead) bank of `hexgait build`: straight networks, networks for failed
legs, six-legged networks trained at turns (+-0.5 and +-1 in the build this was written on: no seed
learnt +-0.25) and the ``turn_limits`` table of
how fast a failed leg can turn, so that T1's choice of the nearest trained turn, T2's speed and
turn caps (the table's ``_limit`` included) and the model stepping the turning plant all decide
something.  The same networks with ``"policy": "adaptive"`` and, without the failed-leg networks,
``"nearest"``, give the other two policies.

Compared at every gait boundary: strokes, rule_count, v_cmd and turn_cmd (bit for bit) and
decided_by, over (v_d, kappa) profiles with changes of turn and of speed, kappa = +-1, turns
between and beyond the trained ones, and a leg failing and repaired while turning; open loop on
random inputs too.  HexapodWalk.fmu walks the native pair's turning walk (pose included), and
the FMU state carries the turn of the last decision.
"""

from __future__ import annotations

import json
import random
import re
from pathlib import Path

import pytest
from conftest_fmu import native_rebuilt_with, with_bank
from test_native_policy import _knife_edge_inputs, _python_refusal, _random_inputs

from gait_controller.core.bank import bank_from_dict
from gait_controller.policy import gait_policy
from gait_controller.policy.gait_policy import DECIDED_BY, GaitPolicy
from gait_controller.policy.lookahead import KinematicModel
from plant_models.hexapod import HexapodPlant, transition
from scenarios.master import FmuCallError, FmuInstance

LEGS = range(1, 7)
POLICIES = ("lookahead", "adaptive", "nearest")


def _records(path):
    bank = bank_from_dict(json.loads(Path(path).read_text(encoding="utf-8")), str(path))
    return sorted(bank, key=lambda r: r.v_d), bank.turn_limits


@pytest.fixture(scope="module")
def banks(default_native, tmp_path_factory):
    """Per policy: the bank file, its records (sorted by v_d, as the controller sorts them),
    turn_limits and a native controller FMU playing it ("fmu": the session's default native
    controller with that bank as its resource); "straight": the default bank without its turning
    networks and table (a bank from before turning)."""
    d = tmp_path_factory.mktemp("turning_policy")
    data = json.loads(Path(default_native["bank"]).read_text(encoding="utf-8"))
    assert data["policy"] == "lookahead" and data.get("turn_limits")
    turns = {n.get("turn", 0.0) for n in data["networks"]}
    assert 0.0 in turns and len(turns) >= 3 and any(k < 0 for k in turns) and any(k > 0 for k in turns), turns
    out = {}
    variants = {
        "lookahead": data,
        "adaptive": {**data, "policy": "adaptive"},
        "nearest": {**data, "policy": "nearest", "networks": [n for n in data["networks"] if not n.get("failed_leg")]},
        "straight": {k: v for k, v in data.items() if k != "turn_limits"} | {"networks": [n for n in data["networks"] if not n.get("turn")]},
    }
    for name, variant in variants.items():
        path = d / f"bank-{name}.json"
        path.write_text(json.dumps(variant), encoding="utf-8")
        records, limits = _records(path)
        fmu = with_bank(default_native["GaitController"], d / f"GaitController-{name}.fmu", path)
        out[name] = {"path": path, "records": records, "turn_limits": limits, "fmu": fmu}
    return out


def _policy(banks, name: str, cls=GaitPolicy) -> GaitPolicy:
    """The Python policy as the pythonfmu controller loads it (records sorted by v_d, the table)."""
    policy = "lookahead" if name == "straight" else name
    b = banks[name]
    return cls(b["records"], policy, KinematicModel(transition) if policy == "lookahead" else None, b["turn_limits"])


class _Driven(GaitPolicy):
    """GaitPolicy that keeps its last command for the closed loop."""

    def decide(self, *args, **kwargs):
        d = super().decide(*args, **kwargs)
        self.last = d
        if not hasattr(self, "decisions"):
            self.decisions = []
        self.decisions.append((d.stance, d.rule_count, d.v_cmd, d.turn_cmd, d.source))
        return d


def _compare(fmu_path, policy: GaitPolicy, inputs) -> dict:
    """Feed each (v_d, turn, x, stable, dx) to the native controller and to policy.decide: strokes,
    rule_count, v_cmd, turn_cmd (bit for bit) and decided_by equal at every boundary.  Returns
    tallies for the teeth."""
    fmu = FmuInstance(fmu_path, "controller")
    seen = {"boundaries": 0, "failed": 0, "capped": 0, "turns": set(), "cells": set(), "decisions": []}
    try:
        fmu.initialize({})
        names = fmu.names("output")
        for k, (v_d, turn, x, stable, dx) in enumerate(inputs):
            fmu.set({"v_d": v_d, "turn": turn, **{f"leglim_{i}": v for i, v in zip(LEGS, x)}, "stable": stable, "dx": dx})
            fmu.do_step(float(k), 1.0)
            got = fmu.get(names)
            d = policy.decide(v_d, x, stable, dx, turn)
            where = f"boundary {k} (v_d {v_d!r}, turn {turn!r}): "
            assert [got[f"p_{i}"] for i in LEGS] == list(d.stance), where + f"strokes differ ({d})"
            assert got["rule_count"] == d.rule_count, where + f"rule_count differs ({d})"
            assert got["v_cmd"].hex() == float(d.v_cmd).hex(), where + f"v_cmd differs ({d})"
            assert got["turn_cmd"].hex() == float(d.turn_cmd).hex(), where + f"turn_cmd differs ({d})"
            assert got["decided_by"] == DECIDED_BY[d.source], where + f"decided_by differs ({d})"
            seen["boundaries"] += 1
            seen["decisions"].append((d.stance, d.rule_count, d.v_cmd, d.turn_cmd, d.source))
            seen["failed"] += d.failed_leg is not None
            seen["capped"] += d.v_cmd < v_d
            seen["turns"].add(turn)
            if d.v_d_network is not None and d.failed_leg is None:
                seen["cells"].add(policy._cell(turn)[0].turn)
    finally:
        fmu.close()
    return seen


# (v_d, kappa) profiles: per segment (gait steps, v_d, kappa, leg that cannot bear load or None).
PROFILES = {
    "turn-changes": [(30, 0.4, 0.0, None), (30, 0.4, 0.25, None), (30, 0.4, 0.5, None), (30, 0.4, -0.5, None),
                     (20, 0.4, 0.0, None), (20, 0.4, -0.25, None)],
    "turn-sweep": [(12, 0.3, k / 10, None) for k in range(-10, 11, 2)] + [(12, 0.3, 1.0, None), (12, 0.3, -1.0, None)],
    "speed-changes-while-turning": [(25, v, -0.5, None) for v in (0.2, 0.4, 0.6, 0.9, 0.3)] + [(25, 0.9, 0.5, None)],
    "leg-failure-while-turning": [(40, 0.33, 0.25, None), (60, 0.33, 0.25, 3), (20, 0.33, -0.5, 3), (40, 0.33, -0.5, None)],
    "leg-failure-at-full-turn": [(20, 0.25, 1.0, None), (40, 0.25, 1.0, 5), (20, 0.25, -1.0, 5), (20, 0.25, -1.0, None)],
    # T6 (the longer horizon with a leg lost, turning), T10's way into a turn a rear leg cannot enter
    # directly (0.5 with leg 4 lost) and T5 holding the straight walk until it starts
    "rear-leg-failure-turn-steps": [(40, 0.25, 0.5, None), (61, 0.25, 0.0, None), (30, 0.25, 0.0, 4)]
    + [(30, 0.25, k, 4) for k in (0.5, -0.25, 0.25, 0.0)],
    # T7: leg 3 lost at speed 0.5 ends in a trap (legs 4 and 6 without travel) that one step at turn
    # -1 leaves; then turn steps with the leg out, and the repair; then leg 3 lost at 0.7, whose trap
    # takes a way of 5 steps, two of them at +1
    "rear-leg-lost-at-speed": [(60, 0.5, 0.0, None), (40, 0.5, 0.0, 3), (30, 0.5, 0.25, 3), (30, 0.5, -0.25, 3),
                               (30, 0.5, 0.0, None), (40, 0.7, 0.0, None), (40, 0.7, 0.0, 3), (20, 0.7, 0.0, None)],
}


def _profile_inputs(policy: _Driven, profile, stats: dict):
    """Boundaries of a walk on the Python plant (stepped at the policy's v_cmd and turn_cmd, the
    wiring of DESIGN 4) through the profile's segments."""
    plant = HexapodPlant()
    stable, dx = True, 0.0
    for steps, v_d, turn, leg in profile:
        plant.leg_ok = [j + 1 != leg for j in range(6)]
        for _ in range(steps):
            yield v_d, turn, list(plant.leglim), stable, dx
            res = plant.step(policy.last.stance, policy.last.v_cmd, policy.last.turn_cmd)
            stable, dx = res.stable, res.dx
            stats["falls"] += not stable
            good = stable and dx == policy.last.v_cmd > 0.0
            stats["good_with_leg_out"] = stats.get("good_with_leg_out", 0) + (good and leg is not None)
            stats["heading"] = max(stats.get("heading", 0.0), abs(plant.pose[2]))  # the most it turned


@pytest.mark.parametrize("policy_name", POLICIES)
@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_native_equals_python_on_turning_profiles(banks, policy_name, profile, monkeypatch):
    path = banks[policy_name]["fmu"]
    policy = _policy(banks, policy_name, _Driven)
    stats = {"falls": 0}
    renewals = []  # T10's renewals of a kept walk: (decision, a fresh walk found)
    renew = gait_policy.renew_walk

    def counted(*args):
        walk = renew(*args)
        renewals.append((policy._n, walk is not None))
        return walk

    monkeypatch.setattr(gait_policy, "renew_walk", counted)
    seen = _compare(path, policy, _profile_inputs(policy, PROFILES[profile], stats))
    assert seen["boundaries"] == sum(s for s, *_ in PROFILES[profile])
    # Teeth: the walk turned (the plant's heading moved), and the turns asked for reached the
    # networks: a network of a turning cell decided.
    if profile != "rear-leg-lost-at-speed":  # its teeth are T7's spins, below
        assert stats["heading"] > 0.1, stats
        assert seen["cells"] - {0.0}, seen["cells"]
    if policy_name != "nearest" and "failure" in profile:
        assert seen["failed"] > 0, seen  # R2 believed the failure
    if policy_name == "lookahead" and profile == "rear-leg-lost-at-speed":
        # T7 turned on the spot (turn_cmd -1 while straight was asked): the walk went on after it
        spins = [(k, d[3]) for k, d in enumerate(seen["decisions"]) if abs(d[3]) == 1.0]
        # (after each loss, and one step at -1 into +0.25 at 100; two at +1 there when T2 turned a
        # rear leg's loss at the fastest speeds)
        assert [t for k, t in spins if 60 <= k < 100] == [-1.0] and [t for k, t in spins if 230 <= k < 250] == [1.0, 1.0]
        assert [t for k, t in spins if 100 <= k < 130] == [-1.0] and len(spins) == 4, spins
        assert seen["failed"] > 0, seen  # R2 believed the failure
        # each loss's fall and one more, then it walks: good steps at 0.25 and through both turns
        # (without T7: braced from each loss to its repair, no good step)
        assert stats["falls"] <= 4 and stats["good_with_leg_out"] >= 120, stats
    if policy_name == "lookahead" and profile == "rear-leg-failure-turn-steps":
        # T10: the turn 0.5 asked with leg 4 lost (boundaries 131-160) is walked, at T2's (0.08, 0.5),
        # by the segment's end (T5 alone held it straight: no gait at (0.11, 0.5) starts from there)
        tail = [(d[2], d[3]) for d in seen["decisions"][150:161]]
        assert tail == [(0.08, 0.5)] * 11, tail
        # the kept walk into it was renewed halfway (at decision 159), native alike
        assert (159, True) in renewals, renewals
    if policy_name != "nearest" and profile == "speed-changes-while-turning":
        assert seen["capped"] > 0, seen  # T2: v_d 0.9 at kappa -0.5 is walked at 0.9 / 1.5 at most


def _with_turns(rng: random.Random, inputs):
    """Open-loop inputs with a turn: mostly held, now and then a new one (trained, between, +-1, 0)."""
    turns = [0.0, -0.5, 0.25, 0.5, 1.0, -1.0, 0.1, -0.3, 0.375, 0.8, -0.9]
    turn = 0.0
    out = []
    for v_d, x, stable, dx in inputs:
        if rng.random() < 0.08:
            turn = rng.choice(turns)
        out.append((v_d, turn, x, stable, dx))
    return out


# Rule T10's budgets and the searches' total, a tenth of lookahead.py's, for the open-loop
# comparison below: its random states mostly have no way into their turn, and both T10 passes then
# run to their totals (at the shipped budgets 69 such searches took 406 of the Python policy's 483 s
# on these inputs).  Scaled alike in both twins, the same code meets the same edges (checks cut,
# totals spent) sooner; the shipped budgets are compared by the closed-loop profiles above and
# test_the_native_budgets_are_the_python_ones.
SCALED_BUDGETS = {"ENTRY_BUDGET": 10_000, "ENTRY_RETRY_BUDGET": 1_000, "ESCAPE_NODE_BUDGET": 100_000}


@pytest.fixture(scope="module")
def scaled_controller(banks, tmp_path_factory) -> Path:
    """The default bank's native controller, compiled with SCALED_BUDGETS."""
    dest = tmp_path_factory.mktemp("scaled") / "GaitController.fmu"
    return native_rebuilt_with(banks["lookahead"]["fmu"], dest, {f"LA_{k}": f"{v}L" for k, v in SCALED_BUDGETS.items()})


def _scale_python_budgets(monkeypatch) -> None:
    """SCALED_BUDGETS in the Python twin (gait_policy imports the check budgets by name)."""
    from gait_controller.policy import lookahead

    for name, value in SCALED_BUDGETS.items():
        monkeypatch.setattr(lookahead, name, value)
        if hasattr(gait_policy, name):
            monkeypatch.setattr(gait_policy, name, value)


def test_the_native_budgets_are_the_python_ones():
    """Every constant of native/lookahead.h and gait_policy.h that names its Python twin has its
    value (the budgets above included: the open-loop test scales them, so it would not see them
    differ)."""
    from gait_controller.policy import lookahead

    native = Path(__file__).parent.parent / "native"
    seen = set()
    for header, module, prefix in (("lookahead.h", lookahead, "lookahead"), ("gait_policy.h", gait_policy, "policy")):
        text = (native / header).read_text(encoding="utf-8")
        pairs = re.findall(r"#define (\w+) ([-\d.e]+)L?\s*/\* " + prefix + r"\.(\w+)", text)
        for c_name, value, py_name in pairs:
            assert float(value) == getattr(module, py_name), (header, c_name, value, py_name)
            seen.add(py_name)
    assert {*SCALED_BUDGETS, "ESCAPE_BUDGET", "NODE_BUDGET", "TURN_HORIZON", "FALL_MEMORY", "TOLERANCE_BUDGET"} <= seen, seen


@pytest.mark.parametrize("policy_name", ["lookahead", "adaptive"])
def test_native_equals_python_on_random_turning_inputs(banks, scaled_controller, monkeypatch, policy_name):
    """Open loop: the knife-edge and random boundaries of tests/test_native_policy.py with turns
    held and changed (falls, repeats, standstills, failures and repairs, v_d = 0); the look-ahead
    at SCALED_BUDGETS in both twins."""
    path = banks[policy_name]["fmu"]
    if policy_name == "lookahead":
        path = scaled_controller
        _scale_python_budgets(monkeypatch)
    policy = _policy(banks, policy_name)
    rng = random.Random(5)
    inputs = _with_turns(rng, _knife_edge_inputs(random.Random(7), 250)) + _with_turns(rng, _random_inputs(random.Random(11), 250))
    seen = _compare(path, policy, inputs)
    c = policy.counts
    assert len(seen["turns"]) >= 6, seen
    # a turning cell's network decided (adaptive); the look-ahead, whose turns here mostly come with a
    # failure believed, walks them by T10's ways and R8's plans instead (its profiles above check
    # the turning cells: turn-changes, turn-sweep)
    if policy_name == "adaptive":
        assert len(seen["cells"]) >= 2, seen
    assert c["network"] > 20 and c["brace"] > 5 and c["stand"] > 0, c
    assert 10 < seen["failed"] < 490, seen
    if policy_name == "lookahead":
        assert c["plan"] + c["recover"] > 5, c


def test_straight_walks_ignore_the_turning_networks(banks):
    """kappa = 0 plays the straight cell only: with the turning networks and the table in the bank
    a straight walk (a leg failing and repaired) is decided exactly as with the bank from before
    turning, native and Python alike."""
    straight = [(s, v, 0.0, leg) for s, v, _, leg in PROFILES["leg-failure-while-turning"]]
    runs = []
    for name in ("lookahead", "straight"):
        policy = _policy(banks, name, _Driven)
        seen = _compare(banks[name]["fmu"], policy, _profile_inputs(policy, straight, {"falls": 0}))
        runs.append(seen["decisions"])
    assert runs[0] == runs[1]
    assert len({d[-1] for d in runs[0]}) > 1  # not only the networks decided (the failure)


@pytest.mark.parametrize(
    "change,text",
    [
        (lambda d: d["networks"][-1].update(failed_leg=2, turn=0.5),
         "the bank holds a network for failed leg 2 trained at turn 0.5; the policy plays failed-leg networks trained straight (turn 0) only"),
        (lambda d: d["networks"][0].__setitem__("turn", 1.5), "turn must be a number in [-1, 1], got 1.5"),
        (lambda d: d["networks"][0].__setitem__("turn", -2), "turn must be a number in [-1, 1], got -2"),
        (lambda d: d["networks"][0].__setitem__("turn", "left"), "turn must be a number in [-1, 1], got 'left'"),
        (lambda d: d["networks"][0].__setitem__("turn", True), "turn must be a number in [-1, 1], got True"),
        (lambda d: d["networks"][0].__setitem__("turn", None), "turn must be a number in [-1, 1], got None"),
        (lambda d: [n.__setitem__("turn", 0.25) for n in d["networks"] if not n.get("failed_leg")],
         "the bank holds no network for six working legs walking straight (turn 0)"),
        (lambda d: d.__setitem__("turn_limits", {"a": 1}), "'turn_limits' must be a list"),
        (lambda d: d["turn_limits"].__setitem__(2, [1, 0.5, 0.3]), "turn_limits[2]: expected a JSON object"),
        (lambda d: d["turn_limits"][0].__setitem__("failed_leg", 7), "turn_limits[0]: failed_leg must be a leg number 1..6, got 7"),
        (lambda d: d["turn_limits"][1].pop("failed_leg"), "turn_limits[1]: failed_leg must be a leg number 1..6, got None"),
        (lambda d: d["turn_limits"][3].__setitem__("turn", "x"), "turn_limits[3]: turn must be a number, got 'x'"),
        (lambda d: d["turn_limits"][3].pop("v_max"), "turn_limits[3]: v_max must be a number, got None"),
        (lambda d: d["turn_limits"][4].__setitem__("turn", 1.25), "turn_limits[4]: turn must lie in [-1, 1], got 1.25"),
        (lambda d: d["turn_limits"][5].__setitem__("v_max", 2), "turn_limits[5]: v_max must lie in [0, 1], got 2"),
        (lambda d: d["turn_limits"].append(dict(d["turn_limits"][0])), "turn_limits names a (failed_leg, turn) twice"),
    ],
    ids=["failed-leg-at-a-turn", "turn-too-big", "turn-int-too-small", "turn-a-string", "turn-a-bool", "turn-null", "no-straight-cell",
         "limits-not-a-list", "limit-not-an-object", "limit-leg-7", "limit-leg-missing", "limit-turn-a-string", "limit-v-missing",
         "limit-turn-too-big", "limit-v-too-big", "limit-twice"],
)
def test_a_turning_bank_the_native_policy_cannot_play_is_refused_as_python_refuses_it(banks, native_controller, tmp_path, change, text):
    """fmi2ExitInitializationMode fails naming the bad value in the words of the Python side (the
    pythonfmu controller's load: bank.py, then GaitPolicy)."""
    data = json.loads(banks["lookahead"]["path"].read_text(encoding="utf-8"))
    change(data)
    with FmuInstance(with_bank(native_controller, tmp_path / "GaitController.fmu", data), "c") as fmu:
        with pytest.raises(FmuCallError) as e:
            fmu.initialize({}, {"v_d": 0.5})
    msg = str(e.value)
    assert e.value.status == 3 and "weights resource is corrupt: " in msg and text in msg, msg
    assert _python_refusal(data) in msg, msg


@pytest.fixture(scope="module")
def native_controller(banks) -> Path:
    """The native controller of the default bank; each refusal case plays a copy with its bank
    as the resource (conftest_fmu.with_bank: the binary reads the resource at instantiation)."""
    return banks["lookahead"]["fmu"]


def test_a_bank_from_before_turning_still_loads(banks):
    """No network has a turn key, no table: the straight cell is the whole bank (test above: the
    same straight walk), and a turn is still played."""
    data = json.loads(banks["straight"]["path"].read_text(encoding="utf-8"))
    assert not any("turn" in n for n in data["networks"]) and "turn_limits" not in data
    with FmuInstance(banks["straight"]["fmu"], "c") as fmu:
        fmu.initialize({}, {"v_d": 0.5, "turn": 0.5})
        fmu.do_step(0.0, 1.0)
        got = fmu.get(["turn_cmd", "v_cmd", "decided_by"])
    # T2 caps six legs at 1 / 1.5 > 0.5 and T3 commands the turn asked for
    assert got["turn_cmd"] == 0.5 and got["v_cmd"] == 0.5 and got["decided_by"] != DECIDED_BY["stand"], got


# --- HexapodWalk.fmu and the FMU state ------------------------------------------------------

WALK = PROFILES["turn-changes"][:4] + PROFILES["leg-failure-while-turning"]


def _external(profile):
    """Per gait step (k = 0, 1, ...): the outside world's inputs v_d, turn, leg_ok_i."""
    for steps, v_d, turn, leg in profile:
        for _ in range(steps):
            yield {"v_d": v_d, "turn": turn, **{f"leg_ok_{i}": i != leg for i in LEGS}}


@pytest.fixture(scope="module")
def native_turning(default_native):
    """The native FMUs of the default bank (the session's, tests/conftest.py)."""
    return default_native


def _pair_walk(paths, profile) -> list[dict]:
    """The native pair, Gauss-Seidel with the controller first at h = T (DESIGN 5), the wiring of
    fmu_src/wiring.py; per gait step every output of both."""
    from fmu_src.wiring import CONNECTIONS, CONTROLLER as C, PLANT as P

    c, p = FmuInstance(paths["GaitController"], "controller"), FmuInstance(paths["HexapodPlant"], "plant")
    out = []
    try:
        c.initialize({}, {"v_d": 0.0})
        p.initialize({}, {})
        c_out, p_out = c.names("output"), p.names("output")
        plant = p.get(p_out)
        for k, ext in enumerate(_external(profile)):
            c.set({"v_d": ext["v_d"], "turn": ext["turn"], **{inp: plant[o] for s, o, d, inp in CONNECTIONS if d == C}})
            c.do_step(float(k), 1.0)
            ctl = c.get(c_out)
            p.set({**{n: v for n, v in ext.items() if n.startswith("leg_ok_")}, **{inp: ctl[o] for s, o, d, inp in CONNECTIONS if d == P}})
            p.do_step(float(k), 1.0)
            plant = p.get(p_out)
            out.append({**ctl, **plant})
    finally:
        c.close()
        p.close()
    return out


def _hex(values: dict) -> dict:
    return {n: v.hex() if isinstance(v, float) else v for n, v in values.items()}


@pytest.mark.parametrize("h", [1.0, 0.5])
def test_hexapod_walk_fmu_walks_the_native_pairs_turning_walk(native_turning, h):
    want = _pair_walk(native_turning, WALK)
    walk = FmuInstance(native_turning["HexapodWalk"], "walk")
    got = []
    try:
        walk.initialize({}, {"v_d": 0.0})
        names = walk.names("output")
        spg = round(1.0 / h)
        for k, ext in enumerate(_external(WALK)):
            walk.set(ext)
            for j in range(spg):
                walk.do_step((k * spg + j) * h, h)
            got.append(walk.get(names))
    finally:
        walk.close()
    assert len(got) == len(want) == sum(s for s, *_ in WALK)
    compared = [n for n in names if n in want[0]]
    assert {"turn_cmd", "v_cmd", "heading", "world_x", "world_y", "decided_by", "p_1", "x"} <= set(compared), compared
    for k, (a, b) in enumerate(zip(got, want), start=1):
        assert _hex({n: a[n] for n in compared}) == _hex({n: b[n] for n in compared}), f"h = {h} T: gait step {k} differs"
    # Teeth: it turned both ways (turn_cmd followed turn), with leg 3 lost at T2's rear-leg turn
    # speeds (0.12 at 0.25, 0.08 at -0.5; no step on the spot: at the fastest speeds, 0.16 and 0.11,
    # T10's ways into them took two at -1 and one at +1), the leg failure made a fall, and where
    # leg 3's loss at 0.33 left it stuck at 0.25 it walked straight (T9) instead of standing braced.
    assert {b["turn_cmd"] for b in want} == {0.0, 0.25, 0.5, -0.5}
    assert {(0.12, 0.25), (0.08, -0.5)} <= {(b["v_cmd"], b["turn_cmd"]) for b in want}
    assert (want[161]["turn_cmd"], want[161]["v_cmd"], want[161]["decided_by"]) == (0.0, 0.25, 3)
    assert not any(b["decided_by"] == 4 for b in want[100:])  # no brace after the loss
    assert max(abs(b["heading"]) for b in want) > 0.3 and want[-1]["falls"] > 0, want[-1]


def test_fmu_state_carries_the_turn_of_the_last_decision(banks):
    """Saved while turning right after a change of turn (R9's steady test and R2 read the last
    decision's turn), the controller's state restored, and deserialised into a fresh instance,
    decides on as the uninterrupted controller does, and as the Python policy does."""
    path = banks["lookahead"]["fmu"]
    policy = _policy(banks, "lookahead", _Driven)
    stats = {"falls": 0}
    inputs = []
    for v_d, turn, x, stable, dx in _profile_inputs(policy, PROFILES["leg-failure-while-turning"], stats):
        inputs.append((v_d, turn, x, stable, dx))
        policy.decide(v_d, x, stable, dx, turn)  # drives the plant of the profile
    cut = 100  # 40 steps at 0.25, leg 3 lost for 60: the turn changes to -0.5 at the cut
    names = ["p_1", "p_2", "p_3", "p_4", "p_5", "p_6", "rule_count", "v_cmd", "turn_cmd", "decided_by"]

    def run(fmu, first, last):
        out = []
        for k in range(first, last):
            v_d, turn, x, stable, dx = inputs[k]
            fmu.set({"v_d": v_d, "turn": turn, **{f"leglim_{i}": v for i, v in zip(LEGS, x)}, "stable": stable, "dx": dx})
            fmu.do_step(float(k), 1.0)
            out.append(_hex(fmu.get(names)))
        return out

    a, b = FmuInstance(path, "a"), FmuInstance(path, "b")
    try:
        a.initialize({})
        b.initialize({})
        first = run(a, 0, cut)
        state = a.get_state()
        blob = a.serialize_state(state)
        after = run(a, cut, len(inputs))
        a.set_state(state)
        assert run(a, cut, len(inputs)) == after
        b.set_state(b.deserialize_state(blob))
        assert run(b, cut, len(inputs)) == after
    finally:
        a.close()
        b.close()
    expected = [_hex({**{f"p_{i}": s for i, s in zip(LEGS, d[0])}, "rule_count": d[1], "v_cmd": d[2], "turn_cmd": d[3],
                      "decided_by": DECIDED_BY[d[4]]}) for d in policy.decisions]
    assert first + after == expected
