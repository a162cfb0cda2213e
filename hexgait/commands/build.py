"""hexgait build: train (or reuse) the gait bank and pack GaitController.fmu and HexapodPlant.fmu,
and the two as one SSP package, HexapodWalk.ssp (fmu_src/ssp.py)."""


from __future__ import annotations

HELP = "train the gait bank (cached) and build GaitController.fmu, HexapodPlant.fmu and HexapodWalk.ssp"

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default=None, help="output directory (default: $HEXGAIT_BUILD_DIR, else the clone's build/, "
                   "else ~/.cache/hexgait/build); the bank cache lives in OUT/cache/")
    p.add_argument("--speeds", default=None, help="bank grid, '0.1,0.5,0.9' or 'start:stop:step' (default 0.05, 0.1..0.9, 0.95, 1.0)")
    p.add_argument("--mode", default=None, help="learner mode of the bank (default: bankbuild.DEFAULT_MODE, now 'paper')")
    p.add_argument("--seed", type=int, default=0, help="first seed tried at every speed (default 0)")
    p.add_argument("--max-tries", type=int, default=None, help="seeds tried per speed before giving up (default 20)")
    p.add_argument("--bank", default=None, help="use this bank JSON instead of training one")
    p.add_argument("--retrain", action="store_true", help="train the bank even if a cached one matches")
    p.add_argument("--plain-bank", action="store_true",
                   help="one network per speed played by the 'nearest' policy (the foundation's bank), "
                        "without the failed-leg networks and the adaptive policy (gait_controller/policy/gait_policy.py)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--native", action="store_true", help="also build the Python-free C FMUs (and their HexapodWalk.ssp) into OUT/native/ (needs a C compiler; see fmu_src/native_build.py)")


def serving_text(r) -> str:
    """Which network serves a failed leg, and why.

    gait_controller.training.bankbuild_adapt learns a network with each of legs 1-3 failed, gives legs 4-6
    the mirror images of those, and then lets each failed leg be served by whichever candidate
    does best in a trial on the five-legged plant: that learnt (or mirrored) network, or a
    six-legged network trained at a speed near the failure's.
    """
    extra = r.extra or {}
    serving = extra.get("serving", "learnt with the leg failed")
    mirror = extra.get("mirror_of")
    own = f"the mirror image of the network learnt with leg {mirror} failed" if mirror else "the network learnt with the leg failed"
    if serving == "learnt with the leg failed":
        text = f"{own} (seed {r.seed}, converged in {r.steps} steps, {r.network.rule_count} rules)"
    else:
        text = f"the {serving} ({r.network.rule_count} rules), not {own}"
    scores = extra.get("scores") or {}
    if serving in scores and len(scores) > 1:
        s = scores[serving]
        text += f": best of {len(scores)} candidates in a trial on five legs ({s['falls']} falls, {s['good_steps']} good steps)"
    return text


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from fmu_src.packaging import PackagingError, build_fmus
    from fmu_src.ssp import SSP_FILE, SspError, write_ssp

    from gait_controller.core.bank import BankError, load_bank
    from gait_controller.training.bankbuild import DEFAULT_MAX_TRIES, DEFAULT_MODE, DEFAULT_SPEEDS, BankBuildError, BankConfig, build_bank
    from fmu_src.build_dir import build_dir_arg
    from ..cli import CliError, parse_speeds

    out = build_dir_arg(args.out)
    summary: dict = {"out": str(out)}
    if args.bank:
        try:
            records = load_bank(args.bank)
        except BankError as e:
            raise CliError(str(e)) from None
        bank_path = Path(args.bank)
        summary["bank"] = {"path": str(bank_path), "source": "given", "speeds": [r.v_d for r in records]}
    else:
        try:
            config = BankConfig(
                speeds=tuple(parse_speeds(args.speeds)) if args.speeds else DEFAULT_SPEEDS,
                mode=args.mode or DEFAULT_MODE,
                base_seed=args.seed,
                max_tries=args.max_tries if args.max_tries is not None else DEFAULT_MAX_TRIES,
            )
            if args.plain_bank:
                built = build_bank(config, out / "cache", force=args.retrain, progress=not args.quiet)
            else:
                from gait_controller.training.bankbuild_adapt import AdaptBuildError, AdaptConfig, build_adaptive_bank

                try:
                    built = build_adaptive_bank(AdaptConfig(base=config), out / "cache", force=args.retrain, progress=not args.quiet)
                except AdaptBuildError as e:
                    raise CliError(str(e)) from None
        except (BankBuildError, ValueError) as e:
            raise CliError(str(e)) from None
        records, bank_path = built.records, built.path
        summary["bank"] = {
            "path": str(bank_path),
            "source": "cache" if built.reused else "trained",
            "mode": config.mode,
            "speeds": [r.v_d for r in records],
            "seeds": [r.seed for r in records],
            "replaced_seeds": {f"{v:g}": s for v, s in built.replaced_seeds.items()},
        }
    try:
        fmus = build_fmus(out, bank_path)
    except PackagingError as e:
        raise CliError(str(e)) from None
    summary["fmus"] = {k: str(v) for k, v in fmus.items()}

    def pack_ssp(pair: dict, where: Path) -> str:
        try:
            return str(write_ssp(where / SSP_FILE, pair["GaitController"], pair["HexapodPlant"]))
        except SspError as e:
            raise CliError(str(e)) from None

    summary["ssp"] = pack_ssp(fmus, out)
    if args.native:
        from fmu_src.native_build import NativeBuildError, build_native, fmu_platforms, platform_plan, platforms_line

        try:
            native = build_native(out / "native", bank_path)
            native_line = platforms_line()
        except NativeBuildError as e:
            raise CliError(str(e)) from None
        summary["native_fmus"] = {k: str(v) for k, v in native.items()}
        summary["native_platforms"] = {k: fmu_platforms(v) for k, v in summary["native_fmus"].items()}
        summary["native_platforms_left_out"] = platform_plan()[1]
        summary["native_ssp"] = pack_ssp(native, out / "native")
    if args.json:
        print(json.dumps(summary))
        return 0
    b = summary["bank"]
    print(f"bank: {len(records)} networks ({b['source']}) {b['path']}")
    for r in records:
        if r.failed_leg is None:
            failed = (r.extra or {}).get("failed_seeds") or []
            note = f", seeds {', '.join(map(str, failed))} failed first" if failed else ""
            print(f"  v_d = {r.v_d:<5g} seed {r.seed:<3d} {r.network.rule_count:>3d} rules, converged in {r.steps} steps{note}")
    for r in records:
        if r.failed_leg is not None:
            print(f"  failed leg {r.failed_leg} (played at v_d {r.v_d:g}): {serving_text(r)}")
    for name, path in fmus.items():
        print(f"{name}: {path}")
    print(f"HexapodWalk (SSP: both FMUs, wired, with a parameter set): {summary['ssp']}")
    for name, path in summary.get("native_fmus", {}).items():
        print(f"{name} (native, no Python needed): {path}")
    if "native_ssp" in summary:
        print(f"HexapodWalk (SSP of the native FMUs): {summary['native_ssp']}")
    if args.native:
        print(native_line)
    return 0
