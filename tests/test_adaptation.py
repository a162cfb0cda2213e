"""Issue 5 points 3-4 through the real FMUs: the speed-change and leg-failure scenarios of the library
run on GaitController.fmu + HexapodPlant.fmu built as `hexgait build` builds them (the adaptive
bank played by the lookahead policy), pass their expectations (the issue's goals: no fall and
dx = v_d within 3 steps of a speed change; after a leg failure no fall after a bounded recovery at
the best walkable speed), and equal the in-process stand-in step for step; the leg-failure
scenarios run at the best walkable speed of their failure (gait_controller.policy.optimal); the new
``expect.settle_within`` expectation is validated and evaluated.

The session's default build (tests/conftest.py: default bank + failed-leg networks) serves the module.
"""

from __future__ import annotations

import pytest

from gait_controller.core.bank import load_bank
from gait_controller.training.bankbuild_adapt import MIRROR
from gait_controller.policy.optimal import best_walkable_speed
from scenarios.runner import InProcessCoSimulation, evaluate, run_scenario, settle_times
from scenarios.scenario import ScenarioError, library_dir, load_scenario, loads_scenario
from scenarios.steps import make_step

ISSUE5 = ["speed-steps", "speed-continuous-ramp", "speed-ramp", "leg-failure"] + [f"leg-failure-{i}" for i in range(1, 7)]
LEGS = range(1, 7)


@pytest.fixture(scope="module")
def build(default_build):
    """The default build of the session (tests/conftest.py; only read here) and its bank."""
    return default_build.dir, load_bank(default_build.bank_path)


def test_the_default_build_carries_the_adaptive_bank_with_a_network_per_failed_leg(build):
    _d, bank = build
    assert bank.policy == "lookahead"
    failed = {r.failed_leg: r for r in bank if r.failed_leg is not None}
    assert sorted(failed) == [1, 2, 3, 4, 5, 6]
    mirrored = 0
    for leg, r in failed.items():
        assert r.v_d == best_walkable_speed(leg).v_d, f"leg {leg}: trained at {r.v_d}, not at its best walkable speed"
        scores = r.extra["scores"]
        # The serving network is the trial's winner: fewest falls, then most good steps.
        best = min(scores, key=lambda k: (scores[k]["falls"], -scores[k]["good_steps"]))
        assert r.extra["serving"] == best
        twin = failed[7 - leg]
        if r.extra["serving"] == twin.extra["serving"] == "learnt with the leg failed":
            # Mirror images (left <-> right): centre and weight columns swapped.
            assert twin.network.centres == [[c[MIRROR[j]] for j in range(6)] for c in r.network.centres]
            mirrored += 1
    assert mirrored >= 2, "legs 1 and 6 are served by mirror-image networks in the default build"


@pytest.mark.parametrize("name", ISSUE5)
def test_issue5_scenario_passes_through_the_fmus_and_equals_the_stand_in(build, library_run, name):
    d, bank = build
    sc = load_scenario(library_dir() / f"{name}.toml")
    fmu = library_run(d, name)
    stand_in = InProcessCoSimulation(bank)
    ref = run_scenario(sc, stand_in)
    assert fmu.ok, [(c.name, c.detail) for c in fmu.failed_checks]
    assert [s.to_message() for s in fmu.steps] == [s.to_message() for s in ref.steps]
    counts = stand_in.policy.counts
    # The learned networks make most decisions; the look-ahead's search (plan, recover), the
    # vetted brace and the repair probe the rest.
    assert counts["network"] >= 0.65 * sc.steps, counts
    if name == "leg-failure":
        # v_cmd (issue 10): with leg 3 believed out the plant is commanded that failure's best
        # walkable speed, 0.25.  The loss at 0.7 leaves a trap, which T7 leaves by two steps on the
        # spot (turn_cmd +1 where 0 is asked, decided_by 3); then it walks 0.25 (before T7 it stood
        # braced until the repair, its probes falling every 10 steps).
        out = [s for s in fmu.steps if 104 <= s.step < 201]
        assert {s.v_cmd for s in out} == {0.25}
        spins = [s for s in out if s.turn_cmd != 0.0]
        assert [(s.turn_cmd, s.decided_by) for s in spins] == [(1.0, 3), (1.0, 3)] and spins[-1].step <= 110, spins
        assert sum(s.dx == 0.25 for s in out) >= 85 and not any(s.decided_by == 5 for s in out)


@pytest.mark.parametrize("leg", LEGS)
def test_after_a_failure_the_robot_walks_at_the_best_walkable_speed_without_a_fall(build, library_run, leg):
    """Issue 5 point 4: no fall after a bounded recovery, dx >= 0.9 v_best (here: = v_best)."""
    d, _bank = build
    sc = load_scenario(library_dir() / f"leg-failure-{leg}.toml")
    best = best_walkable_speed(leg).v_d
    assert sc.v_d_at(1) == best
    run = library_run(d, f"leg-failure-{leg}")
    fail_at = sc.faults[0][0]
    after = [s for s in run.steps if s.step >= fail_at]
    bad = [s.step for s in after if not (s.stable and abs(s.dx - best) <= 1e-9)]
    recovered = (bad[-1] - fail_at + 1) if bad else 0
    assert recovered <= 10, f"leg {leg}: still not walking {recovered} steps after the failure"
    assert sum(not s.stable for s in after) <= 2
    tail = [s for s in after if s.step > fail_at + recovered]
    assert all(s.stable for s in tail)
    assert sum(s.dx for s in tail) / len(tail) >= 0.9 * best


def test_speed_steps_settle_within_three_steps_of_every_change_without_a_fall(build, library_run):
    """Issue 5 point 3: after every change of v_d, dx = v_d from the third step on at the latest."""
    d, _bank = build
    sc = load_scenario(library_dir() / "speed-steps.toml")
    run = library_run(d, "speed-steps")
    times = settle_times(sc, run.steps)
    assert len(times) == 16
    assert all(t is not None and t <= 3 for _c, t in times), times
    assert run.steps[-1].falls == 0


def test_without_the_look_ahead_the_same_networks_fall_at_speed_changes(build):
    """Teeth for R7-R8: the very bank played by the adaptive policy (no model) falls in the speed
    scenarios and does not settle within 3 steps; the look-ahead is what makes zero falls."""
    _d, bank = build
    sc = load_scenario(library_dir() / "speed-steps.toml")
    plain = run_scenario(sc, InProcessCoSimulation(bank, policy="adaptive"))
    looked = run_scenario(sc, InProcessCoSimulation(bank, policy="lookahead"))
    assert plain.steps[-1].falls >= 1 and looked.steps[-1].falls == 0
    assert max(t for _c, t in settle_times(sc, plain.steps)) > 3 >= max(t for _c, t in settle_times(sc, looked.steps))


# -- expect.settle_within ---------------------------------------------------------------------------

SETTLE = 'name = "s"\nsteps = 12\n[speed]\nsteps = [[1, 0.5], [5, 0.9], [9, 0.5]]\n[expect]\nsettle_within = {}\n'


def _steps(sc, bad: set[int]):
    out = []
    for n in range(1, sc.steps + 1):
        v = sc.v_d_at(n)
        dx = 0.0 if n in bad else v
        out.append(make_step(n, 1.0, v, (True,) * 6, (0.5,) * 6, 0.0, dx, True, 0, 0, (True,) * 6, 6))
    return out


def test_settle_within_is_validated_naming_the_key():
    with pytest.raises(ScenarioError) as e:
        loads_scenario(SETTLE.format(0), "s.toml")
    assert "expect.settle_within: must be at least 1, got 0" in str(e.value)
    with pytest.raises(ScenarioError) as e:
        loads_scenario(SETTLE.format('"3"'), "s.toml")
    assert "expect.settle_within: must be an integer, got text ('3')" in str(e.value)


def test_settle_within_counts_the_steps_after_each_change():
    sc = loads_scenario(SETTLE.format(3), "s.toml")
    # Changes at steps 5 and 9.  Bad at 5, 6 (settles at the 3rd step) and 9, 10, 11 (the 4th).
    steps = _steps(sc, {1, 5, 6, 9, 10, 11})
    assert settle_times(sc, steps) == [(5, 3), (9, 4)]
    (check,) = [c for c in evaluate(sc, steps) if c.name == "settle_within"]
    assert not check.ok and "step 9: 4 steps" in check.detail
    ok = [c for c in evaluate(sc, _steps(sc, {5, 6, 9, 10})) if c.name == "settle_within"]
    assert ok[0].ok, ok[0].detail


def test_fmu_state_holds_the_policy_memory_mid_recovery(build):
    """FMU get/set/serialize state carries the policy's hidden state (believed failed leg, known
    falls): saved right after leg 1 failed, the runs after restore equal the run after the save."""
    from conftest_fmu import state_roundtrip_after_leg_failure

    d, bank = build
    paths = {"GaitController": d / "GaitController.fmu", "HexapodPlant": d / "HexapodPlant.fmu"}
    a = state_roundtrip_after_leg_failure(paths, v_d=0.33, leg=1)
    # Teeth: after the restore the network serving leg 1 decides (the policy's belief was
    # restored); a policy that had lost it would play the six-legged network R1 picks.
    leg1 = next(r for r in bank if r.failed_leg == 1).network.rule_count
    six = next(r for r in bank if r.failed_leg is None and r.v_d >= 0.33).network.rule_count
    counts = {s["controller"]["rule_count"] for s in a}
    assert leg1 in counts and (leg1 == six or six not in counts), (leg1, six, counts)
