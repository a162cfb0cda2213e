"""The builds the suite shares: each distinct build is made once per pytest session (per worker
under pytest-xdist), here, and every module asks for it by fixture name.

- ``fmus``: the pythonfmu GaitController.fmu and HexapodPlant.fmu of the small test bank
  (speeds 0.1, 0.4, 0.9; tests/conftest_fmu.py), and that bank (``"bank"``).
- ``native``: the native FMUs (GaitController, HexapodPlant, HexapodWalk) of the same test bank.
- ``default_build``: a build folder as `hexgait run` makes it from nothing (``ensure_fmus``,
  then ``ensure_native`` into ``native/``): the default (adaptive, lookahead) bank in
  ``cache/``, its pythonfmu FMUs and its native FMUs.  ``default_native`` is its native/ as a
  dict with the bank.
- ``copy_default_build``: a function that copies the default build folder (mtimes kept, so
  nothing in it is stale) for a module whose tests write into their build folder.

A test that changes a build works on a copy (``copy_default_build``, or
conftest_fmu.with_bank/with_resource for an FMU with another bank resource).  The session builds
are checked at the end of the session: a test that changed one fails the teardown, naming the
files, since it would make other tests depend on the order they run in.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from conftest_fmu import adaptive_bank_cache, build_test_fmus, build_test_native


def _tree_state(*paths: Path) -> dict[str, tuple[int, int]]:
    """(size, mtime_ns) of every file under the paths (a file or a folder each)."""
    out = {}
    for root in paths:
        for p in [root] if root.is_file() else sorted(q for q in root.rglob("*") if q.is_file()):
            st = p.stat()
            out[str(p)] = (st.st_size, st.st_mtime_ns)
    return out


def _assert_unchanged(before: dict, *paths: Path) -> None:
    after = _tree_state(*paths)
    changed = sorted(set(before) ^ set(after) | {p for p in set(before) & set(after) if before[p] != after[p]})
    assert not changed, f"a test changed a session build (use a copy): {changed}"


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict[str, Path]:
    built = build_test_fmus(tmp_path_factory.mktemp("fmus"))
    before = _tree_state(*built.values())
    yield built
    _assert_unchanged(before, *built.values())


@pytest.fixture(scope="session")
def native(fmus, tmp_path_factory) -> dict[str, Path]:
    built = build_test_native(tmp_path_factory.mktemp("native"), fmus["bank"])
    before = _tree_state(*built.values())
    yield built
    _assert_unchanged(before, *built.values())


@dataclass
class DefaultBuild:
    """The default build folder and what making it said."""

    dir: Path
    bank_path: Path  # dir/cache/bank-<key>.json, the bank both builds carry
    reasons: list[str] = field(default_factory=list)  # ensure_fmus on the fresh folder
    native_reasons: list[str] = field(default_factory=list)  # ensure_native on its native/

    @property
    def pythonfmu(self) -> dict[str, Path]:
        return {m: self.dir / f"{m}.fmu" for m in ("GaitController", "HexapodPlant")}

    @property
    def native(self) -> dict[str, Path]:
        return {m: self.dir / "native" / f"{m}.fmu" for m in ("GaitController", "HexapodPlant", "HexapodWalk")}


@pytest.fixture(scope="session")
def default_build(tmp_path_factory) -> DefaultBuild:
    from fmu_src.native_build import ensure_native
    from scenarios.runner import default_bank, ensure_fmus

    d = tmp_path_factory.mktemp("default_build")
    shutil.copytree(adaptive_bank_cache(tmp_path_factory), d / "cache")
    reasons = ensure_fmus(d, progress=False)
    bank = Path(default_bank(d, progress=False).path)
    built = DefaultBuild(d, bank, reasons, ensure_native(d / "native", bank))
    before = _tree_state(d)
    yield built
    _assert_unchanged(before, d)


@pytest.fixture(scope="session")
def default_native(default_build) -> dict[str, Path]:
    """The native FMUs of the default bank, and that bank (``"bank"``)."""
    return {**default_build.native, "bank": default_build.bank_path}


@pytest.fixture(scope="session")
def copy_default_build(default_build, tmp_path_factory):
    """``copy(name, native=True)``: a fresh copy of the default build folder (without native/
    if ``native`` is false), for tests that write into it."""

    def copy(name: str, native: bool = True) -> Path:
        d = tmp_path_factory.mktemp(name)
        ignore = None if native else (lambda folder, names: ["native"] if Path(folder) == default_build.dir else [])
        shutil.copytree(default_build.dir, d, dirs_exist_ok=True, ignore=ignore)
        return d

    return copy


@pytest.fixture(params=("pythonfmu", "native"))
def each_build(request, fmus, native):
    """(name, {"GaitController": path, "HexapodPlant": path, ...}): a test using it runs on the
    pythonfmu and on the native build of the test bank."""
    return request.param, {"pythonfmu": fmus, "native": native}[request.param]


@pytest.fixture(scope="session")
def library_run():
    """``library_run(build_dir, name)``: the library scenario ``name`` run through the FMU pair in
    ``build_dir`` (FmuCoSimulation with the scenario's algorithm, gait period, step size, learning
    and seed), once per session: several modules compare the same run of the same build (the FMUs
    are deterministic: tests/test_scenario_run.py checks byte-identical logs).  Only for builds
    no test changes (the session's, or a module's own)."""
    from scenarios.runner import FmuCoSimulation, run_scenario
    from scenarios.scenario import library_dir, load_scenario

    runs: dict = {}

    def run(build_dir: Path, name: str):
        key = (str(Path(build_dir).resolve()), name)
        if key not in runs:
            sc = load_scenario(library_dir() / f"{name}.toml")
            runs[key] = run_scenario(sc, FmuCoSimulation(build_dir, sc.algorithm, sc.gait_period, sc.step_size, sc.learning, sc.seed))
        return runs[key]

    return run
