"""A small fmpy master for the two hexgait FMUs: Gauss-Seidel or Jacobi, a chosen step size.

Two layers, both meant to be built on:

- :class:`FmuInstance`: one FMU instance through fmpy, variables by name, the FMU's log captured
  (``loggingOn`` is on), every failed FMI call raised as :class:`FmuCallError` carrying the FMU's
  own error lines.
- :class:`CoupledSimulation`: GaitController and HexapodPlant wired as in DESIGN section 4
  (``p_i``, ``v_cmd``, ``turn_cmd``, ``decisions`` -> plant ``p_i``, ``v_d``, ``turn``, ``decision``;
  ``leglim_i``/``stable``/``dx``/``applied`` -> controller), stepped with h = T / steps_per_gait
  in Gauss-Seidel (controller first, its outputs passed on before the plant steps) or Jacobi order
  (both step from the same exchanged values; needs h <= T/2, DESIGN 5).  Observers see the run;
  :meth:`CoupledSimulation.run` returns one :class:`GaitStepRecord` per gait step.

Time is counted in integers: communication step n starts at ``t = n * h`` (seconds, passed to the
FMUs) and ``t_ns = n * T_ns // steps_per_gait`` (integer nanoseconds, for logs), exact at every gait
boundary; nothing is accumulated by repeated addition.

Example::

    from scenarios.master import CoupledSimulation, Observer

    class Printer(Observer):
        def gait_step_complete(self, sim, record):
            print(record.k, record.x, record.p)

    sim = CoupledSimulation("build/GaitController.fmu", "build/HexapodPlant.fmu",
                            algorithm="jacobi", steps_per_gait=2, observers=[Printer()])
    result = sim.run(gait_steps=100, v_d=0.9)
"""

from __future__ import annotations

import shutil
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fmu_src.wiring import CONNECTIONS, CONTROLLER, LEGS, PLANT  # noqa: F401 - re-exported

ALGORITHMS = ("gauss-seidel", "jacobi")
STATUS_LABELS = ("ok", "warning", "discard", "error", "fatal", "pending")


class MasterError(RuntimeError):
    """A co-simulation that cannot run as asked; the message says why."""


class FmuCallError(MasterError):
    """An FMI call that did not return fmi2OK/fmi2Warning, with the FMU's own error lines."""

    def __init__(self, instance: str, function: str, status: int, t: float | None, lines: list["LogLine"]):
        self.instance, self.function, self.status, self.t, self.lines = instance, function, status, t, lines
        where = f" at t = {t!r}" if t is not None else ""
        label = STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else "illegal status"
        said = "; ".join(line.message for line in lines) or "the FMU logged no reason"
        super().__init__(f"{instance}: {function} failed with status {status} ({label}){where}: {said}")


@dataclass(frozen=True)
class LogLine:
    instance: str
    status: int
    category: str
    message: str

    @property
    def label(self) -> str:
        return STATUS_LABELS[self.status] if 0 <= self.status < len(STATUS_LABELS) else str(self.status)


class FmuInstance:
    """One co-simulation FMU instance driven through fmpy, with variables by name.

    ``log`` collects every message the FMU logs (the FMU is instantiated with loggingOn = true);
    ``on_log`` is called with each :class:`LogLine` as it arrives.
    """

    def __init__(self, path: str | Path, instance_name: str, on_log: Callable[[LogLine], None] | None = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi1 import calloc, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self.path = Path(path)
        if not self.path.is_file():
            raise MasterError(f"FMU not found: {self.path} (build it with `hexgait build`)")
        self.name = instance_name
        self.on_log = on_log
        self.log: list[LogLine] = []
        self._mark = 0
        self.md = read_model_description(str(self.path))
        if self.md.coSimulation is None:
            raise MasterError(f"{self.path} is not a co-simulation FMU")
        self.variables = {v.name: v for v in self.md.modelVariables}
        self._names: dict[str, list[str]] = {}
        self._unzip = extract(str(self.path), unzipdir=tempfile.mkdtemp(prefix=f"hexgait_{instance_name}_"))
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(self._log_callback)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        # No fmpy.logging.addLoggerProxy here: it keeps ONE global Python logger, so with two FMUs
        # every message would be reported by the instance registered last.  Our callback gets the
        # raw format string instead; hexgait FMUs log no printf arguments, only '%%' for '%'.
        self._callbacks = callbacks  # kept alive as long as the instance
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self._unzip,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        from fmpy.fmi1 import FMICallException

        self._exc = FMICallException
        self._call("fmi2Instantiate", None, lambda: self.fmu.instantiate(callbacks=callbacks, loggingOn=True))
        self._open = True

    # -- logging --------------------------------------------------------------------------------
    def _log_callback(self, _env, _name, status, category, message) -> None:
        text = (message or b"").decode("utf-8", "replace").replace("%%", "%")
        line = LogLine(self.name, int(status), (category or b"").decode("utf-8", "replace"), text)
        self.log.append(line)
        if self.on_log is not None:
            self.on_log(line)

    def _call(self, function: str, t: float | None, fn: Callable[[], Any]) -> Any:
        from fmpy.fmi1 import FMICallException

        mark = len(self.log)
        try:
            return fn()
        except FMICallException as e:
            errors = [line for line in self.log[mark:] if line.status >= 2] or self.log[mark:]
            raise FmuCallError(self.name, e.function, e.status, t, errors) from None
        except Exception as e:
            if function == "fmi2Instantiate":
                raise FmuCallError(self.name, function, 4, t, self.log[mark:]) from e
            raise

    # -- variables ------------------------------------------------------------------------------
    def _vrs(self, names: Iterable[str]) -> dict[str, list[tuple[str, int]]]:
        groups: dict[str, list[tuple[str, int]]] = {"Real": [], "Integer": [], "Boolean": []}
        for n in names:
            v = self.variables.get(n)
            if v is None:
                raise MasterError(f"{self.name} ({self.md.modelName}) has no variable {n!r}")
            if v.type not in groups:
                raise MasterError(f"{self.name}.{n} has type {v.type}, which this master does not handle")
            groups[v.type].append((n, v.valueReference))
        return groups

    def names(self, causality: str) -> list[str]:
        cached = self._names.get(causality)
        if cached is None:
            cached = self._names[causality] = [v.name for v in self.md.modelVariables if v.causality == causality]
        return list(cached)

    def prepare(self, names: Iterable[str], setter: bool = False) -> "PreparedIo":
        """Get (or set) these variables again and again: value references and buffers made once."""
        return PreparedIo(self, list(names), setter)

    def _failed(self, e, mark: int, t: float | None) -> "FmuCallError":
        """The FmuCallError for fmpy's FMICallException ``e``, with the FMU's lines since ``mark``."""
        errors = [line for line in self.log[mark:] if line.status >= 2] or self.log[mark:]
        return FmuCallError(self.name, e.function, e.status, t, errors)

    def set(self, values: Mapping[str, Any], t: float | None = None) -> None:
        """Set variables by name (one FMI call per type)."""
        groups = self._vrs(values)
        setters = {"Real": (self.fmu.setReal, float), "Integer": (self.fmu.setInteger, int), "Boolean": (self.fmu.setBoolean, bool)}
        for kind, items in groups.items():
            if items:
                setter, cast = setters[kind]
                self._call(f"fmi2Set{kind}", t, lambda: setter([vr for _, vr in items], [cast(values[n]) for n, _ in items]))

    def get(self, names: Iterable[str], t: float | None = None) -> dict[str, Any]:
        """Read variables by name (one FMI call per type); Booleans come back as bool."""
        groups = self._vrs(list(names))
        out: dict[str, Any] = {}
        getters = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger, "Boolean": self.fmu.getBoolean}
        for kind, items in groups.items():
            if items:
                vals = self._call(f"fmi2Get{kind}", t, lambda: getters[kind]([vr for _, vr in items]))
                for (n, _), v in zip(items, vals):
                    out[n] = bool(v) if kind == "Boolean" else v
        return out

    # -- lifecycle ------------------------------------------------------------------------------
    def initialize(self, parameters: Mapping[str, Any] | None = None, inputs: Mapping[str, Any] | None = None, start_time: float = 0.0) -> None:
        """setupExperiment, parameters and start inputs in initialisation mode, exitInitializationMode."""
        self._call("fmi2SetupExperiment", start_time, lambda: self.fmu.setupExperiment(startTime=start_time))
        self._call("fmi2EnterInitializationMode", start_time, self.fmu.enterInitializationMode)
        if parameters:
            self.set(parameters, start_time)
        if inputs:
            self.set(inputs, start_time)
        self._call("fmi2ExitInitializationMode", start_time, self.fmu.exitInitializationMode)

    def do_step(self, t: float, h: float) -> None:
        mark = len(self.log)
        try:
            self.fmu.doStep(t, h)
        except self._exc as e:  # as _call, without a closure per step
            raise self._failed(e, mark, t) from None

    def get_state(self):
        return self._call("fmi2GetFMUstate", None, self.fmu.getFMUstate)

    def set_state(self, state) -> None:
        self._call("fmi2SetFMUstate", None, lambda: self.fmu.setFMUstate(state))

    def free_state(self, state) -> None:
        self._call("fmi2FreeFMUstate", None, lambda: self.fmu.freeFMUstate(state))

    def serialize_state(self, state) -> bytes:
        return self._call("fmi2SerializeFMUstate", None, lambda: self.fmu.serializeFMUstate(state))

    def deserialize_state(self, data: bytes):
        return self._call("fmi2DeSerializeFMUstate", None, lambda: self.fmu.deSerializeFMUstate(data))

    def reset(self) -> None:
        self._call("fmi2Reset", None, self.fmu.reset)

    def errors(self) -> list[LogLine]:
        return [line for line in self.log if line.status >= 3]

    def close(self) -> None:
        """Terminate (if possible), free the instance and delete the unzipped FMU; safe to call twice."""
        if not getattr(self, "_open", False):
            return
        self._open = False
        try:
            self.fmu.terminate()
        except Exception:  # noqa: BLE001 - a failed instance may refuse to terminate; free it anyway
            pass
        try:
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self._unzip, ignore_errors=True)

    def __enter__(self) -> "FmuInstance":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class PreparedIo:
    """One FMU's get or set of a fixed list of variables: one FMI call per type, with the value
    references and value buffers made once (fmpy's ``getReal`` & co. build both per call).

    ``names`` is the order of the values (grouped by type: Real, Integer, Boolean); :meth:`get`
    returns them in that order (Booleans as bool), :meth:`set` takes them in that order.
    A failed call raises :class:`FmuCallError` with the FMU's own lines, as every call here does.
    """

    def __init__(self, inst: FmuInstance, names: list[str], setter: bool):
        from fmpy.fmi1 import FMICallException
        from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2ValueReference

        self._exc = FMICallException
        ctypes_of = {"Real": fmi2Real, "Integer": fmi2Integer, "Boolean": fmi2Boolean}
        casts = {"Real": float, "Integer": int, "Boolean": bool}
        self.inst = inst
        self.names: list[str] = []
        self.kinds: list[str] = []
        self.calls = []
        for kind, items in inst._vrs(names).items():
            if not items:
                continue
            fname = f"fmi2{'Set' if setter else 'Get'}{kind}"
            vrs = (fmi2ValueReference * len(items))(*[vr for _, vr in items])
            buf = (ctypes_of[kind] * len(items))()
            self.calls.append((fname, getattr(inst.fmu, fname), vrs, len(items), buf, kind == "Boolean", casts[kind]))
            self.names += [n for n, _ in items]
            self.kinds += [kind] * len(items)

    def get(self, t: float | None = None) -> list:
        inst = self.inst
        comp = inst.fmu.component
        out: list = []
        for _fname, fn, vrs, n, buf, boolean, _cast in self.calls:
            mark = len(inst.log)
            try:
                fn(comp, vrs, n, buf)
            except self._exc as e:
                raise inst._failed(e, mark, t) from None
            if boolean:
                out += [v != 0 for v in buf]
            else:
                out += buf
        return out

    def set(self, values, t: float | None = None, cast: bool = True) -> None:
        inst = self.inst
        comp = inst.fmu.component
        i = 0
        for _fname, fn, vrs, n, buf, _boolean, to in self.calls:
            buf[:] = [to(v) for v in values[i:i + n]] if cast else values[i:i + n]
            i += n
            mark = len(inst.log)
            try:
                fn(comp, vrs, n, buf)
            except self._exc as e:
                raise inst._failed(e, mark, t) from None


@dataclass(frozen=True)
class GaitStepRecord:
    """One gait step k (1-based), as seen at the boundary where it ended (t_ns = k * T_ns)."""

    k: int
    t_ns: int
    v_d: float
    p: tuple[bool, ...]  # strokes the plant applied in this step (the controller's decision k-1)
    leglim: tuple[float, ...]  # plant outputs after the step
    x: float
    dx: float
    stable: bool
    falls: int
    legs_down: int
    rule_count: int
    v_cmd: float = 0.0  # the speed the plant walked this step at (the controller's v_cmd)
    decided_by: int = 0  # who made the decision the plant applied (controller decided_by)
    applied: int = -1  # the decision number the plant applied (its applied output)
    pose: tuple[float, float, float] | None = None  # plant world_x, world_y, heading (None: no such outputs)
    turn_cmd: float | None = None  # the turn the plant walked this step (controller turn_cmd; None: no such output)

    @staticmethod
    def from_values(k: int, t_ns: int, v_d: float, values: Mapping[str, Any]) -> "GaitStepRecord":
        p_keys, leglim_keys, x, dx, stable, falls, legs_down, rule_count, v_cmd, decided_by, applied = _RECORD_KEYS
        return GaitStepRecord(
            k,
            t_ns,
            v_d,
            tuple([bool(values[key]) for key in p_keys]),
            tuple([values[key] for key in leglim_keys]),
            values[x],
            values[dx],
            bool(values[stable]),
            values[falls],
            values[legs_down],
            values[rule_count],
            values[v_cmd],
            values[decided_by],
            values[applied],
            tuple([values[key] for key in _POSE_KEYS]) if _POSE_KEYS[0] in values else None,
            values.get(_TURN_CMD_KEY),
        )


_RECORD_KEYS = (
    tuple(f"{CONTROLLER}.p_{i}" for i in LEGS),
    tuple(f"{PLANT}.leglim_{i}" for i in LEGS),
    *(f"{PLANT}.{name}" for name in ("x", "dx", "stable", "falls", "legs_down")),
    f"{CONTROLLER}.rule_count",
    f"{CONTROLLER}.v_cmd",
    f"{CONTROLLER}.decided_by",
    f"{PLANT}.applied",
)
_POSE_KEYS = tuple(f"{PLANT}.{name}" for name in ("world_x", "world_y", "heading"))
_TURN_CMD_KEY = f"{CONTROLLER}.turn_cmd"


class Observer:
    """Hooks a run calls; subclass and override what you need (all default to doing nothing).

    ``values`` maps "controller.NAME" / "plant.NAME" to every output and coupled input, read after
    the step.  ``simulation_finished`` is always called, also when the run failed (``error`` set),
    so a logger can close its file in one place.
    """

    def simulation_initialized(self, sim: "CoupledSimulation", t_ns: int, values: Mapping[str, Any]) -> None:
        pass

    def step_complete(self, sim: "CoupledSimulation", n: int, t_ns: int, values: Mapping[str, Any]) -> None:
        pass

    def gait_step_complete(self, sim: "CoupledSimulation", record: GaitStepRecord) -> None:
        pass

    def log_message(self, sim: "CoupledSimulation", line: LogLine) -> None:
        pass

    def simulation_finished(self, sim: "CoupledSimulation", t_ns: int, error: BaseException | None) -> None:
        pass


@dataclass
class RunResult:
    records: list[GaitStepRecord]
    log: list[LogLine]
    communication_steps: int
    t_ns: int
    wall_seconds: float
    error: BaseException | None = None

    @property
    def us_per_gait_step(self) -> float:
        return 1e6 * self.wall_seconds / len(self.records) if self.records else float("nan")


Inputs = Callable[[int, int], Mapping[str, Any]]


class _Wiring:
    """The FMI calls of one run, prepared once from :data:`CONNECTIONS` and the FMUs' outputs.

    ``values`` (the dict observers see a copy of) maps "instance.NAME" to every output read and
    every coupled input set.  :meth:`read` reads an instance's outputs (all of them, or only the
    coupled ones); :meth:`exchange` passes the coupled outputs on, one set call per type.
    """

    def __init__(self, fmus: Mapping[str, FmuInstance]):
        self.all: dict[str, tuple[PreparedIo, list[str]]] = {}
        self.coupled: dict[str, tuple[PreparedIo, list[str]]] = {}
        self.sets: dict[str, tuple[PreparedIo, list[str], list[str], bool]] = {}
        for name, f in fmus.items():
            io = f.prepare(f.names("output"))
            self.all[name] = (io, [f"{name}.{k}" for k in io.names])
            outs = list(dict.fromkeys(out for src, out, _d, _i in CONNECTIONS if src == name))
            io = f.prepare(outs)
            self.coupled[name] = (io, [f"{name}.{k}" for k in io.names])
            source = {inp: (src, out) for src, out, dst, inp in CONNECTIONS if dst == name}
            if source:
                io = f.prepare(list(source), setter=True)
                srcs = [source[k] for k in io.names]
                exact = all(fmus[s].variables[o].type == kind for (s, o), kind in zip(srcs, io.kinds))
                self.sets[name] = (io, [f"{s}.{o}" for s, o in srcs], [f"{name}.{k}" for k in io.names], exact)

    def read(self, values: dict, t: float | None, only: str | None, full: bool) -> None:
        plans = self.all if full else self.coupled
        for name, (io, keys) in plans.items():
            if only is None or name == only:
                values.update(zip(keys, io.get(t)))

    def exchange(self, values: dict, t: float | None, only_to: str | None) -> None:
        """Pass outputs on to the coupled inputs (of one FMU, or of both)."""
        for name, (io, src_keys, dst_keys, exact) in self.sets.items():
            if only_to is None or name == only_to:
                vals = [values[k] for k in src_keys]
                io.set(vals, t, cast=not exact)
                values.update(zip(dst_keys, vals))


@dataclass
class CoupledSimulation:
    """GaitController + HexapodPlant, coupled as in DESIGN 4, stepped as in DESIGN 5.

    ``steps_per_gait`` fixes h = gait_period / steps_per_gait.  Gauss-Seidel accepts any
    steps_per_gait >= 1; Jacobi needs >= 2, because with h = T the plant would step from a command
    the controller has not decided yet.  Parameters go to the named FMU before initialisation;
    gait_period is given to both.
    """

    controller_fmu: str | Path
    plant_fmu: str | Path
    algorithm: str = "gauss-seidel"
    steps_per_gait: int = 1
    gait_period: float = 1.0
    controller_parameters: Mapping[str, Any] = field(default_factory=dict)
    plant_parameters: Mapping[str, Any] = field(default_factory=dict)
    observers: list[Observer] = field(default_factory=list)
    start_time: float = 0.0
    # False lets Jacobi run at h = T, which delivers every command a macro step late: only for
    # tests that the FMUs' own handshake (DESIGN 5) stops such a run with its message.
    refuse_late_jacobi: bool = True

    def __post_init__(self):
        if self.algorithm not in ALGORITHMS:
            raise MasterError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {self.algorithm!r}")
        if isinstance(self.steps_per_gait, bool) or not isinstance(self.steps_per_gait, int) or self.steps_per_gait < 1:
            raise MasterError(f"steps_per_gait must be an integer >= 1, got {self.steps_per_gait!r}")
        if self.algorithm == "jacobi" and self.steps_per_gait < 2 and self.refuse_late_jacobi:
            raise MasterError(
                "Jacobi needs h <= T/2 (steps_per_gait >= 2): with h = T the plant would apply the "
                "previous command, because both FMUs step from the same exchanged values (docs/fmus.md, Behaviour)"
            )
        if not self.gait_period > 0.0:
            raise MasterError(f"gait_period must be positive, got {self.gait_period!r}")
        self.h = self.gait_period / self.steps_per_gait
        self.period_ns = round(self.gait_period * 1e9)
        self.log: list[LogLine] = []
        self._stop = False

    def request_stop(self) -> None:
        """End the run at the gait boundary now being reported (an observer's call from
        ``gait_step_complete``: e.g. the end of a path is reached)."""
        self._stop = True

    def t_ns(self, n: int) -> int:
        """Integer nanoseconds of communication point n (exact at gait boundaries)."""
        return n * self.period_ns // self.steps_per_gait

    def _on_log(self, line: LogLine) -> None:
        self.log.append(line)
        for o in self.observers:
            o.log_message(self, line)

    def run(self, gait_steps: int, v_d: float | None = None, inputs: Inputs | None = None) -> RunResult:
        """Run ``gait_steps`` gait steps and return one record per step.

        ``v_d`` (if given) is set on the controller for the whole run; ``inputs(n, t_ns)`` (if given) is
        called before communication step n and returns external inputs by name: "v_d" and "turn" go to
        the controller (the plant's are coupled to v_cmd and turn_cmd), "leg_ok_3" to the plant,
        "controller.NAME" / "plant.NAME" to one FMU.  Coupled inputs (see ``CONNECTIONS``) cannot be
        set from outside.
        An observer that calls :meth:`request_stop` from ``gait_step_complete`` ends the run at that
        gait boundary (fewer records than ``gait_steps``).
        On an FMU failure the run raises :class:`FmuCallError`; observers still get
        ``simulation_finished`` with the error.

        Cost: the FMI calls are prepared once (:class:`_Wiring`); between gait boundaries only the
        coupled outputs are read, unless an observer overrides ``step_complete`` (then every
        output, every communication step, as before).
        """
        if isinstance(gait_steps, bool) or not isinstance(gait_steps, int) or gait_steps < 0:
            raise MasterError(f"gait_steps must be a non-negative integer, got {gait_steps!r}")
        records: list[GaitStepRecord] = []
        self.log = []
        self._stop = False
        n = 0
        error: BaseException | None = None
        fmus: dict[str, FmuInstance] = {}
        t0 = time.perf_counter()
        try:
            fmus[CONTROLLER] = FmuInstance(self.controller_fmu, CONTROLLER, self._on_log)
            fmus[PLANT] = FmuInstance(self.plant_fmu, PLANT, self._on_log)
            ext = dict(inputs(0, 0)) if inputs is not None else {}
            if v_d is not None:
                ext.setdefault("v_d", v_d)
            routed = self._route(ext, fmus)
            cp = {"gait_period": self.gait_period, **self.controller_parameters}
            pp = {"gait_period": self.gait_period, **self.plant_parameters}
            fmus[CONTROLLER].initialize(cp, routed[CONTROLLER], self.start_time)
            fmus[PLANT].initialize(pp, routed[PLANT], self.start_time)
            wiring = _Wiring(fmus)
            values: dict[str, Any] = {}
            wiring.read(values, None, None, True)
            wiring.exchange(values, None, None)
            for o in self.observers:
                o.simulation_initialized(self, self.t_ns(0), dict(values))
            # Observers that look at every communication step (overriding step_complete).
            step_observers = [o for o in self.observers
                              if getattr(getattr(o, "step_complete", None), "__func__", None) is not Observer.step_complete]
            gait_observers = self.observers
            total = gait_steps * self.steps_per_gait
            spg = self.steps_per_gait
            h = self.h
            start = self.start_time
            controller, plant = fmus[CONTROLLER], fmus[PLANT]
            gauss_seidel = self.algorithm == "gauss-seidel"
            current_vd = routed[CONTROLLER].get("v_d", 0.0)
            for n in range(total):
                t = start + n * h
                if inputs is not None and n > 0:
                    ext = inputs(n, self.t_ns(n))
                    if ext:
                        routed = self._route(dict(ext), fmus)
                        for name, vals in routed.items():
                            if vals:
                                fmus[name].set(vals, t)
                        current_vd = routed[CONTROLLER].get("v_d", current_vd)
                boundary = (n + 1) % spg == 0
                full = boundary or bool(step_observers)
                if gauss_seidel:
                    controller.do_step(t, h)
                    wiring.read(values, t, CONTROLLER, full)
                    wiring.exchange(values, t, PLANT)
                    plant.do_step(t, h)
                    wiring.read(values, t, PLANT, full)
                    wiring.exchange(values, t, CONTROLLER)
                else:
                    controller.do_step(t, h)
                    plant.do_step(t, h)
                    wiring.read(values, t, None, full)
                    wiring.exchange(values, t, None)
                if step_observers:
                    t_end = self.t_ns(n + 1)
                    for o in step_observers:
                        o.step_complete(self, n + 1, t_end, dict(values))
                if boundary:
                    rec = GaitStepRecord.from_values((n + 1) // spg, self.t_ns(n + 1), float(current_vd), values)
                    records.append(rec)
                    for o in gait_observers:
                        o.gait_step_complete(self, rec)
                    if self._stop:
                        break
            n = n + 1 if self._stop else total  # communication steps done
        except BaseException as e:
            error = e
            raise
        finally:
            wall = time.perf_counter() - t0
            for f in fmus.values():
                f.close()
            for o in self.observers:
                o.simulation_finished(self, self.t_ns(n), error)
        return RunResult(records, list(self.log), n, self.t_ns(n), wall)

    # -- helpers --------------------------------------------------------------------------------
    @staticmethod
    def _route(ext: Mapping[str, Any], fmus: Mapping[str, FmuInstance]) -> dict[str, dict[str, Any]]:
        coupled = {(dst, inp) for _s, _o, dst, inp in CONNECTIONS}
        routed: dict[str, dict[str, Any]] = {CONTROLLER: {}, PLANT: {}}
        for key, value in ext.items():
            if "." in key:
                inst, name = key.split(".", 1)
                if inst not in fmus:
                    raise MasterError(f"external input {key!r}: no instance {inst!r} (have {', '.join(fmus)})")
                targets = [inst]
            else:
                name = key
                targets = [i for i, f in fmus.items() if name in f.names("input") and (i, name) not in coupled]
                if not targets:
                    raise MasterError(f"external input {key!r} is not a free input of either FMU")
            for inst in targets:
                if (inst, name) in coupled:
                    raise MasterError(f"{inst}.{name} is driven by the coupling; it cannot be set from outside")
                if name not in fmus[inst].names("input"):
                    raise MasterError(f"{inst}.{name} is not an input")
                routed[inst][name] = value
        return routed


def bench_cosim(
    controller_fmu: str | Path = "build/GaitController.fmu",
    plant_fmu: str | Path = "build/HexapodPlant.fmu",
    gait_steps: int = 500,
    v_d: float = 0.9,
    algorithm: str = "gauss-seidel",
    steps_per_gait: int = 1,
) -> dict:
    """Per-gait-step cost of the coupled pair through fmpy (µs), excluding loading the FMUs."""

    class Clock(Observer):
        def simulation_initialized(self, sim, t_ns, values):
            self.t0 = time.perf_counter()

        def gait_step_complete(self, sim, record):
            self.t1 = time.perf_counter()

    clock = Clock()
    sim = CoupledSimulation(controller_fmu, plant_fmu, algorithm=algorithm, steps_per_gait=steps_per_gait, observers=[clock])
    result = sim.run(gait_steps, v_d=v_d)
    seconds = clock.t1 - clock.t0
    return {
        "name": f"cosim_fmpy_{algorithm.replace('-', '_')}_h_T/{steps_per_gait}",
        "gait_steps": gait_steps,
        "seconds": seconds,
        "us_per_gait_step": 1e6 * seconds / max(len(result.records), 1),
        "steps_per_second": len(result.records) / seconds if seconds > 0 else float("nan"),
    }
