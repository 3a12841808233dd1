"""``ii-manip reproduce``: the paper's simulation study and the robustness study, written to a
directory (:mod:`ii_manip.studies.reproduce`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .._validate import CONTROLLERS
from ..studies.reproduce import FIGURE_FILES, METRICS_FILE, REPORT_FILE, reproduce, summary
from ..studies.robustness.conditions import DEFAULT_N
from ._args import count

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``reproduce`` subcommand."""
    parser = subparsers.add_parser(
        "reproduce",
        help="re-run the paper's simulation study: figures, metrics.json, report.md",
        description=(
            "Run the reference scenarios A (theta3 known) and B (theta3 unknown) under the "
            f"controllers {', '.join(CONTROLLERS)} at tight tolerance; write the figures "
            f"({', '.join(FIGURE_FILES.values())}), {METRICS_FILE} and {REPORT_FILE}, which "
            "sets each claim of the paper's section 4 beside the simulated numbers."
        ),
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        default=Path("results"),
        help="directory to write into, created if needed (default: %(default)s)",
    )
    parser.add_argument(
        "--robustness-n",
        metavar="N",
        type=count,
        default=DEFAULT_N,
        help="samples per cell of the robustness study (condition x theta3 known/unknown); "
        "0 skips it (default: %(default)s)",
    )
    return parser


def run(args: argparse.Namespace) -> int:
    """Execute ``reproduce``; return the exit code."""
    metrics, paths = reproduce(args.out, robustness_n=args.robustness_n, progress=True)
    print(summary(metrics))
    print("\nWrote:")
    for path in paths:
        print(f"  {path}")
    return 0
