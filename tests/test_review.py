"""`hexgait review` (scenarios/review.py): the summary of a run from its MCAP log alone."""

import json

import pytest

from gait_controller.bank import NetworkRecord
from gait_controller.cli import main
from gait_controller.learner import PAPER
from gait_controller.metrics import legs_down_bound, name_gait
from gait_controller.training import train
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


def test_short_run_is_drawn_whole_with_segment_marks(run_log, tmp_path):
    path, _ = run_log
    out = gait_png(path, tmp_path / "g.png")
    assert out.stat().st_size > 5000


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
