"""hexgait demo: the main job from nothing: build the FMUs, run the speed ramp, review it (text and a PNG:
the gait diagram beside the X-Y path walked)."""

from __future__ import annotations

HELP = "build the FMUs if needed (training the bank), run the speed-ramp scenario, review its log"

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--build-dir", default=None, help="FMUs, log and PNG go here (default: $HEXGAIT_BUILD_DIR, "
                   "else the clone's build/, else ~/.cache/hexgait/build)")
    p.add_argument("--scenario", default="speed-ramp", help="library scenario or TOML file (default speed-ramp)")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from scenarios.mcaplog import LAYOUT_PATH
    from scenarios.review import format_review, gait_png, review
    from scenarios.runner import RunError, SetupError, run_with_fmus
    from scenarios.scenario import ScenarioError, load_scenario, resolve_scenario_path

    from fmu_src.build_dir import build_dir_arg
    from ..cli import CliError
    from .run import format_result

    try:
        scenario = load_scenario(resolve_scenario_path(args.scenario))
    except ScenarioError as e:
        raise CliError(str(e)) from None
    build = build_dir_arg(args.build_dir)
    out = build / "runs" / f"{scenario.name}.mcap"
    png = build / "runs" / f"{scenario.name}.png"
    print(f"hexgait demo: scenario {scenario.name!r} ({scenario.description})", flush=True)
    try:
        result = run_with_fmus(scenario, out, build, progress=True, announce=True)
    except RunError as e:
        result = e.result
    except SetupError as e:
        raise CliError(str(e)) from None
    print(format_result(result))
    print()
    report = review(out)
    if report["steps"]:
        gait_png(out, png, report)
    print(format_review(report))
    print()
    print(f"MCAP log:        {out.resolve()}")
    if report["steps"]:
        print(f"review PNG:      {png.resolve()} (the gait diagram beside the X-Y path walked)")
    print(f"Foxglove layout: {LAYOUT_PATH.resolve()}")
    print("open the log in Foxglove (File > Open local file), then Layouts > Import from file... and pick the layout")
    if result.error:
        return 3
    return 0 if result.ok else 1
