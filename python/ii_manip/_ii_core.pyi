"""Types of the compiled extension (crates/ii_py). Call the public API in ``ii_manip`` instead."""

from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np
import numpy.typing as npt

# The names of CONTROLLERS and METHODS (tests/test_stub.py checks them against the module).
_Controller = Literal["ii", "ii_paper", "bs", "ii_ext"]
_Method = Literal["dopri5", "rk4", "rodas5p", "auto"]

# What the module exports, as pyo3 lists it (stubtest checks the two agree).
__all__ = [
    "batch_sim",
    "closed_loop_rhs",
    "control",
    "lyapunov",
    "initial_state",
    "estimate",
    "load_estimate",
    "state_dim",
    "_panic_in_worker",
    "SINGULAR_EPS",
    "CONTROLLERS",
    "CONTROLLER_GAINS",
    "CONTROLLER_STATE_DIM",
    "METHODS",
    "STATUS_NAMES",
    "OUTPUT_FIELDS",
    "METRICS",
    "__version__",
]

SINGULAR_EPS: float
CONTROLLERS: tuple[str, ...]
CONTROLLER_GAINS: Mapping[str, tuple[str, ...]]
CONTROLLER_STATE_DIM: Mapping[str, int]
METHODS: tuple[str, ...]
STATUS_NAMES: tuple[str, ...]
OUTPUT_FIELDS: tuple[str, ...]
METRICS: tuple[str, ...]
__version__: str

def batch_sim(
    theta: npt.NDArray[np.float64],
    x0: npt.NDArray[np.float64],
    theta_hat0: npt.NDArray[np.float64],
    *,
    controller: _Controller,
    gains: Sequence[float] | None,
    plant: tuple[float, float, float, float, float, float],
    method: _Method,
    t_final: float,
    rtol: float,
    atol: float,
    dt: float,
    min_step: float,
    max_steps: int | None,
    t_eval: npt.NDArray[np.float64] | None,
    diverge_above: float,
    num_threads: int | None,
    u_max: npt.NDArray[np.float64] | None = None,
    plant_true: npt.NDArray[np.float64] | None = None,
    disturbance: npt.NDArray[np.float64] | None = None,
) -> dict[str, np.ndarray]: ...
def closed_loop_rhs(
    state: Sequence[float],
    theta: Sequence[float],
    *,
    controller: _Controller,
    gains: Sequence[float] | None,
    plant: tuple[float, float, float, float, float, float],
    u_max: float | None = None,
    plant_true: Sequence[float] | None = None,
    disturbance: Sequence[float] | None = None,
    t: float = 0.0,
) -> npt.NDArray[np.float64]: ...
def control(
    state: Sequence[float],
    *,
    controller: _Controller,
    gains: Sequence[float] | None,
    plant: tuple[float, float, float, float, float, float],
    u_max: float | None = None,
) -> float: ...
def lyapunov(
    state: Sequence[float],
    theta: Sequence[float],
    *,
    controller: _Controller,
    gains: Sequence[float] | None,
    plant: tuple[float, float, float, float, float, float],
    d0: float = 0.0,
) -> float: ...
def initial_state(
    x0: Sequence[float],
    theta_hat0: Sequence[float],
    *,
    controller: _Controller,
    gains: Sequence[float] | None,
    plant: tuple[float, float, float, float, float, float],
) -> npt.NDArray[np.float64]: ...
def estimate(
    states: npt.NDArray[np.float64],
    *,
    controller: _Controller,
    gains: Sequence[float] | None,
    plant: tuple[float, float, float, float, float, float],
) -> npt.NDArray[np.float64]: ...
def load_estimate(
    states: npt.NDArray[np.float64],
    *,
    controller: _Controller,
    gains: Sequence[float] | None,
    plant: tuple[float, float, float, float, float, float],
) -> npt.NDArray[np.float64]: ...
def state_dim(*, controller: _Controller, gains: Sequence[float] | None) -> int: ...
def _panic_in_worker() -> None: ...
