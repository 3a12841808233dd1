"""``sweep``: Monte Carlo over inputs and controllers, in chunks, on any executor; ``replay``.

A chunk is a range of sample indices; its task is a tiny picklable record (chunk number, index
range, configuration). The worker draws the chunk's inputs from ``(seed, indices)`` itself and
calls ``batch_sim`` once per controller, so a row depends only on its sample index and the
configuration: the same for any chunk size, executor, machine count or thread count.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from typing import Any

import numpy as np

from .._ii_core import __version__
from .._memory import refuse_beyond
from ..simulate import batch_sim, simulate
from .columns import CONDITION_COLUMNS, FINAL_COLUMNS, INPUT_COLUMNS, output_fields
from .config import batch_kwargs, build_config, decode_conditions, decode_inputs
from .distributions import Uniform
from .execution import run_tasks
from .progress import ProgressBar
from .result import SweepResult
from .sampling import sample_all
from .store import chunk_ranges, finished_chunks, open_store, read_manifest, read_part, write_part

__all__ = ["sweep", "replay", "run_chunk", "ChunkTask", "DEFAULT_THETA", "DEFAULT_X0"]

#: Default parameter box: every θ_k in [0, 0.3] (θ3 >= 0 is the physical range).
DEFAULT_THETA = Uniform((0.0, 0.0, 0.0), (0.3, 0.3, 0.3))
#: Default initial states: joint angle up to 1 rad either way, at rest, no torque.
DEFAULT_X0 = Uniform((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0))


@dataclasses.dataclass(frozen=True)
class ChunkTask:
    """What a worker needs to compute one chunk (a few hundred bytes pickled)."""

    chunk: int
    start: int
    stop: int
    config: dict[str, Any]
    num_threads: int | None = None


#: Bytes of summaries per sample and controller (outputs, final state, and the sample's share
#: of its inputs), rounded up: what :meth:`SweepResult.allocate` needs.
_BYTES_PER_ROW = 400


def _check_runtime_args(out: Any, executor: Any, max_in_flight: Any) -> None:
    """Refuse wrong ``out``, ``executor`` and ``max_in_flight`` before anything is done."""
    if out is not None and not isinstance(out, (str, os.PathLike)):
        raise TypeError(
            f"out must be a path (str or os.PathLike) or None, got {type(out).__name__}"
        )
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise TypeError(
            "executor must be a concurrent.futures.Executor (an object with submit()) or None, "
            f"got {type(executor).__name__}"
        )
    if max_in_flight is not None:
        if isinstance(max_in_flight, (bool, np.bool_)) or not isinstance(
            max_in_flight, (int, np.integer)
        ):
            raise TypeError(
                f"max_in_flight must be a positive integer or None, "
                f"got {type(max_in_flight).__name__}"
            )
        if max_in_flight < 1:
            raise ValueError(f"max_in_flight must be a positive integer, got {max_in_flight!r}")


def _check_memory(n: int, n_controllers: int, n_condition_columns: int = 0) -> None:
    """Refuse an ``n`` whose summaries cannot fit in memory, before allocating them.

    Without this a huge ``n`` fails inside numpy (MemoryError) or, with enough address space,
    starts a run that can never finish or be held.
    """
    need = float(n) * (n_controllers * _BYTES_PER_ROW + 8 * n_condition_columns)
    refuse_beyond(
        need,
        f"n: {n} samples under {n_controllers} controller(s) need about "
        "{need} of summaries{have}; split the sweep into smaller ones",
    )


def run_chunk(task: ChunkTask) -> dict[str, np.ndarray]:
    """Compute one chunk: long-format columns, rows ordered by (controller, sample).

    This is the function executors run; it must stay importable at module level.
    """
    config = task.config
    theta_d, x0_d, th_hat_d = decode_inputs(config)
    idx = np.arange(task.start, task.stop, dtype=np.int64)
    # One Philox pass for the inputs and the conditions (each from a stream of its own).
    theta, x0, th_hat, conditions = sample_all(
        config["seed"], idx, theta_d, x0_d, th_hat_d, decode_conditions(config)
    )
    controllers = config["controllers"]
    m, k = len(controllers), len(idx)

    def column(dtype: Any) -> tuple[np.ndarray, np.ndarray]:
        # A long column and its (controller, sample) view: block c holds controller c's rows.
        col = np.empty(m * k, dtype=dtype)
        return col, col.reshape(m, k)

    cols: dict[str, np.ndarray] = {}
    cols["controller"], blocks = column(np.int8)
    blocks[:] = np.arange(m, dtype=np.int8)[:, None]
    cols["sample"], blocks = column(np.int64)
    blocks[:] = idx
    for name, arr in (("theta", theta), ("x0", x0), ("theta_hat0", th_hat)):
        for j, col in enumerate(INPUT_COLUMNS[name]):
            cols[col], blocks = column(np.float64)
            blocks[:] = arr[:, j]
    for name, arr in conditions.items():
        values = arr.reshape(k, -1)
        for j, col in enumerate(CONDITION_COLUMNS[name]):
            cols[col], blocks = column(np.float64)
            blocks[:] = values[:, j]
    results = [
        batch_sim(
            theta,
            x0,
            th_hat,
            num_threads=task.num_threads,
            **batch_kwargs(config, c, conditions=conditions),
        )
        for c in controllers
    ]
    for name, dtype in output_fields(config).items():
        cols[name], blocks = column(dtype)
        for c, r in enumerate(results):
            blocks[c] = np.asarray(getattr(r, name), dtype=dtype)
    finals = [np.asarray(r.state_final, dtype=np.float64) for r in results]
    for j, col in enumerate(FINAL_COLUMNS):
        cols[col], blocks = column(np.float64)
        for c, state in enumerate(finals):
            blocks[c] = state[:, j]
    return cols


def sweep(
    n: int,
    *,
    controllers: Any = ("ii", "bs"),
    theta: Any = DEFAULT_THETA,
    x0: Any = DEFAULT_X0,
    theta_hat0: Any = "zero",
    seed: int = 0,
    chunk_size: int | None = None,
    out: str | os.PathLike[str] | None = None,
    resume: bool = False,
    executor: Any = None,
    progress: bool = True,
    num_threads: int | None = None,
    max_in_flight: int | None = None,
    plant: Any = None,
    gains: Any = None,
    plant_factor: Any = None,
    u_max: Any = None,
    disturbance: Any = None,
    **options: Any,
) -> SweepResult:
    """Run ``n`` Monte Carlo samples under each controller and keep per-sample summaries.

    Parameters
    ----------
    n : number of samples; sample ``i`` (0 <= i < n) is run under every controller
    controllers : controller names (see ``ii_manip.CONTROLLERS``)
    theta, x0 : :class:`Distribution` (``Uniform``, ``Normal``, ``Fixed``) or a constant 3-vector
    theta_hat0 : a distribution, a 3-vector, ``"zero"`` (θ̂(0) = 0) or ``"theta3_known"``
        (θ̂(0) = (0, 0, θ3) of the same sample)
    seed : integer in [0, 2**64); sample ``i`` depends only on ``(seed, i)``
    chunk_size : samples per chunk (one ``batch_sim`` call per controller); default about
        n/50 clipped to [256, 2000]; on resume, the stored value
    out : directory for the manifest and one Parquet part per finished chunk
    resume : continue the sweep stored in ``out``, skipping its finished chunks; the
        configuration must be identical (otherwise :class:`SweepConfigError`)
    executor : any ``concurrent.futures.Executor`` (e.g. a Dask ``Client.get_executor()``);
        None runs chunks one after another in this process, each on all cores
    progress : show a progress bar on stderr
    num_threads : threads per ``batch_sim`` call (does not change results)
    max_in_flight : positive bound on submitted unfinished chunks (default: suited to the
        executor)
    plant : ``PlantParams`` or None: the nominal plant the controllers are designed for (and
        the true plant too unless ``plant_factor`` is given)
    gains : ``IIGains``/``BSGains`` (applied to the controllers of that kind), a dict
        ``{controller: gains}``, or None for defaults
    plant_factor : a :class:`Distribution` of 6 components (e.g.
        ``Uniform((0.9,) * 6, (1.1,) * 6)``), 6 numbers, or None: factors on ``plant``'s
        (D, M, B, Km, H, N); sample ``i``'s true plant (``batch_sim``'s ``plant_true``) is
        ``plant``'s parameters times its factors, while the controllers keep ``plant``. The
        factors of D and M must be positive over the whole distribution.
    u_max : a positive number (``inf`` allowed), a 1-component :class:`Distribution` whose
        values are all positive (e.g. ``Uniform([1.0], [5.0])``), or None: the bound of the
        input the plant receives, ``clip(u, -u_max, u_max)`` [V]
    disturbance : a :class:`Distribution` of 3 components, 3 numbers, or None: (d0, d1, omega)
        of the load torque ``d0 + d1 sin(omega t)`` on the joint
    **options : ``batch_sim`` options: t_final, method, rtol, atol, dt, max_steps, min_step,
        diverge_above

    The conditions are drawn like θ, each from a random stream of its own, so sample ``i``'s
    conditions depend only on ``(seed, i)`` and a sweep without them has exactly the samples,
    table and configuration it had before they existed.

    Returns
    -------
    SweepResult

    Raises
    ------
    KeyboardInterrupt
        After Ctrl-C, once pending chunks are cancelled; finished chunks stay in ``out``.
    """
    _check_runtime_args(out, executor, max_in_flight)
    if out is not None and resume and chunk_size is None:
        try:
            chunk_size = read_manifest(out)["config"]["chunk_size"]
        except FileNotFoundError:
            pass
    config = build_config(
        n,
        controllers=controllers,
        theta=theta,
        x0=x0,
        theta_hat0=theta_hat0,
        seed=seed,
        chunk_size=chunk_size,
        plant=plant,
        gains=gains,
        plant_factor=plant_factor,
        u_max=u_max,
        disturbance=disturbance,
        **options,
    )
    n_condition_columns = sum(len(CONDITION_COLUMNS[name]) for name in decode_conditions(config))
    _check_memory(config["n"], len(config["controllers"]), n_condition_columns)
    ranges = chunk_ranges(config["n"], config["chunk_size"])
    result = SweepResult.allocate(config, np.arange(config["n"], dtype=np.int64))
    directory = None
    done: set[int] = set()
    if out is not None:
        directory = open_store(out, config, resume=resume, version=__version__)
        if resume:
            done = finished_chunks(directory, config)
            for c in sorted(done):
                result.fill(ranges[c][0], read_part(directory, c, config))
    tasks = [
        ChunkTask(c, start, stop, config, num_threads)
        for c, (start, stop) in enumerate(ranges)
        if c not in done
    ]
    written = len(done)

    def on_result(task: ChunkTask, cols: dict[str, np.ndarray]) -> None:
        nonlocal written
        if directory is not None:
            write_part(directory, task.chunk, task.start, task.stop, cols, config)
        written += 1
        result.fill(task.start, cols)

    bar = ProgressBar(
        config["n"],
        initial=sum(ranges[c][1] - ranges[c][0] for c in done),
        label="sweep",
        enabled=progress,
    )
    try:
        run_tasks(
            run_chunk,
            tasks,
            on_result,
            executor=executor,
            weight=lambda t: t.stop - t.start,
            progress=bar,
            max_in_flight=max_in_flight,
        )
    except KeyboardInterrupt:
        bar.close()
        if directory is not None:
            msg = (
                f"sweep interrupted: {written} of {len(ranges)} chunks are saved in {directory}; "
                "run it again with resume=True (CLI: --resume) to finish"
            )
        else:
            msg = "sweep interrupted: nothing was saved (no output directory)"
        print(msg, file=sys.stderr, flush=True)
        raise
    bar.close()
    return result


def replay(
    seed_or_result: Any,
    i: int,
    *,
    controller: str | None = None,
    theta: Any = None,
    x0: Any = None,
    theta_hat0: Any = None,
    t_eval: Any = None,
    **options: Any,
):
    """Re-run sample ``i`` of a sweep with a ``t_eval`` grid, for plotting its trajectory.

    Parameters
    ----------
    seed_or_result : a :class:`SweepResult`, a sweep directory (path), or a seed (int); with a
        seed, ``theta``, ``x0``, ``theta_hat0`` and ``options`` (including ``plant_factor``,
        ``u_max`` and ``disturbance``) describe the sweep as in :func:`sweep` (same defaults)
    i : sample index
    controller : controller to run; default the sweep's first controller
    t_eval : output times (default: ``simulate``'s 0.01 s grid on [0, t_final])
    **options : with a seed, the sweep's ``batch_sim`` options (and ``plant``, ``gains``);
        with a result or directory, overrides of its options (e.g. ``t_final``)

    Returns
    -------
    ii_manip.Trajectory
    """
    if isinstance(seed_or_result, SweepResult):
        config = seed_or_result.config
    elif isinstance(seed_or_result, (str, os.PathLike)):
        config = read_manifest(seed_or_result)["config"]
    else:
        ctrl = controller if controller is not None else "ii"
        plant = options.pop("plant", None)
        gains = options.pop("gains", None)
        conditions = {
            name: options.pop(name, None) for name in ("plant_factor", "u_max", "disturbance")
        }
        config = build_config(
            max(int(i) + 1, 1),
            controllers=(ctrl,),
            theta=DEFAULT_THETA if theta is None else theta,
            x0=DEFAULT_X0 if x0 is None else x0,
            theta_hat0="zero" if theta_hat0 is None else theta_hat0,
            seed=seed_or_result,
            chunk_size=1,
            plant=plant,
            gains=gains,
            **conditions,
            **options,
        )
        options = {}
    if isinstance(seed_or_result, (SweepResult, str, os.PathLike)) and any(
        v is not None for v in (theta, x0, theta_hat0)
    ):
        raise TypeError("theta, x0 and theta_hat0 come from the sweep; pass them only with a seed")
    if controller is None:
        controller = config["controllers"][0]
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= int(i) < config["n"]:
        raise ValueError(f"i must be a sample index in [0, {config['n']}), got {i!r}")
    theta_d, x0_d, th_hat_d = decode_inputs(config)
    th, x, th_hat, conditions = sample_all(
        config["seed"], np.array([int(i)]), theta_d, x0_d, th_hat_d, decode_conditions(config)
    )
    if controller in config["controllers"]:
        kwargs = batch_kwargs(config, controller, conditions=conditions)
    else:
        kwargs = batch_kwargs(
            {**config, "options": {**config["options"], "gains": {}}},
            controller,
            conditions=conditions,
        )
    kwargs.update(options)
    if t_eval is not None:
        kwargs["t_eval"] = t_eval
    return simulate(th[0], x[0], th_hat[0], **kwargs)
