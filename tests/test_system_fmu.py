"""HexapodWalk.fmu, the closed loop as one native FMU (DESIGN 7, issue 10 point 4).

- On every library scenario, at h = T, T/2 and T/4, it walks the pair's walk step for step: the
  native pair under the fmpy master (scenarios.master.CoupledSimulation, the scenario's own
  algorithm and step size) gives the same strokes, x, dx, stable, falls, rule_count, v_cmd,
  decided_by and applied at every gait step.
  The system FMU is driven through fmpy alone, its inputs set at gait boundaries as the scenario
  says (scenarios.scenario).
- ``fmpy validate`` finds nothing; bad step sizes are refused as the pair refuses them; the
  sources it carries rebuild it (without the pair's hooks) to a library that walks the same.
- FMU state: saved mid-run after a leg failure (and serialised), the continued run and the run
  restored from the state (and from the bytes) are equal.
- The same with the default bank of `hexgait build` (the lookahead policy: planned steps, braces,
  probes, a capped v_cmd while a leg is out, the policy's model state in the FMU state), on the
  leg-failure and speed scenarios.  The other tests use the small test bank (nearest policy).

Floats are compared by their exact hex form.
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile

import pytest

from scenarios.master import CoupledSimulation, FmuCallError, FmuInstance
from scenarios.scenario import Scenario, library_dir, load_scenario

LEGS = range(1, 7)
SCENARIOS = sorted(p.stem for p in library_dir().glob("*.toml"))
# Per gait step: the strokes applied, the plant's walk, and who decided at what commanded speed.
COMPARED = [f"p_{i}" for i in LEGS] + ["x", "dx", "stable", "falls", "rule_count", "v_cmd", "decided_by", "applied"]


def _key(values: dict) -> tuple:
    return tuple(v.hex() if isinstance(v, float) else v for v in (values[n] for n in COMPARED))


def _record_key(r) -> tuple:
    """The same for one of the pair's gait step records (scenarios.master.GaitStepRecord)."""
    return _key({**{f"p_{i}": r.p[i - 1] for i in LEGS}, "x": r.x, "dx": r.dx, "stable": r.stable, "falls": r.falls,
                 "rule_count": r.rule_count, "v_cmd": r.v_cmd, "decided_by": r.decided_by, "applied": r.applied})


def _boundary_inputs(scenario: Scenario, k: int) -> dict:
    """The external inputs during gait step k + 1 (k gait steps done)."""
    v_d, leg_ok = scenario.v_d_at(k + 1), scenario.leg_ok_at(k + 1)
    # The [turn] profile (a [path] scenario's turn comes from the pose: 0 here, both sides alike;
    # tests/test_scenario_paths_fmu.py follows paths through this FMU with the runner).
    return {"v_d": v_d, "turn": scenario.turn_at(k + 1), **{f"leg_ok_{i}": ok for i, ok in zip(LEGS, leg_ok)}}


def pair_walk(native_fmus: dict, scenario: Scenario) -> list[tuple]:
    spg = max(1, round(scenario.gait_period / scenario.step_size))

    def inputs(n: int, _t_ns: int) -> dict:
        return _boundary_inputs(scenario, n // spg) if n % spg == 0 else {}

    sim = CoupledSimulation(native_fmus["GaitController"], native_fmus["HexapodPlant"], algorithm=scenario.algorithm,
                            steps_per_gait=spg, gait_period=scenario.gait_period,
                            controller_parameters={"learning": scenario.learning, "seed": scenario.seed})
    result = sim.run(scenario.steps, inputs=inputs)
    return [_record_key(r) for r in result.records]


def open_walk(path, scenario: Scenario) -> FmuInstance:
    walk = FmuInstance(path, "walk")
    walk.initialize({"gait_period": scenario.gait_period, "learning": scenario.learning, "seed": scenario.seed},
                    _boundary_inputs(scenario, 0))
    return walk


def walk_steps(walk: FmuInstance, scenario: Scenario, h: float, first: int, last: int) -> list[tuple]:
    """Gait steps first+1 .. last of a system FMU that has walked `first` gait steps."""
    spg = round(scenario.gait_period / h)
    out = []
    for k in range(first, last):
        walk.set(_boundary_inputs(scenario, k))
        for j in range(spg):
            walk.do_step((k * spg + j) * h, h)
        out.append(_key(walk.get(COMPARED)))
    return out


@pytest.fixture(scope="module")
def lookahead(default_native) -> dict:
    """The native FMUs built from the default bank (the session's, tests/conftest.py)."""
    return default_native


@pytest.mark.parametrize("name", SCENARIOS)
def test_system_fmu_walks_the_pairs_walk(native, name):
    scenario = load_scenario(library_dir() / f"{name}.toml")
    want = pair_walk(native, scenario)
    assert len(want) == scenario.steps
    for h in (1.0, 0.5, 0.25):
        walk = open_walk(native["HexapodWalk"], scenario)
        try:
            got = walk_steps(walk, scenario, h * scenario.gait_period, 0, scenario.steps)
        finally:
            walk.close()
        for k, (a, b) in enumerate(zip(got, want), start=1):
            assert a == b, f"{name}, h = {h} T: gait step {k} differs: system {a}, pair {b}"
        assert len(got) == len(want)


@pytest.mark.parametrize("h", [1.0, 0.25])
def test_fmpys_own_master_walks_it_too(native, h):
    """fmpy.simulate_fmu (a master that knows nothing of hexgait) at h = T and T/4: the pair's walk."""
    from fmpy import simulate_fmu

    scenario = load_scenario(library_dir() / "tripod-0.9.toml")
    want = pair_walk(native, scenario)
    result = simulate_fmu(str(native["HexapodWalk"]), start_values={"v_d": 0.9}, output_interval=h, stop_time=float(scenario.steps),
                          output=COMPARED)
    per_gait = round(1 / h)
    got = [_key({n: (bool(row[n]) if n.startswith("p_") or n == "stable" else row[n].item()) for n in COMPARED})
           for row in result[per_gait::per_gait]]
    assert got == want


@pytest.mark.parametrize("name", ["leg-failure", "leg-failure-3", "speed-steps"])
def test_with_the_lookahead_policy(lookahead, name):
    scenario = load_scenario(library_dir() / f"{name}.toml")
    want = pair_walk(lookahead, scenario)
    for h in (1.0, 0.5):
        walk = open_walk(lookahead["HexapodWalk"], scenario)
        try:
            assert walk_steps(walk, scenario, h, 0, scenario.steps) == want, f"{name}, h = {h}"
        finally:
            walk.close()
    decided_by = {s[COMPARED.index("decided_by")] for s in want}
    assert len(decided_by) > 1, decided_by  # not only the networks decide
    if name == "leg-failure":
        v_cmd = [float.fromhex(s[COMPARED.index("v_cmd")]) for s in want]
        assert v_cmd[99] == 0.7 > min(v_cmd[100:200])  # the policy caps the speed while the leg is out


# libcosim (a C++ master) in a child process, as in conftest_fmu: a crash fails one test only.
LIBCOSIM_WALK = r"""
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimSlave import CosimLocalSlave
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimLogging import log_output_level, CosimLogLevel

a = json.loads(sys.argv[1])
log_output_level(CosimLogLevel.ERROR)
ex = CosimExecution.from_step_size(1_000_000_000 // a["per_gait"])
w = ex.add_local_slave(CosimLocalSlave(fmu_path=a["fmu"], instance_name="walk"))
refs = {v.name.decode(): v.reference for v in ex.slave_variables(w)}
assert ex.real_initial_value(w, refs["v_d"], a["v_d"])
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
assert ex.simulate_until(a["gait_steps"] * 1_000_000_000)
print(json.dumps({"x": obs.last_real_values(w, [refs["x"]])[0].hex(),
                  "falls": obs.last_integer_values(w, [refs["falls"]])[0],
                  "decisions": obs.last_integer_values(w, [refs["decisions"]])[0]}))
"""


@pytest.mark.parametrize("per_gait", [1, 2])
def test_libcosim_walks_it_at_any_step_size(native, per_gait):
    """libcosim's fixed-step master, h = T included (where the pair needs the handshake to stop a
    late master): the pair's walk at v_d 0.4."""
    pytest.importorskip("libcosimpy")
    scenario = load_scenario(library_dir() / "four-legs-0.4.toml")
    want = pair_walk(native, scenario)[-1]
    args = {"fmu": str(native["HexapodWalk"]), "per_gait": per_gait, "v_d": 0.4, "gait_steps": scenario.steps}
    proc = subprocess.run([sys.executable, "-c", LIBCOSIM_WALK, json.dumps(args)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert (got["x"], got["falls"]) == (want[COMPARED.index("x")], want[COMPARED.index("falls")])
    assert got["decisions"] == scenario.steps  # one decision per gait step, none lost or repeated


def test_the_walk_is_not_trivial(native):
    """The comparison above can fail: the leg-failure scenario has falls and a changed gait."""
    steps = pair_walk(native, load_scenario(library_dir() / "leg-failure.toml"))
    falls = [s[COMPARED.index("falls")] for s in steps]
    assert falls[99] == 0 < falls[-1]
    assert len({s[:6] for s in steps}) > 2


def test_fmpy_validate_is_clean(native):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(native["HexapodWalk"])) == []


def test_interface(native):
    from fmpy import read_model_description

    md = read_model_description(str(native["HexapodWalk"]))
    by = {v.name: v for v in md.modelVariables}
    inputs = {n for n, v in by.items() if v.causality == "input"}
    assert {"v_d", *(f"leg_ok_{i}" for i in LEGS)} <= inputs
    assert not inputs & ({f"p_{i}" for i in LEGS} | {f"leglim_{i}" for i in LEGS} | {"stable", "dx"})
    outputs = {n for n, v in by.items() if v.causality == "output"}
    assert {f"p_{i}" for i in LEGS} | {f"leglim_{i}" for i in LEGS} | {"x", "dx", "stable", "falls", "rule_count"} <= outputs
    assert {"gait_period", "hip_spacing", "max_leglim", "learning", "seed"} <= {n for n, v in by.items() if v.causality == "parameter"}


@pytest.mark.parametrize("h, why", [(0.3, "is not an integer"), (2.0, "exceeds the gait period"), (0.0, "must be positive")])
def test_bad_step_sizes_are_refused(native, h, why):
    scenario = load_scenario(library_dir() / "tripod-0.9.toml")
    walk = open_walk(native["HexapodWalk"], scenario)
    try:
        with pytest.raises(FmuCallError, match=f"HexapodWalk: communication step size h = {h!r} refused: .*{why}"):
            walk.do_step(0.0, h)
    finally:
        walk.close()


def test_geometry_is_one_value_for_both_parts(native):
    """hip_spacing and max_leglim given to HexapodWalk reach both parts: playing the bank, a foreign
    geometry is the controller's refusal, as for the pair given it on both FMUs; learning, it walks
    what the pair walks with that geometry; a bad value is the plant's refusal."""
    geometry = {"hip_spacing": 14.0, "max_leglim": 8.0}
    learning = {"learning": True, "seed": 3}

    def pair(controller_parameters: dict, plant_parameters: dict = geometry) -> list[tuple]:
        sim = CoupledSimulation(native["GaitController"], native["HexapodPlant"], controller_parameters=controller_parameters,
                                plant_parameters=plant_parameters)
        return [_record_key(r) for r in sim.run(150, v_d=0.9).records]

    refusal = "geometry hip_spacing = 14.0, max_leglim = 8.0 refused: the bank was trained on hip_spacing = 12.0, max_leglim = 10.0"
    with pytest.raises(FmuCallError, match=f"GaitController: {refusal}"):
        pair(geometry)
    walk = FmuInstance(native["HexapodWalk"], "walk")
    try:
        with pytest.raises(FmuCallError, match=f"HexapodWalk: {refusal}"):
            walk.initialize(geometry, {"v_d": 0.9})
    finally:
        walk.close()

    want = pair({**geometry, **learning})
    assert want != pair(learning, {})  # the geometry matters to the walk
    walk = FmuInstance(native["HexapodWalk"], "walk")
    try:
        walk.initialize({**geometry, **learning}, {"v_d": 0.9})
        tripod = load_scenario(library_dir() / "tripod-0.9.toml")
        assert walk_steps(walk, tripod, 1.0, 0, 150) == want
    finally:
        walk.close()

    walk = FmuInstance(native["HexapodWalk"], "walk")
    try:
        with pytest.raises(FmuCallError, match="HexapodWalk: max_leglim must be positive, got 0.0"):
            walk.initialize({"max_leglim": 0.0, **learning}, {"v_d": 0.9})
    finally:
        walk.close()


@pytest.mark.parametrize("bank, h", [("test", 1.0), ("test", 0.25), ("lookahead", 0.5)])
def test_state_round_trip_is_exact(request, bank, h):
    """Save after leg 3 failed (the policy's failed-leg memory is in the state), go on, restore, go on."""
    path = request.getfixturevalue("native" if bank == "test" else "lookahead")["HexapodWalk"]
    scenario = load_scenario(library_dir() / "leg-failure.toml")
    saved_at, end = 130, 230  # the leg fails at 101 and is repaired at 201
    walk = open_walk(path, scenario)
    other = open_walk(path, scenario)
    try:
        walk_steps(walk, scenario, h, 0, saved_at)
        state = walk.get_state()
        blob = walk.serialize_state(state)
        first = walk_steps(walk, scenario, h, saved_at, end)
        walk.set_state(state)
        again = walk_steps(walk, scenario, h, saved_at, end)
        assert again == first
        # the bytes, into another instance that has never walked
        other.set_state(other.deserialize_state(blob))
        assert walk_steps(other, scenario, h, saved_at, end) == first
        walk.free_state(state)
        assert {s[COMPARED.index("falls")] for s in first} != {0}
        assert len(set(first)) > 10
        # fmi2Reset: both parts back to their start, the walk starts over
        walk.reset()
        walk.initialize({"gait_period": scenario.gait_period}, _boundary_inputs(scenario, 0))
        other2 = open_walk(path, scenario)
        try:
            assert walk_steps(walk, scenario, h, 0, 120) == walk_steps(other2, scenario, h, 0, 120)
        finally:
            other2.close()
    finally:
        walk.close()
        other.close()


def test_carried_sources_rebuild_it(native, tmp_path):
    """sources/ holds what the library is built from (the parts' model files, not their hooks):
    the compile command rebuilds it, the library exports only the FMI API, and it walks the same."""
    from fmpy.model_description import read_build_description

    from fmu_src.native_build import SYSTEM, compile_command

    root = tmp_path / "walk"
    with zipfile.ZipFile(native["HexapodWalk"]) as z:
        z.extractall(root)
    (config,) = read_build_description(str(root), validate=True)
    listed = config.sourceFileSets[0].sourceFiles
    assert {"hexapod_walk_fmu.c", "gait_controller_fmu.c", "hexapod_plant_fmu.c"} <= set(listed)
    assert not [f for f in listed if f.endswith("_hooks.c")]
    so = root / "binaries" / "linux64" / "HexapodWalk.so"
    so.unlink()
    proc = subprocess.run(compile_command(SYSTEM, "HexapodWalk.so"), cwd=root / "sources", capture_output=True, text=True)
    assert proc.returncode == 0 and "warning" not in proc.stderr, proc.stderr
    (root / "sources" / "HexapodWalk.so").rename(so)
    exported = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout
    names = {line.split()[-1] for line in exported.splitlines()}
    assert {"fmi2Instantiate", "fmi2DoStep", "fmi2SerializeFMUstate"} <= names
    assert not [n for n in names if not n.startswith("fmi2") and not n.startswith("_")], "only the FMI API is exported"
    rebuilt = tmp_path / "HexapodWalk.fmu"
    with zipfile.ZipFile(rebuilt, "w") as z:
        for f in sorted(root.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(root).as_posix())
    scenario = load_scenario(library_dir() / "leg-failure.toml")
    runs = []
    for path in (native["HexapodWalk"], rebuilt):
        walk = open_walk(path, scenario)
        try:
            runs.append(walk_steps(walk, scenario, 0.5, 0, 150))
        finally:
            walk.close()
    assert runs[0] == runs[1]
