"""Command line for sweeps (``ii-manip sweep``) and region maps (``ii-manip roa``).

This module is the ``sweep`` command (``add_parser``/``run``, as the ``ii-manip`` registry
expects); :mod:`ii_manip.sweep.roa_cli` exposes the ``roa`` command defined here.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["add_parser", "run", "add_sweep_parser", "run_sweep", "add_roa_parser", "run_roa"]

_FAILURE_EXIT = 130  # conventional exit status after SIGINT


def _types():
    from ii_manip.cli import finite_float, positive_float

    return finite_float, positive_float


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not positive")
    return value


def _u_max_arg(text: str) -> float:
    """argparse type of --u-max: a positive number, ``inf`` for no bound."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0.0:  # also refuses nan
        raise argparse.ArgumentTypeError(f"{text!r} is not positive (use inf for no bound)")
    return value


def _percent_arg(text: str) -> float:
    """argparse type of --plant-tolerance: a percentage in [0, 100)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= value < 100.0:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not in [0, 100): the factors of D and M must stay positive"
        )
    return value


_U_MAX_HELP = (
    "input bound [V]: the plant receives the control clipped to [-V, V] (an amplifier's "
    "saturation); the controllers compute with the unclipped value; inf for no bound "
    "(default: no bound)"
)
_DISTURBANCE_HELP = (
    "load torque d0 + d1 sin(omega t) [N m] on the joint, omega in rad/s, unknown to the "
    "controllers (default: none)"
)


def _add_u_max_and_disturbance(parser: argparse.ArgumentParser) -> None:
    finite_float, _ = _types()
    parser.add_argument("--u-max", type=_u_max_arg, default=None, metavar="V", help=_U_MAX_HELP)
    parser.add_argument(
        "--disturbance",
        nargs=3,
        type=finite_float,
        default=None,
        metavar=("D0", "D1", "OMEGA"),
        help=_DISTURBANCE_HELP,
    )


def _theta_hat0_arg(values: list[str]) -> Any:
    from .distributions import THETA_HAT0_MODES

    if len(values) == 1 and values[0] in THETA_HAT0_MODES:
        return values[0]
    if len(values) == 3:
        try:
            return [float(v) for v in values]
        except ValueError:
            pass
    raise ValueError(
        f"--theta-hat0: expected {' or '.join(THETA_HAT0_MODES)} or three numbers, got {values}"
    )


def _add_solver_options(parser: argparse.ArgumentParser) -> None:
    import ii_manip as im

    from .config import BATCH_OPTIONS

    finite_float, positive_float = _types()
    parser.add_argument(
        "--t-final",
        type=positive_float,
        default=BATCH_OPTIONS["t_final"],
        metavar="S",
        help="final time [s] (default: %(default)s)",
    )
    parser.add_argument(
        "--method",
        choices=im.METHODS,
        default=BATCH_OPTIONS["method"],
        help="integrator (default: %(default)s)",
    )
    parser.add_argument(
        "--rtol",
        type=positive_float,
        default=BATCH_OPTIONS["rtol"],
        help="dopri5 relative tolerance (default: %(default)g)",
    )
    parser.add_argument(
        "--atol",
        type=positive_float,
        default=BATCH_OPTIONS["atol"],
        help="dopri5 absolute tolerance (default: %(default)g)",
    )
    parser.add_argument(
        "--dt",
        type=positive_float,
        default=BATCH_OPTIONS["dt"],
        help="rk4 step [s] (default: %(default)g)",
    )
    parser.add_argument(
        "--max-steps",
        type=_positive_int,
        default=None,
        help="step limit per trajectory (default: batch_sim's)",
    )
    parser.add_argument(
        "--num-threads",
        type=_positive_int,
        default=None,
        help="threads per batch_sim call (default: all cores)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def _solver_options(args: argparse.Namespace) -> dict[str, Any]:
    return {
        "t_final": args.t_final,
        "method": args.method,
        "rtol": args.rtol,
        "atol": args.atol,
        "dt": args.dt,
        "max_steps": args.max_steps,
    }


# ------------------------------------------------------------------------------------ sweep


def add_sweep_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``sweep`` subcommand."""
    import ii_manip as im

    from .runner import DEFAULT_THETA, DEFAULT_X0

    finite_float, _ = _types()
    parser = subparsers.add_parser(
        "sweep",
        help="Monte Carlo sweep over theta and x0; summary table, Parquet and plots",
        description=(
            "Run N samples of (theta, x0, theta_hat0) under each controller, uniformly drawn "
            "from the given boxes (a component with low == high is fixed), and print per "
            "controller the success rate with its 95% Wilson interval, the failure counts and "
            "metric quantiles. With --out, every finished chunk is saved as a Parquet part at "
            "once, so an interrupted sweep can be finished with --resume; a PNG of the summary "
            "plots and a CSV of the summary are written there at the end."
        ),
    )
    parser.add_argument("--n", type=_positive_int, required=True, help="number of samples")
    parser.add_argument(
        "--controllers",
        nargs="+",
        choices=im.CONTROLLERS,
        default=["ii", "bs"],
        help="controllers to run every sample under (default: ii bs)",
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    box = (
        ("--theta-low", DEFAULT_THETA.low, ("T1", "T2", "T3"), "lower corner of the theta box"),
        ("--theta-high", DEFAULT_THETA.high, ("T1", "T2", "T3"), "upper corner of the theta box"),
        ("--x0-low", DEFAULT_X0.low, ("X1", "X2", "X3"), "lower corner of the x0 box"),
        ("--x0-high", DEFAULT_X0.high, ("X1", "X2", "X3"), "upper corner of the x0 box"),
    )
    for flag, default, names, what in box:
        parser.add_argument(
            flag,
            nargs=3,
            type=finite_float,
            default=list(default),
            metavar=names,
            help=f"{what} (default: %(default)s)",
        )
    parser.add_argument(
        "--theta-hat0",
        nargs="+",
        default=["zero"],
        metavar="H",
        help="initial estimates: zero, theta3_known, or three numbers (default: zero)",
    )
    parser.add_argument(
        "--plant-tolerance",
        type=_percent_arg,
        default=None,
        metavar="PCT",
        help="model error: each sample's true plant has D, M, B, Km, H and N multiplied by "
        "factors drawn independently and uniformly from [1 - PCT/100, 1 + PCT/100], while "
        "the controllers use the nominal plant (default: the true plant is the nominal one)",
    )
    _add_u_max_and_disturbance(parser)
    parser.add_argument(
        "--chunk-size",
        type=_positive_int,
        default=None,
        help="samples per chunk (default: about n/50 in [256, 2000])",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output directory: manifest, Parquet parts, summary.png/.csv",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the sweep in --out (same configuration required)",
    )
    dask = parser.add_mutually_exclusive_group()
    dask.add_argument(
        "--dask",
        metavar="ADDRESS",
        default=None,
        help="run chunks on the Dask scheduler at ADDRESS (e.g. tcp://host:8786)",
    )
    dask.add_argument(
        "--dask-local",
        type=_positive_int,
        metavar="N",
        default=None,
        help="run chunks on a local Dask cluster of N single-threaded worker "
        "processes (batch_sim threads per worker default to 1)",
    )
    _add_solver_options(parser)
    return parser


def _dask_executor(args: argparse.Namespace):
    """(executor, closer) for --dask / --dask-local, or (None, no-op)."""
    if args.dask is None and args.dask_local is None:
        return None, lambda: None
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ValueError(
            "--dask/--dask-local need Dask distributed: pip install 'dask[distributed]'"
        ) from exc
    if args.dask is not None:
        client = Client(args.dask)
        cluster = None
    else:
        cluster = LocalCluster(
            n_workers=args.dask_local, threads_per_worker=1, processes=True, dashboard_address=":0"
        )
        client = Client(cluster)

    def close() -> None:
        client.close()
        if cluster is not None:
            cluster.close()

    return client.get_executor(), close


def sweep_conditions(args: argparse.Namespace) -> dict[str, Any]:
    """The ``plant_factor``, ``u_max`` and ``disturbance`` of ``sweep`` for the parsed flags."""
    from .config import PLANT_FIELDS
    from .distributions import Uniform

    out: dict[str, Any] = {}
    if args.plant_tolerance is not None:
        share = args.plant_tolerance / 100.0
        k = len(PLANT_FIELDS)
        out["plant_factor"] = Uniform((1.0 - share,) * k, (1.0 + share,) * k)
    if args.u_max is not None:
        out["u_max"] = args.u_max
    if args.disturbance is not None:
        out["disturbance"] = list(args.disturbance)
    return out


def run_sweep(args: argparse.Namespace) -> int:
    """Execute ``sweep``."""
    import ii_manip as im

    from .distributions import Uniform
    from .result import describe_conditions, format_summary, summary_frame
    from .runner import sweep

    if args.resume and args.out is None:
        raise ValueError("--resume needs --out DIR")
    num_threads = args.num_threads
    if num_threads is None and args.dask_local is not None:
        num_threads = 1  # one core per local worker process; avoids oversubscription
    executor, close = _dask_executor(args)
    try:
        result = sweep(
            args.n,
            controllers=tuple(args.controllers),
            theta=Uniform(args.theta_low, args.theta_high),
            x0=Uniform(args.x0_low, args.x0_high),
            theta_hat0=_theta_hat0_arg(args.theta_hat0),
            seed=args.seed,
            chunk_size=args.chunk_size,
            out=args.out,
            resume=args.resume,
            executor=executor,
            progress=not args.no_progress,
            num_threads=num_threads,
            **sweep_conditions(args),
            **_solver_options(args),
        )
    except KeyboardInterrupt:
        return _FAILURE_EXIT
    finally:
        close()
    # The records, not the pandas frame: printing them need not import pandas.
    records = result.summary_records()
    print(
        f"sweep of {result.n_samples:,} samples, seed {args.seed}, controllers "
        f"{' '.join(result.controllers)}, t_final {args.t_final:g} s, {args.method} "
        f"(ii_manip {im.__version__})"
    )
    described = describe_conditions(result.config)
    if described:
        print(f"conditions: {described}")
    print()
    print(format_summary(records))
    if args.out is not None:
        summary_frame(records).to_csv(args.out / "summary.csv")
        fig = result.plot()
        fig.savefig(args.out / "summary.png", dpi=110)
        print()
        print(
            f"wrote {args.out / 'parts'} (Parquet), {args.out / 'summary.csv'}, "
            f"{args.out / 'summary.png'}"
        )
    return 0


# -------------------------------------------------------------------------------------- roa


def add_roa_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``roa`` subcommand."""
    import ii_manip as im

    finite_float, _ = _types()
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
        choices=im.CONTROLLERS,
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
        "--plant-factor",
        nargs=6,
        type=finite_float,
        default=None,
        metavar=("FD", "FM", "FB", "FKM", "FH", "FN"),
        help="model error: the true plant's D, M, B, Km, H, N are the nominal ones times these "
        "factors, while the controllers use the nominal plant (default: all 1); FD and FM "
        "must be positive",
    )
    _add_u_max_and_disturbance(parser)
    parser.add_argument(
        "--grid",
        nargs="+",
        type=_positive_int,
        default=[101],
        metavar="N",
        help="cells per axis, or NX NY (default: 101)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, metavar="FILE.png", help="write the maps as an image"
    )
    parser.add_argument(
        "--data",
        type=Path,
        default=None,
        metavar="FILE.npz",
        help="write the grids, status and settling times as .npz",
    )
    _add_solver_options(parser)
    return parser


def run_roa(args: argparse.Namespace) -> int:
    """Execute ``roa``."""
    from .roa import describe_map_conditions, plot_roa, roa

    if len(args.grid) not in (1, 2):
        raise ValueError(f"--grid takes N or NX NY, got {args.grid}")
    resolution = args.grid[0] if len(args.grid) == 1 else (args.grid[0], args.grid[1])
    theta_hat0 = _theta_hat0_arg(args.theta_hat0)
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
                    **_solver_options(args),
                )
            )
    except KeyboardInterrupt:
        print("roa interrupted", file=sys.stderr)
        return _FAILURE_EXIT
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
        arrays: dict[str, np.ndarray] = {"x1": first.x1, "x2": first.x2}
        for r in results:
            arrays[f"status_{r.controller}"] = r.status
            arrays[f"settling_time_{r.controller}"] = r.settling_time
        np.savez_compressed(args.data, **arrays)
        print(f"wrote {args.data}")
    return 0


#: The ``sweep`` command for the ``ii-manip`` registry.
add_parser = add_sweep_parser
run = run_sweep
