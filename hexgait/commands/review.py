"""hexgait review: a run's summary, gait diagram and X-Y path, from its MCAP log alone."""

from __future__ import annotations

HELP = "summarise a run from its MCAP log: falls, dx against v_d, legs down and gait per segment, the pose and path walked"

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", help="MCAP log written by hexgait run")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--png", default=None,
                   help="draw the gait diagram (like paper Figs 6-8) and beside it the X-Y path walked to this PNG file")
    p.add_argument("--transient", type=int, default=None,
                   help="steps skipped at the start of each segment (default: the run's own setting, else 5)")


def run(args: argparse.Namespace) -> int:
    from scenarios.review import ReviewError, format_review, gait_png, review

    from ..cli import CliError

    if args.transient is not None and args.transient < 0:
        raise CliError(f"--transient must be >= 0, got {args.transient}")
    try:
        report = review(args.log, args.transient)
        if args.png:
            report["png"] = str(gait_png(args.log, args.png, report))
    except ReviewError as e:
        raise CliError(str(e)) from None
    if args.json:
        print(json.dumps(report))
    else:
        print(format_review(report))
        if args.png:
            print(f"gait diagram and X-Y path: {report['png']}")
    return 0
