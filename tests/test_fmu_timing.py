"""The timing protocol of DESIGN section 5: any master, same trajectory; bad step sizes refused."""

from __future__ import annotations

import pytest
from conftest_fmu import run_libcosim

from scenarios.master import CoupledSimulation, FmuCallError, FmuInstance, MasterError

GAIT_STEPS = 500


def trajectory(fmus, algorithm: str, steps_per_gait: int, v_d: float, gait_steps: int = GAIT_STEPS):
    sim = CoupledSimulation(fmus["GaitController"], fmus["HexapodPlant"], algorithm=algorithm, steps_per_gait=steps_per_gait)
    return sim.run(gait_steps, v_d=v_d).records


@pytest.mark.parametrize("v_d", [0.9, 0.4, 0.1])
def test_gauss_seidel_and_jacobi_give_the_same_trajectory_bit_for_bit(fmus, v_d):
    gs = trajectory(fmus, "gauss-seidel", 1, v_d)
    j2 = trajectory(fmus, "jacobi", 2, v_d)
    j4 = trajectory(fmus, "jacobi", 4, v_d)
    assert len(gs) == GAIT_STEPS
    key = lambda r: (r.p, r.leglim, r.x, r.dx, r.stable, r.falls, r.rule_count)  # noqa: E731
    assert [key(r) for r in gs] == [key(r) for r in j2] == [key(r) for r in j4]
    assert [r.t_ns for r in gs] == [k * 1_000_000_000 for k in range(1, GAIT_STEPS + 1)]
    # the bank network walks: the tail is all stable at dx = v_d (DESIGN 3 convergence)
    assert all(r.stable and abs(r.dx - v_d) < 1e-9 for r in gs[-50:])


@pytest.mark.parametrize("v_d", [0.9, 0.4, 0.1])
def test_libcosim_jacobi_gives_the_same_trajectory(fmus, v_d):
    ours = trajectory(fmus, "gauss-seidel", 1, v_d)
    theirs = run_libcosim(fmus, v_d, GAIT_STEPS, per_gait=2)
    assert len(theirs) == GAIT_STEPS
    assert [[list(r.p), list(r.leglim), r.x, r.dx, r.stable] for r in ours] == theirs


def test_jacobi_with_h_equal_T_is_refused_by_the_master(fmus):
    with pytest.raises(MasterError, match=r"Jacobi needs h <= T/2"):
        CoupledSimulation(fmus["GaitController"], fmus["HexapodPlant"], algorithm="jacobi", steps_per_gait=1)


def started(fmus, model: str) -> FmuInstance:
    f = FmuInstance(fmus[model], model.lower())
    f.initialize({"gait_period": 1.0})
    return f


@pytest.mark.parametrize("model", ["GaitController", "HexapodPlant"])
@pytest.mark.parametrize(
    "h,message",
    [
        (1.5, "communication step size h = 1.5 refused: it exceeds the gait period T = 1.0"),
        (0.4, "communication step size h = 0.4 refused: T / h = 2.5 is not an integer"),
        (0.0, "communication step size h = 0.0 refused: it must be positive and finite"),
        (-0.5, "communication step size h = -0.5 refused: it must be positive and finite"),
    ],
)
def test_step_sizes_that_break_the_protocol_are_refused_with_a_message(fmus, model, h, message):
    with started(fmus, model) as f:
        with pytest.raises(FmuCallError) as e:
            f.do_step(0.0, h)
        assert e.value.status == 2 and e.value.function == "fmi2DoStep"  # pythonfmu: False -> fmi2Discard
        assert any(message in line.message and line.status == 3 for line in f.log), [line.message for line in f.log]
        assert message in str(e.value)
        f.do_step(0.0, 0.5)  # nothing was consumed by the refusal: a good step size still works


@pytest.mark.parametrize("model", ["GaitController", "HexapodPlant"])
def test_skipped_repeated_or_changed_steps_are_refused(fmus, model):
    with started(fmus, model) as f:
        f.do_step(0.0, 0.5)
        with pytest.raises(FmuCallError, match=r"expected currentCommunicationPoint = 0.5 .* but was 1.0"):
            f.do_step(1.0, 0.5)
        with pytest.raises(FmuCallError, match=r"communication step size changed from 0.5 to 0.25"):
            f.do_step(0.5, 0.25)
        f.do_step(0.5, 0.5)


def test_controller_decides_at_boundaries_and_holds_in_between(fmus):
    """DESIGN 5: the decision shows from the end of the doStep that starts at k*T, held otherwise."""
    with started(fmus, "GaitController") as c:
        c.set({"v_d": 0.9})
        before = c.get(["decisions", "p_1"])
        assert before["decisions"] == 0
        c.do_step(0.0, 0.25)
        after_first = c.get(["decisions", "p_1", "p_2", "p_3", "p_4", "p_5", "p_6"])
        assert after_first["decisions"] == 1
        c.set({"leglim_1": 0.0, "leglim_3": 0.0})  # a changed input between boundaries is not read
        for n in (1, 2, 3):
            c.do_step(n * 0.25, 0.25)
            assert c.get(list(after_first)) == after_first
        c.do_step(1.0, 0.25)
        assert c.get(["decisions"])["decisions"] == 2


def test_plant_applies_the_command_in_the_step_that_ends_at_the_boundary(fmus):
    with started(fmus, "HexapodPlant") as p:
        p.set({"v_d": 0.5, **{f"p_{i}": i % 2 == 1 for i in range(1, 7)}})
        p.do_step(0.0, 0.5)
        assert p.get(["steps", "x"]) == {"steps": 0, "x": 0.0}
        p.do_step(0.5, 0.5)
        out = p.get(["steps", "x", "legs_down", "stable"])
        assert out["steps"] == 1 and out["legs_down"] == 3 and out["stable"]
