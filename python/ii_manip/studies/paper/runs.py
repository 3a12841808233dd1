"""What the paper's study runs: the reference scenarios under every controller at tight
tolerance, and the JSON-ready record of each run."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..._validate import CONTROLLERS
from ...controllers import REGISTRY
from ...names import METRICS
from ...params import Gains, PlantParams
from ...pointwise import estimate
from ...scenarios import Scenario
from ...simulate import default_grid, simulate
from ...solver import TIGHT, SolverSettings
from ...status import Status

__all__ = [
    "METRIC_FIELDS",
    "COUNT_FIELDS",
    "RECORD_FIELDS",
    "CONTROLLER_LABELS",
    "SOLVER",
    "SAMPLE_DT",
    "default_gains",
    "simulation_options",
    "run_scenario",
    "run_all",
    "parameter_estimates",
    "finite_or_none",
    "run_record",
    "series_of",
]

#: Metric fields of a result, in the order the tables show them (model specification, sec. 6).
METRIC_FIELDS = METRICS
#: Integrator work counters of a result.
COUNT_FIELDS = ("n_steps", "n_rejected", "n_rhs")
#: Every field of one run record in ``metrics.json``.
RECORD_FIELDS = (
    "status",
    "status_code",
    "t_reached",
    "escape_time",
    *METRIC_FIELDS,
    *COUNT_FIELDS,
    "state_final",
    "estimate_final",
)
#: Each controller's name in tables, legends and titles (from the registry).
CONTROLLER_LABELS = {c: entry.label for c, entry in REGISTRY.items()}

#: The integrator settings of every reproduced run.
SOLVER = TIGHT
#: Spacing of the saved samples [s] (figures, CSV); metrics do not depend on it.
SAMPLE_DT = 0.01


def default_gains(controller: str) -> Gains:
    """The design gains of `controller`: the defaults of its gains class.

    For I&I these are the paper's delta = k1 = k2 = 1.
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller: unknown {controller!r} (expected one of {CONTROLLERS})")
    return REGISTRY[controller].gains()


def simulation_options(
    controller: str, t_final: float, solver: SolverSettings = SOLVER
) -> dict[str, Any]:
    """Keyword arguments of :func:`ii_manip.simulate` / :func:`ii_manip.batch_sim` for one run:
    the solver's settings, samples every :data:`SAMPLE_DT` and the paper's plant and gains."""
    return {
        "controller": controller,
        "t_final": t_final,
        **solver.options(),
        "t_eval": default_grid(t_final, SAMPLE_DT),
        "plant": PlantParams(),
        "gains": default_gains(controller),
    }


def run_scenario(
    scenario: Scenario,
    controllers: Sequence[str] = CONTROLLERS,
    solver: SolverSettings = SOLVER,
) -> dict[str, Any]:
    """Simulate `scenario` under each controller; return {controller: Trajectory}."""
    return {
        c: simulate(
            np.asarray(scenario.theta, dtype=float),
            np.asarray(scenario.x0, dtype=float),
            np.asarray(scenario.theta_hat0, dtype=float),
            **simulation_options(c, scenario.t_final, solver),
        )
        for c in controllers
    }


def run_all(
    scenarios: Sequence[Scenario], solver: SolverSettings = SOLVER
) -> dict[str, dict[str, Any]]:
    """{scenario key: {controller: Trajectory}} for every scenario and controller."""
    return {s.key: run_scenario(s, CONTROLLERS, solver) for s in scenarios}


def parameter_estimates(
    states: Any, controller: str, plant: PlantParams | None = None, gains: Any = None
) -> np.ndarray:
    """The controller's estimate of theta (:func:`ii_manip.estimate`, under `gains`, None for
    the defaults) at closed-loop states (..., state length under the gains); NaN where a state
    is not finite (after a failure).

    Raises
    ------
    ValueError
        For a name that is not a controller, or states of another length.
    """
    states = np.asarray(states, dtype=float)
    known = controller in REGISTRY
    dim = REGISTRY[controller].state_dim_of(gains) if known else states.shape[-1]
    if states.ndim == 0 or states.shape[-1] != dim:
        # estimate() names the controller and the expected length.
        return estimate(states, controller=controller, plant=plant, gains=gains)
    out = np.full((*states.shape[:-1], 3), np.nan)
    finite = np.all(np.isfinite(states), axis=-1)
    if np.any(finite):
        used = default_gains(controller) if gains is None else gains
        out[finite] = estimate(states[finite], controller=controller, plant=plant, gains=used)
    return out


def finite_or_none(value: float) -> float | None:
    """`value` as a float, None if it is NaN or infinite (null in the JSON)."""
    value = float(value)
    return value if math.isfinite(value) else None


def run_record(traj: Any, controller: str, gains: Any = None) -> dict[str, Any]:
    """The JSON-ready record of one trajectory under `gains` (None: the defaults): every
    field of :data:`RECORD_FIELDS`.

    NaN (a settling time that does not exist, ...) becomes None, written as null.
    """
    status = Status(int(traj.status))
    failed = status != Status.OK
    record: dict[str, Any] = {
        "status": status.name,
        "status_code": int(status),
        "t_reached": float(traj.t_reached),
        "escape_time": float(traj.t_reached) if failed else None,
    }
    for name in METRIC_FIELDS:
        record[name] = finite_or_none(getattr(traj, name))
    for name in COUNT_FIELDS:
        record[name] = int(getattr(traj, name))
    state_final = np.asarray(traj.state_final, dtype=float)
    record["state_final"] = [finite_or_none(v) for v in state_final]
    record["estimate_final"] = [
        finite_or_none(v) for v in parameter_estimates(state_final, controller, gains=gains)
    ]
    return record


def series_of(traj: Any, controller: str, gains: Any = None) -> Any:
    """A :class:`ii_manip.plotting.trajectories.Series` of one trajectory under `gains`
    (None: the defaults)."""
    from ...plotting.trajectories import Series

    failed = Status(int(traj.status)) != Status.OK
    settling = float(traj.settling_time)
    state_final = np.asarray(traj.state_final, dtype=float)
    return Series(
        key=controller,
        label=CONTROLLER_LABELS.get(controller, controller),
        t=np.asarray(traj.t, dtype=float),
        states=np.asarray(traj.states, dtype=float),
        estimates=parameter_estimates(traj.states, controller, gains=gains),
        u=np.asarray(traj.u, dtype=float),
        settling_time=settling if math.isfinite(settling) else None,
        escape_time=float(traj.t_reached) if failed else None,
        final_state=state_final if failed else None,
        final_estimates=(
            parameter_estimates(state_final, controller, gains=gains) if failed else None
        ),
    )
