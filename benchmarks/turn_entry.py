"""Can a turn be entered within 3 steps with a rear leg lost?  An exact check on the float plant.

With a leg lost the policy walks the five-legged straight gait at that failure's speed (0.25 for a
rear leg); a new turn asks for σ = 1 at T2's cap (e.g. 0.11 at κ ±0.5).  "Within 3 steps" means at
most 2 stable steps (any command, at the new speed and turn, σ < 1 allowed) and then good steps for
ever.  This module decides that exactly for every state the straight gait passes through:

1. the states the policy walks with the leg lost (a steady stretch of the default bank's walk);
2. every state reachable from them in up to ``depth`` stable steps at (v, κ);
3. the graph of *good* steps (stable, σ = 1) from all of those, followed to the end: it is finite,
   because a good step takes each stance leg's side stride and a lifted leg returns to full travel;
4. the states with an infinite good walk (dead ends removed until none is left; the exact
   search's ``_prune`` on the float plant's own states).

A turn can be entered from a state within ``depth + 1`` steps iff step 2 reaches a state of step 4.
``--moves`` lets step 2's steps be taken at other turns too (at the same speed), e.g. the ones policy
rule T8's ways use: the new turn, straight (the walk held) and on the spot (±1).

    python -m benchmarks.turn_entry BANK.json [--leg 3] [--vd 0.11] [--turn 0.5] [--depth 2] [--moves 0.5,0,1,-1]
"""

from __future__ import annotations

import argparse
import time

from gait_controller.core.bank import load_bank
from gait_controller.policy.gait_policy import GaitPolicy
from gait_controller.policy.lookahead import COMMANDS, KinematicModel, Search
from plant_models import HexapodPlant
from plant_models.hexapod import transition

MAX_STATES = 2_000_000


def straight_states(bank, leg: int, v_d: float = 0.25, lost_at: int = 101, steps: int = 40):
    """Model states (units, stance) at the decisions of the policy's straight walk with ``leg`` lost
    at ``lost_at``, from 40 steps after the loss on (its steady gait); ``bank`` a Bank or its path."""
    if not hasattr(bank, "policy"):
        bank = load_bank(bank)
    pol = GaitPolicy(bank, bank.policy, KinematicModel(transition))
    p = HexapodPlant()
    last, out = (True, 0.0), []
    for k in range(lost_at + 40 + steps):
        p.leg_ok = [not (k >= lost_at and j + 1 == leg) for j in range(6)]
        d = pol.decide(v_d, p.leglim, *last)
        if k >= lost_at + 40 and pol._state not in out:
            out.append(pol._state)
        res = p.step(d.stance, d.v_cmd, d.turn_cmd)
        last = (res.stable, res.dx)
    return out


def _stable_next(model, state, v, turn, ok):
    out = set()
    for c in COMMANDS:
        c = tuple(a and ok[j] for j, a in enumerate(c))
        stable, _dx, nxt = model.step(state, c, v, ok, turn)
        if stable:
            out.add(nxt)
    return out


class Viable:
    """The states with an infinite good walk at (``v``, ``turn``) with the working legs ``ok``,
    decided state by state and remembered: the answer depends on the state and those three only,
    so one Viable serves every start at that combination.

    ``viable(state)`` runs a depth-first search of the good steps (stable, σ = 1) from the state:
    a good step into a state known viable, or back onto the search's own path (a cycle), makes
    the whole path viable and ends the search; a state whose good steps all lead to known dead
    states is dead.  A dead answer is therefore exact (its whole graph of good steps was followed
    to the end), and so is a viable one (a cycle of good steps is a walk without end)."""

    def __init__(self, model, v, turn, ok):
        self.search = Search(model, v, v, tuple(ok), None, turn)
        self.search.budget = 1 << 62
        self.alive: set = set()
        self.dead: set = set()

    def viable(self, state) -> bool:
        alive, dead, search = self.alive, self.dead, self.search
        if state in alive:
            return True
        if state in dead:
            return False
        path, on_path, fresh = [], set(), 0
        stack = [(state, iter(search.good_commands(state)))]
        path.append(state)
        on_path.add(state)
        while stack:
            st, cmds = stack[-1]
            for c in cmds:
                nxt = search.good(st, c)
                if nxt is None or nxt in dead:
                    continue
                if nxt in alive or nxt in on_path:
                    alive.update(path)
                    return True
                stack.append((nxt, iter(search.good_commands(nxt))))
                path.append(nxt)
                on_path.add(nxt)
                fresh += 1  # the states this call has entered (the memo kept across calls is not bounded)
                if fresh > MAX_STATES:
                    raise RuntimeError(f"more than {MAX_STATES} states")
                break
            else:
                stack.pop()
                path.pop()
                on_path.discard(st)
                dead.add(st)
        return False


def viable_states(model, starts, v, turn, ok) -> tuple[set, int]:
    """(states among those reachable from ``starts`` by good steps that have an infinite good walk,
    size of the good-step graph)."""
    search = Search(model, v, v, ok, None, turn)
    search.budget = 1 << 62
    succ: dict = {}
    todo = list(starts)
    while todo:
        st = todo.pop()
        if st in succ:
            continue
        nxt = [n for n in (search.good(st, c) for c in search.good_commands(st)) if n is not None]
        succ[st] = nxt
        todo.extend(n for n in nxt if n not in succ)
        if len(succ) > MAX_STATES:
            raise RuntimeError(f"more than {MAX_STATES} states")
    alive = set(succ)
    while True:
        keep = {s for s in alive if any(n in alive for n in succ[s])}
        if keep == alive:
            return alive, len(succ)
        alive = keep


def entry_steps(model, starts, v, turn, ok, depth: int, moves=None):
    """Per start: the fewest stable steps (0..depth, each at one of the turns ``moves``, default
    ``turn`` alone) to a state with an infinite good walk at (v, turn), or None."""
    moves = (turn,) if moves is None else tuple(moves)
    layers = []
    for s0 in starts:
        seen, layer, per = {s0}, {s0}, [{s0}]
        for _ in range(depth):
            layer = {n for s in layer for k in moves for n in _stable_next(model, s, v, k, ok)} - seen
            seen |= layer
            per.append(layer)
        layers.append(per)
    alive, size = viable_states(model, set().union(*(set().union(*p) for p in layers)), v, turn, ok)
    return [next((d for d, lay in enumerate(per) if lay & alive), None) for per in layers], size, len(alive)


def entry_depth(model, start, moves, viable: Viable, ok, depth: int, max_states: int | None = None):
    """(d, cut): the fewest stable steps d (0..``depth``), each at one of ``moves`` ((v, turn)
    pairs), from ``start`` to a state that ``viable`` holds viable, or None; ``cut`` is True when
    the search stopped before ``depth`` because more than ``max_states`` states were reached
    (then None means "not within the layers searched").  Entry at step d + 1 of a segment: d
    stable steps, then good ones for ever."""
    seen, layer = {start}, [start]
    for d in range(depth + 1):
        if any(viable.viable(s) for s in layer):
            return d, False
        if d == depth:
            break
        nxt = set()
        for s in layer:
            for v, k in moves:
                nxt |= _stable_next(model, s, v, k, ok)
        nxt -= seen
        if not nxt:
            break
        if max_states is not None and len(seen) + len(nxt) > max_states:
            return None, True
        seen |= nxt
        layer = sorted(nxt)
    return None, False


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.turn_entry", description=__doc__.splitlines()[0])
    ap.add_argument("bank")
    ap.add_argument("--leg", type=int, default=3)
    ap.add_argument("--vd", type=float, default=0.11)
    ap.add_argument("--turn", type=float, default=0.5)
    ap.add_argument("--depth", type=int, default=2)
    ap.add_argument("--moves", default=None, help="turns the stable steps may take, comma-separated (default: --turn)")
    a = ap.parse_args(argv)
    moves = None if a.moves is None else [float(k) for k in a.moves.split(",")]
    t = time.perf_counter()
    ok = tuple(j + 1 != a.leg for j in range(6))
    model = KinematicModel(transition)
    starts = straight_states(a.bank, a.leg)
    steps, size, alive = entry_steps(model, starts, a.vd, a.turn, ok, a.depth, moves)
    print(f"leg {a.leg} lost, straight gait at 0.25 ({len(starts)} states) -> v {a.vd}, turn {a.turn}: "
          f"good-step graph {size} states, {alive} with an infinite good walk")
    for s, d in zip(starts, steps):
        x = ", ".join(f"{u / 10:g}" for u in s[0])
        print(f"  leglim ({x}): " + ("no entry within %d stable steps" % a.depth if d is None else f"{d} stable steps"))
    print(f"{time.perf_counter() - t:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
