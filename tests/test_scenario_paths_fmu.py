"""The library's turning scenarios through every build (issue 13 point 5, done-means): the
pythonfmu pair, the native pair, HexapodWalk.fmu (both coupled in one native FMU) and the
in-process stand-in walk the same gait steps, bit for bit (poses and turns included), the
runner's pursuit steering all four alike from the pose, and every expectation holds.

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
