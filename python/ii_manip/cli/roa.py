"""``ii-manip roa``: region-of-attraction maps from the command line (:func:`ii_manip.roa`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import CONTROLLERS
from ..sweep.distributions import THETA_HAT0_MODES
from ..sweep.roa import describe_map_conditions, plot_roa, roa
from ._args import (
    add_conditions,
    add_gains,
    add_solver_options,
    finite_float,
    gains_of,
    initial_estimates,
    positive_int,
    solver_options,
)
from .sweep import INTERRUPTED

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``roa`` subcommand."""
    parser = subparsers.add_parser(
        "roa",
        help="region-of-attraction maps over a grid of initial (x1, x2), side by side",
        description=(
            "Integrate a grid of initial states (x1, x2, x3) with fixed theta and theta_hat0 "
            "under each controller and draw the maps side by side: settling time where the run "
            "settled, a distinct colour per failure status elsewhere."
        ),
    )
    parser.add_argument(
        "--controllers",
        nargs="+",
        choices=CONTROLLERS,
        default=["ii", "bs"],
        help="controllers (default: ii bs)",
    )
    parser.add_argument(
        "--theta",
        nargs=3,
        type=finite_float,
        default=[0.1, 0.2, 0.3],
        metavar=("T1", "T2", "T3"),
        help="true parameters (default: %(default)s)",
    )
    parser.add_argument(
        "--theta-hat0",
        nargs="+",
        default=["zero"],
        metavar="H",
        help="zero, theta3_known, or three numbers (default: zero)",
    )
    _add_grid(parser)
    parser.add_argument(
        "--plant-factor",
        nargs=6,
        type=finite_float,
        default=None,
        metavar=("FD", "FM", "FB", "FKM", "FH", "FN"),
        help="model error: the true plant's D, M, B, Km, H, N are the nominal ones times these "
        "factors, while the controllers use the nominal plant (default: all 1); FD and FM "
        "must be positive",
    )
    add_conditions(parser)
    add_gains(parser)
    parser.add_argument(
        "--out", type=Path, default=None, metavar="FILE.png", help="write the maps as an image"
    )
    parser.add_argument(
        "--data",
        type=Path,
        default=None,
        metavar="FILE.npz",
        help="write the grids, status and settling times (and load estimates) as .npz",
    )
    add_solver_options(parser)
    return parser


def _add_grid(parser: argparse.ArgumentParser) -> None:
    """The grid of initial states: the ranges of x1(0) and x2(0), x3(0), the cell counts."""
    parser.add_argument(
        "--x1-range",
        nargs=2,
        type=finite_float,
        default=[-1.5, 1.5],
        metavar=("LOW", "HIGH"),
        help="x1(0) range [rad] (default: %(default)s)",
    )
    parser.add_argument(
        "--x2-range",
        nargs=2,
        type=finite_float,
        default=[-3.0, 3.0],
        metavar=("LOW", "HIGH"),
        help="x2(0) range [rad/s] (default: %(default)s)",
    )
    parser.add_argument(
        "--x3", type=finite_float, default=0.0, help="x3(0) of every cell (default: %(default)s)"
    )
    parser.add_argument(
        "--grid",
        nargs="+",
        type=positive_int,
        default=[101],
        metavar="N",
        help="cells per axis, or NX NY (default: 101)",
    )


def run(args: argparse.Namespace) -> int:
    """Execute ``roa``."""
    if len(args.grid) not in (1, 2):
        raise ValueError(f"--grid takes N or NX NY, got {args.grid}")
    resolution = args.grid[0] if len(args.grid) == 1 else (args.grid[0], args.grid[1])
    theta_hat0 = initial_estimates(args.theta_hat0, THETA_HAT0_MODES)
    gains = gains_of(args.gains, args.controllers) or {}
    results = []
    try:
        for c in args.controllers:
            results.append(
                roa(
                    c,
                    np.array(args.theta),
                    theta_hat0,
                    tuple(args.x1_range),
                    tuple(args.x2_range),
                    resolution,
                    x3=args.x3,
                    progress=not args.no_progress,
                    num_threads=args.num_threads,
                    plant_factor=args.plant_factor,
                    u_max=args.u_max,
                    disturbance=args.disturbance,
                    gains=gains.get(c),
                    **solver_options(args),
                )
            )
    except KeyboardInterrupt:
        print("roa interrupted", file=sys.stderr)
        return INTERRUPTED
    first = results[0]
    print(
        f"region of attraction: theta = {first.theta.tolist()}, theta_hat0 = "
        f"{first.theta_hat0.tolist()}, x3(0) = {first.x3:g}, grid {len(first.x1)} x "
        f"{len(first.x2)}, t_final {args.t_final:g} s, {args.method}"
    )
    described = describe_map_conditions(first)
    if described:
        print(f"conditions: {described}")
    for r in results:
        print(
            f"  {r.controller:<9} OK {100 * r.success_fraction:6.2f}%   settled "
            f"{100 * r.settled_fraction:6.2f}%"
        )
    if args.out is not None:
        fig = plot_roa(results)
        fig.savefig(args.out, dpi=110)
        print(f"wrote {args.out}")
    if args.data is not None:
        arrays: dict[str, Any] = {"x1": first.x1, "x2": first.x2}
        for r in results:
            arrays[f"status_{r.controller}"] = r.status
            arrays[f"settling_time_{r.controller}"] = r.settling_time
            if r.load_estimate is not None:
                arrays[f"load_estimate_{r.controller}"] = r.load_estimate
        np.savez_compressed(args.data, **arrays)
        print(f"wrote {args.data}")
    return 0
