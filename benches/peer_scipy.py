"""The scipy peer: a Python loop of ``scipy.integrate.solve_ivp``, one call per trajectory.

This is what a user without a compiled simulator would write. RK45 at the workload tolerances
is the speed peer; DOP853 at rtol 1e-10 is the accuracy reference every method is checked
against. ``controller="bs"`` runs the adaptive-backstepping loop instead (``make_rhs_bs``: the
law with hand-derived partial derivatives, in the order of tests/reference_models.py), which is
the reference of the backstepping peers. Divergence is a terminal event on max|y| = 1e4, so a
diverged row stops at the crossing (located by scipy's root finder) rather than at the end of
the step that crossed it; the runner compares statuses, not states, of diverged rows.

The input gain 1 + th3_hat * x3^2 is not monitored: the "ii" estimator keeps th3_hat constant
(its update law is zero) and the workload starts it at theta3 >= 0, so the gain is >= 1; the
"bs" projection keeps th3_hat >= theta3_min = 0 (up to the overshoot of one step).

The "bs" projection makes th3_hat' jump where th3_hat reaches 0 while decreasing; DOP853 steps
across the jump with its error control (no event splits the integration there), which at
rtol 1e-10 still puts it far closer to the exact solution than the rtol 1e-6 methods it checks.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp
from workload import (
    ATOL,
    B0,
    BS_C,
    BS_GAMMA,
    BS_THETA3_MIN,
    D0,
    DELTA,
    DIVERGE_ABOVE,
    H0,
    K1,
    K2,
    KM0,
    M0,
    N0,
    RTOL,
    T_FINAL,
    PeerResult,
    Status,
    Workload,
)

REFERENCE_RTOL = 1e-10
REFERENCE_ATOL = 1e-12


def make_rhs(theta: np.ndarray) -> Callable[[float, np.ndarray], list]:
    """The "ii" closed-loop right-hand side for one theta, in scalar math for speed.

    Parameters
    ----------
    theta : (3,) array
        True plant parameters.

    Returns
    -------
    callable
        ``f(t, y) -> list`` of the six derivatives of (x1, x2, x3, th1_hat, th2_hat, th3_hat).
    """
    th1, th2, th3 = (float(v) for v in theta)

    def rhs(_t: float, y: np.ndarray) -> list:
        x1, x2, x3, a1, a2, a3 = y
        s1 = math.sin(0.1 * x1)
        s0 = math.sin(x1)
        x1s = x1 * x1
        x2s = x2 * x2
        e1 = a1 + K1 * x1s * x1  # th1_hat + beta1
        e2 = a2 + K2 * x2s * x2  # th2_hat + beta2
        f1 = x2 + x1s * e1 + 0.2 * s1
        f2 = D0 * x3 + x2s * e2 - B0 * x2 - N0 * s0
        zeta = x3 + x2s * e2 / D0
        num = -DELTA * zeta + KM0 * x2 + H0 * x3 - (2.0 / D0) * x2 * e2 * f2
        gain_true = M0 * (1.0 + th3 * x3 * x3)
        u = num / (M0 * (1.0 + a3 * x3 * x3))
        return [
            x2 + th1 * x1s + 0.2 * s1,
            D0 * x3 + th2 * x2s - B0 * x2 - N0 * s0,
            gain_true * u - KM0 * x2 - H0 * x3,
            -3.0 * K1 * x1s * f1,
            -3.0 * K2 * x2s * f2,
            0.0,
        ]

    return rhs


def make_rhs_bs(theta: np.ndarray) -> Callable[[float, np.ndarray], list]:
    """The "bs" closed-loop right-hand side for one theta, with the projection of th3_hat.

    The partial derivatives of alpha1 and alpha2 are written out by hand (product rule); see
    ``bs_law.py`` for the design and tests/reference_models.py for the derivation.
    """
    th1, th2, th3 = (float(v) for v in theta)
    c1, c2, c3 = BS_C
    gm1, gm2, gm3 = BS_GAMMA

    def rhs(_t: float, y: np.ndarray) -> list:
        x1, x2, x3, h1, h2, h3 = (float(v) for v in y)
        sn, cs = math.sin(0.1 * x1), math.cos(0.1 * x1)
        s0, c0 = math.sin(x1), math.cos(x1)
        g1 = 0.2 * sn
        dg1 = 0.02 * cs
        g2 = -B0 * x2 - N0 * s0
        g3 = -KM0 * x2 - H0 * x3
        phi1, phi2 = x1 * x1, x2 * x2
        # Step 1: alpha1 and a = d alpha1/d x1 with its partials.
        alpha1 = -c1 * x1 - g1 - h1 * phi1
        a = -c1 - dg1 - 2.0 * h1 * x1
        a_x1 = 0.002 * sn - 2.0 * h1
        a_h1 = -2.0 * x1
        # Step 2: D0 * alpha2 = n2 and its partials.
        z2 = x2 - alpha1
        tau21 = phi1 * x1 - a * phi1 * z2
        tau22 = phi2 * z2
        n2 = -x1 - c2 * z2 - g2 + a * (x2 + g1) + a * phi1 * h1 - phi2 * h2 - gm1 * phi1 * tau21
        dtau_x1 = 3.0 * phi1 - a_x1 * phi1 * z2 - 2.0 * a * x1 * z2 + a * a * phi1
        dtau_x2 = -a * phi1
        dtau_h1 = -a_h1 * phi1 * z2 - a * phi1 * phi1
        n2_x1 = (
            -1.0
            + c2 * a
            + N0 * c0
            + a_x1 * (x2 + g1)
            + a * dg1
            + a_x1 * phi1 * h1
            + 2.0 * a * x1 * h1
            - gm1 * (2.0 * x1 * tau21 + phi1 * dtau_x1)
        )
        n2_x2 = -c2 + B0 + a - 2.0 * x2 * h2 - gm1 * phi1 * dtau_x2
        n2_h1 = -c2 * phi1 + a_h1 * (x2 + g1) + a_h1 * phi1 * h1 + a * phi1 - gm1 * phi1 * dtau_h1
        n2_h2 = -phi2
        a2_x1, a2_x2, a2_h1, a2_h2 = n2_x1 / D0, n2_x2 / D0, n2_h1 / D0, n2_h2 / D0
        # Step 3.
        z3 = x3 - n2 / D0
        w31 = -a2_x1 * phi1
        w32 = -a2_x2 * phi2
        tau31 = tau21 + w31 * z3
        tau32 = tau22 + w32 * z3
        v = (
            -D0 * z2
            - c3 * z3
            - g3
            + a2_x1 * (x2 + g1)
            + a2_x2 * (D0 * x3 + g2)
            - (w31 * h1 + w32 * h2)
            + a2_h1 * gm1 * tau31
            + a2_h2 * gm2 * tau32
            - z2 * phi1 * gm1 * w31
        )
        u = v / (M0 * (1.0 + h3 * x3 * x3))
        h3_dot = gm3 * M0 * x3 * x3 * u * z3
        if h3 <= BS_THETA3_MIN and h3_dot < 0.0:
            h3_dot = 0.0
        return [
            x2 + th1 * phi1 + g1,
            D0 * x3 + th2 * phi2 + g2,
            M0 * (1.0 + th3 * x3 * x3) * u + g3,
            gm1 * tau31,
            gm2 * tau32,
            h3_dot,
        ]

    return rhs


RHS = {"ii": make_rhs, "bs": make_rhs_bs}


def _diverged(_t: float, y: np.ndarray) -> float:
    return DIVERGE_ABOVE - float(np.max(np.abs(y)))


_diverged.terminal = True  # type: ignore[attr-defined]


def solve(
    workload: Workload,
    *,
    method: str = "RK45",
    rtol: float = RTOL,
    atol: float = ATOL,
    t_final: float = T_FINAL,
    controller: str = "ii",
) -> PeerResult:
    """Integrate every trajectory of ``workload`` with one ``solve_ivp`` call each.

    Parameters
    ----------
    workload : Workload
        The trajectories.
    method : str
        A ``solve_ivp`` method name ("RK45", "DOP853", ...).
    rtol, atol : float
        Tolerances passed to ``solve_ivp``.
    t_final : float
        End of the time interval.
    controller : {"ii", "bs"}
        The closed loop: I&I (``make_rhs``) or adaptive backstepping (``make_rhs_bs``).

    Returns
    -------
    PeerResult
        ``n_rhs`` is scipy's own ``nfev``; ``n_steps`` is the number of accepted steps (the
        number of output points minus one, since no ``t_eval`` is given).
    """
    make = RHS[controller]
    n = len(workload)
    y0 = workload.y0
    status = np.zeros(n, dtype=np.int8)
    t_reached = np.empty(n)
    state_final = np.empty((n, 6))
    n_steps = np.empty(n, dtype=np.int64)
    n_rhs = np.empty(n, dtype=np.int64)
    for i in range(n):
        sol = solve_ivp(
            make(workload.theta[i]),
            (0.0, t_final),
            y0[i],
            method=method,
            rtol=rtol,
            atol=atol,
            events=_diverged,
        )
        t_reached[i] = sol.t[-1]
        state_final[i] = sol.y[:, -1]
        n_steps[i] = sol.t.size - 1
        n_rhs[i] = sol.nfev
        if sol.status == 1:
            status[i] = Status.DIVERGED
        elif sol.status != 0:
            # solve_ivp only fails when the step size underflows (e.g. after a NaN).
            finite = np.all(np.isfinite(state_final[i]))
            status[i] = Status.STEP_TOO_SMALL if finite else Status.NONFINITE
    return PeerResult(status, t_reached, state_final, n_steps, n_rhs)


def reference(
    workload: Workload, *, t_final: float = T_FINAL, controller: str = "ii"
) -> PeerResult:
    """The accuracy reference: DOP853 at rtol 1e-10, atol 1e-12."""
    return solve(
        workload,
        method="DOP853",
        rtol=REFERENCE_RTOL,
        atol=REFERENCE_ATOL,
        t_final=t_final,
        controller=controller,
    )
