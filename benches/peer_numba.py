"""The numba peer: ``@njit(parallel=True)`` with ``prange`` over trajectories.

Two integrators, each written out here once for any right-hand side (``peer_numba_bs.py``
runs the same ones on the backstepping loop):

- classic RK4 with a fixed step (the last step shortened to land on t_final);
- Dormand-Prince 5(4) with the usual step control: error norm RMS over the six states with
  sc_i = atol + rtol * max(|y0_i|, |y1_i|), step factor 0.9 * err^(-1/5) clipped to [0.2, 10]
  (and not above 1 right after a rejection), Hairer's initial step guess in the same RMS norm,
  local extrapolation (the 5th-order solution is propagated) and first-same-as-last stages.

Status codes follow ii_manip: after each accepted step a row is DIVERGED if any state exceeds
the bound in magnitude, SINGULAR_INPUT if 1 + th3_hat * x3^2 <= 1e-8, NONFINITE if a state is not
finite. RHS evaluations are counted exactly: 4 per RK4 step; for Dormand-Prince 2 for the
initial step guess plus 6 per attempted step.

Compiled functions are cached on disk (``cache=True``), so only the first run on a machine pays
the compilation.

The one-trajectory integrators ``rk4_one`` and ``dopri5_one`` take the right-hand side as their
first argument, a numba function ``rhs(y, th1, th2, th3, out)`` that writes the six derivatives
into ``out``. numba compiles them once per right-hand side, with the call resolved at compile
time (no indirect call). They carry no ``cache=True`` of their own (numba's disk cache never
hits for a function with a function argument: that argument's type is part of the key and is new
in every process); they are cached as part of each ``prange`` batch function that calls them
with a module-level right-hand side, as ``_rk4_batch`` and ``_dopri5_batch`` below do for the
"ii" loop. ``run_dopri5`` calls such a batch function on a workload.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange
from workload import (
    ATOL,
    B0,
    D0,
    DELTA,
    DIVERGE_ABOVE,
    H0,
    K1,
    K2,
    KM0,
    M0,
    MAX_STEPS,
    N0,
    RK4_DT,
    RTOL,
    SINGULAR_EPS,
    T_FINAL,
    PeerResult,
    Workload,
    rk4_step_count,
)

_OK, _DIVERGED, _NONFINITE, _MAX_STEPS, _STEP_TOO_SMALL, _SINGULAR = 0, 1, 2, 3, 4, 5

# Dormand-Prince 5(4) tableau.
_C2, _C3, _C4, _C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0
_A64, _A65 = 49.0 / 176.0, -5103.0 / 18656.0
_A71, _A73, _A74 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0
_A75, _A76 = -2187.0 / 6784.0, 11.0 / 84.0
# Error weights: 5th-order minus embedded 4th-order weights.
_E1, _E3, _E4 = 71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0
_E5, _E6, _E7 = -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0

_SAFETY, _FAC_MIN, _FAC_MAX = 0.9, 0.2, 10.0


@njit(cache=True, fastmath=False)
def _rhs(y: np.ndarray, th1: float, th2: float, th3: float, out: np.ndarray) -> None:
    """The "ii" closed-loop right-hand side at state ``y``, written into ``out``."""
    x1 = y[0]
    x2 = y[1]
    x3 = y[2]
    s1 = math.sin(0.1 * x1)
    s0 = math.sin(x1)
    x1s = x1 * x1
    x2s = x2 * x2
    e1 = y[3] + K1 * x1s * x1  # th1_hat + beta1
    e2 = y[4] + K2 * x2s * x2  # th2_hat + beta2
    f1 = x2 + x1s * e1 + 0.2 * s1
    f2 = D0 * x3 + x2s * e2 - B0 * x2 - N0 * s0
    zeta = x3 + x2s * e2 / D0
    num = -DELTA * zeta + KM0 * x2 + H0 * x3 - (2.0 / D0) * x2 * e2 * f2
    x3s = x3 * x3
    u = num / (M0 * (1.0 + y[5] * x3s))
    out[0] = x2 + th1 * x1s + 0.2 * s1
    out[1] = D0 * x3 + th2 * x2s - B0 * x2 - N0 * s0
    out[2] = M0 * (1.0 + th3 * x3s) * u - KM0 * x2 - H0 * x3
    out[3] = -3.0 * K1 * x1s * f1
    out[4] = -3.0 * K2 * x2s * f2
    out[5] = 0.0


@njit(cache=True)
def _check(y: np.ndarray, limit: float) -> int:
    """Status of an accepted state, in ii_manip's order of precedence."""
    nonfinite = False
    for j in range(6):
        if abs(y[j]) > limit:
            return _DIVERGED
        if not math.isfinite(y[j]):
            nonfinite = True
    if 1.0 + y[5] * y[2] * y[2] <= SINGULAR_EPS:
        return _SINGULAR
    if nonfinite:
        return _NONFINITE
    return _OK


@njit(inline="always")
def rk4_one(rhs, y0, theta, dt, t_final, n_total, limit, y):
    """One RK4 trajectory of ``rhs``; final state in ``y``; returns (status, t, steps)."""
    th1, th2, th3 = theta[0], theta[1], theta[2]
    k1 = np.empty(6)
    k2 = np.empty(6)
    k3 = np.empty(6)
    k4 = np.empty(6)
    yt = np.empty(6)
    for j in range(6):
        y[j] = y0[j]
    t = 0.0
    for step in range(n_total):
        # Times are k * dt (no accumulated rounding); the last step ends exactly on t_final.
        h = dt if step < n_total - 1 else t_final - step * dt
        rhs(y, th1, th2, th3, k1)
        for j in range(6):
            yt[j] = y[j] + 0.5 * h * k1[j]
        rhs(yt, th1, th2, th3, k2)
        for j in range(6):
            yt[j] = y[j] + 0.5 * h * k2[j]
        rhs(yt, th1, th2, th3, k3)
        for j in range(6):
            yt[j] = y[j] + h * k3[j]
        rhs(yt, th1, th2, th3, k4)
        for j in range(6):
            y[j] = y[j] + (h / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        t = t_final if step == n_total - 1 else (step + 1) * dt
        st = _check(y, limit)
        if st != _OK:
            return st, t, step + 1
    return _OK, t, n_total


@njit(parallel=True, cache=True)
def _rk4_batch(theta, y0, dt, t_final, n_total, limit, status, t_reached, y_out, n_steps):
    for i in prange(theta.shape[0]):
        st, t, ns = rk4_one(_rhs, y0[i], theta[i], dt, t_final, n_total, limit, y_out[i])
        status[i] = st
        t_reached[i] = t
        n_steps[i] = ns


@njit(cache=True)
def _rms(v: np.ndarray, y_a: np.ndarray, y_b: np.ndarray, rtol: float, atol: float) -> float:
    """RMS over the six states of v_i / (atol + rtol * max(|y_a_i|, |y_b_i|))."""
    acc = 0.0
    for j in range(6):
        sc = atol + rtol * max(abs(y_a[j]), abs(y_b[j]))
        r = v[j] / sc
        acc += r * r
    return math.sqrt(acc / 6.0)


@njit(inline="always")
def dopri5_one(rhs, y0, theta, rtol, atol, t_final, max_steps, limit, y):
    """One Dormand-Prince trajectory of ``rhs``; final state in ``y``.

    Returns (status, t, accepted steps, rejected steps, RHS evaluations).
    """
    th1, th2, th3 = theta[0], theta[1], theta[2]
    k1 = np.empty(6)
    k2 = np.empty(6)
    k3 = np.empty(6)
    k4 = np.empty(6)
    k5 = np.empty(6)
    k6 = np.empty(6)
    k7 = np.empty(6)
    yt = np.empty(6)
    y1 = np.empty(6)
    er = np.empty(6)
    for j in range(6):
        y[j] = y0[j]
    n_rhs = 0

    # Initial step (Hairer, Norsett & Wanner, Solving ODEs I, II.4), in the RMS norm.
    rhs(y, th1, th2, th3, k1)
    n_rhs += 1
    d0 = _rms(y, y, y, rtol, atol)
    d1 = _rms(k1, y, y, rtol, atol)
    h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h = min(h, t_final)
    for j in range(6):
        yt[j] = y[j] + h * k1[j]
    rhs(yt, th1, th2, th3, k2)
    n_rhs += 1
    for j in range(6):
        er[j] = k2[j] - k1[j]
    d2 = _rms(er, y, y, rtol, atol) / h
    dmax = max(d1, d2)
    h_alt = max(1e-6, h * 1e-3) if dmax <= 1e-15 else (0.01 / dmax) ** 0.2
    h = min(100.0 * h, h_alt, t_final)

    t = 0.0
    n_acc = 0
    n_rej = 0
    rejected = False
    while t < t_final:
        if n_acc + n_rej >= max_steps:
            return _MAX_STEPS, t, n_acc, n_rej, n_rhs
        # As in Hairer's DOPRI5: a step that would end within 1 % of t_final is stretched
        # to land on it, so no sliver of a step is left over.
        last = t + 1.01 * h >= t_final
        if last:
            h = t_final - t
        if h < 16.0 * 2.220446049250313e-16 * abs(t) or not math.isfinite(h):
            return _STEP_TOO_SMALL, t, n_acc, n_rej, n_rhs
        t_new = t_final if last else t + h
        for j in range(6):
            yt[j] = y[j] + h * (_A21 * k1[j])
        rhs(yt, th1, th2, th3, k2)
        for j in range(6):
            yt[j] = y[j] + h * (_A31 * k1[j] + _A32 * k2[j])
        rhs(yt, th1, th2, th3, k3)
        for j in range(6):
            yt[j] = y[j] + h * (_A41 * k1[j] + _A42 * k2[j] + _A43 * k3[j])
        rhs(yt, th1, th2, th3, k4)
        for j in range(6):
            yt[j] = y[j] + h * (_A51 * k1[j] + _A52 * k2[j] + _A53 * k3[j] + _A54 * k4[j])
        rhs(yt, th1, th2, th3, k5)
        for j in range(6):
            yt[j] = y[j] + h * (
                _A61 * k1[j] + _A62 * k2[j] + _A63 * k3[j] + _A64 * k4[j] + _A65 * k5[j]
            )
        rhs(yt, th1, th2, th3, k6)
        for j in range(6):
            y1[j] = y[j] + h * (
                _A71 * k1[j] + _A73 * k3[j] + _A74 * k4[j] + _A75 * k5[j] + _A76 * k6[j]
            )
        rhs(y1, th1, th2, th3, k7)
        n_rhs += 6
        for j in range(6):
            er[j] = h * (
                _E1 * k1[j] + _E3 * k3[j] + _E4 * k4[j] + _E5 * k5[j] + _E6 * k6[j] + _E7 * k7[j]
            )
        err = _rms(er, y, y1, rtol, atol)
        if err <= 1.0:
            fac = _FAC_MAX if err == 0.0 else min(_FAC_MAX, max(_FAC_MIN, _SAFETY * err**-0.2))
            if rejected:
                fac = min(1.0, fac)
            t = t_new
            for j in range(6):
                y[j] = y1[j]
                k1[j] = k7[j]  # first same as last
            n_acc += 1
            rejected = False
            h *= fac
            st = _check(y, limit)
            if st != _OK:
                return st, t, n_acc, n_rej, n_rhs
        else:
            # A NaN error also lands here and shrinks the step until it is too small.
            h *= max(_FAC_MIN, _SAFETY * err**-0.2) if math.isfinite(err) else _FAC_MIN
            n_rej += 1
            rejected = True
    return _OK, t, n_acc, n_rej, n_rhs


@njit(parallel=True, cache=True)
def _dopri5_batch(
    theta, y0, rtol, atol, t_final, max_steps, limit, status, t_reached, y_out, n_steps, n_rhs
):
    for i in prange(theta.shape[0]):
        st, t, na, _nr, nf = dopri5_one(
            _rhs, y0[i], theta[i], rtol, atol, t_final, max_steps, limit, y_out[i]
        )
        status[i] = st
        t_reached[i] = t
        n_steps[i] = na
        n_rhs[i] = nf


def _outputs(n: int) -> tuple:
    return (
        np.zeros(n, dtype=np.int8),
        np.empty(n),
        np.empty((n, 6)),
        np.empty(n, dtype=np.int64),
        np.empty(n, dtype=np.int64),
    )


def rk4(
    workload: Workload, *, dt: float = RK4_DT, t_final: float = T_FINAL, threads: int = 0
) -> PeerResult:
    """Fixed-step RK4 over the batch, trajectories spread over ``threads`` (0: all)."""
    status, t_reached, y_out, n_steps, n_rhs = _outputs(len(workload))
    if threads:
        numba.set_num_threads(threads)
    _rk4_batch(
        workload.theta,
        workload.y0,
        dt,
        t_final,
        rk4_step_count(t_final, dt),
        DIVERGE_ABOVE,
        status,
        t_reached,
        y_out,
        n_steps,
    )
    np.multiply(n_steps, 4, out=n_rhs)
    return PeerResult(status, t_reached, y_out, n_steps, n_rhs)


def dopri5(
    workload: Workload,
    *,
    rtol: float = RTOL,
    atol: float = ATOL,
    t_final: float = T_FINAL,
    max_steps: int = MAX_STEPS,
    threads: int = 0,
) -> PeerResult:
    """Adaptive Dormand-Prince 5(4) over the batch, trajectories spread over ``threads``."""
    return run_dopri5(
        _dopri5_batch,
        workload,
        rtol=rtol,
        atol=atol,
        t_final=t_final,
        max_steps=max_steps,
        threads=threads,
    )


def run_dopri5(
    batch,
    workload: Workload,
    *,
    rtol: float = RTOL,
    atol: float = ATOL,
    t_final: float = T_FINAL,
    max_steps: int = MAX_STEPS,
    threads: int = 0,
) -> PeerResult:
    """Run a Dormand-Prince batch function with ``_dopri5_batch``'s signature on ``workload``.

    ``threads`` = 0 leaves numba's thread count as it is (all cores unless set before).
    """
    status, t_reached, y_out, n_steps, n_rhs = _outputs(len(workload))
    if threads:
        numba.set_num_threads(threads)
    batch(
        workload.theta,
        workload.y0,
        rtol,
        atol,
        t_final,
        max_steps,
        DIVERGE_ABOVE,
        status,
        t_reached,
        y_out,
        n_steps,
        n_rhs,
    )
    return PeerResult(status, t_reached, y_out, n_steps, n_rhs)


def warm_up() -> None:
    """Compile (or load from the cache) both integrators on a two-trajectory problem."""
    from workload import make_workload

    w = make_workload(2)
    rk4(w, t_final=0.01)
    dopri5(w, t_final=0.01)
