"""Running a scenario: co-simulation loop, observers (MCAP log, progress bar), expectations.

``hexgait run`` calls :func:`run_scenario` with an :class:`FmuCoSimulation`, which drives the two
FMUs through the fmpy master of :mod:`scenarios.master`; the runner itself holds no model logic.
Per gait step it sets the scenario's inputs (v_d for both FMUs, leg_ok_1..6 for the plant),
advances the co-simulation by one gait period and hands the outputs to the observers.

:class:`InProcessCoSimulation` is the same loop with the Python plant and a network bank in
process (no FMUs): the reference the benchmark compares the FMUs against, and the stand-in
that lets the logger and the review be tested fast.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from .scenario import Scenario, Segment
from .steps import NUM_LEGS, GaitStep, RunObserver, RunStart, make_step, time_ns


class RunError(RuntimeError):
    """The co-simulation failed mid-run; the log (if any) is finished and says what failed."""

    def __init__(self, message: str, result: "RunResult"):
        super().__init__(message)
        self.result = result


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


class CoSimulation(Protocol):
    """The interface the runner drives; one gait step per :meth:`gait_step`."""

    metadata: dict[str, str]

    def start(self) -> tuple[tuple[float, ...], float]:
        """Instantiate and initialise; return the start leglim (normalised) and x."""

    def gait_step(self, v_d: float, leg_ok: tuple[bool, ...]) -> StepOutputs:
        """Set the inputs and advance by one gait period."""

    def close(self) -> None:
        """Terminate and free the FMUs; safe after a failure and when called twice."""


# -- in-process stand-in ---------------------------------------------------------------------------

class InProcessCoSimulation:
    """Plant and controller as Python objects: the FMUs' behaviour, without FMI.

    The controller picks the bank network nearest to v_d (ties: the lower speed); v_d = 0 keeps
    all legs down.  With ``learning`` it learns from scratch (two random rules) like
    ``hexgait train``, crediting each step's Eq. 13 reward to the decision that produced it.
    """

    def __init__(self, networks: list | None = None, learning: bool = False, seed: int = 0):
        from gait_controller.learner import PAPER, GaitLearner
        from gait_controller.rng import SeededRandom

        self.networks = sorted(networks or [], key=lambda r: r.v_d)
        if not learning and not self.networks:
            raise ValueError("InProcessCoSimulation needs networks unless learning is on")
        self.learner = GaitLearner(PAPER, SeededRandom(seed)) if learning else None
        self.metadata = {"cosimulation": "in-process (no FMUs)"}
        self.plant = None

    def start(self):
        from plant_models import HexapodPlant

        self.plant = HexapodPlant()
        return self.plant.leglim, self.plant.x

    def _network(self, v_d: float):
        return min(self.networks, key=lambda r: (abs(r.v_d - v_d), r.v_d)).network

    def gait_step(self, v_d: float, leg_ok: tuple[bool, ...]) -> StepOutputs:
        from gait_controller.reward import reward

        plant = self.plant
        plant.leg_ok = list(leg_ok)
        x = plant.leglim
        if self.learner is not None:
            p = self.learner.decide(x)
            rules = self.learner.network.rule_count
        elif v_d == 0.0:
            p, rules = (True,) * NUM_LEGS, self._network(v_d).rule_count
        else:
            net = self._network(v_d)
            p, rules = net.output(x), net.rule_count
        res = plant.step(p, v_d)
        if self.learner is not None:
            self.learner.reinforce(reward(res.stable, res.dx, v_d, p))
        return StepOutputs(tuple(p), plant.leglim, plant.x, res.dx, res.stable, plant.falls, rules, res.legs_down)

    def close(self) -> None:
        self.plant = None


# -- the FMUs through the fmpy master ----------------------------------------------------------------

def build_dir_default() -> Path:
    return Path("build")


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

    @property
    def completed(self) -> bool:
        return self.error is None and len(self.steps) == self.scenario.steps

    @property
    def ok(self) -> bool:
        return self.completed and all(c.ok for c in self.checks)

    @property
    def failed_checks(self) -> list[Check]:
        return [c for c in self.checks if not c.ok]

    def summary(self) -> dict:
        st = self.steps
        falls = sum(1 for s in st if not s.stable)
        return {
            "scenario": self.scenario.name,
            "steps": len(st),
            "falls": falls,
            "x": st[-1].x if st else 0.0,
            "mean_dx": sum(s.dx for s in st) / len(st) if st else 0.0,
            "rules": st[-1].rule_count if st else 0,
        }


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
    line; Ctrl-C (KeyboardInterrupt) is logged likewise and re-raised.
    """
    from .mcaplog import McapLogger

    result = RunResult(scenario, out=Path(out) if out else None)
    obs: list = list(observers)
    logger = None
    bar = _Progress(scenario.steps, scenario.name, progress)
    obs.append(bar)
    t_ns = 0
    n = 0
    started = time.perf_counter()
    try:
        if out is not None:
            logger = McapLogger(out, scene=scenario.log_scene if log_scene is None else log_scene)
            obs.insert(0, logger)
        leglim, x = cosim.start()
        start = RunStart(scenario, tuple(leglim), float(x), dict(cosim.metadata))
        for o in obs:
            o.simulation_initialized(start)
        for n, (v_d, leg_ok) in enumerate(scenario.profile(), start=1):
            t_ns = time_ns(n - 1, scenario.gait_period)
            o_ = cosim.gait_step(v_d, leg_ok)
            step = make_step(n, scenario.gait_period, v_d, o_.p, o_.leglim, o_.x, o_.dx, o_.stable, o_.falls,
                             o_.rule_count, leg_ok, o_.legs_down)
            t_ns = step.t_ns
            result.steps.append(step)
            for o in obs:
                o.step_complete(step)
        result.checks = evaluate(scenario, result.steps)
        summary = result.summary()
        summary["expectations"] = "hold" if result.ok else "FAILED: " + "; ".join(c.name for c in result.failed_checks)
        for o in obs:
            o.simulation_finished(t_ns, summary)
    except KeyboardInterrupt:
        result.error = f"interrupted (Ctrl-C) during gait step {n} of {scenario.steps}"
        for o in obs:
            o.simulation_failed(t_ns, result.error)
        raise
    except Exception as e:
        where = f"gait step {n} (t = {t_ns / 1e9:g} s)" if n else "start-up"
        result.error = f"co-simulation failed at {where}: {type(e).__name__}: {e}"
        for o in obs:
            o.simulation_failed(t_ns, result.error)
        result.checks = evaluate(scenario, result.steps)
        raise RunError(result.error, result) from e
    finally:
        result.seconds = time.perf_counter() - started
        bar.close()
        try:
            cosim.close()
        finally:
            if logger is not None:
                logger.close()
    return result


# -- expectations -----------------------------------------------------------------------------------

def segment_stats(steps: list[GaitStep], seg: Segment, transient: int) -> dict | None:
    """Mean dx, legs down, falls and the gait name over a segment's evaluated steps (None if empty)."""
    from gait_controller.metrics import name_gait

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


def evaluate(scenario: Scenario, steps: list[GaitStep]) -> list[Check]:
    """Every expectation of the scenario against the steps run (missing steps fail their checks)."""
    ex = scenario.expect
    checks: list[Check] = []
    ran = len(steps)
    if ran < scenario.steps:
        checks.append(Check("complete", False, f"the run stopped after {ran} of {scenario.steps} gait steps"))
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
