"""hexgait reproduce: the paper's experiment (section 5) over many seeds, reported honestly."""


from __future__ import annotations

HELP = "the paper's experiment over many seeds, summarised against the paper"

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", type=int, default=100, help="seeds 0..N-1 per speed (default 100)")
    p.add_argument("--vd", default="0.9,0.4,0.1", help="speeds, '0.9,0.4,0.1' or 'start:stop:step'")
    p.add_argument("--mode", default="paper", help="learner mode (default: paper)")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--no-fast", action="store_true", help="train on the Python learner core, not the C fast path (same results, slower)")


def num(v, fmt: str) -> str:
    """A table cell: ``v`` formatted, "-" where there is none (no seed converged)."""
    return format(v, fmt) if v is not None else "-"


def steps_cell(s: dict) -> str:
    """The "steps q1/med/q3" cell of a row of the report (quartiles over converged seeds)."""
    return f"{num(s['steps_q1'], '.0f')}/{num(s['steps_median'], '.0f')}/{num(s['steps_q3'], '.0f')}"


def format_table(report: dict) -> str:
    rows = [
        f"hexgait reproduce, {report['mode']} mode",
        f"{'v_d':>5} {'seeds':>5} {'conv.':>6} {'steps q1/med/q3':>17} {'rules':>6} {'legs down':>9} {'bound':>6} | paper: steps rules",
    ]
    for s in report["speeds"]:
        steps = steps_cell(s)
        paper = s["paper"]
        ptxt = f"{paper['steps']:>5} {paper['rules']:>5}  ({paper['gait']})" if paper else "    -     -"
        rows.append(
            f"{s['v_d']:>5.2f} {s['seeds']:>5} {s['converged_share']:>6.0%} {steps:>17} {num(s['rules_median'], '.0f'):>6}"
            f" {num(s['legs_down_mean'], '.2f'):>9} {s['legs_down_bound']:>6.2f} | {ptxt}"
        )
    rows.append("conv. = share of seeds converged within 3000 steps (paper: failures 'very rare');")
    rows.append("steps and rules over converged seeds; legs down = mean legs in power stroke over the last 50 steps.")
    return "\n".join(rows)


def run(args: argparse.Namespace) -> int:
    from ..cli import CliError, parse_speeds
    from gait_controller.core.modes import params_for
    from gait_controller.analysis.reproduce import reproduce

    if args.seeds < 1:
        raise CliError(f"--seeds must be positive, got {args.seeds}")
    speeds = parse_speeds(args.vd)
    try:
        params_for(args.mode)
    except ValueError as e:
        raise CliError(str(e)) from None
    report = reproduce(speeds, args.seeds, args.mode, args.workers, fast=not args.no_fast)
    print(json.dumps(report) if args.json else format_table(report))
    return 0
