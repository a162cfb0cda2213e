"""The packages are floors: each imports only the floors below it, never one above, and no two modules
import each other.

Read from the source with :mod:`ast` (every ``import`` and ``from ... import``, including those inside
functions, which run later but still tie the modules together), so the test sees lazy imports that
an import-time check would miss.

Top-level floors, lowest first (a package may import its own floor and those below)::

    plant_models < gait_controller < fmu_src < scenarios < benchmarks < hexgait

and inside ``gait_controller``::

    core < policy < training < analysis
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FLOORS = ("plant_models", "gait_controller", "fmu_src", "scenarios", "benchmarks", "hexgait")
GAIT_FLOORS = ("core", "policy", "training", "analysis")


def module_files(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> file, for every module of the floor packages under root."""
    mods = {}
    for top in FLOORS:
        for path in sorted((root / top).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            mods[".".join(parts)] = path
    return mods


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules that module ``name`` (at ``path``) imports anywhere in its body."""
    is_package = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            subs = [f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in known]
            found.update(subs)
            if len(subs) < len(node.names):  # names taken from the module itself
                found.add(module)
    return {m for m in found if m in known and m != name}


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    mods = module_files(root)
    return {name: imports_of(name, path, set(mods)) for name, path in mods.items()}


def _floor(module: str, floors: tuple[str, ...], depth: int) -> int | None:
    part = module.split(".")[depth] if len(module.split(".")) > depth else None
    return floors.index(part) if part in floors else None


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Every import of a higher floor, top level and inside gait_controller."""
    bad = []
    for src, targets in graph.items():
        for dst in sorted(targets):
            if _floor(dst, FLOORS, 0) > _floor(src, FLOORS, 0):
                bad.append(f"{src} imports {dst}: {dst.split('.')[0]} is above {src.split('.')[0]}")
            elif src.startswith("gait_controller.") and dst.startswith("gait_controller."):
                a, b = _floor(src, GAIT_FLOORS, 1), _floor(dst, GAIT_FLOORS, 1)
                if a is not None and b is not None and b > a:
                    bad.append(f"{src} imports {dst}: gait_controller.{GAIT_FLOORS[b]} is above gait_controller.{GAIT_FLOORS[a]}")
    return bad


def package_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Cycles between top-level packages (each as the list of packages around it)."""
    edges: dict[str, set[str]] = {}
    for src, targets in graph.items():
        for dst in targets:
            a, b = src.split(".")[0], dst.split(".")[0]
            if a != b:
                edges.setdefault(a, set()).add(b)
    cycles, done = [], set()

    def walk(node: str, path: list[str]) -> None:
        for nxt in sorted(edges.get(node, ())):
            if nxt in path:
                cycles.append(path[path.index(nxt):] + [nxt])
            elif nxt not in done:
                walk(nxt, path + [nxt])
        done.add(node)

    for start in sorted(edges):
        if start not in done:
            walk(start, [start])
    return cycles


def mutual_imports(graph: dict[str, set[str]], prefix: str = "gait_controller") -> list[tuple[str, str]]:
    """Pairs of modules under prefix that import each other."""
    inside = {m: t for m, t in graph.items() if m == prefix or m.startswith(prefix + ".")}
    return sorted((a, b) for a, targets in inside.items() for b in targets if b in inside and a < b and a in graph[b])


def problems(root: Path = ROOT) -> list[str]:
    graph = import_graph(root)
    return (upward_imports(graph)
            + [f"packages import each other: {' -> '.join(c)}" for c in package_cycles(graph)]
            + [f"{a} and {b} import each other" for a, b in mutual_imports(graph)])


def test_every_floor_package_is_found():
    mods = module_files()
    for top in FLOORS:
        assert top in mods, f"{top}/__init__.py is missing"
    for sub in GAIT_FLOORS:
        assert f"gait_controller.{sub}" in mods
    assert len(mods) > 60


def test_the_parser_sees_lazy_and_relative_imports():
    """Checked on a module of known imports: a relative import at the top and one inside a function."""
    graph = import_graph()
    assert "gait_controller.core.network" in graph["gait_controller.core.learner"]  # from .network import
    assert "gait_controller.policy.optimal" in graph["gait_controller.training.bankbuild_adapt"]  # inside a function
    assert "gait_controller.training.fastpath" in graph["gait_controller.analysis.sweep"]  # from ..training import fastpath


def test_the_checks_catch_a_bad_graph():
    graph = {"gait_controller.core.reward": {"scenarios.runner"}, "scenarios.runner": {"gait_controller.core.reward"},
             "gait_controller.core.rng": {"gait_controller.training.loop"}, "gait_controller.training.loop": {"gait_controller.core.rng"}}
    assert len(upward_imports(graph)) == 2
    assert package_cycles(graph) == [["gait_controller", "scenarios", "gait_controller"]]
    assert mutual_imports(graph) == [("gait_controller.core.rng", "gait_controller.training.loop")]


def test_no_package_imports_a_floor_above_it():
    assert upward_imports(import_graph()) == []


def test_no_cycle_between_top_level_packages():
    assert package_cycles(import_graph()) == []


def test_no_two_gait_controller_modules_import_each_other():
    assert mutual_imports(import_graph()) == []
