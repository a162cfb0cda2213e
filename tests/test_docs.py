"""The README and docs/ name only what a clone has.

Every relative link of README.md and docs/*.md points at a file of the repository, and at a
heading of that file where the link has an anchor (GitHub's anchor rule); every repository path
(`native/...`, `tests/test_x.py`, globs included) and every module path (`scenarios.master`,
`gait_controller.core.learner.LearnerParams`) written in backticks exists; nothing points outside the
repository; the README stays short.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
TOP_DIRS = ("plant_models", "gait_controller", "fmu_src", "native", "scenarios", "benchmarks", "tests", "docs", ".ci")
PACKAGES = ("plant_models", "gait_controller", "fmu_src", "scenarios", "benchmarks")

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
CODE = re.compile(r"`([^`\n]+)`")


def prose(text: str) -> str:
    """The text without its fenced code blocks (commands and recipes are not links)."""
    out, fence = [], False
    for line in text.split("\n"):
        if line.startswith("```"):
            fence = not fence
            continue
        if not fence:
            out.append(line)
    return "\n".join(out)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    h = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return h.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for line in prose(path.read_text(encoding="utf-8")).split("\n"):
        m = re.match(r"^#{1,6} (.+)$", line)
        if not m:
            continue
        s = slug(m.group(1))
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


def test_slug_follows_githubs_rule():
    assert slug("Improved learner mode: `--mode improved`") == "improved-learner-mode---mode-improved"
    assert slug("Use from a non-Python host (C/C++ masters, libcosim's cosim CLI, Simulink, …)") == (
        "use-from-a-non-python-host-cc-masters-libcosims-cosim-cli-simulink-")
    assert slug("HexapodWalk.fmu: the closed loop as one FMU") == "hexapodwalkfmu-the-closed-loop-as-one-fmu"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(page):
    bad = []
    for target in LINK.findall(prose(page.read_text(encoding="utf-8"))):
        if re.match(r"^[a-z]+:", target):  # https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            bad.append(f"{target}: no file {dest.relative_to(ROOT) if dest.is_relative_to(ROOT) else dest}")
        elif not dest.is_relative_to(ROOT):
            bad.append(f"{target}: outside the repository")
        elif anchor and (dest.suffix != ".md" or anchor not in anchors(dest)):
            bad.append(f"{target}: no heading with anchor #{anchor} in {dest.relative_to(ROOT)}")
    assert not bad, f"{page.relative_to(ROOT)}: broken links:\n" + "\n".join(bad)


def named_paths(text: str) -> list[str]:
    """Repository paths and module paths written in backticks (first word of each code span)."""
    out = []
    for span in CODE.findall(prose(text)):
        word = re.split(r"[\s(]", span)[0].rstrip(":,;")
        if word.startswith(tuple(d + "/" for d in TOP_DIRS)) or word.startswith(tuple(p + "." for p in PACKAGES)):
            out.append(word)
    return out


def exists(word: str) -> bool:
    if "/" in word:
        return any(ROOT.glob(word.rstrip("/"))) if "*" in word else (ROOT / word).exists()
    parts = word.split(".")  # a module, maybe followed by attributes: some prefix is a file or package
    return any((ROOT.joinpath(*parts[:n]).with_suffix(".py")).is_file() or (ROOT.joinpath(*parts[:n]) / "__init__.py").is_file()
               for n in range(2, len(parts) + 1))


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_named_repository_path_exists(page):
    words = named_paths(page.read_text(encoding="utf-8"))
    missing = sorted({w for w in words if not exists(w)})
    assert not missing, f"{page.relative_to(ROOT)} names files or modules the repository lacks: {missing}"


def test_the_path_check_can_fail():
    words = named_paths("see `native/no_such_file.c`, `gait_controller.no_such_module.f` and `tests/test_docs.py`")
    assert words == ["native/no_such_file.c", "gait_controller.no_such_module.f", "tests/test_docs.py"]
    assert [exists(w) for w in words] == [False, False, True]
    assert exists("tests/test_native_*.py") and exists("gait_controller.core.learner.LearnerParams")


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_nothing_points_outside_the_repository(page):
    text = page.read_text(encoding="utf-8")
    assert "../shared" not in text and "DESIGN" not in text


def test_the_readme_is_short_and_shows_the_gait_diagram():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 250
    assert "](docs/speed-ramp-gait.png)" in readme
    assert (ROOT / "docs" / "speed-ramp-gait.png").stat().st_size < 60_000


def test_the_readmes_two_commands_are_the_demo_and_what_ci_runs():
    """Exactly two shell blocks under "Two commands": the first ends in `hexgait demo`, the second is
    the command `.ci/run` runs (pip's `-q` aside), so the measured CI is the README's second command."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Two commands", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```sh\n(.*?)\n```", section, flags=re.S)
    assert len(blocks) == 2 and all("\n" not in b for b in blocks), blocks
    assert blocks[0].endswith(".venv/bin/hexgait demo"), blocks[0]
    ci = [ln for ln in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
          if ln.startswith("python3 -m venv")]
    assert len(ci) == 1, ci
    assert ci[0].replace("pip install -q ", "pip install ") == blocks[1], (ci[0], blocks[1])
