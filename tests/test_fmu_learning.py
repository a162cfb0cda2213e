"""Online learning inside GaitController.fmu is in-process training (paper section 4, DESIGN 5)."""

from __future__ import annotations

import pytest
from conftest_fmu import Pair

from gait_controller.core.reward import reward
from gait_controller.training.loop import train


@pytest.mark.parametrize("seed", [4, 0])
def test_learning_in_the_fmu_reproduces_train_decision_by_decision(fmus, seed):
    """`hexgait train --vd 0.9 --seed S` and a co-simulation learning from scratch with seed S make
    the same decisions (Eq. 11-13 credited at the next boundary), step for step."""
    ref = train(0.9, seed)
    pair = Pair(fmus, {"learning": True, "seed": seed}, v_d=0.9)
    try:
        got = pair.step(ref.steps)
    finally:
        pair.close()
    for k, (want, step) in enumerate(zip(ref.history, got)):
        stance = tuple(step["controller"][f"p_{i}"] for i in range(1, 7))
        assert stance == want.stance, f"decision {k + 1} differs"
        assert step["controller"]["rule_count"] == want.rules, f"rule count after decision {k + 1}"
        assert (step["plant"]["stable"], step["plant"]["dx"]) == (want.stable, want.dx)
    # the reward the FMU credited at boundary k is Eq. 13 of decision k-1, as training computed it
    assert [g["controller"]["reward"] for g in got[1:]] == [h.reward for h in ref.history[:-1]]
    assert ref.converged and got[-1]["controller"]["rule_count"] == ref.rules


def test_learning_false_plays_the_bank_and_never_changes_it(fmus):
    pair = Pair(fmus, {"learning": False}, v_d=0.9)
    try:
        steps = pair.step(60)
    finally:
        pair.close()
    assert len({s["controller"]["rule_count"] for s in steps}) == 1
    assert all(s["plant"]["dx"] == 0.9 for s in steps[-40:])


def test_v_d_zero_means_all_legs_down(fmus):
    pair = Pair(fmus, {}, v_d=0.0)
    try:
        steps = pair.step(5)
    finally:
        pair.close()
    for s in steps:
        assert all(s["controller"][f"p_{i}"] for i in range(1, 7)) and s["plant"]["x"] == 0.0 and s["plant"]["stable"]
    assert steps[-1]["controller"]["reward"] == reward(True, 0.0, 0.0, (True,) * 6)
