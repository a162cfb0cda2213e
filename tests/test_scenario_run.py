"""`hexgait run` on the real FMUs through the fmpy master: the library passes its expectations, an
impossible expectation fails by name, logs are byte-identical, FMU errors and Ctrl-C leave a
finished log.  Builds the FMUs once (default bank, as `hexgait build`) into a temp directory."""

import json
import math
import re
import os
from pathlib import Path

import jsonschema
import pytest

from gait_controller.core.bank import load_bank
from hexgait.cli import main
from scenarios.mcaplog import read_log, schemas
from scenarios.runner import (
    FmuCoSimulation,
    InProcessCoSimulation,
    RunError,
    RunInterrupted,
    ensure_fmus,
    fmus_stale,
    run_scenario,
)
from scenarios.scenario import library_dir, load_scenario, loads_scenario


@pytest.fixture(scope="module")
def build(copy_default_build) -> Path:
    """A copy of the default build (its tests write runs/ and touch the bank's time)."""
    return copy_default_build("build")


def test_a_fresh_build_folder_gets_both_builds_made(default_build):
    """What ensure_fmus and ensure_native said when the session's default build was made from a
    folder holding only the bank cache (tests/conftest.py): every FMU was missing."""
    d = default_build.dir
    assert default_build.reasons == [f"{d / 'GaitController.fmu'} is missing", f"{d / 'HexapodPlant.fmu'} is missing"]
    assert default_build.native_reasons == [f"{d / 'native' / m}.fmu is missing" for m in ("GaitController", "HexapodPlant", "HexapodWalk")]


def run_cli(capsys, *args) -> tuple[int, dict]:
    rc = main(["run", *map(str, args), "--json", "--no-progress", "--pythonfmu"])
    return rc, json.loads(capsys.readouterr().out)


def test_fmus_are_not_rebuilt_when_up_to_date_and_are_when_the_bank_is_newer(build):
    assert ensure_fmus(build, progress=False) == []
    (bank,) = (build / "cache").glob("bank-*.json")
    assert fmus_stale(build, bank) == []
    future = (build / "GaitController.fmu").stat().st_mtime + 10
    os.utime(bank, (future, future))
    assert fmus_stale(build, bank) == [f"GaitController.fmu is older than {bank}"]
    os.utime(bank, (future - 20, future - 20))


LIBRARY = sorted(library_dir().glob("*.toml"))


@pytest.mark.parametrize("path", LIBRARY, ids=[p.stem for p in LIBRARY])
def test_every_library_scenario_passes_its_expectations(path, build, tmp_path, capsys):
    rc, out = run_cli(capsys, path, "--build-dir", build, "--out", tmp_path / "run.mcap")
    assert out["failed"] == [] and out["error"] is None, out["checks"]
    assert rc == 0 and out["ok"]
    assert out["checks"], "a library scenario must check something"


def test_an_expectation_that_cannot_hold_exits_non_zero_and_says_which(build, tmp_path, capsys):
    sc = tmp_path / "impossible.toml"
    # The tripod carries three legs down at v_d 0.9; six legs and a wave gait cannot hold.
    sc.write_text('name = "impossible"\nsteps = 60\n[speed]\nconstant = 0.9\n[expect]\nmax_falls = 0\n'
                  '[[expect.segment]]\nat = 30\ngait = "wave-like"\nlegs_down = 6.0\n', encoding="utf-8")
    rc, out = run_cli(capsys, sc, "--build-dir", build, "--out", tmp_path / "i.mcap")
    assert rc == 1 and not out["ok"]
    assert out["failed"] == ["expect.segment[0] steps 1-60 (v_d 0.9) gait", "expect.segment[0] steps 1-60 (v_d 0.9) legs_down"]
    assert main(["run", str(sc), "--build-dir", str(build), "--out", str(tmp_path / "i.mcap"), "--no-progress"]) == 1
    text = capsys.readouterr().out
    assert "[FAILED] expect.segment[0] steps 1-60 (v_d 0.9) gait: gait tripod over steps 6-60 (expected wave-like)" in text
    assert "expectations FAILED: " in text


def test_bad_scenario_file_lists_every_problem_on_the_command_line(tmp_path, capsys):
    sc = tmp_path / "bad.toml"
    sc.write_text('name = "b"\nsteps = 10\nfaults = [[3, 7, false]]\n[speed]\nconstant = 2.0\n', encoding="utf-8")
    assert main(["run", str(sc)]) == 2
    err = capsys.readouterr().err
    assert "faults[0] leg: must be a leg number 1..6" in err and "speed.constant: must lie in [0, 1], got 2.0" in err


def test_same_scenario_twice_through_the_fmus_gives_byte_identical_logs(build, tmp_path, capsys):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    assert run_cli(capsys, "speed-ramp", "--build-dir", build, "--out", a)[0] == 0
    assert run_cli(capsys, "speed-ramp", "--build-dir", build, "--out", b)[0] == 0
    assert a.read_bytes() == b.read_bytes()
    log = read_log(a)
    meta = log["metadata"]["hexgait"]
    import hashlib

    assert meta["controller_sha256"] == hashlib.sha256((build / "GaitController.fmu").read_bytes()).hexdigest()
    assert meta["plant_sha256"] == hashlib.sha256((build / "HexapodPlant.fmu").read_bytes()).hexdigest()
    assert meta["controller_guid"].startswith("{") or len(meta["controller_guid"]) >= 32
    assert meta["cosimulation"] == "fmpy master (scenarios.master)" and meta["seed"] == "0"
    assert log["attachments"] == {"speed-ramp.toml": (library_dir() / "speed-ramp.toml").read_bytes()}
    # Every message of the FMU run validates against its schema, no NaN, times never decrease.
    from mcap.reader import make_reader

    validators = {t: jsonschema.Draft202012Validator(s) for t, s in schemas().items()}
    last = 0
    with open(a, "rb") as f:
        for _s, channel, message in make_reader(f).iter_messages(log_time_order=False):
            assert message.log_time >= last
            last = message.log_time
            validators[channel.topic].validate(json.loads(message.data, parse_constant=lambda c: pytest.fail(f"non-finite {c} in a message")))


def test_review_of_the_demo_log_names_the_gaits_the_speeds_imply(build, tmp_path, capsys):
    log = tmp_path / "ramp.mcap"
    assert run_cli(capsys, "speed-ramp", "--build-dir", build, "--out", log)[0] == 0
    assert main(["review", str(log), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    gaits = {s["v_d"]: s["gait"] for s in rep["segments"] if s["kind"] == "constant"}
    assert gaits == {0.1: "wave-like", 0.9: "tripod"}
    tripod = next(s for s in rep["segments"] if s["v_d"] == 0.9)
    assert tripod["mean_dx"] == pytest.approx(0.9) and tripod["legs_down"] == 3.0 and tripod["falls"] == 0


def test_demo_names_its_picture_as_the_review_draws_it(build, capsys):
    """`hexgait demo` prints where its MCAP, review PNG (two panels: gait diagram and X-Y path,
    as `hexgait review --png` draws it) and Foxglove layout are."""
    assert main(["demo", "--build-dir", str(build), "--scenario", "circle"]) == 0
    out = capsys.readouterr().out
    png = build / "runs" / "circle.png"
    assert f"review PNG:      {png.resolve()} (the gait diagram beside the X-Y path walked)" in out.splitlines()
    assert "gait diagram:" not in out and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fmu_trajectory_equals_the_in_process_stand_in(default_build, library_run):
    """The stand-in (benchmark (a), logger tests) is the FMUs' behaviour without FMI."""
    sc = load_scenario(library_dir() / "speed-ramp.toml")
    fmu = library_run(default_build.dir, "speed-ramp")
    inproc = run_scenario(sc, InProcessCoSimulation(load_bank(default_build.bank_path)))
    assert [s.to_message() for s in fmu.steps] == [s.to_message() for s in inproc.steps]


class NanAt(FmuCoSimulation):
    """Feeds v_d = NaN at one gait step: the FMUs refuse it with an error status (injected fault)."""

    at = 20

    def run(self, steps, inputs, on_start, on_step):
        def bad(k):
            v, ok = inputs(k)
            return (math.nan if k == self.at else v), ok

        super().run(steps, bad, on_start, on_step)


def test_an_fmu_error_mid_run_leaves_a_finished_log_that_says_what_failed(build, tmp_path):
    sc = loads_scenario('name = "nan"\nsteps = 50\n[speed]\nconstant = 0.9\n', "nan.toml")
    out = tmp_path / "nan.mcap"
    with pytest.raises(RunError) as info:
        run_scenario(sc, NanAt(build), out=out)
    assert len(info.value.result.steps) == 19
    log = read_log(out)
    assert len(log["steps"]) == 19
    errors = [m for _t, level, m in log["logs"] if level == 4]
    assert errors[-1].startswith("co-simulation failed at gait step 20 (t = 19 s): FmuCallError: ")
    # The FMU's own reason, forwarded from its log at the time of the failure.
    assert any("v_d = nan refused" in m for m in errors[:-1]), errors
    assert all(t == 19_000_000_000 for t, level, _m in log["logs"] if level == 4)


def test_ctrl_c_through_the_fmus_leaves_a_finished_log(build, tmp_path):
    class Interrupt(FmuCoSimulation):
        def run(self, steps, inputs, on_start, on_step):
            def step(o):
                if o is not None and self.n == 9:
                    raise KeyboardInterrupt
                self.n += 1
                on_step(o)

            self.n = 0
            super().run(steps, inputs, on_start, step)

    sc = loads_scenario('name = "int"\nsteps = 50\n[speed]\nconstant = 0.9\n', "int.toml")
    out = tmp_path / "int.mcap"
    with pytest.raises(RunInterrupted) as info:
        run_scenario(sc, Interrupt(build), out=out)
    assert info.value.result.checks == [] and info.value.result.interrupted
    log = read_log(out)
    assert len(log["steps"]) == 9
    assert log["logs"][-1][1:] == (4, "interrupted (Ctrl-C) after gait step 9 of 50")


# Long enough never to finish before the signal on either build; the expectation is for a segment
# the run never reaches, so a verdict on it would be a verdict on steps never run.
LONG = 'name = "long"\nsteps = 400000\n[speed]\nconstant = 0.9\n[expect]\nmax_falls = 0\n' \
       '[[expect.segment]]\nat = 390000\ngait = "tripod"\n'


@pytest.mark.parametrize("native", [False, True], ids=["pythonfmu", "native"])
def test_sigint_to_a_real_run_exits_130_with_a_complete_log_ending_interrupted(build, tmp_path, native):
    """Ctrl-C as a terminal sends it: SIGINT to a `hexgait run` process mid-run.  On the pythonfmu
    FMUs the signal lands inside the controller's Python code (issue 11 point 1: it used to become
    fmi2Fatal, exit 3 and failed expectations)."""
    import signal
    import subprocess
    import sys
    import time

    sc, out = tmp_path / "long.toml", tmp_path / "long.mcap"
    sc.write_text(LONG, encoding="utf-8")
    if native:  # build the native pair first, so that the signal does not land in the compiler
        assert main(["run", "tripod-0.9", "--native", "--build-dir", str(build), "--out", str(tmp_path / "t.mcap"),
                     "--no-progress", "--json"]) == 0
    which = ["--native"] if native else (["--pythonfmu"] if _run_has_option("--pythonfmu") else [])
    cmd = [sys.executable, "-m", "hexgait.cli", "run", str(sc), "--build-dir", str(build), "--out", str(out),
           "--no-progress"] + which
    # A shell's background job ignores SIGINT and the child inherits that; a terminal's does not.
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        # Well into the run: the first chunk of gait steps is on disk (the file grows past its header),
        # not a fixed wait, which a loaded machine can spend before step 1.
        deadline = time.monotonic() + 180
        while not out.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        header = out.stat().st_size if out.exists() else 0
        while proc.poll() is None and time.monotonic() < deadline and out.stat().st_size <= header:
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, (stdout, stderr)
    assert "hexgait run: interrupted after gait step " in stderr and f"the log is complete: {out}" in stderr, stderr
    assert "[FAILED]" not in stdout and "[ok]" not in stdout and "RUN FAILED" not in stdout, stdout
    assert "expectations not judged" in stdout
    log = read_log(out)
    ran = len(log["steps"])
    assert 0 < ran < 400000
    assert log["logs"][-1][1:] == (4, f"interrupted (Ctrl-C) after gait step {ran} of 400000"), log["logs"][-3:]
    assert not any("fmi2DoStep" in m or "KeyboardInterrupt" in m for _t, _l, m in log["logs"])
    tool = log["metadata"]["hexgait"]["controller_generation_tool"]
    assert tool.startswith("PythonFMU") != native, tool  # the build the test is named for


def _run_has_option(option: str) -> bool:
    """Whether `hexgait run` has an option (the choice of build may default to native)."""
    import argparse

    from hexgait.commands import run as command

    p = argparse.ArgumentParser()
    command.add_arguments(p)
    return any(option in a.option_strings for a in p._actions)


def test_ctrl_c_in_process_stops_between_gait_steps(build, tmp_path):
    """The in-process loop takes the same path: the handler sets a flag, the runner stops at the
    next gait boundary (here the signal is raised from inside a gait step)."""
    import signal

    (bank,) = (build / "cache").glob("bank-*.json")

    class SignalAt(InProcessCoSimulation):
        def gait_step(self, v_d, leg_ok):
            self.k = getattr(self, "k", 0) + 1
            if self.k == 30:
                signal.raise_signal(signal.SIGINT)  # the handler runs here, mid-step
            return super().gait_step(v_d, leg_ok)

    sc = loads_scenario(LONG, "long.toml")
    out = tmp_path / "inproc.mcap"
    # The runner's guard takes over from Python's default handler only (another one it leaves
    # alone); a test worker may have been left with another by an earlier test's library (seen
    # once in CI: the run then went on to its end).  Give this test the default handler.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(RunInterrupted) as info:
            run_scenario(sc, SignalAt(load_bank(bank)), out=out)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the previous handler is back
    finally:
        signal.signal(signal.SIGINT, previous)
    assert len(info.value.result.steps) == 30 and info.value.result.checks == []
    assert read_log(out)["logs"][-1][1:] == (4, "interrupted (Ctrl-C) after gait step 30 of 400000")


def test_the_default_build_folder_is_found_from_anywhere(tmp_path):
    """Issue 11 point 3: one build per installation, not ./build of the working folder."""
    from fmu_src.build_dir import PACKAGE_ROOT, default_build_dir

    clone = tmp_path / "clone"
    (clone / "native").mkdir(parents=True)
    (clone / "pyproject.toml").write_text("", encoding="utf-8")
    site = tmp_path / "site-packages"
    site.mkdir()
    cache = tmp_path / "xdg"
    assert default_build_dir({"HEXGAIT_BUILD_DIR": "/x/b"}, clone)[0] == Path("/x/b")
    assert default_build_dir({}, clone)[0] == clone / "build"
    assert default_build_dir({"XDG_CACHE_HOME": str(cache)}, site) == \
        (cache / "hexgait" / "build", "the per-user cache (hexgait is not run from a clone)")
    assert default_build_dir({}, site)[0] == Path.home() / ".cache" / "hexgait" / "build"
    # These tests run from a clone: its build/ is the default.
    assert default_build_dir({})[0] == PACKAGE_ROOT / "build"


def test_a_run_from_another_folder_reuses_the_build(build, tmp_path, monkeypatch, capsys):
    """Through the CLI from a temporary working folder, with the package in a (stand-in) clone
    whose build/ is the module's built folder: nothing is trained or built, nothing lands in the
    working folder, the log goes to the build's runs/."""
    import fmu_src.build_dir as buildpath

    clone = tmp_path / "clone"
    (clone / "native").mkdir(parents=True)
    (clone / "pyproject.toml").write_text("", encoding="utf-8")
    (clone / "build").symlink_to(build, target_is_directory=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    monkeypatch.delenv("HEXGAIT_BUILD_DIR", raising=False)
    monkeypatch.setattr(buildpath, "PACKAGE_ROOT", clone)
    fmu_mtime = (build / "GaitController.fmu").stat().st_mtime_ns
    assert main(["run", "tripod-0.9", "--json", "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert not any(w in captured.err for w in ("building", "training", "bank")), captured.err
    assert json.loads(captured.out)["out"] == str(clone / "build" / "runs" / "tripod-0.9.mcap")
    assert list(elsewhere.iterdir()) == []
    assert (build / "GaitController.fmu").stat().st_mtime_ns == fmu_mtime
    assert (build / "runs" / "tripod-0.9.mcap").is_file()


def test_a_build_that_must_be_made_says_why_in_one_line_before_it_starts(build, tmp_path, monkeypatch, capsys):
    import shutil

    import scenarios.runner as runner

    # FMUs missing, bank cached: one line, then the FMUs are packed (no training).
    shutil.copytree(build / "cache", tmp_path / "a" / "cache")
    assert len(ensure_fmus(tmp_path / "a", progress=False, announce=True)) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"building the FMUs in {tmp_path / 'a'}: {tmp_path / 'a' / 'GaitController.fmu'} is missing; "
                   f"{tmp_path / 'a' / 'HexapodPlant.fmu'} is missing"]
    # FMUs there but no bank for this code: said before the training starts.
    (tmp_path / "b").mkdir()
    shutil.copy2(build / "GaitController.fmu", tmp_path / "b" / "GaitController.fmu")
    shutil.copy2(build / "HexapodPlant.fmu", tmp_path / "b" / "HexapodPlant.fmu")

    class Stop(Exception):
        pass

    def no_training(*_a, **_k):
        raise Stop

    monkeypatch.setattr(runner, "default_bank", no_training)
    with pytest.raises(Stop):
        ensure_fmus(tmp_path / "b", progress=False, announce=True)
    assert capsys.readouterr().err == (f"building the FMUs in {tmp_path / 'b'}: no gait bank for this code in "
                                       f"{tmp_path / 'b' / 'cache'}: training it first\n")


def test_a_run_from_a_temporary_folder_through_the_installed_command(build, tmp_path):
    """The same as a user would type it, with HEXGAIT_BUILD_DIR naming the build."""
    import subprocess
    import sys

    env = dict(os.environ, HEXGAIT_BUILD_DIR=str(build))
    r = subprocess.run([sys.executable, "-m", "hexgait.cli", "run", "tripod-0.9", "--no-progress"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "building" not in r.stderr and "bank" not in r.stderr, r.stderr
    assert f"log: {build / 'runs' / 'tripod-0.9.mcap'}" in r.stdout
    assert list(tmp_path.iterdir()) == []


def test_leg_failure_logs_that_the_robot_stands_still_and_when_it_walks_again(build, tmp_path):
    """Issue 11 point 6: with legs 1 and 3 out at v_d 0.7 (two legs of one side: the bank has no
    network for that, and leg 2 alone cannot hold the left side up) the robot stands braced,
    probing for a repair (a fall every 10 steps); /log says so once, and again when it walks after
    the repair.  (The library's leg-failure, leg 3 alone, walks on since policy rule T7.)  Since
    the ways' total search budget is 1 000 000 model steps (300 000 before; T7 shares T10's), T7's
    ways out of the first traps walk it on longer: it stands from gait step 113 (the bound was 110)."""
    sc = loads_scenario('name = "two-legs-out"\nsteps = 300\n'
                        'faults = [[101, 1, false], [101, 3, false], [201, 1, true], [201, 3, true]]\n'
                        '[speed]\nconstant = 0.7\n', "two-legs-out.toml")
    out = tmp_path / "lf.mcap"
    run_scenario(sc, FmuCoSimulation(build, sc.algorithm, sc.gait_period, sc.step_size), out=out)
    log = read_log(out)
    still = [(t, level, m) for t, level, m in log["logs"] if "stands still" in m]
    again = [(t, level, m) for t, level, m in log["logs"] if m.startswith("walks again")]
    assert len(still) == 1 and still[0][1] == 3 and len(again) == 1 and again[0][1] == 2, log["logs"]
    first, last = map(int, re.search(r"steps (\d+)-(\d+)\)$", again[0][2]).groups())
    assert 101 <= first <= 115 and 201 <= last + 1 <= 210  # while the leg is out, until just after the repair
    assert still[0][2].startswith(f"no furthering in gait steps {first}-{first + 9} (v_d now 0.7)")
    episode = [s for s in log["steps"] if first <= s.step <= last]
    assert all(s.dx == 0.0 for s in episode) and sum(not s.stable for s in episode) >= 5  # the probes' falls
    assert log["steps"][last].dx > 0.0  # gait step last + 1


def test_the_readme_scenario_table_is_what_the_runs_give(build):
    """Issue 11 point 4: the library table of docs/scenarios.md is printed by benchmarks.scenario_table from
    runs of the default build (native where a compiler exists: the same steps bit for bit), so a
    change of the code, the bank or a scenario that moves a figure fails here until the table is
    renewed with `python -m benchmarks.scenario_table --write docs/scenarios.md`."""
    from benchmarks import scenario_table as st
    from fmu_src.native_build import NativeBuildError

    try:
        runs = st.run_library(build, native=True)
    except NativeBuildError:
        runs = st.run_library(build, native=False)
    assert [sc.name for sc, _ in runs] == sorted(p.stem for p in LIBRARY)
    assert all(r.ok for _sc, r in runs)
    readme = (Path(__file__).resolve().parent.parent / "docs" / "scenarios.md").read_text(encoding="utf-8")
    assert st.readme_table(readme) == st.markdown(st.table_rows(runs))


def test_scenario_table_summarises_many_segments_per_gait():
    from benchmarks.scenario_table import segments_text

    rows = [{"v_d": v, "first": 1, "last": 2, "failed": [], "gait": g, "legs_down": d, "bound": 3.0}
            for v, g, d in ((0.1, "wave-like", 5.2), (0.2, "wave-like", 4.5), (0.6, "tripod", 3.0), (0.3, "tetrapod-like", 4.0))]
    assert segments_text(rows) == ("4 constant segments: v_d 0.1-0.2 wave-like, 4.50-5.20; v_d 0.3 tetrapod-like, 4.00; "
                                   "v_d 0.6 tripod, 3.00")
    assert segments_text(rows[:1]) == "1-2: wave-like, 5.20 (bound 3.00)"
