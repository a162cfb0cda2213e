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
    p.add_argument("--dask", metavar="ADDR", default=None,
                   help="run on Dask distributed: a scheduler address (tcp://host:8786) or 'local' for a LocalCluster here")
    p.add_argument("--workers", type=int, default=None, help="local processes, or LocalCluster workers (default: all cores)")
    p.add_argument("--out", default=None, help="output folder (default build/sweeps/<mode>-<seeds>seeds)")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object (as hexgait reproduce --json)")
    p.add_argument("--no-fast", action="store_true", help="use the Python learner core, not the C fast path (same results, slower)")
    p.add_argument("--batch-size", type=int, default=None, help="seeds per task (default: chosen from the job count)")
    p.add_argument("--connect-timeout", type=float, default=10.0, help="seconds to wait for a Dask scheduler (default 10)")


def check_range(text: str) -> None:
    """Refuse 'start:stop:step' ranges that do not land on stop (parse_speeds would round)."""
    from ..cli import CliError

    if ":" not in text:
        return
    parts = text.split(":")
    if len(parts) != 3:
        raise CliError(f"speed range {text!r}: give start:stop:step, e.g. 0.05:0.95:0.05")
    try:
        start, stop, step = (float(x) for x in parts)
    except ValueError:
        raise CliError(f"speed range {text!r}: start, stop and step must be numbers") from None
    if not step > 0:
        raise CliError(f"speed range {text!r}: step must be positive, got {parts[2]}")
    if stop < start:
        raise CliError(f"speed range {text!r}: stop {parts[1]} is below start {parts[0]}")
    n = (stop - start) / step
    if abs(n - round(n)) > 1e-6:
        raise CliError(f"speed range {text!r}: stop is not start plus a whole number of steps ({n:.3g} steps)")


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
    out = Path(args.out or f"build/sweeps/{args.mode}-{args.seeds}seeds")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise CliError(f"cannot create the output folder {out}: {e}") from None

    log = RunLog(out / "runs.csv")
    try:
        res = run_sweep(speeds, args.seeds, args.mode, dask=args.dask, workers=args.workers, fast=not args.no_fast,
                        batch_size=args.batch_size, on_result=log, connect_timeout=args.connect_timeout)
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
    optimum = optimum_legs_down(speeds)
    (out / "sweep.json").write_text(json.dumps(report, indent=1) + "\n")
    write_speed_csv(report, optimum, out / "summary.csv")
    title = f"hexgait sweep, {args.mode} mode, {args.seeds} seeds per speed"
    png = sweep_png(report, optimum, out / "sweep.png", title)
    info = (
        f"{len(res.runs)} runs ({res.steps} learner steps) in {res.seconds:.1f} s on {res.engine}, "
        f"{res.learner}; {res.steps / max(res.seconds, 1e-9):,.0f} steps/s\n"
        f"wrote {out / 'sweep.json'}, {out / 'summary.csv'}, {out / 'runs.csv'}, {png}"
    )
    if args.json:
        print(json.dumps(report))
        print(info, file=sys.stderr)
    else:
        table = format_table(report).splitlines()
        table[0] = f"hexgait sweep, {args.mode} mode"
        print("\n".join(table))
        print(info)
    return 0
