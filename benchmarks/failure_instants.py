"""How robust is the recovery from a lost leg?  For each leg, walk at that failure's best walkable
speed on six legs and fail the leg at 12 successive gait steps (101..112: every instant of the
gait's cycle), with the default bank and its policy (in-process, the FMU's very code).

Per instant: falls after the failure, whether the robot walks at the speed again within
RECOVERY steps and stays there (no fall, dx = v_d) until the end, and the recovery length.

    python -m benchmarks.failure_instants [--build-dir DIR] [--steps 200] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys

from gait_controller.policy.optimal import best_walkable_speed

RECOVERY = 10
PHASES = 12


def sweep(bank, steps: int = 200, legs=range(1, 7), phases: int = PHASES) -> dict:
    from plant_models import HexapodPlant
    from scenarios.runner import InProcessCoSimulation

    out = {}
    for leg in legs:
        v = best_walkable_speed(leg).v_d
        rows = []
        for ph in range(phases):
            cs = InProcessCoSimulation(bank)
            cs.plant = HexapodPlant()
            cs._last = (True, 0.0)
            cs.policy.reset()
            fail = 101 + ph
            post = []
            for k in range(1, fail + steps):
                ok = tuple(not (k >= fail and j == leg - 1) for j in range(6))
                o = cs.gait_step(v, ok)
                if k >= fail:
                    post.append(o)
            bad = [i for i, o in enumerate(post) if not (o.stable and abs(o.dx - v) <= 1e-9)]
            recovered = (bad[-1] + 1) if bad else 0
            rows.append({"fail_at": fail, "falls": sum(not o.stable for o in post), "recovery_steps": recovered,
                         "walks": recovered <= RECOVERY})
        out[leg] = {"v_d": v, "instants": rows, "recovered": sum(r["walks"] for r in rows)}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build-dir", default=None, help="build folder of the bank (default: hexgait's, see hexgait --version)")
    ap.add_argument("--steps", type=int, default=200, help="steps walked after the failure (default 200)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    from gait_controller.core.bank import load_bank
    from scenarios.runner import default_bank

    from fmu_src.build_dir import build_dir_arg

    bank = load_bank(default_bank(build_dir_arg(a.build_dir), progress=True).path)
    res = sweep(bank, a.steps)
    if a.json:
        json.dump(res, sys.stdout, indent=1)
        print()
        return 0
    print(f"leg  v_d   walks again within {RECOVERY} steps   falls per instant   recovery steps per instant")
    for leg, r in res.items():
        falls = " ".join(str(x["falls"]) for x in r["instants"])
        rec = " ".join(str(x["recovery_steps"]) if x["walks"] else "-" for x in r["instants"])
        print(f"{leg:>3}  {r['v_d']:.2f}  {r['recovered']:>2} of {len(r['instants'])}                    {falls}   {rec}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
