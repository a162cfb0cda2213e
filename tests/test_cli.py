"""The command line of the foundation: train, reproduce, bench (as a user calls them)."""

import json
import subprocess
import sys

import pytest

from gait_controller.core.bank import load_network
from hexgait.cli import CliError, main, parse_speeds


def hexgait(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "hexgait.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_train_saves_network_prints_patterns_and_draws_png(tmp_path):
    out, png = tmp_path / "net.json", tmp_path / "gait.png"
    proc = hexgait("train", "--vd", "0.9", "--seed", "3", "--out", str(out), "--png", str(png))
    assert proc.returncode == 0, proc.stderr
    assert "converged after" in proc.stdout and "leg 6" in proc.stdout and "bound 6k/(k+1) = 3.00" in proc.stdout
    rows = [line for line in proc.stdout.splitlines() if line.startswith("leg ")]
    assert len(rows) == 6 and all(r.count("●") + r.count("○") == 28 for r in rows)
    rec = load_network(out)
    assert rec.converged and rec.v_d == 0.9 and rec.seed == 3
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_train_json_reports_the_gait(tmp_path):
    proc = hexgait("train", "--vd", "0.9", "--seed", "3", "--out", str(tmp_path / "n.json"), "--json")
    d = json.loads(proc.stdout)
    assert d["converged"] and d["gait"] == "tripod" and d["legs_down_mean"] == 3.0 and d["legs_down_bound"] == 3.0
    assert len(d["last_patterns"]) == 28


def test_train_that_does_not_converge_exits_non_zero(tmp_path):
    proc = hexgait("train", "--vd", "0.1", "--seed", "0", "--max-steps", "20", "--out", str(tmp_path / "n.json"))
    assert proc.returncode == 1 and "did NOT converge" in proc.stdout


@pytest.mark.parametrize("args, message", [(["--vd", "1.5"], "--vd must lie in (0, 1]"), (["--vd", "0"], "--vd must lie"),
                                           (["--vd", "0.5", "--mode", "magic"], "unknown learner mode")])
def test_train_bad_arguments_give_clean_errors(args, message, tmp_path, capsys):
    assert main(["train", *args, "--out", str(tmp_path / "n.json")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_reproduce_json_has_the_documented_shape():
    proc = hexgait("reproduce", "--seeds", "3", "--vd", "0.9,0.4", "--json", "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert d["mode"] == "paper" and [s["v_d"] for s in d["speeds"]] == [0.9, 0.4]
    keys = {"v_d", "seeds", "converged_share", "steps_median", "steps_q1", "steps_q3", "rules_median",
            "legs_down_mean", "legs_down_bound", "paper"}
    for s in d["speeds"]:
        assert keys <= set(s) and s["seeds"] == 3
    assert d["speeds"][0]["paper"]["steps"] == 147 and d["speeds"][1]["paper"]["rules"] == 28
    assert "sweep paper" in proc.stderr  # the progress bar goes to stderr


def test_reproduce_table_and_seed_results_match_train():
    from gait_controller.analysis.reproduce import run_seed
    from gait_controller.training.loop import train

    r = run_seed(0.4, 7)
    t = train(0.4, 7)
    assert (r["steps"], r["converged"], r["rules"]) == (t.steps, t.converged, t.rules)


def test_parse_speeds():
    assert parse_speeds("0.9,0.4,0.1") == [0.9, 0.4, 0.1]
    assert parse_speeds("0.05:0.95:0.05")[:3] == [0.05, 0.1, 0.15] and len(parse_speeds("0.05:0.95:0.05")) == 19
    for bad in ("0,0.5", "abc", "0.5:0.1:0.1", "1.5"):
        with pytest.raises(CliError):
            parse_speeds(bad)


def test_bench_prints_learner_steps_per_second():
    proc = hexgait("bench", "--seeds", "1", "--json", "--only", "learner")
    assert proc.returncode == 0, proc.stderr
    (b,) = [b for b in json.loads(proc.stdout)["benchmarks"] if b["name"] == "learner_inprocess"]
    assert b["steps"] > 0 and b["steps_per_second"] > 0
