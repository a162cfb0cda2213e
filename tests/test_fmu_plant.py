"""HexapodPlant.fmu (both builds) is the in-process plant, output by output, on long random
commands, straight and turning, its FMU state carrying the world pose."""

from __future__ import annotations

import random

import pytest
from test_native_equivalence import random_commands

from plant_models import HexapodPlant
from scenarios.master import FmuInstance


@pytest.mark.parametrize("steps_per_gait,seed", [(1, 0), (2, 1)])
def test_plant_fmu_equals_in_process_plant_on_random_commands(fmus, steps_per_gait, seed):
    rng = random.Random(seed)
    params = {"hip_spacing": 12.0, "max_leglim": 10.0} if seed == 0 else {"hip_spacing": 9.5, "max_leglim": 7.0}
    ref = HexapodPlant(**params)
    h = 1.0 / steps_per_gait
    with FmuInstance(fmus["HexapodPlant"], "plant") as fmu:
        fmu.initialize({**params, "gait_period": 1.0})
        outputs = fmu.names("output")
        n = 0
        for k in range(1500):
            stance = [rng.random() < 0.6 for _ in range(6)]
            v_d = rng.choice([0.0, 1.0, 0.9, 0.4, 0.1, rng.random()])
            leg_ok = [rng.random() > 0.05 for _ in range(6)]
            fmu.set({**{f"p_{i + 1}": stance[i] for i in range(6)}, **{f"leg_ok_{i + 1}": leg_ok[i] for i in range(6)}, "v_d": v_d})
            for _ in range(steps_per_gait):
                fmu.do_step(n * h, h)
                n += 1
            ref.leg_ok = leg_ok
            res = ref.step(stance, v_d)
            got = fmu.get(outputs)
            want = {
                **{f"leglim_{i + 1}": v for i, v in enumerate(ref.leglim)},
                "x": ref.x,
                "dx": res.dx,
                "stable": res.stable,
                "falls": ref.falls,
                "steps": ref.steps,
                "lim_p": res.lim_p,
                "lim_l": res.lim_l,
                "legs_down": sum(ref.stance),
                "sply": res.sply,
                # the pose of a straight walk: world_x is x, exactly; no decision connected
                "world_x": ref.x,
                "world_y": 0.0,
                "heading": 0.0,
                "applied": -1,
            }
            assert got == want, f"gait step {k + 1}"
        assert ref.falls > 10 and ref.steps - ref.falls > 100  # both branches of Eq. 3 exercised


# -- turning: both plant FMUs walk the Python plant's pose, bit for bit ------------------------------


def _outputs(p: HexapodPlant, res) -> dict:
    return {
        **{f"leglim_{i + 1}": v for i, v in enumerate(p.leglim)},
        "x": p.x, "dx": res.dx, "stable": res.stable, "falls": p.falls, "steps": p.steps, "lim_p": res.lim_p,
        "lim_l": res.lim_l, "legs_down": sum(p.stance), "sply": res.sply,
        "world_x": p.world_x, "world_y": p.world_y, "heading": p.heading, "applied": -1,
    }


def _exact(values: dict) -> dict:
    return {k: v.hex() if isinstance(v, float) else v for k, v in values.items()}


def _drive(fmu: FmuInstance, commands, n0: int, steps_per_gait: int) -> list[dict]:
    """Feed (stance, v_d, turn, leg_ok) commands, one gait step each; outputs after each."""
    names, h, out = fmu.names("output"), 1.0 / steps_per_gait, []
    n = n0
    for stance, v_d, turn, leg_ok in commands:
        fmu.set({**{f"p_{i + 1}": stance[i] for i in range(6)}, **{f"leg_ok_{i + 1}": leg_ok[i] for i in range(6)},
                 "v_d": v_d, "turn": turn})
        for _ in range(steps_per_gait):
            fmu.do_step(n * h, h)
            n += 1
        out.append(_exact(fmu.get(names)))
    return out


@pytest.mark.parametrize("build", ["pythonfmu", "native"])
@pytest.mark.parametrize("steps_per_gait,seed", [(1, 3), (2, 4)])
def test_plant_fmus_walk_the_python_plants_pose_while_turning(fmus, native, build, steps_per_gait, seed):
    """1500 gait steps with random turn in [-1, 1] (exact 0 and ±1 included): every output, the
    world pose included, is the in-process plant's, bit for bit."""
    commands = list(random_commands(random.Random(seed), 1500, turning=True))
    ref = HexapodPlant()
    want = []
    for stance, v_d, turn, leg_ok in commands:
        ref.leg_ok = leg_ok
        want.append(_exact(_outputs(ref, ref.step(stance, v_d, turn))))
    path = (fmus if build == "pythonfmu" else native)["HexapodPlant"]
    with FmuInstance(path, "plant") as fmu:
        fmu.initialize({})
        got = _drive(fmu, commands, 0, steps_per_gait)
    for k, (g, w) in enumerate(zip(got, want)):
        assert g == w, f"{build}, gait step {k + 1}"
    assert abs(ref.heading) > 1.0 and abs(ref.world_y) > 1.0 and ref.falls > 10


@pytest.mark.parametrize("build", ["pythonfmu", "native"])
def test_plant_fmu_state_carries_the_pose(fmus, native, build):
    """Turn 200 steps, save; 100 steps (A); restore, 100 steps (B); a fresh instance from the
    serialized state, 100 steps (C): A == B == C, and the pose did move after the save."""
    rng = random.Random(9)
    commands = list(random_commands(rng, 400, turning=True))
    path = (fmus if build == "pythonfmu" else native)["HexapodPlant"]
    with FmuInstance(path, "plant") as fmu, FmuInstance(path, "plant2") as fresh:
        fmu.initialize({})
        saved_out = _drive(fmu, commands[:200], 0, 1)[-1]
        state = fmu.get_state()
        blob = fmu.serialize_state(state)
        a = _drive(fmu, commands[200:300], 200, 1)
        fmu.set_state(state)
        b = _drive(fmu, commands[200:300], 200, 1)
        fresh.initialize({"max_leglim": 7.0})  # different parameters: the state must override them
        fresh.set_state(fresh.deserialize_state(blob))
        c = _drive(fresh, commands[200:300], 200, 1)
        fmu.free_state(state)
    assert a == b == c
    assert float.fromhex(saved_out["heading"]) != 0.0
    assert {row["heading"] for row in a} != {saved_out["heading"]}, "the heading should keep changing after the save"
