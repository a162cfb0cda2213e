"""Bad input, call order and FMU state: the native and the pythonfmu FMUs behave alike (issue 6).

Every test runs on both builds.  The refusal texts are asserted word for word on both (DESIGN 6:
a clear message that names the bad value).  The one difference is the status: pythonfmu 0.7.0 can
only return fmi2Discard from a refused doStep and fmi2OK from a refused setter or
exitInitializationMode (it latches the refusal and refuses the next doStep), while the native FMUs
return fmi2Error from the refused call itself, and latch too.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path

import pytest
from conftest_fmu import Pair, with_resource

from scenarios.master import FmuCallError, FmuInstance

FMI_DISCARD, FMI_ERROR = 2, 3
def refused(build_name: str, call, *args) -> str:
    """Run a call that must be refused; return the FMU's message text."""
    with pytest.raises(FmuCallError) as e:
        call(*args)
    want = FMI_ERROR if build_name == "native" else (FMI_DISCARD, FMI_ERROR)
    assert e.value.status == want if build_name == "native" else e.value.status in want
    return str(e.value)


def set_maybe_refused(build_name: str, fmu: FmuInstance, values: dict) -> None:
    """A setter the native FMU refuses at once and pythonfmu accepts (and latches)."""
    if build_name == "native":
        refused(build_name, fmu.set, values)
    else:
        fmu.set(values)


@pytest.mark.parametrize("model", ["GaitController", "HexapodPlant"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -0.1, 1.5])
def test_bad_v_d_is_refused_naming_the_value(each_build, model, bad):
    """DESIGN 6: v_d NaN, inf, -0.1, 1.5 -> error status and a message naming the value and range."""
    name, paths = each_build
    with FmuInstance(paths[model], "x") as fmu:
        fmu.initialize({})
        fmu.set({"v_d": bad})
        msg = refused(name, fmu.do_step, 0.0, 1.0)
        assert f"v_d = {bad!r} refused: must be a finite number in [0, 1]" in msg
        assert fmu.get(["v_d"])["v_d"] != 0.5  # stored as given, so the refusal can name it


def test_leglim_nan_is_refused(each_build):
    name, paths = each_build
    with FmuInstance(paths["GaitController"], "c") as fmu:
        fmu.initialize({}, {"v_d": 0.9})
        fmu.set({"leglim_3": math.nan})
        assert "leglim_3 = nan refused: must be a finite number in [0, 1]" in refused(name, fmu.do_step, 0.0, 1.0)
        # Corrected, the step goes through (the input check latches nothing).
        fmu.set({"leglim_3": 0.5})
        fmu.do_step(0.0, 1.0)


@pytest.mark.parametrize("model", ["GaitController", "HexapodPlant"])
def test_do_step_before_initialisation(each_build, model):
    name, paths = each_build
    with FmuInstance(paths[model], "x") as fmu:
        msg = refused(name, fmu.do_step, 0.0, 1.0)
        assert "doStep at t = 0.0 called before initialisation finished (phase 'instantiated')" in msg


@pytest.mark.parametrize("model,param,value,keeps", [("GaitController", "gait_period", 2.0, "1.0"), ("HexapodPlant", "max_leglim", 5.0, "10.0")])
def test_parameter_set_after_initialisation(each_build, model, param, value, keeps):
    name, paths = each_build
    with FmuInstance(paths[model], "x") as fmu:
        fmu.initialize({}, {"v_d": 0.5})
        set_maybe_refused(name, fmu, {param: value})
        msg = refused(name, fmu.do_step, 0.0, 1.0)
        assert f"parameter {param} cannot be changed after initialisation (tried {value!r}, keeps {keeps})" in msg
        assert fmu.get([param])[param] == float(keeps)


@pytest.mark.parametrize(
    "h,text",
    [
        (2.0, "communication step size h = 2.0 refused: it exceeds the gait period T = 1.0"),
        (0.3, "communication step size h = 0.3 refused: T / h = 3.3333333333333335 is not an integer"),
        (0.0, "communication step size h = 0.0 refused: it must be positive and finite"),
        (-0.5, "communication step size h = -0.5 refused: it must be positive and finite"),
    ],
)
def test_step_sizes_that_break_the_protocol(each_build, h, text):
    """DESIGN 5: h > T, T/h not an integer, h <= 0 are refused, never silently mis-simulated."""
    name, paths = each_build
    for model in ("GaitController", "HexapodPlant"):
        with FmuInstance(paths[model], "x") as fmu:
            fmu.initialize({}, {"v_d": 0.5})
            assert text in refused(name, fmu.do_step, 0.0, h)


def test_gaps_and_changed_step_size(each_build):
    name, paths = each_build
    with FmuInstance(paths["HexapodPlant"], "p") as fmu:
        fmu.initialize({}, {"v_d": 0.5})
        fmu.do_step(0.0, 0.5)
        assert "expected currentCommunicationPoint = 0.5" in refused(name, fmu.do_step, 1.0, 0.5)
        assert "communication step size changed from 0.5 to 0.25" in refused(name, fmu.do_step, 0.5, 0.25)
        fmu.do_step(0.5, 0.5)  # the right call still works


def _bank_with_nan(src: Path) -> bytes:
    with zipfile.ZipFile(src) as z:
        bank = json.loads(z.read("resources/gait_bank.json"))
    bank["networks"][1]["weights"][2][4] = math.nan
    return json.dumps(bank).encode()


@pytest.mark.parametrize(
    "case,text",
    [
        ("missing", "weights resource gait_bank.json is missing (looked for "),
        ("not json", "gait_bank.json is corrupt: not valid JSON (Expecting value: line 1 column 1 (char 0))"),
        ("not a bank", "weights resource is corrupt: "),
        ("nan weight", "weights resource is corrupt: "),
    ],
)
def test_corrupt_or_missing_weights_resource(each_build, tmp_path, case, text):
    """DESIGN 6: a broken resource gives an error status and a message, never a crash."""
    name, paths = each_build
    src = paths["GaitController"]
    content = {"missing": None, "not json": b"#!corrupt", "not a bank": b'{"format": "something else"}', "nan weight": _bank_with_nan(src)}[case]
    broken = with_resource(src, tmp_path / "GaitController.fmu", content)
    with FmuInstance(broken, "c") as fmu:
        try:
            fmu.initialize({}, {"v_d": 0.5})
            assert name == "pythonfmu", "the native FMU must refuse fmi2ExitInitializationMode"
        except FmuCallError as e:
            assert name == "native" and e.status == FMI_ERROR
            assert text in str(e)
        msg = refused(name, fmu.do_step, 0.0, 1.0)
        assert "doStep refused, the instance failed earlier: " in msg and text in msg
        if case == "nan weight":
            assert "networks[1]" in msg and "weight row 3" in msg


def _run(pair: Pair, n: int) -> list:
    return [json.dumps(s, sort_keys=True) for s in pair.step(n)]


@pytest.mark.parametrize("learning", [False, True])
def test_state_round_trip(each_build, learning):
    """Run 100, save, run 100, restore, run 100: identical; serialised into a fresh pair: identical
    (with learning on, the state carries the network, the RNG and the pending decision)."""
    _name, paths = each_build
    params = {"learning": learning, "seed": 3}
    pair = Pair(paths, controller_parameters=params, v_d=0.4)
    fresh = Pair(paths, controller_parameters={"learning": learning, "seed": 4}, v_d=0.4, names=("c2", "p2"))
    try:
        _run(pair, 100)
        saved = (pair.c.get_state(), pair.p.get_state(), pair.n)
        blobs = (pair.c.serialize_state(saved[0]), pair.p.serialize_state(saved[1]))
        first = _run(pair, 100)
        pair.c.set_state(saved[0])
        pair.p.set_state(saved[1])
        pair.n = saved[2]
        assert _run(pair, 100) == first
        fresh.c.set_state(fresh.c.deserialize_state(blobs[0]))
        fresh.p.set_state(fresh.p.deserialize_state(blobs[1]))
        fresh.n = saved[2]
        assert _run(fresh, 100) == first
        pair.c.free_state(saved[0])
        pair.p.free_state(saved[1])
    finally:
        pair.close()
        fresh.close()


def test_reset_returns_to_the_start(each_build):
    _name, paths = each_build
    pair = Pair(paths, v_d=0.9)
    try:
        start = _run(pair, 30)
        pair.c.reset()
        pair.p.reset()
        pair.n = 0
        pair.initialize({})
        assert _run(pair, 30) == start
    finally:
        pair.close()


def test_native_refuses_foreign_state_bytes(native):
    """A state blob of the other model, a truncated or a corrupted one is refused with a message.

    One instance at a time: fmpy's logger proxy sends every message to the callback of the
    instance created last, so a second live instance would swallow this one's log lines."""
    with FmuInstance(native["HexapodPlant"], "p") as plant:
        plant.initialize({}, {"v_d": 0.9})
        plant.do_step(0.0, 1.0)
        plant_blob = plant.serialize_state(plant.get_state())
        assert "not a serialised HexapodPlant state" in refused("native", plant.deserialize_state, plant_blob[:-1])
        corrupt = bytearray(plant_blob)
        corrupt[0] ^= 0xFF
        assert "HEXGAIT-STATE-1" in refused("native", plant.deserialize_state, bytes(corrupt))
    with FmuInstance(native["GaitController"], "c") as ctl:
        ctl.initialize({}, {"v_d": 0.9})
        assert "not a serialised GaitController state of this build" in refused("native", ctl.deserialize_state, plant_blob)
