"""The ``packmotion`` command line: a thin dispatcher over the modules in :mod:`sim.commands`.

Each subcommand lives in its own module (``sim/commands/<name>.py``) with ``add_parser`` and
``run``; they are discovered here, so other commands plug in without touching this file.
A user's mistake (bad job file, bad argument, unknown method) prints one line on stderr and
exits with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

import sim.commands
from sim.commands import CommandError

__all__ = ["build_parser", "main"]

USAGE_ERROR = 2


def _command_modules() -> list[object]:
    mods = []
    for info in sorted(pkgutil.iter_modules(sim.commands.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"sim.commands.{info.name}")
        if hasattr(mod, "add_parser") and hasattr(mod, "run"):
            mods.append(mod)
    return mods


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every discovered subcommand."""
    parser = argparse.ArgumentParser(
        prog="packmotion",
        description="packmotion: minimum-time planning and FPGA motion-core co-simulation",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for mod in _command_modules():
        mod.add_parser(sub)  # type: ignore[attr-defined]
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``packmotion`` console script; returns the exit status."""
    from sw.job import JobError
    from sw.plan import UnknownMethod

    parser = build_parser()
    args = parser.parse_args(argv)  # argparse itself exits 2 on bad arguments
    try:
        return int(args.func(args) or 0)
    except (JobError, CommandError, UnknownMethod) as exc:
        print(f"packmotion {args.command}: error: {exc}", file=sys.stderr)
        return USAGE_ERROR
    except BrokenPipeError:  # e.g. `packmotion plan | head`: the reader left, nothing to say
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
