"""The closed-loop right-hand side, the control, the Lyapunov functions, the initial state and
the estimate of theta at one state.

These call the same Rust code the integrators use, so tests and analyses of the laws see
exactly what is simulated. A state is ``(x1, x2, x3, theta_hat1, theta_hat2, theta_hat3)``
followed by the controller's own states: "ii_ext" appends ``x4 = u``, so its states have 7
values (``CONTROLLER_STATE_DIM``); gains that estimate a load torque (``k_load > 0``) append
one more last value, the load estimator's ``theta_hat4``
(:meth:`ii_manip.controllers.ControllerInfo.state_dim_of`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _ii_core, _validate
from .controllers import REGISTRY
from .params import Gains, PlantParams

__all__ = ["closed_loop_rhs", "control", "estimate", "initial_state", "load_estimate", "lyapunov"]


def _common(controller: Any, gains: Any, plant: Any) -> dict:
    ctrl = _validate.controller(controller)
    return {
        "controller": ctrl,
        "gains": _validate.gains(ctrl, gains),
        "plant": _validate.plant(plant),
    }


def _state(state: Any, controller: Any, gains: Any) -> list[float]:
    """``state`` checked against the length of ``controller``'s state under ``gains``."""
    dim = _dim(controller, gains)
    return _validate.vector("state", state, dim)


def _dim(controller: Any, gains: Any) -> int:
    return REGISTRY[_validate.controller(controller)].state_dim_of(gains)


def _conditions(u_max: Any, plant_true: Any, disturbance: Any, t: Any = 0.0) -> dict:
    """The conditions of one state as the core takes them, checked as ``batch_sim`` checks a
    row's (the messages name the argument)."""
    lim = _validate.u_max(u_max, 1)
    true = _validate.plant_true(plant_true, 1)
    dist = _validate.disturbance(disturbance, 1)
    return {
        "u_max": None if lim is None else float(lim[0]),
        "plant_true": None if true is None else [float(v) for v in true[0]],
        "disturbance": None if dist is None else [float(v) for v in dist[0]],
        "t": _validate.real("t", t),
    }


def closed_loop_rhs(
    state: Any,
    theta: Any,
    *,
    controller: str = "ii",
    plant: PlantParams | None = None,
    gains: Gains | None = None,
    u_max: Any = None,
    plant_true: Any = None,
    disturbance: Any = None,
    t: float = 0.0,
) -> np.ndarray:
    """Time derivative of the closed-loop state, under the conditions of a row of
    :func:`ii_manip.batch_sim` at time ``t``.

    Parameters
    ----------
    state : array_like, shape (6,) or (7,) (one more with a load estimate)
        ``(x1, x2, x3, theta_hat1, theta_hat2, theta_hat3)``, then ``x4 = u`` for "ii_ext",
        then the load estimator's ``theta_hat4`` where the gains have ``k_load > 0``.
    theta : array_like, shape (3,)
        True plant parameters.
    controller, plant, gains
        As in :func:`ii_manip.batch_sim` (a name of :data:`ii_manip.CONTROLLERS` and an
        instance of its gains class).
    u_max, plant_true, disturbance
        One row's conditions, as in :func:`ii_manip.batch_sim` (a number, a PlantParams or
        ``(D, M, B, Km, H, N)``, and ``(d0, d1, omega)``; None: none): the plant receives
        ``clip(u, -u_max, u_max)``, moves as ``plant_true`` and meets the load torque
        ``d0 + d1*sin(omega*t)``; the controller computes from ``plant``.
    t : float
        The time, for the load's ``sin(omega*t)`` (the closed loop is otherwise autonomous).

    Returns
    -------
    ndarray, shape like ``state``

    Raises
    ------
    ValueError
        For non-finite inputs, a state of the wrong length, or where the controller's input gain
        is singular (``1 + theta_hat3 * x3**2 <= 1e-8``; for "ii_ext" the same with its estimate
        of theta3): no finite control exists there.

    Examples
    --------
    >>> import ii_manip
    >>> import numpy as np
    >>> ds = ii_manip.closed_loop_rhs([0.1, 0.0, 0.0, 0.0, 0.0, 0.3], [0.1, 0.2, 0.3])
    >>> ds.shape, bool(np.all(ds == 0.0))  # away from the origin the state moves
    ((6,), False)
    >>> bool(np.all(ii_manip.closed_loop_rhs([0.0] * 6, [0.1, 0.2, 0.3]) == 0.0))
    True

    A constant load of 1 N m adds D0 * d0 to x2' (D0 = 1 here):

    >>> float(ii_manip.closed_loop_rhs([0.0] * 6, [0.1, 0.2, 0.3], disturbance=(1, 0, 0))[1])
    1.0
    """
    s = _state(state, controller, gains)
    th = _validate.vector("theta", theta, 3)
    cond = _conditions(u_max, plant_true, disturbance, t)
    return _ii_core.closed_loop_rhs(s, th, **_common(controller, gains, plant), **cond)


def control(
    state: Any,
    *,
    controller: str = "ii",
    plant: PlantParams | None = None,
    gains: Gains | None = None,
    u_max: Any = None,
) -> float:
    """The control input the plant receives at ``state`` (shape (6,), or (7,) for "ii_ext",
    whose ``u`` is its x4; one more value with a load estimate): the law's, within the voltage
    limit ``u_max`` (a number, as in :func:`ii_manip.batch_sim`; None: no limit). "ii_ext"
    with anti-windup also takes the limit into its law. The true plant and the load do not
    enter the control.

    Examples
    --------
    >>> import ii_manip
    >>> ii_manip.control([0.0] * 6)
    0.0
    """
    s = _state(state, controller, gains)
    lim = _conditions(u_max, None, None)["u_max"]
    return _ii_core.control(s, **_common(controller, gains, plant), u_max=lim)


def lyapunov(
    state: Any,
    theta: Any,
    *,
    controller: str = "ii",
    plant: PlantParams | None = None,
    gains: Gains | None = None,
    disturbance: Any = None,
) -> float:
    """The controller's Lyapunov function at ``state`` for true parameters ``theta``.

    For "ii" and "ii_paper": ``V = |z|**2 / 2`` with ``z = theta_hat - theta + beta(x)``,
    ``beta = (k1*x1**3, k2*x2**3, 0)``. For "bs": ``V_bs = (z1**2 + z2**2 + z3**2)/2 +
    sum((theta_i - theta_hat_i)**2 / gamma_i)/2`` in the backstepping error coordinates. For
    "ii_ext": ``U = zeta**2/2 + e4**2/2 + sum(p_i * z_i**2)/2`` with ``z = theta_hat + beta(x) -
    theta``, ``p1 = 1/(12*kappa*k1)``, ``p2 = 1/(6*kappa*k2)``,
    ``p3 = (1/(2*delta) + 1/(4*kappa))/gamma3``.

    With a load estimate ("ii" with ``k_load > 0``): ``V = z1**2/2 + z2**2/(6*k2) +
    z3**2/2 + D0*z4**2/(2*k_load)``, with ``z4 = theta_hat4 + k_load*x2 - d0`` the error of
    the load estimate; ``d0`` is the constant part of ``disturbance`` = ``(d0, d1, omega)``
    (as in :func:`ii_manip.batch_sim`; None: no load). Along the closed loop with a constant
    load, ``V' = -3*k1*x1**4*z1**2 - (x2**2*z2 + D0*z4)**2``. For "ii_ext" with
    ``k_load > 0``, ``U`` gains ``p4*z4**2/2``, ``p4 = D0/(2*kappa*k_load)``; for "bs" with
    ``gamma_load > 0``, ``V_bs`` gains ``(d0 - d_hat)**2/(2*gamma_load)``. Without a load
    estimate ``disturbance`` does not enter the function.

    Examples
    --------
    >>> import ii_manip
    >>> ii_manip.lyapunov([0.0, 0.0, 0.0, 0.1, 0.2, 0.3], [0.1, 0.2, 0.3])
    0.0
    """
    s = _state(state, controller, gains)
    th = _validate.vector("theta", theta, 3)
    dist = _conditions(None, None, disturbance)["disturbance"]
    d0 = 0.0 if dist is None else dist[0]
    return _ii_core.lyapunov(s, th, **_common(controller, gains, plant), d0=d0)


def initial_state(
    x0: Any,
    theta_hat0: Any,
    *,
    controller: str = "ii",
    plant: PlantParams | None = None,
    gains: Gains | None = None,
) -> np.ndarray:
    """The closed-loop state a run starts from, as :func:`ii_manip.batch_sim` builds it.

    ``(x0, theta_hat0)``, then the controller's own states: for "ii_ext" the input ``x4(0)``
    that makes its input error ``e4 = x4 - alpha`` zero; where no real input does, the static
    law (alpha with theta_hat3(0) for vartheta3), from which ``e4`` is steered to zero. With
    a load estimate, ``theta_hat4(0) = 0`` last.

    Examples
    --------
    >>> import ii_manip
    >>> ii_manip.initial_state([0.5, 0.0, 0.0], [0.0, 0.0, 0.3]).shape
    (6,)
    >>> s = ii_manip.initial_state([0.5, 0.0, 0.0], [0.0, 0.0, 0.0], controller="ii_ext")
    >>> s.shape, bool(s[6] == ii_manip.control(s, controller="ii_ext"))
    ((7,), True)
    """
    x = _validate.vector("x0", x0, 3)
    th = _validate.vector("theta_hat0", theta_hat0, 3)
    return _ii_core.initial_state(x, th, **_common(controller, gains, plant))


def estimate(
    state: Any,
    *,
    controller: str = "ii",
    plant: PlantParams | None = None,
    gains: Gains | None = None,
) -> np.ndarray:
    """The controller's estimate of theta at one state or at many.

    The estimate each law converges to theta with: ``theta_hat + beta(x)`` for the I&I laws
    (``beta = (k1*x1**3, k2*x2**3, 0)`` for "ii" and "ii_paper", and for "ii_ext" also
    ``beta3 = gamma3*M0*x3**3*x4/3``), ``theta_hat`` for "bs". The metric ``est_error`` is the
    distance of this estimate from theta at the end of a run.

    Parameters
    ----------
    state : array_like, shape (..., 6), or (..., 7) for "ii_ext" (one more with a load estimate)
        Closed-loop states, the last axis as in :func:`closed_loop_rhs`; every value finite.
    controller, plant, gains
        As in :func:`ii_manip.batch_sim`.

    Returns
    -------
    ndarray, shape (..., 3)
        The estimate of (theta1, theta2, theta3) at each state.

    Raises
    ------
    ValueError
        For an unknown controller, a last axis of the wrong length, or a non-finite value
        (the message names its place).

    Examples
    --------
    >>> import ii_manip
    >>> ii_manip.estimate([1.0, 2.0, 0.0, 0.1, 0.2, 0.3], controller="ii").tolist()
    [1.1, 8.2, 0.3]
    >>> ii_manip.estimate([[1.0, 2.0, 0.0, 0.1, 0.2, 0.3]] * 2, controller="bs").shape
    (2, 3)
    """
    common = _common(controller, gains, plant)
    states, rows = _rows(state, common["controller"], gains)
    return _ii_core.estimate(rows, **common).reshape(*states.shape[:-1], 3)


def load_estimate(
    state: Any,
    *,
    controller: str = "ii",
    plant: PlantParams | None = None,
    gains: Gains | None = None,
) -> np.ndarray:
    """The controller's estimate of a constant load torque ``d0`` (N m) at one state or at
    many: ``theta_hat4 + k_load * x2`` for "ii" and "ii_ext" with ``k_load > 0``, the state
    ``d_hat`` itself for "bs" with ``gamma_load > 0``; NaN for a controller or gains without
    a load estimate. ``BatchResult.load_estimate`` is this at the end of a run.

    Parameters
    ----------
    state : array_like, shape (..., state length)
        Closed-loop states as in :func:`estimate`.
    controller, plant, gains
        As in :func:`ii_manip.batch_sim`.

    Returns
    -------
    ndarray, shape (...)

    Examples
    --------
    >>> import ii_manip
    >>> g = ii_manip.IIGains(k_load=2.0)
    >>> float(ii_manip.load_estimate([0.0, 0.5, 0.0, 0.0, 0.0, 0.3, 0.25], gains=g))
    1.25
    >>> bool(np.isnan(ii_manip.load_estimate([0.0] * 6)))
    True
    """
    common = _common(controller, gains, plant)
    states, rows = _rows(state, common["controller"], gains)
    return _ii_core.load_estimate(rows, **common).reshape(states.shape[:-1])


def _rows(state: Any, controller: str, gains: Any) -> tuple[np.ndarray, np.ndarray]:
    """``state`` as an array, and its states as contiguous rows of the controller's length."""
    dim = _dim(controller, gains)
    states = _validate.real_array("state", state)
    if states.ndim == 0 or states.shape[-1] != dim:
        raise ValueError(
            f"state: controller {controller!r} has a state of {dim} values with these gains; "
            f"expected shape (..., {dim}), got {states.shape}"
        )
    return states, np.ascontiguousarray(states.reshape(-1, dim))
