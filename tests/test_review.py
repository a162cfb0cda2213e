"""`hexgait review` (scenarios/review.py): the summary of a run from its MCAP log alone."""

import json

import pytest

from gait_controller.core.bank import NetworkRecord
from hexgait.cli import main
from gait_controller.core.learner import PAPER
from gait_controller.core.metrics import legs_down_bound, name_gait
from gait_controller.training.loop import train
from scenarios.review import ReviewError, format_review, gait_png, review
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

    path, result = run_log
    out = gait_png(path, tmp_path / "g.png")
    width, height = png_size(out)
    assert width <= 1200 and height < 1000, (width, height)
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
    assert width <= 1200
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
