"""Rebuilding the native FMUs from the sources they carry (issue 10 points 6 and 8).

- One recipe: each FMU's ``documentation/rebuild.txt`` is :func:`nativebuild.rebuild_recipe`, the
  docs/fmus.md shows exactly that text, and ``sources/README.md`` describes the files the FMU carries.
- The recipe works: its commands, run inside ``sources/``, rebuild the binaries byte for byte, and
  the rebuilt FMUs walk exactly as the shipped ones.
- ``fmpy compile`` (CMake template that takes the source files of modelDescription.xml and links
  no library) gives binaries that load in a host without libm and walk, and learn, exactly as the
  shipped ones: both need only libc and find libm at run time (native/fmu_libm.h; the plant for
  its pose while turning).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conftest_fmu import Pair

from fmu_src import native_build as nativebuild
from scenarios.master import FmuInstance

ROOT = Path(__file__).resolve().parent.parent
MODELS = {m.model: m for m in nativebuild.MODELS}
PAIR = ("GaitController", "HexapodPlant")
IN_CI = os.environ.get("CI") == "true"


def unpack(fmu: Path, dest: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return dest


def zip_dir(src: Path, dest: Path) -> Path:
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(src.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(src).as_posix())
    return dest


def recipe_commands(text: str) -> dict[str, list[str]]:
    """The shell commands of rebuild.txt per platform (four-space indented lines under a
    "<platform>: ..." line; backslash continuations joined)."""
    commands: dict[str, list[str]] = {}
    platform, pending = None, ""
    for line in text.splitlines():
        m = re.match(r"^([a-z0-9]+): ", line)
        if m:
            platform = m.group(1)
            commands[platform] = []
        elif line.startswith("    ") and platform:
            pending += line.strip()
            if pending.endswith("\\"):
                pending = pending[:-1] + " "
            else:
                commands[platform].append(pending)
                pending = ""
    return commands


# -- one recipe -------------------------------------------------------------------------------------


def test_readme_shows_the_recipe_of_every_native_fmu():
    """docs/fmus.md's rebuild block is nativebuild.readme_rebuild_block(): each model's rebuild.txt
    (refresh it with `python -m fmu_src.native_build --rebuild-recipes`)."""
    readme = (ROOT / "docs" / "fmus.md").read_text(encoding="utf-8")
    for model in nativebuild.MODELS:
        block = f"```text\n{nativebuild.rebuild_recipe(model)}```"
        assert block in readme, f"docs/fmus.md lacks {model.model}'s rebuild.txt, as generated"
    assert nativebuild.readme_rebuild_block() in readme


@pytest.mark.parametrize("model", PAIR)
def test_fmu_carries_the_recipe_and_a_readme_of_its_own(native, model):
    with zipfile.ZipFile(native[model]) as z:
        names = z.namelist()
        recipe = z.read("documentation/rebuild.txt").decode()
        readme = z.read("sources/README.md").decode()
    assert recipe == nativebuild.rebuild_recipe(MODELS[model])
    carried = sorted(n[len("sources/"):] for n in names if n.startswith("sources/") and n != "sources/README.md")
    listed = re.findall(r"^\| `([^`]+)` \|", readme, flags=re.M)
    assert sorted(listed) == carried, "sources/README.md lists exactly the files in sources/"
    assert recipe.rstrip("\n") in readme
    assert model in readme.splitlines()[0]
    commands = recipe_commands(recipe)
    assert set(commands) == {p.name for p in nativebuild.PLATFORMS}
    for cmds in commands.values():
        words = cmds[0].split()
        assert {"-ffp-contract=off", "-fno-fast-math"} <= set(words) and "-ffast-math" not in words
        assert set(MODELS[model].sources) <= set(words), "every source file is compiled"


# -- the recipe works -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def rebuilt(native, tmp_path_factory):
    """Each native FMU unpacked, binaries/ removed, rebuilt by running rebuild.txt's commands."""
    out = {}
    for model in PAIR:
        root = unpack(native[model], tmp_path_factory.mktemp(f"rebuild_{model}"))
        shutil.rmtree(root / "binaries")
        commands = recipe_commands((root / "documentation" / "rebuild.txt").read_text())
        for platform, cmds in commands.items():
            if platform != "linux64" and shutil.which(cmds[0].split()[0]) is None:
                continue  # a cross compiler this machine lacks (test_win64.py covers win64)
            for cmd in cmds:
                proc = subprocess.run(["sh", "-c", cmd], cwd=root / "sources", capture_output=True, text=True)
                assert proc.returncode == 0, f"{platform}: $ {cmd}\n{proc.stderr}"
        out[model] = root
    return out


@pytest.mark.parametrize("model", PAIR)
def test_recipe_rebuilds_the_shipped_binaries_byte_for_byte(native, rebuilt, model):
    with zipfile.ZipFile(native[model]) as z:
        shipped = {n: z.read(n) for n in z.namelist() if n.startswith("binaries/")}
    assert f"binaries/linux64/{model}.so" in shipped
    for name, data in shipped.items():
        path = rebuilt[model] / name
        if not path.exists() and not name.startswith("binaries/linux64/"):
            continue  # no cross compiler here
        assert path.read_bytes() == data, f"{name} rebuilt differs from the shipped one"


def test_rebuilt_fmus_walk_as_the_shipped_ones(native, rebuilt, tmp_path):
    fmus = {m: zip_dir(rebuilt[m], tmp_path / f"{m}.fmu") for m in PAIR}
    a, b = Pair(native, v_d=0.4), Pair(fmus, v_d=0.4, names=("c2", "p2"))
    try:
        assert a.step(200) == b.step(200)
    finally:
        a.close()
        b.close()


# -- fmpy compile -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fmpy_compiled(native, tmp_path_factory):
    """`fmpy compile` on a copy of each native FMU whose binaries/ were removed first (so the
    binary is fmpy's build, not the shipped one)."""
    if shutil.which("cmake") is None:
        if IN_CI:
            pytest.fail("CI=true and cmake not found (fmpy compile needs it; .ci/run installs it)")
        pytest.skip("cmake not found (fmpy compile needs it)")
    base = tmp_path_factory.mktemp("fmpy_compile")
    out = {}
    for model in PAIR:
        fmu = base / f"{model}.fmu"
        with zipfile.ZipFile(native[model]) as src, zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as dst:
            for info in src.infolist():
                if not info.filename.startswith("binaries/"):
                    dst.writestr(info, src.read(info))
        proc = subprocess.run([sys.executable, "-m", "fmpy", "compile", str(fmu)], capture_output=True, text=True, cwd=base)
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
        with zipfile.ZipFile(fmu) as z:
            assert f"binaries/linux64/{model}.so" in z.namelist(), "fmpy compile made no binary"
        out[model] = fmu
    return out


@pytest.mark.parametrize("model", PAIR)
def test_fmpy_compiled_binary_needs_only_libc(fmpy_compiled, tmp_path, model):
    so = unpack(fmpy_compiled[model], tmp_path) / "binaries" / "linux64" / f"{model}.so"
    needed = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True, check=True).stdout
    libs = sorted(line.split("[")[1].rstrip("]") for line in needed.splitlines() if "(NEEDED)" in line)
    assert libs == ["libc.so.6"], libs
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(so)], capture_output=True, text=True, check=True).stdout
    unversioned = [line.split()[-1] for line in undefined.splitlines() if line.split()[0] == "U" and "@" not in line]
    assert unversioned == [], f"symbols no library provides: {unversioned}"


def test_fmpy_compiled_fmus_load_without_libm_and_walk_the_same(native, fmpy_compiled, tmp_path):
    """In a C master (no Python, so no libm in the process unless the FMU brings it)."""
    host = nativebuild.build_pair_host(tmp_path / "pair_host")
    out = []
    for build in (native, fmpy_compiled):
        dirs = [str(unpack(build[m], tmp_path / f"{id(build)}_{m}")) for m in PAIR]
        proc = subprocess.run([str(host), *dirs, "300", "2", "jacobi", "0.9", "+reward"], capture_output=True, text=True, env={}, timeout=120)
        assert proc.returncode == 0, proc.stderr
        out.append(proc.stdout.splitlines()[:-1])
    assert len(out[0]) == 300 and out[0] == out[1]


def test_fmpy_compiled_controller_learns_the_same(native, fmpy_compiled):
    """learning = true calls log, cos, sin, sqrt, exp and pow: found at run time, the same functions."""
    params = {"learning": True, "seed": 5}
    a = Pair(native, controller_parameters=params, v_d=0.4)
    b = Pair(fmpy_compiled, controller_parameters=params, v_d=0.4, names=("c2", "p2"))
    try:
        got, want = b.step(150), a.step(150)
        assert got == want
        assert want[-1]["controller"]["rule_count"] > 0, "the learner should have made rules"
    finally:
        a.close()
        b.close()


def test_fmpy_compiled_plant_turns_the_same(native, fmpy_compiled):
    """Turning calls cos and sin (found at run time): the fmpy-compiled plant's pose is the shipped
    one's, bit for bit, over 600 random gait steps with random turn."""
    import random

    from test_fmu_plant import _drive
    from test_native_equivalence import random_commands

    commands = list(random_commands(random.Random(21), 600, turning=True))
    runs = []
    for build, name in ((native, "p1"), (fmpy_compiled, "p2")):
        with FmuInstance(build["HexapodPlant"], name) as fmu:
            fmu.initialize({})
            runs.append(_drive(fmu, commands, 0, 1))
    assert runs[0] == runs[1]
    assert float.fromhex(runs[0][-1]["heading"]) != 0.0 and float.fromhex(runs[0][-1]["world_y"]) != 0.0
