"""hexgait optimal: the best periodic gait for the plant at one speed, found by exact search."""


from __future__ import annotations

HELP = "the best periodic gait (most legs down, dx = v_d, no fall) by exact search, against 6k/(k+1)"

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vd", type=float, required=True, help="desired furthering per gait step, in (0, 1]")
    p.add_argument("--failed-leg", type=int, default=None, metavar="L",
                   help="leg 1..6 that cannot bear load; also reports the highest walkable speed")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--png", default=None, metavar="PATH", help="draw two periods of the gait as a gait diagram PNG")


def _describe(g) -> str:
    from gait_controller.core.metrics import name_gait, stroke_diagram

    who = f"v_d = {g.v_d:g}" + (f", leg {g.failed_leg} failed" if g.failed_leg else "")
    if not g.walkable:
        return f"{who}: no periodic gait keeps dx = v_d without a fall"
    bound = (
        f"bound 6k/(k+1) = {g.bound:.4g}: " + ("reached" if g.bound_reached else f"not reached ({g.legs_down_mean / g.bound:.1%} of it)")
    )
    if g.failed_leg:
        bound += f"; bound for the 5 working legs {g.working_bound:.4g}: " + ("reached" if g.working_bound_reached else "not reached")
    # The exact mean as a fraction where it is not a whole number (60/11, not "4/1").
    exact = f" ({g.legs_down.numerator}/{g.legs_down.denominator})" if g.legs_down.denominator != 1 else ""
    lines = [
        f"{who}: best periodic gait has {g.legs_down_mean:.4g} legs in power stroke on average"
        f"{exact}, period {g.period} steps, {name_gait(list(g.cycle) * 2)}",
        bound,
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
    if args.failed_leg is not None and not 1 <= args.failed_leg <= 6:
        raise CliError(f"--failed-leg must be a leg number 1..6 (1-3 left front to rear, 4-6 right rear to front), "
                       f"got {args.failed_leg}")
    try:
        g = optimal_gait(args.vd, args.failed_leg)
        best = best_walkable_speed(args.failed_leg) if args.failed_leg is not None else None
    except OptimalError as e:
        raise CliError(str(e)) from None
    out = g.to_dict()
    if best is not None:
        out["best_walkable_speed"] = best.v_d
        out["best_walkable_gait"] = best.to_dict()
    elif args.failed_leg is not None:
        out["best_walkable_speed"] = None
    if args.png and g.walkable:
        from gait_controller.analysis.figures import gait_diagram_png

        title = f"best gait at v_d = {g.v_d:g}" + (f", leg {g.failed_leg} failed" if g.failed_leg else "") + (
            f": {g.legs_down_mean:.3g} legs down (bound {g.bound:.3g})")
        out["png"] = str(gait_diagram_png(list(g.cycle) * 2, args.png, title))
    if args.json:
        print(json.dumps(out))
    else:
        print(_describe(g))
        if args.failed_leg is not None:
            if best is None:
                print(f"with leg {args.failed_leg} failed no speed on the 0.01 grid is walkable")
            else:
                print(f"highest walkable speed with leg {args.failed_leg} failed (0.01 grid): {best.v_d:g} "
                      f"({best.legs_down_mean:.4g} legs down)")
        if "png" in out:
            print(f"gait diagram: {out['png']}")
        elif args.png:
            print("no gait to draw")
    return 0 if g.walkable else 1
