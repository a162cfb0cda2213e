"""The native C FMUs compute what the Python models compute, bit for bit (issue 6 point 2).

- HexapodPlant.fmu (C) against ``plant_models.HexapodPlant`` on long random command sequences,
  straight and turning (random turn in [-1, 1] with exact 0 and ±1), output by output, the world
  pose included (paper Eq. 2-6 and the turning step).
- GaitController.fmu (C) against ``gait_controller`` (nearest bank network, RBFNetwork.output,
  Eq. 10; reward Eq. 13) on long random inputs, and against the pythonfmu GaitController.fmu fed
  the very same inputs.
- The coupled native pair against the coupled pythonfmu pair under the fmpy master, Gauss-Seidel
  h = T and Jacobi h = T/2, T/4 (DESIGN 5), at the paper's speeds.

Floats are compared with ``float.hex``: equal means the same double, sign of zero included.
"""

from __future__ import annotations

import math
import random

import pytest
from conftest_fmu import TEST_SPEEDS, with_bank

from gait_controller.core.bank import NetworkRecord, load_bank, save_bank
from gait_controller.core.learner import PAPER
from gait_controller.core.network import RBFNetwork
from gait_controller.core.reward import reward
from plant_models import HexapodPlant
from scenarios.master import CoupledSimulation, FmuInstance

LEGS = range(1, 7)


def same(a, b) -> bool:
    """Bit-for-bit equality of two outputs (floats by their exact hex form)."""
    if isinstance(a, float) or isinstance(b, float):
        return float(a).hex() == float(b).hex()
    return a == b


def assert_same_outputs(got: dict, want: dict, where: str) -> None:
    bad = {k: (got[k], want[k]) for k in want if not same(got[k], want[k])}
    assert not bad, f"{where}: native differs from Python in {bad}"


# -- the plant --------------------------------------------------------------------------------------


def random_commands(rng: random.Random, steps: int, turning: bool = False):
    """Commands that walk: of up to four random stance sets the first the Python plant finds stable
    is taken (else the last), so the run covers long stable stretches *and* falls; v_d is random
    (with exact 0, 1 and tiny values), and now and then a leg cannot bear load.  ``turning``: turn
    is random in [-1, 1], exact 0 and ±1 included (else always 0)."""
    probe = HexapodPlant()
    for n in range(steps):
        v_d = rng.choice([rng.random(), rng.random(), 0.0, 1.0, 1e-9, round(rng.random(), 1)])
        turn = rng.choice([rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.0, 1.0, -1.0, round(rng.uniform(-1.0, 1.0), 1)]) if turning else 0.0
        leg_ok = [rng.random() > 0.05 for _ in LEGS]
        probe.leg_ok = leg_ok
        for _try in range(4):
            stance = [rng.random() < 0.6 for _ in LEGS]
            saved = probe.get_state()
            res = probe.step(stance, v_d, turn)
            if res.stable:
                break
            probe.restore_state(saved)
        yield stance, v_d, turn, leg_ok


def plant_outputs(p: HexapodPlant, res) -> dict:
    out = {f"leglim_{i}": v for i, v in zip(LEGS, p.leglim)}
    out.update(x=p.x, dx=res.dx, stable=res.stable, falls=p.falls, steps=p.steps, lim_p=res.lim_p, lim_l=res.lim_l,
               legs_down=sum(p.stance), sply=res.sply, world_x=p.world_x, world_y=p.world_y, heading=p.heading)
    return out


@pytest.mark.parametrize("hip_spacing,max_leglim,seed,turning",
                         [(12.0, 10.0, 1, False), (7.5, 3.3, 2, False), (12.0, 10.0, 3, True), (7.5, 3.3, 4, True)])
def test_native_plant_equals_python_plant_bit_for_bit(native, hip_spacing, max_leglim, seed, turning):
    """Eq. 2-6 and the turning step: 3000 random gait steps, every output (the pose included)
    equal after every step."""
    rng = random.Random(seed)
    ref = HexapodPlant(hip_spacing, max_leglim)
    fmu = FmuInstance(native["HexapodPlant"], "plant")
    try:
        fmu.initialize({"hip_spacing": hip_spacing, "max_leglim": max_leglim})
        names = fmu.names("output")
        stable_steps = 0
        sides = set()
        for n, (stance, v_d, turn, leg_ok) in enumerate(random_commands(rng, 3000, turning)):
            fmu.set({**{f"p_{i}": s for i, s in zip(LEGS, stance)}, **{f"leg_ok_{i}": ok for i, ok in zip(LEGS, leg_ok)},
                     "v_d": v_d, "turn": turn})
            fmu.do_step(float(n), 1.0)
            ref.leg_ok = leg_ok
            res = ref.step(stance, v_d, turn)
            stable_steps += res.stable
            if res.stable and res.dx > 0.0:
                sides.add("left" if res.d_right > res.d_left else "right" if res.d_left > res.d_right else "straight")
            assert_same_outputs(fmu.get(names), plant_outputs(ref, res), f"gait step {n + 1}")
        assert 500 < stable_steps < 2900, f"the sequence should mix walking and falling, got {stable_steps} stable steps"
        assert ref.x > 0.0
        if turning:  # both turns and straight steps walked, and the heading wandered far
            assert sides == {"left", "right", "straight"} and ref.world_x != ref.x and abs(ref.world_y) > 1.0
        else:
            assert ref.pose == (ref.x, 0.0, 0.0)
    finally:
        fmu.close()


# -- the controller -----------------------------------------------------------------------------------


def random_bank(path, rng: random.Random) -> list[NetworkRecord]:
    """Networks with many overlapping rules (centres in and a little beyond [0, 1], weights in
    [-1, 1]) at a speed grid with ties: a harder test of Eq. 10 than a trained bank alone."""
    records = []
    for v_d in (0.05, 0.25, 0.5, 0.75, 1.0):
        n = rng.randint(5, 80)
        centres = [[rng.uniform(-0.1, 1.1) for _ in LEGS] for _ in range(n)]
        weights = [[rng.uniform(-1.0, 1.0) for _ in LEGS] for _ in range(n)]
        records.append(NetworkRecord(RBFNetwork(centres, weights), v_d, 0, 100, True, PAPER))
    save_bank(records, path)
    return records


def random_inputs(rng: random.Random, bank: list[NetworkRecord], steps: int):
    """Controller inputs: leglim near a rule centre half of the time (so rules fire), v_d random or
    on the grid or at grid midpoints (ties), stable/dx random."""
    for _ in range(steps):
        v_d = rng.choice([rng.random(), rng.choice(bank).v_d, 0.0, 1.0, (bank[0].v_d + bank[1].v_d) / 2])
        if rng.random() < 0.5:
            net = rng.choice(bank).network
            c = rng.choice(net.centres)
            x = [min(1.0, max(0.0, v + rng.gauss(0.0, 0.05))) for v in c]
        else:
            x = [rng.choice([rng.random(), 1.0, 0.0]) for _ in LEGS]
        stable = rng.random() < 0.7
        dx = rng.choice([0.0, rng.random(), v_d])
        yield v_d, x, stable, dx


def reference_controller(bank: list[NetworkRecord]):
    """What the pythonfmu controller does with learning = false, written from gait_controller."""
    bank = sorted(bank, key=lambda r: r.v_d)
    last = None

    def decide(k, v_d, x, stable, dx):
        nonlocal last
        out = {}
        if last is not None:
            out["reward"] = reward(stable, dx, last[0], last[1])
        if v_d == 0.0:
            stance, rules = (True,) * 6, 0
        else:
            net = min(bank, key=lambda r: abs(r.v_d - v_d)).network
            stance, rules = net.output(x), net.rule_count
        last = (v_d, stance)
        out.update({f"p_{i}": s for i, s in zip(LEGS, stance)}, rule_count=rules, decisions=k + 1)
        return out

    return decide


def drive_controller(path, inputs, h_per_gait: int = 1):
    """Outputs of a controller FMU after each gait boundary, for a list of inputs."""
    fmu = FmuInstance(path, "controller")
    try:
        fmu.initialize({})
        names = fmu.names("output")
        out = []
        n = 0
        h = 1.0 / h_per_gait
        for v_d, x, stable, dx in inputs:
            fmu.set({"v_d": v_d, **{f"leglim_{i}": v for i, v in zip(LEGS, x)}, "stable": stable, "dx": dx})
            for _ in range(h_per_gait):
                fmu.do_step(n * h, h)
                n += 1
            out.append(fmu.get(names))
        return out
    finally:
        fmu.close()


@pytest.fixture(scope="module")
def random_bank_fmu(native, tmp_path_factory):
    """The session's native controller playing a random bank (the resource swapped: the binary
    reads its bank when instantiated)."""
    d = tmp_path_factory.mktemp("random_bank")
    records = random_bank(d / "bank.json", random.Random(7))
    return with_bank(native["GaitController"], d / "GaitController.fmu", d / "bank.json"), records


def test_native_controller_equals_network_output_random_bank(random_bank_fmu):
    """Eq. 10 and the bank's nearest-network rule on 3000 random inputs: strokes, rule_count,
    decisions and the Eq. 13 reward all equal, bit for bit."""
    path, records = random_bank_fmu
    rng = random.Random(11)
    inputs = list(random_inputs(rng, records, 3000))
    ref = reference_controller(records)
    fired = 0
    for k, (got, inp) in enumerate(zip(drive_controller(path, inputs), inputs)):
        want = ref(k, *inp)
        got = {key: got[key] for key in want}
        assert_same_outputs(got, want, f"decision {k + 1}")
        fired += any(got[f"p_{i}"] for i in LEGS) and not all(got[f"p_{i}"] for i in LEGS)
    assert fired > 500, "too few inputs made rules fire: the test would not test Eq. 10"


def test_native_controller_equals_network_output_trained_bank(native, fmus):
    """The trained bank the FMUs carry (speeds 0.1, 0.4, 0.9), 2000 random inputs, h = T/2."""
    records = load_bank(fmus["bank"])
    assert sorted(r.v_d for r in records) == sorted(TEST_SPEEDS)
    inputs = list(random_inputs(random.Random(5), records, 2000))
    ref = reference_controller(records)
    for k, (got, inp) in enumerate(zip(drive_controller(native["GaitController"], inputs, h_per_gait=2), inputs)):
        want = ref(k, *inp)
        assert_same_outputs({key: got[key] for key in want}, want, f"decision {k + 1}")


def test_native_controller_equals_pythonfmu_controller(native, fmus):
    """The same 1500 random inputs into both GaitController builds: every output equal."""
    records = load_bank(fmus["bank"])
    inputs = list(random_inputs(random.Random(9), records, 1500))
    py = drive_controller(fmus["GaitController"], inputs)
    nat = drive_controller(native["GaitController"], inputs)
    for k, (a, b) in enumerate(zip(nat, py)):
        assert set(a) == set(b)
        assert_same_outputs(a, b, f"decision {k + 1}")


# -- the coupled pair -----------------------------------------------------------------------------------


@pytest.mark.parametrize("v_d", [0.9, 0.4, 0.1])
def test_native_pair_equals_pythonfmu_pair(native, fmus, v_d):
    """DESIGN 5: 500 gait steps, Gauss-Seidel h = T and Jacobi h = T/2, T/4, native and pythonfmu
    pairs (and the mixed pair) give identical records: strokes, leglim, x, dx, falls, rule_count."""
    runs = {}
    pairs = {
        "python": (fmus["GaitController"], fmus["HexapodPlant"]),
        "native": (native["GaitController"], native["HexapodPlant"]),
        "mixed": (native["GaitController"], fmus["HexapodPlant"]),
    }
    for name, (c, p) in pairs.items():
        for alg, spg in (("gauss-seidel", 1), ("jacobi", 2), ("jacobi", 4)):
            if name != "native" and spg == 4:
                continue  # keeps the test fast; the native T/4 run is compared with the rest
            runs[(name, alg, spg)] = CoupledSimulation(c, p, algorithm=alg, steps_per_gait=spg).run(gait_steps=500, v_d=v_d).records
    base = runs[("python", "gauss-seidel", 1)]
    assert base[-1].x > 0.5 * 500 * v_d * 10, "the trained bank should walk"
    for key, records in runs.items():
        assert len(records) == 500
        for a, b in zip(records, base):
            assert a.p == b.p and a.stable == b.stable and a.falls == b.falls and a.rule_count == b.rule_count, (key, a.k)
            assert all(same(u, v) for u, v in zip(a.leglim + (a.x, a.dx), b.leglim + (b.x, b.dx))), (key, a.k)


# -- knife edges: cases where one ulp decides the stroke ---------------------------------------------


def knife_edge_bank(path, rng: random.Random, cases: int = 600):
    """Networks built so that the last bit of the C arithmetic decides the output, one network per
    case at its own v_d, with the input that puts it on the edge:

    - sign cases: two active rules whose weighted activations cancel to a few ulps,
      w2 = -w1 * a1 / a2 moved 0-2 ulps, so each leg's sum sum_i w_ij a_i is a rounding residue
      whose sign follows every ulp of a1 and a2;
    - floor cases: one rule and an input whose activation is the double nearest above or below the
      0.78 floor of Eq. 10.

    A C build that summed |x - c| in another order, multiplied by 1/6 instead of dividing by 6, or
    fused a multiply-add would give other strokes here (random inputs almost never show it).
    """
    records, inputs = [], []
    for i in range(cases):
        v_d = (i + 1) / cases
        c1 = [rng.uniform(0.25, 0.75) for _ in LEGS]
        x = [min(1.0, max(0.0, v + rng.uniform(-0.05, 0.05))) for v in c1]
        if i % 3:
            c2 = [v + rng.uniform(-0.05, 0.05) for v in c1]
            net = RBFNetwork([c1, c2], [[0.0] * 6, [0.0] * 6])
            a1, a2 = net.raw_activations(x)
            w1 = [rng.uniform(-1.0, 1.0) for _ in LEGS]
            w2 = []
            for w in w1:  # cancel, then move a few ulps off zero: the sign is then the rounding's
                v = -w * a1 / a2
                for _ in range(rng.randint(0, 2)):
                    v = math.nextafter(v, rng.choice([-math.inf, math.inf]))
                w2.append(v)
            net = RBFNetwork([c1, c2], [w1, w2])
        else:
            # Walk x_1 away from the centre until the activation crosses the floor, then keep the
            # two doubles on either side of the crossing (alternately).
            net = RBFNetwork([c1], [[1.0] * 6])
            x = [c1[0]] + [v + rng.choice([-0.2, 0.2]) + rng.uniform(-1e-3, 1e-3) for v in c1[1:]]  # sum of the rest ~1.0
            step = 1e-3 if c1[0] < 0.5 else -1e-3  # towards the far end: the crossing is ~0.32 away
            while net.raw_activations(x)[0] > 0.78:
                x[0] += step
            lo, hi = c1[0], x[0]
            for _ in range(80):  # bisect to adjacent doubles
                mid = (lo + hi) / 2
                if mid in (lo, hi):
                    break
                x[0] = mid
                if net.raw_activations(x)[0] > 0.78:
                    lo = mid
                else:
                    hi = mid
            x[0] = lo if i % 2 else hi
        records.append(NetworkRecord(net, v_d, 0, 100, True, PAPER))
        inputs.append((v_d, list(x), True, 0.0))
    save_bank(records, path)
    return records, inputs


def test_native_controller_on_knife_edges(native, tmp_path):
    """Eq. 10 to the last bit: strokes equal where one ulp of an activation decides them."""
    records, inputs = knife_edge_bank(tmp_path / "bank.json", random.Random(5))
    path = with_bank(native["GaitController"], tmp_path / "GaitController.fmu", tmp_path / "bank.json")
    ref = reference_controller(records)
    mixed = 0
    for k, (got, inp) in enumerate(zip(drive_controller(path, inputs), inputs)):
        want = ref(k, *inp)
        assert_same_outputs({key: got[key] for key in want}, want, f"knife-edge case {k + 1}")
        strokes = [want[f"p_{i}"] for i in LEGS]
        mixed += any(strokes) and not all(strokes)
    assert mixed > 120, "the sign cases should give mixed strokes"
