"""``hexgait``: the one command line of the project.

Each subcommand lives in its own module with ``add_arguments(parser)`` and ``run(args) -> int``;
they are imported only when used, so ``hexgait train`` does not pay for fmpy or mcap.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# Order of `hexgait --help`; any other module in hexgait/commands/ with a HELP string and
# add_arguments/run is picked up after these, so a new subcommand is one new file.
ORDER = ["demo", "train", "reproduce", "optimal", "sweep", "build", "run", "review", "bench"]


def discover_commands() -> dict[str, tuple[str, str]]:
    """name -> (module, one-line help) for every module in hexgait/commands/."""
    from pathlib import Path

    here = Path(__file__).parent / "commands"
    names = sorted(p.stem for p in here.glob("*.py") if not p.stem.startswith("_"))
    names.sort(key=lambda n: ORDER.index(n) if n in ORDER else len(ORDER))
    out = {}
    for n in names:
        module = f"hexgait.commands.{n}"
        out[n.replace("_", "-")] = (module, importlib.import_module(module).HELP)
    return out


def version_text() -> str:
    """``hexgait --version``: the installed version, where the code is, which build it uses."""
    from importlib.metadata import PackageNotFoundError, version

    from fmu_src.build_dir import PACKAGE_ROOT, default_build_dir

    try:
        v = version("hexgait")
    except PackageNotFoundError:
        v = "(not installed)"
    build, why = default_build_dir()
    return (f"hexgait {v} from {PACKAGE_ROOT} (Python {sys.version.split()[0]})\n"
            f"build folder: {build} ({why})")


class _Version(argparse.Action):
    """argparse's own version action rewraps the text; this prints it as written."""

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_text())
        parser.exit()


class CliError(Exception):
    """A user error: printed as 'hexgait: error: ...' with exit status 2, no traceback."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hexgait",
        description="Learned hexapod gait generator: train, build FMUs, run scenarios, review logs.",
    )
    parser.add_argument("--version", action=_Version, nargs=0,
                        help="print the version, where hexgait runs from and its build folder, and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (module, help_text) in discover_commands().items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        # Argument definitions are cheap to import; the work is imported inside run().
        importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    module = importlib.import_module(args._module)
    try:
        return int(module.run(args) or 0)
    except CliError as e:
        print(f"hexgait {args.command}: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # `hexgait ... | head`: the reader has gone; no traceback (and none at exit either).
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except KeyboardInterrupt as e:
        result = getattr(e, "result", None)  # scenarios.runner.RunInterrupted: the run's log
        log = f" {result.error.removeprefix('interrupted (Ctrl-C) ')}; the log is complete: {result.out}" \
            if result is not None and result.out is not None else ""
        print(f"hexgait {args.command}: interrupted{log}", file=sys.stderr)
        return 130


def parse_speeds(text: str) -> list[float]:
    """'0.9,0.4,0.1' or '0.05:0.95:0.05' (start:stop:step, stop included) -> speeds in (0, 1]."""
    text = text.strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop, step = (float(p) for p in parts)
            if step <= 0 or stop < start:
                raise CliError(f"speed range {text!r}: need start <= stop and step > 0")
            n = int(round((stop - start) / step))
            speeds = [round(start + i * step, 10) for i in range(n + 1)]
        else:
            speeds = [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise CliError(f"cannot read speeds {text!r}: give '0.9,0.4,0.1' or 'start:stop:step'") from None
    bad = [v for v in speeds if not 0.0 < v <= 1.0]
    if not speeds or bad:
        raise CliError(f"speeds must lie in (0, 1]; got {', '.join(map(repr, bad)) or 'none'}")
    return speeds


if __name__ == "__main__":
    # Run as `python -m hexgait.cli`: dispatch through the package module, so that the
    # CliError the subcommands raise is the class main() catches (not a second __main__ copy).
    from hexgait.cli import main as _main

    sys.exit(_main())
