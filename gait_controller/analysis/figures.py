"""Pictures people would rather look at than read: gait diagrams like paper Figs 6-8, and the
path a run walked in the world.

Every diagram carries its legend (filled circle = power stroke, open circle = return stroke, and
the fall and segment marks where there are any), and a long run is wrapped into rows of at most
:data:`ROW_STEPS` gait steps instead of one ever wider row.  With an :class:`XYPath` the figure
gets a second panel to the right of the gait diagram: the X-Y path, on equal axes, with its own key.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

ROW_STEPS = 40  # gait steps per row of a wrapped diagram (about 1100 px wide at the default dpi)
DPI = 110
STEP_INCHES = 0.22  # horizontal room per gait step
MARGIN_INCHES = 1.3  # the leg labels on the left
ROW_INCHES = 1.75  # height of one row of six legs
FALL_Y = 0.25  # falls are marked above leg 1
PATH_INCHES = 4.0  # width of the X-Y path panel beside a gait diagram
PATH_MIN_INCHES = 3.6  # least height of a figure with a path panel (a one-row gait diagram is lower)
WAYPOINT_LABELS = 12  # waypoints are numbered up to this many (more would hide the path)


@dataclass(frozen=True)
class XYPath:
    """The walk in the world for the path panel: the poses after each gait step, from the start.

    ``x``, ``y`` (plant units) start with the start position; ``heading`` is the heading at the
    end (radians); ``falls`` the (X, Y) where the robot fell; ``waypoints`` the scenario's (X, Y)
    in the order they are to be reached (none: the panel draws the path only), back to the first
    when ``closed``.
    """

    x: Sequence[float]
    y: Sequence[float]
    heading: float = 0.0
    waypoints: Sequence[tuple[float, float]] = ()
    falls: Sequence[tuple[float, float]] = ()
    title: str = ""
    closed: bool = False  # the waypoints' route loops back to the first


def draw_xy_path(ax, path: XYPath) -> None:
    """The X-Y path on equal axes: the line walked, a circle at the start, a triangle at the end
    pointing along the final heading, red x where it fell, the waypoints joined in their order;
    with its key."""
    ax.plot(path.x, path.y, "-", color="tab:blue", linewidth=1.3, label="path walked", zorder=3)
    if path.waypoints:
        # Under the path walked, which would hide behind dozens of markers otherwise; numbered
        # where there are few enough to read (else only the first).
        many = len(path.waypoints) > WAYPOINT_LABELS
        route = list(path.waypoints) + ([path.waypoints[0]] if path.closed else [])
        wx, wy = [p[0] for p in route], [p[1] for p in route]
        ax.plot(wx, wy, "--", color="tab:orange", linewidth=0.9, marker="D", markersize=3.0 if many else 4.5,
                label="waypoints", zorder=2)
        for i, (px, py) in enumerate(path.waypoints[:1] if many else path.waypoints, 1):
            ax.annotate(str(i), (px, py), textcoords="offset points", xytext=(4, 4), fontsize=7, color="tab:orange")
    ax.plot(path.x[:1], path.y[:1], "o", color="tab:green", markersize=7, linestyle="none", label="start", zorder=4)
    # A triangle marker points up at angle 0: turn it so that it points along the heading.
    end = (3, 0, math.degrees(path.heading) - 90.0)
    ax.plot(path.x[-1:], path.y[-1:], marker=end, color="black", markersize=8, linestyle="none",
            label="end (pointing along the heading)", zorder=5)
    if path.falls:
        ax.plot([p[0] for p in path.falls], [p[1] for p in path.falls], "x", color="tab:red", markersize=5,
                linestyle="none", label="fall", zorder=5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("world_x (units)", fontsize=8)
    ax.set_ylabel("world_y (units)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.spines[["top", "right"]].set_visible(False)
    if path.title:
        ax.set_title(path.title, fontsize=8, loc="left")
    ax.legend(fontsize=7, loc="best", framealpha=0.8, handletextpad=0.3)


def figure_with_path(rows: int, width: float, height: float, path: XYPath | None):
    """A figure of ``rows`` gait-diagram axes stacked in one column and, with a ``path``, the X-Y
    path panel spanning them on the right: ``(fig, gait_axes, path_axes or None)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if path is None:
        fig, axes = plt.subplots(rows, 1, figsize=(width, height), dpi=DPI, squeeze=False)
        return fig, list(axes[:, 0]), None
    fig = plt.figure(figsize=(width + PATH_INCHES, max(height, PATH_MIN_INCHES)), dpi=DPI)
    grid = fig.add_gridspec(rows, 2, width_ratios=[width, PATH_INCHES])
    axes = [fig.add_subplot(grid[r, 0]) for r in range(rows)]
    path_ax = fig.add_subplot(grid[:, 1])
    draw_xy_path(path_ax, path)
    return fig, axes, path_ax


def draw_strokes(ax, steps: Sequence[int], patterns: Sequence[Sequence[bool]], marker: float = 6.0,
                 falls: Sequence[int] = ()) -> None:
    """Legs 1-6 (rows, leg 1 on top) against the given gait steps: filled = power stroke, open =
    return stroke; a red x above leg 1 at every step in ``falls``."""
    for j in range(6):
        on = [n for n, p in zip(steps, patterns) if p[j]]
        off = [n for n, p in zip(steps, patterns) if not p[j]]
        ax.plot(on, [j + 1] * len(on), "o", color="black", markersize=marker, linestyle="none")
        ax.plot(off, [j + 1] * len(off), "o", markerfacecolor="white", markeredgecolor="black",
                markersize=marker, linestyle="none", markeredgewidth=0.8)
    fell = [n for n in falls if steps and steps[0] <= n <= steps[-1]]
    if fell:
        ax.plot(fell, [FALL_Y] * len(fell), "x", color="tab:red", markersize=marker * 0.8, linestyle="none")
    ax.set_yticks(range(1, 7), [f"leg {j}" for j in range(1, 7)], fontsize=8)
    ax.tick_params(axis="x", labelsize=8)
    ax.spines[["top", "right"]].set_visible(False)


def add_legend(fig, falls: bool = False, segments: bool = False, bottom: float = 0.0) -> None:
    """The key of :func:`draw_strokes`, in one line at the bottom of the figure."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], marker="o", color="black", linestyle="none", markersize=6, label="power stroke (leg bears load)"),
        Line2D([], [], marker="o", markerfacecolor="white", markeredgecolor="black", linestyle="none", markersize=6,
               markeredgewidth=0.8, label="return stroke (leg in the air)"),
    ]
    if falls:
        handles.append(Line2D([], [], marker="x", color="tab:red", linestyle="none", markersize=5, label="fall"))
    if segments:
        handles.append(Line2D([], [], color="tab:red", linewidth=0.8, label="segment start (speed or leg change)"))
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, bottom), ncol=len(handles), frameon=False,
               fontsize=8, handletextpad=0.3, columnspacing=1.5)


def gait_diagram_png(
    patterns: Sequence[Sequence[bool]],
    path: str | Path,
    title: str = "",
    first_step: int = 1,
    segments: Sequence[tuple[int, str]] = (),
    falls: Sequence[int] = (),
    row_steps: int = ROW_STEPS,
    xy_path: XYPath | None = None,
) -> Path:
    """Legs 1-6 (rows, leg 1 on top) against gait step: filled circle = power stroke.

    ``segments``: optional (step, label) marks drawn as vertical lines (speed changes, faults);
    ``falls``: gait steps that fell, marked with a red x.  More than ``row_steps`` steps are
    wrapped into rows of ``row_steps`` (every row on the same scale, so columns line up).
    ``xy_path``: the X-Y path panel beside the diagram.
    """
    return save_png(gait_diagram_figure(patterns, title, first_step, segments, falls, row_steps, xy_path), path)


def save_png(fig, path: str | Path) -> Path:
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def gait_diagram_figure(patterns: Sequence[Sequence[bool]], title: str = "", first_step: int = 1,
                        segments: Sequence[tuple[int, str]] = (), falls: Sequence[int] = (), row_steps: int = ROW_STEPS,
                        xy_path: XYPath | None = None):
    """The matplotlib figure :func:`gait_diagram_png` saves (the gait rows are its first axes,
    the path panel, if any, its last)."""
    n = len(patterns)
    per_row = max(1, min(n, row_steps))
    rows = max(1, -(-n // per_row))
    legend_inches = 0.35
    height = ROW_INCHES * rows + 0.45 + legend_inches + (0.3 if title else 0.0)
    width = max(4.5, STEP_INCHES * per_row + MARGIN_INCHES)
    fig, axes, _path_ax = figure_with_path(rows, width, height, xy_path)
    height = fig.get_size_inches()[1]
    for r, ax in enumerate(axes):
        lo = r * per_row
        chunk = patterns[lo:lo + per_row]
        steps = [first_step + lo + k for k in range(len(chunk))]
        draw_strokes(ax, steps, chunk, marker=6.0, falls=falls)
        for step, label in segments:
            if steps[0] <= step <= steps[-1]:
                ax.axvline(step - 0.5, color="tab:red", linewidth=0.8)
                # Below leg 6, to the right of the mark (to its left near the row's end).
                late = step - steps[0] > 0.7 * per_row
                ax.text(step - 0.6 if late else step - 0.4, 6.6, label, color="tab:red", fontsize=7, va="top",
                        ha="right" if late else "left")
        ax.set_ylim(7.3 if segments else 6.6, 0.0 if falls else 0.4)
        # The same span in every row, so a step's column is where it would be in the row above.
        ax.set_xlim(steps[0] - 0.8, steps[0] + per_row - 0.2)
    axes[-1].set_xlabel("gait step", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=9, y=1 - 0.1 / height, va="top")
    add_legend(fig, falls=bool(falls), segments=bool(segments))
    fig.tight_layout(rect=(0, legend_inches / height, 1, 1))
    return fig
