"""Speed sweeps: many seeds at many speeds, on local processes or on Dask distributed.

``run_sweep(speeds, seeds, mode)`` trains seeds ``0..seeds-1`` at every speed and returns the
report of ``hexgait reproduce --json`` (:func:`gait_controller.analysis.reproduce.summarize` per speed)
together with every single run.  Where the work runs:

- ``engine="processes"`` (default): a pool of local processes, one per core (``workers``);
  ``workers=1`` runs in this process.
- ``engine="dask"`` with ``dask="tcp://host:8786"``: the tasks go to an existing Dask scheduler and
  its workers (every worker needs hexgait installed, the same version); ``dask="local"`` starts a
  :class:`dask.distributed.LocalCluster` of worker processes on this machine for the sweep.

Each task is a *batch* of seeds (a few dozen with the fast path), because one seed takes only
milliseconds in C and a task per seed would spend more time in scheduling than in learning.
Inside a batch every seed runs on the C fast path (:mod:`gait_controller.training.fastpath`) when its mode
is supported and verified, else on the Python core (``training.train``); the two give identical
results, so the report does not depend on the engine, the batching or the workers.

Turning: ``run_sweep(..., turns=[kappa, ...])`` trains every (v_d, kappa) cell (a network per
cell; the learner's input stays the six leg travels).  Each report row then carries ``turn``,
``legs_down_optimum`` (the exact optimum of :func:`gait_controller.policy.optimal.optimal_gait` at that
cell, None where no gait holds sigma = 1) and ``reachable``; a cell where sigma = 1 cannot be held
is not trained (converging there is impossible, the exact search proves it) and is reported as
unreachable, not as a failure.  Without ``turns`` the report is exactly the straight one.

Nothing is lost when a sweep stops early: ``on_result`` is called for every finished batch (the
CLI appends them to ``runs.csv`` at once), and an error names the batch that failed.
"""

from __future__ import annotations

import csv
import math
import os
import re
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from ..core.modes import params_for
from .seeds import run_seed, summarize

Job = tuple  # (v_d, seed, mode) as in gait_controller.analysis.reproduce, or (v_d, seed, mode, turn)
RUN_FIELDS = ("v_d", "seed", "mode", "converged", "steps", "rules", "legs_down")
TURN_RUN_FIELDS = ("v_d", "turn", "seed", "mode", "converged", "steps", "rules", "legs_down")
SPEED_FIELDS = (
    "v_d", "seeds", "converged", "converged_share", "steps_q1", "steps_median", "steps_q3",
    "rules_median", "legs_down_mean", "legs_down_bound", "legs_down_optimal",
    "paper_steps", "paper_rules",
)
TURN_FIELDS = (
    "v_d", "turn", "reachable", "seeds", "converged", "converged_share", "steps_q1", "steps_median", "steps_q3",
    "rules_median", "legs_down_mean", "legs_down_bound", "legs_down_optimum", "optimum_ratio",
)
DEFAULT_CONNECT_TIMEOUT_S = 10.0


class SweepError(RuntimeError):
    """A sweep that cannot start or could not finish; the message says why and what to do."""


# -- the work ---------------------------------------------------------------------------------
def make_jobs(speeds: list[float], seeds: int, mode: str, turns: list[float] | None = None,
              skip: set | None = None) -> list[Job]:
    """Seeds 0..seeds-1 at every speed, speed-major (the order of the report); with ``turns``,
    turn-major, then speed, leaving out the (v_d, turn) cells in ``skip``."""
    if turns is None:
        return [(v, s, mode) for v in speeds for s in range(seeds)]
    skip = skip or set()
    return [(v, s, mode, k) for k in turns for v in speeds if (v, k) not in skip for s in range(seeds)]


def run_batch(batch: list[Job], fast: bool = True) -> dict:
    """Train a batch of jobs: {"runs": one dict per job (the fields of :func:`reproduce.run_seed`),
    in order; "learner": {mode: "fast" or "core: <why>"}} (what this worker process used).

    This is the function the local processes and the Dask workers run.  With ``fast`` the C
    kernel runs every job whose mode it supports and has verified against the core in this
    process; the rest, and everything with ``fast=False``, runs on the Python core.
    """
    from ..training import fastpath

    out: list[dict | None] = [None] * len(batch)
    used: dict[str, str] = {}
    by_mode: dict[str, list[int]] = {}
    for i, job in enumerate(batch):
        by_mode.setdefault(job[2], []).append(i)
    for mode, idx in by_mode.items():
        params = params_for(mode)
        if fast and fastpath.verified(params):
            used[mode] = "fast"
            results = fastpath.train_many([(batch[i][0], batch[i][1], _turn(batch[i])) for i in idx], params)
            for i, r in zip(idx, results):
                out[i] = {
                    "v_d": batch[i][0],
                    "seed": batch[i][1],
                    "mode": mode,
                    "converged": r.converged,
                    "steps": r.steps,
                    "rules": r.rules,
                    "legs_down": r.legs_down_mean(),
                }
                if len(batch[i]) > 3:
                    out[i]["turn"] = batch[i][3]
        else:
            used[mode] = "Python core (" + engine_info(mode, fast) + ")"
            for i in idx:
                out[i] = run_seed(*batch[i])
    return {"runs": out, "learner": used}


def _turn(job: Job) -> float:
    return job[3] if len(job) > 3 else 0.0


def engine_info(mode: str, fast: bool = True) -> str:
    """Why this process would not use the fast path for ``mode`` ("" when it would)."""
    from ..training import fastpath

    if not fast:
        return "fast path switched off"
    params = params_for(mode)
    ok, why = fastpath.supports(params)
    if not ok:
        return why or "unsupported parameters"
    st = fastpath.status()
    if not st["available"]:
        return f"fast path unavailable: {st['reason']}"
    if not fastpath.verified(params, warn=False):
        return "fast path disagreed with the Python core in its self-check"
    return ""


def make_batches(jobs: list[Job], size: int) -> list[list[Job]]:
    return [jobs[i:i + size] for i in range(0, len(jobs), size)]


def default_batch_size(n_jobs: int, workers: int, fast: bool) -> int:
    """Enough batches for an even load and a live progress bar, few enough to keep overhead low."""
    if not fast:
        return 1
    return max(1, min(50, math.ceil(n_jobs / (8 * max(1, workers)))))


# -- executors --------------------------------------------------------------------------------
DASK_ADDRESS = re.compile(r"^(?:(tcp|tls|ws|wss|inproc|ucx)://)?(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.\-]+)(?::(\d{1,5}))?$")


def check_dask_address(addr: str) -> str:
    """'local' or a scheduler address such as tcp://10.0.0.5:8786 (scheme defaults to tcp)."""
    addr = addr.strip()
    if addr == "local":
        return addr
    m = DASK_ADDRESS.match(addr)
    if not m or (m.group(3) is not None and not 0 < int(m.group(3)) < 65536):
        raise SweepError(
            f"--dask {addr!r} is not a scheduler address: give 'local' or e.g. tcp://HOST:8786 "
            "(the address `dask scheduler` prints)"
        )
    if m.group(3) is None and m.group(1) in (None, "tcp", "tls"):
        raise SweepError(f"--dask {addr!r} has no port: the scheduler's default is 8786, e.g. tcp://{m.group(2)}:8786")
    return addr if m.group(1) else f"tcp://{addr}"


def _dask_client(addr: str, workers: int | None, timeout: float):
    """(client, cluster-or-None) for 'local' or an existing scheduler; SweepError when unreachable."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise SweepError("--dask needs dask.distributed: pip install 'hexgait[dask]'") from None
    if addr == "local":
        n = workers or os.cpu_count() or 1
        # processes, one thread each: the learner holds the GIL; no dashboard port to collide with
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
        try:
            return Client(cluster), cluster
        except Exception:
            cluster.close()
            raise
    try:
        client = Client(addr, timeout=f"{timeout}s")
    except (OSError, TimeoutError) as e:
        raise SweepError(
            f"cannot reach the Dask scheduler at {addr} within {timeout:g} s ({type(e).__name__}: {e}). "
            "Is `dask scheduler` running there and the port open? --dask local runs on this machine."
        ) from None
    if not client.scheduler_info().get("workers"):
        # a scheduler without workers would queue the sweep for ever
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not client.scheduler_info().get("workers"):
            time.sleep(0.2)
        if not client.scheduler_info().get("workers"):
            client.close()
            raise SweepError(f"the Dask scheduler at {addr} has no workers (start some with `dask worker {addr}`)")
    return client, None


def _batch_failed(i: int, batches: list[list[Job]], where: str, e: BaseException) -> SweepError:
    b = batches[i]
    def cell(j):
        return f"v_d = {j[0]}, turn {j[3]}, seed {j[1]}" if len(j) > 3 else f"v_d = {j[0]}, seed {j[1]}"

    return SweepError(f"batch {i + 1} of {len(batches)} ({cell(b[0])} to {cell(b[-1])}) failed {where}: "
                      f"{type(e).__name__}: {e}")


def _iter_processes(batches: list[list[Job]], fast: bool, workers: int) -> Iterable[tuple[int, dict]]:
    if workers == 1:
        for i, b in enumerate(batches):
            try:
                res = run_batch(b, fast)
            except Exception as e:
                raise _batch_failed(i, batches, "in this process", e) from e
            yield i, res
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed

    pool = ProcessPoolExecutor(max_workers=workers)
    try:
        futs = {pool.submit(run_batch, b, fast): i for i, b in enumerate(batches)}
        for f in as_completed(futs):
            try:
                res = f.result()
            except Exception as e:
                raise _batch_failed(futs[f], batches, "in a local worker process", e) from e
            yield futs[f], res
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _iter_dask(batches: list[list[Job]], fast: bool, client) -> Iterable[tuple[int, dict]]:
    from dask.distributed import as_completed

    futs: list = []
    try:
        futs = [client.submit(run_batch, b, fast, pure=False, key=f"hexgait-sweep-{os.getpid()}-{i}-{time.time_ns()}")
                for i, b in enumerate(batches)]
        index = {f.key: i for i, f in enumerate(futs)}
        for f in as_completed(futs):
            i = index[f.key]
            try:
                res = f.result()
            except Exception as e:
                raise _batch_failed(i, batches, "on a Dask worker", e) from e
            yield i, res
    finally:
        for f in futs:
            f.cancel()


# -- the sweep ----------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """The report (the object of ``hexgait reproduce --json``), every run, and how it ran."""

    report: dict
    runs: list[dict]
    engine: str
    learner: str
    seconds: float
    batches: int

    @property
    def steps(self) -> int:
        return sum(r["steps"] for r in self.runs)


def run_sweep(
    speeds: list[float],
    seeds: int,
    mode: str = "paper",
    dask: str | None = None,
    workers: int | None = None,
    fast: bool = True,
    progress: bool = True,
    batch_size: int | None = None,
    on_result: Callable[[list[dict]], None] | None = None,
    connect_timeout: float = DEFAULT_CONNECT_TIMEOUT_S,
    turns: list[float] | None = None,
) -> SweepResult:
    """Train seeds 0..seeds-1 at every speed and summarise (see the module docstring).

    ``dask``: None (local processes), ``"local"`` (a LocalCluster here) or a scheduler address.
    ``workers``: local processes, or LocalCluster workers (default: all cores).
    ``on_result(runs)`` is called with each finished batch, as it arrives.
    ``turns``: also sweep these turns (every (v_d, kappa) cell; see the module docstring).
    """
    from tqdm import tqdm

    if seeds < 1:
        raise SweepError(f"seeds must be positive, got {seeds}")
    if not speeds:
        raise SweepError("no speeds to sweep")
    params_for(mode)  # ValueError naming the known modes
    if workers is not None and workers < 1:
        raise SweepError(f"workers must be positive, got {workers}")
    addr = check_dask_address(dask) if dask is not None else None
    optimum: dict = {}
    if turns is not None:
        if not turns:
            raise SweepError("no turns to sweep")
        optimum = {(v, k): legs_down_optimum(v, k) for k in turns for v in speeds}
    unreachable = {c for c, o in optimum.items() if o is UNREACHABLE}
    jobs = make_jobs(speeds, seeds, mode, turns, unreachable)
    client = cluster = None
    if addr is None:
        n_workers = workers or os.cpu_count() or 1
        engine = "in-process" if n_workers == 1 else f"{n_workers} local processes"
    else:
        engine = "Dask LocalCluster" if addr == "local" else f"Dask scheduler {addr}"
        client, cluster = _dask_client(addr, workers, connect_timeout)  # fail before the progress bar
        n_workers = sum(w.get("nthreads", 1) for w in client.scheduler_info().get("workers", {}).values()) or 1
    size = batch_size or default_batch_size(len(jobs), n_workers, fast)
    batches = make_batches(jobs, size)
    it = _iter_processes(batches, fast, n_workers) if client is None else _iter_dask(batches, fast, client)
    got: list[list[dict] | None] = [None] * len(batches)
    t0 = time.perf_counter()
    learners: set[str] = set()
    try:
        bar = tqdm(total=len(jobs), desc=f"sweep {mode}", unit="seed", file=sys.stderr, disable=not progress,
                   dynamic_ncols=True)
        try:
            for i, res in it:
                got[i] = res["runs"]
                learners.update(res["learner"].values())
                if on_result is not None:
                    on_result(res["runs"])
                bar.update(len(res["runs"]))
        finally:
            bar.close()
            it.close()  # a pool shut down, Dask futures cancelled, also when stopped early
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    elapsed = time.perf_counter() - t0
    runs = [r for b in got for r in b]  # type: ignore[union-attr]
    if turns is None:
        by_speed: dict[float, list[dict]] = {v: [] for v in speeds}
        for r in runs:
            by_speed[r["v_d"]].append(r)
        report = {"mode": mode, "speeds": [summarize(v, by_speed[v], mode) for v in speeds]}
    else:
        by_cell: dict[tuple[float, float], list[dict]] = {(v, k): [] for k in turns for v in speeds}
        for r in runs:
            by_cell[(r["v_d"], r["turn"])].append(r)
        rows = [turning_row(v, k, by_cell[(v, k)], mode, optimum[(v, k)]) for k in turns for v in speeds]
        report = {"mode": mode, "turns": list(turns), "speeds": rows}
    if learners == {"fast"}:
        learner = "C fast path (bit-identical to the Python core)"
    elif "fast" in learners:
        learner = "C fast path on some workers, Python core on others (" + "; ".join(sorted(learners - {"fast"})) + ")"
    else:
        learner = "; ".join(sorted(learners)) or "none"
    return SweepResult(report, runs, engine, learner, elapsed, len(batches))


# -- turning cells --------------------------------------------------------------------------------
UNREACHABLE = "unreachable"  # legs_down_optimum's answer where no gait holds sigma = 1


def legs_down_optimum(v_d: float, turn: float):
    """The exact optimum's mean legs down at (v_d, turn); UNREACHABLE where sigma = 1 cannot be held;
    None where the search is not available (numpy missing) or failed (then the cell is trained)."""
    try:
        from ..policy.optimal import optimal_gait
    except ImportError:
        return None
    try:
        g = optimal_gait(v_d, turn=turn)
    except Exception:  # the optimum annotates the report: never lose a sweep over it
        return None
    return g.legs_down_mean if g.walkable else UNREACHABLE


def turning_row(v_d: float, turn: float, runs: list[dict], mode: str, optimum) -> dict:
    """One (v_d, turn) cell of a turning sweep: the straight summary plus turn, the per-side bound,
    the exact optimum, reachable and the ratio of the learnt legs down to the optimum."""
    from ..core.metrics import turning_legs_down_bound

    row = summarize(v_d, runs, mode)
    row["paper"] = row["paper"] if turn == 0.0 else None  # the paper's runs walked straight
    row["turn"] = turn
    row["legs_down_bound"] = turning_legs_down_bound(v_d, turn)
    row["reachable"] = optimum is not UNREACHABLE
    row["legs_down_optimum"] = None if optimum is UNREACHABLE else optimum
    ld = row["legs_down_mean"]
    row["optimum_ratio"] = ld / optimum if ld is not None and isinstance(optimum, float) and optimum > 0 else None
    return row


def write_turn_csv(rows: list[dict], path: Path) -> Path:
    """One row per (v_d, turn) cell (TURN_FIELDS); empty fields where a value does not exist."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=TURN_FIELDS)
        w.writeheader()
        for s in rows:
            w.writerow({k: ("" if s.get(k) is None else s.get(k)) for k in TURN_FIELDS})
    return path


# -- files ----------------------------------------------------------------------------------------
def optimum_legs_down(speeds: list[float]) -> dict[float, float | None]:
    """The best periodic gait's mean legs down per speed (gait_controller.policy.optimal), where it exists."""
    try:
        from ..policy.optimal import optimal_gait
    except ImportError:
        return {v: None for v in speeds}
    out: dict[float, float | None] = {}
    for v in speeds:
        try:
            g = optimal_gait(v)
            out[v] = g.legs_down_mean if g.walkable else None
        except Exception:  # the optimum is an annotation of the plot: never lose a sweep over it
            out[v] = None
    return out


class RunLog:
    """``runs.csv`` written as batches arrive (so an interrupted sweep keeps what it finished)."""

    def __init__(self, path: Path, turning: bool = False):
        self.path = path
        self.fields = TURN_RUN_FIELDS if turning else RUN_FIELDS
        path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(path, "w", newline="")
        self._w = csv.DictWriter(self._f, fieldnames=self.fields)
        self._w.writeheader()
        self.count = 0

    def __call__(self, runs: list[dict]) -> None:
        for r in runs:
            self._w.writerow({k: r[k] for k in self.fields})
        self._f.flush()
        self.count += len(runs)

    def close(self) -> None:
        self._f.close()

    def rewrite_sorted(self, runs: list[dict]) -> None:
        """The complete file in report order (speed, then seed)."""
        self.close()
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self.fields)
            w.writeheader()
            for r in runs:
                w.writerow({k: r[k] for k in self.fields})
        os.replace(tmp, self.path)


def write_speed_csv(report: dict, optimum: dict[float, float | None], path: Path) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=SPEED_FIELDS)
        w.writeheader()
        for s in report["speeds"]:
            paper = s["paper"] or {}
            row = {k: s.get(k) for k in SPEED_FIELDS}
            row.update(legs_down_optimal=optimum.get(s["v_d"]), paper_steps=paper.get("steps"),
                       paper_rules=paper.get("rules"))
            w.writerow({k: ("" if v is None else v) for k, v in row.items()})
    return path


def sweep_png(report: dict, optimum: dict[float, float | None], path: Path, title: str = "",
              bound: Callable[[float], float] | None = None, bound_label: str = "bound 6k/(k+1)") -> Path:
    """Three panels against v_d: share converged, steps to converge (median, quartiles), legs down."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = report["speeds"]
    v = [s["v_d"] for s in rows]
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.5), dpi=110, sharex=True)
    ax = axes[0]
    ax.plot(v, [100.0 * s["converged_share"] for s in rows], "o-", color="tab:blue", label="converged within 3000 steps")
    ax.axhline(99.0, color="grey", linestyle=":", linewidth=0.8, label="99 %")
    ax.set_ylabel("seeds converged (%)")
    ax.set_ylim(-3, 103)
    ax.legend(loc="best", fontsize=8)

    ax = axes[1]
    pts = [(s["v_d"], s["steps_q1"], s["steps_median"], s["steps_q3"]) for s in rows if s["steps_median"] is not None]
    if pts:
        xs, q1, med, q3 = zip(*pts)
        ax.fill_between(xs, q1, q3, color="tab:orange", alpha=0.25, label="quartiles")
        ax.plot(xs, med, "o-", color="tab:orange", label="median (converged seeds)")
    paper = [(s["v_d"], s["paper"]["steps"]) for s in rows if s["paper"]]
    if paper:
        ax.plot(*zip(*paper), "k*", markersize=10, label="paper's single runs")
    ax.set_ylabel("steps to converge")
    if pts or paper:  # a sweep where no seed converged has nothing to label here
        ax.legend(loc="upper left", fontsize=8)

    ax = axes[2]
    ld = [(s["v_d"], s["legs_down_mean"]) for s in rows if s["legs_down_mean"] is not None]
    if ld:
        ax.plot(*zip(*ld), "o-", color="tab:green", label="learned (mean over converged seeds)")
    # the bound is a step function of v_d (k = floor(1/v_d)): drawn on a fine grid, not between samples
    from ..core.metrics import legs_down_bound

    bound = bound or legs_down_bound
    lo, hi = min(v), max(v)
    grid = [lo + (hi - lo) * i / 400 for i in range(401)] if hi > lo else [lo]
    ax.plot(grid, [bound(x) for x in grid], "--", color="grey", linewidth=1, label=bound_label)
    opt = [(x, optimum.get(x)) for x in v if optimum.get(x) is not None]
    if opt:
        ax.plot(*zip(*opt), "s", markerfacecolor="none", color="tab:red", label="optimal gait")
    ax.set_ylabel("legs in power stroke")
    ax.set_xlabel("desired furthering per step v_d")
    ax.legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
