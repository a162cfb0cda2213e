"""Turn changes with a rear leg lost, over many random walks: falls, standing stuck, steps to strides.

Each walk (seeded, so a run is repeatable): leg 3 or 4 is lost at a random gait step 60-120 of a
straight walk at v_d 0.25, 0.3 or 0.5; 30 more straight steps (the loss segment, not counted), then
8 segments of 30 steps, each at a turn drawn from 0, ±0.25, ±0.5, ±1 (never the previous one).
The controller plays the default bank with the look-ahead policy against the Python plant, one
decision per gait step; ``--python`` plays the in-process Python policy instead of the native
controller FMU (the same decisions, bit for bit; about 20 times slower).

Per turn segment: the falls (and which rule's step fell: a probe R10, a brace...); *steps to
strides*, the step from which every step of the segment is good (σ = 1) at the speed and turn
the controller commands (1 = at once; "never" when its last step is not), the figure of
tests/test_policy_turning.py; and *at the turn*, the same with the turn commanded equal to the
turn asked (±1 counts as ±0.5, T2's cap with a rear leg lost).

    python -m benchmarks.rear_leg_turns [--build-dir DIR] [--walks 100] [--seed 1000] [--python] [--json]
"""

from __future__ import annotations

import argparse
import json
import random
import sys
from pathlib import Path

TURNS = (0.0, 0.25, -0.25, 0.5, -0.5, 1.0, -1.0)
SEGMENTS = 8
SEGMENT_STEPS = 30
SOURCES = {0: "stand", 1: "network", 2: "plan", 3: "recover", 4: "brace", 5: "probe"}


def draw(seed: int):
    """(leg, step it is lost at, v_d, [turn per segment]) of walk ``seed``."""
    r = random.Random(seed)
    leg, at, v = r.choice((3, 4)), r.randint(60, 120), r.choice((0.25, 0.3, 0.5))
    turns, last = [], 0.0
    for _ in range(SEGMENTS):
        last = r.choice([k for k in TURNS if k != last])
        turns.append(last)
    return leg, at, v, turns


class NativeController:
    """The native controller FMU at ``path``, one doStep per gait step: ``decide`` sets the
    inputs, steps and returns (stance, v_cmd, turn_cmd, decided_by)."""

    def __init__(self, path: Path):
        self.path = path
        self.fmu = None

    def reset(self):
        from scenarios.master import FmuInstance

        self.close()
        self.fmu = FmuInstance(self.path, "controller")
        self.fmu.initialize({})
        self.names = self.fmu.names("output")
        self.k = 0

    def decide(self, v_d, leglim, stable, dx, turn):
        self.fmu.set({"v_d": v_d, "turn": turn, **{f"leglim_{j + 1}": x for j, x in enumerate(leglim)}, "stable": stable, "dx": dx})
        self.fmu.do_step(float(self.k), 1.0)
        self.k += 1
        got = self.fmu.get(self.names)
        return tuple(got[f"p_{j}"] for j in range(1, 7)), got["v_cmd"], got["turn_cmd"], int(got["decided_by"])

    def close(self):
        if self.fmu is not None:
            self.fmu.close()
            self.fmu = None


class _Python:
    """The in-process Python policy (the controller FMU's own code)."""

    def __init__(self, bank):
        from gait_controller.policy.gait_policy import DECIDED_BY, GaitPolicy
        from gait_controller.policy.lookahead import KinematicModel
        from plant_models.hexapod import transition

        self.policy = GaitPolicy(bank, bank.policy, KinematicModel(transition))
        self.codes = DECIDED_BY

    def reset(self):
        self.policy.reset()

    def decide(self, v_d, leglim, stable, dx, turn):
        d = self.policy.decide(v_d, leglim, stable, dx, turn=turn)
        return d.stance, d.v_cmd, d.turn_cmd, self.codes[d.source]

    def close(self):
        pass


def walk(controller, seed: int, record: bool = False) -> dict:
    """One walk: its draw and, per turn segment, falls, fall sources and the two settle figures;
    with ``record`` also, per step of the segment, ``states``: the plant state at its decision
    (leglim in units, stance: the controller model's state; the first is the segment's first
    state), ``good`` (σ = 1 at the step's own command) and ``commands`` (v_cmd, turn_cmd); and
    ``held``, the last step's (v_cmd, turn_cmd) before the segment."""
    from plant_models import HexapodPlant

    leg, at, v, turns = draw(seed)
    segments = [(at + SEGMENT_STEPS, 0.0)] + [(SEGMENT_STEPS, k) for k in turns]
    controller.reset()
    p = HexapodPlant()
    last, k, out, states, held = (True, 0.0), 0, [], [], [(0.0, 0.0)]
    for n, turn in segments:
        steps = []
        states.append([])
        for _ in range(n):
            states[-1].append((list(p.leglim_units), list(p.stance)))
            p.leg_ok = [not (k >= at and j + 1 == leg) for j in range(6)]
            stance, v_cmd, turn_cmd, source = controller.decide(v, p.leglim, *last, turn)
            res = p.step(stance, v_cmd, turn_cmd)
            last, k = (res.stable, res.dx), k + 1
            steps.append((res.stable and abs(res.dx - v_cmd) <= 1e-9 and v_cmd > 0.0, turn_cmd, res.stable, source, v_cmd))
        out.append(steps)
        held.append((v_cmd, turn_cmd))
    rows = []
    for steps, asked, st, before in zip(out[1:], turns, states[1:], held[1:]):
        capped = asked / 2 if abs(asked) == 1.0 else asked
        row = {
            "turn": asked,
            "falls": sum(not stable for _g, _k, stable, _s, _v in steps),
            "fall_sources": [SOURCES[s] for _g, _k, stable, s, _v in steps if not stable],
            "steps_to_strides": settle([g for g, *_ in steps]),
            "at_the_turn": settle([g and kc == capped for g, kc, *_ in steps]),
        }
        if record:
            row.update(states=st, held=list(before), good=[g for g, *_ in steps],
                       commands=[[vc, kc] for _g, kc, _st, _s, vc in steps])
        rows.append(row)
    return {"seed": seed, "leg": leg, "lost_at": at, "v_d": v, "loss_segment_falls": sum(not s for _g, _k, s, _x, _v in out[0]), "segments": rows}


def settle(good: list[bool]):
    """Steps to strides of a segment whose steps are ``good``: the first step (1-based) of the
    run of good steps that ends the segment, None if its last step is not good."""
    run = 0
    for g in good:
        run = run + 1 if g else 0
    return len(good) - run + 1 if run else None


def summary(walks: list[dict]) -> dict:
    segs = [s for w in walks for s in w["segments"]]
    sources: dict[str, int] = {}
    for s in segs:
        for name in s["fall_sources"]:
            sources[name] = sources.get(name, 0) + 1
    return {
        "walks": len(walks),
        "segments": len(segs),
        "falls": sum(s["falls"] for s in segs),
        "fall_sources": sources,
        "walks_with_a_fall": sum(any(s["falls"] for s in w["segments"]) for w in walks),
        "within_3": sum(s["steps_to_strides"] is not None and s["steps_to_strides"] <= 3 for s in segs),
        "never": sum(s["steps_to_strides"] is None for s in segs),
        "at_the_turn_within_3": sum(s["at_the_turn"] is not None and s["at_the_turn"] <= 3 for s in segs),
        "never_at_the_turn": sum(s["at_the_turn"] is None for s in segs),
        "loss_segment_falls": sum(w["loss_segment_falls"] for w in walks),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build-dir", default=None, help="build folder (default: hexgait's, see hexgait --version)")
    ap.add_argument("--walks", type=int, default=100, help="random walks (default 100)")
    ap.add_argument("--seed", type=int, default=1000, help="seed of the first walk (default 1000)")
    ap.add_argument("--python", action="store_true", help="the in-process Python policy instead of the native controller FMU")
    ap.add_argument("--json", action="store_true", help="every walk and the summary as JSON")
    a = ap.parse_args(argv)
    if a.walks < 1:
        ap.error(f"--walks must be at least 1, got {a.walks}")
    from fmu_src.build_dir import build_dir_arg

    build = build_dir_arg(a.build_dir)
    if a.python:
        from gait_controller.core.bank import load_bank
        from scenarios.runner import default_bank

        controller = _Python(load_bank(default_bank(build, progress=True).path))
    else:
        path = Path(build) / "native" / "GaitController.fmu"
        if not path.is_file():
            print(f"error: {path} not found: build it with `hexgait build --native` (or use --python)", file=sys.stderr)
            return 2
        controller = NativeController(path)
    from tqdm import tqdm

    walks = []
    try:
        for seed in tqdm(range(a.seed, a.seed + a.walks), desc="walks", unit="walk", disable=a.json or None):
            walks.append(walk(controller, seed))
    finally:
        controller.close()
    total = summary(walks)
    if a.json:
        json.dump({"summary": total, "walks": walks}, sys.stdout, indent=1)
        print()
        return 0
    n = total["segments"]
    print(f"{total['walks']} walks, {n} turn segments after the loss segment ({'Python policy' if a.python else 'native controller'})")
    print(f"  falls: {total['falls']} in {total['walks_with_a_fall']} walks, by the rule whose step fell: {total['fall_sources'] or '-'}")
    print(f"  steps to strides within 3: {total['within_3']} of {n}; never (stands or stalls to the end): {total['never']}")
    print(f"  at the turn asked within 3: {total['at_the_turn_within_3']} of {n}; never at the turn: {total['never_at_the_turn']}")
    print(f"  falls in the loss segments (not counted above): {total['loss_segment_falls']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
