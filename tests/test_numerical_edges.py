"""Numerical edge cases of the integrators and of failure detection.

``t_final`` below the RK4 step, output grids of one point, at 0 or exactly at ``t_final``,
states starting exactly at and just beyond a failure threshold, an input gain
``1 + theta_hat3 * x3**2`` that reaches zero at the start or during a run (with healthy rows
in the same batch), the finite-time escape of scenario B driving Dormand-Prince to its minimum
step, ``min_step`` > 0 and ``max_steps = 1``.

The regression tests at the end pin behaviours that were once wrong.
"""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import ii_manip as im
import numpy as np
import pytest
from ii_manip import Status
from states import full_state, state_dim

THETA = np.array([0.1, 0.2, 0.3])
X0 = np.array([0.5, 0.0, 0.0])
TH_A = np.array([0.0, 0.0, 0.3])  # scenario A: theta_3 known
TH_B = np.zeros(3)  # scenario B: theta_3 unknown
METHODS = im.METHODS


def rk4_step(y: np.ndarray, h: float, controller: str) -> np.ndarray:
    """One classic RK4 step of the closed loop, from the public right-hand side."""

    def f(s: np.ndarray) -> np.ndarray:
        return im.closed_loop_rhs(s, THETA, controller=controller)

    k1 = f(y)
    k2 = f(y + k1 * (0.5 * h))
    k3 = f(y + k2 * (0.5 * h))
    k4 = f(y + k3 * h)
    return y + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)


def one_row(res: im.BatchResult, i: int) -> dict:
    """Every output of row ``i`` of a batch, for comparing rows across batches."""
    out = {}
    for f in dataclasses.fields(res):
        v = getattr(res, f.name)
        if v is not None and f.name != "t":
            out[f.name] = v[i]
    return out


def assert_rows_equal(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k


# --------------------------------------------------------------------------------------------
# Short spans and output grids


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_rk4_t_final_below_dt_takes_one_step_landing_on_t_final(controller):
    h = 3e-4  # < dt = 1e-3
    y0 = full_state([0.5, 0.1, -0.2, 0.0, 0.0, 0.3], controller)
    res = im.batch_sim(
        THETA,
        y0[:3],
        y0[3:6],
        controller=controller,
        method="rk4",
        dt=1e-3,
        t_final=h,
        t_eval=[0.0, h / 2, h],
    )
    assert res.status[0] == Status.OK
    assert res.n_steps[0] == 1 and res.n_rejected[0] == 0
    assert res.t_reached[0] == h  # exactly: the step is shortened to land on t_final
    np.testing.assert_allclose(res.state_final[0], rk4_step(y0, h, controller), rtol=1e-13)
    assert np.array_equal(res.states[0, 0], y0)
    assert np.array_equal(res.states[0, -1], res.state_final[0])
    assert np.all(np.isfinite(res.states)) and np.all(np.isfinite(res.u))


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("t_final", [5e-324, 1e-300, 1e-12, 1e-6])
def test_tiny_t_final_reaches_it_exactly(method, t_final):
    res = im.batch_sim(THETA, X0, TH_A, method=method, t_final=t_final, t_eval=[0.0, t_final])
    assert res.status[0] == Status.OK
    assert res.t_reached[0] == t_final
    assert res.n_steps[0] >= 1
    assert np.all(np.isfinite(res.states))
    # Nothing moves measurably in so short a time.
    np.testing.assert_allclose(res.state_final[0], np.r_[X0, TH_A], atol=1e-5)


def test_simulate_default_grid_of_a_tiny_t_final_keeps_zero():
    tr = im.simulate(THETA, X0, TH_A, t_final=1e-13)
    assert tr.t.tolist() == [0.0, 1e-13]
    assert np.array_equal(tr.states[0], np.r_[X0, TH_A])


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_single_point_t_eval(controller, method):
    t_final = 0.7317  # not a multiple of the rk4 step
    kw = dict(controller=controller, method=method, t_final=t_final)
    at_end = im.batch_sim(THETA, X0, TH_A, t_eval=[t_final], **kw)
    at_zero = im.batch_sim(THETA, X0, TH_A, t_eval=[0.0], **kw)
    inside = im.batch_sim(THETA, X0, TH_A, t_eval=[0.3], **kw)
    dense = im.batch_sim(THETA, X0, TH_A, t_eval=np.linspace(0.0, t_final, 11), **kw)
    for r in (at_end, at_zero, inside, dense):
        assert r.status[0] == Status.OK
        assert r.states.shape[:2] == (1, r.t.shape[0])
    # Exactly t_final: the sample is the final state, bit for bit.
    assert np.array_equal(at_end.states[0, 0], at_end.state_final[0])
    # 0: the initial state, and u there is the control at the initial state.
    s0 = full_state(np.r_[X0, TH_A], controller)
    assert np.array_equal(at_zero.states[0, 0], s0)
    assert at_zero.u[0, 0] == im.control(s0, controller=controller)
    # The output grid does not change the integration: same steps, same end, same sample.
    for r in (at_zero, inside, dense):
        assert np.array_equal(r.state_final, at_end.state_final)
        assert np.array_equal(r.n_steps, at_end.n_steps)
    assert np.array_equal(dense.states[0, 0], at_zero.states[0, 0])
    assert np.array_equal(dense.states[0, -1], at_end.states[0, 0])
    tight = im.batch_sim(THETA, X0, TH_A, t_eval=[0.29, 0.3, 0.31], **kw)
    assert np.array_equal(tight.states[0, 1], inside.states[0, 0])


# --------------------------------------------------------------------------------------------
# Failure thresholds at t = 0


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("controller", ["ii", "ii_paper"])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_state_exactly_at_diverge_above_is_ok(controller, method, sign):
    # theta_hat3' = 0 under I&I, so theta_hat3 stays exactly on the threshold for the whole run
    # (the other states stay below 0.5 here): |x| == diverge_above is not divergence.
    limit = 1.0
    res = im.batch_sim(
        THETA,
        [0.2, 0.0, 0.0],
        [0.0, 0.0, sign * limit],
        controller=controller,
        method=method,
        t_final=1.0,
        diverge_above=limit,
        t_eval=np.linspace(0.0, 1.0, 11),
    )
    assert res.status[0] == Status.OK
    assert res.state_final[0, 5] == sign * limit
    assert np.all(np.isfinite(res.states))


#: The controllers whose whole initial state is given (no states of their own).
SIX = [c for c in im.CONTROLLERS if state_dim(c) == 6]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("controller", SIX)
@pytest.mark.parametrize("component", range(6))
def test_state_just_beyond_diverge_above_fails_at_t0(controller, method, component):
    limit = 2.0
    y0 = np.array([0.2, 0.1, 0.0, 0.0, 0.0, 0.3])
    at = y0.copy()
    at[component] = -limit
    beyond = y0.copy()
    beyond[component] = -np.nextafter(limit, np.inf)
    kw = dict(controller=controller, method=method, t_final=1.0, diverge_above=limit)
    t_eval = [0.0, 0.5, 1.0]

    ok = im.batch_sim(THETA, at[:3], at[3:], **kw)
    at_start = ok.status[0] == Status.DIVERGED and ok.n_steps[0] == 0
    assert not at_start, "a state exactly at diverge_above is not divergence"

    res = im.batch_sim(THETA, beyond[:3], beyond[3:], t_eval=t_eval, **kw)
    assert res.status[0] == Status.DIVERGED
    assert res.t_reached[0] == 0.0
    assert res.n_steps[0] == 0 and res.n_rejected[0] == 0 and res.n_rhs[0] == 0
    assert np.array_equal(res.state_final[0], beyond)
    # The t = 0 sample is the initial state (and its control); later samples are NaN.
    assert np.array_equal(res.states[0, 0], beyond)
    assert res.u[0, 0] == im.control(beyond, controller=controller)
    assert np.all(np.isnan(res.states[0, 1:])) and np.all(np.isnan(res.u[0, 1:]))
    # Nothing was integrated: zero integrals and peaks, no settling time.
    assert res.iae[0] == res.ise[0] == res.u_energy[0] == res.u_peak[0] == 0.0
    assert np.isnan(res.settling_time[0])
    assert np.isfinite(res.est_error[0]) and res.overshoot[0] == 0.0


@pytest.mark.parametrize("method", METHODS)
def test_an_own_state_beyond_diverge_above_fails_at_t0(method):
    """ "ii_ext"'s input x4(0), chosen by the controller, is a state like the others."""
    x0 = [0.5, 0.3, 0.1]
    x4 = im.initial_state(x0, TH_B, controller="ii_ext")[6]
    assert abs(x4) > 1.0
    kw = dict(controller="ii_ext", method=method, t_final=1.0)
    at = im.batch_sim(THETA, x0, TH_B, diverge_above=abs(x4), **kw)
    assert not (at.status[0] == Status.DIVERGED and at.n_steps[0] == 0)
    beyond = im.batch_sim(THETA, x0, TH_B, diverge_above=np.nextafter(abs(x4), 0.0), **kw)
    assert beyond.status[0] == Status.DIVERGED and beyond.n_steps[0] == 0
    assert beyond.state_final[0, 6] == x4


# --------------------------------------------------------------------------------------------
# Singular input gain, with healthy rows in the same batch

SINGULAR_CASES = {
    # controller: (x0 of the row that becomes singular during the run, its theta_hat0)
    "ii": ([0.5, 0.0, 0.0], [0.0, 0.0, -0.05]),
    "ii_paper": ([0.5, 0.0, 0.0], [0.0, 0.0, -0.05]),
    "bs": ([1.0, 0.5, 0.0], [0.0, 0.0, -0.05]),
    # None: "ii_ext"'s estimate vartheta3 moves monotonically from vartheta3(0) towards
    # theta3 > 0, so from starts like these no run reaches the singular gain (none of 4000
    # random starts with th3_hat(0) in [-0.6, 0] did); only a start can be singular.
    "ii_ext": None,
}


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_singular_input_gain_is_a_status_and_leaves_other_rows_intact(controller, method):
    case = SINGULAR_CASES[controller]
    x_run, th_run = case if case is not None else ([0.5, 0.0, 1.0], [0.0, 0.0, -2.0])
    theta = np.tile(THETA, (4, 1))
    x0 = np.array([X0, [0.5, 0.0, 1.0], x_run, [-0.3, 0.2, 0.0]])
    # Row 1: 1 + (-2) * 1**2 < 0 at t = 0. Row 2: the gain reaches 0 during the run.
    th0 = np.array([TH_A, [0.0, 0.0, -2.0], th_run, TH_A])
    t_eval = np.linspace(0.0, 20.0, 201)
    kw = dict(controller=controller, method=method, t_final=20.0, t_eval=t_eval, diverge_above=1e6)
    if controller == "bs" and method == "rk4":
        # RK4 at the default 1e-3 is too coarse for backstepping's fast adaptation from row 3
        # (see test_rk4_too_coarse_for_backstepping_adaptation_fails_cleanly).
        kw["dt"] = 1e-4
    res = im.batch_sim(theta, x0, th0, **kw)

    assert res.status.tolist()[1:3] == [Status.SINGULAR_INPUT] * 2
    # At the start: nothing integrated, the initial state recorded, no control exists there.
    assert res.t_reached[1] == 0.0 and res.n_steps[1] == 0
    assert np.array_equal(res.states[1, 0], full_state(np.r_[x0[1], th0[1]], controller))
    assert np.isnan(res.u[1, 0])
    assert np.all(np.isnan(res.states[1, 1:]))
    if case is None:
        return
    # During the run: a finite last point before the singular surface.
    assert 0.0 < res.t_reached[2] < 20.0
    assert np.all(np.isfinite(res.state_final[2]))
    last = t_eval <= res.t_reached[2]
    assert np.all(np.isfinite(res.states[2][t_eval < res.t_reached[2]]))
    assert np.all(np.isnan(res.states[2][~last]))

    # The healthy rows: OK, every output finite (they settle within 20 s), and identical to
    # the same rows simulated without the singular ones.
    alone = im.batch_sim(theta[[0, 3]], x0[[0, 3]], th0[[0, 3]], **kw)
    for i, j in ((0, 0), (3, 1)):
        assert res.status[i] == Status.OK
        row = one_row(res, i)
        for name, v in row.items():
            if name == "load_estimate":
                # NaN by definition for these gains (no load estimate)
                assert np.all(np.isnan(v)), f"row {i}: load_estimate {v}"
                continue
            assert np.all(np.isfinite(v)), f"row {i}: {name} not finite"
        assert_rows_equal(row, one_row(alone, j))


# --------------------------------------------------------------------------------------------
# Finite-time escape, the minimum step and the step budget


@pytest.mark.parametrize("controller", ["ii", "ii_paper"])
def test_scenario_b_escape_drives_dopri5_to_its_minimum_step(controller):
    # Scenario B of the model specification: x3 escapes in finite time (under a second).
    # With no divergence threshold, Dormand-Prince must give up by itself, cheaply.
    res = im.batch_sim(THETA, X0, TH_B, controller=controller, t_final=20.0, diverge_above=np.inf)
    assert res.status[0] in (Status.STEP_TOO_SMALL, Status.NONFINITE)
    work = int(res.n_steps[0] + res.n_rejected[0])
    assert work < 2_000, work  # the default budget is 100 000 attempted steps
    assert 0.3 < res.t_reached[0] < 1.0
    assert np.all(np.isfinite(res.state_final[0]))
    assert abs(res.state_final[0, 2]) > 1e4  # x3 was escaping
    # With the default threshold the same run is DIVERGED, a little earlier.
    div = im.batch_sim(THETA, X0, TH_B, controller=controller, t_final=20.0)
    assert div.status[0] == Status.DIVERGED
    assert div.t_reached[0] <= res.t_reached[0]


@pytest.mark.parametrize("controller", ["ii", "ii_paper"])
def test_min_step_ends_the_escape_earlier(controller):
    kw = dict(controller=controller, t_final=20.0, diverge_above=np.inf)
    free = im.batch_sim(THETA, X0, TH_B, **kw)
    # 1e-4 is below the first step (about 3e-4), so only the escape reaches it.
    floor = im.batch_sim(THETA, X0, TH_B, min_step=1e-4, **kw)
    assert floor.status[0] == Status.STEP_TOO_SMALL
    assert 0.3 < floor.t_reached[0] < free.t_reached[0]
    assert floor.n_steps[0] + floor.n_rejected[0] < free.n_steps[0] + free.n_rejected[0]
    # It stopped where the trajectory was still tame enough for 1e-4 steps.
    assert abs(floor.state_final[0, 2]) < abs(free.state_final[0, 2])
    # And a floor below every step the run takes changes nothing.
    low = im.batch_sim(THETA, X0, TH_A, min_step=1e-5, controller=controller, t_final=20.0)
    ref = im.batch_sim(THETA, X0, TH_A, controller=controller, t_final=20.0)
    assert_rows_equal(one_row(low, 0), one_row(ref, 0))


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_max_steps_one(controller):
    d = im.batch_sim(THETA, X0, TH_A, controller=controller, t_final=20.0, max_steps=1)
    assert d.status[0] == Status.MAX_STEPS
    assert d.n_steps[0] + d.n_rejected[0] == 1
    assert 0.0 <= d.t_reached[0] < 20.0 and np.all(np.isfinite(d.state_final))
    if d.n_steps[0] == 1:
        assert d.t_reached[0] > 0.0
    r = im.batch_sim(
        THETA, X0, TH_A, controller=controller, method="rk4", dt=0.01, t_final=20.0, max_steps=1
    )
    assert r.status[0] == Status.MAX_STEPS
    assert r.n_steps[0] == 1 and r.t_reached[0] == 0.01
    np.testing.assert_allclose(
        r.state_final[0],
        rk4_step(full_state(np.r_[X0, TH_A], controller), 0.01, controller),
        rtol=1e-13,
    )
    # One step that covers the whole span is enough.
    whole = im.batch_sim(
        THETA, X0, TH_A, controller=controller, method="rk4", dt=0.01, t_final=0.005, max_steps=1
    )
    assert whole.status[0] == Status.OK and whole.t_reached[0] == 0.005


# --------------------------------------------------------------------------------------------
# The examples of the failure-modes documentation produce the statuses they claim

FAILURE_MODES_DOC = Path(__file__).resolve().parent.parent / "docs" / "failure_modes.md"


def doc_examples() -> list:
    text = FAILURE_MODES_DOC.read_text(encoding="utf-8")
    out = []
    heading = "intro"
    for m in re.finditer(r"^## ([^\n]+)$|^```python\n(.*?)^```", text, re.S | re.M):
        if m.group(1):
            heading = re.sub(r"\W+", "-", m.group(1)).strip("-").lower()
        else:
            out.append(pytest.param(m.group(2), id=heading))
    return out


@pytest.mark.skipif(not FAILURE_MODES_DOC.exists(), reason="documentation not present")
@pytest.mark.parametrize("code", doc_examples() if FAILURE_MODES_DOC.exists() else [])
def test_failure_modes_doc_example(code):
    exec(compile(code, str(FAILURE_MODES_DOC), "exec"), {"__name__": "__doc_example__"})


# --------------------------------------------------------------------------------------------
# Regressions: behaviours that once were wrong

# Right-hand sides too large to step from, with the status each must end with: a slope of
# 2.5e307 is finite, but no step above the smallest normal double passes the error test
# (STEP_TOO_SMALL); a slope that is infinite, or gains that overflow every stage, leave no
# finite step at all (NONFINITE).
OVERFLOW_AT_T0 = [
    pytest.param([1e308, 1e308, 1e308], X0, {}, Status.STEP_TOO_SMALL, id="huge-theta"),
    pytest.param(
        THETA, [1e100, 0.0, 0.0], {"diverge_above": np.inf}, Status.NONFINITE, id="huge-x0"
    ),
    pytest.param(
        THETA, X0, {"gains": im.IIGains(1e308, 1e308, 1e308)}, Status.NONFINITE, id="huge-gains"
    ),
]


@pytest.mark.parametrize("rows", [1, 4], ids=["scalar", "lanes"])
@pytest.mark.parametrize(("theta", "x0", "kw", "status"), OVERFLOW_AT_T0)
def test_overflowing_slope_at_t0_ends_the_row_at_once(theta, x0, kw, status, rows):
    # No step can be taken from the initial state. (The step floor at t = 0 was once 0, and
    # such rows retried a zero step until max_steps. Later an infinite slope made the initial
    # step guess 0 and the row ended STEP_TOO_SMALL instead of NONFINITE.)
    theta = np.tile(theta, (rows, 1))
    res = im.batch_sim(theta, x0, TH_A, t_final=1.0, **kw)
    assert np.all(res.status == status), [Status(int(s)).name for s in res.status]
    assert np.all(res.n_steps == 0) and np.all(res.n_rejected < 2_000)
    assert np.all(res.t_reached == 0.0)
    assert np.array_equal(res.state_final, np.tile(np.r_[x0, TH_A], (rows, 1)))


HUGE_BUDGET = textwrap.dedent(
    """
    import ii_manip as im
    r = im.batch_sim([1e308] * 3, [0.5, 0.0, 0.0], t_final=1.0, max_steps=2**62)
    print(int(r.status[0]), int(r.n_steps[0] + r.n_rejected[0]))
    """
)


def test_nonfinite_slope_at_t0_with_a_huge_budget_returns_at_once():
    # In a child process: a regression would spin for days.
    try:
        proc = subprocess.run(
            [sys.executable, "-c", HUGE_BUDGET], capture_output=True, text=True, timeout=20
        )
    except subprocess.TimeoutExpired:
        pytest.fail("batch_sim still running after 20 s")
    assert proc.returncode == 0, proc.stderr[-2000:]
    status, work = (int(x) for x in proc.stdout.split())
    assert status == Status.STEP_TOO_SMALL and work < 2_000


def test_nan_stage_is_nonfinite_not_singular():
    # Scenario B under "ii" with rk4 and no threshold: x3 overflows inside a step. theta_hat3
    # stays 0, so the input gain is exactly 1: a NaN there is non-finite, not singular.
    res = im.batch_sim(THETA, X0, TH_B, method="rk4", t_final=2.0, diverge_above=np.inf)
    assert res.state_final[0, 5] == 0.0
    assert res.status[0] == Status.NONFINITE, Status(int(res.status[0])).name


@pytest.mark.parametrize("min_step", [1e-3, 2e-3])
def test_min_step_above_the_first_step_guess(min_step):
    # Scenario A: Hairer's first guess is about 3e-4 and every later step is >= 2.9e-3. The
    # first step starts at min_step instead of failing at t = 0.
    res = im.batch_sim(THETA, X0, TH_A, t_final=20.0, min_step=min_step)
    assert res.status[0] == Status.OK, (Status(int(res.status[0])).name, res.t_reached[0])
    ref = im.batch_sim(THETA, X0, TH_A, t_final=20.0)
    np.testing.assert_allclose(res.state_final, ref.state_final, atol=1e-5)


def test_a_last_step_shorter_than_min_step_is_not_a_failure():
    kw = dict(rtol=1e-2, atol=1e-4)
    # The accepted step times of the free run.
    times = [
        float(im.batch_sim(THETA, X0, TH_A, t_final=5.0, max_steps=k, **kw).t_reached[0])
        for k in range(1, 8)
    ]
    steps = np.diff([0.0, *times])
    min_step = 0.99 * steps[0]
    # A step k of length in [min_step, 50 * min_step): ending t_final half a min_step after
    # it leaves a last step (shortened to land on t_final) below the floor.
    k = next(i for i in range(1, len(steps)) if min_step <= steps[i] < 50 * min_step)
    t_final = times[k] + 0.5 * min_step
    res = im.batch_sim(THETA, X0, TH_A, t_final=t_final, min_step=min_step, **kw)
    assert res.n_steps[0] >= k + 1
    assert res.status[0] == Status.OK, (Status(int(res.status[0])).name, res.t_reached[0])


@pytest.mark.parametrize("method", METHODS)
def test_overflowing_quadratures_are_inf_not_nan(method):
    # |u| ~ 1e300 from a plant whose derived constants are all finite (M0 = 1e-300): u^2
    # overflows, and a negative Dormand-Prince weight once turned inf - inf into NaN.
    plant = im.PlantParams(D=1e300, M=1e300, N=1e300)
    res = im.batch_sim([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], plant=plant, t_final=0.2, method=method)
    assert res.status[0] == Status.OK
    assert res.u_energy[0] == np.inf and res.u_peak[0] == np.inf
    for name in im.METRICS[1:]:
        assert not np.isnan(getattr(res, name)[0]), name


def test_samples_inside_a_diverging_step_are_whole_states_or_nan():
    # RK4 with a step far too coarse: the step ends DIVERGED with a non-finite end slope, so
    # its interpolant is not finite inside the step.
    res = im.batch_sim(
        [0.0, 0.0, 1e10],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0],
        method="rk4",
        dt=0.05,
        t_final=0.3,
        t_eval=[0.0, 0.01, 0.02, 0.1],
    )
    assert res.status[0] == Status.DIVERGED and res.t_reached[0] == 0.05
    assert np.array_equal(res.states[0, 0], [0.0, 0.0, 1.0, 0.0, 0.0, 1.0])
    for sample in res.states[0]:
        assert np.all(np.isfinite(sample)) or np.all(np.isnan(sample)), sample


@pytest.mark.parametrize(
    "kw", [{"t_final": 5e-324}, {"t_final": 0.3, "dt": 5e-324, "max_steps": 1}]
)
@pytest.mark.parametrize("rows", [1, 4], ids=["scalar", "lanes"])
def test_quadrature_over_a_subnormal_span_is_never_nan(kw, rows):
    # rk4's quadrature weight h/6 underflows to 0 while u^2 (|u| ~ 1e300) overflows: the
    # integral of an overflowing integrand is reported +inf, as dopri5 does, not inf * 0 = NaN.
    plant = im.PlantParams(D=1e300, M=1e300, N=1e300)
    theta = np.tile(THETA, (rows, 1))
    res = im.batch_sim(theta, [0.0, 0.0, 0.5], TH_B, plant=plant, method="rk4", **kw)
    assert np.all(np.isin(res.status, [Status.OK, Status.MAX_STEPS]))
    assert np.all(res.u_energy == np.inf) and not np.any(np.isnan(res.ise))


@pytest.mark.parametrize("method", ["dopri5", "rk4"])
@pytest.mark.parametrize("scale", [1e-155, 1e-158, 1e-161])
def test_integrals_of_squares_are_never_negative(method, scale):
    # Subnormal integrands: Dormand-Prince's negative weight once left ise and u_energy at
    # about -1e-307 for such rows.
    rng = np.random.default_rng(7)
    x0 = rng.uniform(-1.0, 1.0, (40, 3)) * scale
    x0[:, 2] = 0.0
    res = im.batch_sim(np.tile(THETA, (40, 1)), x0, TH_A, t_final=1.0, method=method, dt=1e-2)
    assert np.all(res.status == Status.OK)
    assert np.all(res.ise >= 0.0) and np.all(res.u_energy >= 0.0)
    assert not np.any(np.signbit(res.ise)) and not np.any(np.signbit(res.u_energy))
