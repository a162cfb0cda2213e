"""Every scenario of the library gives the same gait steps with the native FMUs as with the
pythonfmu FMUs (issue 6 point 2), under the scenario's own master settings (DESIGN 5), online
learning from scratch included."""

from __future__ import annotations

import pytest

from scenarios.runner import FmuCoSimulation, run_scenario
from scenarios.scenario import library_dir, load_scenario

SCENARIOS = sorted(p.stem for p in library_dir().glob("*.toml"))


def _run(build_dir, scenario):
    cosim = FmuCoSimulation(build_dir, scenario.algorithm, scenario.gait_period, scenario.step_size, scenario.learning, scenario.seed)
    return run_scenario(scenario, cosim)


@pytest.mark.parametrize("name", SCENARIOS)
def test_library_scenario_native_equals_pythonfmu(fmus, native, name):
    scenario = load_scenario(library_dir() / f"{name}.toml")
    py = _run(fmus["GaitController"].parent, scenario)
    nat = _run(native["GaitController"].parent, scenario)
    # A [path] scenario ends when its end is reached: then both at the same step.
    assert len(nat.steps) == len(py.steps) and (len(py.steps) == scenario.steps or py.reached)
    assert nat.reached == py.reached
    for a, b in zip(nat.steps, py.steps):
        assert a == b, f"{name}: gait step {a.step} differs"
        assert a.x.hex() == b.x.hex() and [v.hex() for v in a.leglim] == [v.hex() for v in b.leglim]
    assert [c.ok for c in nat.checks] == [c.ok for c in py.checks]
