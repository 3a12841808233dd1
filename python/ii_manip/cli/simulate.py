"""``ii-manip simulate``: one trajectory from the command line; its metrics printed, optionally
a figure and a CSV of its samples."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import CONTROLLERS
from ..formatting import text_table, vector
from ..names import csv_columns
from ..pointwise import lyapunov
from ..simulate import simulate
from ..studies.paper.report import METRIC_HEADERS, metric_row
from ..studies.paper.runs import (
    CONTROLLER_LABELS,
    SAMPLE_DT,
    SOLVER,
    run_record,
    series_of,
    simulation_options,
)
from ._args import add_gains, add_t_final, finite_float, gains_of

__all__ = ["add_parser", "run", "write_csv"]


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``simulate`` subcommand."""
    parser = subparsers.add_parser(
        "simulate",
        help="simulate one closed-loop trajectory; print its metrics, optionally plot and CSV",
        description=(
            "Simulate one trajectory of the closed loop with the paper's plant constants and "
            f"gains ({SOLVER.method}, rtol {SOLVER.rtol:g}, atol {SOLVER.atol:g}) and print its "
            "status and metrics. Samples are taken every "
            f"{SAMPLE_DT:g} s from 0 to the final time (which is always included)."
        ),
    )
    parser.add_argument("--controller", required=True, choices=CONTROLLERS, help="controller")
    vectors = (
        ("--theta", ("T1", "T2", "T3"), "true plant parameters theta1 theta2 theta3"),
        ("--x0", ("X1", "X2", "X3"), "initial state: q [rad], q' [rad/s], tau [N m]"),
    )
    for flag, names, what in vectors:
        parser.add_argument(
            flag, required=True, nargs=3, type=finite_float, metavar=names, help=what
        )
    parser.add_argument(
        "--theta-hat0",
        nargs=3,
        type=finite_float,
        metavar=("H1", "H2", "H3"),
        default=None,
        help="initial parameter estimates (default: 0 0 0)",
    )
    add_t_final(parser)
    add_gains(parser)
    parser.add_argument(
        "--plot", type=Path, metavar="FILE.png", help="write a figure of the trajectory"
    )
    parser.add_argument(
        "--csv",
        type=Path,
        metavar="FILE.csv",
        help="write the samples as CSV with the header t, the controller's states, u (e.g. "
        + ",".join(csv_columns(CONTROLLERS[0]))
        + "; ii_ext adds x4 = u before u)",
    )
    return parser


def write_csv(path: Path, traj: Any, controller: str, gains: Any = None) -> Path:
    """Write the samples of `traj` to `path`, one column per name of
    :func:`ii_manip.names.csv_columns` of `controller` under `gains`."""
    columns = csv_columns(controller, gains)
    table = np.column_stack([traj.t, traj.states, traj.u])
    if table.shape[1] != len(columns):
        raise ValueError(
            f"controller: {controller!r} names {len(columns)} columns, the trajectory has "
            f"{table.shape[1]}"
        )
    # %.17g round-trips every float64 exactly; NaN samples (after a failure) appear as "nan".
    np.savetxt(path, table, delimiter=",", header=",".join(columns), comments="", fmt="%.17g")
    return path


def _plot(args: argparse.Namespace, traj: Any, record: dict[str, Any], options: dict) -> Path:
    from ..plotting.style import save
    from ..plotting.trajectories import figure_trajectory

    theta = np.array(args.theta, dtype=float)
    theta_hat0 = np.zeros(3) if args.theta_hat0 is None else np.array(args.theta_hat0, float)
    lyap = np.full(len(traj.t), np.nan)
    for k, state in enumerate(np.asarray(traj.states)):
        if np.all(np.isfinite(state)):
            lyap[k] = lyapunov(
                state,
                theta,
                controller=args.controller,
                plant=options["plant"],
                gains=options["gains"],
            )
    title = (
        f"{CONTROLLER_LABELS[args.controller]}: theta = {vector(theta)}, "
        f"x0 = {vector(args.x0)},\ntheta_hat(0) = {vector(theta_hat0)}; "
        f"status {record['status']}"
    )
    series = series_of(traj, args.controller, options["gains"])
    fig = figure_trajectory(series, theta, title, lyapunov=lyap, t_final=args.t_final)
    return save(fig, args.plot)


def run(args: argparse.Namespace) -> int:
    """Execute ``simulate``."""
    theta = np.array(args.theta, dtype=float)
    x0 = np.array(args.x0, dtype=float)
    theta_hat0 = np.zeros(3) if args.theta_hat0 is None else np.array(args.theta_hat0, float)
    options = simulation_options(args.controller, args.t_final)
    gains = gains_of(args.gains, [args.controller])
    if gains:
        options["gains"] = gains[args.controller]
    traj = simulate(theta, x0, theta_hat0, **options)
    record = run_record(traj, args.controller, options["gains"])

    print(
        f"controller {args.controller}, theta = {vector(theta)}, x0 = {vector(x0)}, "
        f"theta_hat0 = {vector(theta_hat0)}, t_final = {args.t_final:g} s"
    )
    rows = [(h, v) for h, v in zip(METRIC_HEADERS, metric_row("", record))]
    rows = rows[1:]  # the controller column is in the heading line
    rows.insert(1, ("t reached [s]", f"{record['t_reached']:g}"))
    print(text_table(("quantity", "value"), rows))

    if args.csv is not None:
        print(f"wrote {write_csv(args.csv, traj, args.controller, options['gains'])}")
    if args.plot is not None:
        print(f"wrote {_plot(args, traj, record, options)}")
    return 0
