"""Windows binaries of the native FMUs (issue 10 point 5).

Every native FMU carries ``binaries/win64/<Model>.dll``, cross-compiled with mingw-w64 from the
same sources with the same twin flags, next to ``binaries/linux64``.  Here:

- the DLLs are x86-64 PE files (PE32+) exporting the FMI 2.0 functions and importing only Windows
  system DLLs (KERNEL32, msvcrt), with the GUID of the one modelDescription.xml;
- the C master ``fmu_src/native/host/pair_host.c``, built for Windows, runs the win64 FMUs under wine and
  gives the linux64 trajectory line for line (strokes, leglim, dx, x, stable, falls, rule_count
  and the reward, as printed with %.17g: exact round trips) on tripod-0.9, speed-steps and
  leg-failure, with the default bank (the lookahead policy and the failed-leg networks);
- online learning (exp, pow, log, cos, sin, sqrt from mingw-w64's maths library instead of
  glibc's) makes the same decisions and rewards under wine as on Linux for several seeds;
- without the cross compiler `hexgait build --native` builds linux64 only and says so.

The tools are Debian packages gcc-mingw-w64-x86-64 and wine64 (``.ci/run`` installs them).  The
tests skip without them, except under CI (``CI=true``), where a missing tool fails the test.
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fmu_src import native_build as nativebuild
from scenarios.scenario import load_scenario, resolve_scenario_path

MODELS = tuple(m.model for m in nativebuild.MODELS)  # HexapodWalk too
PAIR = ("GaitController", "HexapodPlant")  # what pair_host runs
NATIVE_DIR = Path(__file__).resolve().parent.parent / "native"
MINGW = shutil.which(os.environ.get("CC_WIN64") or "x86_64-w64-mingw32-gcc")
OBJDUMP = shutil.which("x86_64-w64-mingw32-objdump")
# Debian: package wine64 has /usr/lib/wine/wine64; package wine adds /usr/bin/wine on PATH.
WINE = shutil.which("wine64") or shutil.which("wine") or shutil.which("wine64", path="/usr/lib/wine")
IN_CI = os.environ.get("CI") == "true"

# The FMI 2.0 co-simulation API (fmi2Functions.h): every one must be exported.
FMI2_FUNCTIONS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset",
    "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger",
    "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus",
    "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus",
}
# DLLs present on every 64-bit Windows (what a DLL may import and still need nothing installed).
WINDOWS_SYSTEM_DLLS = {"kernel32.dll", "msvcrt.dll", "user32.dll", "advapi32.dll", "ntdll.dll"}


def require(tool: str | None, what: str, package: str) -> None:
    """Skip without ``tool``; under CI fail instead (CI must not go green by skipping)."""
    if tool is None:
        message = f"{what} not found (Debian package {package}; .ci/run installs it)"
        if IN_CI:
            pytest.fail(f"CI=true and {message}")
        pytest.skip(message)


@pytest.fixture(scope="module")
def native_default(default_native) -> dict[str, Path]:
    """The native FMUs of `hexgait build --native` (default adaptive bank, lookahead policy): the
    session's (tests/conftest.py), built where the cross compiler is found."""
    require(MINGW, "x86_64-w64-mingw32-gcc", "gcc-mingw-w64-x86-64")
    return default_native


@pytest.fixture(scope="module")
def unpacked(native_default, tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("unpacked")
    out = {}
    for model in MODELS:
        with zipfile.ZipFile(native_default[model]) as z:
            z.extractall(base / model)
        out[model] = base / model
    return out


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict[str, Path]:
    require(MINGW, "x86_64-w64-mingw32-gcc", "gcc-mingw-w64-x86-64")
    base = tmp_path_factory.mktemp("hosts")
    return {
        "linux64": nativebuild.build_pair_host(base / "pair_host"),
        "win64": nativebuild.build_pair_host(base / "pair_host.exe", platform=nativebuild.WIN64),
    }


@pytest.fixture(scope="module")
def wine_env(tmp_path_factory) -> dict[str, str]:
    """A throw-away wine prefix; no display needed (pair_host is a console program)."""
    require(WINE, "wine64/wine", "wine64")
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env.update(WINEPREFIX=str(tmp_path_factory.mktemp("wineprefix")), WINEDEBUG="-all", WINEDLLOVERRIDES="mscoree,mshtml=")
    return env


def windows_path(p: Path) -> str:
    """Wine maps the Unix root to drive Z:."""
    return "Z:" + p.resolve().as_posix()


# -- the DLLs ---------------------------------------------------------------------------------------


def pe_header(data: bytes) -> tuple[int, int]:
    """(machine, optional-header magic) of a PE file."""
    assert data[:2] == b"MZ", "no DOS header"
    (pe,) = struct.unpack_from("<I", data, 0x3C)
    assert data[pe:pe + 4] == b"PE\0\0", "no PE signature"
    (machine,) = struct.unpack_from("<H", data, pe + 4)
    (magic,) = struct.unpack_from("<H", data, pe + 24)
    return machine, magic


def objdump(path: Path) -> str:
    require(OBJDUMP, "x86_64-w64-mingw32-objdump", "binutils-mingw-w64-x86-64 (with gcc-mingw-w64-x86-64)")
    return subprocess.run([OBJDUMP, "-p", str(path)], capture_output=True, text=True, check=True).stdout


@pytest.mark.parametrize("model", MODELS)
def test_dll_is_x86_64_pe_exporting_fmi2(native_default, unpacked, model):
    assert nativebuild.fmu_platforms(native_default[model]) == ["linux64", "win64"]
    dll = unpacked[model] / "binaries" / "win64" / f"{model}.dll"
    machine, magic = pe_header(dll.read_bytes())
    assert (machine, magic) == (0x8664, 0x20B), "not an x86-64 PE32+ file"
    dump = objdump(dll)
    assert "file format pei-x86-64" in dump
    exports = set()
    in_table = False
    for line in dump.splitlines():
        if line.startswith("[Ordinal/Name Pointer] Table"):
            in_table = True
        elif in_table and line.strip().startswith("["):
            exports.add(line.split()[-1])
        elif in_table and not line.strip():
            in_table = False
    assert FMI2_FUNCTIONS <= exports, sorted(FMI2_FUNCTIONS - exports)
    assert exports == FMI2_FUNCTIONS, f"exports beyond the FMI API: {sorted(exports - FMI2_FUNCTIONS)}"


@pytest.mark.parametrize("model", MODELS)
def test_dll_needs_only_windows_system_dlls(unpacked, model):
    """Static libgcc: no libgcc_s_seh-1.dll or libwinpthread-1.dll to ship."""
    dump = objdump(unpacked[model] / "binaries" / "win64" / f"{model}.dll")
    imports = {line.split("DLL Name:")[1].strip().lower() for line in dump.splitlines() if "DLL Name:" in line}
    assert imports and imports <= WINDOWS_SYSTEM_DLLS, imports


@pytest.mark.parametrize("model", MODELS)
def test_both_binaries_carry_the_guid_of_the_one_model_description(unpacked, model):
    from fmpy import read_model_description

    guid = read_model_description(str(unpacked[model])).guid
    for lib in (unpacked[model] / "binaries" / "linux64" / f"{model}.so", unpacked[model] / "binaries" / "win64" / f"{model}.dll"):
        assert guid.encode() in lib.read_bytes(), f"{lib.name} was not built from this modelDescription's sources"


# -- under wine -------------------------------------------------------------------------------------


def scenario_arguments(name: str) -> tuple[list[str], int]:
    """pair_host arguments for a library scenario: master, speed profile and leg faults."""
    sc = load_scenario(resolve_scenario_path(name))
    per_gait = round(sc.gait_period / sc.step_size)
    algorithm = "gs" if sc.algorithm == "gauss-seidel" else "jacobi"
    args = [str(sc.steps), str(per_gait), algorithm, repr(sc.v_d_at(1)), f"gait_period={sc.gait_period!r}",
            f"learning={int(sc.learning)}", f"seed={sc.seed}"]
    profile = sc.profile()
    for k in range(2, sc.steps + 1):
        (v0, ok0), (v1, ok1) = profile[k - 2], profile[k - 1]
        if v1 != v0:
            args.append(f"v_d@{k}={v1!r}")
        args += [f"leg_ok_{j + 1}@{k}={int(ok1[j])}" for j in range(6) if ok1[j] != ok0[j]]
    return args, sc.steps


def run_host(host: Path, unpacked: dict[str, Path], args: list[str], env: dict | None, on_windows: bool) -> list[str]:
    dirs = [windows_path(unpacked[m]) if on_windows else str(unpacked[m]) for m in PAIR]
    cmd = ([WINE] if on_windows else []) + [str(host), *dirs, *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env if env is not None else {}, timeout=600)
    assert proc.returncode == 0, f"{' '.join(cmd[:3])} failed:\n{proc.stdout[-1000:]}\n{proc.stderr[-3000:]}"
    lines = [line.rstrip("\r") for line in proc.stdout.splitlines()]
    assert lines[-1].startswith("us_per_gait_step ")
    return lines[:-1]


@pytest.mark.parametrize("scenario", ["tripod-0.9", "speed-steps", "leg-failure"])
def test_win64_master_under_wine_gives_the_linux64_trajectory(unpacked, hosts, wine_env, scenario):
    args, steps = scenario_arguments(scenario)
    args.append("+reward")
    linux = run_host(hosts["linux64"], unpacked, args, None, False)
    windows = run_host(hosts["win64"], unpacked, args, wine_env, True)
    assert len(linux) == len(windows) == steps
    for a, b in zip(linux, windows):
        fa, fb = a.split(), b.split()
        # k, strokes p1..p6 and leglim, dx, x (exact: compared as doubles, by their hex form) ...
        assert fa[:7] == fb[:7], f"strokes differ at gait step {fa[0]}"
        assert [float(v).hex() for v in fa[7:15]] == [float(v).hex() for v in fb[7:15]], f"leglim/dx/x differ at {fa[0]}"
        # ... stable, falls, rule_count, reward
        assert fa[15:] == fb[15:], f"stable/falls/rules/reward differ at gait step {fa[0]}"
    if scenario == "leg-failure":
        assert int(linux[-1].split()[16]) > 0, "the leg failure should make the robot fall (the scenario's point)"


def test_linux64_pair_host_walks_as_the_scenario_runner(native_default, unpacked, hosts):
    """The trajectory compared under wine is the one `hexgait run --native` produces."""
    from scenarios.master import CoupledSimulation

    args, steps = scenario_arguments("leg-failure")
    lines = run_host(hosts["linux64"], unpacked, args, None, False)
    sc = load_scenario(resolve_scenario_path("leg-failure"))
    sim = CoupledSimulation(native_default["GaitController"], native_default["HexapodPlant"])
    profile = sc.profile()

    def inputs(n, _t_ns):
        v, ok = profile[n]
        return {"v_d": v, **{f"leg_ok_{j + 1}": ok[j] for j in range(6)}}

    records = sim.run(steps, inputs=inputs).records
    for line, rec in zip(lines, records):
        f = line.split()
        assert tuple(bool(int(v)) for v in f[1:7]) == rec.p, f"strokes at gait step {f[0]}"
        assert float(f[14]).hex() == float(rec.x).hex(), f"x at gait step {f[0]}"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_learning_under_wine_equals_linux(unpacked, hosts, wine_env, seed):
    """Online learning calls the maths library (reward: exp, pow; Gaussian draws: log, cos, sin;
    sqrt): mingw-w64's functions (linked into the DLL) give glibc's results on these runs."""
    args = ["300", "1", "gs", "0.4", "learning=1", f"seed={seed}", "+reward"]
    linux = run_host(hosts["linux64"], unpacked, args, None, False)
    windows = run_host(hosts["win64"], unpacked, args, wine_env, True)
    assert linux == windows
    assert int(linux[-1].split()[17]) > 0, "the learner should have made rules"


# -- building without the cross compiler ------------------------------------------------------------


def test_build_without_cross_compiler_builds_linux64_and_says_so(fmus, tmp_path):
    bank = fmus["bank"]
    env = dict(os.environ, CC_WIN64="no-such-mingw-gcc")
    proc = subprocess.run(
        [sys.executable, "-m", "hexgait.cli", "build", "--native", "--bank", str(bank), "--out", str(tmp_path / "out")],
        capture_output=True, text=True, env=env,
    )
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stdout.splitlines() if line.startswith("native platforms:")]
    assert lines == ["native platforms: linux64 (win64 left out: 'no-such-mingw-gcc' not found "
                     "(apt-get install gcc-mingw-w64-x86-64, or set CC_WIN64))"], proc.stdout
    for model in MODELS:
        assert nativebuild.fmu_platforms(tmp_path / "out" / "native" / f"{model}.fmu") == ["linux64"]
    if MINGW:  # with the cross compiler back, the FMUs lacking win64 are stale
        reasons = nativebuild.native_fmus_stale(tmp_path / "out" / "native", bank)
        assert reasons == [f"{m}.fmu lacks binaries/win64 (a compiler for it is installed now)" for m in MODELS]


def test_build_says_which_platforms_it_built(fmus, tmp_path):
    require(MINGW, "x86_64-w64-mingw32-gcc", "gcc-mingw-w64-x86-64")
    bank = fmus["bank"]
    proc = subprocess.run(
        [sys.executable, "-m", "hexgait.cli", "build", "--native", "--bank", str(bank), "--out", str(tmp_path / "out")],
        capture_output=True, text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert "native platforms: linux64, win64" in proc.stdout.splitlines()
