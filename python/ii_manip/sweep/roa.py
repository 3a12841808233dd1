"""Region of attraction: status and settling time over a grid of initial states (x1, x2).

Every cell is one trajectory from x(0) = (x1, x2, x3) (x3 = 0 by default) with fixed θ and
θ̂(0), and optionally fixed stress conditions: factors on the plant's parameters (the true plant
differs from the controllers' model), a bound on the input, a load torque. The grid is split
into bands of rows that run as tasks on the same machinery as sweeps (any executor, responsive
Ctrl-C, optional progress bar); each task rebuilds its rows of the grid from the
specification, so the map is identical however it is split.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._validate import CONTROLLERS
from ..formatting import map_conditions
from ..names import PLANT_FIELDS
from ..params import PlantParams
from ..simulate import batch_sim
from .config import BATCH_OPTIONS, _u_max_config, batch_kwargs
from .distributions import THETA_HAT0_MODES, Distribution
from .execution import run_tasks
from .progress import ProgressBar
from .stored import _gains_config, load_estimators

__all__ = ["roa", "RoaResult", "plot_roa", "describe_map_conditions"]


@dataclasses.dataclass(frozen=True)
class RoaResult:
    """Status and settling time per cell of an initial-state grid.

    Arrays are indexed ``[j, i]`` for the cell ``x(0) = (x1[i], x2[j], x3)``.

    Attributes
    ----------
    controller : str
    theta, theta_hat0 : (3,) float64
    theta_hat0_mode : "zero", "theta3_known" or "given"
    x3 : float
    x1 : (nx,) grid of initial angles; x2 : (ny,) grid of initial velocities
    status : (ny, nx) int8 Status codes
    settling_time, t_reached : (ny, nx) float64
    options : the batch_sim options used
    plant_factor : (6,) factors on the plant's (D, M, B, Km, H, N), or None
    u_max : input bound [V] (``inf`` allowed), or None
    disturbance : (3,) (d0, d1, omega) of the load torque, or None
    load_estimate : (ny, nx) float64 estimate of a constant load torque d0 [N m] at the end
        of each cell's run, where the controller's gains estimate one (``k_load`` or
        ``gamma_load`` above 0); None otherwise
    """

    controller: str
    theta: np.ndarray
    theta_hat0: np.ndarray
    theta_hat0_mode: str
    x3: float
    x1: np.ndarray
    x2: np.ndarray
    status: np.ndarray
    settling_time: np.ndarray
    t_reached: np.ndarray
    options: dict[str, Any]
    plant_factor: np.ndarray | None = None
    u_max: float | None = None
    disturbance: np.ndarray | None = None
    load_estimate: np.ndarray | None = None

    @property
    def plant_true(self) -> np.ndarray | None:
        """(6,) the true plant's (D, M, B, Km, H, N): the nominal plant times the factors."""
        if self.plant_factor is None:
            return None
        return _plant_vector(self.options.get("plant")) * self.plant_factor

    @property
    def success_fraction(self) -> float:
        """Fraction of cells with status OK."""
        return float(np.mean(self.status == 0))

    @property
    def settled_fraction(self) -> float:
        """Fraction of cells that are OK and settled."""
        return float(np.mean((self.status == 0) & np.isfinite(self.settling_time)))

    def initial_states(self) -> np.ndarray:
        """(ny * nx, 3) initial states in row-major cell order."""
        g1, g2 = np.meshgrid(self.x1, self.x2)
        return np.column_stack([g1.ravel(), g2.ravel(), np.full(g1.size, self.x3)])

    def plot(self, ax: Any = None, *, vmax: float | None = None, colorbar: bool = True) -> Any:
        """Draw the map on ``ax`` (a new figure if None); return the axes."""
        from ..plotting.roa import draw_map, new_axes

        if ax is None:
            ax = new_axes()
        draw_map(ax, self, vmax=vmax, colorbar=colorbar)
        return ax


def _theta_hat0(theta: np.ndarray, theta_hat0: Any) -> tuple[np.ndarray, str]:
    if isinstance(theta_hat0, str):
        if theta_hat0 not in THETA_HAT0_MODES:
            raise ValueError(f"theta_hat0 must be a 3-vector or one of {THETA_HAT0_MODES}")
        th = np.zeros(3)
        if theta_hat0 == "theta3_known":
            th[2] = theta[2]
        return th, theta_hat0
    arr = np.asarray(theta_hat0, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"theta_hat0 must have shape (3,), got {arr.shape}")
    return arr, "given"


def _axis(bounds: Sequence[float], count: int, name: str) -> np.ndarray:
    lo, hi = (float(b) for b in bounds)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"{name} must be (low, high) with low < high, got {bounds!r}")
    return np.linspace(lo, hi, count)


def _plant_vector(plant: dict[str, float] | None) -> np.ndarray:
    params = PlantParams() if plant is None else PlantParams(**plant)
    return np.array([getattr(params, name) for name in PLANT_FIELDS], dtype=np.float64)


def _constant(value: Any, name: str, size: int) -> np.ndarray:
    """A finite constant vector of ``size`` numbers, with errors naming the argument."""
    if isinstance(value, Distribution):
        raise TypeError(
            f"{name}: a region map takes {size} constant numbers, not a distribution "
            "(sweep() samples distributions)"
        )
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be {size} numbers, got {value!r}") from None
    if arr.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _conditions(plant_factor: Any, u_max: Any, disturbance: Any) -> dict[str, Any]:
    """The constant conditions of a map, validated, as JSON-able values (only those given)."""
    out: dict[str, Any] = {}
    if plant_factor is not None:
        factors = _constant(plant_factor, "plant_factor", len(PLANT_FIELDS))
        for k, name in enumerate(PLANT_FIELDS[:2]):
            if not factors[k] > 0.0:
                raise ValueError(
                    f"plant_factor: the factor of {name} must be positive, got {factors[k]!r}"
                )
        out["plant_factor"] = factors.tolist()
    if u_max is not None:
        if isinstance(u_max, Distribution):
            raise TypeError("u_max: a region map takes a number, not a distribution")
        out["u_max"] = _u_max_config(u_max)
    if disturbance is not None:
        out["disturbance"] = _constant(disturbance, "disturbance", 3).tolist()
    return out


def _condition_kwargs(spec: dict[str, Any]) -> dict[str, Any]:
    """``batch_sim``'s plant_true, u_max and disturbance of a map specification."""
    cond = spec["conditions"]
    kwargs: dict[str, Any] = {}
    if "plant_factor" in cond:
        true = _plant_vector(spec["options"].get("plant")) * np.asarray(cond["plant_factor"])
        kwargs["plant_true"] = PlantParams(**dict(zip(PLANT_FIELDS, true.tolist())))
    if "u_max" in cond:
        kwargs["u_max"] = float(cond["u_max"])
    if "disturbance" in cond:
        kwargs["disturbance"] = np.asarray(cond["disturbance"], dtype=float)
    return kwargs


@dataclasses.dataclass(frozen=True)
class _RowsTask:
    start: int  # first grid row (x2 index)
    stop: int
    spec: dict[str, Any]
    num_threads: int | None


def _run_rows(task: _RowsTask) -> dict[str, np.ndarray]:
    """Simulate grid rows ``start:stop`` (module level so executors can pickle it)."""
    spec = task.spec
    x1 = _axis(spec["x1_range"], spec["nx"], "x1_range")
    x2 = _axis(spec["x2_range"], spec["ny"], "x2_range")[task.start : task.stop]
    g1, g2 = np.meshgrid(x1, x2)
    x0 = np.column_stack([g1.ravel(), g2.ravel(), np.full(g1.size, spec["x3"])])
    res = batch_sim(
        np.asarray(spec["theta"]),
        x0,
        np.asarray(spec["theta_hat0"]),
        num_threads=task.num_threads,
        **batch_kwargs(spec, spec["controller"]),
        **_condition_kwargs(spec),
    )
    out: dict[str, np.ndarray] = {
        "status": np.asarray(res.status, dtype=np.int8),
        "settling_time": np.asarray(res.settling_time, dtype=np.float64),
        "t_reached": np.asarray(res.t_reached, dtype=np.float64),
    }
    if _estimates_load(spec):
        out["load_estimate"] = np.asarray(res.load_estimate, dtype=np.float64)
    return out


def _estimates_load(spec: dict[str, Any]) -> bool:
    return bool(load_estimators((spec["controller"],), spec["options"]["gains"]))


def roa(
    controller: str,
    theta: Any,
    theta_hat0: Any = "zero",
    x1_range: Sequence[float] = (-1.5, 1.5),
    x2_range: Sequence[float] = (-3.0, 3.0),
    resolution: int | tuple[int, int] = 101,
    *,
    x3: float = 0.0,
    executor: Any = None,
    progress: bool = False,
    num_threads: int | None = None,
    rows_per_task: int | None = None,
    plant: Any = None,
    gains: Any = None,
    plant_factor: Any = None,
    u_max: Any = None,
    disturbance: Any = None,
    **options: Any,
) -> RoaResult:
    """Integrate a grid of initial states (x1, x2, x3) and classify every cell.

    Parameters
    ----------
    controller : one of ``ii_manip.CONTROLLERS``
    theta : (3,) true parameters
    theta_hat0 : (3,) initial estimate, ``"zero"`` or ``"theta3_known"`` (0, 0, θ3)
    x1_range, x2_range : (low, high) of the initial angle and velocity (grid end points
        included)
    resolution : cells per axis, or (nx, ny)
    x3 : initial motor torque of every cell
    executor, progress, num_threads : as for :func:`ii_manip.sweep`
    rows_per_task : grid rows per ``batch_sim`` call (default about 2000 cells per call)
    plant, gains, **options : ``batch_sim`` options (t_final, method, rtol, ...); ``plant`` is
        the controllers' nominal model
    plant_factor : 6 numbers or None: factors on ``plant``'s (D, M, B, Km, H, N); every cell's
        true plant (``batch_sim``'s ``plant_true``) is ``plant``'s parameters times them (the
        factors of D and M must be positive). Constants, unlike :func:`ii_manip.sweep`'s
        distributions: a map varies the initial state only.
    u_max : positive number (``inf`` allowed) or None: the plant receives
        ``clip(u, -u_max, u_max)`` [V]
    disturbance : 3 numbers (d0, d1, omega) or None: the load torque ``d0 + d1 sin(omega t)``
        on the joint

    Returns
    -------
    RoaResult
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
    th = np.asarray(theta, dtype=float)
    if th.shape != (3,):
        raise ValueError(f"theta must have shape (3,), got {th.shape}")
    th_hat, mode = _theta_hat0(th, theta_hat0)
    if isinstance(resolution, (int, np.integer)):
        nx = ny = int(resolution)
    else:
        nx, ny = (int(r) for r in resolution)
    if nx < 2 or ny < 2:
        raise ValueError(f"resolution must be at least 2 cells per axis, got {resolution!r}")
    x1 = _axis(x1_range, nx, "x1_range")
    x2 = _axis(x2_range, ny, "x2_range")
    for key in options:
        if key not in BATCH_OPTIONS:
            raise TypeError(f"unexpected keyword argument {key!r}")
    opts = {**BATCH_OPTIONS, **options}
    if plant is not None and not isinstance(plant, PlantParams):
        raise TypeError(f"plant must be a PlantParams or None, got {type(plant).__name__}")
    opts["plant"] = None if plant is None else dataclasses.asdict(plant)
    opts["gains"] = _gains_config((controller,), gains)
    conditions = _conditions(plant_factor, u_max, disturbance)
    spec = {
        "controller": controller,
        "theta": th.tolist(),
        "theta_hat0": th_hat.tolist(),
        "x1_range": [float(v) for v in x1_range],
        "x2_range": [float(v) for v in x2_range],
        "nx": nx,
        "ny": ny,
        "x3": float(x3),
        "options": opts,
        "conditions": conditions,
    }
    rows = rows_per_task or max(1, 2000 // nx)
    tasks = [_RowsTask(s, min(s + rows, ny), spec, num_threads) for s in range(0, ny, rows)]
    status = np.empty((ny, nx), dtype=np.int8)
    settling = np.empty((ny, nx))
    t_reached = np.empty((ny, nx))
    load = np.empty((ny, nx)) if _estimates_load(spec) else None

    def on_result(task: _RowsTask, out: dict[str, np.ndarray]) -> None:
        shape = (task.stop - task.start, nx)
        status[task.start : task.stop] = out["status"].reshape(shape)
        settling[task.start : task.stop] = out["settling_time"].reshape(shape)
        t_reached[task.start : task.stop] = out["t_reached"].reshape(shape)
        if load is not None:
            load[task.start : task.stop] = out["load_estimate"].reshape(shape)

    bar = ProgressBar(nx * ny, label=f"roa {controller}", unit="cells", enabled=progress)
    try:
        run_tasks(
            _run_rows,
            tasks,
            on_result,
            executor=executor,
            weight=lambda t: (t.stop - t.start) * nx,
            progress=bar,
        )
    finally:
        bar.close()
    return RoaResult(
        controller=controller,
        theta=th,
        theta_hat0=th_hat,
        theta_hat0_mode=mode,
        x3=float(x3),
        x1=x1,
        x2=x2,
        status=status,
        settling_time=settling,
        t_reached=t_reached,
        options=opts,
        plant_factor=None
        if "plant_factor" not in conditions
        else np.asarray(conditions["plant_factor"]),
        u_max=conditions.get("u_max"),
        disturbance=None
        if "disturbance" not in conditions
        else np.asarray(conditions["disturbance"]),
        load_estimate=load,
    )


def plot_roa(results: Sequence[RoaResult], *, figure: Any = None) -> Any:
    """Side-by-side region maps sharing one settling-time scale, inputs in the title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..plotting.roa import plot_roa as draw

    return draw(results, figure=figure)


def describe_map_conditions(result: RoaResult) -> str:
    """One line naming a map's conditions ("" for a map without any)."""
    return map_conditions(result.plant_factor, result.u_max, result.disturbance)
