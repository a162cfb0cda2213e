"""The native GaitController plays the bank's policy as the pythonfmu controller does (issue 5 bank
through the issue 6 build): native/gait_policy.c is the twin of gait_controller/policy/gait_policy.py (modes
``nearest``, ``adaptive`` and ``lookahead``: rules R1-R10, failed-leg inference, fall memory, the
look-ahead's model state; DESIGN 4-5), native/lookahead.c the twin of gait_controller/policy/lookahead.py
(its model: hexapod_plant.c's hex_transition, the plant's own step), reads the bank's ``policy``
and per-network ``failed_leg`` fields, keeps the policy's memory in the FMU state, and refuses a
policy it does not know.

The session's default build (tests/conftest.py) serves the lookahead bank, pythonfmu and native;
the same networks with ``"policy": "adaptive"`` give the adaptive bank: its pythonfmu FMUs are
built here, its native controller is the session's with that bank as its resource (the binary
reads the bank when instantiated), so the module compiles nothing but `hexgait run --native`'s
build from a folder without native FMUs.
"""

from __future__ import annotations

import json
import math
import random
import shutil
from pathlib import Path

import pytest
from conftest_fmu import state_roundtrip_after_leg_failure, with_bank

from fmu_src.packaging import build_fmus
from gait_controller.policy import lookahead
from gait_controller.core.bank import BankError, bank_from_dict, bank_policy, load_bank
from gait_controller.policy.lookahead import KinematicModel
from gait_controller.policy.gait_policy import DECIDED_BY, GaitPolicy, PolicyError
from plant_models.hexapod import HexapodPlant, transition
from scenarios.master import FmuCallError, FmuInstance
from scenarios.scenario import library_dir, load_scenario

ROOT = Path(__file__).resolve().parents[1]
LEGS = range(1, 7)
FAILURES = [f"leg-failure-{i}" for i in range(1, 7)]
ISSUE5 = ["speed-steps", "speed-continuous-ramp"] + FAILURES
LOOKAHEAD_SCENARIOS = ["speed-steps", "speed-continuous-ramp", "speed-ramp"] + FAILURES
POLICIES = ("lookahead", "adaptive")


@pytest.fixture(scope="module")
def build(default_build, tmp_path_factory):
    """Per policy: the pythonfmu and native FMUs (each pair in one folder), the bank and its file."""
    d = tmp_path_factory.mktemp("native_policy")
    data = json.loads(default_build.bank_path.read_text(encoding="utf-8"))
    assert data["policy"] == "lookahead", "the default bank of `hexgait build` plays lookahead"
    out = {"lookahead": {"py": default_build.pythonfmu, "native": default_build.native}}
    for policy in POLICIES[1:]:
        path = d / f"bank-{policy}.json"
        path.write_text(json.dumps({**data, "policy": policy}), encoding="utf-8")
        (d / policy / "native").mkdir(parents=True)
        nat = {"GaitController": with_bank(default_build.native["GaitController"], d / policy / "native" / "GaitController.fmu", path),
               "HexapodPlant": Path(shutil.copy2(default_build.native["HexapodPlant"], d / policy / "native"))}
        out[policy] = {"py": build_fmus(d / policy / "py", path), "native": nat}
    for policy in POLICIES:
        out[policy]["bank_path"] = path = default_build.bank_path if policy == "lookahead" else d / f"bank-{policy}.json"
        out[policy]["bank"] = load_bank(path)
        assert out[policy]["bank"].policy == policy
    return out


def _assert_same_records(name, nat, py, steps):
    assert len(nat.steps) == len(py.steps) == steps
    for a, b in zip(nat.steps, py.steps):
        assert a == b and a.to_message() == b.to_message(), f"{name}: gait step {a.step} differs"
        assert a.x.hex() == b.x.hex() and [v.hex() for v in a.leglim] == [v.hex() for v in b.leglim]
    assert [(c.name, c.ok) for c in nat.checks] == [(c.name, c.ok) for c in py.checks]


def _scenario_runs(build, library_run, policy, name):
    """The scenario, its run on the native pair and on the pythonfmu pair of ``policy``'s bank
    (conftest.library_run: the pythonfmu run of the default build is tests/test_adaptation.py's too)."""
    sc = load_scenario(library_dir() / f"{name}.toml")
    return sc, library_run(build[policy]["native"]["GaitController"].parent, name), library_run(build[policy]["py"]["GaitController"].parent, name)


@pytest.mark.parametrize("name", LOOKAHEAD_SCENARIOS)
def test_lookahead_scenario_native_equals_pythonfmu_stroke_for_stroke(build, library_run, name):
    """The default (lookahead) bank: every per-step record (strokes, rule_count, reward, plant
    outputs, x to the bit) of the native run equals the pythonfmu run's.  The expectations of the
    scenario files are not asserted here (tests/test_native_scenarios.py does), only the two
    controllers against each other."""
    sc, nat, py = _scenario_runs(build, library_run, "lookahead", name)
    _assert_same_records(name, nat, py, sc.steps)
    # Teeth: the native controller plays lookahead, not adaptive: the same scenario with the
    # adaptive bank walks differently (strokes or rule_count at some step).
    adaptive = library_run(build["adaptive"]["native"]["GaitController"].parent, name)
    assert [(s.stance, s.rule_count) for s in nat.steps] != [(s.stance, s.rule_count) for s in adaptive.steps], name


@pytest.mark.parametrize("name", ISSUE5)
def test_issue5_scenario_native_equals_pythonfmu_stroke_for_stroke(build, library_run, name):
    """The adaptive bank: every per-step record (strokes, rule_count, reward, plant outputs, x to
    the bit) is the same.  (Measured when this was written: the previous native controller,
    nearest network among all, differed from pythonfmu in 7 of these 8 scenarios, from step 1 in
    leg-failure-1, -3, -4, -6.)"""
    sc, nat, py = _scenario_runs(build, library_run, "adaptive", name)
    _assert_same_records(name, nat, py, sc.steps)
    if name.startswith("leg-failure-"):
        # Teeth: the policy's own decisions show: a brace (rule_count 0 while v_d > 0) or a
        # network trained for the failed leg.
        leg = int(name.rsplit("-", 1)[1])
        failed = {r.network.rule_count for r in build["adaptive"]["bank"] if r.failed_leg == leg}
        assert any(s.rule_count == 0 and s.v_d > 0 for s in nat.steps) or failed & {s.rule_count for s in nat.steps}


def _random_inputs(rng: random.Random, n: int) -> list[tuple]:
    """Inputs that exercise every rule: repeated leg positions (R4 hits), falls, standstills with
    unchanged legs, full-travel legs after stable steps (R2 failure and repair), v_d = 0."""
    grid = [0.0, 0.1, 0.25, 0.4, 0.5, 0.6, 0.75, 0.9, 1.0]
    pool = [[rng.choice(grid) for _ in LEGS] for _ in range(40)]
    speeds = [0.0, 0.05, 0.2, 0.33, 0.45, 0.5, 0.6, 0.8, 0.9, 1.0]
    out, x = [], pool[0]
    for _ in range(n):
        r = rng.random()
        if r < 0.15:
            pass  # the same legs again (a fall or a standstill leaves them unchanged)
        elif r < 0.75:
            x = rng.choice(pool)
        else:
            x = [rng.random() if rng.random() < 0.7 else 1.0 for _ in LEGS]
        stable = rng.random() < 0.75
        dx = 0.0 if rng.random() < 0.3 else rng.choice([0.1, 0.33, rng.random()])
        v_d = rng.choice(speeds) if rng.random() < 0.1 else (out[-1][0] if out else 0.5)
        out.append((v_d, list(x), stable, dx))
    return out


def test_native_adaptive_policy_equals_policy_py_decision_for_decision(build):
    """Adaptive bank, 3000 synthetic boundaries, far more falls, repeats and failures than a scenario: the native
    controller's strokes and rule_count equal GaitPolicy.decide's at each one (R1-R6, FALL_MEMORY
    eviction and FORGET_AFTER included).  The 40 repeated leg positions make R4 meet remembered
    pairs at every age: FORGET_AFTER = 39 or 41 in the C code fails this test (checked)."""
    path = build["adaptive"]["native"]["GaitController"]
    records = sorted(build["adaptive"]["bank"], key=lambda r: r.v_d)
    policy = GaitPolicy(records, "adaptive")
    inputs = _random_inputs(random.Random(11), 3000)
    with_failure = _compare_decisions(path, policy, inputs)
    c = policy.counts
    # Teeth: every kind of decision happened, and R4 filled and overflowed its memory.
    assert c["network"] > 500 and c["brace"] > 300 and c["stand"] > 50 and c["alternative"] > 50, c
    assert len(policy.get_state()["fell"]) == 64
    assert 100 < with_failure < 2900, with_failure  # R2 both believed a failure and saw repairs


def _compare_decisions(fmu_path, policy: GaitPolicy, inputs) -> int:
    """Feed each (v_d, x, stable, dx) to the native controller and to policy.decide; the strokes,
    rule_count, v_cmd and decided_by must be equal at every boundary.  Returns the decisions with a believed failure."""
    fmu = FmuInstance(fmu_path, "controller")
    with_failure = 0
    try:
        fmu.initialize({})
        names = fmu.names("output")
        for k, (v_d, x, stable, dx) in enumerate(inputs):
            fmu.set({"v_d": v_d, **{f"leglim_{i}": v for i, v in zip(LEGS, x)}, "stable": stable, "dx": dx})
            fmu.do_step(float(k), 1.0)
            got = fmu.get(names)
            d = policy.decide(v_d, x, stable, dx)
            with_failure += d.failed_leg is not None
            assert [got[f"p_{i}"] for i in LEGS] == list(d.stance), f"boundary {k}: strokes differ ({d})"
            assert got["rule_count"] == d.rule_count, f"boundary {k}: rule_count differs ({d})"
            # the commanded speed bit for bit, and who decided (issue 10)
            assert got["v_cmd"].hex() == float(d.v_cmd).hex(), f"boundary {k}: v_cmd differs ({d})"
            assert got["decided_by"] == DECIDED_BY[d.source], f"boundary {k}: decided_by differs ({d})"
    finally:
        fmu.close()
    return with_failure


@pytest.fixture
def budget_spent(monkeypatch):
    """Records per look-ahead decision whether the Python search ran out of NODE_BUDGET."""
    spent = []
    choose = lookahead.Search.choose

    def recording(self, *args, **kwargs):
        found = choose(self, *args, **kwargs)
        spent.append(self.budget <= 0)
        return found

    monkeypatch.setattr(lookahead.Search, "choose", recording)
    return spent


def _knife_edge_inputs(rng: random.Random, n: int) -> list[tuple]:
    """Open-loop boundaries on the look-ahead's edges: speeds at the horizon's steps (1/k and one
    ulp either side), leg positions at the speed's travel (v, one ulp and DX_TOLERANCE either side),
    at 0 and 1; repeats (falls leave the legs unchanged), falls, standstills, full travel after a
    stable step (failure and repair for R2), v_d = 0."""
    speeds = [0.1, 0.2, 0.25, 1 / 3, 0.4, 0.5, 0.6, 0.9, 1.0]
    speeds += [math.nextafter(v, 0.0) for v in speeds] + [math.nextafter(v, 1.0) for v in speeds[:-1]]
    out, x, v_d = [], [0.5] * 6, 0.5
    for _ in range(n):
        if rng.random() < 0.08:
            v_d = rng.choice(speeds + [0.0])
        v = v_d or 0.5
        edge = [v, math.nextafter(v, 0.0), math.nextafter(v, 1.0), v - 1e-9, v - 2e-9, v + 1e-9, 2 * v, 1.0, 0.0, 1.0 - v]
        r = rng.random()
        if r < 0.2:
            pass  # the same legs again
        elif r < 0.6:
            x = [min(1.0, max(0.0, rng.choice(edge))) if rng.random() < 0.6 else x[j] for j in range(6)]
        else:
            x = [min(1.0, k * v) if rng.random() < 0.8 else 1.0 for k in (rng.randrange(0, 12) for _ in range(6))]
        stable = rng.random() < 0.8
        dx = 0.0 if rng.random() < 0.3 else rng.choice([v, rng.random()])
        out.append((v_d, list(x), stable, dx))
    return out


def _closed_loop_inputs(policy: GaitPolicy, rng: random.Random, n: int):
    """Boundaries of a walk on the Python plant that the Python policy itself drives, with speed
    changes, legs failing and repaired, and now and then the plant put into a random reachable
    configuration (the controller then meets a state it did not predict).  Yields the inputs the
    controller sees; the caller's policy.decide call is what drives the plant."""
    plant = HexapodPlant()
    speeds = [0.1, 0.2, 0.33, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.25, 0.45]
    v_d, stable, dx = 0.5, True, 0.0
    for k in range(n):
        r = rng.random()
        if r < 0.04:
            v_d = rng.choice(speeds)
        elif r < 0.07:
            leg = rng.randrange(6)
            plant.leg_ok = [j != leg for j in range(6)] if rng.random() < 0.7 else [True] * 6
        elif r < 0.08:
            stance = [rng.random() < 0.7 for _ in range(6)]
            plant.set_state([rng.choice([0.0, 0.1, 0.3, 0.5, 0.9]) if s else 1.0 for s in stance], stance)
        x = list(plant.leglim)
        yield v_d, x, stable, dx
        res = plant.step(policy.last_stance, policy.last_v_cmd)  # the plant walks at v_cmd
        stable, dx = res.stable, res.dx


class _Driven(GaitPolicy):
    """GaitPolicy that keeps its last strokes for the closed loop."""

    def decide(self, *args, **kwargs):
        d = super().decide(*args, **kwargs)
        self.last_stance, self.last_v_cmd = d.stance, d.v_cmd
        self.capped = getattr(self, "capped", 0) + (d.v_cmd < args[0])  # R2's speed cap in use
        return d


def test_native_lookahead_policy_equals_policy_py_on_knife_edges(build, budget_spent):
    """Lookahead bank, open loop: 500 boundaries on the search's edges (horizon steps, the good
    step's DX_TOLERANCE, legs with exactly the travel a step needs), plus falls, repeats and
    failures: the native strokes and rule_count equal GaitPolicy.decide's at each one."""
    path = build["lookahead"]["native"]["GaitController"]
    records = sorted(build["lookahead"]["bank"], key=lambda r: r.v_d)
    policy = GaitPolicy(records, "lookahead", KinematicModel(transition))
    with_failure = _compare_decisions(path, policy, _knife_edge_inputs(random.Random(7), 500))
    c = policy.counts
    # Teeth: every kind of decision, R2 beliefs, and searches cut by NODE_BUDGET.
    assert c["network"] > 20 and c["plan"] > 5 and c["recover"] > 5 and c["brace"] > 5 and c["stand"] > 5, c
    assert c["alternative"] > 0 and c["probe"] > 0, c
    assert 20 < with_failure < 480, with_failure
    assert sum(budget_spent) >= 1, sum(budget_spent)


def test_native_lookahead_policy_equals_policy_py_on_random_inputs(build, budget_spent):
    """Lookahead bank, open loop: the adaptive fuzz's 500 random boundaries (repeated leg
    positions, falls, standstills, failures and repairs, v_d = 0)."""
    path = build["lookahead"]["native"]["GaitController"]
    records = sorted(build["lookahead"]["bank"], key=lambda r: r.v_d)
    policy = GaitPolicy(records, "lookahead", KinematicModel(transition))
    with_failure = _compare_decisions(path, policy, _random_inputs(random.Random(11), 500))
    c = policy.counts
    assert c["network"] > 20 and c["recover"] > 20 and c["brace"] > 20 and c["stand"] > 5, c
    assert 10 < with_failure < 490, with_failure
    assert sum(budget_spent) >= 1, sum(budget_spent)


def test_native_lookahead_policy_equals_policy_py_in_closed_loop(build):
    """Lookahead bank, closed loop: 1500 boundaries of a walk on the plant driven by the Python
    policy, with speed changes, legs failing and repaired (falls follow) and jumps to random
    configurations; the native controller, fed the same inputs, decides the same at each one."""
    path = build["lookahead"]["native"]["GaitController"]
    records = sorted(build["lookahead"]["bank"], key=lambda r: r.v_d)
    policy = _Driven(records, "lookahead", KinematicModel(transition))
    inputs = _closed_loop_inputs(policy, random.Random(3), 1500)
    seen = []

    def recorded():
        for item in inputs:
            seen.append(item)
            yield item

    with_failure = _compare_decisions(path, policy, recorded())
    c = policy.counts
    assert len(seen) == 1500
    # (no R10 probe here: a probe needs the robot stuck where it stood, and these braces move it;
    # the knife-edge test above has probes)
    assert c["network"] > 500 and c["plan"] + c["recover"] > 10 and c["brace"] > 0, c
    assert sum(not st for _, _, st, _ in seen) > 10, "falls happened"
    assert with_failure > 100, with_failure
    assert policy.capped > 50, policy.capped  # the plant walked at a failure's capped speed


@pytest.mark.parametrize("policy", POLICIES)
def test_native_fmu_state_holds_the_policy_memory_mid_recovery(build, policy):
    """fmi2Get/SetFMUstate and the serialised state carry the native policy's memory (believed
    failed leg, known falls, the look-ahead's model state and prediction): saved right after
    leg 1 failed, the run after a restore (and in a fresh instance from the bytes) equals the run
    after the save, and equals pythonfmu's."""
    runs = {name: state_roundtrip_after_leg_failure(build[policy][name], v_d=0.33, leg=1, after=5) for name in ("native", "py")}
    assert runs["native"] == runs["py"]
    # Teeth: after the restore the network serving leg 1 decides; a state without the policy's
    # belief would play the six-legged network R1 picks.  (Saved 5 steps after the failure: at the
    # 5th the look-ahead plays a six-legged network's command, vetted with leg 1 believed out, on
    # the way R9's step that cannot fall under any explanation of the loss's fall took.)
    bank = build[policy]["bank"]
    leg1 = next(r for r in bank if r.failed_leg == 1).network.rule_count
    six = next(r for r in sorted(bank, key=lambda r: r.v_d) if r.failed_leg is None and r.v_d >= 0.33).network.rule_count
    counts = {s["controller"]["rule_count"] for s in runs["native"]}
    assert leg1 in counts and (leg1 == six or six not in counts), (leg1, six, counts)


def _python_refusal(data: dict) -> str:
    """What the Python side (bank.py + policy.py, as the pythonfmu controller loads them) says."""
    try:
        records = sorted(bank_from_dict(data, "@@"), key=lambda r: r.v_d)
        name = bank_policy(data, "@@")
        GaitPolicy(records, name, KinematicModel(transition) if name == "lookahead" else None)
    except (BankError, PolicyError) as e:
        return str(e).replace("@@: ", "")
    raise AssertionError("the Python side accepts this bank")


@pytest.mark.parametrize(
    "change,text",
    [
        (lambda d: d.__setitem__("policy", "zigzag"), "unknown policy 'zigzag' (known: nearest, adaptive, lookahead)"),
        (lambda d: d.__setitem__("policy", "nearest"), "but policy 'nearest' cannot use it"),
        (lambda d: d["networks"][-1].__setitem__("failed_leg", 7), "failed_leg must be a leg number 1..6, got 7"),
        (lambda d: d.__setitem__("networks", [n for n in d["networks"] if n.get("failed_leg")]), "the bank holds no network for six working legs"),
    ],
    ids=["unknown-policy", "nearest-with-failed-legs", "bad-failed-leg", "no-six-legged-network"],
)
def test_a_bank_the_native_policy_cannot_play_is_refused_naming_why(build, tmp_path, change, text):
    """fmi2ExitInitializationMode returns fmi2Error and the log names the bad value (DESIGN 6),
    in the words of the Python side for the same bank."""
    data = json.loads(Path(build["lookahead"]["bank_path"]).read_text(encoding="utf-8"))
    change(data)
    with FmuInstance(with_bank(build["lookahead"]["native"]["GaitController"], tmp_path / "GaitController.fmu", data), "c") as fmu:
        with pytest.raises(FmuCallError) as e:
            fmu.initialize({}, {"v_d": 0.5})
    msg = str(e.value)
    assert e.value.status == 3 and "fmi2ExitInitializationMode" in msg
    assert "weights resource is corrupt: " in msg and text in msg, msg
    assert _python_refusal(data) in msg, msg


def test_hexgait_run_native_plays_the_same_bank_as_the_default_run(copy_default_build, default_build):
    """`hexgait run --native` builds the native FMUs from the default (lookahead) bank, the one the
    pythonfmu FMUs carry: the same scenario gives the same steps either way.  In a copy of the
    default build without native/: the run builds it, byte for byte the session's native build."""
    from scenarios.runner import run_with_fmus

    d = copy_default_build("run_native", native=False)
    assert not (d / "native").exists()
    sc = load_scenario(library_dir() / "leg-failure-1.toml")
    py = run_with_fmus(sc, None, d, progress=False)
    nat = run_with_fmus(sc, None, d, progress=False, native=True)
    assert py.ok and nat.ok
    for model, path in default_build.native.items():
        assert (d / "native" / f"{model}.fmu").read_bytes() == path.read_bytes(), model
    assert [json.dumps(s.__dict__, sort_keys=True, default=list) for s in nat.steps] == [
        json.dumps(s.__dict__, sort_keys=True, default=list) for s in py.steps
    ]
