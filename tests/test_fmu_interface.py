"""The closed-loop interface of DESIGN 4-5 on both builds: v_cmd, decided_by, the late-command
handshake, the refused turn and geometry, and refusal texts that are the same word for word.

Every test runs on the pythonfmu and on the native build (the ``each_build`` fixture of tests/conftest.py).
"""

from __future__ import annotations

import math

import pytest
from conftest_fmu import run_libcosim

from scenarios.master import CONNECTIONS, CONTROLLER, PLANT, CoupledSimulation, FmuCallError, FmuInstance

LATE = "late command at gait boundary 1: the plant's applied = 0, but the decision it had to carry out in the gait step just ended is number 1"
CAUSE_AND_FIX = (
    "the master delivered the command one macro step late (Jacobi with h = T, or Gauss-Seidel with the plant "
    "stepped first); use h <= T/2 with Jacobi, or Gauss-Seidel with the controller stepped first"
)


# -- the wiring ----------------------------------------------------------------------------------


def test_connections_are_those_of_design_section_4():
    want = (
        {(CONTROLLER, f"p_{i}", PLANT, f"p_{i}") for i in range(1, 7)}
        | {(CONTROLLER, "v_cmd", PLANT, "v_d"), (CONTROLLER, "turn_cmd", PLANT, "turn"), (CONTROLLER, "decisions", PLANT, "decision")}
        | {(PLANT, f"leglim_{i}", CONTROLLER, f"leglim_{i}") for i in range(1, 7)}
        | {(PLANT, o, CONTROLLER, o) for o in ("stable", "dx", "applied")}
    )
    assert set(CONNECTIONS) == want and len(CONNECTIONS) == len(want)


def test_external_inputs_are_v_d_turn_and_leg_ok_only(each_build):
    """What is left free once the pair is coupled: the controller's v_d and turn, the plant's leg_ok_i."""
    _name, paths = each_build
    coupled = {(d, i) for _s, _o, d, i in CONNECTIONS}
    free = set()
    for inst, model in ((CONTROLLER, "GaitController"), (PLANT, "HexapodPlant")):
        with FmuInstance(paths[model], inst) as f:
            free |= {(inst, n) for n in f.names("input") if (inst, n) not in coupled}
    assert free == {(CONTROLLER, "v_d"), (CONTROLLER, "turn")} | {(PLANT, f"leg_ok_{i}") for i in range(1, 7)}


@pytest.mark.parametrize("algorithm,spg", [("gauss-seidel", 1), ("jacobi", 2), ("jacobi", 4)])
def test_the_plant_walks_at_v_cmd_and_reports_each_decision(each_build, algorithm, spg):
    """In time, the plant applies decision k in gait step k; it walks at the controller's v_cmd."""
    _name, paths = each_build
    sim = CoupledSimulation(paths["GaitController"], paths["HexapodPlant"], algorithm=algorithm, steps_per_gait=spg)
    recs = sim.run(40, v_d=0.9).records
    assert [r.applied for r in recs] == [r.k for r in recs]
    assert all(r.v_cmd == 0.9 for r in recs)
    assert all(r.decided_by in (1, 2, 3, 4) for r in recs)
    assert all(r.stable and r.dx == 0.9 for r in recs[5:])


def test_standing_still_is_decided_by_stand(each_build):
    _name, paths = each_build
    recs = CoupledSimulation(paths["GaitController"], paths["HexapodPlant"]).run(3, v_d=0.0).records
    assert [(r.v_cmd, r.decided_by, r.x) for r in recs] == [(0.0, 0, 0.0)] * 3


# -- the late-command handshake (DESIGN 5) -----------------------------------------------------


def test_jacobi_at_h_equal_T_stops_with_the_handshake_message(each_build):
    """The master's own up-front refusal lifted, Jacobi at h = T delivers every command a macro
    step late: the controller refuses at the first boundary after the first step, instead of a
    silently different trajectory."""
    name, paths = each_build
    sim = CoupledSimulation(paths["GaitController"], paths["HexapodPlant"], algorithm="jacobi", steps_per_gait=1,
                            refuse_late_jacobi=False)
    with pytest.raises(FmuCallError) as e:
        sim.run(20, v_d=0.9)
    assert e.value.instance == CONTROLLER and e.value.function == "fmi2DoStep" and e.value.t == 1.0
    assert e.value.status == (3 if name == "native" else 2)  # fmi2Error; pythonfmu can only Discard
    assert f"GaitController: {LATE}: {CAUSE_AND_FIX}" in [line.message for line in e.value.lines]


def test_libcosim_at_h_equal_T_stops_instead_of_a_silent_different_result(each_build):
    """libcosim's fixed-step master is Jacobi: at h = T it used to end at a wrong x with status ok
    (issue 10); now its step fails at the second gait boundary, where the controller refuses."""
    _name, paths = each_build
    assert run_libcosim(paths, 0.9, 30, per_gait=1) == {"failed_at_gait_step": 2}
    assert len(run_libcosim(paths, 0.9, 30, per_gait=2)) == 30


def test_gauss_seidel_with_the_plant_first_is_refused(each_build):
    """Plant first at h = T: the plant's first gait step carries out the controller's start outputs
    (decision 0) before any decision is made; the controller sees applied = 0 at boundary 0."""
    _name, paths = each_build
    with FmuInstance(paths["GaitController"], CONTROLLER) as c, FmuInstance(paths["HexapodPlant"], PLANT) as p:
        c.initialize({}, {"v_d": 0.9})
        p.initialize({})
        ctl = c.get(c.names("output"))
        p.set({i: ctl[o] for _s, o, d, i in CONNECTIONS if d == PLANT})
        p.do_step(0.0, 1.0)
        plant = p.get(p.names("output"))
        c.set({i: plant[o] for _s, o, d, i in CONNECTIONS if d == CONTROLLER})
        with pytest.raises(FmuCallError) as e:
            c.do_step(0.0, 1.0)
        assert (
            "late command at gait boundary 0: the plant's applied = 0, but no gait step can have ended before the first "
            "decision (its start value is -1): the plant was stepped before the controller, or the master did not pass "
            "the plant's start outputs on; use h <= T/2 with Jacobi, or Gauss-Seidel with the controller stepped first, "
            "and pass every output on before the first step"
        ) in str(e.value)


def test_gauss_seidel_with_the_plant_first_at_half_T_is_in_time(each_build):
    """At h = T/2 the plant's first step ends no gait step, so plant-first is as good as Jacobi."""
    _name, paths = each_build
    with FmuInstance(paths["GaitController"], CONTROLLER) as c, FmuInstance(paths["HexapodPlant"], PLANT) as p:
        c.initialize({}, {"v_d": 0.9})
        p.initialize({})
        for n in range(20):
            p.do_step(n * 0.5, 0.5)
            plant = p.get(p.names("output"))
            c.set({i: plant[o] for _s, o, d, i in CONNECTIONS if d == CONTROLLER})
            c.do_step(n * 0.5, 0.5)
            ctl = c.get(c.names("output"))
            p.set({i: ctl[o] for _s, o, d, i in CONNECTIONS if d == PLANT})
        assert plant["applied"] == 10 and plant["x"] > 0.0


def test_an_unconnected_applied_is_not_checked(each_build):
    """applied = -1 (its default: no plant reports back) switches the check off."""
    _name, paths = each_build
    with FmuInstance(paths["GaitController"], CONTROLLER) as c:
        c.initialize({}, {"v_d": 0.9})
        for n in range(5):
            c.do_step(float(n), 1.0)
        assert c.get(["decisions"])["decisions"] == 5


# -- refusals: the same words on both builds -----------------------------------------------------


def _refusals(paths, model: str, parameters: dict, inputs: list[dict], h: float = 1.0, steps: int = 2) -> list[str]:
    """Everything the FMU logs at error level while it is initialised with ``parameters`` and
    stepped ``steps`` times, ``inputs[n]`` set before step n (a refused call is not retried)."""
    with FmuInstance(paths[model], "x") as f:
        try:
            f.initialize(parameters)
        except FmuCallError:
            pass  # native: fmi2Error at once; pythonfmu latches and refuses the next doStep
        for n in range(steps):
            if n < len(inputs) and inputs[n]:
                try:
                    f.set(inputs[n])
                except FmuCallError:
                    pass  # native refuses a setter at once, pythonfmu latches it
            try:
                f.do_step(n * h, h)
            except FmuCallError:
                pass
        return [line.message for line in f.log if line.status >= 3]


PROVOCATIONS = {
    "controller v_d 1.5": ("GaitController", {}, [{"v_d": 1.5}]),
    "controller v_d nan": ("GaitController", {}, [{"v_d": math.nan}]),
    "controller leglim_3 -0.25": ("GaitController", {}, [{"leglim_3": -0.25}]),
    "controller dx inf": ("GaitController", {}, [{"dx": math.inf}]),
    "controller turn -2 (range)": ("GaitController", {}, [{"turn": -2.0}]),
    "controller late command": ("GaitController", {}, [{"v_d": 0.9}, {"applied": 0}]),
    "controller hip_spacing 14": ("GaitController", {"hip_spacing": 14.0}, []),
    "controller max_leglim 8": ("GaitController", {"max_leglim": 8.0}, []),
    "controller gait_period -1": ("GaitController", {"gait_period": -1.0}, []),
    "controller parameter after init": ("GaitController", {}, [{"seed": 3}]),
    "controller h 0.4": ("GaitController", {}, [], 0.4),
    "controller h 2": ("GaitController", {}, [], 2.0),
    "plant v_d -0.1": ("HexapodPlant", {}, [{"v_d": -0.1}]),
    "plant turn nan (range)": ("HexapodPlant", {}, [{"turn": math.nan}]),
    "plant turn 1.5 (range)": ("HexapodPlant", {}, [{"turn": 1.5}]),
    "plant max_leglim 0": ("HexapodPlant", {"max_leglim": 0.0}, []),
    "plant hip_spacing -1": ("HexapodPlant", {"hip_spacing": -1.0}, []),
    "plant output set": ("HexapodPlant", {}, [{}, {"x": 1.0}]),
    "plant h 0.3": ("HexapodPlant", {"gait_period": 1.0}, [], 0.3),
}


@pytest.fixture(scope="module")
def refusal_texts(fmus, native):
    return {b: {k: _refusals(paths, *case) for k, case in PROVOCATIONS.items()}
            for b, paths in (("pythonfmu", fmus), ("native", native))}


@pytest.mark.parametrize("case", list(PROVOCATIONS))
def test_both_builds_refuse_with_the_same_text(refusal_texts, case):
    py, c = refusal_texts["pythonfmu"][case], refusal_texts["native"][case]
    assert py, f"{case}: nothing refused"
    assert py == c


def test_refusal_texts_quote_the_meaning_not_the_unit(refusal_texts):
    """The range refusal ends with the variable's meaning in parentheses, no '[unit]' (issue 10 point 8)."""
    for build_texts in refusal_texts.values():
        (msg, *_rest) = build_texts["controller v_d 1.5"]
        assert msg.startswith("GaitController: v_d = 1.5 refused: must be a finite number in [0, 1] (desired furthering")
        assert msg.endswith("all legs down)")


def test_refusal_texts_name_cause_and_fix(refusal_texts):
    texts = refusal_texts["native"]
    assert texts["controller late command"][0] == f"GaitController: {LATE}: {CAUSE_AND_FIX}"
    assert texts["controller hip_spacing 14"][0].startswith(
        "GaitController: geometry hip_spacing = 14.0, max_leglim = 10.0 refused: the bank was trained on hip_spacing = 12.0, max_leglim = 10.0"
    )


def test_both_controllers_play_a_turn_and_command_it(fmus, native):
    """Both builds play a turn (the native policy is native/gait_policy.c) and command it as
    turn_cmd: nothing refused, the same first decision."""
    out = {}
    for build, paths in (("pythonfmu", fmus), ("native", native)):
        assert _refusals(paths, "GaitController", {}, [{"turn": 0.5}]) == [], build
        with FmuInstance(paths["GaitController"], CONTROLLER) as c:
            c.initialize({}, {"v_d": 0.9, "turn": 0.5})
            c.do_step(0.0, 1.0)
            out[build] = c.get(["turn_cmd", "v_cmd", "decided_by"] + [f"p_{i}" for i in range(1, 7)])
    # the test bank plays "nearest": the turn asked for and v_d itself are commanded (the policies
    # that cap the speed at a turn, T2, are compared in tests/test_native_turning_policy.py)
    assert out["pythonfmu"]["turn_cmd"] == 0.5 and out["pythonfmu"]["v_cmd"] == 0.9
    assert out["native"] == out["pythonfmu"]


def test_readme_variable_tables_are_generated_from_the_slave_tables():
    """One source: the variable tables of docs/fmus.md are what the VarSpec tables of fmu_src/ generate."""
    from pathlib import Path

    from fmu_src.native_build import readme_tables

    readme = (Path(__file__).resolve().parent.parent / "docs" / "fmus.md").read_text(encoding="utf-8")
    for model, table in readme_tables().items():
        assert f"## {model}.fmu variables\n\n{table}\n" in readme, (
            f"docs/fmus.md's {model} table is stale: regenerate it with python -m fmu_src.native_build --readme-tables"
        )
