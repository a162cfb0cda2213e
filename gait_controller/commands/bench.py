"""hexgait bench: throughput figures, measured side by side in one run (ratios are what to quote)."""


from __future__ import annotations

HELP = "throughput benchmarks, measured side by side in one run"

import argparse
import json
import time


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", type=int, default=4, help="seeds per speed for the learner benchmark (default 4)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def bench_learner(seeds: int) -> dict:
    """In-process training (paper mode, one core): learner + plant + reward steps per second."""
    from ..training import train

    steps = 0
    t0 = time.perf_counter()
    for v_d in (0.9, 0.4, 0.1):
        for seed in range(seeds):
            steps += train(v_d, seed).steps
    elapsed = time.perf_counter() - t0
    return {"name": "learner_inprocess", "steps": steps, "seconds": elapsed, "steps_per_second": steps / elapsed}


def run(args: argparse.Namespace) -> int:
    results = [bench_learner(args.seeds)]
    if args.json:
        print(json.dumps({"benchmarks": results}))
    else:
        for r in results:
            print(f"{r['name']:<24} {r['steps_per_second']:>10.0f} steps/s  ({r['steps']} steps in {r['seconds']:.2f} s)")
    return 0
