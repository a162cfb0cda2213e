"""Shared helpers of the FMU tests: the builds behind the session fixtures of tests/conftest.py,
small drivers, and copies of an FMU with another bank resource.

The test FMUs are built once per pytest process with a small bank (speeds 0.1, 0.4, 0.9: the
paper's three) so that the suite stays fast; the default bank is what `hexgait build` trains.
The fixtures themselves (``fmus``, ``native``, ``default_build``, ...) live in tests/conftest.py,
so that every module shares one build of each; the caches here keep that true for a module that
still calls these functions directly.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from gait_controller.training.bankbuild import BankConfig, build_bank
from scenarios.master import CONNECTIONS, CONTROLLER, PLANT, FmuInstance

TEST_SPEEDS = (0.1, 0.4, 0.9)
_BUILT: dict[str, Path] = {}


def build_test_fmus(base: Path) -> dict[str, Path]:
    """The pythonfmu FMUs of the test bank, built once per process (a module-level cache, so
    every test module shares one build): ``{"GaitController", "HexapodPlant", "bank"}``."""
    if not _BUILT:
        from fmu_src.packaging import build_fmus

        bank = build_bank(BankConfig(speeds=TEST_SPEEDS), base / "cache", progress=False)
        _BUILT.update(build_fmus(base, bank.path))
        _BUILT["bank"] = bank.path
    return dict(_BUILT)


_NATIVE: dict[str, Path] = {}


def build_test_native(base: Path, bank: Path) -> dict[str, Path]:
    """The native FMUs (every model of fmu_src.native_build.MODELS) of the test bank, built once
    per process: ``{"GaitController", "HexapodPlant", "HexapodWalk"}``."""
    if not _NATIVE:
        from fmu_src.native_build import build_native

        _NATIVE.update(build_native(base, bank))
    return dict(_NATIVE)


_ADAPTIVE: dict[str, Path] = {}


def adaptive_bank_cache(tmp_path_factory) -> Path:
    """The default (adaptive) bank of `hexgait build`, trained once per test process (seconds with
    the C kernels, about a minute without); returns its cache folder.  Copied to BUILD_DIR/cache it makes ensure_fmus(BUILD_DIR)
    a cache hit, so the modules that build the default FMUs share one training."""
    if "cache" not in _ADAPTIVE:
        from scenarios.runner import default_bank

        base = tmp_path_factory.mktemp("adaptive_bank")
        default_bank(base, progress=False)
        _ADAPTIVE["cache"] = base / "cache"
    return _ADAPTIVE["cache"]


def default_build_dir(tmp_path_factory, name: str) -> Path:
    """A fresh build folder whose cache already holds the default bank."""
    import shutil

    d = tmp_path_factory.mktemp(name)
    shutil.copytree(adaptive_bank_cache(tmp_path_factory), d / "cache")
    return d


def with_resource(src: Path, dest: Path, content: bytes | None) -> Path:
    """A copy of a controller FMU (pythonfmu or native) whose gait_bank.json is ``content``
    (None: removed).  The FMUs read that resource when instantiated, so the copy plays (or
    refuses) that bank without a new build; the source FMU is left alone."""
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename.endswith("resources/gait_bank.json"):
                if content is not None:
                    zout.writestr(item, content)
            else:
                zout.writestr(item, zin.read(item))
    return dest


def with_bank(src: Path, dest: Path, bank: dict | Path) -> Path:
    """:func:`with_resource` with a bank: a dict (written as JSON) or a bank file (its bytes)."""
    content = Path(bank).read_bytes() if isinstance(bank, (str, Path)) else json.dumps(bank).encode()
    return with_resource(src, dest, content)


def native_rebuilt_with(src: Path, dest: Path, defines: dict[str, str]) -> Path:
    """A copy of a native controller FMU whose linux64 binary is compiled from the FMU's own
    sources/ with ``-DNAME=value`` for each of ``defines`` (the budgets lookahead.h lets a build
    set); the other platforms' binaries are left out, so the copy cannot pass for the shipped one."""
    import tempfile
    import zipfile

    from fmu_src.native_build import CONTROLLER, LINUX64, compile_command

    lib = f"{CONTROLLER.model}{LINUX64.suffix}"
    with tempfile.TemporaryDirectory(prefix="hexgait_rebuilt_") as tmp:
        with zipfile.ZipFile(src) as z:
            z.extractall(tmp)
        cmd = compile_command(CONTROLLER, lib)
        cmd[1:1] = [f"-D{name}={value}" for name, value in defines.items()]
        proc = subprocess.run(cmd, cwd=Path(tmp) / "sources", capture_output=True, text=True)
        assert proc.returncode == 0, f"$ {' '.join(cmd)}\n{proc.stdout}{proc.stderr}"
        with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                if item.filename.startswith("binaries/"):
                    continue
                zout.writestr(item, zin.read(item))
            zout.write(Path(tmp) / "sources" / lib, f"binaries/{LINUX64.name}/{lib}")
    return dest


class Pair:
    """Controller + plant stepped by hand, Gauss-Seidel with h = T (for state and learning tests)."""

    def __init__(self, fmus: dict[str, Path], controller_parameters=None, v_d: float = 0.9, names=("controller", "plant")):
        self.fmus = fmus
        self.c = FmuInstance(fmus["GaitController"], names[0])
        self.p = FmuInstance(fmus["HexapodPlant"], names[1])
        self.v_d = v_d
        self.n = 0
        self.initialize(controller_parameters or {})

    def initialize(self, controller_parameters) -> None:
        self.c.initialize(controller_parameters, {"v_d": self.v_d})
        self.p.initialize({}, {"v_d": self.v_d})
        self.c_out, self.p_out = self.c.names("output"), self.p.names("output")

    def step(self, count: int = 1) -> list[dict]:
        """count gait steps; per step the controller's decision and everything the plant shows."""
        out = []
        for _ in range(count):
            t = float(self.n)
            leg = self.p.get(self.p_out)
            self.c.set({inp: leg[o] for s, o, d, inp in CONNECTIONS if d == CONTROLLER})
            self.c.do_step(t, 1.0)
            ctl = self.c.get(self.c_out)
            self.p.set({inp: ctl[o] for s, o, d, inp in CONNECTIONS if d == PLANT})
            self.p.do_step(t, 1.0)
            out.append({"controller": ctl, "plant": self.p.get(self.p_out)})
            self.n += 1
        return out

    def replay_from_saved_state(self, count: int, fresh_v_d: float) -> list[dict]:
        """Save both FMU states, walk ``count`` gait steps (A); restore, walk them again (B);
        deserialise the states into a fresh pair (other instance names, no parameters, v_d =
        ``fresh_v_d``: the state must override them) and walk them (C).  Asserts A == B == C, frees
        the saved states and returns A; this pair is left where B ended."""
        cs, ps = self.c.get_state(), self.p.get_state()
        blobs = self.c.serialize_state(cs), self.p.serialize_state(ps)
        n = self.n
        after = self.step(count)
        self.c.set_state(cs)
        self.p.set_state(ps)
        self.n = n
        assert self.step(count) == after
        fresh = Pair(self.fmus, {}, v_d=fresh_v_d, names=("c2", "p2"))
        try:
            fresh.c.set_state(fresh.c.deserialize_state(blobs[0]))
            fresh.p.set_state(fresh.p.deserialize_state(blobs[1]))
            fresh.n = n
            assert fresh.step(count) == after
        finally:
            fresh.close()
        self.c.free_state(cs)
        self.p.free_state(ps)
        return after

    def close(self) -> None:
        self.c.close()
        self.p.close()


# libcosim (a third-party C++ master) runs in a child process: it loads the FMUs with its own FMI
# library, and a crash there must fail one test, not the whole session.
LIBCOSIM_SCRIPT = r"""
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimSlave import CosimLocalSlave
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimLogging import log_output_level, CosimLogLevel

a = json.loads(sys.argv[1])
log_output_level(CosimLogLevel.ERROR)
per_gait, steps, v_d = a["per_gait"], a["gait_steps"], a["v_d"]
period_ns = 1_000_000_000
ex = CosimExecution.from_step_size(period_ns // per_gait)
c = ex.add_local_slave(CosimLocalSlave(fmu_path=a["controller"], instance_name="controller"))
p = ex.add_local_slave(CosimLocalSlave(fmu_path=a["plant"], instance_name="plant"))

def refs(index):
    return {v.name.decode(): (v.reference, v.type) for v in ex.slave_variables(index)}

cv, pv = refs(c), refs(p)
# connect_* return the C status (0 = success), *_initial_value a bool.
codes = []
for i in range(1, 7):
    codes.append(ex.connect_boolean_variables(c, cv[f"p_{i}"][0], p, pv[f"p_{i}"][0]))
    codes.append(ex.connect_real_variables(p, pv[f"leglim_{i}"][0], c, cv[f"leglim_{i}"][0]))
codes.append(ex.connect_boolean_variables(p, pv["stable"][0], c, cv["stable"][0]))
codes.append(ex.connect_real_variables(p, pv["dx"][0], c, cv["dx"][0]))
# DESIGN 4's closed loop: the plant walks at the controller's v_cmd; the handshake both ways.
codes.append(ex.connect_real_variables(c, cv["v_cmd"][0], p, pv["v_d"][0]))
codes.append(ex.connect_real_variables(c, cv["turn_cmd"][0], p, pv["turn"][0]))
# libcosimpy 0.0.6's connect_integer_variables calls a wrapper it names differently: call that one.
connect_int = getattr(ex, "_CosimExecution__connect_int_variables")
codes.append(connect_int(getattr(ex, "_CosimExecution__ptr"), c, cv["decisions"][0], p, pv["decision"][0]))
codes.append(connect_int(getattr(ex, "_CosimExecution__ptr"), p, pv["applied"][0], c, cv["applied"][0]))
ok = all(code == 0 for code in codes)
ok &= ex.real_initial_value(c, cv["v_d"][0], v_d)
assert ok, "libcosim refused a connection or initial value"
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
records = []
for k in range(1, steps + 1):
    if not ex.step(per_gait):
        print(json.dumps({"failed_at_gait_step": k}))
        sys.exit(0)
    stroke = obs.last_boolean_values(c, [cv[f"p_{i}"][0] for i in range(1, 7)])
    leglim = obs.last_real_values(p, [pv[f"leglim_{i}"][0] for i in range(1, 7)])
    x, dx = obs.last_real_values(p, [pv["x"][0], pv["dx"][0]])
    stable = obs.last_boolean_values(p, [pv["stable"][0]])[0]
    records.append([[bool(s) for s in stroke], list(leglim), x, dx, bool(stable)])
print(json.dumps(records))
"""


def run_libcosim(fmus: dict[str, Path], v_d: float, gait_steps: int, per_gait: int = 2) -> list:
    args = {"controller": str(fmus["GaitController"]), "plant": str(fmus["HexapodPlant"]), "v_d": v_d, "gait_steps": gait_steps, "per_gait": per_gait}
    proc = subprocess.run([sys.executable, "-c", LIBCOSIM_SCRIPT, json.dumps(args)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"libcosim run failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


# libcosim reading an SSP itself (CosimExecution.from_ssp_file), in a child process as above.  Inputs
# from outside (controller v_d and turn, plant leg_ok_i) go through an override manipulator, set
# before the gait step they belong to; with a path, the turn is the pursuit's (scenarios/pursuit.py
# imports only the standard library), steered from the pose libcosim's last-value observer shows
# after each gait step.
LIBCOSIM_SSP_SCRIPT = r"""
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimLogging import log_output_level, CosimLogLevel
from libcosimpy._internal import get_last_error_message

a = json.loads(sys.argv[1])
follower = None
if a["path"]:
    sys.path.insert(0, a["root"])
    from scenarios.pursuit import PathFollower
    follower = PathFollower(**a["path"])

log_output_level(CosimLogLevel.ERROR)
# step_ns None: the SSP's own default experiment (osp:FixedStepAlgorithm)
ex = CosimExecution.from_ssp_file(a["ssp"]) if a["step_ns"] is None else CosimExecution.from_ssp_file(a["ssp"], a["step_ns"])
idx = {s.name.decode(): s.index for s in ex.slave_infos()}
c, p = idx["controller"], idx["plant"]
vr = {i: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for i in (c, p)}
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
manip = CosimManipulator.create_override()
ex.add_manipulator(manip)
pose, out, error, last = (0.0, 0.0, 0.0), [], None, {}
for v_d, leg_ok, turn in zip(a["v_d"], a["leg_ok"], a["turn"] or [None] * len(a["v_d"])):
    if follower is not None:
        turn = follower.turn(pose)
    for name, value in (("v_d", v_d), ("turn", turn)):
        if value is not None and last.get(name) != value:
            assert manip.slave_real_values(c, [vr[c][name]], [value])
            last[name] = value
    if last.get("leg_ok") != leg_ok:
        assert manip.slave_boolean_values(p, [vr[p][f"leg_ok_{i}"] for i in range(1, 7)], leg_ok)
        last["leg_ok"] = leg_ok
    if not ex.step(a["per_gait"]):
        error = get_last_error_message()
        break
    stroke = obs.last_boolean_values(c, [vr[c][f"p_{i}"] for i in range(1, 7)])
    x, wx, wy, heading, turn_cmd = obs.last_real_values(p, [vr[p][n] for n in ("x", "world_x", "world_y", "heading", "turn")])
    pose = (wx, wy, heading)
    out.append({"p": [bool(s) for s in stroke], "x": x, "pose": list(pose), "turn": turn, "turn_cmd": turn_cmd})
    if follower is not None and follower.reached(pose):
        break
print(json.dumps({"steps": out, "error": error}))
"""


def run_libcosim_ssp(ssp: Path, scenario, step_ns: int | None, per_gait: int, steer: bool = False) -> dict:
    """libcosim runs ``scenario`` (a scenarios.scenario.Scenario) from the SSP at ``step_ns`` (None:
    the SSP's own step size), ``per_gait`` communication steps a gait step.  ``steer``: also set the
    controller's turn, the [turn] profile's or the [path] pursuit's (which stops the run at the goal).
    Returns ``{"steps": [{"p", "x", "pose", "turn", "turn_cmd"} a gait step], "error"}``."""
    path = scenario.path if steer else None
    args = {"root": str(Path(__file__).resolve().parents[1]), "ssp": str(ssp), "step_ns": step_ns, "per_gait": per_gait,
            "path": None if path is None else {"waypoints": [list(w) for w in path.waypoints], "lookahead": path.lookahead,
                                               "closed": path.closed, "tolerance": path.tolerance},
            "v_d": [v for v, _ in scenario.profile()], "leg_ok": [list(ok) for _, ok in scenario.profile()],
            "turn": [scenario.turn_at(k) for k in range(1, scenario.steps + 1)] if steer else None}
    proc = subprocess.run([sys.executable, "-c", LIBCOSIM_SSP_SCRIPT, json.dumps(args)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"libcosim failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def state_roundtrip_after_leg_failure(paths: dict[str, Path], v_d: float = 0.33, leg: int = 1, after: int = 4) -> list[dict]:
    """Walk 100 gait steps, fail `leg`, walk `after` (a fall must follow), save the pair's FMU states, walk 60;
    then restore and walk 60 again, and deserialise into a fresh pair and walk 60: both must equal
    the first 60.  Returns those 60 steps (the policy's memory is what such a state must carry)."""
    pair = Pair(paths, {}, v_d=v_d)
    try:
        pair.step(100)
        pair.p.set({f"leg_ok_{leg}": False})
        recovery = pair.step(after)
        assert any(not s["plant"]["stable"] for s in recovery), "the failure should have caused a fall by now"
        return pair.replay_from_saved_state(60, v_d)
    finally:
        pair.close()
