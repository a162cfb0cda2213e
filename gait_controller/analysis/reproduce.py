"""Many-seed runs of the learner and their summary (``hexgait reproduce``, later ``sweep``)."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor

from .seeds import run_seed, summarize


def _run_job(job: tuple[float, int, str]) -> dict:
    return run_seed(*job)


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
