"""Which FMUs `hexgait run` drives by default (issue 11 point 8): the native C pair where a C
compiler is found, else the pythonfmu pair; one stderr line says which, --native/--pythonfmu
choose, and the MCAP metadata shows which pair really ran."""

import json

import pytest

from hexgait.cli import main
from scenarios.mcaplog import read_log
from scenarios.runner import choose_build


def test_choose_build_takes_native_where_a_compiler_is_found(monkeypatch, tmp_path):
    cc = tmp_path / "mycc"
    cc.write_text("#!/bin/sh\nexit 0\n")
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    native, line = choose_build(None)
    assert native is True and "native C" in line and str(cc) in line and "--pythonfmu" in line


def test_choose_build_falls_back_to_pythonfmu_without_a_compiler_and_says_why(monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    native, line = choose_build(None)
    assert native is False and line.startswith("FMUs: pythonfmu") and "no C compiler" in line and "no-such-cc" in line


def test_an_explicit_choice_wins_over_the_compiler_check(monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    assert choose_build(True) == (True, "FMUs: native C (as asked)")
    assert choose_build(False) == (False, "FMUs: pythonfmu (as asked)")


def test_native_and_pythonfmu_exclude_each_other(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "tripod-0.9", "--native", "--pythonfmu"])
    assert e.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


@pytest.fixture(scope="module")
def build(copy_default_build):
    """A copy of the default build (pythonfmu and native/): `hexgait run` is handed it."""
    return copy_default_build("choice")


def _run(capsys, build, out, *flags):
    rc = main(["run", "tripod-0.9", "--build-dir", str(build), "--out", str(out), "--no-progress", "--json", *flags])
    captured = capsys.readouterr()
    return rc, json.loads(captured.out), captured.err, read_log(out)["metadata"]["hexgait"]


def test_the_default_run_uses_the_native_fmus_and_pythonfmu_is_one_flag_away(build, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("CC", raising=False)  # cc: the compiler this machine's native builds use
    rc, out, err, meta = _run(capsys, build, tmp_path / "default.mcap")
    assert rc == 0 and out["ok"], out
    assert "hexgait run: FMUs: native C (built with cc; --pythonfmu for the pythonfmu ones)" in err.splitlines()
    assert meta["controller_generation_tool"] == meta["plant_generation_tool"] == "hexgait nativebuild"
    assert (build / "native" / "GaitController.fmu").is_file()

    rc, py, err, meta = _run(capsys, build, tmp_path / "py.mcap", "--pythonfmu")
    assert rc == 0 and py["ok"], py
    assert "hexgait run: FMUs: pythonfmu (as asked)" in err.splitlines()
    assert meta["controller_generation_tool"].startswith("PythonFMU")
    # Same bank, same policy: the same walk either way.
    assert py["summary"] == out["summary"]


def test_without_a_compiler_the_default_run_uses_pythonfmu(build, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    rc, out, err, meta = _run(capsys, build, tmp_path / "nocc.mcap")
    assert rc == 0 and out["ok"], out
    assert any(line.startswith("hexgait run: FMUs: pythonfmu (no C compiler") for line in err.splitlines()), err
    assert meta["controller_generation_tool"].startswith("PythonFMU")
