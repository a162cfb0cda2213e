"""hexgait train: learn a gait for one speed, save the network, show the gait."""


from __future__ import annotations

HELP = "learn a gait for one speed (and turn) and save the network (JSON)"

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vd", type=float, required=True, help="desired furthering per gait step, in (0, 1]")
    p.add_argument("--turn", type=str, default="0", metavar="K",
                   help="turn kappa in [-1, 1]: left legs push v_d (1 - K), right ones v_d (1 + K); > 0 turns left (default 0, straight)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--mode", default="paper", help="learner mode (default: paper)")
    p.add_argument("--out", default=None, help="network JSON to write (default build/networks/vd<V>-<mode>-s<seed>.json)")
    p.add_argument("--max-steps", type=int, default=3000, help="give up after this many steps (default 3000)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--png", default=None, help="draw the last 28 stroke patterns as a gait diagram PNG")


def run(args: argparse.Namespace) -> int:
    from gait_controller.core.bank import NetworkRecord, save_network
    from ..cli import CliError
    import dataclasses
    import math

    from gait_controller.core.metrics import legs_down_bound, name_gait, stroke_diagram, turning_legs_down_bound
    from gait_controller.core.modes import params_for
    from gait_controller.training.loop import CONVERGENCE_WINDOW, TrainingError, good_step, train

    if not 0.0 < args.vd <= 1.0:
        raise CliError(f"--vd must lie in (0, 1], got {args.vd!r}")
    if args.max_steps < 1:
        raise CliError(f"--max-steps must be positive, got {args.max_steps}")
    try:
        turn = float(args.turn) + 0.0  # -0.0 is straight
    except ValueError:
        raise CliError(f"--turn must be a number in [-1, 1], got {args.turn!r}") from None
    if not (math.isfinite(turn) and -1.0 <= turn <= 1.0):
        raise CliError(f"--turn must lie in [-1, 1] (0 = straight, > 0 = left), got {args.turn!r}")
    try:
        params = params_for(args.mode)
        res = train(args.vd, args.seed, params, max_steps=args.max_steps, turn=turn)
    except (ValueError, TrainingError) as e:
        raise CliError(str(e)) from None
    tag = f"-turn{turn:+g}" if turn else ""
    out = args.out or f"build/networks/vd{args.vd:.2f}{tag}-{args.mode}-s{args.seed}.json"
    record = NetworkRecord(res.network, res.v_d, res.seed, res.steps, res.converged, res.params if turn else params)
    if turn:
        # the network file's "turn" (bank.NetworkRecord.turn) where this version has it; the
        # improved mode's parameters carry it anyway (input_turn)
        if "turn" in {f.name for f in dataclasses.fields(NetworkRecord)}:
            record = dataclasses.replace(record, turn=turn)
        else:
            record = dataclasses.replace(record, extra={"turn": turn})
    path = save_network(record, out)
    tail = [r.stance for r in res.last(28)]
    last50 = [r.stance for r in res.last(CONVERGENCE_WINDOW)]
    summary = {
        "v_d": res.v_d,
        "seed": res.seed,
        "mode": params.mode,
        "converged": res.converged,
        "steps": res.steps,
        "rules": res.rules,
        "legs_down_mean": res.legs_down_mean(CONVERGENCE_WINDOW),
        "turn": turn,
        "legs_down_bound": turning_legs_down_bound(res.v_d, turn) if turn else legs_down_bound(res.v_d),
        "gait": name_gait(last50),
        "network": str(path),
        "last_patterns": [[int(s) for s in p] for p in tail],
    }
    if args.png:
        from gait_controller.analysis.figures import gait_diagram_png

        first = res.steps - len(tail) + 1
        title = f"v_d = {res.v_d:g}{f', turn {turn:g}' if turn else ''}, seed {res.seed}, {params.mode} mode: " + (
            f"converged in {res.steps} steps, {res.rules} rules" if res.converged else f"not converged in {res.steps} steps"
        )
        fell = [first + k for k, r in enumerate(res.last(28)) if not r.stable]
        summary["png"] = str(gait_diagram_png(tail, args.png, title, first_step=first, falls=fell))
    if args.json:
        print(json.dumps(summary))
    else:
        state = "converged" if res.converged else "did NOT converge"
        at = f", turn {turn:g}" if turn else ""
        print(f"v_d = {res.v_d:g}{at}, seed {res.seed}, {params.mode} mode: {state} after {res.steps} steps, {res.rules} rules")
        print(f"last {len(tail)} stroke patterns (● power stroke, ○ return stroke):")
        print(stroke_diagram(tail))
        print(
            f"mean legs in power stroke over the last {CONVERGENCE_WINDOW} steps: {summary['legs_down_mean']:.2f}"
            f" (bound {'3k_L/(k_L+1) + 3k_R/(k_R+1)' if turn else '6k/(k+1)'} = {summary['legs_down_bound']:.2f});"
            f" gait: {summary['gait']}"
        )
        if summary["legs_down_mean"] > summary["legs_down_bound"] + 1e-9:
            # 6k/(k+1) bounds the legs down of a gait that furthers v_d every step; one that
            # falls or takes short steps can keep more legs down (all six, standing still).
            good = sum(1 for r in res.last(CONVERGENCE_WINDOW) if good_step(r.stable, r.dx, res.v_d))
            print(f"above the bound: it holds only for a gait that walks at v_d every step; "
                  f"{good} of the last {len(last50)} steps did (stable with dx = v_d)")
        if turn and not res.converged:
            from gait_controller.analysis.sweep import UNREACHABLE, legs_down_optimum

            if legs_down_optimum(res.v_d, turn) is UNREACHABLE:
                print(f"no gait holds both strides at v_d = {res.v_d:g}, turn {turn:g} (hexgait optimal --vd {res.v_d:g} "
                      f"--turn {turn:g}): sigma = 1 is unreachable there")
        print(f"network saved to {path}")
        if args.png:
            print(f"gait diagram: {summary['png']}")
    return 0 if res.converged else 1
