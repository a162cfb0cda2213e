"""hexgait bench: throughput figures, measured side by side in one run (ratios are what to quote).

These machines are shared and noisy: absolute numbers wander, ratios measured in one run hold.
Each benchmark is a function returning a list of result dicts with at least ``name``; the heavier
ones live beside the code they measure and are imported only when run.
"""

from __future__ import annotations

import argparse
import importlib
import json
import time

HELP = "throughput benchmarks, measured side by side in one run"

# name -> "module:function"; run in this order.
BENCHMARKS = {
    "learner": "hexgait.commands.bench:bench_learner",
    "fast": "benchmarks.learner_speed:bench_fast",
    "cosim": "hexgait.commands.bench:bench_cosim_pair",
    "scenario": "scenarios.runner:bench_scenario",
    "native": "benchmarks.native_pair:bench_native",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", type=int, default=4, help="seeds per speed for the learner benchmarks (default 4)")
    p.add_argument("--only", default=None, help=f"comma-separated subset of: {', '.join(BENCHMARKS)}")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def bench_learner(seeds: int = 4) -> list[dict]:
    """In-process training (paper mode, one core): learner + plant + reward steps per second."""
    from gait_controller.training.loop import train

    steps = 0
    t0 = time.perf_counter()
    for v_d in (0.9, 0.4, 0.1):
        for seed in range(seeds):
            steps += train(v_d, seed).steps
    elapsed = time.perf_counter() - t0
    return [{"name": "learner_inprocess", "unit": "steps/s", "steps": steps, "seconds": elapsed,
             "steps_per_second": steps / elapsed}]


def bench_cosim_pair(seeds: int = 4, build_dir: str = "build") -> list[dict]:
    """Per-gait-step cost of the coupled pythonfmu pair through the fmpy master (µs), GS h=T and Jacobi h=T/2."""
    from pathlib import Path

    from scenarios.master import bench_cosim
    from scenarios.runner import ensure_fmus

    ensure_fmus(Path(build_dir), progress=False)
    out = []
    for algorithm, n in (("gauss-seidel", 1), ("jacobi", 2)):
        r = bench_cosim(Path(build_dir) / "GaitController.fmu", Path(build_dir) / "HexapodPlant.fmu",
                        algorithm=algorithm, steps_per_gait=n)
        out.append({"name": f"cosim_pythonfmu_{algorithm}_h=T/{n}", **{k: v for k, v in r.items() if k != "name"}})
    return out


def run(args: argparse.Namespace) -> int:
    from ..cli import CliError

    names = list(BENCHMARKS) if not args.only else [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        raise CliError(f"unknown benchmark(s) {', '.join(unknown)}; known: {', '.join(BENCHMARKS)}")
    results: list[dict] = []
    for name in names:
        module, func = BENCHMARKS[name].split(":")
        out = getattr(importlib.import_module(module), func)(seeds=args.seeds)
        results.extend(out)
        if not args.json:
            for r in out:
                print(format_result(r), flush=True)
    if args.json:
        print(json.dumps({"benchmarks": results}))
    return 0


def format_result(r: dict) -> str:
    parts = []
    if "us_per_gait_step" in r:
        parts.append(f"{r['us_per_gait_step']:>10.1f} µs/gait step")
    if "steps_per_second" in r:
        parts.append(f"{r['steps_per_second']:>10.0f} steps/s")
    if "ratio" in r:
        parts.append(f"ratio {r['ratio']:.1f}x")
    if not parts:
        parts.append(", ".join(f"{k}={v}" for k, v in r.items() if k != "name"))
    return f"{r['name']:<36} " + "  ".join(parts)
