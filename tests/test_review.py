"""`hexgait review` (scenarios/review.py): the summary of a run from its MCAP log alone."""

import json

import pytest

from gait_controller.core.bank import NetworkRecord
from hexgait.cli import main
from gait_controller.core.learner import PAPER
from gait_controller.core.metrics import legs_down_bound, name_gait
from gait_controller.training.loop import train
from scenarios.review import ReviewError, format_review, gait_png, review, segment_panels_figure
from scenarios.runner import InProcessCoSimulation, run_scenario
from scenarios.scenario import loads_scenario

SCENARIO = """
name = "review-test"
steps = 120
faults = [[101, 4, false]]
[speed]
steps = [[1, 0.8], [41, 0.4], [71, 0.8]]
[expect]
transient = 4
"""


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    bank = []
    for v_d, seed in ((0.8, 0), (0.4, 1)):
        r = train(v_d, seed)
        bank.append(NetworkRecord(r.network, v_d, seed, r.steps, r.converged, PAPER))
    path = tmp_path_factory.mktemp("review") / "run.mcap"
    result = run_scenario(loads_scenario(SCENARIO, "review-test.toml"), InProcessCoSimulation(bank), out=path)
    return path, result


def test_review_segments_match_the_steps_that_were_run(run_log):
    path, result = run_log
    rep = review(path)
    assert rep["scenario"] == "review-test" and rep["steps"] == rep["planned_steps"] == 120
    assert rep["transient"] == 4  # the run's own setting, from the log's metadata
    assert rep["falls"] == sum(1 for s in result.steps if not s.stable)
    assert [(s["first"], s["last"], s["v_d"], s["failed_legs"]) for s in rep["segments"]] == [
        (1, 40, 0.8, []), (41, 70, 0.4, []), (71, 100, 0.8, []), (101, 120, 0.8, [4])]
    for seg in rep["segments"]:
        window = [s for s in result.steps if seg["first"] + 4 <= s.step <= seg["last"]]
        assert seg["evaluated"] == [window[0].step, window[-1].step]
        assert seg["mean_dx"] == pytest.approx(sum(s.dx for s in window) / len(window))
        assert seg["legs_down"] == pytest.approx(sum(s.legs_down for s in window) / len(window))
        assert seg["gait"] == name_gait([s.stance for s in window])
    # DESIGN 3: the stance bound 6k/(k+1), k = floor(1/v_d), for the healthy segments.
    assert rep["segments"][1]["legs_down_bound"] == legs_down_bound(0.4) == 4.0
    assert "legs_down_bound" not in rep["segments"][3]


def test_tripod_segment_is_named_tripod(run_log):
    path, _ = run_log
    rep = review(path)
    seg = rep["segments"][2]  # v_d 0.8 again, after the 0.4 stretch
    assert seg["gait"] == "tripod" and seg["mean_dx"] == pytest.approx(0.8) and seg["legs_down"] == 3.0


def test_text_and_json_and_png_from_the_cli(run_log, tmp_path, capsys):
    path, _ = run_log
    png = tmp_path / "gait.png"
    assert main(["review", str(path), "--json", "--png", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["png"] == str(png) and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["review", str(path)]) == 0
    text = capsys.readouterr().out
    assert "scenario 'review-test', 120 gait steps" in text
    assert "steps 101-120 (leg 4 failed)" in text
    assert text == format_review(review(path)) + "\n"


def png_size(path) -> tuple[int, int]:
    import struct

    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def legend_labels(fig) -> list[str]:
    return [t.get_text() for legend in fig.legends for t in legend.get_texts()]


def test_short_run_is_drawn_whole_wrapped_into_rows_with_a_legend(run_log, tmp_path):
    """Issue 11 point 7: 120 steps in rows of 40 (it was one row, some 3900 px wide) and a key."""
    import matplotlib.pyplot as plt

    from gait_controller.analysis.figures import ROW_STEPS, gait_diagram_figure
    from scenarios.review import load_steps

    from gait_controller.analysis.figures import DPI, PATH_INCHES

    path, result = run_log
    out = gait_png(path, tmp_path / "g.png")
    width, height = png_size(out)
    # The gait rows stay within 1200 px; the X-Y path panel (issue 13) sits beside them.
    assert width <= 1200 + PATH_INCHES * DPI and height < 1000, (width, height)
    steps = load_steps(path)["steps"]
    fig = gait_diagram_figure([s.stance for s in steps], segments=[(41, "v_d 0.4")], falls=[50])
    try:
        assert len(fig.axes) == -(-120 // ROW_STEPS) == 3
        assert [ax.get_xlim()[1] - ax.get_xlim()[0] for ax in fig.axes] == [pytest.approx(ROW_STEPS + 0.6)] * 3
        assert legend_labels(fig) == ["power stroke (leg bears load)", "return stroke (leg in the air)", "fall",
                                      "segment start (speed or leg change)"]
        # the 41 mark and the fall at 50 are drawn in the second row only
        assert [len(ax.lines) for ax in fig.axes][1] == 12 + 1 + 1 and [len(ax.texts) for ax in fig.axes] == [0, 1, 0]
    finally:
        plt.close(fig)
    few = gait_diagram_figure([s.stance for s in steps[:28]])
    try:
        assert len(few.axes) == 1 and legend_labels(few) == ["power stroke (leg bears load)", "return stroke (leg in the air)"]
    finally:
        plt.close(few)


def test_long_run_panels_carry_the_legend_too(tmp_path):
    import matplotlib.pyplot as plt

    from scenarios.review import load_steps, segment_panels_figure

    bank = []
    r = train(0.8, 0)
    bank.append(NetworkRecord(r.network, 0.8, 0, r.steps, r.converged, PAPER))
    log = tmp_path / "long.mcap"
    run_scenario(loads_scenario('name = "long"\nsteps = 400\n[speed]\nconstant = 0.8\n', "long.toml"),
                 InProcessCoSimulation(bank), out=log)
    width, _height = png_size(gait_png(log, tmp_path / "long.png"))
    assert width <= 1200 + 440  # the segment panels, and the X-Y path panel beside them
    fig = segment_panels_figure(load_steps(log)["steps"], review(log), "long")
    try:
        assert legend_labels(fig)[:2] == ["power stroke (leg bears load)", "return stroke (leg in the air)"]
    finally:
        plt.close(fig)


def test_review_of_a_truncated_run_says_so(run_log, tmp_path):
    """A log that stopped early (e.g. an FMU error) still reviews, and says it stopped."""
    class Failing(InProcessCoSimulation):
        def run(self, steps, inputs, on_start, on_step):
            def failing(k):
                if k == 30:
                    raise RuntimeError("boom")
                return inputs(k)

            super().run(steps, failing, on_start, on_step)

    bank = []
    r = train(0.8, 0)
    bank.append(NetworkRecord(r.network, 0.8, 0, r.steps, r.converged, PAPER))
    short = tmp_path / "short.mcap"
    with pytest.raises(Exception):
        run_scenario(loads_scenario(SCENARIO, "review-test.toml"), Failing(bank), out=short)
    rep = review(short)
    assert rep["steps"] == 29 and rep["planned_steps"] == 120
    assert rep["errors"] == ["co-simulation failed at gait step 30 (t = 29 s): RuntimeError: boom"]
    text = format_review(rep)
    assert "of 120 planned (the run stopped early)" in text and "ERROR in the log: co-simulation failed" in text


def test_not_a_log_is_a_clean_error(tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"this is not mcap")
    with pytest.raises(ReviewError, match="not a readable MCAP file"):
        review(bad)
    assert main(["review", str(tmp_path / "missing.mcap")]) == 2
    assert "file not found" in capsys.readouterr().err


# -- turning (issue 13 point 6): the pose, the path and its panel --------------------------------------

@pytest.fixture(scope="module")
def turning_log(tmp_path_factory):
    from conftest_turning import run_turning_log

    path = tmp_path_factory.mktemp("review-turning") / "turning.mcap"
    result, _cosim = run_turning_log(path)
    return path, result


def brute_force_path_error(points, waypoints, closed=False):
    """Distance to the route sampled at 20000 points per piece (independent of review.path_error)."""
    import math

    route = list(waypoints) + ([waypoints[0]] if closed else [])
    samples = [(a[0] + (b[0] - a[0]) * i / 20000, a[1] + (b[1] - a[1]) * i / 20000)
               for a, b in zip(route, route[1:]) for i in range(20001)]
    return max(min(math.dist(p, q) for q in samples) for p in points)


def test_review_of_a_turning_log_has_the_final_pose_path_length_and_path_error(turning_log):
    import math

    from conftest_turning import WAYPOINTS

    path, result = turning_log
    rep = review(path)
    last = result.steps[-1]
    assert rep["pose"] == {"world_x": last.world_x, "world_y": last.world_y, "heading": last.heading}
    # The centre walks a chord of dx * max_leglim per stable step, so the path length is x.
    assert rep["path_length"] == pytest.approx(last.x, rel=1e-12)
    assert rep["waypoints"] == [list(p) for p in WAYPOINTS] and rep["path_closed"] is False
    walked = [s.pose[:2] for s in result.steps]
    assert rep["max_path_error"] == pytest.approx(brute_force_path_error(walked, WAYPOINTS), abs=0.01)
    assert rep["max_path_error"] > 10.0  # the script does not follow the waypoints
    text = format_review(rep)
    wrapped = math.degrees(math.remainder(last.heading, 2 * math.pi))
    assert (f"pose at the end: world_x {last.world_x:.1f}, world_y {last.world_y:.1f} units, heading "
            f"{math.degrees(last.heading):.1f} deg ({last.heading:.3f} rad accumulated, {wrapped:.1f} deg wrapped); "
            f"path length {last.x:.1f} units; max path error {rep['max_path_error']:.2f} units from the route through 4 waypoints") in text


def test_review_of_a_straight_log_has_pose_but_no_path_error(run_log):
    path, result = run_log
    rep = review(path)
    assert rep["pose"] == {"world_x": result.steps[-1].x, "world_y": 0.0, "heading": 0.0}
    assert rep["path_length"] == pytest.approx(result.steps[-1].x)
    assert "max_path_error" not in rep and "max path error" not in format_review(rep)


def test_review_png_has_the_gait_diagram_and_the_xy_path_side_by_side(turning_log, tmp_path):
    import matplotlib.pyplot as plt

    from conftest_turning import FALL_STEP, WAYPOINTS
    from gait_controller.analysis.figures import DPI, PATH_INCHES
    from scenarios.review import review_figure

    path, result = turning_log
    fig = review_figure(path)
    try:
        *gait_axes, xy = fig.axes
        assert len(gait_axes) == 2  # 80 steps in rows of 40
        # Side by side: the path panel to the right of every gait row, as tall as both rows.
        assert all(xy.get_position().x0 > ax.get_position().x1 for ax in gait_axes)
        assert xy.get_position().y1 > gait_axes[1].get_position().y1 and xy.get_position().y0 < gait_axes[0].get_position().y0
        assert xy.get_aspect() == 1.0  # equal axes: a circle looks round
        assert xy.get_xlabel() == "world_x (units)" and xy.get_ylabel() == "world_y (units)"
        lines = {ln.get_label(): ln for ln in xy.lines}
        walked = lines["path walked"]
        assert list(walked.get_xdata()) == [0.0] + [s.world_x for s in result.steps]
        assert list(walked.get_ydata()) == [0.0] + [s.world_y for s in result.steps]
        assert list(lines["waypoints"].get_xdata()) == [p[0] for p in WAYPOINTS]
        assert list(lines["start"].get_xdata()) == [0.0] and list(lines["end (pointing along the heading)"].get_xdata()) == [result.steps[-1].world_x]
        assert list(lines["fall"].get_xdata()) == [result.steps[FALL_STEP - 1].world_x]
        assert [t.get_text() for t in xy.get_legend().get_texts()] == [
            "path walked", "waypoints", "start", "end (pointing along the heading)", "fall"]
        # The gait diagram keeps its own key at the bottom of the figure.
        assert legend_labels(fig)[:2] == ["power stroke (leg bears load)", "return stroke (leg in the air)"]
        width_in = fig.get_size_inches()[0]
    finally:
        plt.close(fig)
    width, _height = png_size(gait_png(path, tmp_path / "turning.png"))
    assert width == round(width_in * DPI) and width_in > PATH_INCHES


def test_a_long_turning_run_has_the_path_panel_beside_the_segment_panels(tmp_path):
    import matplotlib.pyplot as plt

    from conftest_turning import TurningScript, WithPath
    from scenarios.review import load_steps, xy_path

    log = tmp_path / "long-turn.mcap"
    sc = loads_scenario('name = "long-turn"\nsteps = 200\n[speed]\nsteps = [[1, 0.5], [101, 0.4]]\n', "long-turn.toml")
    run_scenario(WithPath(sc, ((0.0, 0.0), (0.0, 24.0)), closed=True), TurningScript(fall_step=None), out=log)
    rep = review(log)
    assert rep["path_closed"] is True and len(rep["segments"]) == 2
    xy = xy_path(load_steps(log)["steps"], rep)
    fig = segment_panels_figure(load_steps(log)["steps"], rep, "long-turn", xy)
    try:
        *panels, path_ax = fig.axes
        assert len(panels) == 2 and path_ax.get_aspect() == 1.0
        route = {ln.get_label(): ln for ln in path_ax.lines}["waypoints"]
        assert list(route.get_ydata()) == [0.0, 24.0, 0.0]  # closed: back to the first waypoint
        assert all(path_ax.get_position().x0 > ax.get_position().x1 for ax in panels)
    finally:
        plt.close(fig)


def test_a_log_without_pose_fields_reviews_as_a_straight_walk(tmp_path):
    """Logs from before the plant had a pose (no world_x/world_y/heading in /hexapod/step, no
    waypoints, no hexgait_result): the pose is (x, 0, 0), the path a line along X."""
    import json as _json

    import matplotlib.pyplot as plt
    from mcap.reader import make_reader

    from scenarios.review import review_figure
    from scenarios.runner import StepOutputs

    class NoPose:
        metadata = {"cosimulation": "scripted, no pose"}

        def run(self, steps, inputs, on_start, on_step):
            on_start((0.5,) * 6, 0.0)
            for k in range(1, steps + 1):
                on_step(StepOutputs((True,) * 6, (0.5,) * 6, 5.0 * k, 0.5, True, 0, 3))

    log = tmp_path / "old.mcap"
    run_scenario(loads_scenario('name = "old"\nsteps = 12\n[speed]\nconstant = 0.5\n', "old.toml"), NoPose(), out=log)
    with open(log, "rb") as f:
        step = next(_json.loads(m.data) for _s, c, m in make_reader(f).iter_messages() if c.topic == "/hexapod/step")
    assert not {"world_x", "world_y", "heading"} & set(step)
    rep = review(log)
    assert rep["pose"] == {"world_x": 60.0, "world_y": 0.0, "heading": 0.0} and rep["path_length"] == 60.0
    assert "max_path_error" not in rep and "path_reached" not in rep
    fig = review_figure(log)
    try:
        walked = {ln.get_label(): ln for ln in fig.axes[-1].lines}["path walked"]
        assert list(walked.get_xdata()) == [5.0 * k for k in range(13)] and set(walked.get_ydata()) == {0.0}
    finally:
        plt.close(fig)
