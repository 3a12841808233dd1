"""The ``ii-manip`` command line (also ``python -m ii_manip``): all of its argparse.

Commands
--------
demo
    Metrics of reference scenario A under every controller, as a table (:mod:`.demo`).
simulate
    One trajectory from the command line; metrics printed, optional plot and CSV
    (:mod:`.simulate`).
reproduce
    The paper's simulation study: figures, ``metrics.json`` and ``report.md``
    (:mod:`.reproduce`).
sweep, roa
    Monte Carlo sweeps and region-of-attraction maps (:mod:`.sweep`, :mod:`.roa`).

The argument types and option groups they share are in :mod:`._args`. Nothing outside this
package imports it.

Adding a command
----------------
A command is a pair of functions, usually in a module of its own in this package::

    def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
        parser = subparsers.add_parser("fly", help="...", description="...")
        parser.add_argument(...)
        return parser

    def run(args: argparse.Namespace) -> int:
        ...  # do the work, print, return the exit code

Register it by appending one entry to :data:`COMMANDS`: the name of such a module, relative to
this package when it starts with a dot (``".fly"``) or absolute, or a :class:`Command` of the
two functions::

    COMMANDS = (
        ...,
        ".fly",
    )

``--help`` then lists the command in the order of :data:`COMMANDS`. ``run`` may raise
ValueError or OSError for bad input or unwritable files: :func:`main` prints the message and
exits with status 1. Argument errors found by argparse exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import Callable, NamedTuple

from .._ii_core import __version__
from ._args import ArgumentParser

__all__ = ["COMMANDS", "Command", "build_parser", "main"]


class Command(NamedTuple):
    """A subcommand: the function that adds its parser and the function that runs it."""

    add_parser: Callable[[argparse._SubParsersAction], argparse.ArgumentParser]
    run: Callable[[argparse.Namespace], int]


#: The registered subcommands, in the order ``--help`` lists them: module names (the module
#: defines ``add_parser`` and ``run``; a leading dot: a module of this package) or Command
#: pairs. Add a command with one entry.
COMMANDS: tuple[str | Command, ...] = (
    ".demo",
    ".simulate",
    ".reproduce",
    ".sweep",
    ".roa",
)


def _resolve(entry: str | Command) -> Command:
    if isinstance(entry, Command):
        return entry
    module = importlib.import_module(entry, __name__)
    return Command(module.add_parser, module.run)


def build_parser(
    commands: Sequence[str | Command] = COMMANDS,
) -> argparse.ArgumentParser:
    """The ``ii-manip`` parser with one subparser per registered command."""
    parser = ArgumentParser(
        prog="ii-manip",
        description=(
            "Simulate and stress-test adaptive controllers (I&I, adaptive backstepping) of a "
            "one-link manipulator with DC-motor dynamics."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for entry in commands:
        command = _resolve(entry)
        sub = command.add_parser(subparsers)
        sub.set_defaults(_run=command.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with `argv` (default: ``sys.argv[1:]``); return the exit code.

    Argument errors print argparse's usage message and return 2; a ValueError or OSError
    raised by a command (bad values for the simulator, an unwritable file) prints
    ``ii-manip COMMAND: error: ...`` and returns 1.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(None if argv is None else list(argv))
    except SystemExit as exc:  # --help, --version, or an argument error
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        return int(args._run(args))
    except (ValueError, OSError) as exc:
        print(f"ii-manip {args.command}: error: {exc}", file=sys.stderr)
        return 1
