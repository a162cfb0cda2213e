"""Online learning in the native GaitController (paper section 4, Eq. 11-13; DESIGN 3 and 5).

The C learner (native/rbf_learner.c) with its copy of CPython's Mersenne Twister must make the
decisions in-process training makes, for the same seed: every stroke, rule count and reward, bit
for bit, over whole training runs; and the same as the pythonfmu controller with learning on.
"""

from __future__ import annotations

import json

import pytest
from conftest_fmu import Pair, with_bank
from test_native_behaviour import refused

from gait_controller.training.loop import train

LEGS = range(1, 7)


@pytest.mark.parametrize("v_d,seed", [(0.9, 0), (0.4, 1), (0.1, -3), (0.9, 2**31 - 1)])
def test_native_learning_equals_in_process_training(native, v_d, seed):
    """`hexgait train --vd V --seed S` decision by decision: strokes (Eq. 10 with rule growth),
    rule counts, and the Eq. 13 reward credited at the next boundary (Eq. 11-12 updates)."""
    res = train(v_d, seed, max_steps=1500)
    pair = Pair(native, controller_parameters={"learning": True, "seed": seed}, v_d=v_d)
    try:
        out = pair.step(res.steps + 1)
    finally:
        pair.close()
    grew = False
    for n, (o, h) in enumerate(zip(out, res.history)):
        c = o["controller"]
        assert tuple(c[f"p_{i}"] for i in LEGS) == h.stance, f"decision {n + 1}"
        assert c["rule_count"] == h.rules, f"decision {n + 1}"
        grew |= h.rules > 2
        # The reward of decision n is shown at the next boundary, with decision n + 1.
        assert out[n + 1]["controller"]["reward"].hex() == h.reward.hex(), f"reward of decision {n + 1}"
    assert grew, "the run should grow rules"


def test_native_learning_equals_pythonfmu_learning(native, fmus):
    """Both controller builds learning from scratch in a coupled pair: identical runs."""
    runs = []
    for paths in (fmus, native):
        pair = Pair(paths, controller_parameters={"learning": True, "seed": 5}, v_d=0.4)
        try:
            runs.append([json.dumps(s, sort_keys=True) for s in pair.step(400)])
        finally:
            pair.close()
    assert runs[0] == runs[1]


def test_learning_state_round_trip(native):
    """FMU state holds the learner (network, RNG with its cached Gaussian, pending decision)."""
    pair = Pair(native, controller_parameters={"learning": True, "seed": 7}, v_d=0.9)
    fresh = Pair(native, controller_parameters={"learning": True, "seed": 99}, v_d=0.9, names=("c2", "p2"))
    try:
        pair.step(100)
        saved = (pair.c.get_state(), pair.p.get_state())
        blobs = (pair.c.serialize_state(saved[0]), pair.p.serialize_state(saved[1]))
        first = pair.step(100)
        pair.c.set_state(saved[0])
        pair.p.set_state(saved[1])
        pair.n = 100
        assert pair.step(100) == first
        fresh.c.set_state(fresh.c.deserialize_state(blobs[0]))
        fresh.p.set_state(fresh.p.deserialize_state(blobs[1]))
        fresh.n = 100
        assert fresh.step(100) == first
    finally:
        pair.close()
        fresh.close()


def test_native_learning_refuses_learner_constants_it_does_not_implement(fmus, native, tmp_path):
    """A bank trained with a learner choice the C learner lacks still plays natively, but
    learning = true is refused at initialisation with the reason."""
    from scenarios.master import FmuCallError, FmuInstance

    bank = json.loads(fmus["bank"].read_text())
    for net in bank["networks"]:
        net["params"]["new_rule_weights"] = "keep-output"
    path = with_bank(native["GaitController"], tmp_path / "GaitController.fmu", bank)
    with FmuInstance(path, "c") as fmu:
        fmu.initialize({}, {"v_d": 0.9})  # playing the bank is fine
        fmu.do_step(0.0, 1.0)
    with FmuInstance(path, "c") as fmu:
        with pytest.raises(FmuCallError) as e:
            fmu.initialize({"learning": True}, {"v_d": 0.9})
        assert "learning = True refused: the bank's learner constants include params.new_rule_weights = keep-output" in str(e.value)
        assert "doStep refused, the instance failed earlier" in refused("native", fmu.do_step, 0.0, 1.0)
