"""hexgait sweep: many seeds at many speeds, on local processes or Dask, with table, CSV, JSON and plots."""


from __future__ import annotations

HELP = "train many seeds over a range of speeds (local processes or Dask) and tabulate/plot the results"

import argparse
import json
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vd", default="0.05:0.95:0.05", help="speeds: 'start:stop:step' (stop included) or '0.9,0.4,0.1' (default 0.05:0.95:0.05)")
    p.add_argument("--seeds", type=int, default=100, help="seeds 0..N-1 per speed (default 100)")
    p.add_argument("--mode", default="paper", help="learner mode (default: paper)")
    p.add_argument("--turn", default=None, metavar="K",
                   help="also sweep turns kappa in [-1, 1]: one value, a list '-0.5,0.25,1' or a grid 'start:stop:step' "
                        "(stop included); every (v_d, kappa) cell, beside the exact optimum there (default: straight only)")
    p.add_argument("--dask", metavar="ADDR", default=None,
                   help="run on Dask distributed: a scheduler address (tcp://host:8786) or 'local' for a LocalCluster here")
    p.add_argument("--workers", type=int, default=None, help="local processes, or LocalCluster workers (default: all cores)")
    p.add_argument("--out", default=None, help="output folder (default build/sweeps/<mode>-<seeds>seeds)")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object (as hexgait reproduce --json)")
    p.add_argument("--no-fast", action="store_true", help="use the Python learner core, not the C fast path (same results, slower)")
    p.add_argument("--batch-size", type=int, default=None, help="seeds per task (default: chosen from the job count)")
    p.add_argument("--connect-timeout", type=float, default=10.0, help="seconds to wait for a Dask scheduler (default 10)")


def whole_steps(text: str, label: str, example: str) -> tuple[float, float, int]:
    """``(start, step, n)`` of a 'start:stop:step' range that lands on stop after n whole steps; else a
    CliError naming ``label`` (a ValueError where a part is not a number: the caller words it)."""
    from ..cli import CliError

    parts = text.split(":")
    if len(parts) != 3:
        raise CliError(f"{label} {text!r}: give start:stop:step, e.g. {example}")
    start, stop, step = (float(x) for x in parts)
    if not step > 0:
        raise CliError(f"{label} {text!r}: step must be positive, got {parts[2]}")
    if stop < start:
        raise CliError(f"{label} {text!r}: stop {parts[1]} is below start {parts[0]}")
    n = (stop - start) / step
    if abs(n - round(n)) > 1e-6:
        raise CliError(f"{label} {text!r}: stop is not start plus a whole number of steps ({n:.3g} steps)")
    return start, step, int(round(n))


def check_range(text: str) -> None:
    """Refuse 'start:stop:step' ranges that do not land on stop (parse_speeds would round)."""
    from ..cli import CliError

    if ":" not in text:
        return
    try:
        whole_steps(text, "speed range", "0.05:0.95:0.05")
    except ValueError:
        raise CliError(f"speed range {text!r}: start, stop and step must be numbers") from None


def parse_turns(text: str) -> list[float]:
    """'0.5', '-0.5,0.25,1' or 'start:stop:step' (stop included, whole steps) -> turns in [-1, 1]."""
    import math

    from ..cli import CliError

    text = text.strip()
    try:
        if ":" in text:
            start, step, n = whole_steps(text, "--turn", "-0.5:0.5:0.25")
            turns = [round(start + i * step, 10) for i in range(n + 1)]
        else:
            turns = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise CliError(f"cannot read turns {text!r}: give a number in [-1, 1], '-0.5,0.25,1' or 'start:stop:step'") from None
    bad = [k for k in turns if not (math.isfinite(k) and -1.0 <= k <= 1.0)]
    if not turns or bad:
        raise CliError(f"turns must lie in [-1, 1] (0 = straight, > 0 = left); got {', '.join(map(repr, bad)) or 'none'}")
    turns = [k + 0.0 for k in turns]  # -0.0 is straight
    if len(set(turns)) != len(turns):
        raise CliError(f"--turn {text!r} names a turn twice")
    return turns


def turning_table(report: dict) -> str:
    """Per turn, one line per speed: converged, median steps, legs down beside the exact optimum."""
    from .reproduce import num, steps_cell

    rows = [f"hexgait sweep, {report['mode']} mode, turning",
            f"{'turn':>6} {'v_d':>5} {'seeds':>5} {'conv.':>6} {'steps q1/med/q3':>17} {'rules':>6} {'legs down':>9}"
            f" {'optimum':>8} {'ratio':>7} {'bound':>6}"]
    for s in report["speeds"]:
        if not s["reachable"]:
            rows.append(f"{s['turn']:>6g} {s['v_d']:>5.2f}  sigma = 1 unreachable (no gait holds both strides): not trained")
            continue
        steps = steps_cell(s)
        ratio = f"{s['optimum_ratio']:.1%}" if s["optimum_ratio"] is not None else "-"
        rows.append(
            f"{s['turn']:>6g} {s['v_d']:>5.2f} {s['seeds']:>5} {s['converged_share']:>6.0%} {steps:>17}"
            f" {num(s['rules_median'], '.0f'):>6} {num(s['legs_down_mean'], '.3f'):>9}"
            f" {num(s['legs_down_optimum'], '.3f'):>8} {ratio:>7} {s['legs_down_bound']:>6.2f}"
        )
    rows.append("conv. = share of seeds converged within 3000 steps (the last 50 steps stable with sigma = 1);")
    rows.append("optimum = exact best gait's mean legs down at (v_d, turn) (hexgait optimal --turn); ratio = legs down / optimum.")
    return "\n".join(rows)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..cli import CliError, parse_speeds
    from gait_controller.core.modes import params_for
    from gait_controller.analysis.sweep import RunLog, SweepError, optimum_legs_down, run_sweep, sweep_png, write_speed_csv
    from .reproduce import format_table

    if args.seeds < 1:
        raise CliError(f"--seeds must be positive, got {args.seeds}")
    if args.workers is not None and args.workers < 1:
        raise CliError(f"--workers must be positive, got {args.workers}")
    if args.batch_size is not None and args.batch_size < 1:
        raise CliError(f"--batch-size must be positive, got {args.batch_size}")
    if not args.connect_timeout > 0:
        raise CliError(f"--connect-timeout must be positive, got {args.connect_timeout}")
    check_range(args.vd)
    speeds = parse_speeds(args.vd)
    if len(set(speeds)) != len(speeds):
        raise CliError(f"--vd {args.vd!r} names a speed twice")
    try:
        params_for(args.mode)
    except ValueError as e:
        raise CliError(str(e)) from None
    turns = parse_turns(args.turn) if args.turn is not None else None
    out = Path(args.out or f"build/sweeps/{args.mode}-{args.seeds}seeds" + ("-turning" if turns is not None else ""))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise CliError(f"cannot create the output folder {out}: {e}") from None

    log = RunLog(out / "runs.csv", turning=turns is not None)
    try:
        res = run_sweep(speeds, args.seeds, args.mode, dask=args.dask, workers=args.workers, fast=not args.no_fast,
                        batch_size=args.batch_size, on_result=log, connect_timeout=args.connect_timeout, turns=turns)
    except SweepError as e:
        log.close()
        kept = f" ({log.count} finished runs kept in {log.path})" if log.count else ""
        raise CliError(f"{e}{kept}") from None
    except KeyboardInterrupt:
        log.close()
        print(f"hexgait sweep: {log.count} finished runs kept in {log.path}", file=sys.stderr)
        raise
    log.rewrite_sorted(res.runs)

    report = res.report
    if turns is not None:
        return _write_turning(args, out, res, turns)
    optimum = optimum_legs_down(speeds)
    (out / "sweep.json").write_text(json.dumps(report, indent=1) + "\n")
    write_speed_csv(report, optimum, out / "summary.csv")
    title = f"hexgait sweep, {args.mode} mode, {args.seeds} seeds per speed"
    png = sweep_png(report, optimum, out / "sweep.png", title)
    table = format_table(report).splitlines()
    table[0] = f"hexgait sweep, {args.mode} mode"
    return _print_report(args, res, [out / "sweep.json", out / "summary.csv", out / "runs.csv", png], "\n".join(table))


def _print_report(args: argparse.Namespace, res, files: list, table: str) -> int:
    """The report as JSON (--json; the run line on stderr) or as a table, then the run line: runs,
    steps, time, engine and the files written."""
    info = (
        f"{len(res.runs)} runs ({res.steps} learner steps) in {res.seconds:.1f} s on {res.engine}, "
        f"{res.learner}; {res.steps / max(res.seconds, 1e-9):,.0f} steps/s\n"
        f"wrote {', '.join(str(f) for f in files)}"
    )
    if args.json:
        print(json.dumps(res.report))
        print(info, file=sys.stderr)
    else:
        print(table)
        print(info)
    return 0


def turn_tag(turn: float) -> str:
    """File-name tag of a turn: turn+0.25, turn-0.5, turn0."""
    return f"turn{turn:+g}" if turn else "turn0"


def _write_turning(args: argparse.Namespace, out, res, turns: list[float]) -> int:
    """sweep.json (every cell), summary.csv (every cell), and per turn summary-<tag>.csv and sweep-<tag>.png."""
    from gait_controller.core.metrics import turning_legs_down_bound
    from gait_controller.analysis.sweep import sweep_png, write_turn_csv

    report = res.report
    (out / "sweep.json").write_text(json.dumps(report, indent=1) + "\n")
    files = [out / "sweep.json", write_turn_csv(report["speeds"], out / "summary.csv"), out / "runs.csv"]
    for k in turns:
        rows = [s for s in report["speeds"] if s["turn"] == k]
        files.append(write_turn_csv(rows, out / f"summary-{turn_tag(k)}.csv"))
        optimum = {s["v_d"]: s["legs_down_optimum"] for s in rows}
        title = f"hexgait sweep, {args.mode} mode, turn {k:g}, {args.seeds} seeds per speed"
        files.append(sweep_png({"mode": report["mode"], "speeds": rows}, optimum, out / f"sweep-{turn_tag(k)}.png", title,
                               bound=lambda v, k=k: turning_legs_down_bound(v, k) if v > 0 else 0.0,
                               bound_label="bound 3k_L/(k_L+1) + 3k_R/(k_R+1)"))
    return _print_report(args, res, files, turning_table(report))
