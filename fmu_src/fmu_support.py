"""What both slave classes share: the variable table, the gait clock, and refusing bad calls.

This module travels inside each FMU (copied into that FMU's own runtime package, so the two FMUs
never share a module name) and imports only the standard library and the ``pythonfmu`` package
that pythonfmu embeds in every FMU.

Why the care with errors: in pythonfmu 0.7.0 any Python exception that escapes a slave method is
turned into ``fmi2Fatal`` and the Python instance is thrown away, so the host learns nothing useful
and cannot continue.  The slaves therefore never let an exception escape.  A refused ``doStep``
returns False, which pythonfmu reports as ``fmi2Discard`` (the only non-fatal failure status a
Python slave can return in 0.7.0), after logging an ``fmi2Error`` message that names the bad value.
A call that cannot fail in pythonfmu (a setter, ``exitInitializationMode``) logs the error at once
and latches it: every later ``doStep`` is refused with the same message until ``fmi2Reset``.
Log messages reach the host only when it instantiated the FMU with ``loggingOn = true``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Callable

from pythonfmu import Boolean, Fmi2Slave, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability

# Lifecycle phases (FMI 2.0 co-simulation state machine, the part the slaves need to police).
INSTANTIATED = "instantiated"
INITIALISING = "initialising"
STEPPING = "stepping"
TERMINATED = "terminated"

# A communication point may differ from start + n*h by this fraction of h: enough for masters
# that count time in integer nanoseconds (libcosim), far too little to hide a skipped step.
TIME_TOLERANCE = 1e-6
# T/h must be an integer to this relative precision (h = 0.1 with T = 0.3 is fine, h = 0.4 is not).
RATIO_TOLERANCE = 1e-9


class Refusal(Exception):
    """A call the slave refuses; the message is what the host's log shows."""


@dataclass(frozen=True)
class VarSpec:
    """One row of an FMU's variable table (DESIGN section 4).

    ``kind`` is Real, Integer or Boolean; ``causality`` is input, output or parameter.  Booleans and
    Integers are discrete; outputs are declared ``initial="exact"`` with ``start`` as their value until
    the first gait step; parameters are ``fixed`` (set before initialisation, never after).
    ``unit`` ends the description in brackets (pythonfmu 0.7.0 writes no unit attribute).
    ``lo``/``hi`` are the legal range of a Real: written to the model description, and an input or
    parameter outside it is refused, never silently used.
    """

    name: str
    kind: str
    causality: str
    start: Any
    meaning: str
    unit: str  # "s", "length units", "rad", "1" (dimensionless), "count", "boolean"
    lo: float | None = None
    hi: float | None = None

    @property
    def description(self) -> str:
        """What the model description shows: the meaning, then the unit in brackets."""
        return f"{self.meaning} [{self.unit}]"

    @property
    def is_input(self) -> bool:
        return self.causality == "input"

    @property
    def is_parameter(self) -> bool:
        return self.causality == "parameter"

    @property
    def is_output(self) -> bool:
        return self.causality == "output"

    def range_text(self) -> str:
        if self.lo is not None and self.hi is not None:
            return f"a finite number in [{self.lo:g}, {self.hi:g}]"
        if self.lo is not None:
            return f"a finite number >= {self.lo:g}"
        return "a finite number"

    def check(self, value: Any) -> None:
        """Refuse a Real outside its range, with a message that names variable, value and range."""
        if self.kind != "Real":
            return
        v = float(value)
        if not math.isfinite(v) or (self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi):
            raise Refusal(f"{self.name} = {v!r} refused: must be {self.range_text()} ({self.meaning})")


class RangedReal(Real):
    """pythonfmu 0.7.0's Real cannot carry min/max; this adds them to the model description."""

    def __init__(self, name: str, lo: float | None = None, hi: float | None = None, **kwargs):
        super().__init__(name, **kwargs)
        self._range = {"min": lo, "max": hi}

    def to_xml(self):
        node = super().to_xml()
        real = node.find("Real")
        for key, value in self._range.items():
            if value is not None:
                real.set(key, f"{value:.16g}")
        return node


_CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output, "parameter": Fmi2Causality.parameter}


def make_variable(spec: VarSpec, getter: Callable[[], Any], setter: Callable[[Any], None]):
    """The pythonfmu variable for one table row (registration is driven by the table, nothing else)."""
    kwargs: dict[str, Any] = {
        "causality": _CAUSALITY[spec.causality],
        "description": spec.description,
        "getter": getter,
        "setter": setter,
    }
    if spec.is_parameter:
        kwargs["variability"] = Fmi2Variability.fixed
    elif spec.kind in ("Boolean", "Integer") or spec.is_output:
        # Everything the slaves output changes only at gait boundaries: piecewise constant.
        kwargs["variability"] = Fmi2Variability.discrete
    if spec.is_output:
        kwargs["initial"] = Fmi2Initial.exact
    if spec.kind == "Real":
        return RangedReal(spec.name, lo=spec.lo, hi=spec.hi, **kwargs)
    if spec.kind == "Integer":
        return Integer(spec.name, **kwargs)
    if spec.kind == "Boolean":
        return Boolean(spec.name, **kwargs)
    raise ValueError(f"unknown variable kind {spec.kind!r} for {spec.name}")


def table_markdown(table: list[VarSpec]) -> str:
    """The table as markdown (docs/fmus.md and docstrings are generated from the same rows)."""
    rows = ["| name | causality | type | start | unit | meaning |", "|---|---|---|---|---|---|"]
    for s in table:
        rng = f" [{s.lo:g}, {s.hi:g}]" if s.lo is not None and s.hi is not None else (f" >= {s.lo:g}" if s.lo is not None else "")
        start = str(s.start).lower() if isinstance(s.start, bool) else repr(s.start)
        rows.append(f"| `{s.name}` | {s.causality} | {s.kind}{rng} | {start} | {s.unit} | {s.meaning} |")
    return "\n".join(rows)


class GaitClock:
    """The timing protocol of DESIGN section 5, counted in integers.

    The communication step size h must divide the gait period T (``T / h = per_gait``, an integer
    >= 1) and stay constant.  Communication step n runs from ``start + n*h`` to ``start + (n+1)*h``;
    it *starts* at gait boundary k when ``n = k * per_gait`` and *ends* at one when ``n + 1`` is a
    multiple of ``per_gait``.  Time is never accumulated by adding h again and again.
    """

    def __init__(self, period: float):
        self.period = period
        self.start: float | None = None  # from setupExperiment, else from the first doStep
        self.h: float | None = None
        self.per_gait = 0
        self.n = 0  # communication steps completed

    def check_step_size(self, h: float) -> int:
        """``T / h`` as an integer, or a Refusal saying why this h breaks the protocol."""
        T = self.period
        if not math.isfinite(h) or h <= 0.0:
            raise Refusal(f"communication step size h = {h!r} refused: it must be positive and finite")
        if h > T * (1.0 + RATIO_TOLERANCE):
            raise Refusal(
                f"communication step size h = {h!r} refused: it exceeds the gait period T = {T!r}; "
                f"use h = T / n for an integer n >= 1 (n >= 2 for Jacobi masters)"
            )
        ratio = T / h
        per_gait = round(ratio)
        if per_gait < 1 or abs(per_gait * h - T) > RATIO_TOLERANCE * T:
            raise Refusal(
                f"communication step size h = {h!r} refused: T / h = {ratio!r} is not an integer "
                f"(gait period T = {T!r}); use h = T / n for an integer n"
            )
        return per_gait

    def begin(self, t: float, h: float) -> tuple[bool, bool, int]:
        """Check step n = self.n; return (starts at a boundary, ends at one, gait index k it starts in).

        Nothing changes until :meth:`commit`, so a refused step can be retried.
        """
        if self.h is None:
            per_gait = self.check_step_size(h)
            start = self.start if self.start is not None else t
        else:
            if abs(h - self.h) > RATIO_TOLERANCE * self.h:
                raise Refusal(
                    f"communication step size changed from {self.h!r} to {h!r}: this FMU needs one "
                    f"constant step size h = T / n (canHandleVariableCommunicationStepSize = false)"
                )
            per_gait, start = self.per_gait, self.start
        expected = start + self.n * (self.h if self.h is not None else h)
        if abs(t - expected) > TIME_TOLERANCE * h:
            raise Refusal(
                f"expected currentCommunicationPoint = {expected!r} (step {self.n} of h = {h!r} from "
                f"t = {start!r}) but was {t!r}: steps must follow each other without gaps or repeats"
            )
        if self.h is None:
            self.h, self.per_gait, self.start = h, per_gait, start
        n = self.n
        return n % per_gait == 0, (n + 1) % per_gait == 0, n // per_gait

    def commit(self) -> None:
        self.n += 1

    def get_state(self) -> dict:
        return {"period": self.period, "start": self.start, "h": self.h, "per_gait": self.per_gait, "n": self.n}

    def set_state(self, s: dict) -> None:
        self.period = float(s["period"])
        self.start = None if s["start"] is None else float(s["start"])
        self.h = None if s["h"] is None else float(s["h"])
        self.per_gait = int(s["per_gait"])
        self.n = int(s["n"])


def log_text(msg: str) -> str:
    """Hosts format FMU log messages printf-style, so a bare '%' would eat the next characters."""
    return msg.replace("%", "%%")


class SlaveCore:
    """Variable values, lifecycle phase, error latch and safe FMI entry points for one slave.

    Composition, not a base class: pythonfmu picks the slave class of a script by inheritance depth,
    so each slave derives from Fmi2Slave directly.  The slave owns a :class:`SlaveCore` and hands it its variable table; the core registers every
    row with pythonfmu and stores the values in ``values`` (name -> value).
    """

    def __init__(self, slave: Fmi2Slave, table: list[VarSpec], model: str):
        self.slave = slave
        self.model = model
        self.table = table
        self.specs = {s.name: s for s in table}
        self.values: dict[str, Any] = {s.name: s.start for s in table}
        self.phase = INSTANTIATED
        self.failure: str | None = None  # latched refusal: every doStep is refused with it
        self.start_time: float | None = None
        for spec in table:
            slave.register_variable(make_variable(spec, self._getter(spec.name), self._setter(spec)))

    # -- variable access ------------------------------------------------------------------------
    def _getter(self, name: str) -> Callable[[], Any]:
        return lambda: self.values[name]

    def _setter(self, spec: VarSpec) -> Callable[[Any], None]:
        def setter(value: Any) -> None:
            if spec.is_output:
                self.latch(f"{spec.name} is an output of {self.model}; a master must not set it (tried {value!r})")
            elif spec.is_parameter and self.phase not in (INSTANTIATED, INITIALISING):
                self.latch(
                    f"parameter {spec.name} cannot be changed after initialisation "
                    f"(tried {value!r}, keeps {self.values[spec.name]!r}); set it before fmi2ExitInitializationMode"
                )
            else:
                # Inputs are range-checked when a doStep would use them, so that a master may set
                # them in any order; the value is stored as given so the refusal can name it.
                self.values[spec.name] = value

        return setter

    def get(self, name: str) -> Any:
        return self.values[name]

    def set_output(self, name: str, value: Any) -> None:
        self.values[name] = value

    def check_inputs(self) -> None:
        """Refuse the step if any Real input is NaN, infinite or out of range."""
        for spec in self.table:
            if spec.is_input:
                spec.check(self.values[spec.name])

    def check_parameters(self) -> None:
        for spec in self.table:
            if spec.is_parameter:
                spec.check(self.values[spec.name])

    # -- logging and errors ---------------------------------------------------------------------
    def log(self, msg: str, status: Fmi2Status = Fmi2Status.ok) -> None:
        self.slave.log(log_text(msg), status)

    def error(self, msg: str) -> None:
        self.log(f"{self.model}: {msg}", Fmi2Status.error)

    def latch(self, msg: str) -> None:
        """Log now and refuse every later doStep with the same message."""
        self.error(msg)
        if self.failure is None:
            self.failure = msg

    # -- lifecycle --------------------------------------------------------------------------------
    def enter_initialization(self) -> None:
        if self.phase != INSTANTIATED:
            self.latch(f"fmi2EnterInitializationMode called in phase '{self.phase}'")
        self.phase = INITIALISING

    def begin_step(self, t: float, h: float) -> None:
        """Refusals that do not depend on the model: latched failure, call order, bad inputs."""
        if self.failure is not None:
            raise Refusal(f"doStep refused, the instance failed earlier: {self.failure}")
        if self.phase in (INSTANTIATED, INITIALISING):
            raise Refusal(
                f"doStep at t = {t!r} called before initialisation finished (phase '{self.phase}'): "
                f"call fmi2EnterInitializationMode and fmi2ExitInitializationMode first"
            )
        if self.phase == TERMINATED:
            raise Refusal(f"doStep at t = {t!r} called after fmi2Terminate")
        self.check_inputs()

    def guarded(self, what: str, fn: Callable[[], Any], default: Any = None) -> Any:
        """Run fn; a Refusal or any unexpected exception becomes a logged error, never an escape."""
        try:
            return fn()
        except Refusal as e:
            self.error(str(e))
        except Exception as e:  # noqa: BLE001 - an escaping exception would be fmi2Fatal in pythonfmu
            self.latch(f"internal error in {what}: {type(e).__name__}: {e}")
        return default

    def get_values(self, vrs, kind: type, cast: Callable[[Any], Any], default: Any) -> list:
        """fmi2Get* without exceptions: a wrong value reference is logged, the host gets a default."""
        out = []
        for vr in vrs:
            var = self.slave.vars.get(vr)
            if not isinstance(var, kind):
                self.latch(f"value reference {vr} is not a {kind.__name__} variable of {self.model}")
                out.append(default)
                continue
            try:
                out.append(cast(var.getter()))
            except Exception as e:  # noqa: BLE001
                self.latch(f"internal error reading {var.name}: {type(e).__name__}: {e}")
                out.append(default)
        return out

    def set_values(self, vrs, values, kind: type) -> None:
        """fmi2Set* without exceptions: a wrong value reference is logged and latched."""
        for vr, value in zip(vrs, values):
            var = self.slave.vars.get(vr)
            if not isinstance(var, kind):
                self.latch(f"value reference {vr} is not a {kind.__name__} variable of {self.model} (tried {value!r})")
                continue
            self.guarded(f"setting {var.name}", lambda: var.setter(value))

    # -- FMU state --------------------------------------------------------------------------------
    def get_state(self) -> dict:
        return {"values": dict(self.values), "phase": self.phase, "failure": self.failure, "start_time": self.start_time}

    def set_state(self, s: dict) -> None:
        values = s["values"]
        unknown = set(values) - set(self.specs)
        if unknown:
            raise Refusal(f"FMU state holds unknown variable(s) {sorted(unknown)}: not a {self.model} state")
        self.values.update(values)
        self.phase = s["phase"]
        self.failure = s["failure"]
        self.start_time = s["start_time"]


def no_direct_feedthrough(root) -> None:
    """Outputs change only inside doStep, never when an input is set: declare no dependencies, so
    masters see no algebraic loop between the two FMUs (FMI 2.0 ModelStructure, dependencies="")."""
    for unknown in root.iter("Unknown"):
        unknown.set("dependencies", "")


def deep_copy_json(obj: Any) -> Any:
    """A state snapshot shares no list with the live instance (and is proven JSON-serialisable)."""
    return json.loads(json.dumps(obj))


def state_to_bytes(state: Any) -> bytes:
    return json.dumps(state).encode("utf-8")


def state_from_bytes(data: bytes) -> Any:
    """Never raises: a corrupt blob becomes a marker the slave refuses with a clear message."""
    try:
        return json.loads(bytes(data).decode("utf-8"))
    except Exception as e:  # noqa: BLE001
        return {"corrupt_state": f"{type(e).__name__}: {e}"}


class GuardedSlave:
    """The FMI plumbing both slaves share, every entry point guarded by ``self.core`` (a
    :class:`SlaveCore`): pythonfmu turns any exception into fmi2Fatal; SlaveCore logs a refusal and
    answers with an error status or a default instead.

    Mixed in before Fmi2Slave: ``class X(GuardedSlave, Fmi2Slave)``.  A slave sets ``MODEL`` (its
    model identifier, also the tag of its FMU state) and ``TABLE`` (its variable table: ``self.core``
    is made from it, with ``self.clock``, a :class:`GaitClock` until initialisation sets the
    period), and implements ``_exit_initialization()``, ``_gait_step(starts, ends, k)`` (the model's
    part of a doStep, see :meth:`_step`), ``_snapshot() -> dict`` (:meth:`state_of` its parts) and
    ``_restore(state)``.
    """

    MODEL: str
    TABLE: "list[VarSpec]"
    core: "SlaveCore"
    clock: GaitClock

    author = "hexgait"
    version = "1.0"
    # one gait step per T = 1 s by default, communication steps of T/2 (Jacobi delivers in time)
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=100.0, step_size=0.5)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.core = SlaveCore(self, self.TABLE, self.MODEL)
        self.clock = GaitClock(1.0)

    def get_real(self, vrs):
        return self.core.get_values(vrs, Real, float, 0.0)

    def get_integer(self, vrs):
        return self.core.get_values(vrs, Integer, int, 0)

    def get_boolean(self, vrs):
        return self.core.get_values(vrs, Boolean, bool, False)

    def set_real(self, vrs, values):
        self.core.set_values(vrs, values, Real)

    def set_integer(self, vrs, values):
        self.core.set_values(vrs, values, Integer)

    def set_boolean(self, vrs, values):
        self.core.set_values(vrs, values, Boolean)

    def to_xml(self, model_options=dict()):  # noqa: B006 - pythonfmu's signature
        root = super().to_xml(model_options)
        no_direct_feedthrough(root)
        return root

    # -- lifecycle ------------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.core.start_time = float(start_time)

    def enter_initialization_mode(self):
        self.core.guarded("fmi2EnterInitializationMode", self.core.enter_initialization)

    def exit_initialization_mode(self):
        self.core.guarded("fmi2ExitInitializationMode", self._exit_initialization)

    def terminate(self):
        self.core.phase = TERMINATED

    def gait_clock(self, period) -> GaitClock:
        """The gait clock for the gait_period parameter, started at the experiment's start time."""
        if not period > 0.0:
            raise Refusal(f"gait_period = {period!r} refused: it must be a positive number of seconds")
        clock = GaitClock(float(period))
        clock.start = self.core.start_time
        return clock

    def do_step(self, current_time, step_size):
        return bool(self.core.guarded("fmi2DoStep", lambda: self._step(current_time, step_size), False))

    def _step(self, t: float, h: float) -> bool:
        """The common refusals, then the model's ``_gait_step(starts, ends, k)`` (starts / ends: the
        step starts / ends at a gait boundary, k: the gait index it starts in); the clock moves on
        only if neither refuses."""
        self.core.begin_step(t, h)
        starts, ends, k = self.clock.begin(t, h)
        self._gait_step(starts, ends, k)
        self.clock.commit()
        return True

    # -- FMU state: plain JSON, tagged with the model --------------------------------------------
    def _get_fmu_state(self):
        return self.core.guarded("fmi2GetFMUstate", self._snapshot, {})

    def _set_fmu_state(self, state):
        self.core.guarded("fmi2SetFMUstate", lambda: self._restore(state))

    def state_of(self, **parts) -> dict:
        """The FMU state: model tag, version, core and clock, then the model's ``parts``, as a private copy."""
        return deep_copy_json(
            {"model": self.MODEL, "state_version": 1, "core": self.core.get_state(), "clock": self.clock.get_state(), **parts}
        )

    def checked_state(self, state) -> dict:
        """A private copy of a state saved by this model (else a Refusal naming what it is)."""
        if not isinstance(state, dict) or state.get("model") != self.MODEL or state.get("state_version") != 1:
            detail = state.get("corrupt_state") if isinstance(state, dict) else None
            raise Refusal(f"fmi2SetFMUstate refused: not a {self.MODEL} state{f' ({detail})' if detail else ''}")
        return deep_copy_json(state)

    @staticmethod
    def _fmu_state_to_bytes(state):
        return state_to_bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(state):
        return state_from_bytes(state)
