"""Types of the compiled extension (crates/ii_py). Call the public API in ``ii_manip`` instead."""

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

SINGULAR_EPS: float

def batch_sim(
    theta: npt.NDArray[np.float64],
    x0: npt.NDArray[np.float64],
    theta_hat0: npt.NDArray[np.float64],
    *,
    controller: str,
    gains: Sequence[float] | None,
    plant: tuple[float, float, float, float, float, float],
    method: str,
    t_final: float,
    rtol: float,
    atol: float,
    dt: float,
    min_step: float,
    max_steps: int | None,
    t_eval: npt.NDArray[np.float64] | None,
    diverge_above: float,
    num_threads: int | None,
) -> dict[str, np.ndarray]: ...
def closed_loop_rhs(
    state: Sequence[float],
    theta: Sequence[float],
    *,
    controller: str,
    gains: Sequence[float] | None,
    plant: tuple[float, float, float, float, float, float],
) -> npt.NDArray[np.float64]: ...
def control(
    state: Sequence[float],
    *,
    controller: str,
    gains: Sequence[float] | None,
    plant: tuple[float, float, float, float, float, float],
) -> float: ...
def lyapunov(
    state: Sequence[float],
    theta: Sequence[float],
    *,
    controller: str,
    gains: Sequence[float] | None,
    plant: tuple[float, float, float, float, float, float],
) -> float: ...
def _panic_in_worker() -> None: ...
