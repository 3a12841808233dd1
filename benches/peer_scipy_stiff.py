"""The stiff peers: SciPy's LSODA and Radau on "ii_ext" rows, the right-hand side compiled.

What a user would pick for the stiff "ii_ext" rows without ii_manip: ``solve_ivp`` with
``method="LSODA"`` or ``"Radau"``, one call per row, with finite-difference Jacobians (SciPy's
own; no analytic Jacobian is given), divergence a terminal event on max|y| = 1e4 as in
``peer_scipy.py``.

The 7-state closed-loop right-hand side (plant, estimator, v = u') is ``law``, written once in
scalar math (the design of the model specification's "ii_ext" section, in the order of
tests/reference_models.py) with the paper's plant constants of ``workload.py``. With numba
installed it is compiled by ``@njit(cache=True)`` (``COMPILED`` is True) and SciPy calls the
compiled function through a thin Python wrapper; without numba it runs as plain Python.

Counting. ``n_rhs`` counts every call of the right-hand side the solver made (the wrapper
counts them), its finite-difference Jacobians' included. RHS-equivalents put a Jacobian at the
8 evaluations ii_manip's benchmarks charge for one (``stiff_rodas5p.JAC_RHS``): the evaluations
outside Jacobians plus 8 per Jacobian. LSODA's ``nfev`` includes the 7 evaluations of each of
its Jacobians (ODEPACK adds N to its count per difference Jacobian; ``n_rhs == nfev`` exactly),
so its evaluations outside Jacobians are ``nfev - 7 njev``; Radau's ``nfev`` leaves its
Jacobians out (SciPy's ``num_jac`` calls the function through an uncounted path, 7 times per
Jacobian and a few more where it refines a column), so they are ``nfev``.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from peer_scipy import _diverged
from scipy.integrate import solve_ivp
from workload import B0, D0, H0, KM0, M0, N0, SINGULAR_EPS

try:
    from numba import njit
except ImportError:  # the peers then run the same law as plain Python
    njit = None

__all__ = [
    "COMPILED",
    "METHODS",
    "STATE_DIM",
    "law",
    "rhs",
    "rhs_equivalents",
    "gains_vector",
    "solve",
    "PeerRows",
]

#: The SciPy methods of this peer.
METHODS = ("LSODA", "Radau")
STATE_DIM = 7
#: Whether SciPy's nfev includes the evaluations of its finite-difference Jacobians.
_JAC_IN_NFEV = {"LSODA": True, "BDF": False, "Radau": False}


def rhs_equivalents(method: str, sol, jac_rhs: int) -> int:
    """RHS-equivalents of a ``solve_ivp`` result ``sol`` of ``method``: the evaluations outside
    its Jacobians (LSODA's ``nfev`` holds STATE_DIM per Jacobian, BDF's and Radau's none) plus
    ``jac_rhs`` per Jacobian."""
    outside = sol.nfev - (STATE_DIM * sol.njev if _JAC_IN_NFEV[method] else 0)
    return outside + jac_rhs * sol.njev


def law(y, theta, gains, out):
    """The "ii_ext" closed-loop right-hand side at ``y`` (7 states), written into ``out``.

    ``theta`` = (th1, th2, th3), the true parameters; ``gains`` = (delta, k1, k2, gamma3,
    kappa, c4) (:func:`gains_vector`). Where the estimated input gain 1 + vt3 x3^2 is at or
    below 1e-8 there is no finite control: ``out`` is all NaN, which a solver meets as a
    failed step.
    """
    delta, k1, k2, gamma3, kappa, c4 = gains[0], gains[1], gains[2], gains[3], gains[4], gains[5]
    x1, x2, x3, h1, h2, h3, x4 = y[0], y[1], y[2], y[3], y[4], y[5], y[6]
    x1s, x2s, x3s = x1 * x1, x2 * x2, x3 * x3
    s1, s0 = math.sin(0.1 * x1), math.sin(x1)
    # The estimates vt = th_hat + beta(x).
    vt1 = h1 + k1 * x1s * x1
    vt2 = h2 + k2 * x2s * x2
    vt3 = h3 + gamma3 * M0 * x3s * x3 * x4 / 3.0
    g = 1.0 + vt3 * x3s
    if not g > SINGULAR_EPS:
        for j in range(7):
            out[j] = math.nan
        return
    # alpha(x1, x2, x3, th2_hat, vt3) and its partials (reference_models._ii_ext_alpha_parts).
    f2 = D0 * x3 + x2s * vt2 - B0 * x2 - N0 * s0
    phi = x2s * vt2 / D0
    dphi = (2.0 * x2 * vt2 + 3.0 * k2 * x2s * x2s) / D0
    ddphi = (2.0 * vt2 + 18.0 * k2 * x2s * x2) / D0
    zeta = x3 + phi
    q = 2.0 * x2 * vt2 / D0
    q_x2 = (2.0 * vt2 + 6.0 * k2 * x2s * x2) / D0
    kk = delta + kappa * dphi * dphi
    den = M0 * g
    n = -kk * zeta + KM0 * x2 + H0 * x3 - q * f2
    n_x1 = q * N0 * math.cos(x1)
    n_x2 = -2.0 * kappa * dphi * ddphi * zeta - kk * dphi + KM0 - q_x2 * f2 - q * (D0 * dphi - B0)
    n_x3 = -kk + H0 - q * D0
    n_h2 = (
        -2.0 * kappa * dphi * (2.0 * x2 / D0) * zeta
        - kk * x2s / D0
        - (2.0 * x2 / D0) * f2
        - q * x2s
    )
    alpha = n / den
    a_x1 = n_x1 / den
    a_x2 = n_x2 / den
    a_x3 = n_x3 / den - alpha * 2.0 * vt3 * x3 / g
    a_h2 = n_h2 / den
    a_vt3 = -alpha * x3s / g
    # The controller: v = u', and the estimator.
    f1 = x2 + vt1 * x1s + 0.2 * s1
    f3 = M0 * g * x4 - KM0 * x2 - H0 * x3
    phi3 = M0 * x3s * x4
    h1_dot = -3.0 * k1 * x1s * f1
    h2_dot = -3.0 * k2 * x2s * f2
    alpha_dot_known = a_x1 * f1 + a_x2 * f2 + a_x3 * f3 + a_h2 * h2_dot
    psi3 = a_x3 + gamma3 * phi3 * a_vt3
    e4 = x4 - alpha
    v = (
        alpha_dot_known
        - c4 * e4
        - M0 * g * zeta
        - kappa * e4 * (a_x1 * a_x1 + a_x2 * a_x2 + psi3 * psi3)
    )
    # The second term cancels d beta3/d x4 * x4' = (gamma3 M0 x3^3/3) v in vt3'.
    h3_dot = -gamma3 * phi3 * f3 - gamma3 * M0 * x3s * x3 / 3.0 * v
    # The plant, with the true parameters and u = x4.
    out[0] = x2 + theta[0] * x1s + 0.2 * s1
    out[1] = D0 * x3 + theta[1] * x2s - B0 * x2 - N0 * s0
    out[2] = M0 * (1.0 + theta[2] * x3s) * x4 - KM0 * x2 - H0 * x3
    out[3] = h1_dot
    out[4] = h2_dot
    out[5] = h3_dot
    out[6] = v


COMPILED = njit is not None
#: ``law`` as the peers run it: compiled by numba where numba is installed.
rhs = njit(cache=True, fastmath=False)(law) if COMPILED else law


def gains_vector(gains) -> np.ndarray:
    """(delta, k1, k2, gamma3, kappa, c4) of an ``IIExtGains`` as the float64 array ``law``
    takes."""
    return np.array(
        [gains.delta, gains.k1, gains.k2, gains.gamma3, gains.kappa, gains.c4], dtype=np.float64
    )


@dataclasses.dataclass(frozen=True)
class PeerRows:
    """One SciPy method's outcome on K rows.

    ``ok`` : (K,) bool, the solver reached t_final without a divergence or a failure;
    ``wall`` : (K,) seconds per row (``solve_ivp`` alone); ``n_rhs`` : (K,) every evaluation
    of the right-hand side; ``njev`` : (K,) Jacobians; ``rhs_eq`` : (K,) RHS-equivalents (see
    the module docstring); ``state_final`` : (K, 7).
    """

    ok: np.ndarray
    wall: np.ndarray
    n_rhs: np.ndarray
    njev: np.ndarray
    rhs_eq: np.ndarray
    state_final: np.ndarray


def solve(
    method: str,
    theta: np.ndarray,
    y0: np.ndarray,
    gains: np.ndarray,
    *,
    rtol: float,
    atol: float,
    t_final: float,
    jac_rhs: int,
) -> PeerRows:
    """Integrate each row (``theta`` (K, 3), ``y0`` (K, 7)) with ``solve_ivp(method=method)``.

    ``jac_rhs`` is the number of RHS evaluations a Jacobian counts as in ``rhs_eq``.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    k = len(theta)
    ok = np.zeros(k, dtype=bool)
    wall = np.empty(k)
    n_rhs = np.zeros(k, dtype=np.int64)
    njev = np.zeros(k, dtype=np.int64)
    rhs_eq = np.zeros(k, dtype=np.int64)
    state_final = np.empty((k, STATE_DIM))
    for i in range(k):
        th = np.ascontiguousarray(theta[i], dtype=np.float64)
        calls = 0

        def f(_t: float, y: np.ndarray, th: np.ndarray = th) -> np.ndarray:
            nonlocal calls
            calls += 1
            out = np.empty(STATE_DIM)
            rhs(y, th, gains, out)
            return out

        start = time.perf_counter()
        sol = solve_ivp(
            f, (0.0, t_final), y0[i], method=method, rtol=rtol, atol=atol, events=_diverged
        )
        wall[i] = time.perf_counter() - start
        ok[i] = sol.status == 0
        n_rhs[i] = calls
        njev[i] = sol.njev
        rhs_eq[i] = rhs_equivalents(method, sol, jac_rhs)
        state_final[i] = sol.y[:, -1]
    return PeerRows(ok, wall, n_rhs, njev, rhs_eq, state_final)
