"""The table of best turning gaits in docs/beyond-the-paper.md, made by the exact search (so that it cannot go stale).

For every v_d in 0.1, 0.2, ... 0.9 and turn κ in -1, -0.5, -0.25, 0, 0.25, 0.5, 1 it runs
:func:`gait_controller.policy.optimal.optimal_gait` (intact robot, default geometry) and prints the best
mean legs in power stroke with σ = 1 every step, marked where it stays below the bound
3k_L/(k_L+1) + 3k_R/(k_R+1); where σ = 1 cannot be held, the fastest v_d on the 0.01 grid that
can (:func:`gait_controller.policy.optimal.best_walkable_speed`).  A last row gives that fastest speed for
every κ.  Every figure is exact arithmetic on the lattice, replayed on the plant: the same code gives
the same table on any machine.

    python -m benchmarks.turning_table                                   # print the table
    python -m benchmarks.turning_table --check docs/beyond-the-paper.md  # exit 1 if the page's table differs
    python -m benchmarks.turning_table --write docs/beyond-the-paper.md  # put the table into the page

The page holds the table between the lines ``<!-- turning-table:begin -->`` and
``<!-- turning-table:end -->``; ``tests/test_optimal_turning.py`` checks that it equals this output.
"""

from __future__ import annotations

import argparse
import sys
import time

from benchmarks import doc_tables

BEGIN = "<!-- turning-table:begin -->"
END = "<!-- turning-table:end -->"
SPEEDS = tuple(i / 10 for i in range(1, 10))
TURNS = (-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0)


def cells(speeds=SPEEDS, turns=TURNS) -> tuple[dict, dict, dict]:
    """(gaits by (v_d, κ), fastest gait holding σ = 1 by κ, search seconds by (v_d, κ))."""
    from gait_controller.policy.optimal import best_walkable_speed, optimal_gait

    gaits, seconds = {}, {}
    for k in turns:
        for v in speeds:
            t0 = time.perf_counter()
            gaits[v, k] = optimal_gait(v, turn=k)
            seconds[v, k] = time.perf_counter() - t0
    best = {k: best_walkable_speed(turn=k) for k in turns}
    return gaits, best, seconds


def _cell(g, best) -> str:
    if not g.walkable:
        return "σ=1 unreachable, best v_d = " + (f"{best.v_d:g}" if best is not None else "none")
    text = f"{g.legs_down_mean:.4g}"
    return text if g.bound_reached else f"{text} (bound {g.bound:.4g})"


def markdown(gaits: dict, best: dict, speeds=SPEEDS, turns=TURNS) -> str:
    head = "| v_d | " + " | ".join(f"κ = {k:g}" for k in turns) + " |"
    lines = [head, "|---|" + "---|" * len(turns)]
    for v in speeds:
        lines.append(f"| {v:g} | " + " | ".join(_cell(gaits[v, k], best[k]) for k in turns) + " |")
    fastest = []
    for k in turns:
        b = best[k]
        fastest.append("none" if b is None else f"{b.v_d:g} ({b.legs_down_mean:.4g} legs down)")
    lines.append("| fastest v_d with σ = 1 (0.01 grid) | " + " | ".join(fastest) + " |")
    return "\n".join(lines)


def page_table(text: str) -> str:
    """The table between the markers of a page's text."""
    return doc_tables.page_table(text, BEGIN, END)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", metavar="PAGE", help="compare with the table in this file; exit 1 if it differs")
    ap.add_argument("--write", metavar="PAGE", help="replace the table in this file")
    ap.add_argument("--times", action="store_true", help="also print each cell's search time (not part of the table)")
    a = ap.parse_args(argv)
    gaits, best, seconds = cells()
    table = markdown(gaits, best)
    if a.times:
        for (v, k), s in sorted(seconds.items(), key=lambda kv: -kv[1]):
            print(f"v_d {v:g} turn {k:g}: {s:.3f} s ({gaits[v, k].method})", file=sys.stderr)
        print(f"total {sum(seconds.values()):.2f} s over {len(seconds)} cells", file=sys.stderr)
    return doc_tables.check_or_write(table, "turning table", "benchmarks.turning_table", BEGIN, END, a.check, a.write)

if __name__ == "__main__":
    sys.exit(main())
