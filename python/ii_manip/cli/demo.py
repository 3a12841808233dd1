"""``ii-manip demo``: the metrics of a reference scenario under every controller, as a table."""

from __future__ import annotations

import argparse

from .._validate import CONTROLLERS
from ..scenarios import SCENARIOS, get_scenario
from ..studies.paper.report import metrics_text_table
from ..studies.paper.runs import run_record, run_scenario

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``demo`` subcommand."""
    parser = subparsers.add_parser(
        "demo",
        help="print the metrics of a reference scenario under every controller",
        description=(
            "Simulate a reference scenario (default A: theta3 known) under every "
            f"controller ({', '.join(CONTROLLERS)}) at tight tolerance and print their "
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


def run(args: argparse.Namespace) -> int:
    """Execute ``demo``."""
    scenario = get_scenario(args.scenario)
    results = run_scenario(scenario)
    records = {c: run_record(t, c) for c, t in results.items()}
    print(f"Scenario {scenario.key} ({scenario.title}): {scenario.description}")
    print()
    print(metrics_text_table(records))
    return 0
