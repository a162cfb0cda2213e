"""The C fast path (gait_controller/training/_fastlearn.c) against the Python learner core, bit for bit.

Issue 5 point 6: "the fast path gives the same decisions as the learner core for the same random
draws".  Checked three ways: the kernel's own Mersenne Twister against random.Random; the
core's recorded draws replayed into the kernel (every decision, rule count, reward and the final
weights); and whole runs from the seed on many seeds and speeds, including the lockstep batches
the sweep uses.  Floats are compared by their hex form, so even a -0.0 for a 0.0 fails.
"""

import dataclasses
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from gait_controller.training import fastpath
from gait_controller.core.improved import IMPROVED
from gait_controller.core.learner import PAPER, GaitLearner, LearnerParams
from gait_controller.core.modes import MODES
from gait_controller.core.network import largest_singular_value
from gait_controller.core.rng import RecordingSource, SeededRandom
from gait_controller.training.loop import TrainingError, train

pytestmark = pytest.mark.skipif(not fastpath.available(), reason=f"no fast path: {fastpath.status()['reason']}")


def hexes(rows):
    return [[v.hex() for v in r] for r in rows]


def assert_same_run(core, fast):
    """Decisions, stability, dx, rewards, rule counts per step; steps, convergence, final network."""
    assert fast.steps == core.steps
    assert fast.converged == core.converged
    assert fast.rules == core.rules
    assert fast.stances == [h.stance for h in core.history]
    assert fast.rules_per_step == [h.rules for h in core.history]
    assert fast.stable == [h.stable for h in core.history]
    assert [v.hex() for v in fast.dx] == [h.dx.hex() for h in core.history]
    assert [v.hex() for v in fast.rewards] == [h.reward.hex() for h in core.history]
    assert hexes(fast.weights) == hexes(core.network.weights)
    assert hexes(fast.centres) == hexes(core.network.centres)
    assert fast.legs_down_mean() == core.legs_down_mean()


# -- the random stream: Python's MT19937, random(), uniform(), Box-Muller gauss with its cache --
@pytest.mark.parametrize("buffered", [False, True], ids=["plain", "normals-made-ahead"])
@pytest.mark.parametrize("seed", [0, 1, 42, 2**32 - 1, 2**32, 2**64 + 12345, -7])
def test_kernel_stream_equals_python_random(seed, buffered):
    """Also with the training mode's normals made ahead: a uniform draw between normals must
    rewind the stream to where gauss() would have left it (with or without a cached value)."""
    r = random.Random(1000 + abs(seed) % 97)
    kinds = [r.randrange(3) for _ in range(3000)]
    a = [r.uniform(-2.0, 2.0) for _ in kinds]
    b = [r.uniform(0.0, 3.0) for _ in kinds]
    py = random.Random(seed)
    expect = [py.random() if k == 0 else py.uniform(x, y) if k == 1 else py.gauss(x, y) for k, x, y in zip(kinds, a, b)]
    got = fastpath.rng_stream(seed, kinds, a, b, buffered=buffered)
    assert [v.hex() for v in got] == [v.hex() for v in expect]


def test_seed_key_matches_python_seeding():
    assert fastpath.seed_key(0) == [0]
    assert fastpath.seed_key(2**32 + 5) == [5, 1]
    assert fastpath.seed_key(-3) == [3]  # random.Random seeds with |seed|


# -- gamma = 0.01 * norm(W) (Eq. 11): the cyclic Jacobi of network.largest_singular_value ------------
def test_largest_singular_value_bit_identical():
    r = random.Random(7)
    cases = [[], [[0.0] * 6], [[1.0, 0, 0, 0, 0, 0]], [[0.3, -0.2, 0.0, 1.0, -1.0, 0.5]] * 3]
    for n in (2, 5, 12, 30, 64):
        rows = [[r.uniform(-1.0, 1.0) for _ in range(6)] for _ in range(n)]
        rows[0] = [0.0] * 6  # a fresh rule's zero row (learner.new_rule_weights = "zero")
        rows[1][3] = 0.0
        cases.append(rows)
    for rows in cases:
        assert fastpath.largest_singular_value_fast(rows).hex() == largest_singular_value(rows).hex()


# -- the same draws give the same decisions (RecordingSource -> replay) ---------------------------
@pytest.mark.parametrize("v_d,seed", [(0.9, 0), (0.4, 1), (0.1, 2), (0.65, 5)])
def test_replayed_core_draws_give_identical_run(v_d, seed):
    rec = RecordingSource(SeededRandom(seed))
    core = train(v_d, seed, rng=rec)
    fast = fastpath.train_fast(v_d, seed, draws=rec.draws, network=True, history=True)
    assert_same_run(core, fast)
    assert fast.draws_used == len(rec.draws)


def test_replay_decisions_follow_the_draws_not_the_seed():
    """Draws from seed 3 replayed under the label seed 0: the run is seed 3's."""
    rec = RecordingSource(SeededRandom(3))
    core = train(0.5, 3, rng=rec, max_steps=400)
    fast = fastpath.train_fast(0.5, 0, draws=rec.draws, max_steps=400, network=True, history=True)
    assert_same_run(core, fast)


def test_replay_running_out_is_an_error():
    rec = RecordingSource(SeededRandom(0))
    train(0.4, 0, rng=rec, max_steps=100)
    with pytest.raises(fastpath.FastPathError, match="ran out of recorded draws"):
        fastpath.train_fast(0.4, 0, draws=rec.draws[:-5], max_steps=100)


# -- whole runs from the seed --------------------------------------------------------------------------
@pytest.mark.parametrize("v_d,seed", [(0.9, 0), (0.9, 2), (0.4, 1), (0.1, 3), (0.3, 4), (0.75, 6)])
def test_full_runs_equal_core(v_d, seed):
    assert_same_run(train(v_d, seed), fastpath.train_fast(v_d, seed, network=True, history=True))


def test_short_runs_equal_core_across_the_sweep_grid():
    """19 speeds x 3 seeds, 250 steps each: decisions, rules and weights bit for bit."""
    for i in range(1, 20):
        v_d = round(0.05 * i, 10)
        for seed in (10, 11, 12):
            assert_same_run(train(v_d, seed, max_steps=250),
                            fastpath.train_fast(v_d, seed, max_steps=250, network=True, history=True))


def test_lockstep_batch_equals_single_runs():
    """train_many (8 lanes, then the 2-lane tail) gives each job exactly its train_fast result."""
    jobs = [(v, s) for v in (0.9, 0.55, 0.2, 0.05) for s in range(7)]
    many = fastpath.train_many(jobs)
    for (v, s), m in zip(jobs, many):
        one = fastpath.train_fast(v, s)
        assert (m.v_d, m.seed, m.steps, m.converged, m.rules, m.window_legs_down, m.draws_used) == (
            one.v_d, one.seed, one.steps, one.converged, one.rules, one.window_legs_down, one.draws_used)
    for lanes in (1, 2, 3):
        again = fastpath.train_many(jobs[:9], lanes=lanes)
        assert [(r.steps, r.rules, r.window_legs_down) for r in again] == [
            (r.steps, r.rules, r.window_legs_down) for r in many[:9]]


def test_bad_runs_are_refused():
    with pytest.raises(TrainingError, match="v_d"):
        fastpath.train_fast(1.5, 0)
    with pytest.raises(TrainingError, match="standing still"):
        fastpath.train_many([(0.5, 0), (0.0, 1)])
    with pytest.raises(TrainingError, match="positive"):
        fastpath.train_fast(0.5, 0, max_steps=0)


# -- parameters the kernel does not know fall back to the core ---------------------------------------
def test_unknown_nondefault_parameter_is_unsupported():
    Extended = dataclasses.make_dataclass("Extended", [("speed_input", bool, dataclasses.field(default=False))],
                                          bases=(LearnerParams,), frozen=True)
    assert fastpath.supports(Extended()) == (True, None)
    ok, why = fastpath.supports(Extended(speed_input=True))
    assert not ok and "speed_input" in why
    ok, why = fastpath.supports(dataclasses.replace(PAPER, new_rule_weights="copy"))
    assert not ok and "new_rule_weights" in why
    if "reward" in {f.name for f in dataclasses.fields(LearnerParams)}:
        ok, why = fastpath.supports(dataclasses.replace(PAPER, reward="shaped"))
        assert not ok and "reward = 'shaped'" in why
    with pytest.raises(fastpath.FastPathError, match="speed_input"):
        fastpath.train_fast(0.5, 0, Extended(speed_input=True))


def test_kernel_follows_changed_known_parameters():
    params = dataclasses.replace(PAPER, centre_noise_sd=0.08, weight_noise_sd=0.02, gamma_factor=0.05,
                                 noise_on_inactive_rules=False, initial_rules=3, mode="variant")
    assert_same_run(train(0.4, 9, params, max_steps=600),
                    fastpath.train_fast(0.4, 9, params, max_steps=600, network=True, history=True))


IMPROVED_VARIANTS = {
    "per_leg": dict(reward="per_leg", stance_bonus=0.3, fall_blame_down=0.2, limiter_penalty=-1.5),
    "per_leg_fixed_gamma": dict(reward="per_leg", gamma_fixed=0.05, stance_bonus=0.5),
    "per_leg_no_noise": dict(reward="per_leg", weight_noise_sd=0.0),
    "stance_rows": dict(new_rule_weights="stance", new_rule_weight=0.2),
    "nearest_rows": dict(new_rule_weights="nearest"),
    "legs_down_stop": dict(converge_legs_fraction=0.98),
    "all_at_once": dict(reward="per_leg", stance_bonus=0.3, fall_blame_down=0.0, gamma_fixed=0.03,
                        new_rule_weights="nearest", converge_legs_fraction=1.0),
    "short_step": dict(reward="per_leg", short_step_penalty=-2.0, stance_bonus=0.5),
    "winner_take_all": dict(winner_take_all=True),
    "quantised_no_centre_noise": dict(quantise_input=True, centre_noise_sd=0.0, new_rule_below=0.999),
    "quantised_with_noise": dict(quantise_input=True),
    "leg_level_raw_input": dict(new_rule_weights="leg_level", new_rule_weight=0.05),
    "leg_level_quantised": dict(new_rule_weights="leg_level", new_rule_weight=0.05, quantise_input=True,
                                centre_noise_sd=0.0, new_rule_below=0.999999),
    "leg_level_quantised_per_leg": dict(new_rule_weights="leg_level", new_rule_weight=-0.1, quantise_input=True,
                                        centre_noise_sd=0.0, new_rule_below=0.999999, reward="per_leg",
                                        gamma_fixed=0.1, stance_bonus=1.0, fall_blame_down=0.0),
    "fall_blame_share": dict(reward="per_leg", fall_blame_share=0.5, fall_blame_down=0.0, stance_bonus=0.5),
}


@pytest.mark.parametrize("name", sorted(IMPROVED_VARIANTS))
def test_improved_mode_parameters_equal_core(name):
    """The fields the improved mode adds to LearnerParams, alone and together, bit for bit."""
    kw = IMPROVED_VARIANTS[name]
    missing = [k for k in kw if k not in {f.name for f in dataclasses.fields(LearnerParams)}]
    assert not missing, f"stale variant: LearnerParams has no {', '.join(missing)}"
    params = dataclasses.replace(PAPER, mode=name, **kw)
    assert fastpath.supports(params) == (True, None)
    for v_d, seed in ((0.9, 0), (0.4, 1), (0.1, 2)):
        assert_same_run(train(v_d, seed, params, max_steps=900),
                        fastpath.train_fast(v_d, seed, params, max_steps=900, network=True, history=True))
    rec = RecordingSource(SeededRandom(4))
    core = train(0.3, 4, params, rng=rec, max_steps=600)
    assert_same_run(core, fastpath.train_fast(0.3, 4, params, draws=rec.draws, max_steps=600, network=True,
                                              history=True))


# -- the improved mode itself (gait_controller.core.improved.IMPROVED), change 6 "leg_level" included ------
IMPROVED_SPEEDS = (0.05, 0.1, 0.25, 0.4, 0.65, 0.9)


def test_improved_mode_is_supported_at_every_speed():
    for v_d in IMPROVED_SPEEDS + (1.0,):
        assert fastpath.supports(IMPROVED.for_speed(v_d)) == (True, None)
    assert fastpath.supports(IMPROVED) == (True, None)
    assert fastpath.verified(IMPROVED, warn=False)


@pytest.mark.parametrize("v_d,seed", [(0.05, 0), (0.05, 3), (0.4, 1), (0.4, 7), (0.9, 2), (0.9, 1), (0.15, 5)])
def test_improved_full_runs_equal_core(v_d, seed):
    """Every step's decision, stability, dx and reward, and the final network, bit for bit."""
    assert_same_run(train(v_d, seed, IMPROVED), fastpath.train_fast(v_d, seed, IMPROVED, network=True, history=True))


def test_improved_many_seeds_lockstep_equal_core():
    """6 speeds x 24 seeds through train_many's 8-lane lockstep (as the sweep runs them, several
    per-speed parameter sets in one call): steps, convergence, rules, legs down and the final
    weights of each seed (by float.hex, from train_fast) equal the Python core's."""
    jobs = [(v, s) for v in IMPROVED_SPEEDS for s in range(24)]
    many = fastpath.train_many(jobs, IMPROVED)
    grown = 0
    for (v, s), m in zip(jobs, many):
        core = train(v, s, IMPROVED)
        assert (m.steps, m.converged, m.rules, m.legs_down_mean()) == (
            core.steps, core.converged, core.rules, core.legs_down_mean()), (v, s)
        assert m.params == IMPROVED.for_speed(v)
        if s % 4 == 0:  # the weights too, for a quarter of the seeds (a network per run costs time)
            one = fastpath.train_fast(v, s, IMPROVED, network=True)
            assert (one.steps, one.rules) == (m.steps, m.rules)
            assert hexes(one.weights) == hexes(core.network.weights), (v, s)
            assert hexes(one.centres) == hexes(core.network.centres), (v, s)
        grown += core.rules - IMPROVED.initial_rules
    assert grown > 1000  # many new rules, i.e. many leg-level rows, were compared


def test_improved_runs_exercise_leg_level_means(monkeypatch):
    """The comparisons above test the case that matters: in these runs many new rules take, per
    leg, the mean over several earlier rules (not only the no-match default new_rule_weight)."""
    original = GaitLearner._leg_level_row
    rows = []

    def spy(self, z):
        row = original(self, z)
        counts = [sum(1 for c in self.network.centres if abs(c[j] - z[j]) < 1e-9) for j in range(6)]
        rows.append((row, counts))
        return row

    monkeypatch.setattr(GaitLearner, "_leg_level_row", spy)
    for v_d, seed in ((0.4, 1), (0.05, 0), (0.9, 1)):
        train(v_d, seed, IMPROVED)
    means = sum(1 for row, counts in rows for r, n in zip(row, counts) if n >= 2 and r != IMPROVED.new_rule_weight)
    defaults = sum(1 for row, counts in rows for r, n in zip(row, counts) if n == 0)
    assert means > 50 and defaults > 0


def test_self_check_catches_a_core_the_kernel_does_not_know(monkeypatch, capsys):
    """If the core's behaviour changed without the kernel, verified() says no and warns once."""
    original = GaitLearner.decide

    def all_down(self, x):
        original(self, x)
        self._pending = (self._pending[0], (True,) * 6)
        return (True,) * 6

    monkeypatch.setattr(GaitLearner, "decide", all_down)
    params = dataclasses.replace(PAPER, mode="drifted", centre_noise_sd=0.0500001)
    assert fastpath.verified(params) is False
    assert fastpath.verified(params) is False
    err = capsys.readouterr().err
    assert err.count("fast path not used for drifted mode") == 1 and "decisions differ" in err


@pytest.mark.parametrize("mode", sorted(MODES))
def test_every_registered_mode_is_fast_and_equal_or_cleanly_unsupported(mode):
    """When a mode (e.g. 'improved') is added, either the kernel runs it bit for bit or says why not."""
    params = MODES[mode]
    ok, why = fastpath.supports(params)
    if not ok:
        assert why and "C kernel does not implement" in why
        return
    assert fastpath.verified(params, warn=False), f"the C kernel is out of date with the core for {mode} mode"
    for v_d, seed in ((0.9, 0), (0.35, 1), (0.1, 2)):
        assert_same_run(train(v_d, seed, params, max_steps=800),
                        fastpath.train_fast(v_d, seed, params, max_steps=800, network=True, history=True))


# -- building and the fallback without a compiler ----------------------------------------------------
def test_build_from_scratch_into_the_cache_and_fallback_without_compiler(tmp_path):
    """A fresh process: builds into $HEXGAIT_CACHE_DIR; with no compiler, status says why."""
    code = (
        "from gait_controller.training import fastpath\nfrom gait_controller.analysis import sweep\n"
        "print(fastpath.status())\n"
        "print(sweep.run_batch([(0.9, 0, 'paper')])['learner'])\n"
    )
    env = dict(os.environ, HEXGAIT_CACHE_DIR=str(tmp_path / "cache"))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "'available': True" in out.stdout and "{'paper': 'fast'}" in out.stdout
    built = list((tmp_path / "cache").glob("fastlearn-*.so"))
    assert len(built) == 1 and not list((tmp_path / "cache").glob("*.tmp"))

    env = dict(os.environ, HEXGAIT_CACHE_DIR=str(tmp_path / "empty"), CC="no-such-compiler-here")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "'available': False" in out.stdout and "no-such-compiler-here" in out.stdout
    assert "Python core (fast path unavailable: no C compiler found" in out.stdout


def test_switch_off_by_environment(monkeypatch):
    monkeypatch.setenv("HEXGAIT_FASTPATH", "0")
    fastpath.reset()
    try:
        st = fastpath.status()
        assert st["available"] is False and "HEXGAIT_FASTPATH" in st["reason"]
    finally:
        monkeypatch.delenv("HEXGAIT_FASTPATH")
        fastpath.reset()
    assert fastpath.available()


# -- the benchmark's numpy baseline is the paper's algorithm (issue 5 point 6's yardstick) ---------------
REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))  # benchmarks/ lives beside the package, not inside it


def test_numpy_baseline_learns_the_paper_gaits():
    from benchmarks.numpy_baseline import numpy_train
    from gait_controller.core.metrics import legs_down_bound

    for v_d in (0.9, 0.4, 0.1):
        runs = [numpy_train(v_d, s) for s in range(4)]
        conv = [r for r in runs if r["converged"]]
        assert conv, f"the numpy baseline never converged at v_d = {v_d}"
        assert all(r["legs_down"] <= legs_down_bound(v_d) + 1e-9 and r["rules"] >= 2 for r in conv)
        if v_d == 0.9:
            assert all(r["legs_down"] == 3.0 for r in conv)  # the tripod (paper section 5)


def test_bench_fast_records():
    from benchmarks.learner_speed import bench_fast

    recs = {r["name"]: r for r in bench_fast(seeds=1, speeds=(0.9, 0.5), sweep_seeds=2, core=False)}
    assert set(recs) == {"learner_numpy_baseline", "learner_sweep_fast", "sweep_local_processes", "fast_vs_numpy"}
    base, fast, ratio = recs["learner_numpy_baseline"], recs["learner_sweep_fast"], recs["fast_vs_numpy"]
    assert base["steps"] > 0 and fast["steps"] > 0
    assert ratio["ratio"] == pytest.approx(fast["steps_per_second"] / base["steps_per_second"])
    assert ratio["met"] == (min(ratio["ratio"], ratio["ratio_cpu"]) >= 10.0)


# -- turning (kappa != 0): the turning plant, each side's stride, the per-side stopping bound ----------
TURNING_RUNS = [(0.3, 2, 0.5), (0.5, 1, -0.25), (0.2, 3, 1.0), (0.4, 0, -1.0), (0.9, 0, 0.5), (0.6, 4, 0.25),
                (0.1, 5, -0.5), (0.45, 6, 0.25)]


@pytest.mark.parametrize("mode", ["paper", "improved"])
@pytest.mark.parametrize("v_d,seed,turn", TURNING_RUNS)
def test_turning_runs_equal_core(mode, v_d, seed, turn):
    """Python <-> C at kappa != 0, bit for bit: every step and the final network (700 steps at most)."""
    params = MODES[mode]
    core = train(v_d, seed, params, max_steps=700, turn=turn)
    fast = fastpath.train_fast(v_d, seed, params, max_steps=700, network=True, history=True, turn=turn)
    assert_same_run(core, fast)
    assert fast.turn == turn and fast.params == core.params
    if mode == "improved":
        assert fast.params.input_turn == turn


def test_turning_converges_the_same_in_both():
    """Converged improved runs at kappa != 0 (the stopping rule's per-side bound in C) match."""
    conv = 0
    for v_d, turn in [(0.1, 0.5), (0.3, 1.0), (0.7, 0.25), (0.2, -0.5), (0.4, -0.25)]:
        core = train(v_d, 0, IMPROVED, turn=turn)
        fast = fastpath.train_fast(v_d, 0, IMPROVED, network=True, history=True, turn=turn)
        assert_same_run(core, fast)
        conv += core.converged
    assert conv >= 4


def test_turning_lockstep_batch_equals_single_runs():
    """train_many with a turn per job (several turns and speeds in one call, both modes)."""
    jobs = [(v, s, k) for v in (0.2, 0.5) for k in (0.0, 0.25, -1.0) for s in range(3)]
    for params in (PAPER, IMPROVED):
        many = fastpath.train_many(jobs, params, max_steps=400)
        for (v, s, k), m in zip(jobs, many):
            one = fastpath.train_fast(v, s, params, max_steps=400, turn=k)
            assert (m.v_d, m.turn, m.seed, m.steps, m.converged, m.rules, m.window_legs_down, m.draws_used) == (
                one.v_d, one.turn, one.seed, one.steps, one.converged, one.rules, one.window_legs_down, one.draws_used)
        # turn 0 in a mixed batch is the straight run (the old two-field jobs)
        straight = fastpath.train_many([(v, s) for v, s, k in jobs if k == 0.0], params, max_steps=400)
        assert [(r.steps, r.rules) for r in straight] == [(m.steps, m.rules) for (_v, _s, k), m in zip(jobs, many)
                                                         if k == 0.0]


def test_bad_turns_are_refused():
    with pytest.raises(TrainingError, match="turn must be .*1.5"):
        fastpath.train_fast(0.5, 0, turn=1.5)
    with pytest.raises(TrainingError, match="turn must be .*nan"):
        fastpath.train_many([(0.5, 0, 0.0), (0.5, 1, float("nan"))])


def test_lookback_cells_equal_core():
    """Cells where the optimum is below the per-side bound: the look-back credit and the optimum's
    stopping target in C give the Python run, bit for bit, alone and in a lockstep batch."""
    runs = [(0.5, 1, 0.25), (0.5, 0, 0.5), (0.6, 2, -0.25)]
    batch = fastpath.train_many(runs, IMPROVED, max_steps=500)
    for (v_d, seed, turn), b in zip(runs, batch):
        core = train(v_d, seed, IMPROVED, max_steps=500, turn=turn)
        assert core.params.lookback_penalty < 0.0
        fast = fastpath.train_fast(v_d, seed, IMPROVED, max_steps=500, network=True, history=True, turn=turn)
        assert_same_run(core, fast)
        assert (b.converged, b.steps, b.rules) == (core.converged, core.steps, core.rules)
    assert batch[0].converged  # (0.5, 0.25) seed 1: 90 steps, at the optimum's 3 legs down


def test_failure_trace_and_stagnant_lift_equal_core():
    """The failure trace (every trace_on, with a decay) and the stagnant-lift credit in C give the
    Python run bit for bit at kappa != 0, alone and in a lockstep batch; (0.5, 0.5) seed 18 goes
    through a stagnating stretch (the stagnant-lift credit acts there)."""
    import dataclasses

    variants = [
        (IMPROVED, [(0.5, 18, 0.5), (0.6, 3, -0.25), (0.4, 1, 0.5)]),
        (dataclasses.replace(IMPROVED, trace_on="failure", trace_decay=0.7, trace_steps=3), [(0.5, 2, -0.5)]),
        (dataclasses.replace(IMPROVED, trace_on="fall", trace_penalty=-2.5, trace_spread=False, stagnant_lift_window=20),
         [(0.5, 4, 0.25), (0.5, 5, -0.5)]),
    ]
    batches = []
    for params, runs in variants:
        batch = fastpath.train_many(runs, params, max_steps=400)
        batches.append(batch)
        for (v_d, seed, turn), b in zip(runs, batch):
            core = train(v_d, seed, params, max_steps=400, turn=turn)
            fast = fastpath.train_fast(v_d, seed, params, max_steps=400, network=True, history=True, turn=turn)
            assert_same_run(core, fast)
            assert (b.converged, b.steps, b.rules) == (core.converged, core.steps, core.rules)
    assert batches[0][0].converged and batches[0][0].steps == 217  # past its stagnating stretch
    with pytest.raises(fastpath.FastPathError, match="trace_steps = 17"):
        fastpath.train_fast(0.5, 0, dataclasses.replace(IMPROVED, trace_steps=17), turn=0.25)
