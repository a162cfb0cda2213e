"""hexgait build, the packed FMUs' interface (DESIGN 4) and runtime rules (DESIGN 6)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conftest_fmu import TEST_SPEEDS, Pair

from gait_controller.core.bank import load_bank
from gait_controller.training.bankbuild import BankConfig, build_bank, good_tail_from_start

# DESIGN section 4, verbatim: name -> (causality, type).
DESIGN_CONTROLLER = {
    "v_d": ("input", "Real"),
    **{f"leglim_{i}": ("input", "Real") for i in range(1, 7)},
    "stable": ("input", "Boolean"),
    "dx": ("input", "Real"),
    **{f"p_{i}": ("output", "Boolean") for i in range(1, 7)},
    "rule_count": ("output", "Integer"),
    "gait_period": ("parameter", "Real"),
    "learning": ("parameter", "Boolean"),
    "seed": ("parameter", "Integer"),
    # added for turning, the closed loop and master checks
    "turn": ("input", "Real"),
    "applied": ("input", "Integer"),
    "v_cmd": ("output", "Real"),
    "turn_cmd": ("output", "Real"),
    "decisions": ("output", "Integer"),
    "decided_by": ("output", "Integer"),
    "hip_spacing": ("parameter", "Real"),
    "max_leglim": ("parameter", "Real"),
}
DESIGN_PLANT = {
    **{f"p_{i}": ("input", "Boolean") for i in range(1, 7)},
    "v_d": ("input", "Real"),
    **{f"leg_ok_{i}": ("input", "Boolean") for i in range(1, 7)},
    **{f"leglim_{i}": ("output", "Real") for i in range(1, 7)},
    "x": ("output", "Real"),
    "dx": ("output", "Real"),
    "stable": ("output", "Boolean"),
    "falls": ("output", "Integer"),
    "steps": ("output", "Integer"),
    "hip_spacing": ("parameter", "Real"),
    "max_leglim": ("parameter", "Real"),
    "gait_period": ("parameter", "Real"),
    "turn": ("input", "Real"),
    "decision": ("input", "Integer"),
    "applied": ("output", "Integer"),
    "world_x": ("output", "Real"),
    "world_y": ("output", "Real"),
    "heading": ("output", "Real"),
}
UNITS = {"[s]", "[length units]", "[1]", "[count]", "[boolean]", "[rad]"}


def test_fmpy_validate_reports_no_problem_for_either_fmu(fmus):
    for name in ("GaitController", "HexapodPlant"):
        proc = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(fmus[name])], capture_output=True, text=True)
        assert proc.returncode == 0 and "No problems found" in proc.stdout, (name, proc.stdout, proc.stderr)


@pytest.mark.parametrize("model,design", [("GaitController", DESIGN_CONTROLLER), ("HexapodPlant", DESIGN_PLANT)])
def test_variables_match_design_section_4(fmus, model, design):
    from fmpy import read_model_description

    md = read_model_description(str(fmus[model]))
    assert md.coSimulation.modelIdentifier == model
    have = {v.name: v for v in md.modelVariables}
    for name, (causality, kind) in design.items():
        assert name in have, f"{model} lacks {name}"
        v = have[name]
        assert (v.causality, v.type) == (causality, kind), name
    for v in md.modelVariables:
        if v.type in ("Boolean", "Integer"):
            assert v.variability in ("discrete", "fixed"), v.name
        if v.causality == "output":
            assert v.initial == "exact" and v.start is not None, v.name
        assert v.description and "[" + v.description.rsplit("[", 1)[-1] in UNITS, f"{v.name}: description without unit"
    assert have["v_d"].min == "0" and have["v_d"].max == "1" and have["v_d"].description.endswith("[1]")
    assert have["gait_period"].description.endswith("[s]")
    # DESIGN 4 defaults
    if model == "HexapodPlant":
        assert [have[n].start for n in ("hip_spacing", "max_leglim", "gait_period")] == ["12", "10", "1"]
        assert all(have[f"leg_ok_{i}"].start == "true" for i in range(1, 7))
    else:
        assert have["gait_period"].start == "1" and have["learning"].start == "false"


def test_capabilities_declared_are_the_tested_ones(fmus):
    from fmpy import read_model_description

    for name in ("GaitController", "HexapodPlant"):
        cs = read_model_description(str(fmus[name])).coSimulation
        assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate  # tests/test_fmu_state.py
        assert not cs.canHandleVariableCommunicationStepSize  # tests/test_fmu_timing.py


def test_runtime_imports_only_the_standard_library(fmus, tmp_path):
    """DESIGN 6: run both slaves from the unzipped FMUs with site-packages switched off (-S -I) and
    check that every module loaded is either stdlib or from the FMU's own resources."""
    dirs = {}
    for name in ("GaitController", "HexapodPlant"):
        d = tmp_path / name
        zipfile.ZipFile(fmus[name]).extractall(d)
        dirs[name] = str(d / "resources")
    script = r"""
import json, sys
dirs = json.loads(sys.argv[1])
sys.path[:0] = list(dirs.values())
import hexgait_controller_fmu as C, hexgait_plant_fmu as P
c = C.GaitController(instance_name="c", resources=dirs["GaitController"])
p = P.HexapodPlant(instance_name="p", resources=dirs["HexapodPlant"])
for s in (c, p):
    s.enter_initialization_mode(); s.exit_initialization_mode()
c.core.values["v_d"] = p.core.values["v_d"] = 0.9
for n in range(20):
    assert c.do_step(float(n), 1.0) and p.do_step(float(n), 1.0), [m.msg for m in c.log_queue + p.log_queue]
roots = tuple(dirs.values())
foreign = []
for name, mod in sorted(sys.modules.items()):
    top = name.split(".")[0]
    f = getattr(mod, "__file__", None)
    if top in sys.stdlib_module_names or top in sys.builtin_module_names or f is None or f.startswith(roots):
        continue
    foreign.append((name, f))
print(json.dumps(foreign))
"""
    proc = subprocess.run([sys.executable, "-S", "-I", "-c", script, json.dumps(dirs)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == []
    for name in ("GaitController", "HexapodPlant"):
        for f in Path(dirs[name]).rglob("hexgait_*/*.py"):
            assert "import numpy" not in f.read_text(), f


def test_both_fmus_and_two_instances_of_each_load_in_one_process(fmus):
    pairs = [Pair(fmus, v_d=0.9, names=(f"c{i}", f"p{i}")) for i in range(2)]
    try:
        a, b = pairs[0].step(30), pairs[1].step(30)
        assert a == b and a[-1]["plant"]["dx"] == 0.9
    finally:
        for p in pairs:
            p.close()


def test_bank_builds_twice_weight_for_weight_and_reuses_its_cache(tmp_path):
    config = BankConfig(speeds=(0.7, 0.8))  # two cheap speeds; the full grid is the same code
    first = build_bank(config, tmp_path / "a", progress=False)
    again = build_bank(config, tmp_path / "b", force=True, progress=False)
    assert not first.reused and not again.reused
    assert [r.to_dict() for r in load_bank(first.path)] == [r.to_dict() for r in load_bank(again.path)]
    cached = build_bank(config, tmp_path / "a", progress=False)
    assert cached.reused and cached.path == first.path
    # a changed config or learner mode is a different cache entry
    assert BankConfig(speeds=(0.7, 0.8), base_seed=1).key() != config.key() != BankConfig(speeds=(0.7,)).key()


def test_bank_records_replaced_seeds_and_every_network_walks_from_the_start(fmus):
    records = load_bank(fmus["bank"])
    assert [r.v_d for r in records] == list(TEST_SPEEDS)
    for r in records:
        tried = r.extra["seeds_tried"]
        assert tried[-1] == r.seed and tried == list(range(tried[0], r.seed + 1))
        assert r.extra["failed_seeds"] == tried[:-1] and set(r.extra["failures"]) == {str(s) for s in tried[:-1]}
        assert r.converged and good_tail_from_start(r.network, r.v_d) >= 50
    assert any(r.extra["failed_seeds"] for r in records)  # the fallback is exercised, not only declared


CLI = "import sys; from hexgait.cli import main; sys.exit(main(sys.argv[1:]))"


def test_hexgait_build_cli_writes_both_fmus_and_reuses_the_bank(tmp_path, fmus):
    def build(*extra):
        return subprocess.run(
            [sys.executable, "-c", CLI, "build", "--out", str(tmp_path), "--quiet", "--json", *extra],
            capture_output=True,
            text=True,
        )

    proc = build("--bank", str(fmus["bank"]))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert (tmp_path / "GaitController.fmu").is_file() and (tmp_path / "HexapodPlant.fmu").is_file()
    assert out["bank"]["source"] == "given" and out["bank"]["speeds"] == list(TEST_SPEEDS)
    with zipfile.ZipFile(tmp_path / "GaitController.fmu") as z:
        assert json.loads(z.read("resources/gait_bank.json")) == json.loads(Path(fmus["bank"]).read_text())
    first = build("--speeds", "0.2")
    second = build("--speeds", "0.2")
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    assert json.loads(first.stdout)["bank"]["source"] == "trained" and json.loads(second.stdout)["bank"]["source"] == "cache"
    bad = build("--speeds", "1.5")
    assert bad.returncode == 2 and "speeds must lie in (0, 1]" in bad.stderr


C_HOST = r"""
/* A minimal non-Python FMI 2.0 host: load HexapodPlant, step three gait steps, then a bad v_d. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi2Functions.h"
static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) { printf("log %d %s\n", s, m); }
int main(int argc, char **argv) {
  char lib[4096], res[4096];
  snprintf(lib, sizeof lib, "%s/binaries/linux64/HexapodPlant.so", argv[1]);
  snprintf(res, sizeof res, "file://%s/resources", argv[1]);
  void *h = dlopen(lib, RTLD_NOW);
  if (!h) { printf("dlopen failed: %s\n", dlerror()); return 3; }
  fmi2InstantiateTYPE *inst = dlsym(h, "fmi2Instantiate");
  fmi2SetupExperimentTYPE *setup = dlsym(h, "fmi2SetupExperiment");
  fmi2EnterInitializationModeTYPE *enter = dlsym(h, "fmi2EnterInitializationMode");
  fmi2ExitInitializationModeTYPE *exit_ = dlsym(h, "fmi2ExitInitializationMode");
  fmi2DoStepTYPE *step = dlsym(h, "fmi2DoStep");
  fmi2GetRealTYPE *getr = dlsym(h, "fmi2GetReal");
  fmi2SetRealTYPE *setr = dlsym(h, "fmi2SetReal");
  fmi2FreeInstanceTYPE *freei = dlsym(h, "fmi2FreeInstance");
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  fmi2Component c = inst("plant", fmi2CoSimulation, argv[2], res, &cb, fmi2False, fmi2True);
  if (!c) { printf("instantiate failed\n"); return 4; }
  setup(c, fmi2False, 0, 0, fmi2False, 0); enter(c); exit_(c);
  fmi2ValueReference vd = atoi(argv[3]), x = atoi(argv[4]); fmi2Real v = 0.5, out = -1;
  setr(c, &vd, 1, &v);
  for (int k = 0; k < 3; k++) { fmi2Status s = step(c, k * 1.0, 1.0, fmi2True); getr(c, &x, 1, &out); printf("step %d status %d x %g\n", k + 1, s, out); }
  v = 1.5; setr(c, &vd, 1, &v);
  printf("bad status %d\n", step(c, 3.0, 1.0, fmi2True));
  freei(c);
  return 0;
}
"""


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler to build a non-Python host")
def test_a_c_host_runs_the_plant_only_when_it_provides_libpython(fmus, tmp_path):
    """docs/fmus.md claim: pythonfmu binaries do not link libpython; a C host must preload it."""
    import sysconfig

    from fmpy import read_model_description

    import fmpy

    src = tmp_path / "host.c"
    src.write_text(C_HOST)
    exe = tmp_path / "host"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["cc", "-o", str(exe), str(src), f"-I{headers}", "-ldl"], check=True, capture_output=True)
    unzipped = tmp_path / "fmu"
    zipfile.ZipFile(fmus["HexapodPlant"]).extractall(unzipped)
    md = read_model_description(str(fmus["HexapodPlant"]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [str(exe), str(unzipped), md.guid, str(vr["v_d"]), str(vr["x"])]
    bare = subprocess.run(args, capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"})
    assert bare.returncode == 3 and "undefined symbol" in bare.stdout
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    # PYTHONHOME: an embedded interpreter finds its standard library from the host program's name
    # and PATH, which in a C host point nowhere useful.
    env = {"PATH": "/usr/bin:/bin", "LD_PRELOAD": str(libpython), "PYTHONHOME": sys.base_prefix}
    ok = subprocess.run(args, capture_output=True, text=True, env=env)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "step 1 status 0 x 5" in ok.stdout and "bad status 2" in ok.stdout
    assert "v_d = 1.5 refused" in ok.stdout
