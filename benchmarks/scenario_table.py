"""The table of the scenario library in docs/scenarios.md, made from runs (so that it cannot go stale).

Runs every scenario of ``scenarios/library/`` through the FMUs of the default build (the native
pair where a C compiler exists: it gives the same gait steps, bit for bit, as the pythonfmu pair,
only faster) and prints the markdown table: per scenario its description, the falls, the share
of steps with dx = v_d and, per constant segment (without its first ``transient`` steps), the
gait and the mean legs down against the bound 6k/(k+1) (turning at a constant turn: per side,
``gait_controller.core.metrics.turning_legs_down_bound``), and for the scenarios that turn where the
walk ended: the distance from the start and, for a path, the largest distance from it.  Every figure is a count or a mean of a
deterministic run: the same code and bank give the same table on any machine.

    python -m benchmarks.scenario_table [--build-dir DIR] [--pythonfmu]   # print the table
    python -m benchmarks.scenario_table --check docs/scenarios.md    # exit 1 if the page's table differs
    python -m benchmarks.scenario_table --write docs/scenarios.md    # put the table into the page

docs/scenarios.md holds the table between the lines ``<!-- scenario-table:begin -->`` and
``<!-- scenario-table:end -->``; ``tests/test_scenario_run.py`` checks that it equals this output.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from benchmarks import doc_tables

BEGIN = "<!-- scenario-table:begin -->"
END = "<!-- scenario-table:end -->"
GROUP_ABOVE = 3  # more constant segments than this are summarised per gait


def run_library(build_dir: str | Path, native: bool = True) -> list[tuple[object, object]]:
    """(scenario, RunResult) for every library scenario, in name order, without logs."""
    from fmu_src.native_build import ensure_native
    from scenarios.runner import FmuCoSimulation, default_bank, ensure_fmus, run_scenario
    from scenarios.scenario import library_dir, load_scenario

    build_dir = Path(build_dir)
    ensure_fmus(build_dir, progress=False)
    fmu_dir = build_dir
    if native:
        ensure_native(build_dir / "native", default_bank(build_dir, progress=False).path)
        fmu_dir = build_dir / "native"
    out = []
    for path in sorted(library_dir().glob("*.toml"), key=lambda p: p.stem):
        sc = load_scenario(path)
        cosim = FmuCoSimulation(fmu_dir, sc.algorithm, sc.gait_period, sc.step_size, sc.learning, sc.seed)
        out.append((sc, run_scenario(sc, cosim)))
    return out


def _segment_rows(sc, steps) -> list[dict]:
    from gait_controller.core.metrics import turning_legs_down_bound
    from scenarios.runner import segment_stats

    rows = []
    for seg in sc.segments():
        if seg.kind != "constant" or seg.v_d_first <= 0.0:
            continue
        st = segment_stats(steps, seg, sc.expect.transient)
        if st is None:
            continue
        failed = [i + 1 for i, ok in enumerate(seg.leg_ok) if not ok]
        # The bound at the segment's turn (6k/(k+1) walking straight); none where the turn varies
        # (a path's pursuit, a [turn] change inside the segment) or a leg is out.
        turns = {sc.turn_at(n) for n in range(st["first"], st["last"] + 1)}
        bound = None
        if not failed and sc.path is None and len(turns) == 1:
            bound = turning_legs_down_bound(seg.v_d_first, turns.pop())
        rows.append({"v_d": seg.v_d_first, "first": st["first"], "last": st["last"], "failed": failed,
                     "gait": st["gait"], "legs_down": st["legs_down"], "bound": bound})
    return rows


def _range(values: list[float], fmt: str) -> str:
    lo, hi = min(values), max(values)
    return format(lo, fmt) if format(lo, fmt) == format(hi, fmt) else f"{format(lo, fmt)}-{format(hi, fmt)}"


def segments_text(rows: list[dict]) -> str:
    """Each constant segment, or for many of them one entry per gait over its speeds."""
    if len(rows) <= GROUP_ABOVE:
        parts = []
        for r in rows:
            leg = f", leg {'/'.join(map(str, r['failed']))} out" if r["failed"] else ""
            bound = f" (bound {r['bound']:.2f})" if r["bound"] is not None else ""
            parts.append(f"{r['first']}-{r['last']}{leg}: {r['gait']}, {r['legs_down']:.2f}{bound}")
        return "; ".join(parts)
    groups: list[tuple[str, list[dict]]] = []
    for r in sorted(rows, key=lambda r: r["v_d"]):
        if groups and groups[-1][0] == r["gait"]:
            groups[-1][1].append(r)
        else:
            groups.append((r["gait"], [r]))
    return f"{len(rows)} constant segments: " + "; ".join(
        f"v_d {_range([r['v_d'] for r in g], 'g')} {name}, {_range([r['legs_down'] for r in g], '.2f')}"
        for name, g in groups)


def table_rows(runs) -> list[dict]:
    from gait_controller.training.loop import good_step

    out = []
    for sc, result in runs:
        steps = result.steps
        walking = [s for s in steps if s.v_d > 0.0]
        good = sum(1 for s in walking if good_step(s.stable, s.dx, s.v_d))
        out.append({"scenario": sc.name, "description": sc.description, "steps": len(steps),
                    "falls": sum(1 for s in steps if not s.stable),
                    "good_share": good / len(walking) if walking else 1.0,
                    "segments": segments_text(_segment_rows(sc, steps)), "ok": result.ok,
                    "pose": pose_text(sc, result)})
    return out


def pose_text(sc, result) -> str:
    """Where a turning walk ended (distance from the start) and, for a path, its largest error."""
    import math

    from scenarios.runner import path_errors

    turns = sc.path is not None or any(v != 0.0 for _s, v in sc.turn_points)
    if not turns or not result.steps:
        return ""
    x, y, _ = result.steps[-1].pose
    text = f"ends {math.hypot(x, y):.2f} from the start"
    if sc.path is not None:
        text = ("path's end reached" if result.reached else "path's end NOT reached") + f", {text}; " \
               f"max path error {max(path_errors(sc, result.steps)):.2f}"
    return text


def markdown(rows: list[dict]) -> str:
    lines = ["| scenario | what it shows | steps | falls | steps with dx = v_d | gait and mean legs down "
             "per constant segment (without its first `transient` steps) | turning: where it went (units) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        share = f"{100 * r['good_share']:.1f} %"
        lines.append(f"| `{r['scenario']}` | {r['description']} | {r['steps']} | {r['falls']} | {share} | {r['segments']} "
                     f"| {r['pose']} |")
    return "\n".join(lines)


def readme_table(text: str) -> str:
    """The table between the markers of a page's text."""
    return doc_tables.page_table(text, BEGIN, END)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build-dir", default=None, help="the build to run (default: hexgait's default build folder)")
    ap.add_argument("--pythonfmu", action="store_true", help="run the pythonfmu FMUs instead of the native ones")
    ap.add_argument("--check", metavar="PAGE", help="compare with the table in this file; exit 1 if it differs")
    ap.add_argument("--write", metavar="PAGE", help="replace the table in this file")
    a = ap.parse_args(argv)
    from fmu_src.build_dir import build_dir_arg
    from fmu_src.native_build import NativeBuildError

    build = build_dir_arg(a.build_dir)
    try:
        runs = run_library(build, native=not a.pythonfmu)
    except NativeBuildError as e:
        print(f"scenario_table: no native FMUs ({e}); running the pythonfmu FMUs", file=sys.stderr)
        runs = run_library(build, native=False)
    table = markdown(table_rows(runs))
    return doc_tables.check_or_write(table, "scenario table", "benchmarks.scenario_table", BEGIN, END, a.check, a.write)

if __name__ == "__main__":
    sys.exit(main())
