"""What `hexgait build --native` packs (issue 6 point 1): a valid FMU with the pythonfmu FMU's
interface (DESIGN 4), the same bank, no Python in the binary, and sources that rebuild it."""

from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

import pytest

from fmu_src.native_build import MODELS as NATIVE_MODELS

MODELS = ("GaitController", "HexapodPlant")


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validate_is_clean(native, model):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(native[model])) == []


def _variables(path: Path) -> list[tuple]:
    from fmpy import read_model_description

    md = read_model_description(str(path))
    return [
        (v.name, v.valueReference, v.type, v.causality, v.variability, v.initial, v.start, v.min, v.max, v.description)
        for v in md.modelVariables
    ]


@pytest.mark.parametrize("model", MODELS)
def test_same_variables_as_the_pythonfmu_fmu(native, fmus, model):
    """DESIGN 4: names, value references, types, causality, variability, initial, start, range and
    description (with unit) equal the pythonfmu FMU's, row by row."""
    from fmpy import read_model_description

    assert _variables(native[model]) == _variables(fmus[model])
    nat, py = read_model_description(str(native[model])), read_model_description(str(fmus[model]))
    assert [u.variable.name for u in nat.outputs] == [u.variable.name for u in py.outputs]
    assert all(u.dependencies == [] for u in nat.outputs)  # no direct feedthrough, as pythonfmu declares
    for cap in ("canHandleVariableCommunicationStepSize", "canGetAndSetFMUstate", "canSerializeFMUstate"):
        assert getattr(nat.coSimulation, cap) == getattr(py.coSimulation, cap), cap


def test_controller_carries_the_same_bank(native, fmus):
    with zipfile.ZipFile(native["GaitController"]) as a, zipfile.ZipFile(fmus["GaitController"]) as b:
        bank = [n for n in b.namelist() if n.endswith("gait_bank.json")]
        assert bank and a.read("resources/gait_bank.json") == b.read(bank[0])


@pytest.mark.parametrize("model", MODELS)
def test_binary_needs_no_python(native, tmp_path, model):
    """The shared library links only libc and libm and references no Python symbol."""
    with zipfile.ZipFile(native[model]) as z:
        z.extractall(tmp_path)
    so = tmp_path / "binaries" / "linux64" / f"{model}.so"
    needed = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True, check=True).stdout
    libs = sorted(line.split("[")[1].rstrip("]") for line in needed.splitlines() if "(NEEDED)" in line)
    assert all(lib.startswith(("libc.so", "libm.so")) for lib in libs), libs
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(so)], capture_output=True, text=True, check=True).stdout
    assert "Py" not in undefined
    exported = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout
    names = {line.split()[-1] for line in exported.splitlines()}
    assert {"fmi2Instantiate", "fmi2DoStep", "fmi2SerializeFMUstate"} <= names
    assert not [n for n in names if not n.startswith("fmi2") and not n.startswith("_")], "only the FMI API is exported"


@pytest.fixture(scope="module")
def cli_build(fmus, tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """`hexgait build --native --bank <the test bank> --out OUT --json`, run once for the module."""
    import sys

    out = tmp_path_factory.mktemp("cli_build")
    proc = subprocess.run(
        [sys.executable, "-m", "hexgait.cli", "build", "--native", "--bank", str(fmus["bank"]), "--out", str(out), "--json"],
        capture_output=True, text=True,
    )
    return out, proc


def test_build_is_deterministic(native, cli_build):
    """Two builds from the same bank, in other folders, processes and times (the session's, in
    process, and the command's): the same bytes, FMU by FMU (HexapodWalk included)."""
    out, proc = cli_build
    assert proc.returncode == 0, proc.stderr
    assert set(native) == {m.model for m in NATIVE_MODELS}
    for model, path in native.items():
        assert (out / "native" / f"{model}.fmu").read_bytes() == path.read_bytes(), model


def test_hexgait_build_native(cli_build):
    """`hexgait build --native` writes OUT/native/{GaitController,HexapodPlant}.fmu next to the
    pythonfmu FMUs, from the same bank, and OUT/HexapodWalk.ssp, OUT/native/HexapodWalk.ssp."""
    import json

    out, proc = cli_build
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    for model in MODELS:
        assert Path(summary["native_fmus"][model]) == out / "native" / f"{model}.fmu"
        assert (out / "native" / f"{model}.fmu").is_file() and (out / f"{model}.fmu").is_file()
    # and each pair as one SSP package (fmu_src/ssp.py; tests/test_ssp.py runs them)
    from fmu_src.ssp import check_ssp

    assert Path(summary["ssp"]) == out / "HexapodWalk.ssp" and check_ssp(summary["ssp"]) == []
    assert Path(summary["native_ssp"]) == out / "native" / "HexapodWalk.ssp" and check_ssp(summary["native_ssp"]) == []


def test_clear_errors_without_compiler_or_bank(fmus, tmp_path, monkeypatch):
    from fmu_src import native_build as nativebuild

    with pytest.raises(nativebuild.NativeBuildError, match="no C compiler: 'no-such-cc' not found on PATH"):
        nativebuild.build_native(tmp_path, fmus["bank"], cc="no-such-cc")
    with pytest.raises(nativebuild.NativeBuildError, match="needs a bank of trained networks"):
        nativebuild.build_native_fmu(nativebuild.CONTROLLER, tmp_path, None)
    monkeypatch.setattr(nativebuild, "NATIVE_DIR", tmp_path / "nowhere")
    monkeypatch.setattr(nativebuild, "GLUE_DIR", tmp_path / "nowhere")
    with pytest.raises(nativebuild.NativeBuildError, match="missing fmu_common.c"):
        nativebuild.build_native(tmp_path, fmus["bank"])
