"""Scenario files (scenarios/scenario.py): the format, the v_d profile, segments, and validation
that lists every problem at once with its key named."""

from pathlib import Path

import pytest

from scenarios.scenario import (
    ScenarioError,
    find_segments,
    library_dir,
    load_scenario,
    loads_scenario,
    resolve_scenario_path,
)

MINIMAL = """
name = "m"
steps = 20
[speed]
constant = 0.9
"""


def problems_of(text: str) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, "bad.toml")
    err = info.value
    # The exception text carries every problem too (that is what `hexgait run` prints).
    for p in err.problems:
        assert p in str(err)
    assert str(err).startswith("bad.toml: ")
    return err.problems


def test_minimal_scenario_defaults():
    s = loads_scenario(MINIMAL)
    assert (s.name, s.steps, s.gait_period, s.algorithm, s.step_size) == ("m", 20, 1.0, "gauss-seidel", 1.0)
    assert (s.learning, s.seed, s.log_scene, s.faults) == (False, 0, True, ())
    assert s.expect.max_falls is None and s.expect.transient == 5
    assert [s.v_d_at(n) for n in (1, 20)] == [0.9, 0.9]


def test_jacobi_default_step_size_is_half_the_gait_period():
    """DESIGN 5: Jacobi needs h <= T/2 with T/h an integer."""
    s = loads_scenario(MINIMAL + '[master]\nalgorithm = "jacobi"\n')
    assert s.step_size == 0.5
    s = loads_scenario(MINIMAL.replace("steps = 20", "steps = 20\ngait_period = 2.0") + '[master]\nalgorithm = "jacobi"\nstep_size = 0.5\n')
    assert s.step_size == 0.5 and s.gait_period == 2.0


def test_speed_steps_profile_and_segments():
    s = loads_scenario('name = "s"\nsteps = 30\n[speed]\nsteps = [[1, 0.1], [11, 0.5], [21, 0.0]]\n')
    assert [s.v_d_at(n) for n in (1, 10, 11, 20, 21, 30)] == [0.1, 0.1, 0.5, 0.5, 0.0, 0.0]
    segs = s.segments()
    assert [(g.first, g.last, g.v_d_first, g.kind) for g in segs] == [
        (1, 10, 0.1, "constant"), (11, 20, 0.5, "constant"), (21, 30, 0.0, "constant")]
    assert list(segs[1].evaluated(5)) == list(range(16, 21))


def test_ramp_interpolates_exactly_and_holds_after_the_last_point():
    s = loads_scenario('name = "r"\nsteps = 30\n[speed]\nramp = [[1, 0.1], [5, 0.1], [13, 0.9], [20, 0.9]]\n')
    assert [s.v_d_at(n) for n in range(5, 14)] == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    assert s.v_d_at(30) == 0.9
    kinds = [(g.first, g.last, g.kind) for g in s.segments()]
    assert kinds == [(1, 5, "constant"), (6, 12, "ramp"), (13, 30, "constant")]


def test_faults_cut_segments_and_set_leg_ok():
    s = loads_scenario(MINIMAL.replace("[speed]", "faults = [[8, 3, false], [15, 3, true]]\n[speed]"))
    assert s.leg_ok_at(7) == (True,) * 6
    assert s.leg_ok_at(8) == (True, True, False, True, True, True)
    assert s.leg_ok_at(15) == (True,) * 6
    segs = s.segments()
    assert [(g.first, g.last) for g in segs] == [(1, 7), (8, 14), (15, 20)]
    assert "leg 3 failed" in segs[1].label()


def test_find_segments_merges_single_step_changes_into_one_ramp():
    v = [0.1, 0.1, 0.2, 0.3, 0.4, 0.4, 0.4]
    ok = [(True,) * 6] * 7
    segs = find_segments(v, ok)
    assert [(g.first, g.last, g.kind) for g in segs] == [(1, 2, "constant"), (3, 4, "ramp"), (5, 7, "constant")]


def test_every_problem_is_listed_at_once_each_naming_its_key():
    text = """
name = 3
steps = 10
colour = "red"
faults = [[12, 7, false], [1, 2, "no"]]
[master]
algorithm = "euler"
step_size = 0.3
[speed]
constant = 1.5
[controller]
seed = -1
learning = "yes"
[log]
scene = 1
[expect]
max_falls = "none"
[[expect.segment]]
at = 20
gait = "trot"
"""
    probs = problems_of(text)
    expected = [
        "colour: unknown key",
        "name: must be text, got an integer (3)",
        "faults[0] step: must be at most 10, got 12",  # a step beyond the run
        "faults[0] leg: must be a leg number 1..6 (the hexapod has six legs), got 7",
        "faults[1] ok: must be true or false, got text ('no')",
        "master.algorithm: must be one of gauss-seidel, jacobi, got 'euler'",
        "master.step_size: gait_period / step_size must be an integer (h = T/n: docs/fmus.md, Behaviour), got 1 / 0.3 = 3.33333",
        "speed.constant: must lie in [0, 1], got 1.5",
        "controller.seed: must be at least 0, got -1",
        "controller.learning: must be true or false, got text ('yes')",
        "log.scene: must be true or false, got an integer (1)",
        "expect.max_falls: must be an integer, got text ('none')",
        "expect.segment[0].at: must be at most 10, got 20",
        "expect.segment[0].gait: unknown gait 'trot'",
    ]
    for e in expected:
        assert any(p.startswith(e) for p in probs), f"missing problem {e!r} in {probs}"
    assert len(probs) == len(expected)


def test_missing_required_keys():
    probs = problems_of('description = "nothing else"\n')
    assert [p.split(":")[0] for p in probs] == ["name", "steps", "speed"]


@pytest.mark.parametrize(
    "speed, problem",
    [
        ("constant = -0.1", "speed.constant: must lie in [0, 1], got -0.1"),
        ("constant = nan", "speed.constant: must be finite, got nan"),
        ("steps = [[1, 0.2], [5, 1.2]]", "speed.steps[1] v_d: must lie in [0, 1], got 1.2"),
        ("steps = [[2, 0.2]]", "speed.steps[0] step: the first entry must be at step 1"),
        ("steps = [[1, 0.2], [30, 0.4]]", "speed.steps[1] step: must be at most 20, got 30"),
        ("ramp = [[1, 0.2], [10, 0.4], [5, 0.1]]", "speed.ramp[2] step: steps must ascend, got 5 after 10"),
        ("ramp = [[1, 0.2, 3]]", "speed.ramp[0]: must be a [step, v_d] pair"),
        ("ramp = []", "speed.ramp: must be a non-empty list"),
        ("constant = 0.5\nramp = [[1, 0.1]]", "speed: give exactly one of constant, steps, ramp (got constant, ramp)"),
        ("steady = 0.5", "speed.steady: unknown key"),
        ('constant = "fast"', "speed.constant: must be a number, got text ('fast')"),
    ],
)
def test_speed_problems_name_the_key(speed, problem):
    probs = problems_of(f'name = "s"\nsteps = 20\n[speed]\n{speed}\n')
    assert any(p.startswith(problem) for p in probs), probs


def test_step_size_rules_of_design_5():
    base = MINIMAL + "[master]\n"
    assert any(p.startswith("master.step_size: must not exceed gait_period 1 s") for p in problems_of(base + "step_size = 2.0\n"))
    assert any(p.startswith("master.step_size: must be positive, got 0.0") for p in problems_of(base + "step_size = 0.0\n"))
    assert any(p.startswith("master.step_size: jacobi needs step_size <= gait_period / 2")
               for p in problems_of(base + 'algorithm = "jacobi"\nstep_size = 1.0\n'))
    assert loads_scenario(base + "step_size = 0.1\n").step_size == 0.1  # 1 / 0.1 is 10 up to rounding


def test_segment_expectations_must_point_at_a_constant_stretch_longer_than_the_transient():
    text = 'name = "r"\nsteps = 30\n[speed]\nramp = [[1, 0.1], [5, 0.1], [13, 0.9]]\n[expect]\ntransient = 6\n'
    probs = problems_of(text + "[[expect.segment]]\nat = 8\n[[expect.segment]]\nat = 2\n[[expect.segment]]\ngait = \"tripod\"\n")
    assert any(p.startswith("expect.segment[0].at: step 8 lies in a ramp (steps 6-12") for p in probs), probs
    assert any(p.startswith("expect.segment[1].at: the segment of step 2 (steps 1-5 (v_d 0.1)) is not longer than expect.transient = 6") for p in probs), probs
    assert any(p.startswith("expect.segment[2].at: missing") for p in probs), probs


def test_top_level_key_after_a_table_gets_a_hint():
    probs = problems_of('name = "s"\nsteps = 20\n[speed]\nconstant = 0.5\nfaults = [[3, 1, false]]\n')
    assert probs == ["speed.faults: unknown key (known here: constant, steps, ramp); "
                     "top-level key 'faults' must come before the first [table] header"]


def test_toml_syntax_error_and_missing_file(tmp_path):
    probs = problems_of('name = "s"\nsteps = \n')
    assert len(probs) == 1 and probs[0].startswith("not valid TOML")
    with pytest.raises(ScenarioError, match="file not found"):
        load_scenario(tmp_path / "nope.toml")


def test_loaded_file_keeps_its_text_for_the_log(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(MINIMAL, encoding="utf-8")
    s = load_scenario(p)
    assert s.text == MINIMAL and s.source == str(p)


LIBRARY = sorted(library_dir().glob("*.toml"))


def test_the_library_has_the_six_scenarios_of_issue_4():
    names = {p.stem for p in LIBRARY}
    assert {"tripod-0.9", "four-legs-0.4", "slow-0.1", "speed-ramp", "learning-from-scratch", "leg-failure"} <= names


@pytest.mark.parametrize("path", LIBRARY, ids=[p.stem for p in LIBRARY])
def test_library_scenarios_load_and_expect_something(path: Path):
    s = load_scenario(path)
    assert s.name == path.stem
    assert s.description
    assert s.expect.max_falls is not None or s.expect.segments
    assert resolve_scenario_path(path.stem) == path
