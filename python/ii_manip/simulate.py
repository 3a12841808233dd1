"""Batch and single-trajectory simulation of the closed loops."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from . import _ii_core, _memory, _validate
from .names import METRICS
from .params import Gains, PlantParams
from .solver import DEFAULT, DEFAULT_T_FINAL
from .status import Status

__all__ = ["batch_sim", "simulate", "default_grid", "BatchResult", "Trajectory", "METRICS"]


@dataclass(frozen=True)
class BatchResult:
    """Outputs of :func:`batch_sim`, one entry per row of the inputs.

    Attributes
    ----------
    status : ndarray, shape (N,), int8
        :class:`Status` code of each trajectory (0 = OK).
    t_reached : ndarray, shape (N,)
        Time of the last accepted point (``t_final`` for OK rows).
    state_final : ndarray, shape (N, 6), or (N, 7) for "ii_ext" (one more with a load estimate)
        ``(x1, x2, x3, theta_hat1, theta_hat2, theta_hat3)`` at ``t_reached``, then the
        controller's own states: ``x4 = u`` for "ii_ext", then the load estimator's
        ``theta_hat4`` where the gains estimate a load torque (``k_load > 0``).
    n_steps, n_rejected, n_rhs : ndarray, shape (N,), int64
        Accepted steps, rejected steps and right-hand-side evaluations.
    n_jac, n_lu : ndarray, shape (N,), int64
        Jacobians and LU factorisations of ``rodas5p`` and ``auto`` (zero for the explicit
        methods). A Jacobian (exact, by dual numbers) replaces ``state_dim + 1`` right-hand
        sides of a finite-difference one; its value also gives the right-hand side at its point.
    n_switch : ndarray, shape (N,), int64
        Switches of ``auto`` between Dormand-Prince and Rodas5P (zero for the other methods).
    settling_time, overshoot, iae, ise, u_energy, u_peak, est_error : ndarray, shape (N,)
        Metrics. ``settling_time`` is NaN unless the row is OK and ends inside the band; for a
        failed row the integrals and peaks cover ``[0, t_reached]``.
    load_estimate : ndarray, shape (N,)
        The controller's estimate of a constant load torque ``d0`` (N m) at ``state_final``
        (:func:`ii_manip.load_estimate`); NaN for a controller or gains without a load
        estimate. A load-estimating controller's rows run one at a time (the core's scalar
        path, not its SIMD lanes), with the same results whatever ``num_threads``.
    t : ndarray, shape (T,) or None
        The requested output times (``t_eval``).
    states : ndarray, shape (N, T, state length) or None
        States at ``t``; NaN after a failure.
    u : ndarray, shape (N, T) or None
        Control at ``t``; NaN after a failure.
    """

    status: np.ndarray
    t_reached: np.ndarray
    state_final: np.ndarray
    n_steps: np.ndarray
    n_rejected: np.ndarray
    n_rhs: np.ndarray
    n_jac: np.ndarray
    n_lu: np.ndarray
    n_switch: np.ndarray
    settling_time: np.ndarray
    overshoot: np.ndarray
    iae: np.ndarray
    ise: np.ndarray
    u_energy: np.ndarray
    u_peak: np.ndarray
    est_error: np.ndarray
    load_estimate: np.ndarray
    t: np.ndarray | None = None
    states: np.ndarray | None = None
    u: np.ndarray | None = None

    @classmethod
    def _from_fields(cls, values: dict) -> BatchResult:
        # The frozen dataclass's __init__ sets each field through object.__setattr__, which
        # costs more than a small batch's integration; the fields come complete from the core.
        obj = object.__new__(cls)
        obj.__dict__.update(values)
        return obj

    def __len__(self) -> int:
        return int(self.status.shape[0])

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of the rows that reached ``t_final``."""
        return self.status == Status.OK

    def metrics(self) -> dict:
        """The metric arrays by name."""
        return {name: getattr(self, name) for name in METRICS}


_FIELDS = frozenset(f.name for f in fields(BatchResult))


@dataclass(frozen=True)
class Trajectory:
    """One simulated trajectory (see :class:`BatchResult` for the meaning of each field)."""

    status: Status
    t_reached: float
    state_final: np.ndarray
    n_steps: int
    n_rejected: int
    n_rhs: int
    n_jac: int
    n_lu: int
    n_switch: int
    settling_time: float
    overshoot: float
    iae: float
    ise: float
    u_energy: float
    u_peak: float
    est_error: float
    load_estimate: float
    t: np.ndarray
    states: np.ndarray
    u: np.ndarray

    @property
    def x(self) -> np.ndarray:
        """Plant states ``(x1, x2, x3)`` at ``t``, shape (T, 3)."""
        return self.states[:, :3]

    @property
    def theta_hat(self) -> np.ndarray:
        """Estimator states at ``t``, shape (T, 3)."""
        return self.states[:, 3:6]

    def metrics(self) -> dict:
        """The metrics by name."""
        return {name: getattr(self, name) for name in METRICS}


def batch_sim(
    theta: Any,
    x0: Any,
    theta_hat0: Any = None,
    *,
    controller: str = "ii",
    t_final: float = DEFAULT_T_FINAL,
    method: str = DEFAULT.method,
    rtol: float = DEFAULT.rtol,
    atol: float = DEFAULT.atol,
    dt: float = DEFAULT.dt,
    max_steps: int | None = DEFAULT.max_steps,
    min_step: float = DEFAULT.min_step,
    t_eval: Any = None,
    plant: PlantParams | None = None,
    gains: Gains | None = None,
    diverge_above: float = DEFAULT.diverge_above,
    num_threads: int | None = None,
    u_max: Any = None,
    plant_true: Any = None,
    disturbance: Any = None,
) -> BatchResult:
    """Simulate N closed-loop trajectories in parallel.

    Every row is integrated independently (in Rust, with the GIL released), so a row's result
    does not depend on the other rows or on ``num_threads``. Failures (divergence, a singular
    input gain, ...) are reported per row in ``status``; only a bad call raises.

    Parameters
    ----------
    theta : array_like, shape (N, 3) or (3,)
        True plant parameters of each trajectory. A (3,) array applies to every row.
    x0 : array_like, shape (N, 3) or (3,)
        Initial plant state ``(x1, x2, x3)``.
    theta_hat0 : array_like, shape (N, 3) or (3,), optional
        Initial estimates; zeros by default.
    controller : str
        One of :data:`ii_manip.CONTROLLERS`; its entry in :data:`ii_manip.controllers.REGISTRY`
        says what it is (``label``) and which gains it takes.
    t_final : float
        End time, > 0.
    method : str
        One of :data:`ii_manip.METHODS`: adaptive Dormand-Prince 5(4) ("dopri5", with ``rtol``,
        ``atol``), classic RK4 with fixed step ``dt`` ("rk4"), or the stiff Rosenbrock method
        Rodas5P ("rodas5p", with ``rtol``, ``atol``, ``min_step`` and the step control of
        ``dopri5``; exact Jacobians by dual numbers, output times by its own continuous
        extension). Use ``rodas5p`` where ``dopri5`` ends rows with ``MAX_STEPS`` on a
        stiff loop (``ii_ext`` with a large ``gamma3``). "auto" runs ``dopri5`` and switches
        a row to Rodas5P where Hairer's stiffness test fires, and back where the stiffness
        ends (``n_switch`` counts the switches); a row that never turns stiff gets the bits
        ``dopri5`` gives it (the test runs on the SIMD lanes; a stiff row goes on alone).
    rtol, atol : float
        Tolerances of the adaptive methods (RMS norm over the closed-loop states).
    dt : float
        Step of ``rk4`` (the last step is shortened to land on ``t_final``).
    max_steps : int, optional
        Attempted-step budget per trajectory (both methods' under ``auto``): default 100 000
        for the adaptive methods, 10 000 000 for ``rk4``. Exhausting it gives ``MAX_STEPS``.
        An ``rk4`` request that needs more steps than the default budget (``t_final / dt``
        above 10^7) is refused unless ``max_steps`` is given.
    min_step : float
        Smallest step ``dopri5``, ``rodas5p`` or ``auto`` may take (besides ``16 * eps * |t|``
        and the smallest normal double; a last step covering the rest of the span is always
        allowed); below it the row ends with ``STEP_TOO_SMALL``.
    t_eval : array_like, shape (T,), optional
        Strictly increasing output times in ``[0, t_final]``. With it the result holds
        ``t``, ``states`` and ``u``.
    plant : PlantParams, optional
        Plant parameters; the paper's by default.
    gains : Gains, optional
        Controller gains, an instance of the controller's gains class
        (``ii_manip.controllers.REGISTRY[controller].gains``); its defaults by default.
    diverge_above : float
        A state with magnitude above this ends the row with ``DIVERGED``.
    num_threads : int, optional
        Worker threads; one per core by default.
    u_max : float or array_like, shape (N,), optional
        Voltage limit of the drive (> 0, ``inf`` for none): the plant receives
        ``clip(u, -u_max, u_max)``. ``u``, ``u_peak`` and ``u_energy`` report that received
        input; the laws keep the commanded one, but "ii_ext" with anti-windup (its default)
        keeps its x4 within the limit. None: no limit.
    plant_true : PlantParams or array_like, shape (N, 6), optional
        The true plant, ``(D, M, B, Km, H, N)`` per row; ``plant`` stays the controllers'
        nominal model. None: the true plant is ``plant``.
    disturbance : array_like, shape (3,) or (N, 3), optional
        A load torque on the joint, ``tau_d(t) = d0 + d1 * sin(omega * t)`` from
        ``(d0, d1, omega)``: ``D q'' + B q' + N sin q = tau + tau_d``, so ``x2'`` gains
        ``tau_d / D`` of the true plant. None: no load.

    Returns
    -------
    BatchResult

    Raises
    ------
    TypeError, ValueError
        For a bad call; the message names the argument (and the row).

    Examples
    --------
    >>> import numpy as np
    >>> import ii_manip
    >>> theta = np.array([[0.1, 0.2, 0.3], [0.1, 0.2, 0.3]])
    >>> x0 = np.array([[0.5, 0.0, 0.0], [-0.3, 0.1, 0.0]])
    >>> res = ii_manip.batch_sim(theta, x0, theta_hat0=[0.0, 0.0, 0.3], controller="ii")
    >>> res.status.tolist()
    [0, 0]
    >>> bool(np.all(np.abs(res.state_final[:, 0]) < 1e-3))
    True

    The same rows on a drive limited to 5 V with a 10 % heavier arm:

    >>> heavy = ii_manip.PlantParams(D=1.1)
    >>> res = ii_manip.batch_sim(theta, x0, theta_hat0=[0.0, 0.0, 0.3], u_max=5.0,
    ...                          plant_true=heavy)
    >>> bool(np.all(res.u_peak <= 5.0))
    True
    """
    ctrl = _validate.controller(controller)
    meth = _validate.method(method)
    n, (theta_a, x0_a, th0_a) = _validate.rows3(
        [
            ("theta", theta),
            ("x0", x0),
            ("theta_hat0", [0.0, 0.0, 0.0] if theta_hat0 is None else theta_hat0),
        ]
    )
    t_final = _validate.real("t_final", t_final, positive=True)
    rtol = _validate.real("rtol", rtol, positive=True)
    atol = _validate.real("atol", atol, positive=True)
    dt = _validate.real("dt", dt, positive=True)
    min_step = _validate.real("min_step", min_step)
    if min_step < 0:
        raise ValueError(f"min_step: must be >= 0, got {min_step}")
    diverge_above = _validate.real("diverge_above", diverge_above, positive=True, allow_inf=True)
    if max_steps is not None:
        max_steps = _validate.integer("max_steps", max_steps, low=1, high=2**63 - 1)
    if num_threads is not None:
        num_threads = _validate.integer("num_threads", num_threads, low=1, high=1024)
    t_arr = None
    if t_eval is not None:
        t_arr = _validate.real_array("t_eval", t_eval)
        if t_arr.ndim != 1:
            raise ValueError(f"t_eval: expected a 1-D array, got shape {t_arr.shape}")
    out = _ii_core.batch_sim(
        theta_a,
        x0_a,
        th0_a,
        controller=ctrl,
        gains=_validate.gains(ctrl, gains),
        plant=_validate.plant(plant),
        method=meth,
        t_final=t_final,
        rtol=rtol,
        atol=atol,
        dt=dt,
        min_step=min_step,
        max_steps=max_steps,
        t_eval=t_arr,
        diverge_above=diverge_above,
        num_threads=num_threads,
        u_max=_validate.u_max(u_max, n),
        plant_true=_validate.plant_true(plant_true, n),
        disturbance=_validate.disturbance(disturbance, n),
    )
    fields: dict[str, np.ndarray | None] = {"states": None, "u": None, **out, "t": t_arr}
    assert out["status"].shape == (n,) and fields.keys() == _FIELDS
    return BatchResult._from_fields(fields)


def default_grid(t_final: float, spacing: float = 0.01) -> np.ndarray:
    """Output times ``0, spacing, 2*spacing, ...`` up to and including ``t_final``."""
    n = int(np.floor(t_final / spacing + 1e-9))
    t = np.arange(n + 1) * spacing
    # Drop grid points within rounding of t_final (t_final itself is appended), but never 0:
    # for t_final below the tolerance the grid is [0, t_final].
    t = t[(t < t_final - 1e-12 * max(t_final, 1.0)) | (t == 0.0)]
    return np.append(t, t_final)


def _checked_default_grid(t_final: float, spacing: float = 0.01) -> np.ndarray:
    """:func:`default_grid`, refused with a ValueError when it and its outputs cannot fit.

    Without this a huge ``t_final`` would fail inside numpy (MemoryError, or a ValueError
    that names no argument) or exhaust the machine's memory before the core's own check.
    """
    points = t_final / spacing + 2.0
    # Per output time: the time itself, six states and the control, 8 bytes each.
    _memory.refuse_beyond(
        points * 8.0 * 8,
        f"t_final: with the default t_eval (a {spacing} s grid on [0, t_final]), "
        f"t_final = {t_final!r} needs {points:.4g} output times ({{need}}){{have}}; "
        "pass a coarser t_eval",
        limit=2.0**62 * 8.0 * 8,
    )
    try:
        return default_grid(t_final, spacing)
    except (MemoryError, ValueError):
        raise ValueError(
            f"t_final: the default t_eval grid for t_final = {t_final!r} cannot be allocated; "
            "pass a coarser t_eval"
        ) from None


def simulate(theta: Any, x0: Any, theta_hat0: Any = None, **options: Any) -> Trajectory:
    """Simulate one closed-loop trajectory with outputs on a time grid.

    Takes the same keyword options as :func:`batch_sim`; ``t_eval`` defaults to a 0.01 s grid
    on ``[0, t_final]``.

    Parameters
    ----------
    theta, x0 : array_like, shape (3,)
        True parameters and initial plant state.
    theta_hat0 : array_like, shape (3,), optional
        Initial estimates (zeros by default).
    **options
        Keyword options of :func:`batch_sim`.

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> import ii_manip
    >>> tr = ii_manip.simulate([0.1, 0.2, 0.3], [0.5, 0.0, 0.0], [0.0, 0.0, 0.3], controller="bs")
    >>> tr.status.name, tr.states.shape
    ('OK', (2001, 6))
    """
    vectors = {
        "theta": _validate.vector("theta", theta, 3),
        "x0": _validate.vector("x0", x0, 3),
        "theta_hat0": [0.0, 0.0, 0.0]
        if theta_hat0 is None
        else _validate.vector("theta_hat0", theta_hat0, 3),
    }
    if options.get("t_eval") is None:
        t_final = _validate.real("t_final", options.get("t_final", DEFAULT_T_FINAL), positive=True)
        options["t_eval"] = _checked_default_grid(t_final)
    res = batch_sim([vectors["theta"]], [vectors["x0"]], [vectors["theta_hat0"]], **options)
    # A t_eval is always given here, so the samples exist.
    assert res.t is not None and res.states is not None and res.u is not None
    return Trajectory(
        status=Status(int(res.status[0])),
        t_reached=float(res.t_reached[0]),
        state_final=res.state_final[0],
        n_steps=int(res.n_steps[0]),
        n_rejected=int(res.n_rejected[0]),
        n_rhs=int(res.n_rhs[0]),
        n_jac=int(res.n_jac[0]),
        n_lu=int(res.n_lu[0]),
        n_switch=int(res.n_switch[0]),
        **{name: float(getattr(res, name)[0]) for name in METRICS},
        load_estimate=float(res.load_estimate[0]),
        t=res.t,
        states=res.states[0],
        u=res.u[0],
    )
