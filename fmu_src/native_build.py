"""Building the Python-free native FMUs: ``build/native/GaitController.fmu`` and ``HexapodPlant.fmu``,
and ``HexapodWalk.fmu``, the two coupled inside one FMU (its table: ``fmu_src/native_system.py``).

The native FMUs are FMI 2.0 co-simulation FMUs written in C (the core ``native/``, the FMI glue ``fmu_src/native/``): the same variables,
defaults, timing protocol (DESIGN 5) and refusals as the pythonfmu FMUs of ``fmu_src/``, for hosts
that have no Python (fmusim, the FMU Compliance Checker, OMSimulator, Simulink, Dymola, libcosim).

One variable table per FMU drives everything.  The table is the pythonfmu slave's own
(``CONTROLLER_TABLE`` in ``fmu_src/hexgait_controller_fmu.py``, ``PLANT_TABLE`` in
``fmu_src/hexgait_plant_fmu.py``), read in a child process so that the slave's runtime imports do
not linger here; from it this module writes

- ``modelDescription.xml`` (names, value references in table order, causality, variability,
  initial, start, min/max, descriptions: what pythonfmu writes for the same row), and
- ``<model>_variables.h``, the C view of the same rows (value reference macros and a ``VarInfo``
  array the C code checks ranges and writes messages from).

The FMU then holds::

    modelDescription.xml
    binaries/linux64/<model>.so        compiled here with the system C compiler
    binaries/win64/<model>.dll         cross-compiled with mingw-w64 where x86_64-w64-mingw32-gcc is
                                       installed (else left out, and `hexgait build --native` says so)
    sources/                           every C file and header needed to rebuild, flat
    sources/README.md                  what this FMU's sources are and how to rebuild (generated)
    sources/buildDescription.xml       FMI 3.0-style build description (FMI 2.0.4 allows it)
    resources/gait_bank.json           controller only: the same bank JSON the pythonfmu FMU reads
    documentation/rebuild.txt          the exact commands, per platform (:func:`rebuild_recipe`)

The platforms are data (:data:`PLATFORMS`): every model in :data:`MODELS` is compiled for each.
Both binaries come from the same sources with the same modelDescription.xml and GUID.

The bank travels as the very JSON file the pythonfmu controller reads; the C side parses it with a
small purpose-built reader (``fmu_src/native/bank_json.c``), so there is one weights file, not two.

Online learning (``learning = true``) is native too: ``native/rbf_learner.c`` repeats the learner
core of ``gait_controller/core/learner.py`` with CPython's own Mersenne Twister, so a native run that
learns from scratch makes the decisions of ``hexgait train`` for the same seed.  It implements the
learner constants listed in :data:`NATIVE_LEARNER_FIELDS`; every other ``LearnerParams`` field must
keep its default (written into ``sources/learner_defaults.h`` at build time), else learning is
refused at initialisation with the field named.  The network is capped at
``LEARNER_MAX_RULES`` = 1024 rules (a doStep that would need more is refused).

Rebuilding: ``documentation/rebuild.txt`` in each FMU holds the commands per platform
(:func:`rebuild_recipe`, the one place they are written; docs/fmus.md shows the same text, and
``python -m fmu_src.native_build --rebuild-recipes`` prints it).  No library is linked: on
glibc both models find libm at run time (``native/fmu_libm.h``; the plant calls cos and sin for
its world pose while turning), so that ``fmpy compile`` (which links nothing) gives a binary that
loads.

Floating point: the C code repeats the Python operations in the Python order; ``-ffp-contract=off``
forbids fused multiply-adds and no ``-ffast-math`` keeps IEEE semantics.  + - * / and sqrt are
correctly rounded everywhere, so the plant and the network inference equal the Python models bit
for bit on any IEEE platform.  The reward (exp, pow), the learner's Gaussian draws (log, cos,
sin) and the plant's pose while turning (cos, sin) call the C maths library, as CPython does: they equal the Python of the same machine (same
libm), which the tests verify on x86-64 Linux with glibc.  The win64 DLLs carry mingw-w64's own
maths functions, which differ from glibc's in the last bit for about 0.1 % of arguments (docs/fmus.md,
"Maths libraries").  On 32-bit x86 add ``-msse2 -mfpmath=sse`` (x87 registers keep excess
precision otherwise).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

ROOT = Path(__file__).resolve().parent.parent
NATIVE_DIR = ROOT / "native"  # the C core (shared with the fast path)
GLUE_DIR = ROOT / "fmu_src" / "native"  # the FMI glue: fmu_common, the models behind FMI, bank_json, fmi2/, host/


def native_file(rel: str) -> Path:
    """Where a file an FMU carries lives: the FMI glue (fmu_src/native/) or the core (native/)."""
    glue = GLUE_DIR / rel
    return glue if glue.is_file() else NATIVE_DIR / rel


BANK_RESOURCE = "gait_bank.json"
GENERATION_TOOL = "hexgait nativebuild"

# The compiler flags that matter for bit-for-bit equality with the Python models:
# -ffp-contract=off (no fused multiply-add), -fno-fast-math (IEEE semantics, no reassociation).
TWIN_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-I.")


@dataclass(frozen=True)
class Platform:
    """One binaries/ folder of the native FMUs and how to compile for it."""

    name: str  # FMI 2.0 platform folder under binaries/
    suffix: str  # shared library suffix
    cc: str  # default compiler
    cc_env: str  # environment variable that names another compiler
    flags: tuple[str, ...]  # the whole compiler command line but -o and the sources
    required: bool  # a missing compiler is an error (else the platform is left out, with a note)
    install_hint: str
    label: str  # for the rebuild recipe


LINUX64 = Platform(
    "linux64", ".so", "cc", "CC",
    ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-I."),
    True, "install a C compiler (gcc or clang) or set CC",
    "x86-64 Linux (on another platform with a C99 compiler the same command works: use its binaries/ folder and suffix)",
)
# mingw-w64: -static-libgcc so that the DLL needs only Windows system DLLs (KERNEL32, msvcrt);
# --no-insert-timestamp keeps the build deterministic.  The maths functions come from mingw-w64's
# own libmingwex and are linked into the DLL (see docs/fmus.md on maths libraries).
WIN64 = Platform(
    "win64", ".dll", "x86_64-w64-mingw32-gcc", "CC_WIN64",
    ("-std=c99", "-O2", "-shared", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-I.", "-static-libgcc",
     "-Wl,--no-insert-timestamp"),
    False, "apt-get install gcc-mingw-w64-x86-64, or set CC_WIN64",
    "64-bit Windows, cross-compiled with mingw-w64 (Debian/Ubuntu: apt-get install gcc-mingw-w64-x86-64) or with MinGW-w64 gcc on Windows",
)
PLATFORMS = (LINUX64, WIN64)
PLATFORM = LINUX64.name  # the platform this machine runs (tests and hosts load binaries/linux64)
CFLAGS = LINUX64.flags  # kept for callers of the single-platform API
COMMON_FILES = (
    "fmu_common.c", "fmu_common.h",
    "fmi2/fmi2Functions.h", "fmi2/fmi2FunctionTypes.h", "fmi2/fmi2TypesPlatform.h", "fmi2/README.md",
)
class NativeBuildError(RuntimeError):
    """The native FMUs could not be built; the message says which step failed and why."""


@dataclass(frozen=True)
class NativeModel:
    """What goes into one native FMU."""

    model: str  # model identifier, FMU file stem
    slave_script: str  # the pythonfmu slave in fmu_src/ whose table this FMU shares
    slave_module: str
    table_name: str
    runtime_package: str  # the slave's runtime package (staged so its table can be imported)
    sources: tuple[str, ...]  # C files compiled (relative to native/ or fmu_src/native/)
    headers: tuple[str, ...]
    needs_bank: bool
    description: str
    needs_libm: bool = True  # calls exp, pow, log, ... (native/fmu_libm.h); False: the C library suffices
    parts: tuple["NativeModel", ...] = ()  # the system FMU: the models it holds (their tables make its own)


CONTROLLER = NativeModel(
    "GaitController",
    "hexgait_controller_fmu.py",
    "hexgait_controller_fmu",
    "CONTROLLER_TABLE",
    "hexgait_gc_runtime",
    # lookahead.c steps the plant's own transition (hexapod_plant.c): one plant code for both FMUs
    ("fmu_common.c", "gait_controller_hooks.c", "gait_controller_fmu.c", "rbf_network.c", "gait_policy.c", "lookahead.c",
     "hexapod_plant.c", "rbf_learner.c", "singular_value.c", "pyrandom.c", "gait_reward.c", "bank_json.c", "fmu_libm.c"),
    ("gait_controller_fmu.h", "rbf_network.h", "gait_policy.h", "lookahead.h", "hexapod_plant.h", "rbf_learner.h", "singular_value.h", "pyrandom.h", "gait_reward.h", "fmu_libm.h"),
    True,
    "Learned gait generator of Dynamic gait pattern generation with reinforcement learning (IFAC 2005): "
    "RBF network bank and online RL, native C build (no Python needed)",
)
PLANT = NativeModel(
    "HexapodPlant",
    "hexgait_plant_fmu.py",
    "hexgait_plant_fmu",
    "PLANT_TABLE",
    "hexgait_plant_runtime",
    # fmu_libm.c: cos and sin of the world pose while turning
    ("fmu_common.c", "hexapod_plant_hooks.c", "hexapod_plant_fmu.c", "hexapod_plant.c", "fmu_libm.c"),
    ("hexapod_plant_fmu.h", "hexapod_plant.h", "fmu_libm.h"),
    False,
    "Static-stability hexapod of Dynamic gait pattern generation with reinforcement learning (IFAC 2005), "
    "one gait step per gait_period, native C build (no Python)",
)
# The closed loop as one FMU (DESIGN 7): the two models' own code (without their *_hooks.c),
# coupled inside it by fmu_src/native/hexapod_walk_fmu.c; its table is derived from theirs
# (fmu_src/native_system.py).
SYSTEM = NativeModel(
    "HexapodWalk",
    "",
    "",
    "",
    "",
    ("fmu_common.c", "hexapod_walk_fmu.c", "gait_controller_fmu.c", "hexapod_plant_fmu.c", "rbf_network.c", "gait_policy.c",
     "lookahead.c", "hexapod_plant.c", "rbf_learner.c", "singular_value.c", "pyrandom.c", "gait_reward.c", "bank_json.c", "fmu_libm.c"),
    ("gait_controller_fmu.h", "hexapod_plant_fmu.h", "rbf_network.h", "gait_policy.h", "lookahead.h", "hexapod_plant.h",
     "rbf_learner.h", "singular_value.h", "pyrandom.h", "gait_reward.h", "fmu_libm.h"),
    True,
    "The hexapod walking under its learned gait generator (IFAC 2005): GaitController and HexapodPlant coupled inside "
    "one native FMU; feed v_d (and leg_ok_1..6), any h = T/n",
    parts=(CONTROLLER, PLANT),
)
MODELS = (CONTROLLER, PLANT, SYSTEM)


# -- the variable tables -------------------------------------------------------------------------

_TABLE_SNIPPET = """
import importlib, json, sys
sys.path.insert(0, sys.argv[1])
mod = importlib.import_module(sys.argv[2])
keys = ("name", "kind", "causality", "start", "description", "meaning", "lo", "hi")
print(json.dumps([{k: getattr(s, k) for k in keys} for s in getattr(mod, sys.argv[3])]))
"""


def system_tables(model: NativeModel):
    """The system FMU's table, derived from its parts' tables and the pair's wiring, and the parts'
    tables by part name (``controller``, ``plant``)."""
    from fmu_src.wiring import CONNECTIONS  # the one wiring table (master, SSP and this FMU)

    from .native_system import PARTS, system_table

    tables = {name: load_table(part) for name, part in zip(PARTS, model.parts)}
    return system_table(tables, CONNECTIONS), tables


def load_table(model: NativeModel) -> list[dict[str, Any]]:
    """The pythonfmu slave's variable table as dicts (name, kind, causality, start, description, meaning, lo, hi).

    The slave script imports its runtime package (which exists only inside the FMU), so the
    package is staged the way the pythonfmu build stages it and the table is read in a child
    process: nothing of the slave stays in this process's ``sys.modules``.
    """
    from fmu_src import packaging

    recipe = {r.model: r for r in packaging.RECIPES}[model.model]
    with tempfile.TemporaryDirectory(prefix="hexgait_table_") as tmp:
        packaging.stage_runtime(recipe, Path(tmp))
        shutil.copy2(ROOT / "fmu_src" / model.slave_script, Path(tmp) / model.slave_script)
        env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
        proc = subprocess.run(
            [sys.executable, "-c", _TABLE_SNIPPET, tmp, model.slave_module, model.table_name],
            capture_output=True,
            text=True,
            env=env,
            cwd=tmp,
        )
    if proc.returncode != 0:
        raise NativeBuildError(f"cannot read {model.table_name} from fmu_src/{model.slave_script}:\n{proc.stderr}")
    return json.loads(proc.stdout)


def variables_markdown(table: list[dict[str, Any]]) -> str:
    """The docs/fmus.md table of one FMU's variables, from the rows of :func:`load_table`.

    Six numbered rows (``leglim_1``..``leglim_6``) become one whose meaning says "leg i"; the
    page holds exactly this text (``tests/test_fmu_interface.py`` compares), so regenerate it
    with ``python -m fmu_src.native_build --readme-tables`` after editing a table.
    """
    out = ["| name | causality | type | start | unit | meaning |", "|---|---|---|---|---|---|"]
    i = 0
    while i < len(table):
        row = table[i]
        name, meaning = f"`{row['name']}`", row["meaning"]
        base, _, num = row["name"].rpartition("_")
        if num == "1" and [r["name"] for r in table[i:i + 6]] == [f"{base}_{k}" for k in range(1, 7)]:
            name = f"`{base}_1`..`{base}_6`"
            meaning = meaning.replace("leg 1 (left-front)", "leg i (1 left-front … 6 right-front)").replace("leg 1", "leg i")
            i += 5
        kind, lo, hi = row["kind"], row.get("lo"), row.get("hi")
        if lo is not None and hi is not None:
            kind += f" [{lo:g}, {hi:g}]"
        elif lo is not None:
            kind += f" >= {lo:g}"
        start = row["start"]
        start = str(start).lower() if isinstance(start, bool) else repr(float(start)) if row["kind"] == "Real" else str(int(start))
        unit = row["description"][len(row["meaning"]) + 2:-1]  # "meaning [unit]"
        out.append(f"| {name} | {row['causality']} | {kind} | {start} | {unit} | {meaning} |")
        i += 1
    return "\n".join(out)


def readme_tables() -> dict[str, str]:
    """{model identifier: docs/fmus.md table} for both FMUs of the pair (HexapodWalk's is derived from them)."""
    return {m.model: variables_markdown(load_table(m)) for m in MODELS if not m.parts}


def _variability(row: dict) -> str:
    # The rules of fmu_support.make_variable: parameters fixed; Booleans, Integers and outputs discrete.
    if row["causality"] == "parameter":
        return "fixed"
    if row["kind"] in ("Boolean", "Integer") or row["causality"] == "output":
        return "discrete"
    return "continuous"


def _start_text(row: dict) -> str:
    v = row["start"]
    if row["kind"] == "Boolean":
        return "true" if v else "false"
    if row["kind"] == "Integer":
        return str(int(v))
    return f"{float(v):.16g}"  # as pythonfmu writes it


def model_description_xml(model: NativeModel, table: list[dict], guid: str) -> str:
    """modelDescription.xml for one native FMU (value reference = table row index, as pythonfmu)."""
    caps = {
        "modelIdentifier": model.model,
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "false",
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    }
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName="{model.model}" guid="{guid}" '
        f'description={quoteattr(model.description)} author="hexgait" version="1.0" '
        f'generationTool="{GENERATION_TOOL}" variableNamingConvention="structured" numberOfEventIndicators="0">',
        "  <CoSimulation " + " ".join(f'{k}="{v}"' for k, v in caps.items()) + ">",
        "    <SourceFiles>",
        *[f'      <File name="{s}"/>' for s in model.sources],
        "    </SourceFiles>",
        "  </CoSimulation>",
        "  <LogCategories>",
        '    <Category name="logStatusError" description="Refused calls and bad values (always logged)"/>',
        '    <Category name="logAll" description="Informational messages (with loggingOn)"/>',
        "  </LogCategories>",
        '  <DefaultExperiment startTime="0.0" stopTime="100.0" stepSize="0.5"/>',
        "  <ModelVariables>",
    ]
    outputs = []
    for vr, row in enumerate(table):
        attrs = f'name="{row["name"]}" valueReference="{vr}" description={quoteattr(row["description"])} causality="{row["causality"]}"'
        attrs += f' variability="{_variability(row)}"'
        if row["causality"] == "output":
            attrs += ' initial="exact"'
            outputs.append(vr + 1)
        typ = f'start="{_start_text(row)}"'
        if row["kind"] == "Real":
            if row.get("lo") is not None:
                typ += f' min="{row["lo"]:.16g}"'
            if row.get("hi") is not None:
                typ += f' max="{row["hi"]:.16g}"'
        lines += [f"    <!-- {vr + 1} -->", f"    <ScalarVariable {attrs}>", f'      <{row["kind"]} {typ}/>', "    </ScalarVariable>"]
    lines += ["  </ModelVariables>", "  <ModelStructure>"]
    if outputs:
        lines.append("    <Outputs>")
        # Outputs change only inside doStep, never when an input is set: no direct feedthrough.
        lines += [f'      <Unknown index="{i}" dependencies=""/>' for i in outputs]
        lines.append("    </Outputs>")
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_double(v: float | None) -> str:
    return "0.0" if v is None else repr(float(v))


def variables_header(model: NativeModel, table: list[dict], guid: str) -> str:
    """``<model>_variables.h``: the C view of the variable table (generated, do not edit)."""
    kinds = {"Real": "VT_REAL", "Integer": "VT_INTEGER", "Boolean": "VT_BOOLEAN"}
    causes = {"parameter": "CAUS_PARAMETER", "input": "CAUS_INPUT", "output": "CAUS_OUTPUT"}
    guard = f"HEXGAIT_{model.model.upper()}_VARIABLES_H"
    out = [
        f"/* {model.model}: the variable table, generated by fmu_src/native_build.py from",
        (f" * {' and '.join(p.table_name for p in model.parts)} (fmu_src/native_system.py).  Do not edit: rebuild instead. */"
         if model.parts else f" * {model.table_name} in fmu_src/{model.slave_script}.  Do not edit: rebuild instead. */"),
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        '#include "fmu_common.h"',
        "",
        f'#define MODEL_IDENTIFIER_STR "{model.model}"',
        f'#define MODEL_GUID "{guid}"',
        f"#define NUM_VARIABLES {len(table)}",
        "",
    ]
    out += [f"#define VR_{row['name']} {vr}" for vr, row in enumerate(table)]
    out += ["", "static const VarInfo VARIABLES[NUM_VARIABLES] = {"]
    for row in table:
        start = float(row["start"]) if row["kind"] == "Real" else float(int(row["start"]))
        lo, hi = row.get("lo"), row.get("hi")
        out.append(
            f"    {{{_c_string(row['name'])}, {kinds[row['kind']]}, {causes[row['causality']]}, {repr(start)}, "
            f"{_c_string(row['description'])}, {_c_string(row['meaning'])}, {int(lo is not None)}, {int(hi is not None)}, {_c_double(lo)}, {_c_double(hi)}}},"
        )
    out += ["};", "", f"#if NUM_VARIABLES > FMU_MAX_VARS", "#error raise FMU_MAX_VARS in fmu_common.h", "#endif", "", "#endif", ""]
    return "\n".join(out)


# LearnerParams fields native/rbf_learner.c implements with any value; every other field must keep
# its default (native online learning is refused otherwise, with the field named).
NATIVE_LEARNER_FIELDS = frozenset(
    {"mode", "activation_floor", "new_rule_below", "centre_noise_sd", "weight_noise_sd", "gamma_factor", "weight_clip",
     "initial_rules", "noise_on_inactive_rules"}
)


def learner_defaults_header() -> str:
    """``learner_defaults.h``: the LearnerParams fields the C learner does not implement, each with
    the default it requires, taken from gait_controller.core.learner.LearnerParams at build time."""
    from dataclasses import MISSING, fields

    from gait_controller.core.learner import LearnerParams

    rows = []
    for f in fields(LearnerParams):
        if f.name in NATIVE_LEARNER_FIELDS or f.default is MISSING:
            continue
        v = f.default
        if isinstance(v, bool):
            rows.append(f'    {{{_c_string(f.name)}, \'b\', {1.0 if v else 0.0}, "{str(v).lower()}"}},')
        elif isinstance(v, (int, float)):
            rows.append(f"    {{{_c_string(f.name)}, 'n', {float(v)!r}, {_c_string(repr(v))}}},")
        else:
            rows.append(f"    {{{_c_string(f.name)}, 's', 0.0, {_c_string(str(v))}}},")
    return "\n".join(
        [
            "/* Generated by fmu_src/native_build.py from gait_controller.core.learner.LearnerParams: the fields",
            " * the native learner does not implement, with the default each must keep.  Do not edit. */",
            "#ifndef HEXGAIT_LEARNER_DEFAULTS_H",
            "#define HEXGAIT_LEARNER_DEFAULTS_H",
            "",
            "typedef struct {",
            "    const char *key;",
            "    char kind; /* 's' string, 'b' boolean, 'n' number */",
            "    double number;",
            "    const char *text;",
            "} LearnerDefault;",
            "",
            "static const LearnerDefault LEARNER_DEFAULTS[] = {",
            *rows,
            '    {"", \'s\', 0.0, ""} /* keeps the array non-empty */',
            "};",
            "",
            "#endif",
            "",
        ]
    )


def build_description_xml(model: NativeModel) -> str:
    """sources/buildDescription.xml (the FMI 3.0 schema, which FMI 2.0.4 adopts for sources/).

    No library to link on Linux or Windows: on glibc the controller finds libm at run time
    (native/fmu_libm.h); ``<Library name="m">`` is for platforms whose libm is apart from a
    C library that is not glibc.
    """
    files = "\n".join(f'      <SourceFile name="{s}"/>' for s in model.sources)
    twin = " ".join(f for f in TWIN_FLAGS if f not in ("-I.", "-Wall"))
    library = (
        '    <Library name="m" description="the C maths library: part of the C library on Windows and macOS, found at run time '
        'on glibc (fmu_libm.h); link it elsewhere if it is separate"/>\n'
        if model.needs_libm else ""
    )
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<fmiBuildDescription fmiVersion="3.0">\n'
        f'  <BuildConfiguration modelIdentifier="{model.model}" description="shared library for any platform with a C99 compiler">\n'
        f'    <SourceFileSet language="C99" compilerOptions="{twin}">\n'
        f"{files}\n"
        '      <IncludeDirectory name="."/>\n'
        "    </SourceFileSet>\n"
        f"{library}"
        "  </BuildConfiguration>\n"
        "</fmiBuildDescription>\n"
    )


def compile_command(model: NativeModel, output: str, cc: str | None = None, platform: Platform = LINUX64) -> list[str]:
    """The compiler command, run inside ``sources/`` (the same one documentation/rebuild.txt shows)."""
    return [cc or platform.cc, *platform.flags, "-o", output, *model.sources]


def _wrap(words: list[str], width: int = 100) -> str:
    """A shell command over several lines (backslash continuations, four spaces of indent)."""
    lines, line = [], "    " + words[0]
    for w in words[1:]:
        if len(line) + 1 + len(w) > width - 2:
            lines.append(line + " \\")
            line = "      " + w
        else:
            line += " " + w
    return "\n".join(lines + [line])


def rebuild_recipe(model: NativeModel) -> str:
    """documentation/rebuild.txt: the commands that rebuild ``model``'s binaries from sources/.

    The one place the recipe is written: docs/fmus.md shows exactly this text (checked by
    tests/test_native_rebuild.py; ``python -m fmu_src.native_build --rebuild-recipes`` prints it).
    Commands are the lines indented by four spaces (POSIX shell, run inside sources/).
    """
    out = [
        f"Rebuilding {model.model}'s binaries from sources/: unzip the FMU, run the commands of your",
        "platform inside sources/, then zip the folder again.",
        "",
    ]
    for plat in PLATFORMS:
        lib = f"{model.model}{plat.suffix}"
        out += [
            *textwrap.wrap(f"{plat.name}: {plat.label}", 96, break_on_hyphens=False),
            "",
            _wrap(compile_command(model, lib, platform=plat)),
            f"    mkdir -p ../binaries/{plat.name} && mv {lib} ../binaries/{plat.name}/",
            "",
        ]
    out += [
        "Keep -ffp-contract=off and leave out -ffast-math: the C code repeats the Python operations in",
        "the same order, and these flags keep the results equal to the Python models bit for bit.",
    ]
    out += [
        "No library needs linking: on glibc the model looks exp, pow, log, cos, sin and sqrt up in",
        "libm.so.6 at fmi2Instantiate (fmu_libm.h; glibc older than 2.34 needs -ldl for that), so",
        "`fmpy compile`, which links nothing, builds a binary that loads too.",
    ] if model.needs_libm else ["This model needs only the C library, so `fmpy compile` builds a binary that loads too."]
    return "\n".join(out) + "\n"


# What each file a native FMU may carry is (sources/README.md); a file not listed here is named
# with a pointer to its own opening comment.
SOURCE_ROLES = {
    "fmu_common.c": "FMI 2.0 co-simulation plumbing shared by the models: the clock, refusals, state get/set/serialize",
    "fmu_common.h": "the interface between fmu_common.c and a model",
    "gait_controller_fmu.c": "the GaitController model behind FMI: bank, policy, reward (Eq. 13), online learning",
    "hexapod_plant_fmu.c": "the HexapodPlant model behind FMI",
    "gait_controller_fmu.h": "the GaitController model's calls and state (for its hooks and for HexapodWalk)",
    "hexapod_plant_fmu.h": "the HexapodPlant model's calls and state (for its hooks and for HexapodWalk)",
    "gait_controller_hooks.c": "GaitController.fmu's hooks of fmu_common.h: the model as it is",
    "hexapod_plant_hooks.c": "HexapodPlant.fmu's hooks of fmu_common.h: the model as it is",
    "hexapod_walk_fmu.c": "HexapodWalk: both models' code and states in one FMU, coupled inside as the pair is coupled outside",
    "HexapodWalk_coupling.h": "generated: HexapodWalk's routes into its parts and the wiring between them (the parts' value references)",
    "GaitController_variables.h": "generated: GaitController's variable table (value references, types, ranges, descriptions) as C",
    "HexapodPlant_variables.h": "generated: HexapodPlant's variable table (value references, types, ranges, descriptions) as C",
    "hexapod_plant.c": "the plant's gait step (paper section 2, Eq. 2-6): hex_transition",
    "hexapod_plant.h": "its interface",
    "rbf_network.c": "RBF network inference (Eq. 10)",
    "rbf_network.h": "the network and bank types",
    "gait_policy.c": "which network decides per step: the nearest, adaptive and lookahead policies",
    "gait_policy.h": "its interface",
    "lookahead.c": "the look-ahead search of the lookahead policy (its model is hex_transition)",
    "lookahead.h": "its interface",
    "rbf_learner.c": "online reinforcement learning (Eq. 11-12)",
    "rbf_learner.h": "its interface",
    "singular_value.c": "the largest singular value of the weights (the learning rate of Eq. 12): cyclic Jacobi, several networks at once",
    "singular_value.h": "its interface",
    "pyrandom.c": "CPython's random.Random: the Mersenne Twister, random(), uniform(), gauss()",
    "pyrandom.h": "its interface",
    "gait_reward.c": "the reinforcement signal of Eq. 13",
    "gait_reward.h": "its interface",
    "bank_json.c": "reads resources/gait_bank.json and checks it",
    "fmu_libm.c": "exp, pow, log, cos, sin, sqrt: looked up in libm.so.6 at run time on glibc (no -lm needed), plain calls elsewhere",
    "fmu_libm.h": "its interface",
    "learner_defaults.h": "generated: the learner settings the C learner does not implement, with the default each must keep",
    "buildDescription.xml": "FMI 3.0 build description (source files, include directory, definitions) for tools that build from sources",
    "fmi2/fmi2Functions.h": "",
    "fmi2/fmi2FunctionTypes.h": "",
    "fmi2/fmi2TypesPlatform.h": "",
    "fmi2/README.md": "where the headers come from and their licence",
}


def sources_readme(model: NativeModel, carried: list[str]) -> str:
    """sources/README.md of one FMU: the files it carries (``carried``, relative to sources/) and
    how to rebuild it (the text of :func:`rebuild_recipe`)."""
    roles = dict(SOURCE_ROLES)
    roles[f"{model.model}_variables.h"] = "generated: the variable table (value references, types, ranges, descriptions) as C"
    lines = [
        f"# {model.model}: sources",
        "",
        f"The C sources of this FMU's binaries (hexgait, native build): everything needed to compile",
        f"{model.model} for another platform, flat in this folder."
        + (f" The library reads resources/{BANK_RESOURCE} (the trained networks) at fmi2Instantiate." if model.needs_bank else ""),
        "",
        "| file | what |",
        "|---|---|",
    ]
    for rel in sorted(carried):
        if rel == "README.md":
            continue
        role = roles.get(rel)
        if role is None:
            role = "see the comment at its top"
        elif role == "":
            role = "the FMI 2.0.1 standard header (2-clause BSD, see fmi2/README.md)"
        lines.append(f"| `{rel}` | {role} |")
    lines += ["", "## Rebuilding (documentation/rebuild.txt)", "", "```text", rebuild_recipe(model).rstrip("\n"), "```", ""]
    return "\n".join(lines)


def _guid(model: NativeModel, table: list[dict], bank_bytes: bytes | None) -> str:
    """Deterministic: the same sources, table and bank give the same GUID (and the same FMU)."""
    h = hashlib.sha256()
    h.update(model.model.encode())
    h.update(json.dumps(table, sort_keys=True).encode())
    for rel in sorted(set(model.sources + model.headers + COMMON_FILES)):
        h.update(rel.encode())
        h.update(native_file(rel).read_bytes())
    if bank_bytes is not None:
        h.update(bank_bytes)
        h.update(learner_defaults_header().encode())
    return "{" + str(uuid.UUID(h.hexdigest()[:32])) + "}"


def _zip_dir(src: Path, dest: Path) -> None:
    """Deterministic zip: sorted entries, fixed timestamps."""
    tmp = dest.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in src.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(path.relative_to(src).as_posix(), date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, path.read_bytes())
    os.replace(tmp, dest)


def platform_plan(cc: str | None = None) -> tuple[list[tuple[Platform, str]], list[str]]:
    """The platforms to compile for, each with its compiler, and a note per platform left out.

    ``cc`` (or $CC) is the linux64 compiler; $CC_WIN64 names another cross compiler.  A required
    platform whose compiler is missing is an error; an optional one is left out with a note.
    """
    plan, notes = [], []
    for plat in PLATFORMS:
        compiler = (cc if plat is LINUX64 else None) or os.environ.get(plat.cc_env) or plat.cc
        if shutil.which(compiler) is None:
            if plat.required:
                raise NativeBuildError(f"no C compiler: {compiler!r} not found on PATH (set {plat.cc_env} to your compiler)")
            notes.append(f"{plat.name} left out: {compiler!r} not found ({plat.install_hint})")
            continue
        plan.append((plat, compiler))
    return plan, notes


def fmu_platforms(fmu: str | Path) -> list[str]:
    """The binaries/ platforms a (native) FMU carries, in :data:`PLATFORMS` order."""
    with zipfile.ZipFile(fmu) as z:
        have = {n.split("/")[1] for n in z.namelist() if n.startswith("binaries/") and n.count("/") >= 2}
    return [p.name for p in PLATFORMS if p.name in have] + sorted(have - {p.name for p in PLATFORMS})


def build_native_fmu(model: NativeModel, out_dir: str | Path, bank_path: str | Path | None = None, cc: str | None = None) -> Path:
    """Build one native FMU into ``out_dir`` and return its path (binaries for every platform of
    :func:`platform_plan`)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    plan, _notes = platform_plan(cc)
    missing = [rel for rel in model.sources + model.headers + COMMON_FILES if not native_file(rel).is_file()]
    if missing:
        raise NativeBuildError(f"the C sources are not where hexgait expects them ({NATIVE_DIR}, {GLUE_DIR}): missing {', '.join(missing)}; "
                               "build from a source checkout of hexgait")
    bank_bytes = None
    if model.needs_bank:
        if bank_path is None:
            raise NativeBuildError(f"{model.model}.fmu needs a bank of trained networks (bank_path)")
        bank_bytes = Path(bank_path).read_bytes()
    generated: dict[str, str] = {}  # sources/ headers made from tables
    if model.parts:
        from .native_system import PARTS, coupling_header

        system, part_tables = system_tables(model)
        table = system.rows
        generated[f"{model.model}_coupling.h"] = coupling_header(system, part_tables)
        for name, part in zip(PARTS, model.parts):
            generated[f"{part.model}_variables.h"] = variables_header(part, part_tables[name], _guid(part, part_tables[name], None))
    else:
        table = load_table(model)
    guid = _guid(model, [table, generated], bank_bytes)
    with tempfile.TemporaryDirectory(prefix=f"hexgait_native_{model.model}_") as tmp:
        root = Path(tmp) / "fmu"
        src = root / "sources"
        (src / "fmi2").mkdir(parents=True)
        for rel in model.sources + model.headers + COMMON_FILES:
            shutil.copy2(native_file(rel), src / rel)
        (src / f"{model.model}_variables.h").write_text(variables_header(model, table, guid), encoding="utf-8")
        for name, text in generated.items():
            (src / name).write_text(text, encoding="utf-8")
        if model.needs_bank:
            (src / "learner_defaults.h").write_text(learner_defaults_header(), encoding="utf-8")
        (src / "buildDescription.xml").write_text(build_description_xml(model), encoding="utf-8")
        carried = sorted(p.relative_to(src).as_posix() for p in src.rglob("*") if p.is_file())
        (src / "README.md").write_text(sources_readme(model, carried), encoding="utf-8")
        (root / "modelDescription.xml").write_text(model_description_xml(model, table, guid), encoding="utf-8")
        doc = root / "documentation"
        doc.mkdir()
        (doc / "rebuild.txt").write_text(rebuild_recipe(model), encoding="utf-8")
        for plat, compiler in plan:
            lib = f"{model.model}{plat.suffix}"
            cmd = compile_command(model, lib, compiler, plat)
            proc = subprocess.run(cmd, cwd=src, capture_output=True, text=True)
            if proc.returncode != 0:
                raise NativeBuildError(f"compiling {model.model} for {plat.name} failed:\n$ {' '.join(cmd)}\n{proc.stdout}{proc.stderr}")
            binaries = root / "binaries" / plat.name
            binaries.mkdir(parents=True)
            shutil.move(str(src / lib), binaries / lib)
        if model.needs_bank:
            (root / "resources").mkdir()
            (root / "resources" / BANK_RESOURCE).write_bytes(bank_bytes)
        dest = out_dir / f"{model.model}.fmu"
        _zip_dir(root, dest)
    return dest


def build_native(out_dir: str | Path, bank_path: str | Path, cc: str | None = None) -> dict[str, Path]:
    """Every native FMU into ``out_dir``: ``{"GaitController": path, "HexapodPlant": path}``."""
    return {m.model: build_native_fmu(m, out_dir, bank_path if m.needs_bank else None, cc) for m in MODELS}


def platforms_line(cc: str | None = None) -> str:
    """One line for `hexgait build --native`: the platforms built, and any left out and why."""
    plan, notes = platform_plan(cc)
    return "native platforms: " + ", ".join(p.name for p, _ in plan) + "".join(f" ({n})" for n in notes)


# -- the C pair host and the benchmark -------------------------------------------------------------


def build_pair_host(dest: str | Path, cc: str | None = None, platform: Platform = LINUX64) -> Path:
    """Compile ``fmu_src/native/host/pair_host.c``: a plain C master for the two FMUs (no Python); for
    ``WIN64`` an .exe (cross-compiled with mingw-w64) that loads binaries/win64/<Model>.dll."""
    dest = Path(dest)
    cc = cc or os.environ.get(platform.cc_env) or platform.cc
    libs = ["-ldl"] if platform is LINUX64 else ["-static-libgcc"]
    cmd = [cc, "-std=c99", "-O2", f"-I{GLUE_DIR}", "-o", str(dest), str(GLUE_DIR / "host" / "pair_host.c"), *libs]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError:
        raise NativeBuildError(f"compiling the pair host failed: {cc!r} not found ({platform.install_hint})") from None
    if proc.returncode != 0:
        raise NativeBuildError(f"compiling the pair host failed:\n$ {' '.join(cmd)}\n{proc.stderr}")
    return dest


# -- keeping build/native up to date (for `hexgait run --native`) -----------------------------------


def native_fmus_stale(native_dir: str | Path, bank_path: str | Path | None = None) -> list[str]:
    """Why the native FMUs in ``native_dir`` need building (empty: up to date).

    Stale when missing, or older than a C source or header, the slave script whose variable table
    they share, ``fmu_support.py``, this module, or the bank they carry.
    """
    native_dir = Path(native_dir)
    reasons = []
    for m in MODELS:
        fmu = native_dir / f"{m.model}.fmu"
        if not fmu.is_file():
            reasons.append(f"{fmu} is missing")
            continue
        sources = [native_file(rel) for rel in m.sources + m.headers + COMMON_FILES]
        sources += [ROOT / "fmu_src" / p.slave_script for p in (m.parts or (m,))]
        sources += [ROOT / "fmu_src" / "fmu_support.py", Path(__file__)]
        if m.parts:
            sources += [Path(__file__).with_name("native_system.py"), ROOT / "fmu_src" / "wiring.py"]
        if m.needs_bank and bank_path is not None:
            sources.append(Path(bank_path))
        newer = [p.name for p in sources if p.stat().st_mtime > fmu.stat().st_mtime]
        if newer:
            reasons.append(f"{fmu.name} is older than {', '.join(newer)}")
            continue
        try:
            wanted = [p.name for p, _ in platform_plan()[0]]
        except NativeBuildError:
            wanted = []
        lacking = [name for name in wanted if name not in fmu_platforms(fmu)]
        if lacking:
            reasons.append(f"{fmu.name} lacks binaries/{', binaries/'.join(lacking)} (a compiler for it is installed now)")
    return reasons


def ensure_native(native_dir: str | Path, bank_path: str | Path) -> list[str]:
    """Build the native FMUs into ``native_dir`` if missing or stale; returns the reasons (empty: none)."""
    reasons = native_fmus_stale(native_dir, bank_path)
    if reasons:
        build_native(native_dir, bank_path)
    return reasons


def readme_rebuild_block() -> str:
    """The rebuild recipes of docs/fmus.md: each model's documentation/rebuild.txt in a fenced block."""
    parts = []
    for m in MODELS:
        parts += [f"`{m.model}.fmu` (`documentation/rebuild.txt`):", "", "```text", rebuild_recipe(m).rstrip("\n"), "```", ""]
    return "\n".join(parts)


if __name__ == "__main__":  # python -m fmu_src.native_build --readme-tables | --rebuild-recipes
    if sys.argv[1:] == ["--readme-tables"]:
        for model, text in readme_tables().items():
            print(f"## {model}.fmu variables\n\n{text}\n")
    elif sys.argv[1:] == ["--rebuild-recipes"]:
        print(readme_rebuild_block(), end="")
    else:
        sys.exit("usage: python -m fmu_src.native_build --readme-tables | --rebuild-recipes")
