"""Learning to turn: training at (v_d, kappa), the improved mode's per-side strides, bad turns refused."""

from __future__ import annotations

import math

import pytest

from gait_controller.core.improved import IMPROVED
from gait_controller.core.learner import PAPER, GaitLearner, LearnerParams, stride_per_leg
from gait_controller.core.metrics import legs_down_bound, turning_legs_down_bound
from gait_controller.core.rng import SeededRandom
from gait_controller.training.loop import TrainingError, good_step, train
from plant_models import HexapodPlant


def test_stride_per_leg_is_the_plants_sides():
    assert stride_per_leg(0.4) == (0.4,) * 6
    assert stride_per_leg(0.4, 0.0) == (0.4,) * 6
    assert stride_per_leg(0.4, 0.5) == (0.2, 0.2, 0.2, 0.4 * 1.5, 0.4 * 1.5, 0.4 * 1.5)
    assert stride_per_leg(0.3, -1.0) == (0.6, 0.6, 0.6, 0.0, 0.0, 0.0)


def test_turning_bound_counts_each_side():
    assert turning_legs_down_bound(0.4, 0.0) == legs_down_bound(0.4)
    # kappa 0.5 at 0.4: s_L 0.2 (k 5), s_R 0.6 (k 1): 3*5/6 + 3*1/2
    assert turning_legs_down_bound(0.4, 0.5) == pytest.approx(2.5 + 1.5)
    # kappa 1: the left side never moves (3), right s_R = 0.6: 1.5
    assert turning_legs_down_bound(0.3, 1.0) == pytest.approx(3.0 + 1.5)
    # a stride longer than the whole travel: no good step on that side
    assert turning_legs_down_bound(0.9, 0.5) == pytest.approx(3 * 2 / 3 + 0.0)


def test_the_plant_is_stepped_with_the_turn():
    """Replaying a turning run's commands on a turning plant gives its dx step by step."""
    r = train(0.3, 2, PAPER, max_steps=200, turn=0.5)
    assert r.turn == 0.5
    plant = HexapodPlant()
    straight = HexapodPlant()
    differ = 0
    for rec in r.history:
        assert plant.leglim == rec.x
        res = plant.step(rec.stance, 0.3, 0.5)
        assert (res.stable, res.dx) == (rec.stable, rec.dx)
        differ += straight.step(rec.stance, 0.3).dx != res.dx
    assert differ > 0  # the turn changed the plant's answers


def test_paper_mode_turning_differs_from_straight_and_is_deterministic():
    a = train(0.4, 3, PAPER, max_steps=300, turn=0.25)
    b = train(0.4, 3, PAPER, max_steps=300, turn=0.25)
    s = train(0.4, 3, PAPER, max_steps=300)
    assert [h.stance for h in a.history] == [h.stance for h in b.history]
    assert a.network.weights == b.network.weights
    assert [h.dx for h in a.history] != [h.dx for h in s.history]


def test_turn_zero_is_the_straight_run():
    a = train(0.4, 1, IMPROVED, turn=0.0)
    b = train(0.4, 1, IMPROVED)
    assert [h.stance for h in a.history] == [h.stance for h in b.history]
    assert a.network.weights == b.network.weights and a.params == b.params


@pytest.mark.parametrize("v_d, turn", [(0.1, 0.5), (0.3, 1.0), (0.7, 0.25), (0.2, -0.5)])
def test_improved_learns_to_turn_at_full_strides(v_d, turn):
    """Converged = the last 50 steps stable with sigma = 1: both commanded strides realised."""
    r = train(v_d, 0, IMPROVED, turn=turn)
    assert r.converged and r.params.input_turn == turn and r.params.input_speed == v_d
    plant = HexapodPlant()
    results = [plant.step(h.stance, v_d, turn) for h in r.history]
    for res in results[-50:]:
        assert res.stable and good_step(res.stable, res.dx, v_d)
        assert res.d_left == pytest.approx(v_d * (1 - turn), abs=1e-12)
        assert res.d_right == pytest.approx(v_d * (1 + turn), abs=1e-12)
    # the improved stopping rule: 98 % of the per-side bound over the window
    assert r.legs_down_mean() >= 0.98 * turning_legs_down_bound(v_d, turn) - 1e-9
    # at sigma = 1 the path is a circle of radius w / kappa: the heading turned by d_R - d_L per step
    x0, y0, h0 = plant.pose
    assert h0 != 0.0


def test_unreachable_cell_runs_out_without_converging():
    """v_d (1 + kappa) > 1: a right leg cannot push the commanded stride even from full travel."""
    r = train(0.9, 0, IMPROVED, turn=0.5, max_steps=300)
    assert not r.converged and r.steps == 300
    assert not any(good_step(h.stable, h.dx, 0.9) for h in r.history)


@pytest.mark.parametrize("bad", [1.5, -1.01, math.nan, math.inf, "left", None])
def test_bad_turn_is_refused_naming_the_value(bad):
    with pytest.raises(TrainingError, match="turn must be") as e:
        train(0.5, 0, PAPER, turn=bad)
    assert repr(bad) in str(e.value)


def test_quantised_input_counts_steps_in_the_sides_stride():
    p = IMPROVED.for_speed(0.4, 0.5)  # s_L = 0.2 (k 5), s_R = 0.6 (k 1)
    assert (p.input_speed, p.input_turn) == (0.4, 0.5)
    learner = GaitLearner(p, SeededRandom(0))
    z = learner.network_input((1.0, 0.5, 0.15, 1.0, 0.7, 0.5))
    assert z == (1.0, 2 / 5, 0 / 5, 1.0, 1.0, 0.0)
    straight = GaitLearner(IMPROVED.for_speed(0.4), SeededRandom(0))
    assert straight.network_input((1.0, 0.5, 0.15, 1.0, 0.7, 0.5)) == (1.0, 0.5, 0.0, 1.0, 0.5, 0.5)
    # kappa = 1: the left side never spends travel (always a step left); right s_R = 0.8 (k 1)
    one = GaitLearner(IMPROVED.for_speed(0.4, 1.0), SeededRandom(0))
    assert one.network_input((0.5, 0.1, 1.0, 0.79, 0.8, 1.0)) == (1.0, 1.0, 1.0, 0.0, 1.0, 1.0)
    # a stride beyond the whole travel (0.9 * 1.5): no leg on that side has a step left
    far = GaitLearner(IMPROVED.for_speed(0.9, 0.5), SeededRandom(0))
    assert far.network_input((1.0,) * 6)[3:] == (0.0, 0.0, 0.0)
    # mode parameters without a stored speed: act() takes the turn as an argument
    bare = GaitLearner(IMPROVED, SeededRandom(0))
    assert bare.network_input((1.0, 0.5, 0.15, 1.0, 0.7, 0.5), 0.4, 0.5) == z


def test_per_leg_credit_names_the_side_that_limited_the_turn():
    """All legs down, leg 3 at 0.3, leg 4 at 0.6, v_d 0.5, kappa 0.5: s_L = 0.25, s_R = 0.75.

    Straight, leg 3 (0.3 < 0.5) would limit; turning, leg 3 has travel for its 0.25 and leg 4
    (0.6 < 0.75) limits: sigma = 0.8, dx = 0.4, d_R = 0.6.
    """
    import dataclasses

    x = (1.0, 1.0, 0.3, 0.6, 1.0, 1.0)
    plant = HexapodPlant()
    plant.set_state(list(x), [True] * 6)
    res = plant.step([True] * 6, 0.5, 0.5)
    assert res.stable and res.dx == pytest.approx(0.4) and res.d_right == pytest.approx(0.6)
    learner = GaitLearner(IMPROVED.for_speed(0.5, 0.5), SeededRandom(1))
    assert learner.decide(x) == (True,) * 6  # a new rule at a new input starts with every leg down
    out = learner.outcome_reward(res.stable, res.dx, 0.5, 0.5)
    p = IMPROVED
    b = p.turn_stance_bonus  # at a turn the improved mode's stance bonus is turn_stance_bonus
    assert b > 0.0 and b != p.stance_bonus
    # leg 4 limited (no bonus: it had no travel for its stride); every other leg had travel: +bonus
    assert out == [b, b, b, p.limiter_penalty, b, b]
    # turn_stance_bonus 0: the stance bonus at a turn is stance_bonus
    plain = GaitLearner(dataclasses.replace(IMPROVED, turn_stance_bonus=0.0).for_speed(0.5, 0.5), SeededRandom(1))
    plain.decide(x)
    assert plain.outcome_reward(res.stable, res.dx, 0.5, 0.5) == [p.stance_bonus] * 3 + [p.limiter_penalty] + [p.stance_bonus] * 2
    # the same answer read as a straight step (stride 0.5 for every leg) would blame leg 3 instead,
    # and going straight the bonus is stance_bonus
    straight = GaitLearner(IMPROVED.for_speed(0.5), SeededRandom(1))
    straight.decide(x)
    s_out = straight.outcome_reward(res.stable, res.dx, 0.5)
    assert s_out[2] == p.limiter_penalty and s_out[3] == p.stance_bonus


def test_params_with_a_turn_round_trip_and_old_records_load():
    p = IMPROVED.for_speed(0.3, -0.25)
    assert LearnerParams.from_dict(p.to_dict()) == p
    old = PAPER.to_dict()
    del old["input_turn"]  # a network file written before turning existed
    assert LearnerParams.from_dict(old) == PAPER
    assert PAPER.for_speed(0.3, 0.5) is PAPER  # paper mode has no per-task parameters


# -- the command line ------------------------------------------------------------------------------
def test_sweep_cli_turning_cells_files_and_unreachable(tmp_path, capsys):
    import csv
    import json

    from hexgait import cli
    from gait_controller.policy.optimal import optimal_gait

    out = tmp_path / "sw"
    rc = cli.main(["sweep", "--mode", "improved", "--vd", "0.1,0.9", "--turn=-0.25,1", "--seeds", "2", "--workers", "1",
                   "--out", str(out), "--json"])
    cap = capsys.readouterr()
    assert rc == 0
    report = json.loads(cap.out)
    assert report["turns"] == [-0.25, 1.0]
    cells = {(s["v_d"], s["turn"]): s for s in report["speeds"]}
    assert list(cells) == [(0.1, -0.25), (0.9, -0.25), (0.1, 1.0), (0.9, 1.0)]
    for (v, k), s in cells.items():
        g = optimal_gait(v, turn=k)
        assert s["reachable"] == g.walkable
        assert s["legs_down_optimum"] == (g.legs_down_mean if g.walkable else None)
        assert s["legs_down_bound"] == turning_legs_down_bound(v, k)
    # v_d 0.9: the fast side's stride 0.9 (1 + |kappa|) > 1, no gait holds sigma = 1: reported, not trained
    for k in (-0.25, 1.0):
        s = cells[(0.9, k)]
        assert not s["reachable"] and s["seeds"] == 0 and s["legs_down_optimum"] is None
    s = cells[(0.1, 1.0)]
    assert s["seeds"] == 2 and s["converged"] == 2
    assert s["optimum_ratio"] == pytest.approx(s["legs_down_mean"] / s["legs_down_optimum"])
    runs = list(csv.DictReader(open(out / "runs.csv")))
    assert [(r["v_d"], r["turn"]) for r in runs] == [("0.1", "-0.25")] * 2 + [("0.1", "1.0")] * 2
    for tag in ("turn-0.25", "turn+1"):
        rows = list(csv.DictReader(open(out / f"summary-{tag}.csv")))
        assert len(rows) == 2 and rows[1]["reachable"] == "False" and rows[1]["legs_down_optimum"] == ""
        assert (out / f"sweep-{tag}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / "sweep.json").read_text()) == report


def test_sweep_cli_turn_grid_and_table(tmp_path, capsys):
    from hexgait import cli

    rc = cli.main(["sweep", "--vd", "0.1", "--turn=-1:1:1", "--seeds", "1", "--workers", "1", "--out", str(tmp_path)])
    text = capsys.readouterr().out
    assert rc == 0 and text.startswith("hexgait sweep, paper mode, turning")
    assert [line.split()[0] for line in text.splitlines()[2:5]] == ["-1", "0", "1"]


@pytest.mark.parametrize("turn,msg", [
    ("1.5", "turns must lie in [-1, 1]"),
    ("nan", "turns must lie in [-1, 1]"),
    ("left", "cannot read turns 'left'"),
    ("-1:1:0.3", "not start plus a whole number of steps"),
    ("1:0:0.5", "below start"),
    ("0:1:0", "step must be positive"),
    ("0.5,0.5", "names a turn twice"),
    ("0:1", "give start:stop:step"),
])
def test_sweep_cli_refuses_bad_turns(turn, msg, tmp_path, capsys):
    from hexgait import cli

    rc = cli.main(["sweep", "--seeds", "1", "--vd", "0.5", "--out", str(tmp_path), f"--turn={turn}"])
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and "Traceback" not in err


def test_train_cli_turn(tmp_path, capsys):
    import json

    from hexgait import cli
    from gait_controller.core.bank import load_network

    path = tmp_path / "n.json"
    rc = cli.main(["train", "--vd", "0.3", "--turn", "1", "--mode", "improved", "--out", str(path), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["converged"] and out["turn"] == 1.0
    assert out["legs_down_bound"] == turning_legs_down_bound(0.3, 1.0)
    rec = load_network(path)
    assert rec.params.input_turn == 1.0 and rec.params.input_speed == 0.3
    assert getattr(rec, "turn", None) == 1.0 or (rec.extra or {}).get("turn") == 1.0
    # the saved network plays the converged gait at (v_d, turn)
    r = train(0.3, 0, IMPROVED, turn=1.0)
    learner = GaitLearner(rec.params, SeededRandom(0), rec.network)
    assert [learner.act(h.x) for h in r.last(50)] == [h.stance for h in r.last(50)]


@pytest.mark.parametrize("turn,msg", [("1.5", "--turn must lie in [-1, 1]"), ("-2", "--turn must lie in [-1, 1]"),
                                      ("inf", "--turn must lie in [-1, 1]"), ("left", "--turn must be a number")])
def test_train_cli_refuses_bad_turns(turn, msg, tmp_path, capsys):
    from hexgait import cli

    rc = cli.main(["train", "--vd", "0.3", f"--turn={turn}", "--out", str(tmp_path / "n.json")])
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and repr(turn) in err and "Traceback" not in err


def test_stopping_target_is_the_exact_optimum_where_the_per_side_bound_is_unreachable():
    """At (0.5, 0.25) the sides must lift legs early to keep each other stable: optimum 3 < bound 3.5."""
    from gait_controller.training.loop import legs_target_bound

    assert turning_legs_down_bound(0.5, 0.25) == 3.5 and legs_target_bound(0.5, 0.25) == 3.0
    assert legs_target_bound(0.2, -0.25) == turning_legs_down_bound(0.2, -0.25)  # optimum = bound there
    assert legs_target_bound(0.4) == legs_down_bound(0.4)  # straight: the plant-independent bound


def test_lookback_credit_only_where_the_optimum_is_below_the_bound():
    """The look-back as first written (every leg it finds, lookback_pick "all"); the bound cells'
    one-leg look-back: test_bound_cells_keep_the_lookback_only_with_a_one_leg_pick."""
    import dataclasses

    from gait_controller.training.loop import task_params

    old = dataclasses.replace(IMPROVED, lookback_pick="all", early_lift_penalty=0.0)
    assert task_params(old, 0.5, 0.25).lookback_penalty == IMPROVED.lookback_penalty < 0.0
    assert task_params(old, 0.2, -0.25).lookback_penalty == 0.0
    assert task_params(IMPROVED, 0.4) == IMPROVED.for_speed(0.4)  # straight: untouched
    assert task_params(PAPER, 0.5, 0.25) is PAPER


def test_lookback_credit_lets_a_below_bound_cell_converge():
    """(0.5, 0.25), seed 1: converges in 158 steps with the look-back credit alone, not in 600
    without it; with the failure trace too (the mode as it is) in 90."""
    import dataclasses

    alone = dataclasses.replace(IMPROVED, trace_steps=0, trace_penalty=0.0)
    r = train(0.5, 1, alone, max_steps=600, turn=0.25)
    assert r.converged and r.steps == 158 and abs(r.legs_down_mean() - 3.0) < 0.05
    without = train(0.5, 1, dataclasses.replace(alone, lookback_penalty=0.0), max_steps=600, turn=0.25)
    assert not without.converged
    both = train(0.5, 1, IMPROVED, max_steps=600, turn=0.25)
    assert both.converged and both.steps == 90 and abs(both.legs_down_mean() - 3.0) < 0.05


def test_failure_trace_only_where_the_optimum_is_below_the_bound():
    from gait_controller.training.loop import task_params

    below = task_params(IMPROVED, 0.6, -0.25)
    assert (below.trace_steps, below.trace_penalty) == (IMPROVED.trace_steps, IMPROVED.trace_penalty)
    assert IMPROVED.trace_steps > 0 and IMPROVED.trace_penalty < 0.0
    at = task_params(IMPROVED, 0.4, 0.5)  # the optimum 4.0 is the per-side bound there
    assert (at.trace_steps, at.trace_penalty) == (0, 0.0)
    # there the look-back is the one-leg form (test_bound_cells_keep_the_lookback_only_with_a_one_leg_pick)
    assert (at.lookback_penalty, at.lookback_pick) == (IMPROVED.lookback_penalty, "sync")
    assert at.stagnant_lift_penalty == IMPROVED.stagnant_lift_penalty < 0.0  # on at every turn
    assert PAPER.trace_steps == 0 and PAPER.trace_penalty == 0.0 and PAPER.stagnant_lift_penalty == 0.0


def test_failure_trace_charges_the_last_decisions_mid_stance_legs():
    """A forced fall charges the winning rules of the last trace_steps decisions, the one before
    first, for the legs they kept down part-way through their stance, trace_decay less per step back."""
    import dataclasses

    params = dataclasses.replace(IMPROVED.for_speed(0.5, 0.25), lookback_penalty=0.0, trace_decay=0.5,
                                 weight_noise_sd=0.0)
    learner = GaitLearner(params, SeededRandom(0))
    # three stable decisions in three new states (legs 1-3: left, s_L 0.375; 4-6: right, s_R 0.625;
    # k_L = 2, k_R = 1: trace_spread divides nothing)
    inputs = [
        [1.0, 1.0, 1.0, 1.0, 1.0, 1.0],  # all at full travel: nothing part-way
        [0.625, 1.0, 0.625, 1.0, 0.375, 1.0],  # legs 1, 3 part-way, a step left
        [0.625, 0.625, 1.0, 1.0, 1.0, 0.375],  # legs 1, 2 part-way
    ]
    rules = []
    for x in inputs:
        learner.decide(x)
        n = learner.network.rule_count
        learner._pending = ([0.0] * (n - 1) + [1.0], (True,) * 6)
        rules.append(n - 1)
        learner.reinforce(learner.outcome_reward(True, 0.5, 0.5, 0.25))
    before = [list(learner.network.weights[r]) for r in rules]
    # every lifted leg is out of travel (below a step), the right legs down: a fall nobody chose now
    learner.decide([0.25, 0.25, 0.25, 1.0, 1.0, 1.0])
    n = learner.network.rule_count
    learner._pending = ([0.0] * (n - 1) + [1.0], (False, False, False, True, True, True))
    learner.reinforce(learner.outcome_reward(False, 0.0, 0.5, 0.25))
    g = params.gamma_fixed * params.trace_penalty
    after = [learner.network.weights[r] for r in rules]
    assert after[0] == before[0]  # back 3: every leg began at full travel
    assert [a - b for a, b in zip(after[1], before[1])] == pytest.approx([g * 0.5, 0, g * 0.5, 0, 0, 0])  # back 2
    assert [a - b for a, b in zip(after[2], before[2])] == pytest.approx([g, g, 0, 0, 0, 0])  # back 1


def test_failure_trace_spreads_over_a_long_stance():
    """trace_spread: at (0.5, 0.5) the left legs have k_L = 4 steps (s_L 0.25), three mid-stance
    decisions, so each is charged a third; without trace_spread the whole credit."""
    import dataclasses

    def charge(spread):
        params = dataclasses.replace(IMPROVED.for_speed(0.5, 0.5), lookback_penalty=0.0, weight_noise_sd=0.0,
                                     trace_spread=spread)
        learner = GaitLearner(params, SeededRandom(0))
        learner.decide([0.5, 1.0, 1.0, 1.0, 1.0, 1.0])  # leg 1 part-way (two steps left), the rest full
        n = learner.network.rule_count
        learner._pending = ([0.0] * (n - 1) + [1.0], (True,) * 6)
        learner.reinforce(learner.outcome_reward(True, 0.5, 0.5, 0.5))
        before = list(learner.network.weights[n - 1])
        learner.decide([0.2, 1.0, 1.0, 0.5, 1.0, 1.0])  # leg 1 (0.2 < 0.25) and leg 4 (0.5 < 0.75) spent
        m = learner.network.rule_count
        learner._pending = ([0.0] * (m - 1) + [1.0], (False, True, True, False, True, True))
        learner.reinforce(learner.outcome_reward(False, 0.0, 0.5, 0.5))
        return [a - b for a, b in zip(learner.network.weights[n - 1], before)], params

    spread, params = charge(True)
    whole, _ = charge(False)
    g = params.gamma_fixed * params.trace_penalty
    assert whole == pytest.approx([g, 0, 0, 0, 0, 0])
    assert spread == pytest.approx([g / 3, 0, 0, 0, 0, 0])


def test_stagnant_lift_credit_only_when_a_stable_gait_stagnates():
    """After stagnant_lift_window good steps with fewer legs down than 98 % of the per-side bound, a
    leg lifted with travel for the step gets stagnant_lift_penalty; before that, main term - stance bonus."""
    from gait_controller.training.loop import task_params

    params = task_params(IMPROVED, 0.5, 0.5)  # bound 3k_L/(k_L+1) + 3k_R/(k_R+1) = 2.4 + 1.5 = 3.9
    assert params.early_lift_penalty == 0.0  # off in a below-bound cell: the stagnant-lift credit alone
    learner = GaitLearner(params, SeededRandom(0))
    x = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    stance = (True, False, True, True, False, False)  # 3 legs down, legs 2, 5, 6 lifted with travel
    credits = []
    for _ in range(params.stagnant_lift_window + 1):
        learner.decide(x)
        learner._pending = (learner._pending[0], stance)
        credits.append(learner.outcome_reward(True, 0.5, 0.5, 0.5))
        learner.reinforce(credits[-1])
    assert credits[-2][1] == 3.0 - params.stance_bonus  # 50 good steps seen only after this one
    assert credits[-1][1] == credits[-1][4] == params.stagnant_lift_penalty  # 3 legs < 0.98 * 3.9: stagnating
    assert credits[-1][0] == 3.0 + params.stance_bonus  # legs down keep their credit
    # enough legs down (all six): not stagnating, whatever the window
    learner2 = GaitLearner(params, SeededRandom(0))
    for _ in range(params.stagnant_lift_window + 1):
        learner2.decide(x)
        learner2._pending = (learner2._pending[0], (True,) * 6)
        learner2.reinforce(learner2.outcome_reward(True, 0.5, 0.5, 0.5))
    assert learner2._good_run == params.stagnant_lift_window + 1 and not learner2._stagnating(0.5, 0.5)
    # going straight it never acts (kappa = 0 is the straight learner, bit for bit)
    straight = GaitLearner(IMPROVED.for_speed(0.5), SeededRandom(0))
    for _ in range(params.stagnant_lift_window + 1):
        straight.decide(x)
        straight._pending = (straight._pending[0], stance)
        r = straight.outcome_reward(True, 0.5, 0.5)
        straight.reinforce(r)
    assert r[1] == 3.0 - params.stance_bonus and straight._recent_down == []


def test_stagnant_lift_lets_a_stagnating_seed_converge():
    """(0.5, 0.5), seed 18: a stable gait with too few legs down (optimum 3.8) until the stagnant-lift
    credit moves it; converges in 217 steps with it, not in 1000 without it."""
    import dataclasses

    r = train(0.5, 18, IMPROVED, max_steps=1000, turn=0.5)
    assert r.converged and r.steps == 217 and r.legs_down_mean() >= 0.98 * 3.8
    without = train(0.5, 18, dataclasses.replace(IMPROVED, stagnant_lift_penalty=0.0), max_steps=1000, turn=0.5)
    assert not without.converged


def test_lookback_charges_the_previous_rule_for_legs_that_ran_out_together():
    from gait_controller.training.loop import task_params

    params = task_params(IMPROVED, 0.5, 0.25)  # below the bound: the look-back charges every leg it finds
    assert params.lookback_pick == "all"
    learner = GaitLearner(params, SeededRandom(0))
    # previous decision: legs 1, 3 (left, travel 0.625: one step left) kept down with the right legs 4, 6
    learner.decide([0.625, 1.0, 0.625, 1.0, 0.375, 1.0])
    learner._pending = ([0.0] * (learner.network.rule_count - 1) + [1.0], (True, True, True, True, False, True))
    credit = learner.outcome_reward(True, 0.5, 0.5, 0.25)
    learner.reinforce(credit)
    prev_rule = learner.network.rule_count - 1
    before = list(learner.network.weights[prev_rule])
    # now legs 1, 3 (0.25) and 4, 6 (0.375) have no step left: lifted, the fall is nobody's choice
    learner.decide([0.25, 0.625, 0.25, 0.375, 1.0, 0.375])
    learner._pending = (learner._pending[0], (False, True, False, False, True, False))
    r2 = learner.outcome_reward(False, 0.0, 0.5, 0.25)
    lb = learner._lookback
    # legs 1 and 3 were part-way through their stance: charged; 4 and 6 started theirs at full travel
    assert lb == [IMPROVED.lookback_penalty - credit[0], 0.0, IMPROVED.lookback_penalty - credit[2], 0.0, 0.0, 0.0]
    learner.reinforce(r2)
    after = learner.network.weights[prev_rule]
    assert after[0] < before[0] and after[2] < before[2]


def test_lookback_state_round_trips():
    import copy

    from gait_controller.training.loop import task_params

    params = task_params(IMPROVED, 0.5, 0.25)
    plant = HexapodPlant()
    a = GaitLearner(params, SeededRandom(3))
    for _ in range(40):
        a.reinforce(a.outcome_reward(*_step(plant, a, 0.5, 0.25), 0.5, 0.25))
    state = copy.deepcopy(a.get_state())
    assert "previous" in state and "trace" in state and "stagnant_lift" in state
    b = GaitLearner(params, SeededRandom(99))
    b.set_state(state)
    pa, pb = copy.deepcopy(plant), copy.deepcopy(plant)
    for _ in range(60):
        ra = a.outcome_reward(*_step(pa, a, 0.5, 0.25), 0.5, 0.25)
        rb = b.outcome_reward(*_step(pb, b, 0.5, 0.25), 0.5, 0.25)
        assert ra == rb
        a.reinforce(ra)
        b.reinforce(rb)
    assert a.network.weights == b.network.weights


def _step(plant, learner, v_d, turn):
    res = plant.step(learner.decide(plant.leglim), v_d, turn)
    return res.stable, res.dx


# -- the slow turning cells (optimum = the per-side bound): a one-leg look-back and the early-lift penalty --
def test_bound_cells_keep_the_lookback_only_with_a_one_leg_pick():
    import dataclasses

    from gait_controller.training.loop import task_params

    slow = task_params(IMPROVED, 0.2, -0.25)  # optimum = per-side bound
    assert slow.lookback_penalty == IMPROVED.lookback_penalty < 0.0
    assert slow.lookback_pick == IMPROVED.lookback_pick == "sync" and slow.early_lift_penalty == IMPROVED.early_lift_penalty < 0.0
    below = task_params(IMPROVED, 0.5, 0.25)  # optimum below the bound: the look-back as first written
    assert below.lookback_pick == "all" and below.early_lift_penalty == 0.0 and below.lookback_penalty < 0.0
    old = dataclasses.replace(IMPROVED, lookback_pick="all", early_lift_penalty=0.0)
    assert task_params(old, 0.2, -0.25).lookback_penalty == 0.0  # the behaviour before lookback_pick
    assert task_params(IMPROVED, 0.4) == IMPROVED.for_speed(0.4)  # straight: untouched
    assert LearnerParams().lookback_pick == "all" and LearnerParams().early_lift_penalty == 0.0  # defaults = before


def test_lookback_sync_charges_one_of_the_legs_in_step():
    """Legs 4 and 6 (right, in step: the same whole steps of travel) and leg 1 run out together:
    "all" charges the three, "one" one of the three, "sync" one of 4 and 6."""
    import dataclasses

    charged = {}
    for pick in ("all", "one", "sync"):
        params = dataclasses.replace(IMPROVED, lookback_pick=pick).for_speed(0.3, 0.5)  # s_L 0.15, s_R 0.45
        seen = set()
        for seed in range(12):
            learner = GaitLearner(params, SeededRandom(seed))
            learner.decide([0.2, 1.0, 1.0, 0.5, 1.0, 0.5])  # legs 1 (1 step), 4, 6 (1 step) part-way through
            learner._pending = ([0.0] * (learner.network.rule_count - 1) + [1.0], (True,) * 6)
            learner.reinforce(learner.outcome_reward(True, 0.3, 0.3, 0.5))
            # now 1, 4, 6 have no step left: lifted together, the fall is nobody's choice
            learner.decide([0.05, 0.85, 0.85, 0.05, 0.55, 0.05])
            learner._pending = (learner._pending[0], (False, True, True, False, True, False))
            learner.outcome_reward(False, 0.0, 0.3, 0.5)
            seen.add(tuple(j for j, v in enumerate(learner._lookback or []) if v != 0.0))
        charged[pick] = seen
    assert charged["all"] == {(0, 3, 5)}
    assert charged["one"] == {(0,), (3,), (5,)}
    assert charged["sync"] == {(3,), (5,)}


def test_early_lift_penalty_replaces_a_full_steps_credit_for_a_leg_lifted_with_travel():
    import dataclasses

    params = dataclasses.replace(IMPROVED, early_lift_penalty=-1.5)
    for turn, expect_penalty in ((0.5, True), (0.0, False)):  # straight: never
        learner = GaitLearner(params.for_speed(0.3, turn), SeededRandom(0))
        learner.decide([1.0, 0.2, 1.0, 1.0, 1.0, 0.1])
        learner._pending = (learner._pending[0], (False, True, True, True, True, False))
        out = learner.outcome_reward(True, 0.3, 0.3, turn)
        main = 3.0
        bonus = IMPROVED.turn_stance_bonus if turn else IMPROVED.stance_bonus
        # leg 1 lifted with travel: the penalty (turning) or the main term, less the stance bonus either way
        assert out[0] == (-1.5 if expect_penalty else main) - bonus
        # leg 6 lifted without a step of travel (0.1 < s_R 0.45, or < 0.3 straight): the main term, no bonus
        assert out[5] == main
        assert out[1] == main + (bonus if 0.2 >= (0.15 if turn else 0.3) else 0.0)


def _python_equals_c(v_d, seed, params, turn, max_steps):
    """A run of the Python core and of the C fast path, equal bit for bit (every decision, the
    counts, the final network); returns its decisions."""
    from gait_controller.training import fastpath

    core = train(v_d, seed, params, max_steps=max_steps, turn=turn)
    fast = fastpath.train_fast(v_d, seed, params, max_steps=max_steps, network=True, history=True, turn=turn)
    assert [r.stance for r in core.history] == fast.stances
    assert (core.steps, core.converged, core.rules) == (fast.steps, fast.converged, fast.rules)
    assert core.network.weights == fast.weights and core.network.centres == fast.centres
    return [r.stance for r in core.history]


@pytest.mark.parametrize("v_d,seed,turn", [(0.3, 2, 0.5), (0.2, 1, -0.25), (0.4, 0, 0.25), (0.3, 5, 0.5), (0.2, 5, -0.25)])
def test_bound_cells_python_equals_c(v_d, seed, turn):
    """The one-leg look-back (its draw), the sync pick and the early-lift penalty: Python <-> C bit for
    bit at kappa != 0, every decision and the final network; and they change the run (not inert)."""
    import dataclasses

    from gait_controller.training import fastpath

    if not fastpath.available():
        pytest.skip("no C compiler for the fast path")
    runs = [_python_equals_c(v_d, seed, params, turn, 500) for params in (
        IMPROVED, dataclasses.replace(IMPROVED, lookback_pick="one"),
        dataclasses.replace(IMPROVED, lookback_pick="all", early_lift_penalty=0.0))]
    assert runs[0] != runs[2] and runs[1] != runs[2]
    if (v_d, seed, turn) in ((0.3, 2, 0.5), (0.4, 0, 0.25), (0.3, 5, 0.5)):  # here the sync pick changes the run too
        assert runs[0] != runs[1]


# -- the slow turning cells: leaving a dead end in fewer steps (fall flip, one-leg forced blame) --
def test_dead_end_fields_only_in_the_bound_cells_and_never_straight():
    import dataclasses

    from gait_controller.training.loop import task_params

    slow = task_params(IMPROVED, 0.3, 0.5)  # optimum = per-side bound
    assert (slow.fall_flip, slow.forced_blame_pick, slow.turn_stance_bonus) == (0.05, "front", 2.0)
    below = task_params(IMPROVED, 0.5, 0.25)  # optimum below the bound: off there
    assert (below.fall_flip, below.forced_blame_pick, below.turn_stance_bonus) == (0.0, "share", 0.0)
    assert task_params(IMPROVED, 0.3) == IMPROVED.for_speed(0.3)  # straight: left as given ...
    off = dataclasses.replace(IMPROVED, fall_flip=0.0, forced_blame_pick="share", turn_stance_bonus=0.0)
    for v_d, seed in ((0.3, 1), (0.1, 4)):  # ... and inert: the straight run is the one without them
        a, b = train(v_d, seed, IMPROVED), train(v_d, seed, off)
        assert [r.stance for r in a.history] == [r.stance for r in b.history] and a.network.weights == b.network.weights
    d = LearnerParams()
    assert (d.fall_flip, d.forced_blame_pick, d.turn_stance_bonus) == (0.0, "share", 0.0)  # defaults = before
    old = {k: v for k, v in IMPROVED.to_dict().items() if k not in ("fall_flip", "forced_blame_pick", "turn_stance_bonus")}
    back = LearnerParams.from_dict(old)  # records without the fields load, as before them
    assert (back.fall_flip, back.forced_blame_pick, back.turn_stance_bonus) == (0.0, "share", 0.0)


def _forced_fall(params, seed=0):
    """v_d 0.3, kappa 0.5 (s_L 0.15, s_R 0.45): legs 1, 3 (0.1) and 4 (0.4) lifted without a step of
    travel, legs 2, 5, 6 down: the fall is nobody's choice (a forced fall); legs 1 and 3 are in step."""
    learner = GaitLearner(params.for_speed(0.3, 0.5), SeededRandom(seed))
    x = [0.1, 0.85, 0.1, 0.4, 1.0, 0.55]
    learner.decide(x)
    learner._pending = (learner._pending[0], (False, True, False, False, True, True))
    return learner, learner.outcome_reward(False, 0.0, 0.3, 0.5)


def test_forced_blame_sync_blames_one_of_the_legs_in_step():
    import dataclasses

    blamed = {}
    for pick in ("share", "one", "sync", "front"):
        seen = set()
        for seed in range(16):
            _, out = _forced_fall(dataclasses.replace(IMPROVED, forced_blame_pick=pick), seed)
            seen.add(tuple(j for j in range(6) if out[j] < 0.0))
        blamed[pick] = seen
    assert blamed["sync"] == {(0,), (2,)}  # one of the in-step legs 1 and 3, never 4
    assert blamed["front"] == {(0,)}  # of the in-step legs 1 and 3 the front one, 1
    assert blamed["one"] == {(0,), (2,), (3,)}
    assert any(len(b) > 1 for b in blamed["share"])  # the 70 % share: several at once
    # straight, the pick is never used: the share as before, draw for draw
    straight = []
    for pick in ("sync", "share"):
        seen = []
        for seed in range(16):
            learner = GaitLearner(dataclasses.replace(IMPROVED, forced_blame_pick=pick).for_speed(0.3), SeededRandom(seed))
            learner.decide([0.1, 0.85, 0.1, 0.1, 1.0, 0.55])
            learner._pending = (learner._pending[0], (False, True, False, False, True, True))
            seen.append(learner.outcome_reward(False, 0.0, 0.3, 0.0))
        straight.append(seen)
    assert straight[0] == straight[1] and any(sum(v < 0.0 for v in out) > 1 for out in straight[0])


def test_forced_blame_front_keeps_the_front_most_leg_of_each_side():
    """"front": the candidates of "sync" (the lifted legs in step on their side, else every lifted
    leg), of them only the front-most of each side (legs 1, 2, 3 and 6, 5, 4 front to rear), then
    the draw between the two sides."""
    import dataclasses

    params = dataclasses.replace(IMPROVED, forced_blame_pick="front").for_speed(0.3, 0.5)  # s_L 0.15, s_R 0.45

    def blamed(x, stance, seeds=range(24)):
        seen = set()
        for seed in seeds:
            learner = GaitLearner(params, SeededRandom(seed))
            learner.decide(x)
            learner._pending = (learner._pending[0], stance)
            out = learner.outcome_reward(False, 0.0, 0.3, 0.5)
            seen.add(tuple(j for j in range(6) if out[j] < 0.0))
        return seen

    # legs 2, 3 in step on the left (0.1), legs 4, 5 in step on the right (0.4): leg 2 or leg 5
    assert blamed([1.0, 0.1, 0.1, 0.4, 0.4, 1.0], (True, False, False, False, False, True)) == {(1,), (4,)}
    # no two lifted legs in step: every lifted leg is a candidate, the front-most per side (1 and 5)
    assert blamed([0.05, 1.0, 0.1, 0.2, 0.3, 1.0], (False, True, False, False, False, True)) == {(0,), (4,)}
    # one side only (legs 4 and 6 in step on the right): leg 6, no draw
    assert blamed([1.0, 1.0, 1.0, 0.2, 1.0, 0.2], (True, True, True, False, True, False)) == {(5,)}


def test_fall_flip_turns_a_blamed_leg_at_once():
    import dataclasses

    for flip in (0.05, 0.0):
        learner, out = _forced_fall(dataclasses.replace(IMPROVED, fall_flip=flip))
        rule = learner.network.rule_count - 1
        w = learner.network.weights[rule]
        w[:] = [-0.9, 0.8, -0.9, -0.9, 0.8, 0.8]  # strongly "lift" for legs 1, 3, 4
        j = next(j for j in range(6) if out[j] < 0.0)  # the blamed leg (sync: 1 or 3)
        learner.reinforce(out)
        if flip:
            assert w[j] == flip  # down at the next decision from this same state
            assert all(w[m] < 0.0 for m in (0, 2, 3) if m != j)  # the lifted legs not blamed keep their lift
        else:
            assert -0.9 < w[j] < 0.0  # one step of the sign rule: still "lift"
    # a step that did not fall flips nothing
    learner = GaitLearner(IMPROVED.for_speed(0.3, 0.5), SeededRandom(0))
    learner.decide([1.0] * 6)
    learner.reinforce(learner.outcome_reward(True, 0.3, 0.3, 0.5))
    assert not learner._flip_due


def test_fall_flip_state_round_trips():
    import copy

    learner, out = _forced_fall(IMPROVED)
    state = copy.deepcopy(learner.get_state())
    assert state["fall_flip_due"] is True
    other = GaitLearner(IMPROVED.for_speed(0.3, 0.5), SeededRandom(5))
    other.set_state(state)
    learner.reinforce(out)
    other.reinforce(out)
    assert learner.network.weights == other.network.weights
    del state["fall_flip_due"]  # an older state: no flip pending
    other.set_state(state)
    assert not other._flip_due


@pytest.mark.parametrize("v_d,seed,turn", [(0.3, 0, 0.5), (0.2, 1, -0.25), (0.4, 1, 0.25), (0.3, 0, -0.5)])
def test_dead_end_fields_python_equals_c(v_d, seed, turn):
    """The fall flip, the one-leg forced blame (its draw, its front pick) and the turning stance
    bonus: Python <-> C bit for bit at kappa != 0, every decision and the final network; and each
    changes the run."""
    import dataclasses

    from gait_controller.training import fastpath

    if not fastpath.available():
        pytest.skip("no C compiler for the fast path")
    runs = [_python_equals_c(v_d, seed, params, turn, 400) for params in (
        IMPROVED, dataclasses.replace(IMPROVED, fall_flip=0.0), dataclasses.replace(IMPROVED, forced_blame_pick="share"),
        dataclasses.replace(IMPROVED, forced_blame_pick="one"), dataclasses.replace(IMPROVED, forced_blame_pick="sync"),
        dataclasses.replace(IMPROVED, turn_stance_bonus=0.0))]
    assert all(r != runs[0] for r in runs[1:])
