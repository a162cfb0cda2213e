"""Learner throughput, side by side in one run: the sweep's fast path against a numpy baseline.

Issue 5 point 6: the sweep's learner must train at least 10x as many gait steps per second as a
straightforward per-seed numpy loop of the paper's algorithm (:mod:`benchmarks.numpy_baseline`).
Measured here, in one process, on the same (v_d, seed) jobs, speed by speed in turns (numpy, then
the fast path) so that the load of a shared machine falls on both alike:

- ``learner_numpy_baseline``: the numpy loop, one seed after the other;
- ``learner_sweep_fast``: the sweep's learner, ``gait_controller.analysis.sweep.run_batch`` (the C kernel,
  several seeds in lockstep) on the same jobs in sweep-sized batches, in this one process (it is
  run once after each speed's numpy block, so it covers the same stretch of machine load);
- ``learner_python_core``: ``training.train``, the reference the fast path equals bit for bit
  (one seed per speed: it is slow);
- ``sweep_local_processes``: a whole ``run_sweep`` on all cores, process start-up included;
- ``fast_vs_numpy``: the ratio of the first two (wall clock and CPU time), and whether it is >= 10.

Steps per second are the fair unit: the numpy baseline draws its own random numbers, so its seeds
take different numbers of steps than the core's.  Run ``python -m benchmarks.learner_speed`` from
the repository, or ``bench_fast()`` from ``hexgait bench``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

SPEEDS = (0.9, 0.7, 0.5, 0.3, 0.1)
GOAL = 10.0


def _timed(fn, *a, **kw):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn(*a, **kw)
    return out, time.perf_counter() - w0, time.process_time() - c0


def _record(name: str, steps: int, wall: float, cpu: float, **extra) -> dict:
    return {"name": name, "unit": "steps/s", "steps": steps, "seconds": wall, "cpu_seconds": cpu,
            "steps_per_second": steps / wall if wall > 0 else float("inf"),
            "steps_per_cpu_second": steps / cpu if cpu > 0 else float("inf"), **extra}


def bench_fast(seeds: int = 4, speeds: tuple[float, ...] = SPEEDS, sweep_seeds: int | None = None,
               core: bool = True) -> list[dict]:
    """The records listed in the module docstring (``hexgait bench`` format: list of dicts)."""
    from gait_controller.training import fastpath
    from gait_controller.core.learner import PAPER
    from gait_controller.analysis.sweep import default_batch_size, make_batches, make_jobs, run_batch, run_sweep
    from gait_controller.training.loop import train

    try:
        from .numpy_baseline import numpy_train
    except ImportError:  # run as a plain script
        from numpy_baseline import numpy_train

    if not fastpath.verified(PAPER):
        st = fastpath.status()
        return [{"name": "fast_vs_numpy", "error": f"fast path not available: {st['reason'] or 'self-check failed'}"}]
    # The sweep hands its learner batches of jobs (sweep.default_batch_size); here the whole job
    # list is one such batch, run once after each speed's numpy block so that both see the same
    # machine load over the same stretch of time.
    jobs = make_jobs(list(speeds), seeds, "paper")
    size = default_batch_size(len(jobs) * 8, 1, True)
    batches = make_batches(jobs, size)
    n_steps = f_steps = 0
    n_wall = n_cpu = f_wall = f_cpu = 0.0
    for v in speeds:
        res, w, c = _timed(lambda: [numpy_train(v, s) for s in range(seeds)])
        n_steps += sum(r["steps"] for r in res)
        n_wall += w
        n_cpu += c
        res, w, c = _timed(lambda: [run_batch(b, True) for b in batches])
        f_steps += sum(r["steps"] for b in res for r in b["runs"])
        f_wall += w
        f_cpu += c
    out = [
        _record("learner_numpy_baseline", n_steps, n_wall, n_cpu, seeds=seeds * len(speeds)),
        _record("learner_sweep_fast", f_steps, f_wall, f_cpu, seeds=seeds * len(speeds),
                repeats=len(speeds), batch=size),
    ]
    if core:
        steps, w, c = 0, 0.0, 0.0
        for v in speeds:
            r, dw, dc = _timed(train, v, 0)
            steps, w, c = steps + r.steps, w + dw, c + dc
        out.append(_record("learner_python_core", steps, w, c, seeds=len(speeds)))
    ns = sweep_seeds or 40 * seeds
    res, w, c = _timed(run_sweep, list(speeds), ns, "paper", progress=False)
    rec = _record("sweep_local_processes", res.steps, w, c, seeds=ns * len(speeds), workers=os.cpu_count())
    rec["cpu_seconds"] = rec["steps_per_cpu_second"] = None  # the work ran in other processes
    out.append(rec)
    fast, base = out[1], out[0]
    ratio = fast["steps_per_second"] / base["steps_per_second"]
    ratio_cpu = fast["steps_per_cpu_second"] / base["steps_per_cpu_second"]
    sweep_ratio = out[-1]["steps_per_second"] / base["steps_per_second"]
    out.append({"name": "fast_vs_numpy", "ratio": ratio, "ratio_cpu": ratio_cpu, "sweep_ratio": sweep_ratio,
                "goal": GOAL, "met": min(ratio, ratio_cpu) >= GOAL})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4, help="seeds per speed (default 4)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    recs = bench_fast(args.seeds)
    if args.json:
        print(json.dumps({"benchmarks": recs}))
        return 0
    for r in recs:
        if "steps_per_second" in r:
            cpu = f"{r['steps_per_cpu_second']:>11,.0f} steps/CPU-s" if r["steps_per_cpu_second"] else " " * 23
            print(f"{r['name']:<24} {r['steps_per_second']:>11,.0f} steps/s wall  {cpu}  "
                  f"({r['steps']} steps, {r['seconds']:.2f} s)")
        elif "ratio" in r:
            print(f"{r['name']:<24} {r['ratio']:.1f}x wall clock, {r['ratio_cpu']:.1f}x CPU time "
                  f"(one process each; whole sweep on {os.cpu_count()} cores: {r['sweep_ratio']:.1f}x); "
                  f"goal {r['goal']:.0f}x: {'met' if r['met'] else 'NOT met'}")
        else:
            print(r)
    return 0


if __name__ == "__main__":
    sys.exit(main())
