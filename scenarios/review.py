"""``hexgait review``: what a run did, from its MCAP log alone.

The review reads ``/hexapod/step`` and ``/log`` back, cuts the run into segments exactly as the
scenario's expectations do (:func:`scenarios.scenario.find_segments`: constant v_d and leg_ok
stretches, ramps between them) and reports per segment the mean dx against v_d, the mean legs in
power stroke against the bound 6k/(k+1) (DESIGN 3), the falls and the gait's name
(:func:`gait_controller.core.metrics.name_gait`: tripod, tetrapod-like, wave-like, standing, irregular).
The first ``transient`` steps of every segment are left out of the figures (the settling after a
change; the run's own setting, stored in the log's metadata, default 5).

The walk in the world comes from the pose in ``/hexapod/step`` (world_x, world_y, heading; a log
from before the plant had a pose walked straight, along X): the final pose, the path length (the
sum of the straight pieces between the poses after each gait step, from the start at the origin)
and, when the log's metadata names waypoints, the largest distance of a pose after a gait step
from the route through them (:func:`path_error`).  The PNG draws the X-Y path beside the gait diagram.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from .scenario import DEFAULT_TRANSIENT, find_segments
from .steps import GaitStep


class ReviewError(ValueError):
    """A file that is not a readable hexgait log; the message says why."""


def load_steps(path: str | Path) -> dict:
    from .mcaplog import read_log

    path = Path(path)
    if not path.exists():
        raise ReviewError(f"{path}: file not found")
    try:
        log = read_log(path)
    except Exception as e:  # the mcap reader raises several types for damaged files
        raise ReviewError(f"{path}: not a readable MCAP file ({type(e).__name__}: {e})") from None
    if "hexgait" not in log["metadata"] and not log["steps"]:
        raise ReviewError(f"{path}: no hexgait metadata and no /hexapod/step messages: not a hexgait run log")
    return log


def log_waypoints(meta: dict) -> list[tuple[float, float]]:
    """The waypoints a log's ``hexgait`` metadata names (``path_waypoints``, JSON), or []."""
    text = meta.get("path_waypoints")
    if not text:
        return []
    try:
        return [(float(x), float(y)) for x, y in json.loads(text)]
    except (ValueError, TypeError) as e:
        raise ReviewError(f"path_waypoints in the log's metadata is not a list of (X, Y): {text[:80]!r} ({e})") from None


def walked_points(steps: list[GaitStep]) -> list[tuple[float, float]]:
    """(X, Y) at the start (the origin) and after every gait step."""
    return [(0.0, 0.0)] + [s.pose[:2] for s in steps]


def path_length(points: list[tuple[float, float]]) -> float:
    return math.fsum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(points, points[1:]))


def path_error(points: list[tuple[float, float]], waypoints: list[tuple[float, float]], closed: bool = False) -> float:
    """The largest distance of a walked point from the route: the polyline through the waypoints
    in their order (back to the first when ``closed``), measured as the scenario's
    ``max_path_error`` expectation measures it (:class:`scenarios.pursuit.Polyline`).  0 without
    waypoints or points."""
    from .pursuit import Polyline

    if not waypoints or not points:
        return 0.0
    try:
        line = Polyline(waypoints, closed)
    except ValueError as e:
        raise ReviewError(f"the log's waypoints do not make a path: {e}") from None
    return max(line.distance(x, y) for x, y in points)


def review(path: str | Path, transient: int | None = None) -> dict:
    """The review of one log as a JSON-ready dict (see the module docstring)."""
    from gait_controller.core.metrics import legs_down_bound

    from .runner import segment_stats

    log = load_steps(path)
    steps: list[GaitStep] = log["steps"]
    meta = log["metadata"].get("hexgait", {})
    if transient is None:
        transient = int(meta.get("transient", DEFAULT_TRANSIENT))
    errors = [m for _t, level, m in log["logs"] if level >= 4]
    report: dict = {
        "log": str(path),
        "scenario": meta.get("scenario", ""),
        "planned_steps": int(meta["steps"]) if "steps" in meta else None,
        "steps": len(steps),
        "falls": sum(1 for s in steps if not s.stable),
        "x": steps[-1].x if steps else 0.0,
        "mean_dx": sum(s.dx for s in steps) / len(steps) if steps else 0.0,
        "rules": steps[-1].rule_count if steps else 0,
        "transient": transient,
        "errors": errors,
        "segments": [],
    }
    points = walked_points(steps)
    final = steps[-1].pose if steps else (0.0, 0.0, 0.0)
    report["pose"] = {"world_x": final[0], "world_y": final[1], "heading": final[2]}
    report["path_length"] = path_length(points)
    waypoints = log_waypoints(meta)
    if waypoints:
        report["waypoints"] = [list(p) for p in waypoints]
        report["path_closed"] = meta.get("path_closed") == "true"
        # The poses after the gait steps, as the expectation judges them (not the start point).
        report["max_path_error"] = path_error(points[1:], waypoints, report["path_closed"])
        result = log["metadata"].get("hexgait_result", {})
        if "path_reached" in result:
            report["path_reached"] = result["path_reached"] == "true"
    if not steps:
        return report
    segs = find_segments([s.v_d for s in steps], [s.leg_ok for s in steps], first_step=steps[0].step)
    for seg in segs:
        entry = {
            "first": seg.first, "last": seg.last, "kind": seg.kind, "label": seg.label(),
            "v_d": seg.v_d_first if seg.kind == "constant" else [seg.v_d_first, seg.v_d_last],
            "failed_legs": [i + 1 for i, ok in enumerate(seg.leg_ok) if not ok],
        }
        # Ramps are reviewed whole (there is no steady state to wait for); constant stretches
        # without their settling steps.
        st = segment_stats(steps, seg, transient if seg.kind == "constant" else 0)
        if st is None:  # shorter than the transient: reviewed whole, flagged
            st = segment_stats(steps, seg, 0)
            entry["short"] = True
        entry.update(evaluated=[st["first"], st["last"]], mean_dx=st["mean_dx"], legs_down=st["legs_down"],
                     falls=st["falls"], gait=st["gait"])
        if seg.kind == "constant" and seg.v_d_first > 0 and not entry["failed_legs"]:
            entry["legs_down_bound"] = legs_down_bound(seg.v_d_first)
        report["segments"].append(entry)
    return report


def wrapped(heading: float) -> float:
    """The heading in (-pi, pi] (the log's heading is accumulated: 2 pi after a full left turn)."""
    w = math.remainder(heading, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


def format_review(report: dict) -> str:
    """The review as a few lines of text for the terminal."""
    planned = report["planned_steps"]
    head = f"{report['log']}: scenario {report['scenario']!r}, {report['steps']} gait steps"
    if planned is not None and planned != report["steps"]:
        if report.get("path_reached"):
            head += f" of {planned} at most (the path's end was reached)"
        else:
            head += f" of {planned} planned (the run stopped early)"
    lines = [
        head,
        f"falls {report['falls']}, x {report['x']:.1f} units, mean dx {report['mean_dx']:.3f}, {report['rules']} rules at the end",
    ]
    pose = report.get("pose")
    if pose is not None:
        heading = pose["heading"]
        turned = f" accumulated, {math.degrees(wrapped(heading)):.1f} deg wrapped" if abs(heading) > math.pi else ""
        walk = (f"pose at the end: world_x {pose['world_x']:.1f}, world_y {pose['world_y']:.1f} units, heading "
                f"{math.degrees(heading):.1f} deg ({heading:.3f} rad{turned}); path length {report['path_length']:.1f} units")
        if "max_path_error" in report:
            walk += f"; max path error {report['max_path_error']:.2f} units from the route through {len(report['waypoints'])} waypoints"
        lines.append(walk)
    lines += [
        f"{'segment':<34} {'v_d':>11} {'mean dx':>8} {'legs down':>9} {'bound':>6} {'falls':>5}  gait",
    ]
    for s in report["segments"]:
        v = f"{s['v_d']:g}" if s["kind"] == "constant" else f"{s['v_d'][0]:.3g}->{s['v_d'][1]:.3g}"
        bound = f"{s['legs_down_bound']:.2f}" if "legs_down_bound" in s else "-"
        steps = f"steps {s['first']}-{s['last']}" + (f" (leg {'/'.join(map(str, s['failed_legs']))} failed)" if s["failed_legs"] else "")
        if s["kind"] == "ramp":
            steps += " ramp"
        lines.append(f"{steps:<34} {v:>11} {s['mean_dx']:>8.3f} {s['legs_down']:>9.2f} {bound:>6} {s['falls']:>5}  {s['gait']}")
    lines.append(f"(constant segments without their first {report['transient']} steps; legs down = legs bearing load;"
                 f" bound = 6k/(k+1), k = floor(1/v_d))")
    for e in report["errors"]:
        lines.append(f"ERROR in the log: {e}")
    return "\n".join(lines)


WHOLE_RUN_MAX_STEPS = 160  # longer runs are drawn as one window per segment (wrapped rows up to this)
WINDOW_STEPS = 28  # about what paper Figs 6-8 show


def gait_png(path_log: str | Path, png: str | Path, report: dict | None = None) -> Path:
    """The run's picture (:func:`review_figure`) saved as a PNG."""
    from gait_controller.analysis.figures import save_png

    return save_png(review_figure(path_log, report), png)


def review_figure(path_log: str | Path, report: dict | None = None):
    """The run's gait diagram like paper Figs 6-8 (legs 1-6 against gait step, filled circle =
    power stroke, bearing load) and beside it the X-Y path walked, each with its legend.

    Runs up to 160 steps are drawn whole, wrapped into rows of 40 steps, with a red mark at the
    start of every segment and a red x at every fall; longer runs as one panel per segment (its
    last 28 steps, titled with the segment and its gait), as thousands of steps would be unreadable.
    The path panel (the figure's last axes) shows the whole walk on equal axes: start, end and its
    heading, falls, and the scenario's waypoints when the log names them.
    """
    from gait_controller.analysis.figures import gait_diagram_figure

    log = load_steps(path_log)
    steps: list[GaitStep] = log["steps"]
    if not steps:
        raise ReviewError(f"{path_log}: the log has no gait steps to draw")
    report = report or review(path_log)
    title = f"{report['scenario']}: {report['steps']} gait steps, {report['falls']} fall{'' if report['falls'] == 1 else 's'}"
    xy = xy_path(steps, report)
    if len(steps) <= WHOLE_RUN_MAX_STEPS:
        marks = [(s["first"], _short_label(s)) for s in report["segments"]]
        return gait_diagram_figure([s.stance for s in steps], title, first_step=steps[0].step, segments=marks,
                                   falls=[s.step for s in steps if not s.stable], xy_path=xy)
    return segment_panels_figure(steps, report, title, xy)


def xy_path(steps: list[GaitStep], report: dict):
    """The path panel's data (:class:`gait_controller.analysis.figures.XYPath`) from the steps and the review."""
    from gait_controller.analysis.figures import XYPath

    points = walked_points(steps)
    pose = report["pose"]
    title = f"X-Y path: end ({pose['world_x']:.1f}, {pose['world_y']:.1f}), heading {math.degrees(pose['heading']):.0f} deg"
    if abs(pose["heading"]) > math.pi:
        title += f" ({math.degrees(wrapped(pose['heading'])):.0f} wrapped)"
    if "max_path_error" in report:
        title += f"\nmax path error {report['max_path_error']:.2f} units"
    return XYPath([p[0] for p in points], [p[1] for p in points], pose["heading"],
                  [tuple(p) for p in report.get("waypoints", [])], [s.pose[:2] for s in steps if not s.stable], title,
                  report.get("path_closed", False))


def _short_label(seg: dict) -> str:
    label = f"v_d {seg['v_d']:g}" if seg["kind"] == "constant" else f"ramp {seg['v_d'][0]:.3g}->{seg['v_d'][1]:.3g}"
    if seg["failed_legs"]:
        label += f", leg {'/'.join(map(str, seg['failed_legs']))} out"
    return label


def segment_panels_figure(steps: list[GaitStep], report: dict, title: str, xy=None):
    """One panel per segment: its last WINDOW_STEPS gait steps; with ``xy`` (:func:`xy_path`) the
    X-Y path panel beside them."""
    from gait_controller.analysis.figures import add_legend, draw_strokes, figure_with_path

    by_step = {s.step: s for s in steps}
    segs = report["segments"]
    fig, axes, _path_ax = figure_with_path(len(segs), 9.0, 1.75 * len(segs) + 1.0, xy)
    height = fig.get_size_inches()[1]
    any_fall = False
    for ax, seg in zip(axes, segs):
        last = seg["last"]
        first = max(seg["first"], last - WINDOW_STEPS + 1)
        window = [by_step[n] for n in range(first, last + 1)]
        fell = [s.step for s in window if not s.stable]
        any_fall = any_fall or bool(fell)
        draw_strokes(ax, [s.step for s in window], [s.stance for s in window], marker=6.0, falls=fell)
        ax.set_ylim(6.6, 0.0)
        ax.set_xlim(first - 0.8, last + 0.8)
        ax.set_title(f"{seg['label']}: {seg['gait']}, {seg['legs_down']:.2f} legs down, mean dx {seg['mean_dx']:.3f}"
                     + (f", {len(fell)} falls shown" if fell else ""), fontsize=8, loc="left")
    axes[-1].set_xlabel("gait step", fontsize=8)
    fig.suptitle(title + " (last steps of each segment)", fontsize=9, y=1 - 0.1 / height, va="top")
    add_legend(fig, falls=any_fall)
    fig.tight_layout(rect=(0, 0.35 / height, 1, 1))  # room for the legend
    return fig
