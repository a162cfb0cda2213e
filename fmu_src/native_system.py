"""The variable table of ``HexapodWalk.fmu``, derived from the two FMUs' tables and their wiring.

``HexapodWalk.fmu`` is one native FMU holding the controller and the plant, coupled inside it as
the pair is coupled outside (``fmu_src.wiring.CONNECTIONS``, DESIGN 4 and 5).  Its variables are
not written down anywhere a second time; they follow from the pair:

- **inputs**: every input of either part that the wiring leaves free (the controller's ``v_d``
  and ``turn``, the plant's ``leg_ok_i``).  A free input both parts have (``v_d`` while the plant's
  speed is not yet wired to the controller's command) is one input fed to both.
- **outputs**: every output of the plant, then every output of the controller (``p_i``,
  ``rule_count``, ``reward``, ...).  Two parts with an output of the same name are refused.
- **parameters**: the union; a parameter both parts have (``gait_period``, the geometry) is one
  value given to both, so the controller's model and the plant cannot disagree.

Each system variable carries its *routes*: the (part, part variable) it is copied to (inputs and
parameters) or from (outputs).  The *links* are the wiring inside: part output -> part input.
:func:`coupling_header` writes both as C tables (``HexapodWalk_coupling.h``) with the parts' value
references, which ``fmu_src/native/hexapod_walk_fmu.c`` walks every communication step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

CONTROLLER = "controller"
PLANT = "plant"
PARTS = (CONTROLLER, PLANT)  # part index in C: PART_CONTROLLER = 0, PART_PLANT = 1
_KINDS = {"Real": "VT_REAL", "Integer": "VT_INTEGER", "Boolean": "VT_BOOLEAN"}


class SystemTableError(ValueError):
    """The two tables and the wiring do not make one system (names the variable and the rule)."""


@dataclass(frozen=True)
class Route:
    """System variable ``name`` <-> variable ``part_name`` of ``part``."""

    name: str
    part: str
    part_name: str


@dataclass(frozen=True)
class Link:
    """Inside the system: output ``src_name`` of ``src`` drives input ``dst_name`` of ``dst``."""

    src: str
    src_name: str
    dst: str
    dst_name: str


@dataclass(frozen=True)
class SystemTable:
    rows: list[dict[str, Any]]  # as nativebuild.load_table: name, kind, causality, start, description, lo, hi
    routes: list[Route]
    links: list[Link]


def _merge(name: str, rows: list[tuple[str, dict]]) -> dict:
    """One system row for a variable several parts share (same kind; the tightest range)."""
    kinds = {r["kind"] for _, r in rows}
    if len(kinds) > 1:
        said = ", ".join(f"{p} {r['kind']}" for p, r in rows)
        raise SystemTableError(f"{name}: the parts disagree on its type ({said})")
    starts = {r["start"] for _, r in rows}
    if len(starts) > 1:
        said = ", ".join(f"{p} {r['start']!r}" for p, r in rows)
        raise SystemTableError(f"{name}: the parts disagree on its default ({said})")
    row = dict(rows[-1][1])  # the plant's description where both have it: it owns the geometry
    los = [r["lo"] for _, r in rows if r.get("lo") is not None]
    his = [r["hi"] for _, r in rows if r.get("hi") is not None]
    row["lo"] = max(los) if los else None
    row["hi"] = min(his) if his else None
    return row


def system_table(tables: dict[str, list[dict]], connections: tuple[tuple[str, str, str, str], ...]) -> SystemTable:
    """HexapodWalk's table from ``{"controller": rows, "plant": rows}`` and the pair's wiring."""
    by_name = {part: {r["name"]: r for r in tables[part]} for part in PARTS}
    links = []
    driven = set()
    for src, out, dst, inp in connections:
        for part, name, causality in ((src, out, "output"), (dst, inp, "input")):
            row = by_name.get(part, {}).get(name)
            if row is None or row["causality"] != causality:
                raise SystemTableError(f"wiring {src}.{out} -> {dst}.{inp}: {part} has no {causality} {name!r}")
        if by_name[src][out]["kind"] != by_name[dst][inp]["kind"]:
            raise SystemTableError(f"wiring {src}.{out} -> {dst}.{inp}: {by_name[src][out]['kind']} to {by_name[dst][inp]['kind']}")
        links.append(Link(src, out, dst, inp))
        driven.add((dst, inp))

    rows: list[dict] = []
    routes: list[Route] = []

    def add(causality: str, parts: tuple[str, ...]) -> None:
        seen: dict[str, list[tuple[str, dict]]] = {}
        for part in parts:
            for r in tables[part]:
                if r["causality"] == causality and (part, r["name"]) not in driven:
                    seen.setdefault(r["name"], []).append((part, r))
        for name, owners in seen.items():
            if causality == "output" and len(owners) > 1:
                raise SystemTableError(f"{name}: an output of both {owners[0][0]} and {owners[1][0]}; rename one")
            rows.append(_merge(name, owners) if len(owners) > 1 else dict(owners[0][1]))
            routes.extend(Route(name, part, name) for part, _ in owners)

    add("input", (CONTROLLER, PLANT))
    add("output", (PLANT, CONTROLLER))
    add("parameter", (CONTROLLER, PLANT))
    return SystemTable(rows, routes, links)


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def coupling_header(system: SystemTable, tables: dict[str, list[dict]]) -> str:
    """``HexapodWalk_coupling.h``: routes and links as C tables, with the parts' value references
    (a part's value reference is its row index, as in its own FMU)."""
    vr = {part: {r["name"]: i for i, r in enumerate(tables[part])} for part in PARTS}
    sys_vr = {r["name"]: i for i, r in enumerate(system.rows)}
    kind = {part: {r["name"]: r["kind"] for r in tables[part]} for part in PARTS}
    part_macro = {CONTROLLER: "PART_CONTROLLER", PLANT: "PART_PLANT"}
    out = [
        "/* HexapodWalk: its variables' routes into the two parts and the wiring between them, generated by",
        " * fmu_src/native_system.py from the parts' variable tables and fmu_src.wiring.CONNECTIONS.",
        " * Do not edit: rebuild instead. */",
        "#ifndef HEXGAIT_HEXAPODWALK_COUPLING_H",
        "#define HEXGAIT_HEXAPODWALK_COUPLING_H",
        "",
        '#include "fmu_common.h"',
        "",
        "#define PART_CONTROLLER 0",
        "#define PART_PLANT 1",
        "#define NUM_PARTS 2",
        "",
        "/* System variable vr <-> variable part_vr of a part: inputs and parameters are copied to the part,",
        " * outputs from it.  part_name is checked against the part's table at instantiation. */",
        "typedef struct {",
        "    int vr;",
        "    int part;",
        "    int part_vr;",
        "    VarType type;",
        "    const char *part_name;",
        "} SystemRoute;",
        "",
        "/* Output src_vr of part src drives input dst_vr of part dst. */",
        "typedef struct {",
        "    int src, src_vr, dst, dst_vr;",
        "    VarType type;",
        "    const char *src_name, *dst_name;",
        "} SystemLink;",
        "",
        f"#define NUM_ROUTES {len(system.routes)}",
        "static const SystemRoute ROUTES[NUM_ROUTES] = {",
    ]
    for r in system.routes:
        out.append(f"    {{{sys_vr[r.name]}, {part_macro[r.part]}, {vr[r.part][r.part_name]}, {_KINDS[kind[r.part][r.part_name]]}, "
                   f"{_c_string(r.part_name)}}},")
    out += ["};", "", f"#define NUM_LINKS {len(system.links)}", "static const SystemLink LINKS[NUM_LINKS] = {"]
    for k in system.links:
        out.append(f"    {{{part_macro[k.src]}, {vr[k.src][k.src_name]}, {part_macro[k.dst]}, {vr[k.dst][k.dst_name]}, "
                   f"{_KINDS[kind[k.src][k.src_name]]}, {_c_string(k.src_name)}, {_c_string(k.dst_name)}}},")
    out += ["};", "", "#endif", ""]
    return "\n".join(out)
