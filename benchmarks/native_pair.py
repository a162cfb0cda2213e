"""The coupled pair's cost per gait step, native FMUs against pythonfmu, in one run (``hexgait bench --only native``).

Lives here, not beside the builder in :mod:`fmu_src.native_build`, because it drives the pair with
:mod:`scenarios.master`, a floor above the FMUs.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

from fmu_src.native_build import ROOT, NativeBuildError, build_native, build_pair_host


def _unpack(fmu: Path, dest: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return dest


def _pair_host_us(host: Path, controller: Path, plant: Path, gait_steps: int, per_gait: int, v_d: float, env: dict) -> float:
    proc = subprocess.run(
        [str(host), str(controller), str(plant), str(gait_steps), str(per_gait), "jacobi", repr(v_d), "quiet"],
        capture_output=True, text=True, env=env, timeout=600,
    )
    if proc.returncode != 0:
        raise NativeBuildError(f"pair_host failed:\n{proc.stderr[-2000:]}")
    return float(proc.stdout.split()[-1])


def _fmpy_lean_us(paths: dict, gait_steps: int, per_gait: int, v_d: float) -> float:
    """µs per gait step of the pair through fmpy with the fewest Python calls a master can make:
    Jacobi, one getter and one setter call per type and direction per communication step, over
    the coupling of ``fmu_src.wiring.CONNECTIONS`` (the same values the master passes on)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from fmu_src.wiring import CONNECTIONS, CONTROLLER, PLANT

    fmus, dirs = {}, []
    try:
        for inst, model in ((CONTROLLER, "GaitController"), (PLANT, "HexapodPlant")):
            md = read_model_description(str(paths[model]))
            d = extract(str(paths[model]))
            dirs.append(d)
            f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=model, instanceName=model)
            f.instantiate()
            f.setupExperiment(startTime=0.0)
            f.enterInitializationMode()
            var = {v.name: v for v in md.modelVariables}
            if inst == CONTROLLER or (inst, "v_d") not in {(dst, i) for _s, _o, dst, i in CONNECTIONS}:
                f.setReal([var["v_d"].valueReference], [v_d])  # external v_d, as the master routes it
            f.exitInitializationMode()
            fmus[inst] = (f, var)
        # (getter, source vrs, setter, destination vrs) per direction and type
        moves = []
        for src, dst in ((CONTROLLER, PLANT), (PLANT, CONTROLLER)):
            (fs, vs), (fd, vd) = fmus[src], fmus[dst]
            for kind in ("Real", "Integer", "Boolean"):
                pairs = [(vs[o].valueReference, vd[i].valueReference) for s_, o, d_, i in CONNECTIONS
                         if s_ == src and d_ == dst and vs[o].type == kind]
                if pairs:
                    moves.append((getattr(fs, f"get{kind}"), [a for a, _ in pairs], getattr(fd, f"set{kind}"), [b for _, b in pairs]))
        for get, src_vrs, put, dst_vrs in moves:  # the start values, as the master passes them on
            put(dst_vrs, get(src_vrs))
        c, p = fmus[CONTROLLER][0], fmus[PLANT][0]
        h = 1.0 / per_gait
        t0 = time.perf_counter()
        for n in range(gait_steps * per_gait):
            t = n * h
            c.doStep(t, h)
            p.doStep(t, h)
            for get, src_vrs, put, dst_vrs in moves:
                put(dst_vrs, get(src_vrs))
        return 1e6 * (time.perf_counter() - t0) / gait_steps
    finally:
        for f, _ in fmus.values():
            f.terminate()
            f.freeInstance()
        for d in dirs:
            shutil.rmtree(d, ignore_errors=True)


def bench_native(seeds: int = 4, gait_steps: int = 2000, v_d: float = 0.9, per_gait: int = 2, work_dir: str | Path | None = None,
                 echo: bool = False) -> list[dict]:
    """Per-gait-step cost of the coupled pair, native vs pythonfmu, measured in one run.

    Both builds are made from one small bank (speeds 0.1, 0.4, 0.9, cached in ``build/cache``) and
    run Jacobi with h = T/``per_gait`` at ``v_d`` under two masters:

    - ``pair_host`` (C, no interpreter of its own): the cost of the FMUs themselves.  The pythonfmu
      FMUs need the host to provide libpython, so that run gets ``LD_PRELOAD`` and ``PYTHONPATH``;
      the native run gets an empty environment.
    - the fmpy master of ``scenarios.master`` (Python): what a Python user sees, master included;
      timed over its gait-step loop (``pair_fmpy_master_*``), as the lean loop is, and once more
      including loading and freeing the two FMUs (``pair_fmpy-load_master_*``);
    - a minimal fmpy loop (one FMI call per type and direction): the least a Python master costs,
      run right after the master on the same build; ``master_over_lean_*`` is the ratio.

    Returns one result per (master, build) with ``us_per_gait_step``, plus the speed-ups (``ratio``,
    pythonfmu time / native time); ``seeds`` is
    accepted for the ``hexgait bench`` interface and unused.  ``echo=True`` also prints a table.
    """
    import sysconfig

    from fmu_src.packaging import build_fmus

    from gait_controller.training.bankbuild import BankConfig, build_bank

    del seeds
    results: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="hexgait_bench_native_") as tmp:
        tmp_path = Path(tmp)
        bank = build_bank(BankConfig(speeds=(0.1, 0.4, 0.9)), ROOT / "build" / "cache", progress=False)
        builds = {"pythonfmu": build_fmus(tmp_path / "py", bank.path), "native": build_native(tmp_path / "native", bank.path)}
        host = build_pair_host(tmp_path / "pair_host")
        libpython = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("INSTSONAME") or "")
        envs = {
            "native": {},
            "pythonfmu": {"LD_PRELOAD": str(libpython), "PYTHONPATH": sysconfig.get_paths()["purelib"], "PATH": os.environ.get("PATH", "")},
        }
        us: dict[tuple[str, str], float] = {}
        for name, paths in builds.items():
            c = _unpack(paths["GaitController"], tmp_path / f"{name}_c")
            p = _unpack(paths["HexapodPlant"], tmp_path / f"{name}_p")
            # pythonfmu is ~1000x slower per step: fewer steps keep the run short, the mean is per step.
            n = gait_steps if name == "native" else max(50, gait_steps // 10)
            try:
                us[("c", name)] = _pair_host_us(host, c, p, n * (20 if name == "native" else 1), per_gait, v_d, envs[name])
            except NativeBuildError as e:
                results.append({"name": f"pair_c_master_{name}", "error": str(e)})
        from scenarios.master import CoupledSimulation, Observer

        class Clock(Observer):  # the gait-step loop only, as the lean loop is timed
            def simulation_initialized(self, sim, t_ns, values):
                self.t0 = time.perf_counter()

            def gait_step_complete(self, sim, record):
                self.t1 = time.perf_counter()

        n = max(50, gait_steps // 4)
        for name, paths in builds.items():
            clock = Clock()
            sim = CoupledSimulation(paths["GaitController"], paths["HexapodPlant"], algorithm="jacobi", steps_per_gait=per_gait,
                                    observers=[clock])
            sim.run(gait_steps=20, v_d=v_d)  # warm-up: loading, first calls
            t0 = time.perf_counter()
            sim.run(gait_steps=n, v_d=v_d)
            us[("fmpy-load", name)] = 1e6 * (time.perf_counter() - t0) / n
            us[("fmpy", name)] = 1e6 * (clock.t1 - clock.t0) / n
            # The lean loop right after, so that the ratio compares neighbouring measurements.
            us[("fmpy-lean", name)] = _fmpy_lean_us(paths, n, per_gait, v_d)
    labels = {"c": "C master (pair_host)", "fmpy": "fmpy master (scenarios.master)",
              "fmpy-load": "scenarios.master incl. loading", "fmpy-lean": "fmpy, minimal Python loop"}
    for (master, name), value in us.items():
        results.append({"name": f"pair_{master}_master_{name}", "us_per_gait_step": value, "master": labels[master], "build": name,
                        "algorithm": f"jacobi h=T/{per_gait}", "v_d": v_d})
    for master in ("c", "fmpy", "fmpy-lean"):
        if (master, "native") in us and (master, "pythonfmu") in us:
            results.append({"name": f"native_speedup_{master}_master", "ratio": us[(master, "pythonfmu")] / us[(master, "native")],
                            "master": labels[master]})
    for name in builds:  # what scenarios.master costs over the least a Python master can do
        results.append({"name": f"master_over_lean_{name}", "ratio": us[("fmpy", name)] / us[("fmpy-lean", name)],
                        "master": f"scenarios.master / minimal loop ({name})"})
    if echo:
        for r in results:
            if "us_per_gait_step" in r:
                print(f"{r['master']:<32} {r['build']:<10} {r['us_per_gait_step']:>10.2f} µs per gait step")
            elif "ratio" in r and r["name"].startswith("master_over_lean"):
                print(f"{r['master']:<32} {r['ratio']:.2f}x")
            elif "ratio" in r:
                print(f"{r['master']:<32} native is {r['ratio']:.0f}x faster than pythonfmu")
            else:
                print(f"{r['name']}: {r.get('error')}")
    return results
