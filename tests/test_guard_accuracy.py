"""Numbers of multi-row batches against independent references, and the step control itself.

- The non-default batch of ``guard_support`` (15 rows: the lane path under the I&I laws; and
  under "rodas5p", which runs on the scalar path), with its plant, gains and divergence bound,
  against the SciPy DOP853 reference of
  ``reference_models``: states, outcome and failure time, integral metrics, and the sampled
  control ``u`` against the reference law at the reference states.
- At the default tolerances (rtol 1e-6, atol 1e-9), the core's Dormand-Prince against one
  written here in plain Python with the same step control: the number of steps, rejections and
  right-hand-side evaluations per trajectory must be (nearly) the same, and the core's error
  against the DOP853 reference no worse than a small factor of the independent one's. A step
  controller that became sloppier (fewer, longer steps) or wasteful (more steps) would fail.

State errors are scaled as in test_reference_scipy: component i at time t is compared as
``|got_i(t) - ref_i(t)| / max(1, max_{t' <= t} |ref_i(t')|)``.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import ii_manip as im
import numpy as np
import pytest
import reference_models as rm
from guard_support import (
    DIVERGE_ABOVE,
    EQUILIBRIUM_ROW,
    PLANT,
    ROWS,
    batch_inputs,
    gains_for,
    nondefault_options,
)
from states import full_state

T_FINAL = 5.0
GRID = np.linspace(0.0, T_FINAL, 101)
#: Rows with a reference (the equilibrium row is checked against its exact solution).
REF_ROWS = tuple(i for i in range(len(ROWS)) if i != EQUILIBRIUM_ROW)

#: Core tolerances of the comparison with the reference, and its state tolerance (as in
#: test_reference_scipy).
CORE_RTOL, CORE_ATOL = 1e-10, 1e-12
STATE_TOL = 1e-7
#: RK4 at dt = 1e-3: the accuracy test_reference_scipy asks of the one-row runs.
RK4_DT, RK4_STATE_TOL = 1e-3, 1e-6
#: A failure must be reported within this time of the reference's.
FAIL_DT = 0.01
#: Relative tolerance of the integral metrics at CORE_RTOL; for rows whose th3_hat reaches
#: the projection bound (see :func:`touches_bound`).
INTEGRAL_TOL, INTEGRAL_TOL_AT_BOUND = 1e-8, 1e-7


@functools.cache
def reference(controller: str, i: int) -> rm.Reference:
    theta, x0, th0 = batch_inputs(controller)
    return rm.simulate(
        controller,
        theta[i],
        x0[i],
        th0[i],
        t_final=T_FINAL,
        t_eval=GRID,
        plant=PLANT,
        gains=gains_for(controller),
        diverge_above=DIVERGE_ABOVE,
    )


@functools.cache
def core(controller: str, method: str, rtol: float, atol: float) -> im.BatchResult:
    """The whole non-default batch in one call (so on the lane path under the I&I laws)."""
    theta, x0, th0 = batch_inputs(controller)
    opts = {**nondefault_options(controller, method), "dt": RK4_DT}
    return im.batch_sim(theta, x0, th0, t_final=T_FINAL, t_eval=GRID, rtol=rtol, atol=atol, **opts)


def tight(controller: str, method: str = "dopri5") -> im.BatchResult:
    return core(controller, method, CORE_RTOL, CORE_ATOL)


def outcome(ref: rm.Reference) -> str:
    """The reference's outcome, a step-size underflow at a vanishing input gain counted as
    "singular" (there g reaches 1e-8 below the time resolution; see test_reference_scipy)."""
    if ref.status == "solver_failure" and rm.input_gain(ref.state_end) < 1e-4:
        return "singular"
    return ref.status


def scaled_state_error(got: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per-component max over time of the running-peak-scaled error (module docstring)."""
    peak = np.maximum.accumulate(np.maximum(np.abs(ref), 1.0), axis=0)
    return np.max(np.abs(got - ref) / peak, axis=0)


def compared_times(ref: rm.Reference, res: im.BatchResult, i: int) -> np.ndarray:
    """Grid points where both runs have a state: all of them for a success; up to 0.02 s
    before the reference stops for a failure (where the problem turns ill-conditioned)."""
    if outcome(ref) == "ok":
        return np.ones(GRID.size, bool)
    return GRID <= min(ref.t_end, float(res.t_reached[i])) - 0.02


@functools.cache
def touches_bound(controller: str, i: int) -> bool:
    """Whether the reference's th3_hat reaches the backstepping projection bound (at t = 0
    or later): there th3_hat' jumps, the right-hand side is discontinuous and integrators
    that step across the switch lose an order (see test_reference_scipy's chattering test)."""
    if controller != "bs":
        return False
    ref = reference(controller, i)
    th3 = ref.state(np.linspace(0.0, ref.t_end, 2001))[:, 5]
    return bool(np.min(th3) <= gains_for(controller).theta3_min + 1e-9)


CONTROLLER_IDS = list(im.CONTROLLERS)
#: The controllers compared here with the reference on every row of the non-default batch.
#: "ii_ext" is left out: from the rows with large x2(0) or x3(0) its loop is stiff enough that
#: the pure-Python reference takes minutes a row; test_ii_ext.py compares a non-default
#: >= 4-row batch of it with the reference, and its step counts with the independent
#: Dormand-Prince below.
REF_IDS = [c for c in CONTROLLER_IDS if c != "ii_ext"]


# ------------------------------------------------------------------------------------------
# the non-default batch against the reference
# ------------------------------------------------------------------------------------------


#: The adaptive methods, held to the same tolerances against the reference at CORE_RTOL.
ADAPTIVE = ("dopri5", "rodas5p")


@pytest.mark.parametrize("method", ADAPTIVE)
@pytest.mark.parametrize("controller", REF_IDS)
def test_nondefault_batch_matches_reference(controller: str, method: str) -> None:
    res = tight(controller, method)
    kinds = {i: outcome(reference(controller, i)) for i in REF_ROWS}
    # the batch has successes and rows stopped by the bound
    assert sum(k == "ok" for k in kinds.values()) >= 4, kinds
    assert any(k == "diverged" for k in kinds.values()), kinds
    for i in REF_ROWS:
        ref = reference(controller, i)
        status = im.Status(int(res.status[i]))
        kind = kinds[i]
        if kind == "ok":
            assert status == im.Status.OK, (i, status)
        elif kind == "diverged":
            assert status == im.Status.DIVERGED, (i, status)
            assert np.max(np.abs(res.state_final[i])) > DIVERGE_ABOVE, i
        else:
            assert kind == "singular", (i, ref.message)
            assert status in (im.Status.SINGULAR_INPUT, im.Status.STEP_TOO_SMALL), (i, status)
        if kind != "ok":
            assert abs(float(res.t_reached[i]) - ref.t_end) <= FAIL_DT, (i, ref.t_end)
        if kind == "diverged":
            # the bound is checked at step ends: the row stops at the end of the step that
            # crossed it, never before the crossing (observed 2e-4 to 5e-3 s after it)
            assert float(res.t_reached[i]) >= ref.t_end - 1e-6, (i, ref.t_end)
        keep = compared_times(ref, res, i)
        assert keep.sum() >= 5 or ref.t_end < 0.1, (i, ref.t_end)
        if keep.any():
            err = scaled_state_error(res.states[i][keep], ref.states[keep])
            assert np.all(err <= STATE_TOL), (i, err)
        if kind == "ok":
            # ISE, u energy and IAE are quadratures of the integrated state, as accurate as it
            # (the thresholds of test_reference_scipy). Where th3_hat reaches the projection
            # bound the integrand has kinks, stepped across under error control: first order
            # in rtol there (row 11 under "bs": u energy off by 4e-8 at rtol 1e-10, 3e-9 at
            # 1e-11, 4e-10 at 1e-12, converging to the reference)
            rel = INTEGRAL_TOL_AT_BOUND if touches_bound(controller, i) else INTEGRAL_TOL
            iae, ise, u_energy = ref.integrals
            assert res.ise[i] == pytest.approx(ise, rel=rel), i
            assert res.u_energy[i] == pytest.approx(u_energy, rel=rel), i
            assert res.iae[i] == pytest.approx(iae, rel=rel), i
            est = rm.estimation_error(ref.state_end, ref.theta, controller, gains_for(controller))
            assert res.est_error[i] == pytest.approx(est, rel=STATE_TOL, abs=STATE_TOL), i


@pytest.mark.parametrize("method", im.METHODS)
@pytest.mark.parametrize("controller", CONTROLLER_IDS)
def test_equilibrium_row_stays_put(controller: str, method: str) -> None:
    """From x(0) = 0 every derivative is exactly zero: the state and u stay zero."""
    res = core(controller, method, 1e-6, 1e-9)
    i = EQUILIBRIUM_ROW
    six = np.concatenate([batch_inputs(controller)[k][i] for k in (1, 2)])
    s0 = full_state(six, controller, plant=PLANT, gains=gains_for(controller))
    assert res.status[i] == im.Status.OK and res.t_reached[i] == T_FINAL
    assert np.all(res.states[i] == s0) and np.all(res.state_final[i] == s0)
    assert np.all(res.u[i] == 0.0)
    assert res.iae[i] == 0.0 and res.ise[i] == 0.0 and res.u_energy[i] == 0.0


def rk4_followed(controller: str, res: im.BatchResult, i: int) -> bool:
    """Rows RK4 is expected to follow at dt = 1e-3: both runs succeed and the right-hand side
    is smooth (for th3_hat at the projection bound see the xfail test below)."""
    ok = outcome(reference(controller, i)) == "ok" and res.status[i] == im.Status.OK
    return ok and not touches_bound(controller, i)


@pytest.mark.parametrize("controller", REF_IDS)
def test_nondefault_batch_rk4_matches_reference(controller: str) -> None:
    """RK4 at dt = 1e-3 on the lanes, on the rows it can follow (backstepping is too stiff
    for it from some of these initial states; test_reference_scipy shows that the failure is
    loud)."""
    res = core(controller, "rk4", 1e-6, 1e-9)
    rows = [i for i in REF_ROWS if rk4_followed(controller, res, i)]
    assert len(rows) >= 3, rows
    for i in rows:
        err = scaled_state_error(res.states[i], reference(controller, i).states).max()
        assert err <= RK4_STATE_TOL, (i, err)


#: th3_hat(t) >= theta3_min is what the projection is for. Under dopri5 the error control
#: bounds how far a step across the switch can carry th3_hat below the bound (observed at
#: most 6.5e-6 at the default tolerances, 1.8e-9 at rtol 1e-10).
BOUND_SLACK = {(1e-6, 1e-9): 1e-4, (CORE_RTOL, CORE_ATOL): 1e-7}


@pytest.mark.parametrize(("rtol", "atol"), list(BOUND_SLACK))
def test_dopri5_keeps_theta3_hat_at_the_bound(rtol: float, atol: float) -> None:
    res = core("bs", "dopri5", rtol, atol)
    below = gains_for("bs").theta3_min - np.nanmin(res.states[:, :, 5], axis=1)
    assert np.any([touches_bound("bs", i) for i in REF_ROWS])
    assert np.all(below <= BOUND_SLACK[(rtol, atol)]), below


@pytest.mark.xfail(
    strict=True,
    reason="RK4 applies the theta3_min projection per stage only: a step that crosses the bound "
    "while th3_hat falls fast ends below it, by up to about |th3_hat'|*dt/2, and th3_hat stays "
    "there while the clamp holds. At dt = 1e-3 rows 2, 7, 9, 11, 12, 13 go 7.6e-4, 9.5e-4, "
    "0.039, 0.030, 2.7e-3, 2.3e-4 below theta3_min = 0.05; rows 7, 9, 11, 12, 13 still end OK, "
    "with scaled state errors of 8.7e-4, 0.071, 0.12, 0.018, 2.3e-4 against the reference. "
    "Projecting theta3_hat after each step (to min(its start, theta3_min)) passes this test but "
    "turns test_reference_scipy's G-fast scenario at dt = 1e-3 from a loud SINGULAR_INPUT into "
    "an OK run 3.7e-2 off the reference, so it is not done",
)
def test_rk4_keeps_theta3_hat_at_the_bound() -> None:
    res = core("bs", "rk4", 1e-6, 1e-9)
    below = gains_for("bs").theta3_min - np.nanmin(res.states[:, :, 5], axis=1)
    assert np.all(below <= 1e-6), below


# ------------------------------------------------------------------------------------------
# the sampled control
# ------------------------------------------------------------------------------------------

#: u is compared relative to max(1, its running peak), like the states, at ten times their
#: tolerance: it is a smooth function of the state with large coefficients (M0 = 12.5 and
#: Km0 = 75 here, and the backstepping law's nested derivatives). Observed at most 6e-8
#: (dopri5, "bs"; 4e-10 under I&I), 9e-9 (rodas5p, whose samples come from the Hermite cubic
#: of its steps' ends; 5e-9 under I&I) and 3e-10 (rk4).
U_TOL = {
    "dopri5": 10 * STATE_TOL,
    "rodas5p": 10 * STATE_TOL,
    "auto": 10 * STATE_TOL,  # each step's samples are its own method's
    "rk4": 10 * RK4_STATE_TOL,
}
#: u at the core's own sampled state, computed by the reference law: the same function of the
#: same numbers, equal up to the rounding of different operation orders (observed <= 8e-16).
U_SELF_TOL = 1e-12


def _law(controller: str, states: np.ndarray) -> np.ndarray:
    gains = gains_for(controller)
    return np.array([rm.control(s, controller, PLANT, gains) for s in states])


@pytest.mark.parametrize("method", im.METHODS)
@pytest.mark.parametrize("controller", REF_IDS)
def test_sampled_u_matches_reference_law(controller: str, method: str) -> None:
    if method == "rk4":
        res = core(controller, "rk4", 1e-6, 1e-9)
    else:
        res = core(controller, method, CORE_RTOL, CORE_ATOL)
    checked = 0
    for i in REF_ROWS:
        ref = reference(controller, i)
        if method == "rk4" and not rk4_followed(controller, res, i):
            continue
        keep = compared_times(ref, res, i)
        if not keep.any():
            continue
        u = res.u[i][keep]
        assert np.all(np.isfinite(u)), i
        u_ref = _law(controller, ref.states[keep])
        scale = np.maximum.accumulate(np.maximum(np.abs(u_ref), 1.0))
        err = np.max(np.abs(u - u_ref) / scale)
        assert err <= U_TOL[method], (i, err)
        # and u is the law at the core's own sample, not at some other stage or state
        u_self = _law(controller, res.states[i][keep])
        err_self = np.max(np.abs(u - u_self) / np.maximum(np.abs(u_self), 1.0))
        assert err_self <= U_SELF_TOL, (i, err_self)
        checked += int(keep.sum())
    assert checked >= 300


# ------------------------------------------------------------------------------------------
# the step control at the default tolerances, against an independent Dormand-Prince
# ------------------------------------------------------------------------------------------

# Dormand & Prince (1980) tableau, continuous extension of Hairer, Norsett & Wanner (the
# closed loops are autonomous, so the stage times are not needed).
DP_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)
#: 5th-order weights minus the embedded 4th-order ones.
DP_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)
DP_D = (
    -12715105075 / 11282082432,
    0.0,
    87487479700 / 32700410799,
    -10690763975 / 1880347072,
    701980252875 / 199316789632,
    -1453857185 / 822651844,
    69997945 / 29380423,
)
SAFETY, FAC_MIN, FAC_MAX = 0.9, 0.2, 10.0


def independent_dopri5(
    f: Any, y0: np.ndarray, t_final: float, t_eval: np.ndarray, rtol: float, atol: float
) -> dict[str, Any]:
    """Dormand-Prince 5(4) with the step control the core documents, in plain Python.

    Hairer's initial step; error norm RMS over the components of the error estimate scaled by
    ``atol + rtol*max(|y|, |y1|)``; accepted when <= 1; new step ``h*clip(SAFETY*err^(-1/5),
    FAC_MIN, fac_max)`` with fac_max = 1 right after a rejection and FAC_MAX otherwise; a
    rejection scales by ``max(SAFETY*err^(-1/5), FAC_MIN)``; a stage where ``f`` fails (a
    singular input gain) rejects with FAC_MIN; the last step is stretched to land on t_final
    once ``t + 1.01*h >= t_final``. Counts evaluations like the core: one at the start, one
    in the initial-step guess, six per attempt (fewer when a stage fails).
    """
    y = np.array(y0, float)
    n = y.size

    def norm(v: np.ndarray, w: np.ndarray) -> float:
        return math.sqrt(float(np.sum((v / (atol + rtol * np.abs(w))) ** 2)) / n)

    f0 = f(y)
    n_rhs = 1
    d0, d1 = norm(y, y), norm(f0, y)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, t_final)
    n_rhs += 1
    d2 = norm(f(y + h0 * f0) - f0, y) / h0
    dmax = max(d1, d2)
    h1 = max(h0 * 1e-3, 1e-6) if dmax <= 1e-15 else (0.01 / dmax) ** 0.2
    h = min(100.0 * h0, h1, t_final)

    out = np.full((len(t_eval), n), np.nan)
    j = 0
    while j < len(t_eval) and t_eval[j] == 0.0:
        out[j] = y
        j += 1
    k: list[Any] = [f0] + [None] * 6
    t, n_steps, n_rejected, last_rejected = 0.0, 0, 0, False
    while t < t_final:
        last = t + 1.01 * h >= t_final
        if last:
            h = t_final - t
        t1 = t_final if last else t + h
        failed = False
        for i in range(1, 7):
            try:
                k[i] = f(y + h * sum(a * k[m] for m, a in enumerate(DP_A[i])))
            except ValueError:
                n_rhs += i
                failed = True
                break
        if failed:
            n_rejected += 1
            last_rejected = True
            h *= FAC_MIN
            continue
        n_rhs += 6
        y1 = y + h * sum(a * k[m] for m, a in enumerate(DP_A[6]))
        e = h * sum(c * k[m] for m, c in enumerate(DP_E))
        sc = atol + rtol * np.maximum(np.abs(y), np.abs(y1))
        err = math.sqrt(float(np.sum((e / sc) ** 2)) / n)
        if err > 1.0:
            n_rejected += 1
            last_rejected = True
            h *= max(SAFETY * err**-0.2, FAC_MIN)
            continue
        n_steps += 1
        while j < len(t_eval) and t_eval[j] <= t1:
            s = (t_eval[j] - t) / h
            r2 = y1 - y
            r3 = h * k[0] - r2
            r4 = r2 - h * k[6] - r3
            r5 = h * sum(d * k[m] for m, d in enumerate(DP_D))
            out[j] = y + (r2 + (r3 + (r4 + r5 * (1 - s)) * s) * (1 - s)) * s
            j += 1
        t, y = t1, y1
        k[0] = k[6]
        fac_max = 1.0 if last_rejected else FAC_MAX
        h *= fac_max if err == 0.0 else min(max(SAFETY * err**-0.2, FAC_MIN), fac_max)
        last_rejected = False
    return {
        "n_steps": n_steps,
        "n_rejected": n_rejected,
        "n_rhs": n_rhs,
        "state_final": y,
        "states": out,
    }


#: Rows of the non-default batch that regulate under every controller. Under the I&I laws
#: and on "bs" rows whose th3_hat stays off the projection bound the right-hand side is
#: smooth, and the two step sequences can only part by a rounding flip of a step decision.
#: Where th3_hat reaches the bound it is discontinuous, and which side of the switch a stage
#: lands on is itself a rounding question: a flip there moves the counts by several steps.
DP_ROWS = {"ii": (0, 1, 3, 7, 13), "ii_paper": (0, 1, 3, 7, 13), "bs": (0, 1, 3, 4, 7, 11, 13, 14)}
#: Smooth rows: accepted steps and rejections may each differ by this many (observed: none).
STEP_MARGIN = 2
#: Rows at the bound: accepted steps, attempts and evaluations may differ by 2 + 10 % (observed:
#: none but row 11, with 94/35/768 steps/rejections/evaluations against 89/31/714).
BOUND_MARGIN = 0.1
#: The core's scaled state error over the grid may exceed the independent one's by this factor
#: (observed 1.000 where the steps are the same; 0.38 on row 11 under "bs").
ERR_FACTOR = 1.5
DEFAULT_RTOL, DEFAULT_ATOL = 1e-6, 1e-9


@pytest.mark.parametrize("controller", REF_IDS)
def test_step_control_matches_independent_dopri5(controller: str) -> None:
    res = core(controller, "dopri5", DEFAULT_RTOL, DEFAULT_ATOL)
    theta, x0, th0 = batch_inputs(controller)
    gains = gains_for(controller)
    smooth = [i for i in DP_ROWS[controller] if not touches_bound(controller, i)]
    assert len(smooth) >= 3, smooth
    for i in DP_ROWS[controller]:
        ref = reference(controller, i)
        assert outcome(ref) == "ok" and res.status[i] == im.Status.OK, i

        def f(s: np.ndarray, i: int = i) -> np.ndarray:
            return rm.rhs(s, theta[i], controller, PLANT, gains)

        y0 = np.concatenate([x0[i], th0[i]])
        ind = independent_dopri5(f, y0, T_FINAL, GRID, DEFAULT_RTOL, DEFAULT_ATOL)
        steps, rejected, rhs = (int(res.n_steps[i]), int(res.n_rejected[i]), int(res.n_rhs[i]))
        want = (ind["n_steps"], ind["n_rejected"], ind["n_rhs"])
        what = f"row {i}: core (steps, rejected, rhs) {(steps, rejected, rhs)}, independent {want}"
        if i in smooth:
            assert abs(steps - want[0]) <= STEP_MARGIN, what
            assert abs(rejected - want[1]) <= STEP_MARGIN, what
            assert abs(rhs - want[2]) <= 6 * 2 * STEP_MARGIN, what
        else:
            for got, exp in ((steps, want[0]), (steps + rejected, want[0] + want[1])):
                assert abs(got - exp) <= 2 + BOUND_MARGIN * exp, what
            assert abs(rhs - want[2]) <= 6 * 2 + BOUND_MARGIN * want[2], what

        err_core = scaled_state_error(res.states[i], ref.states).max()
        err_ind = scaled_state_error(ind["states"], ref.states).max()
        # the yardstick itself is accurate to about the tolerance (observed <= 6e-5)
        assert err_ind <= 1e-3, (i, err_ind)
        assert err_core <= ERR_FACTOR * err_ind, (i, err_core, err_ind)
