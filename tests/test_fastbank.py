"""The failure networks' C loops (gait_controller/training/_fastbank.c) against bankbuild_adapt's Python, bit for bit.

Every loop the adaptive bank build runs in C is compared with the Python function it replaces,
on the real six-legged bank and the real failure speeds: the networks (weights and centres by
their hex form), step counts, convergence, reports, the collected states and the scores.  Then the
whole of a leg's step 2 (seed search with adaptation) and step 4 (the trials) both ways, the
fallback when a C run cannot finish, and the switch-off.
"""

from __future__ import annotations

import random

import pytest

from gait_controller.training import bankbuild_adapt as ba
from gait_controller.training import fastbank, fastpath
from gait_controller.core.bank import NetworkRecord
from gait_controller.training.bankbuild import BankConfig, build_bank, train_speed
from gait_controller.core.modes import params_for
from gait_controller.policy.optimal import best_walkable_speed
from gait_controller.core.rng import SeededRandom
from plant_models import HexapodPlant

# Skipped only where there is no C compiler at all: with one, a kernel that fails to build or load
# (a native source the kernel does not compile, a missing symbol) must fail here, not be skipped.
pytestmark = pytest.mark.skipif(fastpath._compiler() is None, reason="no C compiler: the fast bank kernel cannot be built here")


def test_the_kernel_builds_and_loads_where_a_compiler_is():
    try:
        fastbank._load()
    except fastbank.FastBankError as e:
        pytest.fail(f"the fast bank kernel does not build or load: {e}")

PAPER = params_for("paper")


def hexes(rows):
    return [[v.hex() for v in r] for r in rows]


def same_net(a, b):
    return hexes(a.centres) == hexes(b.centres) and hexes(a.weights) == hexes(b.weights) and a.activation_floor == b.activation_floor


@pytest.fixture(scope="module")
def healthy(tmp_path_factory):
    recs = build_bank(BankConfig(), tmp_path_factory.mktemp("fastbank") / "base", progress=False).records
    return sorted(recs, key=lambda r: r.v_d)


def failure_start(leg):
    best = best_walkable_speed(leg)
    leg_ok = tuple(j != leg - 1 for j in range(6))
    p = HexapodPlant()
    p.set_state(list(best.start_leglim), list(best.start_stance))
    p.leg_ok = list(leg_ok)
    return best.v_d, leg_ok, p.get_state()


def test_the_guard_passes_on_the_real_bank(healthy):
    assert ba._fastbank_differs(healthy, PAPER) is None
    assert fastbank.verified(healthy, PAPER, compare=ba._fastbank_differs)


@pytest.mark.parametrize("leg,seed", [(1, 0), (1, 1), (3, 4), (2, 2)])
def test_learn_failure_gait_equals_python(leg, seed):
    v, leg_ok, start = failure_start(leg)
    budget = 2500  # seed 1 of leg 1 does not converge in it: the stuck-restart path runs to the end
    py = ba.learn_failure_gait(v, leg, start, PAPER, seed, budget=budget)
    c = fastbank.learn_failure_gait(v, leg_ok, start, PAPER, seed, budget, ba.CONVERGENCE_WINDOW, ba.STUCK_STEPS)
    assert (c[1], c[2]) == (py[1], py[2])
    assert same_net(c[0], py[0])


def test_both_outcomes_of_learning_are_covered():
    """The cases above include a converged run and one that used the whole budget."""
    outs = set()
    for leg, seed in [(1, 0), (1, 1)]:
        v, leg_ok, start = failure_start(leg)
        outs.add(fastbank.learn_failure_gait(v, leg_ok, start, PAPER, seed, 2500, ba.CONVERGENCE_WINDOW, ba.STUCK_STEPS)[1])
    assert outs == {True, False}


@pytest.mark.parametrize("leg", [1, 2, 3])
def test_detection_states_equal_python(healthy, leg):
    v = best_walkable_speed(leg).v_d
    py = ba.detection_states(ba.GaitPolicy(healthy, "adaptive"), v, leg)
    c = fastbank.detection_states(healthy, v, leg, ba.DETECT_PHASES, ba.STEADY_STEPS, ba.DETECT_LIMIT)
    assert py  # the policy does notice the failure
    assert c == py
    assert [[x.hex() for x in s["leglim"]] for s in c] == [[x.hex() for x in s["leglim"]] for s in py]


def test_adapt_network_equals_python_with_the_build_constants(healthy):
    leg, seed = 1, 3  # converges in 3571 steps; adaptation then trains a little (a cheap real case)
    v, leg_ok, start = failure_start(leg)
    cases = [(start, v)] + [(s, v) for s in ba.detection_states(ba.GaitPolicy(healthy, "adaptive"), v, leg)]
    net, conv, _steps = ba.learn_failure_gait(v, leg, start, PAPER, seed)
    assert conv
    py = ba.adapt_network(net, PAPER, SeededRandom(seed), cases, leg_ok, ba.ROUNDS)
    c = fastbank.adapt_network(net, PAPER, seed, cases, leg_ok, ba.ROUNDS, ba.CHECK_STEPS, ba.SETTLE, ba.EPISODE_BUDGET)
    assert py[1]["training_steps"] > 0  # it did continue training
    assert c[1] == py[1]
    assert same_net(c[0], py[0])


def test_adapt_network_with_zero_rounds_only_counts():
    v, leg_ok, start = failure_start(2)
    net = ba.learn_failure_gait(v, 2, start, PAPER, 2)[0]
    py = ba.adapt_network(net, PAPER, SeededRandom(2), [(start, v)], leg_ok, 0)
    c = fastbank.adapt_network(net, PAPER, 2, [(start, v)], leg_ok, 0, ba.CHECK_STEPS, ba.SETTLE, ba.EPISODE_BUDGET)
    assert c[1] == py[1] and same_net(c[0], py[0])


def test_check_switch_equals_python_from_random_states(healthy):
    rnd = random.Random(5)
    seen = set()
    for _ in range(60):
        leg_ok = tuple(rnd.random() > 0.2 for _ in range(6))
        stance = [rnd.random() > 0.4 for _ in range(6)]
        p = HexapodPlant()
        p.set_state([rnd.random() if s else 1.0 for s in stance], stance)
        state = p.get_state()
        net = rnd.choice(healthy).network
        v = rnd.choice([0.1, 0.25, 0.33, 0.5, 0.9])
        py = ba.check_switch(net, state, v, leg_ok)
        assert fastbank.check_switch(net, state, v, leg_ok, ba.CHECK_STEPS, ba.SETTLE) == py
        seen.add(py[0])
        seen.add(py[1] > 0)
    assert seen == {True, False}  # passes, fails, with and without falls


@pytest.mark.parametrize("leg", [2, 6])
def test_failure_score_equals_python(healthy, leg):
    v = best_walkable_speed(leg).v_d
    for name, net in ba.failure_candidates(NetworkRecord(healthy[0].network, v, 0, 0, True, PAPER, None, leg), healthy)[1:3]:
        py = ba.failure_score(healthy, net, v, leg)
        c = fastbank.failure_score(ba._with_candidate(healthy, net, v, leg), v, leg, ba.DETECT_PHASES, ba.STEADY_STEPS,
                                   ba.SCORE_LEAD, ba.SCORE_STEPS)
        assert c == py, name


def test_a_legs_network_and_its_trials_equal_the_python_build(healthy):
    """Step 2 (seed search, adaptation) and step 4 (choosing by trial) of leg 1, seeds 2..3."""
    config = ba.AdaptConfig(seed=2, failure_seeds=2)
    py = ba.train_failure_network(1, healthy, PAPER, config)
    c = ba.train_failure_network(1, healthy, PAPER, config, fastbank)
    assert c.to_dict() == py.to_dict()
    assert same_net(c.network, py.network)
    chosen_py = ba.choose_failure_network(1, py, healthy)
    chosen_c = ba.choose_failure_network(1, c, healthy, fastbank)
    assert chosen_c.to_dict() == chosen_py.to_dict()
    assert len(chosen_c.extra["scores"]) == 3


def test_a_c_run_that_cannot_finish_falls_back_to_python(healthy, monkeypatch):
    config = ba.AdaptConfig(seed=2, failure_seeds=1)
    want = ba.train_failure_network(1, healthy, PAPER, config, fastbank).to_dict()

    def refuse(*a, **k):
        raise fastbank.FastBankError("the network outgrew the C learner's 1024 rules")

    monkeypatch.setattr(fastbank, "learn_failure_gait", refuse)
    monkeypatch.setattr(fastbank, "detection_states", refuse)
    assert ba.train_failure_network(1, healthy, PAPER, config, fastbank).to_dict() == want


def test_a_guard_mismatch_or_the_switch_runs_python_with_one_line(healthy, monkeypatch, capsys):
    fastbank.reset()
    monkeypatch.setattr(ba, "_fastbank_differs", lambda h, p: "failure_score differs")
    assert ba._kernel(healthy, PAPER) is None
    assert ba._kernel(healthy, PAPER) is None
    err = capsys.readouterr().err
    assert err.count("C loops are not used (failure_score differs)") == 1
    monkeypatch.undo()
    fastbank.reset()
    monkeypatch.setenv("HEXGAIT_FASTPATH", "0")
    assert not fastbank.available()
    assert ba._kernel(healthy, PAPER) is None
    assert "switched off by HEXGAIT_FASTPATH" in capsys.readouterr().err
    monkeypatch.delenv("HEXGAIT_FASTPATH")
    fastbank.reset()
    assert ba._kernel(healthy, PAPER) is fastbank


def test_unsupported_learner_params_are_refused_by_name():
    improved = params_for("improved")
    ok, why = fastbank.supports(improved)
    assert not ok and "LearnerParams." in why
    assert fastbank.supports(PAPER) == (True, None)


@pytest.mark.skipif(not fastpath.available(), reason="no learner fast path")
@pytest.mark.parametrize("v", [0.6, 0.05])
def test_six_legged_networks_on_the_fast_path_equal_python(v):
    """bankbuild.train_speed with the C learner gives the record the Python core gives (0.6: seeds
    0 and 1 fail first)."""
    config = BankConfig()
    c = train_speed(v, config, fast=True)
    py = train_speed(v, config, fast=False)
    assert c.to_dict() == py.to_dict()
    assert same_net(c.network, py.network)


def test_a_first_build_announces_each_stage_with_its_reason(tmp_path, capsys, monkeypatch):
    """Every stage of a first build says in one line what it does and on which path, then shows
    its bar (the kernels compiled here into a fresh cache, so that line shows too)."""
    monkeypatch.setenv("HEXGAIT_CACHE_DIR", str(tmp_path / "kernels"))
    fastbank.reset()
    fastpath.reset()
    try:
        build = ba.build_adaptive_bank(ba.AdaptConfig(), tmp_path / "cache", progress=True)
    finally:
        monkeypatch.undo()
        fastbank.reset()
        fastpath.reset()
    err = capsys.readouterr().err
    lines = [ln for ln in err.replace("\r", "\n").splitlines() if ln.startswith("hexgait: ")]
    assert [ln.split(":")[1].split(",")[0].strip() for ln in lines] == [
        "compiling the C training kernels", "six-legged networks", "failure networks",
        "choosing which network serves each failed leg", "turning networks"]
    assert all("in C (" in ln for ln in lines[1:])  # the turning networks too: the fast path turns
    for bar in ("training bank (paper)", "failure networks", "failed-leg trials: 100%", "turning networks: 100%"):
        assert bar in err
    turning = [r for r in build.records if r.turn != 0.0]
    assert not build.reused and len(build.records) == 12 + 6 + len(turning) and turning
