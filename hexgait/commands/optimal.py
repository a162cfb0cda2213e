"""hexgait optimal: the best periodic gait for the plant at one speed and turn, found by exact search."""


from __future__ import annotations

HELP = "the best periodic gait (most legs down, dx = v_d, no fall) by exact search, against 6k/(k+1)"

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vd", type=float, required=True, help="desired furthering per gait step, in (0, 1]")
    p.add_argument("--turn", type=float, default=0.0, metavar="K",
                   help="turn kappa in [-1, 1] (0 straight, > 0 left): left legs push v_d(1-K), right ones v_d(1+K); "
                        "where sigma = 1 cannot be held, also reports the fastest v_d that can")
    p.add_argument("--failed-leg", type=int, default=None, metavar="L",
                   help="leg 1..6 that cannot bear load; also reports the highest walkable speed")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--png", default=None, metavar="PATH", help="draw two periods of the gait as a gait diagram PNG")


def _caps_text(g) -> str:
    from gait_controller.policy.optimal import side_caps

    k_left, k_right = side_caps(g.v_d, g.turn)
    s_left, s_right = g.strides
    k = lambda c: "no limit" if c is None else str(c)
    return (f"turn {g.turn:g}: strides s_L = {s_left:.4g}, s_R = {s_right:.4g} (most steps down per leg "
            f"k_L = {k(k_left)}, k_R = {k(k_right)})")


def _describe(g) -> str:
    from gait_controller.core.metrics import name_gait, stroke_diagram

    who = f"v_d = {g.v_d:g}" + (f", turn = {g.turn:g}" if g.turn else "") + (f", leg {g.failed_leg} failed" if g.failed_leg else "")
    if not g.walkable:
        if g.turn:
            return (f"{who}: sigma = 1 unreachable: no periodic gait holds dx = v_d with both strides as asked "
                    f"without a fall\n{_caps_text(g)}")
        return f"{who}: no periodic gait keeps dx = v_d without a fall"
    name = "6k/(k+1)" if not g.turn else "3k_L/(k_L+1) + 3k_R/(k_R+1)"
    bound = (
        f"bound {name} = {g.bound:.4g}: " + ("reached" if g.bound_reached else f"not reached ({g.legs_down_mean / g.bound:.1%} of it)")
    )
    if g.failed_leg:
        bound += f"; bound for the 5 working legs {g.working_bound:.4g}: " + ("reached" if g.working_bound_reached else "not reached")
    # The exact mean as a fraction where it is not a whole number (60/11, not "4/1").
    exact = f" ({g.legs_down.numerator}/{g.legs_down.denominator})" if g.legs_down.denominator != 1 else ""
    lines = [
        f"{who}: best periodic gait has {g.legs_down_mean:.4g} legs in power stroke on average"
        f"{exact}, period {g.period} steps, {name_gait(list(g.cycle) * 2)}",
        bound,
    ]
    if g.turn:
        lines += [_caps_text(g), f"sigma = 1 reachable: yes; legs_down_optimum = {g.legs_down_optimum:.6g}"]
    lines += [
        f"longest stance run per leg: {', '.join(str(r) for r in g.stance_runs)} steps; method: {g.method}",
        "one period (● power stroke, ○ return stroke):",
        stroke_diagram(g.cycle),
    ]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from ..cli import CliError
    from gait_controller.policy.optimal import OptimalError, best_walkable_speed, optimal_gait

    # The options by their own names (optimal_gait's errors name its parameters).
    if not 0.0 < args.vd <= 1.0:
        raise CliError(f"--vd must lie in (0, 1], got {args.vd!r}")
    if not -1.0 <= args.turn <= 1.0:  # also refuses nan
        raise CliError(f"--turn must lie in [-1, 1] (0 straight, > 0 left, +-1 one side still), got {args.turn!r}")
    if args.failed_leg is not None and not 1 <= args.failed_leg <= 6:
        raise CliError(f"--failed-leg must be a leg number 1..6 (1-3 left front to rear, 4-6 right rear to front), "
                       f"got {args.failed_leg}")
    try:
        g = optimal_gait(args.vd, args.failed_leg, turn=args.turn)
        # The fastest speed that holds sigma = 1: asked with a failed leg (as before), and wherever
        # the requested speed cannot be walked at this turn.
        want_best = args.failed_leg is not None or not g.walkable
        best = best_walkable_speed(args.failed_leg, turn=args.turn) if want_best else None
    except OptimalError as e:
        raise CliError(str(e)) from None
    out = g.to_dict()
    out["sigma_one_reachable"] = g.walkable
    if best is not None:
        out["best_walkable_speed"] = best.v_d
        out["best_walkable_gait"] = best.to_dict()
    elif want_best:
        out["best_walkable_speed"] = None
    if args.png and g.walkable:
        from gait_controller.analysis.figures import gait_diagram_png

        title = (f"best gait at v_d = {g.v_d:g}" + (f", turn {g.turn:g}" if g.turn else "")
                 + (f", leg {g.failed_leg} failed" if g.failed_leg else "")
                 + f": {g.legs_down_mean:.3g} legs down (bound {g.bound:.3g})")
        out["png"] = str(gait_diagram_png(list(g.cycle) * 2, args.png, title))
    if args.json:
        print(json.dumps(out))
    else:
        print(_describe(g))
        at = (f" at turn {args.turn:g}" if args.turn else "")
        if args.failed_leg is not None:
            if best is None:
                print(f"with leg {args.failed_leg} failed no speed on the 0.01 grid is walkable{at}")
            else:
                print(f"highest walkable speed with leg {args.failed_leg} failed{at} (0.01 grid): {best.v_d:g} "
                      f"({best.legs_down_mean:.4g} legs down)")
        elif best is not None:
            print(f"fastest v_d that holds sigma = 1{at} (0.01 grid): {best.v_d:g} "
                  f"({best.legs_down_mean:.4g} legs down; strides need v_d <= 1/(1+|turn|) = {1 / (1 + abs(args.turn)):.4g})")
        elif not g.walkable:
            print(f"no speed on the 0.01 grid holds sigma = 1{at}")
        if "png" in out:
            print(f"gait diagram: {out['png']}")
        elif args.png:
            print("no gait to draw")
    return 0 if g.walkable else 1
