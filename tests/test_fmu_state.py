"""FMU state (get/set/serialize) captures everything; reset returns to the start state."""

from __future__ import annotations

import pytest
from conftest_fmu import Pair


@pytest.mark.parametrize("learning", [False, True])
def test_save_run_restore_run_is_identical_also_in_a_fresh_instance(fmus, learning):
    """100 steps, save; 100 steps (A); restore, 100 steps (B); fresh instances from the serialized
    state, 100 steps (C): A == B == C.  With learning on the state holds network, RNG and the
    pending decision: any of them lost would change the decisions after the restore."""
    params = {"learning": True, "seed": 4} if learning else {}
    pair = Pair(fmus, params, v_d=0.9 if learning else 0.4)
    try:
        pair.step(100)
        a = pair.replay_from_saved_state(100, 0.0)  # v_d 0 in the fresh pair: the state must override it
        if learning:  # the network did keep changing after the save, so the test has teeth
            assert a[0]["controller"]["rule_count"] >= 2 and a != pair.step(100)
    finally:
        pair.close()


def test_state_saved_before_a_boundary_keeps_the_pending_decision(fmus):
    """Jacobi-style h = T/2: save in the middle of a gait step, restore, continue: identical."""
    from scenarios.master import FmuInstance

    with FmuInstance(fmus["GaitController"], "c") as c:
        c.initialize({"learning": True, "seed": 4}, {"v_d": 0.9})
        c.do_step(0.0, 0.5)
        state = c.get_state()
        c.do_step(0.5, 0.5)
        c.set({"stable": False, "dx": 0.0})
        c.do_step(1.0, 0.5)
        first = c.get(c.names("output"))
        c.set_state(state)
        c.set({"stable": True, "dx": 0.9})  # restore brings the inputs back too
        c.do_step(0.5, 0.5)
        c.set({"stable": False, "dx": 0.0})
        c.do_step(1.0, 0.5)
        assert c.get(c.names("output")) == first


def test_reset_returns_to_the_start_state(fmus):
    pair = Pair(fmus, {"learning": True, "seed": 4}, v_d=0.9)
    try:
        first = pair.step(50)
        for f in (pair.c, pair.p):
            f.reset()
        assert pair.c.get(["decisions", "rule_count"]) == {"decisions": 0, "rule_count": 0}
        assert pair.p.get(["x", "steps", "falls"]) == {"x": 0.0, "steps": 0, "falls": 0}
        pair.n = 0
        pair.initialize({"learning": True, "seed": 4})
        assert pair.step(50) == first
    finally:
        pair.close()


def test_a_corrupt_serialized_state_is_refused_with_a_message(fmus):
    pair = Pair(fmus, {}, v_d=0.4)
    try:
        pair.step(3)
        before = pair.c.get(pair.c.names("output"))
        bad = pair.c.deserialize_state(b"{not json")
        pair.c.set_state(bad)  # pythonfmu's SetFMUstate cannot fail; the error is logged...
        assert any("fmi2SetFMUstate refused: not a GaitController state" in line.message for line in pair.c.errors())
        assert pair.c.get(pair.c.names("output")) == before  # ...and the instance is untouched
        plant_state = pair.p.get_state()
        pair.c.set_state(plant_state)
        assert any("not a GaitController state" in line.message for line in pair.c.errors())
        pair.step(2)  # still usable
    finally:
        pair.close()
