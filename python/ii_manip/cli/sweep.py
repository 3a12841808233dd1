"""``ii-manip sweep``: a Monte Carlo sweep from the command line (:func:`ii_manip.sweep`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Callable

from .._ii_core import __version__
from .._validate import CONTROLLERS
from ..formatting import sweep_conditions
from ..names import PLANT_FIELDS
from ..sweep import Uniform, sweep
from ..sweep.distributions import THETA_HAT0_MODES
from ..sweep.runner import DEFAULT_THETA, DEFAULT_X0
from ..sweep.summary import format_summary, summary_frame
from ._args import (
    add_conditions,
    add_gains,
    add_solver_options,
    finite_float,
    gains_of,
    initial_estimates,
    percent,
    positive_int,
    solver_options,
)

__all__ = ["add_parser", "run", "sweep_conditions_of", "INTERRUPTED"]

#: The exit status after Ctrl-C (the conventional 128 + SIGINT).
INTERRUPTED = 130


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``sweep`` subcommand."""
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
    parser.add_argument("--n", type=positive_int, required=True, help="number of samples")
    parser.add_argument(
        "--controllers",
        nargs="+",
        choices=CONTROLLERS,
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
        type=percent,
        default=None,
        metavar="PCT",
        help="model error: each sample's true plant has D, M, B, Km, H and N multiplied by "
        "factors drawn independently and uniformly from [1 - PCT/100, 1 + PCT/100], while "
        "the controllers use the nominal plant (default: the true plant is the nominal one)",
    )
    add_conditions(parser)
    add_gains(parser)
    _add_execution(parser)
    add_solver_options(parser)
    return parser


def _add_execution(parser: argparse.ArgumentParser) -> None:
    """Chunks, the output directory and resume, and the Dask executors."""
    parser.add_argument(
        "--chunk-size",
        type=positive_int,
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
        type=positive_int,
        metavar="N",
        default=None,
        help="run chunks on a local Dask cluster of N single-threaded worker "
        "processes (batch_sim threads per worker default to 1)",
    )


def _dask_executor(args: argparse.Namespace) -> tuple[Any, Callable[[], None]]:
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


def sweep_conditions_of(args: argparse.Namespace) -> dict[str, Any]:
    """The ``plant_factor``, ``u_max`` and ``disturbance`` of ``sweep`` for the parsed flags."""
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


def run(args: argparse.Namespace) -> int:
    """Execute ``sweep``."""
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
            theta_hat0=initial_estimates(args.theta_hat0, THETA_HAT0_MODES),
            seed=args.seed,
            chunk_size=args.chunk_size,
            out=args.out,
            resume=args.resume,
            executor=executor,
            progress=not args.no_progress,
            num_threads=num_threads,
            gains=gains_of(args.gains, args.controllers),
            **sweep_conditions_of(args),
            **solver_options(args),
        )
    except KeyboardInterrupt:
        return INTERRUPTED
    finally:
        close()
    # The records, not the pandas frame: printing them need not import pandas.
    records = result.summary_records()
    print(
        f"sweep of {result.n_samples:,} samples, seed {args.seed}, controllers "
        f"{' '.join(result.controllers)}, t_final {args.t_final:g} s, {args.method} "
        f"(ii_manip {__version__})"
    )
    described = sweep_conditions(result.config)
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
