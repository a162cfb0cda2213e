"""Running a scenario: co-simulation loop, observers (MCAP log, progress bar), expectations.

``hexgait run`` calls :func:`run_scenario` with an :class:`FmuCoSimulation`, which drives the two
FMUs through the fmpy master of :mod:`scenarios.master`; the runner itself holds no model logic.
Per gait step it sets the scenario's inputs (v_d and turn for the controller, leg_ok_1..6 for the
plant; the plant's v_d and turn are the controller's v_cmd and turn_cmd), advances the
co-simulation by one gait period and hands the outputs to the observers.  A ``[path]`` scenario's
turn is set before every gait step from the plant's pose after the last one, by the pure-pursuit
law of :mod:`scenarios.pursuit`, and the run ends when the path's end is reached.

:class:`InProcessCoSimulation` is the same loop with the Python plant and a network bank in
process (no FMUs): the reference the benchmark compares the FMUs against, and the stand-in
that lets the logger and the review be tested fast.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Callable
from typing import Protocol

from .scenario import Scenario, Segment
from .steps import NUM_LEGS, GaitStep, RunObserver, RunStart, make_step, time_ns


class RunError(RuntimeError):
    """The co-simulation failed mid-run; the log (if any) is finished and says what failed."""

    def __init__(self, message: str, result: "RunResult"):
        super().__init__(message)
        self.result = result


class SetupError(RuntimeError):
    """The FMUs could not be built or loaded, before any simulation started."""


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped the run between two gait steps; the log (if any) is finished and complete."""

    def __init__(self, message: str, result: "RunResult"):
        super().__init__(message)
        self.result = result


class _InterruptGuard:
    """Ctrl-C (SIGINT) during a run only sets a flag; the runner stops at the next gait boundary.

    Python runs a signal handler in the main thread wherever that thread is, and during a
    co-simulation it is mostly inside the pythonfmu controller's Python code, called from the
    FMU's C layer: a KeyboardInterrupt raised there becomes fmi2Fatal ("Fatal py exception"),
    so the run looked failed instead of interrupted.  With this guard the handler only notes the
    request and :meth:`check` raises between doSteps, where no FMU code is running.  A second
    Ctrl-C raises at once (for an FMU that hangs); the failure it may cause still counts as an
    interruption.  Installed only in the main thread and only over Python's default handler
    (an embedding application's own handler, or an ignored SIGINT, is left alone); the previous
    handler is restored on exit.
    """

    def __init__(self) -> None:
        self.requested = False
        self._previous = None

    def __enter__(self) -> "_InterruptGuard":
        import signal
        import threading

        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._previous = signal.signal(signal.SIGINT, self._handler)
        return self

    def _handler(self, _signum, _frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def check(self) -> None:
        if self.requested:
            raise KeyboardInterrupt

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            import signal

            signal.signal(signal.SIGINT, self._previous)
            self._previous = None


@dataclass(frozen=True)
class StepOutputs:
    """What the co-simulation shows after one gait step (names as in DESIGN section 4)."""

    p: tuple[bool, ...]  # controller outputs p_1..p_6: the configuration applied in this step
    leglim: tuple[float, ...]  # plant outputs leglim_1..6 (normalised)
    x: float
    dx: float
    stable: bool
    falls: int
    rule_count: int
    legs_down: int | None = None  # the plant's stance count, if it has that output
    v_cmd: float | None = None  # the speed the plant walked at (controller v_cmd)
    decided_by: int | None = None  # who decided (controller decided_by)
    applied: int | None = None  # the decision number the plant carried out (plant applied)
    pose: tuple[float, float, float] | None = None  # plant world_x, world_y, heading, if it has them
    turn_cmd: float | None = None  # the turn the plant walked (controller turn_cmd)


class StepInputs(tuple):
    """The external inputs of one gait step: the pair ``(v_d, leg_ok)`` (the controller's v_d, the
    plant's leg_ok_1..6) with the controller's turn as the attribute ``turn``.

    A pair, so that a co-simulation written before turning (``v_d, leg_ok = inputs(k)``) runs
    unchanged; :func:`step_turn` reads the turn of any such value (0 from a plain pair).
    """

    turn: float

    def __new__(cls, v_d: float, leg_ok: tuple[bool, ...], turn: float = 0.0) -> "StepInputs":
        self = super().__new__(cls, (v_d, leg_ok))
        self.turn = turn
        return self

    @property
    def v_d(self) -> float:
        return self[0]

    @property
    def leg_ok(self) -> tuple[bool, ...]:
        return self[1]


def step_turn(inputs) -> float:
    """The turn of a gait step's inputs (:class:`StepInputs`; 0 for a plain (v_d, leg_ok) pair)."""
    return float(getattr(inputs, "turn", 0.0))


class CoSimulation(Protocol):
    """The interface the runner drives.

    The co-simulation owns the stepping loop (the fmpy master has its own): :meth:`run` calls
    ``on_start(leglim, x)`` once initialised, then ``on_step(outputs)`` after every gait step; it
    asks ``inputs(k)`` for the external inputs of gait step k (1-based), a :class:`StepInputs`,
    only after gait step k - 1 has been handed to ``on_step`` (a path's turn depends on the pose).
    When ``on_step`` returns True the run ends after that step (a path's end is reached).
    Exceptions raised by the callbacks (and Ctrl-C) propagate out of :meth:`run`, after the
    co-simulation has freed its FMUs.
    """

    metadata: dict[str, str]

    def run(self, steps: int, inputs: Callable[[int], StepInputs],
            on_start: Callable[[tuple[float, ...], float], None], on_step: Callable[[StepOutputs], bool | None]) -> None:
        """Run ``steps`` gait steps (fewer when ``on_step`` asks to stop)."""


# -- in-process stand-in ---------------------------------------------------------------------------

def plant_model(policy: str):
    """The controller's model of the plant for the ``lookahead`` policy (None for the others)."""
    if policy != "lookahead":
        return None
    from gait_controller.policy.lookahead import KinematicModel
    from plant_models.hexapod import transition

    return KinematicModel(transition)


class InProcessCoSimulation:
    """Plant and controller as Python objects: the FMUs' behaviour, without FMI.

    The controller's bank policy (:mod:`gait_controller.policy.gait_policy`, the very code the controller FMU
    runs) picks the network per step: ``policy`` names it, by default the one the bank file names
    (``networks.policy`` of a loaded :class:`gait_controller.core.bank.Bank`, else "nearest").  Like
    the FMU, the policy sees only v_d, leglim and the last step's stable/dx (never leg_ok).
    With ``learning`` it learns from scratch (two random rules) like ``hexgait train``, crediting
    each step's Eq. 13 reward to the decision that produced it.
    """

    def __init__(self, networks: list | None = None, learning: bool = False, seed: int = 0, policy: str | None = None):
        from gait_controller.core.learner import PAPER, GaitLearner
        from gait_controller.core.rng import SeededRandom

        from gait_controller.policy.gait_policy import GaitPolicy

        self.networks = sorted(networks or [], key=lambda r: r.v_d)
        if not learning and not self.networks:
            raise ValueError("InProcessCoSimulation needs networks unless learning is on")
        name = policy or getattr(networks, "policy", "nearest")
        limits = getattr(networks, "turn_limits", ())  # the bank's table for a failed leg's turns (policy T2)
        self.policy = GaitPolicy(self.networks, name, plant_model(name), limits) if self.networks else None
        self.learner = GaitLearner(PAPER, SeededRandom(seed)) if learning else None
        self.metadata = {"cosimulation": "in-process (no FMUs)"}
        self.plant = None
        self._last = (True, 0.0)
        self._decisions = 0  # the controller's decisions output: the plant's applied after each step

    def run(self, steps, inputs, on_start, on_step) -> None:
        from plant_models import HexapodPlant

        self.plant = HexapodPlant()
        self._last = (True, 0.0)  # the controller FMU's stable/dx start values
        self._decisions = 0
        if self.policy is not None:
            self.policy.reset()
        on_start(self.plant.leglim, self.plant.x)
        for k in range(1, steps + 1):
            got = inputs(k)
            (v_d, leg_ok), turn = got, step_turn(got)
            if on_step(self.gait_step(v_d, leg_ok, turn) if turn else self.gait_step(v_d, leg_ok)):
                break

    def gait_step(self, v_d: float, leg_ok: tuple[bool, ...], turn: float = 0.0) -> StepOutputs:
        from gait_controller.policy.gait_policy import DECIDED_BY
        from gait_controller.core.reward import reward

        plant = self.plant
        plant.leg_ok = list(leg_ok)
        x = plant.leglim
        if self.learner is not None and v_d > 0.0:
            p = self.learner.decide(x)
            rules = self.learner.network.rule_count
        elif self.learner is not None:  # v_d = 0 while learning: stand still, no decision to credit
            p = (True,) * NUM_LEGS
            rules = self.learner.network.rule_count
        else:  # the bank's policy also stands still at v_d = 0
            d = self.policy.decide(v_d, x, *self._last, turn=turn)
            p, rules, v_cmd, source = d.stance, d.rule_count, d.v_cmd, d.source
        turn_cmd = d.turn_cmd if self.learner is None else turn
        if self.learner is not None:
            v_cmd, source = v_d, "network" if v_d > 0.0 else "stand"
        # The plant's v_d and turn are the controller's v_cmd and turn_cmd (DESIGN 4 wiring).
        res = plant.step(p, v_cmd, turn_cmd) if turn_cmd else plant.step(p, v_cmd)
        self._last = (res.stable, res.dx)
        if self.learner is not None and self.learner.has_pending_decision:
            self.learner.reinforce(reward(res.stable, res.dx, v_d, p))
        # legs_down as the plant FMU reports it: legs in power stroke after the step (after a fall,
        # the configuration the robot stayed in).
        self._decisions += 1
        return StepOutputs(tuple(p), plant.leglim, plant.x, res.dx, res.stable, plant.falls, rules, sum(plant.stance),
                           v_cmd, DECIDED_BY[source], self._decisions, getattr(plant, "pose", None), turn_cmd)


# -- the FMUs through the fmpy master ----------------------------------------------------------------

CONTROLLER_FMU = "GaitController.fmu"
PLANT_FMU = "HexapodPlant.fmu"


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def fmu_metadata(controller: Path, plant: Path) -> dict[str, str]:
    """GUIDs, sha256 and generation tools of both FMUs, plus the versions of the host side."""
    from importlib.metadata import PackageNotFoundError, version

    from fmpy import read_model_description

    meta: dict[str, str] = {"cosimulation": "fmpy master (scenarios.master)"}
    for key, path in (("controller", controller), ("plant", plant)):
        md = read_model_description(str(path))
        meta[f"{key}_fmu"] = path.name
        meta[f"{key}_guid"] = md.guid
        meta[f"{key}_sha256"] = _sha256(path)
        meta[f"{key}_generation_tool"] = md.generationTool or ""
        meta[f"{key}_fmi_version"] = md.fmiVersion
    for dist in ("hexgait", "fmpy", "mcap", "pythonfmu"):
        try:
            meta[f"{dist}_version"] = version(dist)
        except PackageNotFoundError:
            meta[f"{dist}_version"] = "not installed"
    meta["python_version"] = sys.version.split()[0]
    return meta


def steps_per_gait(gait_period: float, step_size: float) -> int:
    """T / h as the integer it must be (DESIGN 5), or ValueError naming the step size.

    The co-simulations below step at h = T / n; a step size they would have to round (T / h not
    an integer, h > T, h <= 0) is refused rather than silently replaced by another one.  Decimal
    step sizes such as 0.1 are allowed the scenario loader's rounding tolerance.
    """
    from .scenario import _RATIO_TOLERANCE

    if not (math.isfinite(step_size) and step_size > 0.0):
        raise ValueError(f"step_size must be a positive number of seconds, got {step_size!r}")
    ratio = gait_period / step_size
    if step_size > gait_period * (1 + _RATIO_TOLERANCE):
        raise ValueError(f"step_size must not exceed gait_period {gait_period:g} s (h = T/n: docs/fmus.md, Behaviour), got {step_size!r}")
    if abs(ratio - round(ratio)) > _RATIO_TOLERANCE * max(1.0, ratio):
        raise ValueError(f"gait_period / step_size must be an integer (h = T/n: docs/fmus.md, Behaviour), got {gait_period:g} / {step_size!r} = {ratio:g}")
    return round(ratio)


class FmuCoSimulation:
    """GaitController.fmu + HexapodPlant.fmu through :class:`scenarios.master.CoupledSimulation`.

    The master does the stepping (Gauss-Seidel or Jacobi, h = T / steps_per_gait, DESIGN 5); this
    adapter only feeds it the scenario's inputs at gait boundaries (v_d to the controller, leg_ok_i
    to the plant; every other input is coupled, ``scenarios.master.CONNECTIONS``), passes the controller's ``learning``/``seed`` parameters, and turns the master's
    per-gait-step records into :class:`StepOutputs`.  FMU log lines at warning level or worse are
    handed to ``on_fmu_log(level, text)``.
    """

    def __init__(self, build_dir: str | Path, algorithm: str = "gauss-seidel", gait_period: float = 1.0,
                 step_size: float | None = None, learning: bool = False, seed: int = 0,
                 on_fmu_log: Callable[[str, str], None] | None = None,
                 parameters: dict[str, dict] | None = None):
        self.controller = Path(build_dir) / CONTROLLER_FMU
        self.plant = Path(build_dir) / PLANT_FMU
        for p in (self.controller, self.plant):
            if not p.is_file():
                raise FileNotFoundError(f"FMU not found: {p} (build it with `hexgait build --out {build_dir}`)")
        self.algorithm = algorithm
        self.gait_period = gait_period
        h = step_size if step_size is not None else (gait_period / 2 if algorithm == "jacobi" else gait_period)
        self.steps_per_gait = steps_per_gait(gait_period, h)
        self.learning = learning
        self.seed = seed
        self.on_fmu_log = on_fmu_log
        # More parameters by instance ("controller"/"plant"), e.g. an SSP's parameter set.
        self.parameters = parameters or {}
        self.metadata = fmu_metadata(self.controller, self.plant)

    def run(self, steps, inputs, on_start, on_step) -> None:
        from .master import CoupledSimulation, Observer

        spg = self.steps_per_gait
        adapter = self
        last: dict[str, object] = {}

        class Forward(Observer):
            def simulation_initialized(self, sim, t_ns, values):
                on_start(tuple(values[f"plant.leglim_{i}"] for i in range(1, NUM_LEGS + 1)), values["plant.x"])

            def gait_step_complete(self, sim, rec):
                if on_step(StepOutputs(tuple(rec.p), tuple(rec.leglim), rec.x, rec.dx, rec.stable, rec.falls,
                                       rec.rule_count, rec.legs_down, rec.v_cmd, rec.decided_by, rec.applied, rec.pose,
                                       rec.turn_cmd)):
                    sim.request_stop()

            def log_message(self, sim, line):
                if adapter.on_fmu_log is not None and line.status >= 1:  # warning and worse
                    level = "warning" if line.status == 1 else "error"
                    adapter.on_fmu_log(level, f"{line.instance} FMU: {line.message}")

        def fmi_inputs(n: int, _t_ns: int) -> dict:
            # Inputs change only at gait boundaries; send only what changed (fewer FMI calls).
            if n % spg:
                return {}
            got = inputs(n // spg + 1) if n // spg < steps else inputs(steps)
            (v_d, leg_ok), turn = got, step_turn(got)
            want = {"v_d": v_d, "turn": turn, **{f"leg_ok_{i + 1}": ok for i, ok in enumerate(leg_ok)}}
            changed = {k: v for k, v in want.items() if last.get(k) != v}
            last.update(want)
            return changed

        sim = CoupledSimulation(
            self.controller, self.plant, algorithm=self.algorithm, steps_per_gait=spg, gait_period=self.gait_period,
            controller_parameters={**self.parameters.get("controller", {}), "learning": self.learning, "seed": self.seed},
            plant_parameters=dict(self.parameters.get("plant", {})), observers=[Forward()],
        )
        sim.run(steps, inputs=fmi_inputs)


SYSTEM_FMU = "HexapodWalk.fmu"
_SYSTEM_OUTPUTS = ([f"p_{i}" for i in range(1, NUM_LEGS + 1)] + [f"leglim_{i}" for i in range(1, NUM_LEGS + 1)]
                   + ["x", "dx", "stable", "falls", "rule_count", "legs_down", "v_cmd", "decided_by", "applied",
                      "turn_cmd", "world_x", "world_y", "heading"])


class SystemFmuCoSimulation:
    """``HexapodWalk.fmu`` (controller and plant coupled inside one native FMU, ``hexgait build
    --native``) driven through fmpy: its inputs v_d, turn and leg_ok_i set at every gait boundary,
    h = T / steps_per_gait (any, the coupling inside is the pair's Gauss-Seidel order), the same
    outputs as the pair's at every gait boundary.
    """

    def __init__(self, fmu: str | Path, gait_period: float = 1.0, step_size: float | None = None,
                 learning: bool = False, seed: int = 0, on_fmu_log: Callable[[str, str], None] | None = None):
        from fmpy import read_model_description

        self.path = Path(fmu)
        if self.path.is_dir():
            self.path = self.path / SYSTEM_FMU
        if not self.path.is_file():
            raise FileNotFoundError(f"FMU not found: {self.path} (build it with `hexgait build --native`)")
        self.gait_period = gait_period
        h = step_size if step_size is not None else gait_period
        self.steps_per_gait = steps_per_gait(gait_period, h)
        self.learning, self.seed, self.on_fmu_log = learning, seed, on_fmu_log
        md = read_model_description(str(self.path))
        self.metadata = {"cosimulation": f"fmpy, one FMU ({self.path.name})", "system_fmu": self.path.name,
                         "system_guid": md.guid, "system_sha256": _sha256(self.path),
                         "system_generation_tool": md.generationTool or "", "system_fmi_version": md.fmiVersion}

    def run(self, steps, inputs, on_start, on_step) -> None:
        from .master import FmuInstance

        adapter = self

        def on_log(line) -> None:
            if adapter.on_fmu_log is not None and line.status >= 1:
                adapter.on_fmu_log("warning" if line.status == 1 else "error", f"{line.instance} FMU: {line.message}")

        def external(k: int) -> dict:
            got = inputs(k)
            (v_d, leg_ok), turn = got, step_turn(got)
            return {"v_d": v_d, "turn": turn, **{f"leg_ok_{i + 1}": ok for i, ok in enumerate(leg_ok)}}

        spg, period = self.steps_per_gait, self.gait_period
        h = period / spg
        walk = FmuInstance(self.path, "walk", on_log)
        try:
            last = external(1)
            walk.initialize({"gait_period": period, "learning": self.learning, "seed": self.seed}, last)
            start = walk.get([f"leglim_{i}" for i in range(1, NUM_LEGS + 1)] + ["x"])
            on_start(tuple(start[f"leglim_{i}"] for i in range(1, NUM_LEGS + 1)), start["x"])
            io = walk.prepare(_SYSTEM_OUTPUTS)
            for k in range(steps):
                if k:
                    want = external(k + 1)
                    changed = {n: v for n, v in want.items() if last.get(n) != v}
                    if changed:
                        walk.set(changed, k * period)
                    last = want
                for j in range(spg):
                    walk.do_step((k * spg + j) * h, h)
                o = dict(zip(io.names, io.get()))
                if on_step(StepOutputs(
                        tuple(bool(o[f"p_{i}"]) for i in range(1, NUM_LEGS + 1)),
                        tuple(o[f"leglim_{i}"] for i in range(1, NUM_LEGS + 1)), o["x"], o["dx"], bool(o["stable"]),
                        o["falls"], o["rule_count"], o["legs_down"], o["v_cmd"], o["decided_by"], o["applied"],
                        (o["world_x"], o["world_y"], o["heading"]), o["turn_cmd"])):
                    break
        finally:
            walk.close()


def fmus_stale(build_dir: str | Path, bank_path: Path | None = None) -> list[str]:
    """Why the FMUs in build_dir need building (empty list: they are up to date).

    An FMU is stale when it is missing or older than a source file packed into it (its slave
    script, runtime modules, fmu_support) or than the bank it carries.
    """
    from fmu_src.packaging import HERE, RECIPES, ROOT

    reasons = []
    for r in RECIPES:
        fmu = Path(build_dir) / f"{r.model}.fmu"
        if not fmu.is_file():
            reasons.append(f"{fmu} is missing")
            continue
        sources = [HERE / r.script, HERE / "fmu_support.py"] + [ROOT / m for m in r.modules]
        if r.needs_bank and bank_path is not None:
            sources.append(bank_path)
        newer = [str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p)
                 for p in sources if p.stat().st_mtime > fmu.stat().st_mtime]
        if newer:
            reasons.append(f"{fmu.name} is older than {', '.join(newer)}")
    return reasons


def default_bank(build_dir: str | Path, progress: bool = True):
    """The bank ``hexgait build --out BUILD_DIR`` packs by default (the adaptive bank of
    :mod:`gait_controller.training.bankbuild_adapt`), trained or read from ``BUILD_DIR/cache``."""
    from gait_controller.training.bankbuild_adapt import build_adaptive_bank

    return build_adaptive_bank(None, Path(build_dir) / "cache", progress=progress)


def ensure_fmus(build_dir: str | Path, progress: bool = True, announce: bool = False) -> list[str]:
    """Build both FMUs (training the bank first, or reusing its cache) if missing or stale.

    Uses the same functions as ``hexgait build --out BUILD_DIR`` with its defaults
    (:func:`default_bank`).  Returns the reasons it built (empty: nothing to do).
    """
    from fmu_src.packaging import build_fmus

    from gait_controller.training.bankbuild_adapt import AdaptConfig

    build_dir = Path(build_dir)
    reasons = fmus_stale(build_dir)
    bank = None
    # The cache entry default_bank reads (bankbuild_adapt names it by the config's key, which also
    # changes when learner or plant code is edited): missing means the bank is trained first.
    cached = build_dir / "cache" / f"bank-{AdaptConfig().key()}.json"
    if not cached.is_file():
        reasons.append(f"no gait bank for this code in {build_dir / 'cache'}: training it first")
    if not reasons:
        bank = default_bank(build_dir, progress)
        reasons = fmus_stale(build_dir, bank.path)
        if not reasons:
            return []
    if announce:
        print(f"building the FMUs in {build_dir}: {'; '.join(reasons)}", file=sys.stderr, flush=True)
    if bank is None:
        bank = default_bank(build_dir, progress)
    build_fmus(build_dir, bank.path)
    return reasons


def choose_build(native: bool | None) -> tuple[bool, str]:
    """Which FMUs ``hexgait run`` drives: ``(native, one line saying which and why)``.

    ``native`` True (``--native``) or False (``--pythonfmu``) is the user's choice; None (the
    default) takes the native C FMUs where a C compiler is found (``$CC``, else ``cc``), since
    they play the same bank to the bit and the lookahead policy's search is far faster in C, and
    the pythonfmu ones otherwise.
    """
    import os
    import shutil

    if native is not None:
        return native, f"FMUs: {'native C' if native else 'pythonfmu'} (as asked)"
    cc = os.environ.get("CC") or "cc"
    if shutil.which(cc) is not None:
        return True, f"FMUs: native C (built with {cc}; --pythonfmu for the pythonfmu ones)"
    return False, f"FMUs: pythonfmu (no C compiler {cc!r} on PATH for the faster native ones)"


def run_with_fmus(scenario: Scenario, out: str | Path | None, build_dir: str | Path = "build",
                  progress: bool = True, announce: bool = True, native: bool = False) -> RunResult:
    """``hexgait run``: build the FMUs if needed, run the scenario through the fmpy master, log it.

    ``native=True`` (``hexgait run --native``) runs the Python-free C FMUs of ``BUILD_DIR/native``
    instead, built from the same bank if missing or stale (fmu_src/native_build.py).
    """
    from fmu_src.packaging import PackagingError
    from gait_controller.training.bankbuild import BankBuildError

    try:
        ensure_fmus(build_dir, progress=progress, announce=announce)
    except (PackagingError, BankBuildError, OSError) as e:
        raise SetupError(f"cannot build the FMUs in {build_dir}: {e}") from e
    if native:
        from fmu_src.native_build import NativeBuildError, ensure_native

        build_dir = Path(build_dir) / "native"
        try:
            # The same bank as the pythonfmu FMUs just built, so both builds play the same networks.
            ensure_native(build_dir, default_bank(build_dir.parent, progress).path)
        except (NativeBuildError, BankBuildError, OSError) as e:
            raise SetupError(f"cannot build the native FMUs in {build_dir}: {e} (--pythonfmu runs the pythonfmu ones)") from e
    try:
        cosim = FmuCoSimulation(build_dir, scenario.algorithm, scenario.gait_period, scenario.step_size,
                                scenario.learning, scenario.seed)
    except Exception as e:  # a damaged FMU file: fmpy raises zip, XML or OS errors
        raise SetupError(f"cannot read the FMUs in {build_dir} ({type(e).__name__}: {e}); "
                         f"delete them and run again to rebuild") from e
    return run_scenario(scenario, cosim, out=out, progress=progress)


def run_with_system(scenario: Scenario, out: str | Path | None, build_dir: str | Path = "build",
                    progress: bool = True, announce: bool = True) -> RunResult:
    """``hexgait run --system``: the scenario on ``BUILD_DIR/native/HexapodWalk.fmu`` (one FMU,
    controller and plant coupled inside it), built with the native pair if missing or stale."""
    from fmu_src.packaging import PackagingError
    from gait_controller.training.bankbuild import BankBuildError
    from fmu_src.native_build import NativeBuildError, ensure_native

    try:
        ensure_fmus(build_dir, progress=progress, announce=announce)
        native_dir = Path(build_dir) / "native"
        ensure_native(native_dir, default_bank(build_dir, progress).path)
    except (PackagingError, BankBuildError, NativeBuildError, OSError) as e:
        raise SetupError(f"cannot build HexapodWalk.fmu in {Path(build_dir) / 'native'}: {e}") from e
    try:
        cosim = SystemFmuCoSimulation(native_dir, scenario.gait_period, scenario.step_size, scenario.learning, scenario.seed)
    except Exception as e:  # a damaged FMU file
        raise SetupError(f"cannot read {native_dir / SYSTEM_FMU} ({type(e).__name__}: {e}); "
                         f"delete it and run again to rebuild") from e
    return run_scenario(scenario, cosim, out=out, progress=progress)


def run_with_ssp(scenario: Scenario, out: str | Path | None, ssp: str | Path, progress: bool = True) -> RunResult:
    """``hexgait run --ssp FILE``: the scenario on the two FMUs of an SSP package, with its
    parameter set (fmu_src/ssp.py).

    The package must be wired as HexapodWalk.ssp is (:func:`fmu_src.ssp.check_ssp`).  Its bound
    parameters (geometry, gait_period) go to the FMUs; its inputs' start values (v_d, turn) are
    the scenario's to drive, and the scenario's master (algorithm, step size) steps the pair.
    """
    import tempfile
    import zipfile

    from fmu_src.ssp import SspError, check_ssp, fmu_variables, read_ssp

    ssp = Path(ssp)
    try:
        problems = check_ssp(ssp)
        system = read_ssp(ssp)
    except (OSError, zipfile.BadZipFile, SspError) as e:
        raise SetupError(f"cannot read the SSP {ssp}: {e}") from e
    except Exception as e:  # XML the parsers reject
        raise SetupError(f"cannot read the SSP {ssp} ({type(e).__name__}: {e})") from e
    if problems:
        raise SetupError(f"{ssp} is not a HexapodWalk package:\n  " + "\n  ".join(problems))
    with tempfile.TemporaryDirectory(prefix="hexgait_ssp_") as tmp:
        parameters: dict[str, dict] = {}
        with zipfile.ZipFile(ssp) as z:
            for component, fmu_name in (("controller", CONTROLLER_FMU), ("plant", PLANT_FMU)):
                dest = Path(tmp) / fmu_name
                dest.write_bytes(z.read(system.sources[component]))
                causality = {v.name: v.causality for v in fmu_variables(dest).values()}
                parameters[component] = {k: v for k, v in system.parameters[component].items()
                                         if causality.get(k) == "parameter"}
        periods = {c: p["gait_period"] for c, p in parameters.items() if "gait_period" in p}
        for component, period in periods.items():
            if period != scenario.gait_period:
                raise SetupError(f"{ssp} sets {component}.gait_period = {period!r}; the scenario "
                                 f"{scenario.name!r} has gait_period = {scenario.gait_period!r}")
        try:
            cosim = FmuCoSimulation(tmp, scenario.algorithm, scenario.gait_period, scenario.step_size,
                                    scenario.learning, scenario.seed, parameters=parameters)
        except Exception as e:  # a damaged FMU inside the package
            raise SetupError(f"cannot read the FMUs in {ssp} ({type(e).__name__}: {e})") from e
        cosim.metadata = {**cosim.metadata, "ssp": ssp.name, "ssp_sha256": _sha256(ssp)}
        return run_scenario(scenario, cosim, out=out, progress=progress)


# -- the run -------------------------------------------------------------------------------------

@dataclass
class Check:
    """One expectation and whether it held."""

    name: str
    ok: bool
    detail: str

    def to_dict(self) -> dict:
        return {"name": self.name, "ok": self.ok, "detail": self.detail}


@dataclass
class RunResult:
    scenario: Scenario
    steps: list[GaitStep] = field(default_factory=list)
    checks: list[Check] = field(default_factory=list)
    out: Path | None = None
    error: str | None = None
    seconds: float = 0.0
    interrupted: bool = False  # Ctrl-C stopped it (error says after which gait step)
    reached: bool | None = None  # a [path] scenario: the path's end was reached (None: no path)

    @property
    def completed(self) -> bool:
        return self.error is None and (len(self.steps) == self.scenario.steps or bool(self.reached))

    @property
    def ok(self) -> bool:
        return self.completed and all(c.ok for c in self.checks)

    @property
    def failed_checks(self) -> list[Check]:
        return [c for c in self.checks if not c.ok]

    def summary(self) -> dict:
        st = self.steps
        falls = sum(1 for s in st if not s.stable)
        out = {
            "scenario": self.scenario.name,
            "steps": len(st),
            "falls": falls,
            "x": st[-1].x if st else 0.0,
            "mean_dx": sum(s.dx for s in st) / len(st) if st else 0.0,
            "rules": st[-1].rule_count if st else 0,
        }
        if st:
            pose = st[-1].pose
            out.update(world_x=pose[0], world_y=pose[1], heading=pose[2], from_start=math.hypot(pose[0], pose[1]))
        if self.scenario.path is not None:
            out["path_reached"] = bool(self.reached)
            errors = path_errors(self.scenario, st)
            if errors:
                out["max_path_error"] = max(errors)
        return out


class _Progress:
    """tqdm progress bar on stderr as an observer."""

    def __init__(self, total: int, name: str, enabled: bool):
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=name, unit="step", file=sys.stderr, disable=not enabled,
                        dynamic_ncols=True, leave=False)

    def simulation_initialized(self, start: RunStart) -> None:
        pass

    def step_complete(self, step: GaitStep) -> None:
        self.bar.update(1)
        if step.step % 50 == 0:
            self.bar.set_postfix(falls=step.falls, x=f"{step.x:.0f}", refresh=False)

    def simulation_failed(self, t_ns: int, message: str) -> None:
        pass

    def simulation_finished(self, t_ns: int, summary: dict) -> None:
        pass

    def close(self) -> None:
        self.bar.close()


def run_scenario(
    scenario: Scenario,
    cosim: CoSimulation,
    out: str | Path | None = None,
    progress: bool = False,
    observers: tuple = (),
    log_scene: bool | None = None,
) -> RunResult:
    """Run ``scenario`` on ``cosim``, logging to the MCAP file ``out`` (None: no log).

    Returns the result with its expectations evaluated.  A failure of the co-simulation raises
    :class:`RunError` (carrying the partial result) after the log has been finished with an error
    line.  Ctrl-C stops the run at the next gait boundary (see :class:`_InterruptGuard`) and raises
    :class:`RunInterrupted` (a KeyboardInterrupt carrying the partial result, no expectations
    judged) after the log has been finished with "interrupted ..." as its last ``/log`` line.
    """
    from .mcaplog import McapLogger

    result = RunResult(scenario, out=Path(out) if out else None)
    obs: list = list(observers)
    logger = None
    bar = _Progress(scenario.steps, scenario.name, progress)
    obs.append(bar)
    t_ns = 0
    n = 0
    started = False
    wall_start = time.perf_counter()
    guard = _InterruptGuard().__enter__()
    try:
        if out is not None:
            logger = McapLogger(out, scene=scenario.log_scene if log_scene is None else log_scene)
            obs.insert(0, logger)
        profile = scenario.profile()
        meta = dict(cosim.metadata)
        if hasattr(cosim, "on_fmu_log"):
            # FMU log lines (warnings, errors) go to the observers at the current simulation time.
            def on_fmu_log(level: str, text: str) -> None:
                for o in obs:
                    if hasattr(o, "message"):
                        o.message(t_ns, level, text)

            cosim.on_fmu_log = on_fmu_log

        follower = path_follower(scenario)
        pose = (0.0, 0.0, 0.0)  # DESIGN 2b: the plant starts at the origin facing +X
        turns: dict[int, float] = {}

        def inputs(k: int) -> StepInputs:
            v_d, leg_ok = profile[k - 1]
            # [path]: the pursuit's turn from the pose after step k - 1 (asked once per step).
            turn = turns.get(k)
            if turn is None:
                turn = turns[k] = follower.turn(pose) if follower is not None else scenario.turn_at(k)
            return StepInputs(v_d, leg_ok, turn)

        def on_start(leglim, x) -> None:
            nonlocal started
            guard.check()
            started = True
            start = RunStart(scenario, tuple(leglim), float(x), meta)
            for o in obs:
                o.simulation_initialized(start)

        def on_step(o_: StepOutputs) -> bool:
            nonlocal n, t_ns, pose
            n += 1
            t_ns = time_ns(n - 1, scenario.gait_period)
            v_d, leg_ok = profile[n - 1]
            turn = turns.get(n, scenario.turn_at(n))
            pose = o_.pose if o_.pose is not None else (o_.x, 0.0, 0.0)  # without pose outputs: along X
            step = make_step(n, scenario.gait_period, v_d, o_.p, o_.leglim, o_.x, o_.dx, o_.stable, o_.falls,
                             o_.rule_count, leg_ok, o_.legs_down, o_.v_cmd, o_.decided_by, o_.applied, o_.pose,
                             turn, o_.turn_cmd)
            t_ns = step.t_ns
            result.steps.append(step)
            for o in obs:
                o.step_complete(step)
            guard.check()  # a Ctrl-C stops here, between two gait steps
            if follower is not None and follower.reached(pose):
                result.reached = True
                return True
            return False

        if follower is not None:
            result.reached = False
        cosim.run(scenario.steps, inputs, on_start, on_step)
        guard.check()
        result.checks = evaluate(scenario, result.steps, result.reached)
        summary = result.summary()
        summary["expectations"] = "hold" if result.ok else "FAILED: " + "; ".join(c.name for c in result.failed_checks)
        for c in result.failed_checks:
            for o in obs:
                if hasattr(o, "message"):
                    o.message(t_ns, "warning", f"expectation failed: {c.name}: {c.detail}")
        for o in obs:
            o.simulation_finished(t_ns, summary)
    except Exception as e:
        if guard.requested:  # a second Ctrl-C inside an FMU surfaces as its failure
            raise _interrupted(result, n, obs, t_ns) from e
        where = f"gait step {n + 1} (t = {t_ns / 1e9:g} s)" if started else "start-up"
        result.error = f"co-simulation failed at {where}: {type(e).__name__}: {e}"
        for o in obs:
            o.simulation_failed(t_ns, result.error)
        result.checks = evaluate(scenario, result.steps, result.reached)
        raise RunError(result.error, result) from e
    except KeyboardInterrupt as e:
        raise _interrupted(result, n, obs, t_ns) from e
    finally:
        result.seconds = time.perf_counter() - wall_start
        bar.close()
        try:
            if logger is not None:
                logger.close()
        finally:
            guard.__exit__(None, None, None)
    return result


def _interrupted(result: RunResult, n: int, obs: list, t_ns: int) -> RunInterrupted:
    """Record a Ctrl-C after ``n`` complete gait steps: no expectations are judged (the steps
    never reached would fail them all), the log's last line says so."""
    result.error = f"interrupted (Ctrl-C) after gait step {n} of {result.scenario.steps}"
    result.interrupted = True
    result.checks = []
    for o in obs:
        o.simulation_failed(t_ns, result.error)
    return RunInterrupted(result.error, result)


# -- expectations -----------------------------------------------------------------------------------

def segment_stats(steps: list[GaitStep], seg: Segment, transient: int) -> dict | None:
    """Mean dx, legs down, falls and the gait name over a segment's evaluated steps (None if empty)."""
    from gait_controller.core.metrics import name_gait

    window = [s for s in steps if seg.first + transient <= s.step <= seg.last]
    if not window:
        return None
    return {
        "first": window[0].step,
        "last": window[-1].step,
        "mean_dx": sum(s.dx for s in window) / len(window),
        "legs_down": sum(s.legs_down for s in window) / len(window),
        "falls": sum(1 for s in window if not s.stable),
        "gait": name_gait([s.stance for s in window]),
    }


def settle_times(scenario: Scenario, steps: list[GaitStep]) -> list[tuple[int, int | None]]:
    """Per change of v_d (step c with v_d(c) != v_d(c-1)): (c, steps to settle).

    Steps to settle: the position (1 = the change step itself) of the first step from which every
    step up to the next change is good (stable, |dx - v_d| <= 1e-9); None when the stretch ends
    bad.  Steps not run count as bad.
    """
    from gait_controller.training.loop import good_step

    v = [scenario.v_d_at(n) for n in range(1, scenario.steps + 1)]
    changes = [n for n in range(2, scenario.steps + 1) if v[n - 1] != v[n - 2]]
    by_step = {s.step: s for s in steps}
    out = []
    for c, nxt in zip(changes, changes[1:] + [scenario.steps + 1]):
        settle = None
        for n in range(nxt - 1, c - 1, -1):
            s = by_step.get(n)
            if s is None or not good_step(s.stable, s.dx, s.v_d):
                break
            settle = n - c + 1
        out.append((c, settle))
    return out


def settle_check(scenario: Scenario, steps: list[GaitStep], within: int) -> Check:
    """``expect.settle_within``: after every change of v_d, dx = v_d again within ``within`` steps."""
    times = settle_times(scenario, steps)
    # A stretch shorter than `within` has nothing to check (a continuous ramp changes every step).
    judged = [(c, t) for c, t, nxt in zip([c for c, _ in times], [t for _, t in times],
                                          [c for c, _ in times[1:]] + [scenario.steps + 1]) if nxt - c >= within]
    late = [(c, t) for c, t in judged if t is None or t > within]
    worst = max((t for _c, t in judged if t is not None), default=0)
    detail = f"{len(judged)} speed changes checked, slowest settled in {worst} step(s) (allowed: {within})"
    if late:
        shown = ", ".join(f"step {c}: {'never' if t is None else f'{t} steps'}" for c, t in late[:5])
        detail += f"; late: {shown}" + (f" and {len(late) - 5} more" if len(late) > 5 else "")
    return Check("settle_within", not late, detail)


def path_follower(scenario: Scenario):
    """The pursuit of a [path] scenario (:class:`scenarios.pursuit.PathFollower`), None without one."""
    from .pursuit import PathFollower

    p = scenario.path
    return None if p is None else PathFollower(p.waypoints, p.lookahead, p.closed, p.tolerance)


def path_errors(scenario: Scenario, steps: list[GaitStep]) -> list[float]:
    """Per step: the distance (units) of its pose from the [path]'s polyline ([] without a path)."""
    from .pursuit import Polyline

    if scenario.path is None:
        return []
    line = Polyline(scenario.path.waypoints, scenario.path.closed)
    return [line.distance(*s.pose[:2]) for s in steps]


def pose_checks(scenario: Scenario, steps: list[GaitStep], reached: bool | None) -> list[Check]:
    """``path_end`` (a [path] scenario reaches its end), ``max_path_error`` and ``returns_within``.

    The pose is the plant's after each gait step (:attr:`GaitStep.pose`); the start is (0, 0)."""
    ex = scenario.expect
    checks: list[Check] = []
    last = f"; last pose ({steps[-1].pose[0]:.1f}, {steps[-1].pose[1]:.1f})" if steps else ""
    if scenario.path is not None:
        end = scenario.path.waypoints[0] if scenario.path.closed else scenario.path.waypoints[-1]
        if reached:
            checks.append(Check("path_end", True, f"within {scenario.path.tolerance:g} units of the path's end "
                                                  f"({end[0]:g}, {end[1]:g}) after {len(steps)} gait steps"))
        else:
            checks.append(Check("path_end", False, f"the path's end ({end[0]:g}, {end[1]:g}) not reached within "
                                                   f"{scenario.path.tolerance:g} units in {len(steps)} gait steps{last}"))
    if ex.max_path_error is not None:
        errors = path_errors(scenario, steps)
        if not errors:
            checks.append(Check("max_path_error", False, "no gait step ran"))
        else:
            worst = max(range(len(errors)), key=errors.__getitem__)
            checks.append(Check("max_path_error", errors[worst] <= ex.max_path_error + 1e-12,
                                f"max distance from the path {errors[worst]:.2f} units at gait step {steps[worst].step} "
                                f"(allowed: {ex.max_path_error:g})"))
    if ex.returns_within is not None:
        if not steps:
            checks.append(Check("returns_within", False, "no gait step ran"))
        else:
            x, y, _ = steps[-1].pose
            d = math.hypot(x, y)
            checks.append(Check("returns_within", d <= ex.returns_within + 1e-12,
                                f"final pose ({x:.2f}, {y:.2f}) after gait step {steps[-1].step}: "
                                f"{d:.2f} units from the start (allowed: {ex.returns_within:g})"))
    return checks


def evaluate(scenario: Scenario, steps: list[GaitStep], reached: bool | None = None) -> list[Check]:
    """Every expectation of the scenario against the steps run (missing steps fail their checks).

    ``reached``: a [path] run ended at the path's end (then fewer steps than ``steps`` are complete).
    """
    ex = scenario.expect
    checks: list[Check] = []
    ran = len(steps)
    if ran < scenario.steps and not reached and scenario.path is None:
        checks.append(Check("complete", False, f"the run stopped after {ran} of {scenario.steps} gait steps"))
    checks.extend(pose_checks(scenario, steps, reached))
    falls = sum(1 for s in steps if not s.stable)
    if ex.max_falls is not None:
        checks.append(Check("max_falls", falls <= ex.max_falls, f"{falls} falls (allowed: {ex.max_falls})"))
    segments = scenario.segments()
    if ex.min_dx_ratio is not None:
        for seg in segments:
            if seg.kind != "constant":
                continue
            st = segment_stats(steps, seg, ex.transient)
            if st is None:
                continue
            need = ex.min_dx_ratio * seg.v_d_first
            checks.append(Check(f"min_dx_ratio {seg.label()}", st["mean_dx"] >= need - 1e-12,
                                f"mean dx {st['mean_dx']:.4f} over steps {st['first']}-{st['last']} (need >= {need:.4f})"))
    if ex.settle_within is not None:
        checks.append(settle_check(scenario, steps, ex.settle_within))
    for i, se in enumerate(ex.segments):
        seg = next(s for s in segments if s.first <= se.at <= s.last)
        name = f"expect.segment[{i}] {seg.label()}"
        st = segment_stats(steps, seg, ex.transient)
        if st is None or st["last"] < seg.last:
            checks.append(Check(name, False, f"the run did not reach the end of the segment (step {seg.last})"))
            continue
        where = f"steps {st['first']}-{st['last']}"
        if se.gait is not None:
            checks.append(Check(f"{name} gait", st["gait"] == se.gait, f"gait {st['gait']} over {where} (expected {se.gait})"))
        if se.min_mean_dx is not None:
            checks.append(Check(f"{name} min_mean_dx", st["mean_dx"] >= se.min_mean_dx - 1e-12,
                                f"mean dx {st['mean_dx']:.4f} over {where} (need >= {se.min_mean_dx:g})"))
        if se.legs_down is not None:
            ok = abs(st["legs_down"] - se.legs_down) <= se.legs_down_tolerance + 1e-12
            checks.append(Check(f"{name} legs_down", ok, f"mean legs down {st['legs_down']:.2f} over {where} "
                                                           f"(expected {se.legs_down:g} +- {se.legs_down_tolerance:g})"))
        if se.max_falls is not None:
            checks.append(Check(f"{name} max_falls", st["falls"] <= se.max_falls,
                                f"{st['falls']} falls over {where} (allowed: {se.max_falls})"))
    return checks


# -- benchmark ----------------------------------------------------------------------------------------

class _LoopClock:
    """Observer timing the gait-step loop only (from initialisation to the last step)."""

    def simulation_initialized(self, start: RunStart) -> None:
        self.t0 = self.t1 = time.perf_counter()

    def step_complete(self, step: GaitStep) -> None:
        self.t1 = time.perf_counter()

    def simulation_failed(self, t_ns: int, message: str) -> None:
        pass

    def simulation_finished(self, t_ns: int, summary: dict) -> None:
        pass


def bench_scenario(seeds: int = 4, build_dir: str | Path = "build", scenario: str = "speed-ramp",
                   repeats: int = 3, **_ignored) -> list[dict]:
    """Gait steps per second of one scenario, three ways, side by side in one run:

    (a) ``scenario_inprocess``: the runner's loop on the Python plant and the bank (no FMUs, no log);
    (b) ``scenario_fmu_nolog``: the two FMUs through the fmpy master, no log;
    (c) ``scenario_fmu_mcap``: the same with the full MCAP log (/hexapod/step, /tf, /scene, /log).

    Each is run ``repeats`` times; the best loop time counts (the machines are shared and noisy).
    Loading the FMUs and finishing the file are not in the loop time; ``seeds`` is unused (the
    `hexgait bench` registry passes it to every benchmark).
    """
    import tempfile

    from gait_controller.core.bank import load_bank

    from .scenario import load_scenario, resolve_scenario_path

    sc = load_scenario(resolve_scenario_path(scenario))
    build_dir = Path(build_dir)
    ensure_fmus(build_dir, progress=False)
    bank = load_bank(default_bank(build_dir, progress=False).path)

    def best(make, out_dir: Path | None) -> float:
        times = []
        for i in range(repeats):
            clock = _LoopClock()
            out = out_dir / f"bench{i}.mcap" if out_dir is not None else None
            run_scenario(sc, make(), out=out, observers=(clock,))
            times.append(clock.t1 - clock.t0)
        return min(times)

    def fmu():
        return FmuCoSimulation(build_dir, sc.algorithm, sc.gait_period, sc.step_size, sc.learning, sc.seed)

    results = []
    with tempfile.TemporaryDirectory(prefix="hexgait_bench_") as tmp:
        cases = (
            ("scenario_inprocess", lambda: InProcessCoSimulation(bank, sc.learning, sc.seed), None),
            ("scenario_fmu_nolog", fmu, None),
            ("scenario_fmu_mcap", fmu, Path(tmp)),
        )
        for name, make, out_dir in cases:
            seconds = best(make, out_dir)
            results.append({"name": name, "unit": "steps/s", "scenario": sc.name, "steps": sc.steps,
                            "seconds": seconds, "steps_per_second": sc.steps / seconds})
    return results
