"""Subcommands of the ``packmotion`` command line, one module each.

Every module here that defines ``add_parser(subparsers)`` and ``run(args) -> int`` becomes a
subcommand (discovered by :func:`sim.cli.main`), so adding a command means adding a file:
``add_parser`` registers its parser (and sets ``func=run`` through ``set_defaults``), ``run``
returns the exit status. Raise :class:`CommandError` (or let :class:`sw.job.JobError` through)
for a user's mistake: the CLI prints the message on stderr and exits 2, without a traceback.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["DEFAULT_JOB", "CommandError"]

DEFAULT_JOB = Path(__file__).resolve().parent.parent / "jobs" / "seed.toml"
"""The paper's case, the default job of every command that takes one."""


class CommandError(Exception):
    """A user error in a subcommand: reported on stderr, exit status 2."""
