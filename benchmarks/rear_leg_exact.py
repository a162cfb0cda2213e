"""Exact minima for the random rear-leg turn walks: which slow segments could have been faster?

For the turn segments of :mod:`benchmarks.rear_leg_turns` (its walks, played on the native
controller) this decides, from each segment's first state (the plant state at the segment's first
decision: the controller model's state, with the lost leg), the fewest steps after which good
steps (stable, σ = 1) at the segment's *target* can go on for ever, exactly, on the float plant:

- the target: T2's (v, κ) for the lost leg at the turn asked (``GaitPolicy._limit``: ±1 is
  walked at ±0.5, straight at the failure's speed), the speed capped at v_d;
- the moves: the stable steps before the good walk may be taken at the target turn, the held turn
  (the last command before the segment) at the target speed and at its own, on the spot ±1 and
  straight at the target speed, and straight at the failure's speed (T5's and T9's straight walk);
  any command, σ < 1 allowed (a fall changes nothing and only wastes a step);
- "good for ever" as in :mod:`benchmarks.turn_entry` (:class:`~benchmarks.turn_entry.Viable`,
  one per (v, κ, working legs), kept across segments).

The exact figure is d + 1 for the fewest stable steps d to a viable state (1 = good from the
first step), the count of the benchmark's *at the target* figure: the step from which every step
of the segment is good at the target's speed and turn.  Searched to 2 stable steps (within 3)
for every segment examined, with no bound on the states: "within 3 at the target or not" is
decided for each; where 2 find none, on to ``--max-depth`` (default 2: no deeper search; 3-5 can take minutes per segment) with at
most ``--max-states`` states reached, for the minimum itself ("> n" where none is found, "cut"
where the bound stopped the search).

Segments examined: every one that takes more than 3 steps to its strides (the benchmark's "steps
to strides", σ = 1 at the controller's own command) or more than 3 at the target (which includes
the benchmark's "at the turn": the target's turn, any speed), and a seeded sample (``--control``)
of the others.  A check of the checker: no segment's at-the-target figure may be below the exact
minimum, where the policy's steps before its good walk used the moves above (reported where they
did not) and its good walk goes on for ever (a run good to the segment's end may not).

The bank for T2's limits is the controller FMU's own (``resources/gait_bank.json``) unless
``--bank`` names one; ``--out`` writes each segment's figures as a JSON line as it is done.

    python -m benchmarks.rear_leg_exact [--build-dir DIR] [--walks 100] [--seed 1000] [--control 60]
        [--max-depth 2] [--max-states 300000] [--bank BANK.json] [--out SEGS.jsonl] [--json]
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from benchmarks.rear_leg_turns import NativeController, settle, walk
from benchmarks.turn_entry import Viable, entry_depth

DEPTH = 2
MAX_DEPTH = DEPTH
MAX_STATES = 300_000


def state_of(recorded) -> tuple:
    """A recorded plant state ([leglim units], [stance]) as the model's state tuple."""
    leglim, stance = recorded
    return tuple(float(u) for u in leglim), tuple(bool(s) for s in stance)


class Exact:
    """Exact minima of segments with a leg lost; the viable sets cached per (v, κ, working legs)."""

    def __init__(self, policy, model):
        self.policy = policy
        self.model = model
        self.viable: dict = {}

    def target(self, leg: int, v_d: float, turn: float):
        """T2's (v, κ) to walk at with ``leg`` lost at the turn asked, and the failure's straight speed."""
        v, k = self.policy._limit(leg, turn)
        return (min(v_d, v), k), min(v_d, self.policy._limit(leg, 0.0)[0])

    def moves(self, target, held, v_straight):
        vt, kt = target
        vh, kh = held
        out = []
        for m in ((vt, kt), (vt, kh), (vh, kh), (vt, 1.0), (vt, -1.0), (vt, 0.0), (v_straight, 0.0)):
            if m not in out and m[0] > 0.0:
                out.append(m)
        return out

    def viable_set(self, target, ok) -> Viable:
        key = (target, ok)
        if key not in self.viable:
            self.viable[key] = Viable(self.model, target[0], target[1], ok)
        return self.viable[key]

    def minimum(self, start, target, moves, ok, depth=DEPTH, max_depth=MAX_DEPTH, max_states=MAX_STATES):
        """(exact figure or None, searched to: the depth the answer holds for, cut by the bound)."""
        viable = self.viable_set(target, ok)
        d, _ = entry_depth(self.model, start, moves, viable, ok, depth)
        if d is not None or max_depth <= depth:
            return (None if d is None else d + 1), depth, False
        d, cut = entry_depth(self.model, start, moves, viable, ok, max_depth, max_states)
        return (None if d is None else d + 1), max_depth, cut


def at_the_target(exact: Exact, w: dict, seg: dict):
    """The segment's *at the target* figure: steps to strides with (v_cmd, turn_cmd) equal to the
    target's (the benchmark's *at the turn* also asks the target's speed)."""
    target, _ = exact.target(w["leg"], w["v_d"], seg["turn"])
    return settle([g and tuple(c) == target for g, c in zip(seg["good"], seg["commands"])])


def examine(exact: Exact, w: dict, i: int, seg: dict, max_depth: int = MAX_DEPTH, max_states: int = MAX_STATES) -> dict:
    """The exact figures of segment ``i`` of walk ``w`` (recorded by rear_leg_turns.walk)."""
    leg = w["leg"]
    ok = tuple(j + 1 != leg for j in range(6))
    target, v_straight = exact.target(leg, w["v_d"], seg["turn"])
    held = tuple(seg["held"])
    moves = exact.moves(target, held, v_straight)
    t = time.perf_counter()
    try:
        fig, searched, cut = exact.minimum(state_of(seg["states"][0]), target, moves, ok, max_depth=max_depth, max_states=max_states)
    except RuntimeError:  # a viable check past turn_entry.MAX_STATES: undecided
        fig, searched, cut = None, -1, True
    at = at_the_target(exact, w, seg)
    out = {"seed": w["seed"], "leg": leg, "v_d": w["v_d"], "segment": i + 1, "from": held[1], "turn": seg["turn"],
           "target": list(target), "steps_to_strides": seg["steps_to_strides"], "at_the_turn": seg["at_the_turn"],
           "at_the_target": at, "exact": fig, "searched_to": searched, "cut": cut,
           "seconds": round(time.perf_counter() - t, 3)}
    if at is not None:
        # the check's premises: the policy's stable steps before its good walk at moves searched,
        # and the state its good walk starts from viable (else the walk ends after the segment)
        used = {tuple(c) for c, st, nxt in zip(seg["commands"][: at - 1], seg["states"], seg["states"][1:]) if st != nxt}
        out["outside_moves"] = sorted(used - set(moves))
        try:
            out["walk_viable"] = exact.viable_set(target, ok).viable(state_of(seg["states"][at - 1]))
        except RuntimeError:
            out["walk_viable"] = None
    return out


def _over3(x) -> bool:
    return x is None or x > 3


def _label(r) -> str:
    """The exact minimum as a label: its value, or "> n" (n: the steps it is known to exceed),
    "(cut)" where the deeper search stopped at --max-states."""
    if r["exact"] is not None:
        return str(r["exact"])
    if r["searched_to"] < 0:
        return "undecided"
    return f"> {r['searched_to'] + 1}" + (" (cut)" if r["cut"] else "")


def _group(rows: list[dict]) -> dict:
    """Within 3 at the target possible (exact <= 3) / not (exact > 3: decided by the depth-2
    search, which has no state bound), and the exact minima's labels."""
    by: dict[str, int] = {}
    for r in rows:
        by[_label(r)] = by.get(_label(r), 0) + 1
    return {"n": len(rows), "possible_within_3": sum(not _over3(r["exact"]) for r in rows),
            "impossible_within_3": sum(_over3(r["exact"]) and r["searched_to"] >= 0 for r in rows),
            "undecided_within_3": sum(r["searched_to"] < 0 for r in rows),  # a viable check past turn_entry.MAX_STATES
            "minimum_not_pinned": sum(r["exact"] is None and r["cut"] for r in rows),
            "by_exact_minimum": dict(sorted(by.items(), key=lambda kv: (len(kv[0]), kv[0])))}


def classify(rows: list[dict]) -> dict:
    slow_target = [r for r in rows if _over3(r["at_the_target"])]
    slow_strides = [r for r in rows if _over3(r["steps_to_strides"])]
    slow_turn = [r for r in rows if _over3(r["at_the_turn"])]
    ctrl = [r for r in rows if r.get("control")]
    pairs: dict[str, int] = {}
    for r in slow_target:
        key = f"exact {_label(r)}, policy {r['at_the_target'] if r['at_the_target'] is not None else 'never'}"
        pairs[key] = pairs.get(key, 0) + 1
    # the policy's own walk bounds the minimum from above where the check's premises hold (its
    # steps before the walk at moves searched, the walk without end): exact <= at the target
    premised = [r for r in slow_target if r["at_the_target"] is not None and not r["outside_moves"] and r["walk_viable"] and r["searched_to"] >= 0]
    at_min = [r for r in premised if r["at_the_target"] == r["exact"]
              or r["exact"] is None and r["at_the_target"] == r["searched_to"] + 2]
    over: dict[str, int] = {}
    for r in premised:
        if r["exact"] is not None:
            key = str(r["at_the_target"] - r["exact"])
        else:
            lo = r["searched_to"] + 2
            key = "0" if r["at_the_target"] == lo else f"0-{r['at_the_target'] - lo}"
        over[key] = over.get(key, 0) + 1
    below = [r for r in rows if r["at_the_target"] is not None and r["exact"] is not None and r["at_the_target"] < r["exact"]
             or r["at_the_target"] is not None and r["exact"] is None and r["at_the_target"] <= r["searched_to"] + 1]
    return {
        "slow_at_the_target": _group(slow_target),
        "slow_at_the_turn": _group(slow_turn),
        "slow_to_the_strides": _group(slow_strides),
        "slow_at_the_target_exact_vs_policy": dict(sorted(pairs.items())),
        "slow_at_the_target_bounded_by_the_policy": len(premised),
        "slow_at_the_target_policy_at_the_minimum": len(at_min),
        "slow_at_the_target_policy_minus_minimum": dict(sorted(over.items(), key=lambda kv: (len(kv[0]), kv[0]))),
        "control_policy_at_the_minimum": sum(r["at_the_target"] == r["exact"] for r in ctrl),
        "control": _group(ctrl),
        "below_the_minimum": [_name(r) for r in below],
        "below_with_premises": [_name(r) for r in below if not r["outside_moves"] and r["walk_viable"]],
        "outside_moves": sum(bool(r.get("outside_moves")) for r in rows),
        "walk_not_viable": sum(r.get("walk_viable") is False for r in rows),
    }


def _name(r) -> str:
    return f"walk {r['seed']} leg {r['leg']} segment {r['segment']} ({r['from']:g} -> {r['turn']:g})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.rear_leg_exact", description=__doc__.splitlines()[0])
    ap.add_argument("--build-dir", default=None, help="build folder (default: hexgait's, see hexgait --version)")
    ap.add_argument("--walks", type=int, default=100, help="random walks (default 100)")
    ap.add_argument("--seed", type=int, default=1000, help="seed of the first walk (default 1000)")
    ap.add_argument("--control", type=int, default=60, help="segments within 3 examined as a control (default 60)")
    ap.add_argument("--max-depth", type=int, default=MAX_DEPTH, help=f"stable steps searched where 2 find none (default {MAX_DEPTH})")
    ap.add_argument("--max-states", type=int, default=MAX_STATES, help=f"states reached in that deeper search (default {MAX_STATES})")
    ap.add_argument("--bank", default=None, help="a bank JSON for T2's limits (default: the controller FMU's own, resources/gait_bank.json)")
    ap.add_argument("--out", default=None, help="also write each examined segment as a JSON line to this file, as it is done")
    ap.add_argument("--json", action="store_true", help="every examined segment and the summary as JSON")
    a = ap.parse_args(argv)
    from fmu_src.build_dir import build_dir_arg
    from gait_controller.core.bank import load_bank
    from gait_controller.policy.gait_policy import GaitPolicy
    from gait_controller.policy.lookahead import KinematicModel
    from plant_models.hexapod import transition

    build = build_dir_arg(a.build_dir)
    path = Path(build) / "native" / "GaitController.fmu"
    if not path.is_file():
        print(f"error: {path} not found: build it with `hexgait build --native`", file=sys.stderr)
        return 2
    if a.bank:
        bank = load_bank(a.bank)
    else:
        with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(path) as z:
            bank = load_bank(z.extract("resources/gait_bank.json", tmp))
    model = KinematicModel(transition)
    exact = Exact(GaitPolicy(bank, bank.policy, model), model)
    t0 = time.perf_counter()
    controller = NativeController(path)
    try:
        walks = [walk(controller, seed, record=True) for seed in range(a.seed, a.seed + a.walks)]
    finally:
        controller.close()
    t1 = time.perf_counter()
    segs = [(w, i, s) for w in walks for i, s in enumerate(w["segments"])]
    is_slow = [_over3(s["steps_to_strides"]) or _over3(at_the_target(exact, w, s)) for w, _i, s in segs]
    slow = [x for x, f in zip(segs, is_slow) if f]
    fast = [x for x, f in zip(segs, is_slow) if not f]
    sample = random.Random(a.seed).sample(fast, min(a.control, len(fast)))
    todo = sorted(slow + sample, key=lambda x: (x[0]["seed"], x[1]))  # walk by walk: a run cut short is the first walks
    from tqdm import tqdm

    rows = []
    out = open(a.out, "w") if a.out else None
    for w, i, s in tqdm(todo, desc="segments", unit="seg", disable=a.json or None):
        rows.append(examine(exact, w, i, s, a.max_depth, a.max_states))
        rows[-1]["control"] = any(x[0] is w and x[1] == i for x in sample)
        if out:
            out.write(json.dumps(rows[-1]) + "\n")
            out.flush()
    if out:
        out.close()
    total = classify(rows)
    total.update(walks=len(walks), segments=len(segs), examined=len(rows), walk_seconds=round(t1 - t0, 1),
                 exact_seconds=round(time.perf_counter() - t1, 1),
                 viable_sets={f"v {k[0][0]:g} turn {k[0][1]:g} leg {k[1].index(False) + 1}": (len(v.alive), len(v.dead))
                              for k, v in exact.viable.items()})
    if a.json:
        json.dump({"summary": total, "segments": rows}, sys.stdout, indent=1)
        print()
        return 0
    report(total, rows)
    return 0


def report(total: dict, rows: list[dict]) -> None:
    print(f"{total['walks']} walks, {total['segments']} turn segments, {total['examined']} examined")
    for name, what in (("slow_at_the_target", "more than 3 steps at the target (T2's v and turn)"),
                       ("slow_at_the_turn", "more than 3 steps at the turn asked (the benchmark's figure)"),
                       ("slow_to_the_strides", "more than 3 steps to the strides"),
                       ("control", "control: within 3 to the strides and at the target")):
        g = total[name]
        print(f"  {g['n']} {what}: exact minimum at the target <= 3 in {g['possible_within_3']}, > 3 in "
              f"{g['impossible_within_3']} (minimum not pinned, --max-states: {g['minimum_not_pinned']})")
        print(f"    exact minima: {g['by_exact_minimum']}")
    print(f"  slow at the target, exact vs the policy: {total['slow_at_the_target_exact_vs_policy']}")
    print(f"  the policy's figure bounds the minimum (premises hold) in {total['slow_at_the_target_bounded_by_the_policy']}; "
          f"the policy at the minimum in {total['slow_at_the_target_policy_at_the_minimum']}; policy - minimum: "
          f"{total['slow_at_the_target_policy_minus_minimum']}; control at the minimum: {total['control_policy_at_the_minimum']}")
    print(f"  at the target below the exact minimum: {len(total['below_the_minimum'])} {total['below_the_minimum']}")
    print(f"    of them with the check's premises (moves searched, a walk without end): {total['below_with_premises'] or 'none'}")
    print(f"  policy steps outside the moves: {total['outside_moves']} segments; good runs to the end that end after it: {total['walk_not_viable']}")
    worst = sorted((r for r in rows if not _over3(r["exact"]) and _over3(r["at_the_target"])),
                   key=lambda r: -(r["at_the_target"] or 99))[:8]
    for r in worst:
        print(f"    {_name(r)}: steps to strides {r['steps_to_strides']}, at the target {r['at_the_target']}, exact {r['exact']}")
    print(f"  viable sets (viable, dead states): {total.get('viable_sets')}")
    print(f"  {total['walk_seconds']} s the walks, {total['exact_seconds']} s the exact minima")


if __name__ == "__main__":
    sys.exit(main())
