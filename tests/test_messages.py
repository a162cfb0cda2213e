"""What the command line says when something is off (issue 11 points 4 and 5): the messages name
the option the user typed, suggest what was meant, and explain figures that look wrong."""

import re
import subprocess
import sys
from importlib.metadata import version

import pytest

from gait_controller.core.bank import NetworkRecord
from hexgait.cli import main
from gait_controller.core.network import RBFNetwork
from scenarios.scenario import ScenarioError, library_names, resolve_scenario_path


def hexgait(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "hexgait.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_optimal_prints_the_exact_mean_only_where_it_is_a_fraction(capsys):
    assert main(["optimal", "--vd", "0.4"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first == "v_d = 0.4: best periodic gait has 4 legs in power stroke on average, period 3 steps, tetrapod-like"
    assert main(["optimal", "--vd", "0.1"]) == 0
    assert "5.455 legs in power stroke on average (60/11), period 11 steps" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--vd", "0.3", "--failed-leg", "7"], "--failed-leg must be a leg number 1..6 (1-3 left front to rear, 4-6 right rear to front), got 7"),
    (["--vd", "0.3", "--failed-leg", "0"], "--failed-leg must be a leg number 1..6"),
    (["--vd", "2"], "--vd must lie in (0, 1], got 2.0"),
])
def test_optimal_errors_name_the_option(args, message, capsys):
    assert main(["optimal", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hexgait optimal: error: ") and message in err
    assert "failed_leg" not in err and "v_d must" not in err


def test_an_unknown_scenario_lists_the_library_and_suggests_the_nearest_name(capsys):
    assert main(["run", "tripod-09"]) == 2
    err = capsys.readouterr().err
    first, listing = err.splitlines()
    assert first == "hexgait run: error: tripod-09: no such file, and no library scenario of that name; did you mean tripod-0.9?"
    assert listing.startswith("library scenarios (") and listing.endswith(", ".join(library_names()))
    assert "speed-ramp" in library_names() and len(library_names()) >= 10
    with pytest.raises(ScenarioError) as info:
        resolve_scenario_path("leg-fail")
    assert info.value.suggestions[0] == "leg-failure"
    with pytest.raises(ScenarioError) as info:  # nothing near: no guess, still the listing
        resolve_scenario_path("zzzz")
    assert info.value.suggestions == [] and "did you mean" not in str(info.value) and "speed-ramp" in str(info.value)


def test_train_above_the_bound_says_the_bound_holds_only_for_a_gait_at_v_d(tmp_path):
    # Seed 0 at v_d 0.1 has not converged after 1000 steps and keeps 5.64 legs down, above 6k/(k+1) = 5.45.
    proc = hexgait("train", "--vd", "0.1", "--max-steps", "1000", "--out", str(tmp_path / "n.json"))
    assert proc.returncode == 1 and "did NOT converge" in proc.stdout
    legs = float(re.search(r"last 50 steps: ([\d.]+) \(bound 6k/\(k\+1\) = 5.45\)", proc.stdout).group(1))
    assert legs > 5.45
    m = re.search(r"above the bound: it holds only for a gait that walks at v_d every step; (\d+) of the last 50 steps did "
                  r"\(stable with dx = v_d\)", proc.stdout)
    assert m and int(m.group(1)) < 50, proc.stdout
    ok = hexgait("train", "--vd", "0.9", "--seed", "3", "--out", str(tmp_path / "t.json"))
    assert ok.returncode == 0 and "above the bound" not in ok.stdout


def test_version_names_the_version_the_code_and_the_build_folder():
    proc = hexgait("--version")
    assert proc.returncode == 0, proc.stderr
    line1, line2 = proc.stdout.splitlines()
    assert line1.startswith(f"hexgait {version('hexgait')} from ") and "(Python 3." in line1
    assert line2.startswith("build folder: ")


def _record(leg, extra, rules=5):
    net = RBFNetwork([[0.5] * 6] * rules, [[0.0] * 6] * rules)
    return NetworkRecord(net, 0.25, 2, 624, True, None, extra, leg)


def test_build_summary_says_which_network_serves_a_failed_leg():
    from hexgait.commands.build import serving_text

    scores = {"learnt with the leg failed": {"falls": 147, "good_steps": 0},
              "six-legged network of v_d 0.4": {"falls": 128, "good_steps": 0}}
    six = _record(4, {"serving": "six-legged network of v_d 0.4", "mirror_of": 3, "scores": scores}, rules=57)
    assert serving_text(six) == ("the six-legged network of v_d 0.4 (57 rules), not the mirror image of the network learnt "
                                 "with leg 3 failed: best of 2 candidates in a trial on five legs (128 falls, 0 good steps)")
    mirror = _record(6, {"serving": "learnt with the leg failed", "mirror_of": 1, "scores": scores})
    assert serving_text(mirror).startswith("the mirror image of the network learnt with leg 1 failed (seed 2, converged in 624 steps, 5 rules)")
    own = _record(1, {"serving": "learnt with the leg failed"})
    assert serving_text(own) == "the network learnt with the leg failed (seed 2, converged in 624 steps, 5 rules)"
