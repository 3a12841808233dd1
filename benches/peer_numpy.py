"""The numpy peer: classic RK4 with a fixed step, vectorised over the whole batch.

Every array operation works on all still-running trajectories at once, so the Python
interpreter runs once per stage rather than once per trajectory. States are held as (6, n)
so that each state component is one contiguous row. After each step the rows are checked
(ii_manip's status rules: DIVERGED if any |state| exceeds the bound, SINGULAR_INPUT if
1 + th3_hat * x3^2 <= 1e-8, NONFINITE if a state is not finite); rows that stop are recorded
and dropped from the working set, so a diverging trajectory cannot fill the batch with
overflows. RHS evaluations: exactly 4 per step.
"""

from __future__ import annotations

import numpy as np
from workload import (
    B0,
    D0,
    DELTA,
    DIVERGE_ABOVE,
    H0,
    K1,
    K2,
    KM0,
    M0,
    N0,
    RK4_DT,
    SINGULAR_EPS,
    T_FINAL,
    PeerResult,
    Status,
    Workload,
    rk4_step_count,
)


def rhs(y: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The "ii" closed-loop right-hand side for a batch.

    Parameters
    ----------
    y : (6, n) array
        States (x1, x2, x3, th1_hat, th2_hat, th3_hat), one column per trajectory.
    theta : (3, n) array
        True plant parameters, one column per trajectory.

    Returns
    -------
    (6, n) array
        The time derivatives.
    """
    x1, x2, x3, a1, a2, a3 = y
    s1 = np.sin(0.1 * x1)
    s0 = np.sin(x1)
    x1s = x1 * x1
    x2s = x2 * x2
    x3s = x3 * x3
    e1 = a1 + K1 * x1s * x1  # th1_hat + beta1
    e2 = a2 + K2 * x2s * x2  # th2_hat + beta2
    f1 = x2 + x1s * e1 + 0.2 * s1
    f2 = D0 * x3 + x2s * e2 - B0 * x2 - N0 * s0
    zeta = x3 + x2s * e2 / D0
    num = -DELTA * zeta + KM0 * x2 + H0 * x3 - (2.0 / D0) * x2 * e2 * f2
    u = num / (M0 * (1.0 + a3 * x3s))
    out = np.empty_like(y)
    out[0] = x2 + theta[0] * x1s + 0.2 * s1
    out[1] = D0 * x3 + theta[1] * x2s - B0 * x2 - N0 * s0
    out[2] = M0 * (1.0 + theta[2] * x3s) * u - KM0 * x2 - H0 * x3
    out[3] = -3.0 * K1 * x1s * f1
    out[4] = -3.0 * K2 * x2s * f2
    out[5] = 0.0
    return out


def _status(y: np.ndarray) -> np.ndarray:
    """Status code of each column of an accepted state (6, n).

    Assigned in increasing precedence, so a row that is both diverged and non-finite (an
    overflow to inf) is DIVERGED, as in ii_manip.
    """
    st = np.zeros(y.shape[1], dtype=np.int8)
    st[~np.all(np.isfinite(y), axis=0)] = Status.NONFINITE
    st[1.0 + y[5] * y[2] ** 2 <= SINGULAR_EPS] = Status.SINGULAR_INPUT
    st[np.any(np.abs(y) > DIVERGE_ABOVE, axis=0)] = Status.DIVERGED
    return st


def rk4(workload: Workload, *, dt: float = RK4_DT, t_final: float = T_FINAL) -> PeerResult:
    """Fixed-step RK4 for every trajectory of ``workload`` at once.

    Returns
    -------
    PeerResult
        ``n_rhs`` is 4 per step taken.
    """
    n = len(workload)
    n_total = rk4_step_count(t_final, dt)
    status = np.zeros(n, dtype=np.int8)
    t_reached = np.full(n, t_final)
    state_final = np.empty((n, 6))
    n_steps = np.full(n, n_total, dtype=np.int64)

    y = np.ascontiguousarray(workload.y0.T)
    theta = np.ascontiguousarray(workload.theta.T)
    rows = np.arange(n)  # which trajectories the columns of y still are
    # A diverging row may overflow during the step that stops it; its status says so.
    with np.errstate(over="ignore", invalid="ignore"):
        _integrate(y, theta, rows, dt, t_final, n_total, status, t_reached, state_final, n_steps)
    return PeerResult(status, t_reached, state_final, n_steps, 4 * n_steps)


def _integrate(y, theta, rows, dt, t_final, n_total, status, t_reached, state_final, n_steps):
    """The step loop of :func:`rk4`; fills the per-row outputs in place."""
    for step in range(n_total):
        h = dt if step < n_total - 1 else t_final - step * dt
        k1 = rhs(y, theta)
        k2 = rhs(y + (0.5 * h) * k1, theta)
        k3 = rhs(y + (0.5 * h) * k2, theta)
        k4 = rhs(y + h * k3, theta)
        k2 += k3
        k2 *= 2.0
        k2 += k1
        k2 += k4
        k2 *= h / 6.0
        y += k2
        # Cheap test first; the full classification runs only when something stopped.
        if np.all(np.abs(y) <= DIVERGE_ABOVE) and np.all(1.0 + y[5] * y[2] ** 2 > SINGULAR_EPS):
            continue
        st = _status(y)
        stop = st != Status.OK
        done = rows[stop]
        status[done] = st[stop]
        t_reached[done] = t_final if step == n_total - 1 else (step + 1) * dt
        state_final[done] = y[:, stop].T
        n_steps[done] = step + 1
        keep = ~stop
        rows, y, theta = rows[keep], np.ascontiguousarray(y[:, keep]), theta[:, keep]
        if rows.size == 0:
            return
    state_final[rows] = y.T
