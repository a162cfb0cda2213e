"""The native FMUs run in hosts with no Python help: fmpy, libcosim and a plain C master, each in
a child process with a clean environment (no LD_PRELOAD, no PYTHONPATH), and walk exactly as the
Python models do (issue 6, "done means" 1; DESIGN 5 for the Gauss-Seidel and Jacobi orders)."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conftest_fmu import LIBCOSIM_SCRIPT

from gait_controller.core.bank import load_bank
from plant_models import HexapodPlant

GLUE_DIR = Path(__file__).resolve().parent.parent / "fmu_src" / "native"  # the FMI glue: fmi2/, host/
CLEAN_ENV = {"PATH": "/usr/bin:/bin", "LANG": "C"}


def reference_walk(bank_path: Path, v_d: float, steps: int) -> list:
    """In-process Python: the plant and the bank network nearest to v_d, one gait step at a time."""
    records = sorted(load_bank(bank_path), key=lambda r: r.v_d)
    net = min(records, key=lambda r: abs(r.v_d - v_d)).network
    plant = HexapodPlant()
    out = []
    for _ in range(steps):
        stance = net.output(plant.leglim)
        res = plant.step(stance, v_d)
        out.append([list(stance), list(plant.leglim), plant.x, res.dx, res.stable])
    return out


def run_clean(args: list[str]) -> subprocess.CompletedProcess:
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, env=CLEAN_ENV)
    assert proc.returncode == 0, f"{args[0]} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    return proc


FMPY_SCRIPT = r"""
import json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

a = json.loads(sys.argv[1])
def load(path, name):
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.setReal([vr["v_d"]], [a["v_d"]])
    fmu.exitInitializationMode()
    return fmu, vr
c, cv = load(a["controller"], "controller")
p, pv = load(a["plant"], "plant")
P = [f"p_{i}" for i in range(1, 7)]
L = [f"leglim_{i}" for i in range(1, 7)]
h = 1.0 / a["per_gait"]
out = []
for n in range(a["gait_steps"] * a["per_gait"]):
    t = n * h
    # Gauss-Seidel: controller first, its strokes passed on before the plant steps.
    c.doStep(t, h)
    p.setBoolean([pv[k] for k in P], c.getBoolean([cv[k] for k in P]))
    p.doStep(t, h)
    leg = p.getReal([pv[k] for k in L + ["x", "dx"]])
    stable = p.getBoolean([pv["stable"]])[0]
    c.setReal([cv[k] for k in L + ["dx"]], leg[:6] + leg[7:])
    c.setBoolean([cv["stable"]], [stable])
    if (n + 1) % a["per_gait"] == 0:
        out.append([[bool(s) for s in c.getBoolean([cv[k] for k in P])], leg[:6], leg[6], leg[7], bool(stable)])
for f in (c, p):
    f.terminate()
    f.freeInstance()
print(json.dumps(out))
"""


def clean_walk(script: str, native, v_d: float, steps: int, per_gait: int) -> list:
    """The walk a host script (FMPY_SCRIPT, LIBCOSIM_SCRIPT) prints, run in a clean environment."""
    args = json.dumps({"controller": str(native["GaitController"]), "plant": str(native["HexapodPlant"]), "v_d": v_d, "gait_steps": steps, "per_gait": per_gait})
    proc = run_clean([sys.executable, "-c", script, args])
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("v_d,per_gait", [(0.9, 1), (0.4, 3)])
def test_fmpy_clean_environment(native, fmus, v_d, per_gait):
    got = clean_walk(FMPY_SCRIPT, native, v_d, 300, per_gait)
    want = reference_walk(fmus["bank"], v_d, 300)
    assert got == want  # strokes applied, leglim, x, dx, stable: JSON floats round-trip exactly
    assert got[-1][2] > 0.0


@pytest.mark.parametrize("v_d,per_gait", [(0.9, 2), (0.1, 4)])
def test_libcosim_clean_environment(native, fmus, v_d, per_gait):
    """libcosim (C++ master, Jacobi) loads the native FMUs with its own FMI library."""
    got = clean_walk(LIBCOSIM_SCRIPT, native, v_d, 300, per_gait)
    want = reference_walk(fmus["bank"], v_d, 300)
    assert got == want  # strokes applied, leglim, x, dx, stable: JSON floats round-trip exactly


@pytest.fixture(scope="module")
def pair_host(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("host") / "pair_host"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", f"-I{GLUE_DIR}", "-o", str(exe), str(GLUE_DIR / "host" / "pair_host.c"), "-ldl"], check=True)
    return exe


def unpack(fmu: Path, dest: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return dest


@pytest.mark.parametrize("algorithm,per_gait", [("gs", 1), ("jacobi", 2)])
def test_plain_c_master_empty_environment(native, fmus, pair_host, tmp_path, algorithm, per_gait):
    """No interpreter in the process at all: a C master with an empty environment."""
    c = unpack(native["GaitController"], tmp_path / "c")
    p = unpack(native["HexapodPlant"], tmp_path / "p")
    proc = subprocess.run([str(pair_host), str(c), str(p), "400", str(per_gait), algorithm, "0.4"], capture_output=True, text=True, env={}, timeout=60)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[-1].startswith("us_per_gait_step ")
    want = reference_walk(fmus["bank"], 0.4, 400)
    for line, (_stance, leglim, x, dx, stable) in zip(lines[:-1], want):
        f = line.split()
        assert [float(v).hex() for v in f[7:14]] == [v.hex() for v in leglim + [dx]]
        assert float(f[14]).hex() == x.hex() and int(f[15]) == stable
