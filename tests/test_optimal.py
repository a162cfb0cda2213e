"""The exact best-gait search (gait_controller.policy.optimal): DESIGN 2 plant rules, DESIGN 3 stance bound."""

from __future__ import annotations

import json
from fractions import Fraction

import pytest

from gait_controller.policy import optimal as opt
from hexgait.cli import main
from gait_controller.core.metrics import legs_down_bound
from plant_models import HexapodPlant

TRIPODS = {(True, False, True, False, True, False), (False, True, False, True, False, True)}


def replay(g: opt.OptimalGait, periods: int = 4) -> list:
    """Run the found cycle on the real plant from its start state; return every StepResult."""
    plant = HexapodPlant()
    plant.set_state(list(g.start_leglim), list(g.start_stance))
    if g.failed_leg:
        plant.leg_ok[g.failed_leg - 1] = False
    return [plant.step(p, g.v_d) for _ in range(periods) for p in g.cycle]


@pytest.mark.parametrize("v_d", [0.9, 0.4, 0.25, 0.1, 0.05])
def test_bound_reached_and_cycle_walks_on_the_plant(v_d):
    """6k/(k+1) (DESIGN 3) is reached; the cycle keeps dx = v_d with no fall on HexapodPlant (Eq. 2-6)."""
    g = opt.optimal_gait(v_d)
    assert g.walkable and g.bound_reached
    assert g.legs_down == Fraction(sum(map(sum, g.cycle)), g.period)
    assert g.legs_down_mean == pytest.approx(legs_down_bound(v_d), abs=1e-12)
    for res in replay(g):
        assert res.stable and abs(res.dx - v_d) <= 1e-9


def test_tripod_at_0_9():
    """Paper section 5: at v_d = 0.9 the tripod is the only gait, 3 legs down, period 2."""
    g = opt.optimal_gait(0.9)
    assert g.period == 2 and set(g.cycle) == TRIPODS and g.legs_down == 3


def test_low_speed_needs_long_stance():
    """At v_d = 0.1 every leg stays down k = 10 steps (the paper's learner did not get there)."""
    g = opt.optimal_gait(0.1)
    assert g.stance_runs == (10,) * 6 and g.period == 11


@pytest.mark.parametrize("v_d", [0.5, 0.4, 0.3])
def test_general_search_agrees_with_bound_search(v_d):
    """Howard's maximum-mean-cycle search on the whole state graph, an independent route, gives the same optimum."""
    lat = opt._Lattice(Fraction(str(v_d)), None, 12.0, 10.0)
    mean, m0, cycle, states = opt._general(lat)
    assert states > 0
    assert mean == opt.optimal_gait(v_d).legs_down
    assert mean == Fraction(sum(int(p.sum()) for p in cycle), len(cycle))


def test_general_search_agrees_with_bound_search_for_a_failed_leg():
    lat = opt._Lattice(Fraction("0.3"), 2, 12.0, 10.0)
    assert opt._bound_gait(lat) is not None  # 5-leg bound reached: check the general search agrees
    mean, _m0, _cycle, _n = opt._general(lat)
    assert mean == opt.optimal_gait(0.3, 2).legs_down == Fraction(15, 4)


def karp_max_cycle_mean(succ, alive, masks) -> Fraction:
    """Karp's theorem (max form), an independent check of Howard: exact, O(V E), no policies."""
    import numpy as np

    nodes = np.flatnonzero(alive)
    index = {int(v): i for i, v in enumerate(nodes)}
    src, dst, w = [], [], []
    for v in nodes:
        for s, mask in zip(succ[v], masks):
            if s >= 0 and alive[s]:
                src.append(index[int(v)]), dst.append(index[int(s)]), w.append(bin(mask).count("1"))
    src, dst, w = np.array(src), np.array(dst), np.array(w, dtype=np.int64)
    n = len(nodes)
    neg = np.iinfo(np.int64).min // 4
    D = np.full((n + 1, n), neg, dtype=np.int64)
    D[0] = 0  # a super source reaches every node with weight 0
    for k in range(1, n + 1):
        cand = np.where(D[k - 1][src] > neg, D[k - 1][src] + w, neg)
        np.maximum.at(D[k], dst, cand)
    best = None
    for v in range(n):
        if D[n, v] <= neg:
            continue
        worst = min(Fraction(int(D[n, v] - D[k, v]), n - k) for k in range(n) if D[k, v] > neg)
        best = worst if best is None else max(best, worst)
    return best


def test_howard_finds_a_below_bound_optimum_that_karp_confirms():
    """hip_spacing 4, leg 1 failed, v_d 0.25: no 5-leg bound gait exists; the best cycle has 27/7 legs down."""
    g = opt.optimal_gait(0.25, 1, hip_spacing=4.0)
    assert g.method.startswith("max mean cycle") and g.legs_down == Fraction(27, 7) < Fraction(4)
    lat = opt._Lattice(Fraction("0.25"), 1, 4.0, 10.0)
    _m, succ = opt._state_graph(lat)
    assert karp_max_cycle_mean(succ, opt._prune(succ), lat.masks) == g.legs_down
    plant = HexapodPlant(hip_spacing=4.0)
    plant.set_state(list(g.start_leglim), list(g.start_stance))
    plant.leg_ok[0] = False
    for p in list(g.cycle) * 3:
        res = plant.step(p, 0.25)
        assert res.stable and abs(res.dx - 0.25) <= 1e-9


@pytest.mark.parametrize("leg, best", [(2, 0.5), (5, 0.5), (1, 0.33), (3, 0.25)])
def test_best_walkable_speed_with_a_failed_leg(leg, best):
    g = opt.best_walkable_speed(leg)
    assert g is not None and g.v_d == pytest.approx(best)
    assert not opt.walkable(round(best + 0.01, 2), leg)
    assert all(not p[leg - 1] for p in g.cycle)  # the failed leg never bears load
    assert not g.bound_reached and g.working_bound_reached
    for res in replay(g):
        assert res.stable and abs(res.dx - g.v_d) <= 1e-9


@pytest.mark.parametrize("v_d, leg", [(0.4, None), (0.15, None), (0.05, None), (0.4, 2), (0.33, 1)])
def test_exact_lattice_rules_match_the_plant(v_d, leg):
    """The integer model of a good step (Eq. 2-5) agrees with HexapodPlant.step on random states and commands."""
    import random

    import numpy as np

    rnd = random.Random(5)
    lat = opt._Lattice(Fraction(str(v_d)), leg, 12.0, 10.0)
    for _ in range(400):
        m = [0 if (leg == i + 1 or rnd.random() < 0.3) else rnd.randint(1, lat.k) for i in range(6)]
        new = [rnd.random() < 0.7 and leg != i + 1 for i in range(6)]
        plant = HexapodPlant()
        plant.set_state(list(lat.normalised_leglim(m)), [v > 0 for v in m])
        if leg:
            plant.leg_ok[leg - 1] = False
        res = plant.step(new, v_d)
        plant_good = res.stable and abs(res.dx - v_d) <= 1e-9
        assert bool(lat.good(np.array([m]), np.array([new]))[0]) == plant_good, (m, new)


def test_walkability_need_not_be_monotone_in_speed():
    """With leg 2 failed, 0.5 walks (tripod-like, 10/3 legs down) but 0.4 does not: the search scans every speed."""
    assert opt.walkable(0.5, 2) and not opt.walkable(0.4, 2)


def test_unwalkable_speed_is_reported_not_raised():
    g = opt.optimal_gait(0.4, 3)
    assert not g.walkable and g.cycle == () and not g.bound_reached


@pytest.mark.parametrize("v_d, leg", [(0.0, None), (1.2, None), (float("nan"), None), (0.5, 0), (0.5, 7), (0.5, True)])
def test_bad_arguments_name_the_value(v_d, leg):
    with pytest.raises(opt.OptimalError, match="must be"):
        opt.optimal_gait(v_d, leg)


def test_cli_json_and_png(tmp_path, capsys):
    png = tmp_path / "g.png"
    assert main(["optimal", "--vd", "0.5", "--failed-leg", "2", "--json", "--png", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["legs_down_exact"] == "10/3" and out["best_walkable_speed"] == 0.5
    assert png.stat().st_size > 1000
    assert main(["optimal", "--vd", "2"]) == 2
    assert "got 2.0" in capsys.readouterr().err
