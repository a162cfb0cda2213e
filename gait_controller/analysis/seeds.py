"""One seed's training run and one speed's summary over seeds: the rows both ``hexgait reproduce``
(:mod:`.reproduce`) and ``hexgait sweep`` (:mod:`.sweep`) report."""

from __future__ import annotations

import statistics

from ..core.metrics import PAPER_FAILURES, PAPER_RUNS, legs_down_bound
from ..core.modes import params_for
from ..training.loop import CONVERGENCE_WINDOW, train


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
