"""Where the FMUs and the bank cache live when no ``--build-dir``/``--out`` is given.

One build per installation, found from any working folder (``hexgait run`` used to build into
``./build`` of whatever folder it was started in, training a new bank there):

1. ``$HEXGAIT_BUILD_DIR``, if set;
2. the ``build/`` folder of the clone this package runs from (an editable install,
   ``pip install -e .``, or the source tree itself), recognised by its ``pyproject.toml`` and
   ``native/`` sources beside the package;
3. otherwise a per-user cache, ``$XDG_CACHE_HOME/hexgait/build`` (``~/.cache/hexgait/build``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent.parent


def default_build_dir(env: Mapping[str, str] | None = None, package_root: Path | None = None) -> tuple[Path, str]:
    """(the build folder, why that one), see the module docstring."""
    env = os.environ if env is None else env
    package_root = PACKAGE_ROOT if package_root is None else package_root
    if env.get("HEXGAIT_BUILD_DIR"):
        return Path(env["HEXGAIT_BUILD_DIR"]), "$HEXGAIT_BUILD_DIR"
    if (package_root / "pyproject.toml").is_file() and (package_root / "native").is_dir():
        return package_root / "build", "the build folder of the clone hexgait runs from"
    cache = Path(env["XDG_CACHE_HOME"]) if env.get("XDG_CACHE_HOME") else Path.home() / ".cache"
    return cache / "hexgait" / "build", "the per-user cache (hexgait is not run from a clone)"


def build_dir_arg(value: str | None) -> Path:
    """A command's ``--build-dir``/``--out`` value, or the default build folder when not given."""
    return Path(value) if value else default_build_dir()[0]
