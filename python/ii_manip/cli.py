"""The ``ii-manip`` command line (also ``python -m ii_manip``).

Commands
--------
demo
    Metrics of reference scenario A under every controller, as a table.
simulate
    One trajectory from the command line; metrics printed, optional plot and CSV.
reproduce
    The paper's simulation study: figures, ``metrics.json`` and ``report.md``
    (:mod:`ii_manip.reproduce`).

Adding a command
----------------
A command is a pair of functions, usually in a module of its own::

    def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
        parser = subparsers.add_parser("sweep", help="...", description="...")
        parser.add_argument(...)
        return parser

    def run(args: argparse.Namespace) -> int:
        ...  # do the work, print, return the exit code

Register it by appending one entry to :data:`COMMANDS`, which is either the dotted name of such
a module (imported when the parser is built) or a :class:`Command` of the two functions::

    COMMANDS = (
        ...,
        "ii_manip.sweep.cli",
    )

``--help`` then lists the command in the order of :data:`COMMANDS`. ``run`` may raise
ValueError or OSError for bad input or unwritable files: :func:`main` prints the message and
exits with status 1. Argument errors found by argparse exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

import ii_manip as im


class Command(NamedTuple):
    """A subcommand: the function that adds its parser and the function that runs it."""

    add_parser: Callable[[argparse._SubParsersAction], argparse.ArgumentParser]
    run: Callable[[argparse.Namespace], int]


# ----------------------------------------------------------------------------------------------
# Argument types


# argparse (before Python 3.13) reads "-1e-3" or "-inf" as an unknown option rather than a
# negative number; this pattern makes every float spelling a value, so that the type check
# below can accept it or reject it with a clear message.
_NEGATIVE_NUMBER = re.compile(
    r"^-(\d+\.?\d*([eE][-+]?\d+)?|\.\d+([eE][-+]?\d+)?|inf|infinity|nan)$", re.IGNORECASE
)


class _ArgumentParser(argparse.ArgumentParser):
    """An ArgumentParser that takes any negative float literal as a value."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER


def finite_float(text: str) -> float:
    """argparse type: a finite float ("nan", "inf" and non-numbers are rejected)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    value = finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not positive")
    return value


# ----------------------------------------------------------------------------------------------
# demo


def add_demo_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``demo`` subcommand."""
    from ii_manip.scenarios import SCENARIOS

    parser = subparsers.add_parser(
        "demo",
        help="print the metrics of a reference scenario under every controller",
        description=(
            "Simulate a reference scenario (default A: theta3 known) under every "
            f"controller ({', '.join(im.CONTROLLERS)}) at tight tolerance and print their "
            "metrics as a table."
        ),
    )
    parser.add_argument(
        "--scenario",
        choices=[s.key for s in SCENARIOS],
        default="A",
        help="reference scenario (default: %(default)s)",
    )
    return parser


def run_demo(args: argparse.Namespace) -> int:
    """Execute ``demo``."""
    from ii_manip import reproduce
    from ii_manip.scenarios import get_scenario

    scenario = get_scenario(args.scenario)
    results = reproduce.run_scenario(scenario)
    records = {c: reproduce.run_record(t, c) for c, t in results.items()}
    print(f"Scenario {scenario.key} ({scenario.title}): {scenario.description}")
    print()
    print(reproduce.metrics_text_table(records))
    return 0


# ----------------------------------------------------------------------------------------------
# simulate

#: Columns of the CSV written by ``simulate --csv``.
CSV_COLUMNS = ("t", "x1", "x2", "x3", "th1_hat", "th2_hat", "th3_hat", "u")


def add_simulate_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``simulate`` subcommand."""
    from ii_manip.reproduce import SOLVER

    parser = subparsers.add_parser(
        "simulate",
        help="simulate one closed-loop trajectory; print its metrics, optionally plot and CSV",
        description=(
            "Simulate one trajectory of the closed loop with the paper's plant constants and "
            f"gains ({SOLVER.method}, rtol {SOLVER.rtol:g}, atol {SOLVER.atol:g}) and print its "
            "status and metrics. Samples are taken every "
            f"{SOLVER.sample_dt:g} s from 0 to the final time (which is always included)."
        ),
    )
    parser.add_argument("--controller", required=True, choices=im.CONTROLLERS, help="controller")
    parser.add_argument(
        "--theta",
        required=True,
        nargs=3,
        type=finite_float,
        metavar=("T1", "T2", "T3"),
        help="true plant parameters theta1 theta2 theta3",
    )
    parser.add_argument(
        "--x0",
        required=True,
        nargs=3,
        type=finite_float,
        metavar=("X1", "X2", "X3"),
        help="initial state: q [rad], q' [rad/s], tau [N m]",
    )
    parser.add_argument(
        "--theta-hat0",
        nargs=3,
        type=finite_float,
        metavar=("H1", "H2", "H3"),
        default=None,
        help="initial parameter estimates (default: 0 0 0)",
    )
    parser.add_argument(
        "--t-final",
        type=positive_float,
        default=20.0,
        metavar="S",
        help="final time [s] (default: %(default)s)",
    )
    parser.add_argument(
        "--plot", type=Path, metavar="FILE.png", help="write a figure of the trajectory"
    )
    parser.add_argument(
        "--csv",
        type=Path,
        metavar="FILE.csv",
        help="write the samples as CSV with the header " + ",".join(CSV_COLUMNS),
    )
    return parser


def _fmt_vector(v: Sequence[float]) -> str:
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"


def write_csv(path: Path, traj) -> Path:
    """Write the samples of `traj` to `path` (columns :data:`CSV_COLUMNS`)."""
    table = np.column_stack([traj.t, traj.states, traj.u])
    # %.17g round-trips every float64 exactly; NaN samples (after a failure) appear as "nan".
    np.savetxt(path, table, delimiter=",", header=",".join(CSV_COLUMNS), comments="", fmt="%.17g")
    return path


def run_simulate(args: argparse.Namespace) -> int:
    """Execute ``simulate``."""
    from ii_manip import reproduce

    theta = np.array(args.theta, dtype=float)
    x0 = np.array(args.x0, dtype=float)
    theta_hat0 = np.zeros(3) if args.theta_hat0 is None else np.array(args.theta_hat0, float)
    options = reproduce.simulation_options(args.controller, args.t_final)
    traj = im.simulate(theta, x0, theta_hat0, **options)
    record = reproduce.run_record(traj, args.controller)

    print(
        f"controller {args.controller}, theta = {_fmt_vector(theta)}, x0 = {_fmt_vector(x0)}, "
        f"theta_hat0 = {_fmt_vector(theta_hat0)}, t_final = {args.t_final:g} s"
    )
    rows = [(h, v) for h, v in zip(reproduce.METRIC_HEADERS, reproduce.metric_row("", record))]
    rows = rows[1:]  # the controller column is in the heading line
    rows.insert(1, ("t reached [s]", f"{record['t_reached']:g}"))
    print(reproduce.text_table(("quantity", "value"), rows))

    if args.csv is not None:
        print(f"wrote {write_csv(args.csv, traj)}")
    if args.plot is not None:
        from ii_manip import plots

        series = reproduce.series_of(traj, args.controller)
        lyap = np.full(len(traj.t), np.nan)
        for k, state in enumerate(np.asarray(traj.states)):
            if np.all(np.isfinite(state)):
                lyap[k] = im.lyapunov(
                    state,
                    theta,
                    controller=args.controller,
                    plant=options["plant"],
                    gains=options["gains"],
                )
        title = (
            f"{reproduce.CONTROLLER_LABELS[args.controller]}: theta = {_fmt_vector(theta)}, "
            f"x0 = {_fmt_vector(x0)},\ntheta_hat(0) = {_fmt_vector(theta_hat0)}; "
            f"status {record['status']}"
        )
        fig = plots.figure_trajectory(series, theta, title, lyapunov=lyap, t_final=args.t_final)
        print(f"wrote {plots.save(fig, args.plot)}")
    return 0


# ----------------------------------------------------------------------------------------------
# Registry and entry point

#: The registered subcommands, in the order ``--help`` lists them: dotted module names (the
#: module defines ``add_parser`` and ``run``) or Command pairs. Add a command with one entry.
COMMANDS: tuple[str | Command, ...] = (
    Command(add_demo_parser, run_demo),
    Command(add_simulate_parser, run_simulate),
    "ii_manip.reproduce",
    "ii_manip.sweep.cli",
    "ii_manip.sweep.roa_cli",
)


def _resolve(entry: str | Command) -> Command:
    if isinstance(entry, Command):
        return entry
    module = importlib.import_module(entry)
    return Command(module.add_parser, module.run)


def build_parser(commands: Sequence[str | Command] = COMMANDS) -> argparse.ArgumentParser:
    """The ``ii-manip`` parser with one subparser per registered command."""
    parser = _ArgumentParser(
        prog="ii-manip",
        description=(
            "Simulate and stress-test adaptive controllers (I&I, adaptive backstepping) of a "
            "one-link manipulator with DC-motor dynamics."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for entry in commands:
        command = _resolve(entry)
        sub = command.add_parser(subparsers)
        sub.set_defaults(_run=command.run)
    return parser


def _version() -> str:
    return im.__version__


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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
