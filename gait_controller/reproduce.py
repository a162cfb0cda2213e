"""Many-seed runs of the learner and their summary (``hexgait reproduce``, later ``sweep``)."""

from __future__ import annotations

import os
import statistics
import sys
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor

from .metrics import PAPER_FAILURES, PAPER_RUNS, legs_down_bound
from .modes import params_for
from .training import CONVERGENCE_WINDOW, train


def run_seed(v_d: float, seed: int, mode: str = "paper", turn: float | None = None) -> dict:
    """Train one seed and keep only what the summary needs (plain JSON types).

    ``turn``: train at that turn and record it (``"turn"``); None: straight, no ``"turn"`` key.
    """
    res = train(v_d, seed, params_for(mode), turn=turn or 0.0)
    out = {
        "v_d": v_d,
        "seed": seed,
        "mode": mode,
        "converged": res.converged,
        "steps": res.steps,
        "rules": res.rules,
        "legs_down": res.legs_down_mean(CONVERGENCE_WINDOW),
    }
    if turn is not None:
        out["turn"] = turn
    return out


def _run_job(job: tuple[float, int, str]) -> dict:
    return run_seed(*job)


def _quartiles(values: list[float]) -> tuple[float | None, float | None, float | None]:
    if not values:
        return None, None, None
    if len(values) == 1:
        return values[0], values[0], values[0]
    q1, q2, q3 = statistics.quantiles(values, n=4, method="inclusive")
    return q1, q2, q3


def summarize(v_d: float, runs: list[dict], mode: str) -> dict:
    """One speed's row of the ``--json`` report."""
    conv = [r for r in runs if r["converged"]]
    q1, med, q3 = _quartiles(sorted(r["steps"] for r in conv))
    paper = PAPER_RUNS.get(round(v_d, 6))
    return {
        "v_d": v_d,
        "seeds": len(runs),
        "converged": len(conv),
        "converged_share": len(conv) / len(runs) if runs else 0.0,
        "steps_median": med,
        "steps_q1": q1,
        "steps_q3": q3,
        "rules_median": statistics.median(r["rules"] for r in conv) if conv else None,
        "legs_down_mean": statistics.fmean(r["legs_down"] for r in conv) if conv else None,
        "legs_down_bound": legs_down_bound(v_d),
        "paper": {**paper, "failures": PAPER_FAILURES} if paper else None,
    }


def run_many(
    jobs: list[tuple[float, int, str]],
    workers: int | None = None,
    progress: bool = True,
    mapper: Callable[[Callable, Iterable], Iterable] | None = None,
) -> list[dict]:
    """Run training jobs on local processes (both cores by default), with a progress bar on stderr."""
    from tqdm import tqdm

    workers = workers or os.cpu_count() or 1
    bar = tqdm(total=len(jobs), desc="training", unit="run", file=sys.stderr, disable=not progress, dynamic_ncols=True)
    out: list[dict] = []
    try:
        if mapper is not None:
            it = mapper(_run_job, jobs)
        elif workers == 1:
            it = map(_run_job, jobs)
        else:
            pool = ProcessPoolExecutor(max_workers=workers)
            it = pool.map(_run_job, jobs, chunksize=1)
        for r in it:
            out.append(r)
            bar.update(1)
    finally:
        bar.close()
        if mapper is None and workers != 1:
            pool.shutdown(cancel_futures=True)
    return out


def reproduce(speeds: list[float], seeds: int, mode: str = "paper", workers: int | None = None, progress: bool = True,
              fast: bool = True) -> dict:
    """The report of ``hexgait reproduce --json``.

    ``fast``: train with the C fast path through the sweep engine (bit-identical results, falls back
    to the Python core by itself where it cannot run); False: the Python core, one seed per task.
    """
    if fast:
        from .sweep import run_sweep

        return run_sweep(speeds, seeds, mode, workers=workers, progress=progress).report
    jobs = [(v, s, mode) for v in speeds for s in range(seeds)]
    runs = run_many(jobs, workers, progress)
    by_speed = {v: [r for r in runs if r["v_d"] == v] for v in speeds}
    return {"mode": mode, "speeds": [summarize(v, by_speed[v], mode) for v in speeds]}
