"""Packing the two FMUs with pythonfmu (runs in the build process, never inside an FMU).

Each FMU gets its slave script, a runtime package with a name no other FMU uses, holding verbatim
copies of the model modules it needs plus :mod:`fmu_support`, and (controller only) the bank of
trained networks as the JSON resource ``gait_bank.json``:

=====================  ==========================  ==============================================
FMU                    script (module name)         runtime package
=====================  ==========================  ==============================================
GaitController.fmu     hexgait_controller_fmu       hexgait_gc_runtime: core/ (rng, network,
                                                    reward, metrics, learner, bank), policy/ (lookahead,
                                                    gait_policy), as in gait_controller/, hexapod
                                                    (plant_models/: the look-ahead's model of the
                                                    plant)
HexapodPlant.fmu       hexgait_plant_fmu            hexgait_plant_runtime: hexapod (plant_models/)
=====================  ==========================  ==============================================

The copies keep their relative imports, so the FMUs never import an installed hexgait, and two
FMUs (or two builds of one) load side by side in one process.  pythonfmu's builder imports the
slave script to write the model description; it runs in a child process so that those imports do
not linger in the caller's ``sys.modules`` (where they would shadow the FMU's own copy when the
caller later loads the FMU in-process).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


class PackagingError(RuntimeError):
    """pythonfmu failed to build an FMU; the message carries its output."""


@dataclass(frozen=True)
class FmuRecipe:
    model: str  # model identifier and FMU file stem
    script: str  # file in fmu_src/
    package: str  # runtime package name, unique across FMUs
    modules: tuple[str, ...]  # source files copied into the runtime package, relative to ROOT
    needs_bank: bool


CONTROLLER = FmuRecipe(
    "GaitController",
    "hexgait_controller_fmu.py",
    "hexgait_gc_runtime",
    tuple(f"gait_controller/core/{m}.py" for m in ("rng", "network", "reward", "metrics", "learner", "bank"))
    + tuple(f"gait_controller/policy/{m}.py" for m in ("lookahead", "gait_policy"))
    + ("plant_models/hexapod.py",),
    True,
)
PLANT = FmuRecipe("HexapodPlant", "hexgait_plant_fmu.py", "hexgait_plant_runtime", ("plant_models/hexapod.py",), False)
RECIPES = (CONTROLLER, PLANT)
BANK_RESOURCE = "gait_bank.json"

# Declared because tests/test_fmu_state.py and tests/test_fmu_timing.py prove them.
MODEL_OPTIONS = {
    "canHandleVariableCommunicationStepSize": False,
    "canGetAndSetFMUstate": True,
    "canSerializeFMUstate": True,
}

_BUILD_SNIPPET = """
import json, sys
from pythonfmu import FmuBuilder
a = json.loads(sys.argv[1])
print(FmuBuilder.build_FMU(a["script"], dest=a["dest"], project_files=a["files"], **a["options"]))
"""


def stage_runtime(recipe: FmuRecipe, stage: Path) -> Path:
    """Write the runtime package of one FMU into ``stage`` and return its directory."""
    pkg = stage / recipe.package
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text(
        f'"""Runtime of {recipe.model}.fmu, copied by hexgait build from '
        f'{", ".join(recipe.modules)} and fmu_src/fmu_support.py.  Standard library only."""\n',
        encoding="utf-8",
    )
    for rel in recipe.modules + ("fmu_src/fmu_support.py",):
        # gait_controller/core/bank.py -> <package>/core/bank.py: the subpackages keep their names, so
        # the copies' relative imports (policy's ``from ..core.network``) resolve inside the runtime.
        dest = pkg.joinpath(*Path(rel).parts[1:])
        for folder in reversed(dest.relative_to(pkg).parents[:-1]):
            init = pkg / folder / "__init__.py"
            if not init.exists():
                init.parent.mkdir(exist_ok=True)
                init.write_text(f'"""{folder.as_posix()} of the {recipe.model}.fmu runtime (copied by hexgait build)."""\n',
                                encoding="utf-8")
        shutil.copy2(ROOT / rel, dest)
    return pkg


def build_fmu(recipe: FmuRecipe, out_dir: Path, bank_path: Path | None = None) -> Path:
    """Build one FMU into out_dir; returns the .fmu path."""
    out_dir = Path(out_dir).resolve()  # pythonfmu runs in a temporary working directory
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"hexgait_{recipe.model}_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        script = stage / recipe.script
        shutil.copy2(HERE / recipe.script, script)
        files = [str(stage_runtime(recipe, stage))]
        if recipe.needs_bank:
            if bank_path is None:
                raise PackagingError(f"{recipe.model}.fmu needs a bank of trained networks")
            shutil.copy2(bank_path, stage / BANK_RESOURCE)
            files.append(str(stage / BANK_RESOURCE))
        dest = out_dir / f"{recipe.model}.fmu"
        args = {"script": str(script), "dest": str(dest), "files": files, "options": MODEL_OPTIONS}
        env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
        proc = subprocess.run(
            [sys.executable, "-c", _BUILD_SNIPPET, json.dumps(args)], cwd=tmp, env=env, capture_output=True, text=True
        )
        if proc.returncode != 0 or not dest.is_file():
            raise PackagingError(f"pythonfmu could not build {dest.name}:\n{proc.stdout}{proc.stderr}")
    return dest


def build_fmus(out_dir: str | Path, bank_path: str | Path) -> dict[str, Path]:
    """Both FMUs into out_dir: {"GaitController": path, "HexapodPlant": path}."""
    bank_path = Path(bank_path)
    return {r.model: build_fmu(r, Path(out_dir), bank_path if r.needs_bank else None) for r in RECIPES}
