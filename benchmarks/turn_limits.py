"""Recompute the failed-leg turning table of gait_controller/policy/turn_limits.py with the exact search.

For legs 1-3 and every turn of :data:`gait_controller.policy.turn_limits.TURNS` it runs
:func:`gait_controller.policy.turn_limits.exact_limit` (:func:`gait_controller.policy.optimal.best_walkable_speed`
with the turn; from under a second to about five minutes per cell, ten minutes in all) and
compares with, or writes, the table between the ``turn-limits:begin``/``end`` lines.

    python -m benchmarks.turn_limits            # print the table
    python -m benchmarks.turn_limits --check    # exit 1 if the module's table differs
    python -m benchmarks.turn_limits --write    # put the table into the module
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

MODULE = Path(__file__).resolve().parent.parent / "gait_controller" / "policy" / "turn_limits.py"
BEGIN, END = "# turn-limits:begin\n", "# turn-limits:end\n"


def table_text(limits: dict) -> str:
    from gait_controller.policy.turn_limits import LEARNT_LEGS, TURNS

    rows = []
    for leg in LEARNT_LEGS:
        rows.append("    " + " ".join(f"({leg}, {k!r}): {limits[leg, k]!r}," for k in TURNS))
    return "FAILURE_TURN_LIMITS: dict[tuple[int, float], float] = {\n" + "\n".join(rows) + "\n}\n"


def compute(progress: bool = True) -> dict:
    from gait_controller.policy.turn_limits import LEARNT_LEGS, TURNS, exact_limit

    out = {}
    for leg in LEARNT_LEGS:
        for k in TURNS:
            t0 = time.perf_counter()
            out[leg, k] = exact_limit(leg, k)
            if progress:
                print(f"leg {leg} turn {k:+g}: {out[leg, k]:g} ({time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--check", action="store_true")
    g.add_argument("--write", action="store_true")
    args = ap.parse_args(argv)
    text = table_text(compute())
    src = MODULE.read_text(encoding="utf-8")
    head, rest = src.split(BEGIN, 1)
    old, tail = rest.split(END, 1)
    if args.check:
        if old != text:
            print(f"{MODULE}: the table differs from the exact search:\n{text}", file=sys.stderr)
            return 1
        print("the table equals the exact search")
        return 0
    if args.write:
        MODULE.write_text(head + BEGIN + text + END + tail, encoding="utf-8")
        return 0
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
