"""Bad input gets a clear FMI log message and a failure status, never silent use (DESIGN 6).

pythonfmu 0.7.0 reports a refused doStep as fmi2Discard (a Python slave cannot return fmi2Error
without being destroyed: any exception becomes fmi2Fatal); the log line itself has status fmi2Error.
"""

from __future__ import annotations

import json
import zipfile

import pytest

from scenarios.master import CoupledSimulation, FmuCallError, FmuInstance, Observer

DISCARD, ERROR = 2, 3


def started(fmus, model, **params):
    f = FmuInstance(fmus[model], model.lower())
    f.initialize(params)
    return f


def refused(f: FmuInstance, message: str, t: float = 0.0, h: float = 1.0) -> FmuCallError:
    with pytest.raises(FmuCallError) as e:
        f.do_step(t, h)
    assert e.value.status == DISCARD
    assert any(message in line.message and line.status == ERROR for line in f.log), [line.message for line in f.log]
    assert message in str(e.value)
    return e.value


@pytest.mark.parametrize("model", ["GaitController", "HexapodPlant"])
@pytest.mark.parametrize(
    "value,text",
    [(float("nan"), "nan"), (float("inf"), "inf"), (-0.1, "-0.1"), (1.5, "1.5")],
)
def test_bad_v_d_is_refused_and_named(fmus, model, value, text):
    with started(fmus, model) as f:
        f.set({"v_d": value})
        refused(f, f"v_d = {text} refused: must be a finite number in [0, 1]")
        f.set({"v_d": 0.5})
        f.do_step(0.0, 1.0)  # the refused step was not consumed; a good value goes on


def test_nan_leglim_is_refused_and_named(fmus):
    with started(fmus, "GaitController") as f:
        f.set({"v_d": 0.4, "leglim_3": float("nan")})
        refused(f, "leglim_3 = nan refused: must be a finite number in [0, 1]")


def test_nan_dx_is_refused(fmus):
    with started(fmus, "GaitController", learning=True) as f:
        f.set({"v_d": 0.4, "dx": float("nan")})
        refused(f, "dx = nan refused")


@pytest.mark.parametrize("model", ["GaitController", "HexapodPlant"])
def test_do_step_before_initialisation_is_refused(fmus, model):
    with FmuInstance(fmus[model], "early") as f:
        refused(f, "doStep at t = 0.0 called before initialisation finished (phase 'instantiated')")


def test_parameter_set_after_initialisation_is_refused_and_latched(fmus):
    with started(fmus, "GaitController", seed=3) as f:
        f.set({"v_d": 0.4})
        f.do_step(0.0, 1.0)
        f.set({"seed": 5})
        msg = "parameter seed cannot be changed after initialisation (tried 5, keeps 3)"
        assert any(msg in line.message and line.status == ERROR for line in f.log)
        assert f.get(["seed"]) == {"seed": 3}  # never silently used
        refused(f, "doStep refused, the instance failed earlier: " + msg, t=1.0)
        refused(f, msg, t=1.0)  # latched until reset
        f.reset()
        f.initialize({"seed": 5}, {"v_d": 0.4})
        f.do_step(0.0, 1.0)


def test_plant_parameter_set_after_initialisation_is_refused(fmus):
    with started(fmus, "HexapodPlant") as f:
        f.set({"max_leglim": 5.0})
        refused(f, "parameter max_leglim cannot be changed after initialisation (tried 5.0, keeps 10.0)")


@pytest.mark.parametrize(
    "model,params,message",
    [
        ("GaitController", {"gait_period": -1.0}, "gait_period = -1.0 refused: must be a finite number >= 0"),
        ("GaitController", {"gait_period": 0.0}, "gait_period = 0.0 refused: it must be a positive number of seconds"),
        ("HexapodPlant", {"max_leglim": 0.0}, "max_leglim must be positive, got 0.0"),
        ("HexapodPlant", {"hip_spacing": float("nan")}, "hip_spacing = nan refused"),
    ],
)
def test_bad_parameters_are_refused_at_initialisation(fmus, model, params, message):
    with started(fmus, model, **params) as f:
        assert any(message in line.message for line in f.errors())  # logged at exitInitializationMode
        refused(f, message)


def test_setting_an_output_is_refused(fmus):
    with started(fmus, "GaitController") as f:
        f.set({"p_1": False})
        refused(f, "p_1 is an output of GaitController; a master must not set it")


def with_bank(fmus, tmp_path, content: bytes | None):
    """A copy of GaitController.fmu whose gait_bank.json is replaced (or removed when None)."""
    out = tmp_path / "GaitController.fmu"
    with zipfile.ZipFile(fmus["GaitController"]) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            if item.filename == "resources/gait_bank.json":
                if content is not None:
                    dst.writestr(item, content)
            else:
                dst.writestr(item, src.read(item))
    return out


@pytest.mark.parametrize(
    "content,message",
    [
        (None, "weights resource gait_bank.json is missing"),
        (b'{"format": "hexgait.bank", "networks": [', "is corrupt: not valid JSON"),
        (json.dumps({"format": "hexgait.bank", "format_version": 1, "networks": []}).encode(), "'networks' must be a non-empty list"),
        (b"PK\x03\x04 not a bank", "is corrupt: not valid JSON"),
    ],
)
def test_missing_or_corrupt_weights_resource_is_refused(fmus, tmp_path, content, message):
    path = with_bank(fmus, tmp_path, content)
    with FmuInstance(path, "broken") as f:
        f.initialize({}, {"v_d": 0.4})
        assert any(message in line.message for line in f.errors())
        refused(f, message)


def test_corrupt_weights_inside_a_valid_bank_are_named(fmus, tmp_path):
    bank = json.loads(fmus["bank"].read_text())
    bank["networks"][1]["weights"][0][2] = "NaN"
    path = with_bank(fmus, tmp_path, json.dumps(bank).encode())
    with FmuInstance(path, "broken") as f:
        f.initialize({}, {"v_d": 0.4})
        refused(f, "networks[1]: weight row 1 holds a non-finite or non-numeric value 'NaN'")


def test_master_reports_which_fmu_refused_and_still_finishes_its_observers(fmus):
    class Seen(Observer):
        def __init__(self):
            self.error = None
            self.lines = []

        def log_message(self, sim, line):
            self.lines.append(line)

        def simulation_finished(self, sim, t_ns, error):
            self.error = error
            self.t_ns = t_ns

    seen = Seen()
    sim = CoupledSimulation(fmus["GaitController"], fmus["HexapodPlant"], observers=[seen])
    with pytest.raises(FmuCallError, match=r"controller: fmi2DoStep failed with status 2 \(discard\) at t = 0.0: GaitController: v_d = 1.5 refused"):
        sim.run(10, v_d=1.5)
    assert isinstance(seen.error, FmuCallError) and seen.t_ns == 0
    assert [line.instance for line in seen.lines if "v_d = 1.5" in line.message] == ["controller"]

    def schedule(n, t_ns):
        return {"v_d": 0.4 if n < 5 else float("nan")}

    with pytest.raises(FmuCallError, match=r"at t = 5.0: GaitController: v_d = nan refused"):
        sim.run(10, inputs=schedule)
