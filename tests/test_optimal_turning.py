"""The exact best-gait search for turning (gait_controller.policy.optimal with turn = κ): two strides, the
per-side bound, σ = 1 replayed on the turning plant, and the table in docs/beyond-the-paper.md."""

from __future__ import annotations

import json
import math
import random
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from gait_controller.policy import optimal as opt
from hexgait.cli import main
from plant_models import HexapodPlant
from plant_models.hexapod import HALF_WIDTH, transition

TOL = 1e-9
MIRROR = (5, 4, 3, 2, 1, 0)  # leg i <-> the leg on the other side with the same hip x (1<->6, 2<->5, 3<->4)


def sigma_one(res, v_d: float, turn: float) -> bool:
    """The plant walked a good turning step: stable, dx = v_d and both strides as asked."""
    return (res.stable and abs(res.dx - v_d) <= TOL and abs(res.d_left - v_d * (1 - turn)) <= TOL
            and abs(res.d_right - v_d * (1 + turn)) <= TOL)


def replay(g: opt.OptimalGait, periods: int = 4, cycle=None, turn=None, leg=None, start=None):
    """(plant, every StepResult) of the cycle run from its start state on the turning plant."""
    cycle = g.cycle if cycle is None else cycle
    turn = g.turn if turn is None else turn
    leg = g.failed_leg if leg is None else leg
    lim, st = start if start is not None else (g.start_leglim, g.start_stance)
    plant = HexapodPlant()
    plant.set_state(list(lim), list(st))
    if leg:
        plant.leg_ok[leg - 1] = False
    return plant, [plant.step(p, g.v_d, turn) for _ in range(periods) for p in cycle]


def mirrored(seq):
    return tuple(seq[j] for j in MIRROR)


# -- κ = 0 and the bound ---------------------------------------------------------------------
@pytest.mark.parametrize("v_d, leg, legs", [(0.9, None, 3), (0.4, None, 4), (0.1, None, Fraction(60, 11)),
                                             (0.5, 2, Fraction(10, 3))])
def test_turn_zero_is_the_straight_search(v_d, leg, legs):
    """κ = 0 (also written -0.0) gives the straight search's gait (DESIGN 2b: the same code path)."""
    g = opt.optimal_gait(v_d, leg, turn=0.0)
    assert g.legs_down == legs and g.turn == 0.0 and g.to_dict() == opt.optimal_gait(v_d, leg).to_dict()
    assert opt.optimal_gait(v_d, leg, turn=-0.0).to_dict() == g.to_dict()
    k = math.floor(1 / Fraction(str(v_d)))
    assert opt._Lattice(Fraction(str(v_d)), None, 12.0, 10.0, Fraction(0)).bound() == Fraction(6 * k, k + 1)


@pytest.mark.parametrize("v_d, turn, leg, bound", [
    (0.5, 0.25, None, Fraction(7, 2)),  # s_L 0.375 -> k_L 2, s_R 0.625 -> k_R 1: 3*2/3 + 3*1/2
    (0.1, 0.5, None, Fraction(38, 7)),  # s_L 0.05 -> 20, s_R 0.15 -> 6: 60/21 + 18/7
    (0.3, 1.0, None, Fraction(9, 2)),  # left stride 0: 3, s_R 0.6 -> 1: 3/2
    (0.3, -1.0, None, Fraction(9, 2)),
    (0.3, 0.5, 2, Fraction(26, 7)),  # two working left legs: 2*6/7 + 3*2/3
    (0.3, 1.0, 1, Fraction(7, 2)),  # two working left legs that never run short: 2 + 3/2
])
def test_bound_formula_by_hand(v_d, turn, leg, bound):
    g = opt.optimal_gait(v_d, leg, turn=turn)
    exact = g.working_bound_exact if leg else g.bound_exact
    assert exact == bound and (g.working_bound if leg else g.bound) == pytest.approx(float(bound), abs=1e-12)
    assert g.walkable and g.legs_down <= bound


@pytest.mark.parametrize("turn, still", [(1.0, (0, 1, 2)), (-1.0, (3, 4, 5))])
@pytest.mark.parametrize("v_d", [0.1, 0.3, 0.5])
def test_at_full_turn_one_side_never_moves_and_the_robot_circles(v_d, turn, still):
    """κ = ±1: one side's stride is 0, its three legs stay down at full travel (bound 3 + 3k/(k+1)),
    and the robot walks a circle of radius w/|κ| = 6 about a point beside it."""
    g = opt.optimal_gait(v_d, turn=turn)
    k = math.floor(1 / (2 * Fraction(str(v_d))))
    assert g.bound_reached and g.legs_down == 3 + Fraction(3 * k, k + 1)
    assert all(p[i] for p in g.cycle for i in still)
    plant, steps = replay(g, periods=5)
    assert all(sigma_one(r, v_d, turn) for r in steps)
    assert all(plant.leglim[i] == 1.0 for i in still)
    # Each step turns by 2 v_d max_leglim / (2w) and moves v_d max_leglim along the chord's mean
    # heading: the poses are corners of a regular polygon whose circumradius tends to w as v_d -> 0.
    half = v_d * 10.0 / (2 * HALF_WIDTH)
    rho = v_d * 10.0 / (2 * math.sin(half))
    assert HALF_WIDTH < rho < HALF_WIDTH * (1 + half * half)
    X, Y, psi = plant.pose
    assert math.hypot(X, Y - rho * turn) == pytest.approx(rho, abs=1e-9)  # κ > 0 turns left, about (0, +rho)
    assert psi == pytest.approx(len(steps) * 2 * half * turn, rel=1e-12)


# -- symmetry --------------------------------------------------------------------------------
@pytest.mark.parametrize("v_d, turn, leg", [(0.5, 0.25, None), (0.5, 0.5, None), (0.2, 0.25, None), (0.3, 0.5, 2),
                                             (0.3, 0.5, 1), (0.4, 1.0, 3), (0.2, 1.0, 3), (0.6, 0.5, None)])
def test_mirror_symmetry(v_d, turn, leg):
    """κ and -κ with left and right legs mirrored are the same problem: equal optima, and the mirror
    image of one side's cycle walks with σ = 1 on the plant at the other κ."""
    g = opt.optimal_gait(v_d, leg, turn=turn)
    mleg = None if leg is None else MIRROR[leg - 1] + 1
    h = opt.optimal_gait(v_d, mleg, turn=-turn)
    assert g.walkable == h.walkable and g.legs_down == h.legs_down and g.bound == h.bound
    if not g.walkable:  # (0.4, κ 1, leg 3 lost: neither side walks)
        return
    cyc = [mirrored(p) for p in g.cycle]
    _plant, steps = replay(g, cycle=cyc, turn=-turn, leg=mleg,
                           start=(mirrored(g.start_leglim), mirrored(g.start_stance)))
    assert all(sigma_one(r, v_d, -turn) for r in steps)


# -- below the bound: an independent brute force on the float plant, Karp --------------------
def plant_graph(v_d: float, turn: float):
    """Good-step graph built by the float plant itself (plant_models.transition), explored from every
    combination of per-leg travel 1 - m s (the test's own lattice), states keyed to 1e-9."""
    s_side = (v_d * (1 - turn), v_d * (1 + turn))
    hip = HexapodPlant().hip_x
    per_leg = []
    for i in range(6):
        s = s_side[0 if i < 3 else 1]
        k = 1 if s == 0 else math.floor(1 / s + 1e-12)  # stride 0: only down at full travel
        per_leg.append([(1.0, False)] + [(1.0 - m * s, True) for m in range(k)])
    key = lambda lim, st: tuple(round(x, 9) for x in lim) + tuple(st)
    todo = []
    for combo in np.ndindex(*[len(x) for x in per_leg]):
        lim = [per_leg[i][c][0] * 10.0 for i, c in enumerate(combo)]
        st = [per_leg[i][c][1] for i, c in enumerate(combo)]
        todo.append((lim, st))
    edges, seen = {}, set()
    while todo:
        lim, st = todo.pop()
        u = key([x / 10.0 for x in lim], st)
        if u in seen:
            continue
        seen.add(u)
        edges[u] = []
        for mask in range(1, 64):
            cmd = [(mask >> j) & 1 == 1 for j in range(6)]
            res, after = transition(hip, 10.0, lim, st, [True] * 6, cmd, v_d, turn)
            if sigma_one(res, v_d, turn):
                edges[u].append((key([x / 10.0 for x in after], res.stance), sum(cmd)))
                todo.append((after, list(res.stance)))
    return edges


def karp(edges) -> Fraction | None:
    """Maximum cycle mean by Karp's theorem on the states with an infinite walk (dead ends pruned)."""
    alive = set(edges)
    while True:
        keep = {u for u in alive if any(v in alive for v, _ in edges[u])}
        if keep == alive:
            break
        alive = keep
    if not alive:
        return None
    index = {u: i for i, u in enumerate(sorted(alive))}
    src, dst, w = zip(*[(index[u], index[v], wt) for u in alive for v, wt in edges[u] if v in alive])
    src, dst, w = np.array(src), np.array(dst), np.array(w, dtype=np.int64)
    n = len(index)
    neg = np.iinfo(np.int64).min // 4
    D = np.full((n + 1, n), neg, dtype=np.int64)
    D[0] = 0
    for k in range(1, n + 1):
        cand = np.where(D[k - 1][src] > neg, D[k - 1][src] + w, neg)
        np.maximum.at(D[k], dst, cand)
    best = None
    for v in range(n):
        if D[n, v] > neg:
            worst = min(Fraction(int(D[n, v] - D[k, v]), n - k) for k in range(n) if D[k, v] > neg)
            best = worst if best is None else max(best, worst)
    return best


@pytest.mark.parametrize("v_d, turn, legs, bound", [(0.5, 0.25, Fraction(3), Fraction(7, 2)),
                                                     (0.5, -0.5, Fraction(19, 5), Fraction(39, 10))])
def test_below_bound_optimum_confirmed_by_a_plant_brute_force(v_d, turn, legs, bound):
    """No gait reaches the bound here; Howard's answer equals Karp's on a graph the float plant built
    on its own (no lattice code of the module involved)."""
    g = opt.optimal_gait(v_d, turn=turn)
    assert g.method.startswith("max mean cycle") and g.legs_down == legs and g.bound_exact == bound
    assert karp(plant_graph(v_d, turn)) == legs
    lat = opt._lattice(v_d, None, 12.0, 10.0, turn)
    assert opt._bound_gait(lat) is None
    _plant, steps = replay(g)
    assert all(sigma_one(r, v_d, turn) for r in steps)


def test_karp_on_a_bound_case_agrees_with_the_bound():
    """The brute force finds the bound where the phase-offset step does (v_d 0.3, κ 1: 9/2)."""
    assert karp(plant_graph(0.3, 1.0)) == opt.optimal_gait(0.3, turn=1.0).legs_down == Fraction(9, 2)


@pytest.mark.parametrize("v_d, turn, leg", [(0.3, 0.5, None), (0.5, -0.25, None), (0.2, 1.0, None), (0.4, -1.0, None),
                                             (0.35, 0.3, 4), (0.15, -0.6, 1)])
def test_exact_lattice_rules_match_the_turning_plant(v_d, turn, leg):
    """The integer model of a good turning step agrees with HexapodPlant.step(..., turn) (σ = 1) on
    random lattice states and commands."""
    rnd = random.Random(13)
    lat = opt._lattice(v_d, leg, 12.0, 10.0, turn)
    agree = {True: 0, False: 0}
    for _ in range(400):
        m = [0 if (leg == i + 1 or rnd.random() < 0.3) else rnd.randint(1, int(lat.top[i])) for i in range(6)]
        new = [rnd.random() < 0.7 and leg != i + 1 for i in range(6)]
        plant = HexapodPlant()
        plant.set_state(list(lat.normalised_leglim(m)), [v > 0 for v in m])
        if leg:
            plant.leg_ok[leg - 1] = False
        res = plant.step(new, v_d, turn)
        good = bool(lat.good(np.array([m]), np.array([new]))[0])
        assert good == sigma_one(res, v_d, turn), (m, new)
        agree[good] += 1
    assert agree[True] > 0 and agree[False] > 0  # both kinds of step were tried


# -- unreachable, fastest speed, replay ------------------------------------------------------
@pytest.mark.parametrize("turn, fastest", [(0.5, 0.66), (-0.25, 0.8), (1.0, 0.5)])
def test_unreachable_speed_is_reported_with_the_fastest_that_holds_sigma_one(turn, fastest):
    """v_d (1 + |κ|) > 1 cannot hold σ = 1; the fastest grid speed that can is walkable and replays."""
    too_fast = round(fastest + 0.01, 2)
    assert too_fast * (1 + abs(turn)) > 1
    g = opt.optimal_gait(too_fast, turn=turn)
    assert not g.walkable and g.cycle == () and g.legs_down_optimum is None
    assert not opt.walkable(too_fast, turn=turn)
    best = opt.best_walkable_speed(turn=turn)
    assert best.v_d == pytest.approx(fastest) and best.v_d <= opt.stride_limit(turn) and best.turn == turn
    assert opt.walkable(best.v_d, turn=turn)
    _plant, steps = replay(best)
    assert all(sigma_one(r, best.v_d, turn) for r in steps)


def test_fastest_speed_with_a_failed_leg_while_turning():
    best = opt.best_walkable_speed(2, turn=0.5)
    assert best is not None and best.failed_leg == 2 and all(not p[1] for p in best.cycle)
    assert not opt.walkable(round(best.v_d + 0.01, 2), 2, turn=0.5)
    _plant, steps = replay(best)
    assert all(sigma_one(r, best.v_d, 0.5) for r in steps)


@pytest.mark.parametrize("v_d, turn", [(0.1, 0.25), (0.2, -0.5), (0.4, 0.25), (0.6, -0.5), (0.8, 0.25), (0.5, 1.0)])
def test_found_cycle_turns_at_sigma_one_on_the_plant(v_d, turn):
    """Every step of four periods: σ = 1 on the turning plant; the heading turns by
    (s_R - s_L) max_leglim / (2w) per step."""
    g = opt.optimal_gait(v_d, turn=turn)
    plant, steps = replay(g)
    assert all(sigma_one(r, v_d, turn) for r in steps)
    assert plant.heading == pytest.approx(len(steps) * 2 * v_d * turn * 10.0 / (2 * HALF_WIDTH), rel=1e-9)
    assert g.legs_down == Fraction(sum(map(sum, g.cycle)), g.period) and g.legs_down <= g.bound_exact


def test_legs_down_optimum():
    assert opt.legs_down_optimum(0.3, 0.5) == opt.optimal_gait(0.3, turn=0.5).legs_down_mean == pytest.approx(32 / 7)
    assert opt.legs_down_optimum(0.9, -0.25) is None
    assert opt.legs_down_optimum(0.4) == 4.0
    assert opt.optimal_gait(0.4, turn=0.25).to_dict()["legs_down_optimum"] == 4.25


@pytest.mark.parametrize("turn", [1.5, -1.01, float("nan"), True, "0.5"])
def test_bad_turn_names_the_value(turn):
    with pytest.raises(opt.OptimalError, match=r"turn must be a number in \[-1, 1\], got"):
        opt.optimal_gait(0.5, turn=turn)
    with pytest.raises(opt.OptimalError, match="turn must be"):
        opt.best_walkable_speed(turn=turn)


# -- CLI and docs ----------------------------------------------------------------------------
def test_cli_turn_json_text_and_refusal(tmp_path, capsys):
    png = tmp_path / "t.png"
    assert main(["optimal", "--vd", "0.5", "--turn", "-0.5", "--json", "--png", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["turn"] == -0.5 and out["legs_down_optimum"] == 3.8 and out["sigma_one_reachable"] is True
    assert out["legs_down_exact"] == "19/5" and out["strides"] == [0.75, 0.25] and png.stat().st_size > 1000
    assert main(["optimal", "--vd", "0.7", "--turn", "0.5", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["sigma_one_reachable"] is False and out["legs_down_optimum"] is None
    assert out["best_walkable_speed"] == 0.66 and out["best_walkable_gait"]["legs_down_optimum"] == 3.75
    assert main(["optimal", "--vd", "0.7", "--turn", "0.5"]) == 1
    text = capsys.readouterr().out
    assert "sigma = 1 unreachable" in text and "fastest v_d that holds sigma = 1 at turn 0.5 (0.01 grid): 0.66" in text
    assert main(["optimal", "--vd", "0.3", "--turn", "1"]) == 0
    text = capsys.readouterr().out
    assert "k_L = no limit, k_R = 1" in text and "legs_down_optimum = 4.5" in text
    for bad in ("1.5", "nan", "-2"):
        assert main(["optimal", "--vd", "0.3", "--turn", bad]) == 2
        err = capsys.readouterr().err
        assert err.startswith("hexgait optimal: error: --turn must lie in [-1, 1]") and f"got {float(bad)!r}" in err


def test_the_docs_turning_table_is_what_the_search_gives():
    """docs/beyond-the-paper.md's table is printed by benchmarks.turning_table from the search; a change
    that moves a figure fails here until `python -m benchmarks.turning_table --write docs/beyond-the-paper.md`."""
    from benchmarks import turning_table as tt

    gaits, best, _seconds = tt.cells()
    page = (Path(__file__).resolve().parent.parent / "docs" / "beyond-the-paper.md").read_text(encoding="utf-8")
    assert tt.page_table(page) == tt.markdown(gaits, best)
    # what the page's prose says about the table
    reachable = [g for g in gaits.values() if g.walkable]
    assert (len(reachable), sum(g.bound_reached for g in reachable)) == (47, 41)
    assert "Of\nthe 47 cells where σ = 1 can be held, 41 reach the bound." in page
    for k in tt.TURNS:
        assert best[k].v_d == math.floor(100 / (1 + abs(k))) / 100  # the stride limit on the grid
        for v in tt.SPEEDS:
            assert gaits[v, k].legs_down == gaits[v, -k].legs_down and gaits[v, k].walkable == gaits[v, -k].walkable


def test_a_search_too_large_is_refused_with_the_values_named():
    """v_d 0.05 at κ 0.95: the left legs could stay down 400 steps; the 214 million phase vectors are
    refused at once (and so is the general graph), naming v_d and turn."""
    with pytest.raises(opt.OptimalError, match=r"v_d = 0.05, turn = 0.95: the phase-offset search would test 214026131"):
        opt.optimal_gait(0.05, turn=0.95)


def test_a_gait_on_an_exact_boundary_the_float_plant_refuses_is_passed_over():
    """v_d 0.2, κ -0.95: the first bound gaits put the centre of gravity exactly on the polygon's edge
    (trace end 0 in exact arithmetic, 1e-14 after the float plant's 61 subtractions of 0.1); they are
    passed over and a later bound gait, which the plant walks with σ = 1, is returned.  (At κ 0.95
    the enumeration meets a gait the plant walks first: same optimum.)"""
    lat = opt._lattice(0.2, None, 12.0, 10.0, -0.95)
    first = opt._bound_gait(lat)
    assert opt._replay_failure(0.2, None, lat, *first, 12.0, 10.0, -0.95) is not None
    g = opt.optimal_gait(0.2, turn=-0.95)
    assert g.walkable and g.bound_reached and g.legs_down == Fraction(502, 101)
    assert "refused by the float plant at an exact boundary" in g.method
    _plant, steps = replay(g)
    assert all(sigma_one(r, 0.2, -0.95) for r in steps)
    assert opt.optimal_gait(0.2, turn=0.95).legs_down == g.legs_down
