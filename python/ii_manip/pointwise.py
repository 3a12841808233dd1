"""The closed-loop right-hand side, the control and the Lyapunov functions at one state.

These call the same Rust code the integrators use, so tests and analyses of the laws see
exactly what is simulated.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _ii_core, _validate
from .params import Gains, PlantParams

__all__ = ["closed_loop_rhs", "control", "lyapunov"]


def _common(controller: Any, gains: Any, plant: Any) -> dict:
    ctrl = _validate.controller(controller)
    return {
        "controller": ctrl,
        "gains": _validate.gains(ctrl, gains),
        "plant": _validate.plant(plant),
    }


def closed_loop_rhs(
    state: Any,
    theta: Any,
    *,
    controller: str = "ii",
    plant: PlantParams | None = None,
    gains: Gains | None = None,
) -> np.ndarray:
    """Time derivative of the closed-loop state.

    Parameters
    ----------
    state : array_like, shape (6,)
        ``(x1, x2, x3, theta_hat1, theta_hat2, theta_hat3)``.
    theta : array_like, shape (3,)
        True plant parameters.
    controller, plant, gains
        As in :func:`ii_manip.batch_sim` (a name of :data:`ii_manip.CONTROLLERS` and an
        instance of its gains class).

    Returns
    -------
    ndarray, shape (6,)

    Raises
    ------
    ValueError
        For non-finite inputs, or where ``1 + theta_hat3 * x3**2 <= 1e-8`` (no finite control).

    Examples
    --------
    >>> import ii_manip
    >>> import numpy as np
    >>> ds = ii_manip.closed_loop_rhs([0.1, 0.0, 0.0, 0.0, 0.0, 0.3], [0.1, 0.2, 0.3])
    >>> ds.shape, bool(np.all(ds == 0.0))  # away from the origin the state moves
    ((6,), False)
    >>> bool(np.all(ii_manip.closed_loop_rhs([0.0] * 6, [0.1, 0.2, 0.3]) == 0.0))
    True
    """
    s = _validate.vector("state", state, 6)
    th = _validate.vector("theta", theta, 3)
    return _ii_core.closed_loop_rhs(s, th, **_common(controller, gains, plant))


def control(
    state: Any,
    *,
    controller: str = "ii",
    plant: PlantParams | None = None,
    gains: Gains | None = None,
) -> float:
    """The control input ``u`` at ``state`` (shape (6,)).

    Examples
    --------
    >>> import ii_manip
    >>> ii_manip.control([0.0] * 6)
    0.0
    """
    s = _validate.vector("state", state, 6)
    return _ii_core.control(s, **_common(controller, gains, plant))


def lyapunov(
    state: Any,
    theta: Any,
    *,
    controller: str = "ii",
    plant: PlantParams | None = None,
    gains: Gains | None = None,
) -> float:
    """The controller's Lyapunov function at ``state`` for true parameters ``theta``.

    For "ii" and "ii_paper": ``V = |z|**2 / 2`` with ``z = theta_hat - theta + beta(x)``,
    ``beta = (k1*x1**3, k2*x2**3, 0)``. For "bs": ``V_bs = (z1**2 + z2**2 + z3**2)/2 +
    sum((theta_i - theta_hat_i)**2 / gamma_i)/2`` in the backstepping error coordinates.

    Examples
    --------
    >>> import ii_manip
    >>> ii_manip.lyapunov([0.0, 0.0, 0.0, 0.1, 0.2, 0.3], [0.1, 0.2, 0.3])
    0.0
    """
    s = _validate.vector("state", state, 6)
    th = _validate.vector("theta", theta, 3)
    return _ii_core.lyapunov(s, th, **_common(controller, gains, plant))
