"""The library's turning scenarios through every build (issue 13 point 5, done-means): the
pythonfmu pair, the native pair, HexapodWalk.fmu (both coupled in one native FMU) and the
in-process stand-in walk the same gait steps, bit for bit (poses and turns included), the
runner's pursuit steering all four alike from the pose, and every expectation holds.  And under
every master: Jacobi at h = T/2 and T/4, Gauss-Seidel with sub-steps, both SSP packages, and
libcosim reading the SSP itself walk the path of Gauss-Seidel at h = T (below).

The FMUs are those of `hexgait build` (the default bank, the lookahead policy), built once here.
"""

from __future__ import annotations

import pytest

from scenarios.runner import FmuCoSimulation, InProcessCoSimulation, SystemFmuCoSimulation, run_scenario
from scenarios.scenario import library_dir, load_scenario

TURNING = sorted(p.stem for p in library_dir().glob("*.toml")
                 if (lambda sc: sc.path is not None or any(v for _s, v in sc.turn_points))(load_scenario(p)))


@pytest.fixture(scope="module")
def build(copy_default_build):
    """The default build (pythonfmu and native/), a copy for this module (`hexgait run` is handed it)."""
    return copy_default_build("paths")


def test_the_library_has_the_turning_scenarios():
    assert {"circle", "figure-eight", "slalom", "path-with-leg-failure"} <= set(TURNING)


@pytest.mark.parametrize("name", TURNING)
def test_turning_scenario_walks_alike_in_every_build_and_meets_its_expectations(build, name):
    from gait_controller.core.bank import load_bank
    from scenarios.runner import default_bank

    sc = load_scenario(library_dir() / f"{name}.toml")
    runs = {
        "native": FmuCoSimulation(build / "native", sc.algorithm, sc.gait_period, sc.step_size, sc.learning, sc.seed),
        "system": SystemFmuCoSimulation(build / "native", sc.gait_period, sc.step_size, sc.learning, sc.seed),
        "pythonfmu": FmuCoSimulation(build, sc.algorithm, sc.gait_period, sc.step_size, sc.learning, sc.seed),
        "in-process": InProcessCoSimulation(load_bank(default_bank(build, progress=False).path)),
    }
    results = {k: run_scenario(sc, cosim) for k, cosim in runs.items()}
    ref = results["native"]
    assert ref.ok, [(c.name, c.detail) for c in ref.failed_checks]
    if sc.path is not None:
        assert ref.reached and len(ref.steps) < sc.steps
    assert any(s.turn for s in ref.steps) and any(s.heading for s in ref.steps)
    want = [s.to_message() for s in ref.steps]
    for k, r in results.items():
        assert [s.to_message() for s in r.steps] == want, f"{name}: {k} walks differently from the native pair"
        assert [(c.name, c.ok) for c in r.checks] == [(c.name, c.ok) for c in ref.checks]


def test_hexgait_run_system_follows_a_path_through_hexapodwalk(build, tmp_path, capsys):
    import json

    from hexgait.cli import main

    rc = main(["run", "figure-eight", "--system", "--build-dir", str(build), "--out", str(tmp_path / "f8.mcap"),
               "--json", "--no-progress"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["failed"] == [] and out["error"] is None, out["checks"]
    s = out["summary"]
    assert s["path_reached"] and s["steps"] < 200 and s["falls"] == 0 and s["max_path_error"] <= 1.5
    names = [c["name"] for c in out["checks"]]
    assert names[:3] == ["path_end", "max_path_error", "returns_within"]


# -- the same path under every master (DESIGN 5: "no silent wrong results under any master") ------
#
# The pursuit sets the controller's turn before each gait step from the plant's pose after the
# last one.  Under Jacobi, and under Gauss-Seidel with sub-steps, that pose must still be the one
# at the gait boundary and the turn must reach the controller in the doStep that starts there:
# fed a communication step late, the controller would decide from the previous turn and the walk
# would drift off the reference path without any error.  The reference is the native pair under
# Gauss-Seidel at h = T; every other setting must give the same gait steps (strokes, pose, turn,
# turn_cmd: the whole /hexapod/step message), the same expectations and the same end.

MASTER_SCENARIOS = ("circle", "path-with-leg-failure")


@pytest.fixture(scope="module")
def reference(build):
    """Per scenario: its run on the native pair, Gauss-Seidel, h = T."""
    out = {}
    for name in MASTER_SCENARIOS:
        sc = load_scenario(library_dir() / f"{name}.toml")
        out[name] = run_scenario(sc, FmuCoSimulation(build / "native", "gauss-seidel", sc.gait_period, sc.gait_period))
        assert out[name].ok and any(s.turn for s in out[name].steps)
    return out


def master_scenario(name: str, algorithm: str, h: float):
    import dataclasses

    return dataclasses.replace(load_scenario(library_dir() / f"{name}.toml"), algorithm=algorithm, step_size=h)


def assert_walks_like(result, ref, what: str) -> None:
    assert result.error is None, f"{what}: {result.error}"
    got, want = [s.to_message() for s in result.steps], [s.to_message() for s in ref.steps]
    first = next((i for i, (a, b) in enumerate(zip(got, want)) if a != b), None)
    assert got == want, (f"{what}: {len(got)} gait steps against {len(want)}, first difference at gait step "
                         f"{None if first is None else first + 1}: "
                         f"{None if first is None else {k: (got[first][k], want[first].get(k)) for k in got[first] if got[first][k] != want[first].get(k)}}")
    assert [(c.name, c.ok, c.detail) for c in result.checks] == [(c.name, c.ok, c.detail) for c in ref.checks]
    assert result.reached == ref.reached


@pytest.mark.parametrize("which, algorithm, h", [
    ("native", "jacobi", 0.5), ("native", "jacobi", 0.25), ("native", "gauss-seidel", 0.5),
    ("pythonfmu", "jacobi", 0.5), ("system", "gauss-seidel", 0.5),
])
@pytest.mark.parametrize("name", MASTER_SCENARIOS)
def test_a_turning_walk_is_the_same_under_jacobi_and_with_sub_steps(build, reference, name, which, algorithm, h):
    sc = master_scenario(name, algorithm, h)
    if which == "system":  # HexapodWalk.fmu: the pair coupled inside one FMU, stepped at h
        cosim = SystemFmuCoSimulation(build / "native", sc.gait_period, h)
    else:
        cosim = FmuCoSimulation(build / "native" if which == "native" else build, algorithm, sc.gait_period, h)
    assert cosim.steps_per_gait == round(sc.gait_period / h)
    assert_walks_like(run_scenario(sc, cosim), reference[name], f"{name}, {which} pair, {algorithm} h = {h:g} s")


@pytest.fixture(scope="module")
def ssps(build, tmp_path_factory):
    """HexapodWalk.ssp of each build, packed from the FMUs of this module's build."""
    from fmu_src.ssp import write_ssp

    d = tmp_path_factory.mktemp("paths_ssp")
    return {which: write_ssp(d / which / "HexapodWalk.ssp", where / "GaitController.fmu", where / "HexapodPlant.fmu")
            for which, where in (("native", build / "native"), ("pythonfmu", build))}


@pytest.mark.parametrize("which", ["native", "pythonfmu"])
@pytest.mark.parametrize("name", MASTER_SCENARIOS)
def test_a_turning_walk_is_the_same_through_the_ssp(ssps, reference, name, which):
    """`hexgait run --ssp` at the package's own step size (its default experiment, h = T/2, Jacobi)."""
    from fmu_src.ssp import read_ssp
    from scenarios.runner import run_with_ssp

    h = read_ssp(ssps[which]).step_size
    assert h == 0.5
    result = run_with_ssp(master_scenario(name, "jacobi", h), None, ssps[which], progress=False)
    assert_walks_like(result, reference[name], f"{name} through the {which} SSP, jacobi h = {h:g} s")


# libcosim (a third-party master) reads the SSP itself and follows the path with the same pursuit
# law (conftest_fmu.run_libcosim_ssp, steering).
def run_libcosim_path(ssp, name: str, per_gait: int) -> dict:
    from conftest_fmu import run_libcosim_ssp

    sc = load_scenario(library_dir() / f"{name}.toml")
    return run_libcosim_ssp(ssp, sc, None if per_gait == 2 else 1_000_000_000 // per_gait, per_gait, steer=True)


def libcosim_view(result) -> list[dict]:
    return [{"p": list(s.p), "x": s.x, "pose": list(s.pose), "turn": s.turn, "turn_cmd": s.turn_cmd} for s in result.steps]


@pytest.mark.parametrize("name", MASTER_SCENARIOS)
def test_libcosim_walks_the_path_through_the_native_ssp_like_hexgait_run(ssps, reference, name):
    pytest.importorskip("libcosimpy")
    got = run_libcosim_path(ssps["native"], name, per_gait=2)  # the SSP's own h = T/2
    assert got["error"] is None
    assert got["steps"] == libcosim_view(reference[name])


def test_libcosim_at_the_gait_period_stops_a_path_with_the_handshake(ssps, reference):
    """Jacobi at h = T delivers every command a step late: the controller refuses at the first
    gait boundary after the first step, never walks a different path."""
    pytest.importorskip("libcosimpy")
    got = run_libcosim_path(ssps["native"], "path-with-leg-failure", per_gait=1)
    assert len(got["steps"]) <= 1 and "late command at gait boundary 1" in (got["error"] or ""), got


def test_the_log_names_each_turn_the_controller_caps_on_the_path_with_a_failed_leg(build, reference, tmp_path):
    """path-with-leg-failure: after leg 5 fails the controller walks another turn than the pursuit
    asks in a few stretches (turn_cmd != turn); /log has one line where each stretch (or its capped
    value) starts and one where it ends, and the pursuit's header line, nothing per step."""
    import re

    from scenarios.mcaplog import read_log

    sc = load_scenario(library_dir() / "path-with-leg-failure.toml")
    out = tmp_path / "p.mcap"
    result = run_scenario(sc, FmuCoSimulation(build / "native", "jacobi", sc.gait_period, sc.gait_period / 2), out=out)
    assert_walks_like(result, reference["path-with-leg-failure"], "logged under jacobi h = T/2")
    steps = result.steps
    starts = [s.step for i, s in enumerate(steps) if s.turn_cmd != s.turn
              and (i == 0 or steps[i - 1].turn_cmd == steps[i - 1].turn or steps[i - 1].turn_cmd != s.turn_cmd)]
    ends = [s.step for i, s in enumerate(steps) if i and s.turn_cmd == s.turn and steps[i - 1].turn_cmd != steps[i - 1].turn]
    assert starts and ends and min(starts) > 40  # leg 5 fails at step 40: six legs walk every turn asked
    lines = [m for _t, _l, m in read_log(out)["logs"]]
    capped = [int(re.match(r"turn capped at gait step (\d+):", m)[1]) for m in lines if m.startswith("turn capped")]
    uncapped = [int(re.match(r"turn no longer capped at gait step (\d+):", m)[1]) for m in lines
                if m.startswith("turn no longer capped")]
    assert (capped, uncapped) == (starts, ends)
    assert sum("turn" in m and not m.startswith("run ") for m in lines) == 1 + len(starts) + len(ends)


@pytest.mark.parametrize("h", [0.3, 0.7, 1.5, 0.0, -0.5, float("nan")])
def test_a_step_size_the_co_simulation_would_have_to_round_is_refused(build, h):
    """T/h must be an integer (DESIGN 5): 0.3 once ran silently at h = T/3, 0.7 and 1.5 at h = T."""
    import re

    with pytest.raises(ValueError, match=re.escape(repr(h))):
        FmuCoSimulation(build / "native", "gauss-seidel", 1.0, h)
    with pytest.raises(ValueError, match=re.escape(repr(h))):
        SystemFmuCoSimulation(build / "native", 1.0, h)
    assert FmuCoSimulation(build / "native", "gauss-seidel", 1.0, 0.1).steps_per_gait == 10  # decimal, allowed
