"""The native GaitController plays the bank's policy as the pythonfmu controller does (issue 5 bank
through the issue 6 build): native/gait_policy.c is the twin of gait_controller/policy.py (modes
``nearest`` and ``adaptive``, rules R1-R6, failed-leg inference, fall memory; DESIGN 4-5), reads
the bank's ``policy`` and per-network ``failed_leg`` fields, keeps the policy's memory in the FMU
state, and refuses a policy it does not know.

One build of the default (adaptive) bank serves the module: the cached one of
gait_controller.bankbuild_adapt in build/cache when present (as ``hexgait build`` leaves it), so
the module costs two FMU builds and the runs, not a training.
"""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest
from conftest_fmu import state_roundtrip_after_leg_failure

from fmu_src.packaging import build_fmus
from gait_controller.bank import BankError, bank_from_dict, bank_policy, load_bank
from gait_controller.bankbuild_adapt import build_adaptive_bank
from gait_controller.nativebuild import CONTROLLER, build_native, build_native_fmu
from gait_controller.policy import GaitPolicy, PolicyError
from scenarios.master import FmuCallError, FmuInstance
from scenarios.runner import FmuCoSimulation, run_scenario
from scenarios.scenario import library_dir, load_scenario

ROOT = Path(__file__).resolve().parents[1]
LEGS = range(1, 7)
ISSUE5 = ["speed-steps", "speed-continuous-ramp"] + [f"leg-failure-{i}" for i in range(1, 7)]


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    d = tmp_path_factory.mktemp("native_policy")
    from conftest_fmu import adaptive_bank_cache

    bank = build_adaptive_bank(None, adaptive_bank_cache(tmp_path_factory), progress=False)
    py = build_fmus(d / "py", bank.path)
    nat = build_native(d / "native", bank.path)
    return {"py": py, "native": nat, "bank": load_bank(bank.path), "bank_path": bank.path}


def _run(paths, sc):
    cosim = FmuCoSimulation(paths["GaitController"].parent, sc.algorithm, sc.gait_period, sc.step_size, sc.learning, sc.seed)
    return run_scenario(sc, cosim)


@pytest.mark.parametrize("name", ISSUE5)
def test_issue5_scenario_native_equals_pythonfmu_stroke_for_stroke(build, name):
    """Every per-step record (strokes, rule_count, reward, plant outputs, x to the bit) is the same.
    (Measured when this was written: the previous native controller, nearest network among all,
    differed from pythonfmu in 7 of these 8 scenarios, from step 1 in leg-failure-1, -3, -4, -6.)"""
    assert build["bank"].policy == "adaptive"
    sc = load_scenario(library_dir() / f"{name}.toml")
    py = _run(build["py"], sc)
    nat = _run(build["native"], sc)
    assert len(nat.steps) == len(py.steps) == sc.steps
    for a, b in zip(nat.steps, py.steps):
        assert a == b and a.to_message() == b.to_message(), f"{name}: gait step {a.step} differs"
        assert a.x.hex() == b.x.hex() and [v.hex() for v in a.leglim] == [v.hex() for v in b.leglim]
    assert [(c.name, c.ok) for c in nat.checks] == [(c.name, c.ok) for c in py.checks]
    if name.startswith("leg-failure-"):
        # Teeth: the policy's own decisions show: a brace (rule_count 0 while v_d > 0) or a
        # network trained for the failed leg.
        leg = int(name.rsplit("-", 1)[1])
        failed = {r.network.rule_count for r in build["bank"] if r.failed_leg == leg}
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


def test_native_policy_equals_policy_py_decision_for_decision(build, tmp_path):
    """3000 synthetic boundaries, far more falls, repeats and failures than a scenario: the native
    controller's strokes and rule_count equal GaitPolicy.decide's at each one (R1-R6, FALL_MEMORY
    eviction and FORGET_AFTER included).  The 40 repeated leg positions make R4 meet remembered
    pairs at every age: FORGET_AFTER = 39 or 41 in the C code fails this test (checked)."""
    path = build_native_fmu(CONTROLLER, tmp_path, build["bank_path"])
    records = sorted(build["bank"], key=lambda r: r.v_d)
    policy = GaitPolicy(records, "adaptive")
    inputs = _random_inputs(random.Random(11), 3000)
    fmu = FmuInstance(path, "controller")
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
    finally:
        fmu.close()
    c = policy.counts
    # Teeth: every kind of decision happened, and R4 filled and overflowed its memory.
    assert c["network"] > 500 and c["brace"] > 300 and c["stand"] > 50 and c["alternative"] > 50, c
    assert len(policy.get_state()["fell"]) == 64
    assert 100 < with_failure < 2900, with_failure  # R2 both believed a failure and saw repairs


def test_native_fmu_state_holds_the_policy_memory_mid_recovery(build):
    """fmi2Get/SetFMUstate and the serialised state carry the native policy's memory (believed
    failed leg, known falls): saved right after leg 1 failed, the run after a restore (and in a
    fresh instance from the bytes) equals the run after the save, and equals pythonfmu's."""
    runs = {name: state_roundtrip_after_leg_failure(build[name], v_d=0.33, leg=1) for name in ("native", "py")}
    assert runs["native"] == runs["py"]
    # Teeth: after the restore the network serving leg 1 decides; a state without the policy's
    # belief would play the six-legged network R1 picks.
    bank = build["bank"]
    leg1 = next(r for r in bank if r.failed_leg == 1).network.rule_count
    six = next(r for r in sorted(bank, key=lambda r: r.v_d) if r.failed_leg is None and r.v_d >= 0.33).network.rule_count
    counts = {s["controller"]["rule_count"] for s in runs["native"]}
    assert leg1 in counts and (leg1 == six or six not in counts), (leg1, six, counts)


def _python_refusal(data: dict) -> str:
    """What the Python side (bank.py + policy.py, as the pythonfmu controller loads them) says."""
    try:
        records = sorted(bank_from_dict(data, "@@"), key=lambda r: r.v_d)
        GaitPolicy(records, bank_policy(data, "@@"))
    except (BankError, PolicyError) as e:
        return str(e).replace("@@: ", "")
    raise AssertionError("the Python side accepts this bank")


@pytest.mark.parametrize(
    "change,text",
    [
        (lambda d: d.__setitem__("policy", "zigzag"), "unknown policy 'zigzag' (known: nearest, adaptive)"),
        (lambda d: d.__setitem__("policy", "nearest"), "but policy 'nearest' cannot use it"),
        (lambda d: d["networks"][-1].__setitem__("failed_leg", 7), "failed_leg must be a leg number 1..6, got 7"),
        (lambda d: d.__setitem__("networks", [n for n in d["networks"] if n.get("failed_leg")]), "the bank holds no network for six working legs"),
    ],
    ids=["unknown-policy", "nearest-with-failed-legs", "bad-failed-leg", "no-six-legged-network"],
)
def test_a_bank_the_native_policy_cannot_play_is_refused_naming_why(build, tmp_path, change, text):
    """fmi2ExitInitializationMode returns fmi2Error and the log names the bad value (DESIGN 6),
    in the words of the Python side for the same bank."""
    data = json.loads(Path(build["bank_path"]).read_text(encoding="utf-8"))
    change(data)
    (tmp_path / "bank.json").write_text(json.dumps(data), encoding="utf-8")
    with FmuInstance(build_native_fmu(CONTROLLER, tmp_path, tmp_path / "bank.json"), "c") as fmu:
        with pytest.raises(FmuCallError) as e:
            fmu.initialize({}, {"v_d": 0.5})
    msg = str(e.value)
    assert e.value.status == 3 and "fmi2ExitInitializationMode" in msg
    assert "weights resource is corrupt: " in msg and text in msg, msg
    assert _python_refusal(data) in msg, msg


def test_hexgait_run_native_plays_the_same_bank_as_the_default_run(tmp_path_factory):
    """`hexgait run --native` builds the native FMUs from the default (adaptive) bank, the one the
    pythonfmu FMUs carry: the same scenario gives the same steps either way."""
    from conftest_fmu import default_build_dir

    from scenarios.runner import run_with_fmus

    d = default_build_dir(tmp_path_factory, "run_native")
    sc = load_scenario(library_dir() / "leg-failure-1.toml")
    py = run_with_fmus(sc, None, d, progress=False)
    nat = run_with_fmus(sc, None, d, progress=False, native=True)
    assert py.ok and nat.ok
    assert (d / "native" / "GaitController.fmu").is_file()
    assert [json.dumps(s.__dict__, sort_keys=True, default=list) for s in nat.steps] == [
        json.dumps(s.__dict__, sort_keys=True, default=list) for s in py.steps
    ]
