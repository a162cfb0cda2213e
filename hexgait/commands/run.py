"""hexgait run: one scenario through the two FMUs (fmpy master), logged to MCAP, expectations checked."""

from __future__ import annotations

HELP = "run a scenario (TOML) through the two FMUs, write an MCAP log, check its expectations"

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario TOML file, or the name of a library scenario (e.g. speed-ramp)")
    p.add_argument("--out", default=None, help="MCAP log to write (default BUILD_DIR/runs/<scenario name>.mcap)")
    p.add_argument("--build-dir", default=None, help="where the FMUs are (built there if missing or stale; default: "
                   "$HEXGAIT_BUILD_DIR, else the clone's build/, else ~/.cache/hexgait/build)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--native", dest="native", action="store_true", default=None,
                       help="use the Python-free C FMUs in BUILD_DIR/native (built there if missing or stale; needs a C compiler); "
                            "the default where a C compiler is found")
    which.add_argument("--pythonfmu", dest="native", action="store_false", default=None,
                       help="use the pythonfmu FMUs in BUILD_DIR (the default where no C compiler is found)")
    which.add_argument("--system", action="store_true",
                       help="use BUILD_DIR/native/HexapodWalk.fmu: controller and plant coupled inside one native FMU")
    which.add_argument("--ssp", default=None, metavar="FILE",
                       help="use the FMUs and parameter set of an SSP package (HexapodWalk.ssp, written by hexgait build) instead of BUILD_DIR")


def result_dict(result) -> dict:
    return {
        "scenario": result.scenario.name,
        "out": str(result.out) if result.out else None,
        "ok": result.ok,
        "interrupted": result.interrupted,
        "error": result.error,
        "summary": result.summary(),
        "seconds": result.seconds,
        "checks": [c.to_dict() for c in result.checks],
        "failed": [c.name for c in result.failed_checks],
    }


def format_result(result) -> str:
    s = result.summary()
    lines = [
        f"scenario {s['scenario']!r}: {s['steps']} of {result.scenario.steps} gait steps in {result.seconds:.1f} s, "
        f"{s['falls']} falls, x {s['x']:.1f} units, mean dx {s['mean_dx']:.3f}, {s['rules']} rules",
    ]
    sc = result.scenario
    turns = sc.path is not None or any(v != 0.0 for _s, v in sc.turn_points)
    if turns and "world_x" in s:
        path = f", max path error {s['max_path_error']:.2f} units" if "max_path_error" in s else ""
        lines.append(f"  pose ({s['world_x']:.1f}, {s['world_y']:.1f}) heading {s['heading']:.3f} rad, "
                     f"{s['from_start']:.2f} units from the start{path}")
    interrupted = result.interrupted
    if result.error and not interrupted:
        lines.append(f"RUN FAILED: {result.error}")
    for c in result.checks:
        lines.append(f"  [{'ok' if c.ok else 'FAILED'}] {c.name}: {c.detail}")
    if interrupted:
        lines.append("  (interrupted: expectations not judged)")
    elif not result.checks:
        lines.append("  (no expectations in the scenario)")
    if result.out:
        lines.append(f"log: {result.out}")
    if interrupted:
        pass
    elif result.ok:
        lines.append("expectations hold")
    elif result.failed_checks:
        lines.append("expectations FAILED: " + "; ".join(c.name for c in result.failed_checks))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    import sys

    from scenarios.runner import RunError, SetupError, choose_build, run_with_fmus, run_with_ssp, run_with_system
    from scenarios.scenario import ScenarioError, load_scenario, resolve_scenario_path

    from fmu_src.build_dir import build_dir_arg
    from ..cli import CliError
    from scenarios.runner import RunInterrupted

    try:
        scenario = load_scenario(resolve_scenario_path(args.scenario))
    except ScenarioError as e:
        raise CliError(str(e)) from None
    args.build_dir = str(build_dir_arg(args.build_dir))  # one build per installation (fmu_src/build_dir.py)
    out = Path(args.out) if args.out else Path(args.build_dir) / "runs" / f"{scenario.name}.mcap"
    try:
        if args.ssp:
            result = run_with_ssp(scenario, out, args.ssp, progress=not args.no_progress)
        elif args.system:
            print("hexgait run: HexapodWalk.fmu (native, controller and plant in one FMU)", file=sys.stderr, flush=True)
            result = run_with_system(scenario, out, Path(args.build_dir), progress=not args.no_progress)
        else:
            native, which = choose_build(args.native)
            print(f"hexgait run: {which}", file=sys.stderr, flush=True)
            result = run_with_fmus(scenario, out, Path(args.build_dir), progress=not args.no_progress, native=native)
    except RunError as e:
        result = e.result
    except SetupError as e:
        raise CliError(str(e)) from None
    except RunInterrupted as e:
        # What ran, no verdicts (steps never reached would fail every expectation); the CLI then
        # says "hexgait run: interrupted" with the log's path and exits 130.
        print(json.dumps(result_dict(e.result)) if args.json else format_result(e.result), flush=True)
        raise
    print(json.dumps(result_dict(result)) if args.json else format_result(result))
    if result.error:
        return 3
    return 0 if result.ok else 1
