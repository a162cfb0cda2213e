"""Gait metrics: legs down, the stance bound, naming a gait, and the paper's stroke diagrams."""

from __future__ import annotations

import math
from collections.abc import Sequence

# The paper's reported single runs (section 5), quoted beside our figures.
PAPER_RUNS = {
    0.9: {"steps": 147, "rules": 12, "gait": "tripod (3 legs down)"},
    0.4: {"steps": 450, "rules": 28, "gait": "four legs down, every leg two steps in stance"},
    0.1: {"steps": 162, "rules": 14, "gait": "more legs down, but not ten steps per leg"},
}
PAPER_FAILURES = "very rare within 3000 steps"


def max_stance_steps(v_d: float) -> int:
    """k = floor(1 / v_d): how many steps a leg placed at full travel can push at speed v_d."""
    if v_d <= 0.0:
        raise ValueError("the stance bound needs v_d > 0")
    return math.floor(1.0 / v_d + 1e-9)


def legs_down_bound(v_d: float) -> float:
    """Upper bound on mean legs in power stroke at steady speed v_d: 6k / (k + 1) (DESIGN 3).

    A leg stays down at most k steps, then needs at least one step in the air.
    """
    k = max_stance_steps(v_d)
    return 6.0 * k / (k + 1)


def turning_legs_down_bound(v_d: float, turn: float) -> float:
    """The bound of :func:`legs_down_bound` when turning at kappa = ``turn``: per side.

    The left legs push back ``s_L = v_d (1 - kappa)`` per step, the right ones ``s_R = v_d (1 + kappa)``,
    so a left leg stays down at most ``k_L = floor(1 / s_L)`` steps and a right one ``k_R``: at most
    ``3 k_L / (k_L + 1) + 3 k_R / (k_R + 1)`` legs down on average.  A side asked for no stride
    (kappa = +-1) can keep its three legs down for ever (3); a stride longer than the whole travel
    (k = 0) allows no good step at all (0).  kappa = 0 gives 6k/(k+1).
    """
    if v_d <= 0.0:
        raise ValueError("the stance bound needs v_d > 0")
    if turn == 0.0:
        return legs_down_bound(v_d)
    total = 0.0
    for s in (v_d * (1.0 - turn), v_d * (1.0 + turn)):
        if s <= 0.0:
            total += 3.0
        else:
            k = math.floor(1.0 / s + 1e-9)
            total += 3.0 * k / (k + 1)
    return total


def legs_down_mean(patterns: Sequence[Sequence[bool]]) -> float:
    return sum(sum(1 for s in p if s) for p in patterns) / len(patterns) if patterns else 0.0


def stance_runs(patterns: Sequence[Sequence[bool]]) -> list[list[int]]:
    """Per leg, the lengths of complete stance runs (runs cut by the window's ends are dropped)."""
    out = []
    for j in range(6):
        runs, cur, started = [], 0, False
        for p in patterns:
            if p[j]:
                cur += 1
            else:
                if started and cur:
                    runs.append(cur)
                cur, started = 0, True
        out.append(runs)
    return out


def name_gait(patterns: Sequence[Sequence[bool]]) -> str:
    """A plain name for a window of stroke patterns.

    - ``tripod``: every step exactly one tripod ({1,3,5} or {2,4,6}) down, alternating;
    - ``tetrapod-like``: four legs down on average (3.5 to 4.5) and never fewer than three;
    - ``wave-like``: more than 4.5 legs down on average;
    - ``standing``: all six down every step;
    - ``irregular``: anything else.
    """
    if not patterns:
        return "irregular"
    tri_a = (True, False, True, False, True, False)
    tri_b = (False, True, False, True, False, True)
    pats = [tuple(bool(s) for s in p) for p in patterns]
    if all(p in (tri_a, tri_b) for p in pats) and all(a != b for a, b in zip(pats, pats[1:])):
        return "tripod"
    if all(all(p) for p in pats):
        return "standing"
    mean = legs_down_mean(pats)
    if mean > 4.5 and min(sum(p) for p in pats) >= 3:
        return "wave-like"
    if 3.5 <= mean <= 4.5 and min(sum(p) for p in pats) >= 3:
        return "tetrapod-like"
    return "irregular"


def stroke_diagram(patterns: Sequence[Sequence[bool]], filled: str = "●", empty: str = "○") -> str:
    """Legs 1-6 as rows against gait steps as columns, like paper Figs 6-8 (filled = power stroke)."""
    lines = []
    for j in range(6):
        lines.append(f"leg {j + 1}  " + " ".join(filled if p[j] else empty for p in patterns))
    return "\n".join(lines)
