"""HexapodWalk.ssp (fmu_src/ssp.py): valid against the SSP 1.0 schemas fmpy ships, wired as the
wiring table says, and run by third-party SSP readers: libcosim (``CosimExecution.from_ssp_file``)
and fmpy (``fmpy.ssp``) give the trajectory of ``hexgait run`` at h = T/2, and at h = T either
that trajectory or the controller's refusal (the late-command handshake), never a different walk."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fmu_src.ssp import (
    NS, OMS_ANNOTATION, OSP_ANNOTATION, SHARED_PARAMETERS, SSD_FILE, SSV_FILE, check_ssp, read_ssp, write_ssp,
)
from conftest_fmu import run_libcosim_ssp as libcosim_ssp
from fmu_src.wiring import CONNECTIONS, CONTROLLER, PLANT
from scenarios.runner import FmuCoSimulation, run_scenario
from scenarios.scenario import Expectations, Scenario, load_scenario, resolve_scenario_path

PERIOD_NS = 1_000_000_000


@pytest.fixture(scope="module")
def ssps(fmus, native, tmp_path_factory):
    d = tmp_path_factory.mktemp("ssp")
    return {
        "pythonfmu": write_ssp(d / "py" / "HexapodWalk.ssp", fmus["GaitController"], fmus["HexapodPlant"]),
        "native": write_ssp(d / "native" / "HexapodWalk.ssp", native["GaitController"], native["HexapodPlant"]),
    }


# -- the package ---------------------------------------------------------------------------------

@pytest.mark.parametrize("build", ["pythonfmu", "native"])
def test_ssp_is_valid_against_the_ssp_schemas_and_its_fmus(ssps, build):
    from fmpy.ssp.ssd import read_ssd

    path = ssps[build]
    assert check_ssp(path) == []
    ssd = read_ssd(str(path), validate=True)  # fmpy's reader: SSD and the bound .ssv against its schemas
    assert [c.name for c in ssd.system.elements] == [CONTROLLER, PLANT]
    got = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    assert got == set(CONNECTIONS) and len(ssd.system.connections) == len(CONNECTIONS)
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        assert {SSD_FILE, SSV_FILE, "resources/GaitController.fmu", "resources/HexapodPlant.fmu"} <= names
    # every connected input and every output is a typed connector
    for c in ssd.system.elements:
        kinds = {k.name: k.kind for k in c.connectors}
        for src, out, dst, inp in CONNECTIONS:
            if src == c.name:
                assert kinds[out] == "output"
            if dst == c.name:
                assert kinds[inp] == "input"


def test_ssp_binds_one_parameter_set_to_both_components_and_steps_at_half_the_gait_period(ssps):
    system = read_ssp(ssps["native"])
    assert system.sources == {CONTROLLER: "resources/GaitController.fmu", PLANT: "resources/HexapodPlant.fmu"}
    c, p = system.parameters[CONTROLLER], system.parameters[PLANT]
    assert set(c) == set(SHARED_PARAMETERS) and c == p
    assert c["v_d"] == 0.9 and c["hip_spacing"] == 12.0 and c["max_leglim"] == 10.0
    assert system.step_size == c["gait_period"] / 2
    assert system.stop_time == 100 * c["gait_period"]


def test_ssp_carries_the_annotations_libcosim_and_omsimulator_read(ssps):
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(ssps["native"]) as z:
        text = z.read(SSD_FILE)
    root = ET.fromstring(text)
    # libcosim ssp_parser.cpp: ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm
    algo = root.find(f"ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']"
                     "/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    assert algo is not None and float(algo.get("baseStepSize")) == 0.5
    # OMSimulator Model.cpp getSystemType: the system's *first* annotation, oms:FixedStepMaster
    first = root.find("ssd:System/ssd:Annotations/ssc:Annotation", NS)
    assert first.get("type") == OMS_ANNOTATION
    master = first.find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", NS)
    assert master.get("description") and float(master.get("stepSize")) == 0.5
    # both readers match the literal prefixes
    assert b"<ssd:SystemStructureDescription" in text and b"<osp:FixedStepAlgorithm" in text
    # OMSimulator refuses annotations inside a component and at the top level
    assert root.find("ssd:System/ssd:Elements/ssd:Component/ssd:Annotations", NS) is None
    assert root.find("ssd:Annotations", NS) is None


def _rewrite(src: Path, dest: Path, edit) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == SSD_FILE:
                data = edit(data.decode()).encode()
            zout.writestr(item, data)
    return dest


def test_check_ssp_names_every_problem(ssps, tmp_path):
    first = CONNECTIONS[0]
    dropped = (f'<ssd:Connection startElement="{first[0]}" startConnector="{first[1]}" '
               f'endElement="{first[2]}" endConnector="{first[3]}" />')

    def break_it(ssd: str) -> str:
        assert dropped in ssd
        ssd = ssd.replace(dropped, "")
        ssd = ssd.replace('<ssd:Connector name="dx" kind="input">\n            <ssc:Real />',
                          '<ssd:Connector name="dx" kind="input">\n            <ssc:Integer />', 1)
        return ssd.replace('kind="output"', 'kind="sideways"', 1)

    problems = check_ssp(_rewrite(ssps["native"], tmp_path / "broken.ssp", break_it))
    text = "\n".join(problems)
    assert "SystemStructure.ssd line" in text and "sideways" in text  # the schema
    assert "controller.dx: connector type ['Integer'], FMU type Real" in text
    assert f"missing [{first!r}]" in text


def test_write_ssp_refuses_fmus_that_lack_the_wired_variables(fmus, tmp_path):
    from fmu_src.ssp import SspError

    # the plant in the controller's place: no p_i outputs, no v_cmd
    with pytest.raises(SspError, match=r"controller\.p_1 is not an output of GaitController\.fmu"):
        write_ssp(tmp_path / "x.ssp", fmus["HexapodPlant"], fmus["HexapodPlant"])
    assert not (tmp_path / "x.ssp").exists()


# -- third-party masters ---------------------------------------------------------------------------

def hexgait_run(native_dir: Path, scenario: Scenario) -> list[dict]:
    """What `hexgait run --native` does with the scenario (its own master and step size)."""
    cosim = FmuCoSimulation(native_dir, scenario.algorithm, scenario.gait_period, scenario.step_size,
                            scenario.learning, scenario.seed)
    result = run_scenario(scenario, cosim, out=None)
    assert result.error is None
    return [{"p": list(s.p), "x": s.x} for s in result.steps]


def library(name: str, steps: int | None = None) -> Scenario:
    import dataclasses

    s = load_scenario(resolve_scenario_path(name))
    # cut short: the file's expectations are about its full length
    return dataclasses.replace(s, steps=steps, expect=Expectations()) if steps else s


SPEED_CHANGE = Scenario(name="ssp-speed-change", steps=200, speed_kind="steps", speed_points=((1, 0.9), (101, 0.4)))


def run_libcosim_ssp(ssp: Path, scenario: Scenario, step_ns: int | None) -> dict:
    """libcosim runs the scenario from the SSP (conftest_fmu.run_libcosim_ssp) at step_ns (None: the
    SSP's own step size); its gait steps as hexgait_run shows them."""
    per_gait = PERIOD_NS // (step_ns or int(read_ssp(ssp).step_size * PERIOD_NS))
    got = libcosim_ssp(ssp, scenario, step_ns, per_gait)
    got["steps"] = [{"p": s["p"], "x": s["x"]} for s in got["steps"]]
    return got


@pytest.mark.parametrize("scenario", [library("tripod-0.9", 100), SPEED_CHANGE, library("leg-failure-1", 200)], ids=lambda s: s.name)
def test_libcosim_runs_the_native_ssp_at_half_the_gait_period_like_hexgait_run(ssps, native, scenario):
    want = hexgait_run(native["GaitController"].parent, scenario)
    got = run_libcosim_ssp(ssps["native"], scenario, step_ns=None)  # the SSP's own h = T/2
    assert got["error"] is None
    assert got["steps"] == want
    mean_v_d = sum(v for v, _ in scenario.profile()) / scenario.steps
    assert want[-1]["x"] > 0.4 * mean_v_d * 10.0 * scenario.steps  # it walks (10 = max_leglim)


def test_libcosim_at_the_gait_period_refuses_or_walks_the_same(ssps, native):
    scenario = library("tripod-0.9", 100)
    want = hexgait_run(native["GaitController"].parent, scenario)
    got = run_libcosim_ssp(ssps["native"], scenario, step_ns=PERIOD_NS)  # h = T: Jacobi delivers late
    if got["error"] is None:
        assert got["steps"] == want
    else:
        # The handshake sees a late command at the next gait boundary: only the gait step just
        # ended may differ, and the run stops there with the controller's message.
        n = len(got["steps"])
        assert got["steps"][: n - 1] == want[: n - 1]
        assert "late command at gait boundary" in got["error"], got
        assert "use h <= T/2 with Jacobi" in got["error"]


# fmpy.ssp: a Jacobi master (every component steps, then the connections are applied).  It applies
# only the parameter set it is given, so the script passes the package's own bindings.
FMPY_SSP = r"""
import json, sys
from fmpy.ssp.ssd import read_ssd, ParameterSet, Parameter
from fmpy.ssp.simulation import simulate_ssp

a = json.loads(sys.argv[1])
ssd = read_ssd(a["ssp"], validate=True)
ps = ParameterSet(name="bound")
for comp in ssd.system.elements:
    for binding in comp.parameterBindings:
        for s in binding.parameterValues:
            for p in s.parameters:
                ps.parameters.append(Parameter(name=comp.name + "." + p.name, type=p.type, value=p.value))
try:
    r = simulate_ssp(a["ssp"], stop_time=a["gait_steps"] * 1.0, step_size=a["h"], parameter_set=ps)
    error = None
except Exception as e:
    r, error = None, f"{type(e).__name__}: {e}"
per_gait = round(1.0 / a["h"])
steps = []
if r is not None:
    # row n holds the values after communication step n (time column = its start)
    for n in range(per_gait - 1, len(r), per_gait):
        steps.append({"p": [bool(r["controller.p_%d" % i][n]) for i in range(1, 7)], "x": float(r["plant.x"][n])})
print(json.dumps({"steps": steps, "error": error}), flush=True)
# After a refused run fmpy leaves the pythonfmu instances unfreed, and pythonfmu 0.6's teardown at
# interpreter exit can abort ("corrupted double-linked list"; PythonFMU issue 228): seen once, in a
# full CI run, after the answer was printed.  Leave without that teardown.
import os
os._exit(0)
"""


def run_fmpy_ssp(ssp: Path, gait_steps: int, h: float) -> dict:
    args = {"ssp": str(ssp), "gait_steps": gait_steps, "h": h}
    proc = subprocess.run([sys.executable, "-c", FMPY_SSP, json.dumps(args)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"fmpy failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    got["output"] = proc.stdout + proc.stderr
    return got


@pytest.mark.parametrize("h", [0.5, 1.0])
@pytest.mark.parametrize("build", ["native", "pythonfmu"])
def test_fmpy_ssp_refuses_or_walks_like_hexgait_run(ssps, native, build, h):
    """fmpy 0.3.32's simulate_ssp starts every connector at 0.0 and feeds that, not the FMUs'
    initial outputs, into the first doStep: the controller then sees applied = 0 at t = 0 (the
    plant starts at -1) and refuses, at any h.  Without the handshake this was a silently
    different walk (a fall in gait step 1)."""
    want = hexgait_run(native["GaitController"].parent, library("tripod-0.9", 100))
    got = run_fmpy_ssp(ssps[build], 100, h)
    if got["error"] is None:
        assert got["steps"] == want
    else:
        assert got["steps"] == [] and "fmi2DoStep failed" in got["error"]
        if build == "native":  # pythonfmu logs only with loggingOn, which fmpy.ssp leaves off
            assert "late command at gait boundary 0" in got["output"], got["output"][-3000:]


# -- hexgait run --ssp ---------------------------------------------------------------------------

def test_run_on_the_ssp_walks_like_run_on_its_fmus(ssps, native):
    from scenarios.runner import run_with_ssp

    want = hexgait_run(native["GaitController"].parent, SPEED_CHANGE)
    result = run_with_ssp(SPEED_CHANGE, None, ssps["native"], progress=False)
    assert result.error is None
    assert [{"p": list(s.p), "x": s.x} for s in result.steps] == want
    assert result.steps[-1].x > 100 * 9.0 * 0.8


def test_run_on_the_ssp_refuses_a_foreign_package_or_clock(ssps, tmp_path):
    import dataclasses

    from scenarios.runner import SetupError, run_with_ssp

    broken = _rewrite(ssps["native"], tmp_path / "b.ssp", lambda ssd: ssd.replace('startConnector="dx"', 'startConnector="x"'))
    with pytest.raises(SetupError, match=r"is not a HexapodWalk package:\n.*missing \[\('plant', 'dx', 'controller', 'dx'\)\], extra \[\('plant', 'x', 'controller', 'dx'\)\]"):
        run_with_ssp(SPEED_CHANGE, None, broken, progress=False)
    slow = dataclasses.replace(SPEED_CHANGE, gait_period=2.0)
    with pytest.raises(SetupError, match=r"sets controller\.gait_period = 1\.0; the scenario 'ssp-speed-change' has gait_period = 2\.0"):
        run_with_ssp(slow, None, ssps["native"], progress=False)


def test_hexgait_run_ssp_command_line(ssps, tmp_path, capsys):
    from hexgait.cli import main

    scenario = tmp_path / "short.toml"
    scenario.write_text('name = "short"\nsteps = 20\n[speed]\nconstant = 0.9\n[expect]\nmax_falls = 0\n', encoding="utf-8")
    assert main(["run", "--ssp", str(ssps["native"]), str(scenario), "--out", str(tmp_path / "s.mcap"), "--json", "--no-progress"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] and out["summary"]["steps"] == 20 and out["summary"]["x"] > 150.0
    assert (tmp_path / "s.mcap").is_file()
    with pytest.raises(SystemExit) as exc:
        main(["run", "--ssp", str(ssps["native"]), "--native", str(scenario)])
    assert exc.value.code == 2
    assert "argument --native: not allowed with argument --ssp" in capsys.readouterr().err
