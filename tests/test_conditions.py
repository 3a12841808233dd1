"""batch_sim under operating conditions: a voltage limit, a true plant that differs from the
controllers' model, and a load torque on the joint.

``u_max`` saturates the input the plant receives (the controllers' own equations keep the
commanded input), ``plant_true`` is the plant whose vector field is integrated (``plant`` stays
the controllers' model) and ``disturbance`` = (d0, d1, omega) adds the load torque
d0 + d1*sin(omega*t), so that x2' gains tau_d(t)/D of the true plant.

The core is compared with the independent SciPy reference (``reference_models.simulate`` with
the same conditions), with the state norm of the reference tests: component i at time t as

    |core_i(t) - ref_i(t)| / max(1, max_{t' <= t} |ref_i(t')|)  <=  STATE_TOL.

Neutral values of the options must give the results of leaving them out bit for bit, a row's
result must not depend on the other rows' conditions, and bad values must be refused with a
message naming the argument and the row.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import ii_manip as im
import numpy as np
import pytest
import reference_models as rm
from hypothesis import given, settings
from hypothesis import strategies as st

CONTROLLERS = rm.CONTROLLERS_EXT
CONDITIONS = ("u_max", "plant_true", "disturbance", "all")

#: Integration tolerances of the core runs compared with the reference.
CORE_RTOL, CORE_ATOL = 1e-10, 1e-12
#: Scaled state error allowed at CORE_RTOL, for every condition (see test_states_match_reference).
STATE_TOL = 1e-7

T_FINAL = 3.0
GRID = np.linspace(0.0, T_FINAL, 151)

PAPER = (0.1, 0.2, 0.3)
#: Four rows (theta, x0, theta_hat0) per controller: four rows take the lane path.
ROWS = {
    "ii": [
        (PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, 0.3)),
        ((0.3, -0.2, 0.1), (-0.4, 0.3, 0.5), (0.1, 0.1, 0.1)),
        (PAPER, (-0.3, 0.2, 0.1), (0.0, 0.0, 0.3)),
        ((0.05, 0.1, 0.0), (0.8, -0.4, 0.2), (0.2, -0.1, 0.0)),
    ],
    "bs": [
        (PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, 0.3)),
        ((0.05, 0.1, 0.0), (0.5, -0.2, 0.1), (0.1, -0.1, 0.05)),
        # starts on the projection boundary th3_hat = theta3_min = 0
        (PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, 0.0)),
        ((0.3, -0.2, 0.1), (-0.4, 0.3, 0.5), (0.1, 0.1, 0.1)),
    ],
    "ii_ext": [
        (PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, 0.0)),
        (PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, 0.3)),
        (PAPER, (-0.3, 0.2, 0.1), (0.0, 0.0, 0.3)),
        ((0.05, 0.1, 0.2), (0.6, -0.3, 0.1), (0.1, 0.0, 0.2)),
    ],
}
ROWS["ii_paper"] = ROWS["ii"]

#: Per-row voltage limits: 40-80 % of the peak |u| the rows command without a limit (with and
#: without the other two conditions), so the limit is reached in every row, alone and combined.
#: "ii_ext" gets 90 %: its theta3 estimator and its state x4 follow the commanded input, and a
#: deeper or longer saturation winds x4 up until the run stalls (at 80 % two of these rows end
#: with MAX_STEPS in the core and the reference slows to a crawl at the same point).
U_MAX = {
    "ii": (6.5, 4.2, 3.7, 8.0),
    "ii_paper": (5.5, 4.0, 3.7, 6.5),
    "bs": (1.1, 1.2, 1.6, 2.7),
    "ii_ext": (9.6, 9.3, 7.0, 13.5),
}
#: "ii_ext" runs here without its anti-windup: these tests check the clipping of the input the
#: plant receives and the reference's saturation events, which the anti-windup (x4 kept within
#: the limit, tests/test_anti_windup.py) never reaches. The core's and the reference's gains.
GAINS = {"ii_ext": (im.IIExtGains(anti_windup=False), rm.IIExtGains(anti_windup=False))}


def core_gains(controller: str) -> Any:
    return GAINS[controller][0] if controller in GAINS else None


def ref_gains(controller: str) -> Any:
    return GAINS[controller][1] if controller in GAINS else None


#: True plants (D, M, B, Km, H, N), up to 10 % off the paper's nominal plant.
PLANT_TRUE = np.array(
    [
        (1.1, 0.05, 1.0, 10.0, 0.5, 10.0),
        (0.95, 0.052, 1.1, 9.5, 0.55, 10.5),
        (1.0, 0.048, 0.9, 10.5, 0.45, 9.5),
        (1.05, 0.053, 1.05, 10.2, 0.52, 10.8),
    ]
)
#: Load torques (d0, d1, omega): constant, sinusoidal and both.
DISTURBANCE = np.array(
    [(0.5, 0.0, 0.0), (0.0, 1.0, 3.0), (-0.4, 0.6, 7.5), (0.2, -0.8, 1.3)],
)


def batch_inputs(controller: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows = ROWS[controller]
    return tuple(np.array([r[k] for r in rows], dtype=float) for k in range(3))  # type: ignore[return-value]


def batch_conditions(controller: str, condition: str) -> dict:
    """The batch_sim keywords of ``condition`` (per-row arrays)."""
    kw: dict[str, Any] = {}
    if condition in ("u_max", "all"):
        kw["u_max"] = np.array(U_MAX[controller])
    if condition in ("plant_true", "all"):
        kw["plant_true"] = PLANT_TRUE
    if condition in ("disturbance", "all"):
        kw["disturbance"] = DISTURBANCE
    return kw


def row_conditions(controller: str, condition: str, i: int) -> dict:
    """The reference's keywords of ``condition`` for row ``i``."""
    kw = batch_conditions(controller, condition)
    out: dict[str, Any] = {}
    if "u_max" in kw:
        out["u_max"] = float(kw["u_max"][i])
    if "plant_true" in kw:
        out["plant_true"] = rm.Plant(*(float(v) for v in kw["plant_true"][i]))
    if "disturbance" in kw:
        out["disturbance"] = tuple(float(v) for v in kw["disturbance"][i])
    return out


@functools.cache
def reference(controller: str, condition: str, i: int) -> rm.Reference:
    theta, x0, theta_hat0 = ROWS[controller][i]
    return rm.simulate(
        controller,
        theta,
        x0,
        theta_hat0,
        t_final=T_FINAL,
        t_eval=GRID,
        gains=ref_gains(controller),
        **row_conditions(controller, condition, i),
    )


@functools.cache
def core(controller: str, condition: str, rtol: float = CORE_RTOL) -> im.BatchResult:
    return im.batch_sim(
        *batch_inputs(controller),
        controller=controller,
        gains=core_gains(controller),
        t_final=T_FINAL,
        rtol=rtol,
        atol=rtol * (CORE_ATOL / CORE_RTOL),
        t_eval=GRID,
        **batch_conditions(controller, condition),
    )


def scaled_state_error(got: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per-component max over time of the running-peak-scaled error (module docstring)."""
    peak = np.maximum.accumulate(np.maximum(np.abs(ref), 1.0), axis=0)
    return np.max(np.abs(got - ref) / peak, axis=0)


def control_gradient(s: np.ndarray, controller: str) -> np.ndarray:
    """d u_cmd / d s at state ``s`` (the nominal plant and default gains), by central
    differences with steps 1e-6*max(1, |s_i|): their error is ~1e-12 relative, far below what
    the bounds built from it need."""
    if controller == "ii_ext":
        g = np.zeros(s.size)
        g[6] = 1.0  # u = x4
        return g
    grad = np.empty(s.size)
    for i in range(s.size):
        h = 1e-6 * max(1.0, abs(s[i]))
        sp, sm = s.copy(), s.copy()
        sp[i] += h
        sm[i] -= h
        grad[i] = (rm.control(sp, controller) - rm.control(sm, controller)) / (2.0 * h)
    return grad


CASES = [(c, cond) for c in CONTROLLERS for cond in CONDITIONS]
CASE_IDS = [f"{c}-{cond}" for c, cond in CASES]
SAT_CASES = [(c, cond) for c, cond in CASES if cond in ("u_max", "all")]
SAT_IDS = [f"{c}-{cond}" for c, cond in SAT_CASES]


# --------------------------------------------------------------------------------------------
# the independent reference under conditions (no core involved)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_reference_neutral_conditions_reproduce_nominal(controller: str) -> None:
    """The conditions' code path with neutral values is the nominal loop, bit for bit."""
    theta, x0, theta_hat0 = ROWS[controller][0]
    common = {"t_final": 1.0, "t_eval": GRID[GRID <= 1.0]}
    nominal = rm.simulate(controller, theta, x0, theta_hat0, **common)
    neutral = rm.simulate(
        controller,
        theta,
        x0,
        theta_hat0,
        u_max=math.inf,
        plant_true=rm.Plant(),
        disturbance=(0.0, 0.0, 5.0),
        **common,
    )
    assert neutral.n_segments == nominal.n_segments
    assert np.array_equal(neutral.states, nominal.states)
    assert np.array_equal(neutral.integrals, nominal.integrals)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_reference_rhs_by_hand(controller: str) -> None:
    """rhs_conditions at one state, against the plant equations written out here."""
    theta = (0.2, -0.1, 0.3)
    s = np.array([0.4, -0.3, 0.2, 0.05, 0.1, 0.2, 1.5][: rm.state_size(controller)])
    true = rm.Plant(D=1.3, M=0.07, B=0.8, Km=9.0, H=0.6, N=11.0)
    d0, d1, omega, t = 0.7, -0.4, 2.5, 0.9
    u_cmd = rm.control(s, controller)
    u_max = 0.5 * abs(u_cmd)
    cond = rm.Conditions(u_max=u_max, plant_true=true, disturbance=(d0, d1, omega))
    # "ii_ext" without anti-windup: the state's x4 beyond the limit is the commanded input
    # (with it, x4 never leaves the limit; tests/test_anti_windup.py)
    gains = rm.IIExtGains(anti_windup=False) if controller == "ii_ext" else None
    ds, got_cmd, got_rec = rm.rhs_conditions(t, s, theta, controller, gains=gains, cond=cond)
    u_rec = math.copysign(u_max, u_cmd)
    x1, x2, x3 = s[:3]
    tau_d = d0 + d1 * math.sin(omega * t)
    want = [
        x2 + theta[0] * x1**2 + 0.2 * math.sin(0.1 * x1),
        (x3 + tau_d) / true.D
        + theta[1] * x2**2
        - true.B / true.D * x2
        - true.N / true.D * math.sin(x1),
        (1.0 + theta[2] * x3**2) * u_rec / true.M - true.Km / true.M * x2 - true.H / true.M * x3,
    ]
    assert got_cmd == u_cmd and got_rec == u_rec
    np.testing.assert_allclose(ds[:3], want, rtol=1e-14, atol=1e-14)
    # the controller's part uses the nominal plant and the commanded input
    nominal = rm.rhs(s, theta, controller, gains=gains)
    np.testing.assert_array_equal(ds[3:], nominal[3:])


def test_reference_disturbance_small_time() -> None:
    """Over a short time the load torque shifts x2 by D0_true * (integral of tau_d).

    With delta = x2(disturbed) - x2(undisturbed), delta' = D0_true*tau_d(t) - B0_true*delta +
    (terms in the x3 shift, itself O(t^2)), so delta(t) = D0_true*(d0*t + d1*(1 -
    cos(omega*t))/omega) * (1 - B0_true*t/2 + O(t^2)): relative -4.5e-4 at t = 1e-3 (measured
    -3e-4 .. -4.6e-4). Allowed 5e-3, ten times that; a wrong scale (the nominal D instead of
    the true one: 10 %) or a dropped or mis-phased sinusoid (28 % of the shift at
    omega*t = 0.2) is far outside.
    """
    true = rm.Plant(D=1.1, M=0.05, B=1.0, Km=10.0, H=0.5, N=10.0)
    t = 1e-3
    args = ("ii", PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, 0.3))
    base = rm.simulate(*args, t_final=t, plant_true=true).state_end[1]
    for d0, d1, omega in ((0.3, 1.2, 200.0), (0.3, 0.0, 0.0), (0.0, 1.2, 200.0)):
        x2 = rm.simulate(*args, t_final=t, plant_true=true, disturbance=(d0, d1, omega))
        sine = d1 * (1.0 - math.cos(omega * t)) / omega if omega else 0.0
        want = (d0 * t + sine) / true.D
        assert x2.state_end[1] - base == pytest.approx(want, rel=5e-3), (d0, d1, omega)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_reference_saturated_run_converges(controller: str) -> None:
    """The saturated reference at rtol 1e-12 and at 1e-13 agree to ~1e-10: the events at the
    kinks keep the reference as accurate as on a smooth problem."""
    theta, x0, theta_hat0 = ROWS[controller][0]
    kw = {"t_final": 1.5, "t_eval": GRID[GRID <= 1.5], "u_max": U_MAX[controller][0]}
    kw["gains"] = ref_gains(controller)
    a = rm.simulate(controller, theta, x0, theta_hat0, **kw)
    b = rm.simulate(controller, theta, x0, theta_hat0, rtol=1e-13, atol=1e-15, **kw)
    assert a.status == b.status == "ok" and a.n_segments > 2
    assert np.max(np.abs(a.u(GRID[GRID <= 1.5]))) <= kw["u_max"]
    assert scaled_state_error(a.states, b.states).max() <= 1e-9


# --------------------------------------------------------------------------------------------
# the scenarios do what they are meant to
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("controller", "condition"), CASES, ids=CASE_IDS)
def test_reference_rows_regulate_and_saturate(controller: str, condition: str) -> None:
    fine = np.linspace(0.0, T_FINAL, 3001)
    for i in range(len(ROWS[controller])):
        ref = reference(controller, condition, i)
        assert ref.status == "ok", (i, ref.message)
        if condition in ("u_max", "all"):
            u_max = U_MAX[controller][i]
            u_cmd = np.abs(ref.u_cmd(fine))
            # the limit is reached (the commanded input exceeds it) and left again (some rows
            # start saturated), so the reference switched pieces at least once
            assert np.any(u_cmd > u_max * 1.01), i
            assert np.any(u_cmd < u_max * 0.99), i
            assert ref.n_segments >= 2, i


# --------------------------------------------------------------------------------------------
# the core against the reference
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("controller", "condition"), CASES, ids=CASE_IDS)
def test_states_match_reference(controller: str, condition: str) -> None:
    """States on the grid within STATE_TOL of the reference.

    plant_true and disturbance keep the right-hand side smooth (the disturbance is smooth in
    t): measured at rtol 1e-10 <= 3.1e-9, and the error falls about tenfold per tenfold rtol
    (84x to 560x from rtol 1e-9 to 1e-11 in all but one case, where it is 21x).

    u_max makes the right-hand side continuous with a kink in time: where the commanded u
    crosses +-u_max the time derivative of f jumps. The local error of a step straddling the
    kink is then O(|jump of f'| * h^2) in both embedded solutions, so the error estimate is of
    the size of the true error (on smooth steps the propagated 5th-order solution is far more
    accurate than the 4th-order estimate says). The step control rejects and shrinks h until
    the estimate is within the tolerance (the I&I rows reject ~20 steps instead of ~3), so each
    kink commits an error of the order of the tolerance itself, which the loop carries on. The
    error is still first order in rtol, with a larger constant: at rtol 1e-10 it is <= 9.0e-9
    for ii, ii_paper and bs alone, <= 1.8e-8 combined with the other conditions and <= 4.8e-8
    for ii_ext (whose x4 winds up while saturated, amplifying what a kink step commits). That
    is within the STATE_TOL of the smooth case, so no separate tolerance is needed;
    test_saturation_error_converges checks the trend that supports it.
    """
    res = core(controller, condition)
    for i in range(len(ROWS[controller])):
        ref = reference(controller, condition, i)
        assert im.Status(int(res.status[i])) == im.Status.OK, i
        err = scaled_state_error(res.states[i], ref.states)
        assert np.all(err <= STATE_TOL), (i, err)


@pytest.mark.parametrize(("controller", "condition"), SAT_CASES, ids=SAT_IDS)
def test_saturation_error_converges(controller: str, condition: str) -> None:
    """Across the kinks the core's error falls with rtol (no floor from a missed switch).

    Measured max over the rows, rtol 1e-9 -> 1e-11: falls by 23x to 204x (first order in rtol
    would be 100x; a floor, e.g. a switch stepped over without error control, ~1x), and is
    <= 4.3e-9 at 1e-11.
    """
    errs = []
    for rtol in (1e-9, 1e-11):
        res = core(controller, condition, rtol)
        errs.append(
            max(
                scaled_state_error(res.states[i], reference(controller, condition, i).states).max()
                for i in range(len(ROWS[controller]))
            )
        )
    assert errs[1] <= errs[0] / 10.0, errs
    assert errs[1] <= 1e-8, errs


@pytest.mark.parametrize(("controller", "condition"), CASES, ids=CASE_IDS)
def test_received_input_matches_reference(controller: str, condition: str) -> None:
    """u at the grid is what the plant received, sat(u_cmd), as in the reference.

    Two checks. (1) The core's u is sat of the nominal controller's law at the core's own
    states, to rounding: the same formula by two implementations, measured <= 2e-15; allowed
    1e-12*max(1, |u|). (2) Against the reference's sat(u): sat is 1-Lipschitz, so
    |u_core - u_ref| <= |grad u_cmd . (s_core - s_ref)| + (second order, ~|ds|^2, negligible
    at |ds| ~ 1e-8): bounded by 1.1 * sum_i |d u_cmd/d s_i| |ds_i| (10 % for the gradient's
    variation and its finite-difference error) plus the rounding allowance.
    """
    res = core(controller, condition)
    u_max = batch_conditions(controller, condition).get("u_max")
    for i in range(len(ROWS[controller])):
        ref = reference(controller, condition, i)
        lim = math.inf if u_max is None else float(u_max[i])
        got = res.u[i]
        assert np.all(np.abs(got) <= lim), i
        own = np.clip([rm.control(s, controller) for s in res.states[i]], -lim, lim)
        rounding = 1e-12 * np.maximum(1.0, np.abs(own))
        assert np.all(np.abs(got - own) <= rounding), (i, np.max(np.abs(got - own)))
        want = ref.u(GRID)
        ds = np.abs(res.states[i] - ref.states)
        grads = np.array([control_gradient(s, controller) for s in ref.states])
        bound = 1.1 * np.sum(np.abs(grads) * ds, axis=1) + rounding
        excess = np.abs(got - want) - bound
        assert np.all(excess <= 0.0), (i, np.max(excess))


@pytest.mark.parametrize(("controller", "condition"), CASES, ids=CASE_IDS)
def test_integrals_match_reference(controller: str, condition: str) -> None:
    """IAE, ISE and the received input's energy against the reference's integrals.

    They are quadratures over the core's steps, as accurate as the states (relative 1e-8 on the
    nominal scenarios of the reference tests). A kink step adds the O(h^2) error of a kinked
    integrand, within the step's tolerance like the states. Measured at rtol 1e-10: <= 4.6e-9
    relative with plant_true or disturbance alone, <= 2.2e-8 with u_max ("bs"); allowed
    STATE_TOL. With u_max the commanded input's energy differs from the received one's by
    more than 1e-3 relative (test_peak_and_energy_of_received_input), so the check tells the
    two apart.
    """
    res = core(controller, condition)
    for i in range(len(ROWS[controller])):
        iae, ise, energy = reference(controller, condition, i).integrals
        assert res.iae[i] == pytest.approx(iae, rel=STATE_TOL), i
        assert res.ise[i] == pytest.approx(ise, rel=STATE_TOL), i
        assert res.u_energy[i] == pytest.approx(energy, rel=STATE_TOL), i


@pytest.mark.parametrize(("controller", "condition"), SAT_CASES, ids=SAT_IDS)
def test_peak_and_energy_of_received_input(controller: str, condition: str) -> None:
    """u_peak is u_max exactly in every saturated row, and u_energy is not the commanded one's.

    u_peak is |u| at the accepted step ends. Each row is saturated for a span of at least 3 mean
    steps (measured 5 to 480), and steps near the kinks are shorter than the mean (the step
    control shrinks them there), so some step end lies inside the span.
    """
    res = core(controller, condition)
    fine = np.linspace(0.0, T_FINAL, 3001)
    for i in range(len(ROWS[controller])):
        ref = reference(controller, condition, i)
        lim = U_MAX[controller][i]
        saturated = np.mean(np.abs(ref.u_cmd(fine)) > lim) * T_FINAL
        assert saturated >= 3.0 * T_FINAL / res.n_steps[i], i
        assert res.u_peak[i] == lim, i
        energy = ref.integrals[2]
        sq = ref.u_cmd(fine) ** 2
        commanded = float(np.sum(0.5 * (sq[1:] + sq[:-1]) * np.diff(fine)))  # trapezoid rule
        assert abs(commanded - energy) > 1e-3 * energy, i
        assert abs(res.u_energy[i] - energy) < 1e-6 * abs(commanded - energy), i


# --------------------------------------------------------------------------------------------
# neutral values change nothing, bit for bit
# --------------------------------------------------------------------------------------------

#: Nine rows: a full chunk of eight lanes (two of four) and a remainder. Row 2 starts where the
#: I&I laws escape (scenario B), so a failing row is in the comparison too.
N_ROWS = 9
NOMINAL = im.PlantParams(D=1.2, M=0.06, B=0.9, Km=11.0, H=0.45, N=9.0)


def neutral_batch() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    theta = np.tile(PAPER, (N_ROWS, 1))
    x0 = np.linspace([0.5, 0.0, 0.0], [-0.5, 0.3, -0.2], N_ROWS)
    theta_hat0 = np.tile([0.0, 0.0, 0.3], (N_ROWS, 1))
    theta_hat0[2] = 0.0
    return theta, x0, theta_hat0


NEUTRAL = {
    "u_max-inf": {"u_max": math.inf},
    "u_max-inf-rows": {"u_max": np.full(N_ROWS, np.inf)},
    "plant_true-params": {"plant_true": NOMINAL},
    "plant_true-rows": {"plant_true": np.tile(NOMINAL.as_tuple(), (N_ROWS, 1))},
    "disturbance-zero": {"disturbance": (0.0, 0.0, 0.0)},
    "disturbance-omega": {"disturbance": (0.0, 0.0, 5.0)},
    "disturbance-rows": {
        "disturbance": np.column_stack([np.zeros((N_ROWS, 2)), np.linspace(0.0, 9.0, N_ROWS)])
    },
    "all": {
        "u_max": np.full(N_ROWS, np.inf),
        "plant_true": np.tile(NOMINAL.as_tuple(), (N_ROWS, 1)),
        "disturbance": (0.0, 0.0, 5.0),
    },
}


def run_opts(controller: str, method: str) -> dict:
    return {
        "controller": controller,
        "method": method,
        "t_final": 4.0,
        "t_eval": np.linspace(0.0, 4.0, 81),
        "plant": NOMINAL,
    }


def bits(a: np.ndarray) -> np.ndarray:
    """The bit patterns of a float array (NaN payloads and signed zeros included)."""
    a = np.ascontiguousarray(a)
    return a.view(np.uint64) if a.dtype == np.float64 else a


def assert_same_bits(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for name in a:
        va, vb = a[name], b[name]
        if va is None or vb is None:
            assert va is None and vb is None, name
            continue
        va, vb = np.asarray(va), np.asarray(vb)
        assert va.dtype == vb.dtype and va.shape == vb.shape, name
        assert np.array_equal(bits(va), bits(vb)), name


def fields_of(res: im.BatchResult, rows: Any = slice(None)) -> dict:
    """Every output field of ``res`` (per-row ones restricted to ``rows``)."""
    out = {}
    for f in dataclasses.fields(res):
        v = getattr(res, f.name)
        out[f.name] = v if (v is None or f.name == "t") else v[rows]
    return out


@functools.cache
def neutral_baseline(controller: str, method: str) -> im.BatchResult:
    return im.batch_sim(*neutral_batch(), **run_opts(controller, method))


@pytest.mark.parametrize("variant", list(NEUTRAL))
@pytest.mark.parametrize("method", im.METHODS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_neutral_values_are_bit_identical(controller: str, method: str, variant: str) -> None:
    base = neutral_baseline(controller, method)
    res = im.batch_sim(*neutral_batch(), **run_opts(controller, method), **NEUTRAL[variant])
    assert_same_bits(fields_of(res), fields_of(base))


# --------------------------------------------------------------------------------------------
# rows are independent
# --------------------------------------------------------------------------------------------


def mixed_conditions(controller: str) -> list[dict]:
    """Six rows' conditions, in the scalar forms: stressed rows and neutral ones."""
    lim = U_MAX[controller][0]
    heavy = im.PlantParams(D=1.1, M=0.055, B=1.1, Km=9.5, H=0.55, N=10.5)
    nominal = {"u_max": math.inf, "plant_true": im.PlantParams(), "disturbance": (0.0, 0.0, 0.0)}
    return [
        {"u_max": 0.7 * lim, "plant_true": heavy, "disturbance": (0.3, 0.5, 2.0)},
        nominal,
        {**nominal, "u_max": 0.5 * lim},
        nominal,
        {**nominal, "plant_true": heavy},
        {**nominal, "disturbance": (-0.2, 0.8, 6.0)},
    ]


def mixed_inputs(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    theta = np.tile(PAPER, (n, 1))
    x0 = np.linspace([0.5, 0.0, 0.0], [-0.4, 0.2, 0.1], n)
    theta_hat0 = np.tile([0.0, 0.0, 0.3], (n, 1))
    return theta, x0, theta_hat0


def as_rows(conds: list[dict]) -> dict:
    """The per-row array forms of a list of scalar conditions."""
    return {
        "u_max": np.array([c["u_max"] for c in conds]),
        "plant_true": np.array([c["plant_true"].as_tuple() for c in conds]),
        "disturbance": np.array([c["disturbance"] for c in conds]),
    }


@pytest.mark.parametrize("method", im.METHODS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_row_in_mixed_batch_equals_row_alone(controller: str, method: str) -> None:
    conds = mixed_conditions(controller)
    theta, x0, theta_hat0 = mixed_inputs(len(conds))
    opts = run_opts(controller, method) | {"plant": im.PlantParams()}
    batch = im.batch_sim(theta, x0, theta_hat0, **opts, **as_rows(conds))
    assert np.any(batch.status == im.Status.OK)
    for i, cond in enumerate(conds):
        alone = im.batch_sim(theta[i], x0[i], theta_hat0[i], **opts, **cond)
        assert_same_bits(fields_of(batch, slice(i, i + 1)), fields_of(alone))


def test_mixed_batch_conditions_take_effect() -> None:
    """The stressed rows of the mixed batch do differ from the same rows without conditions
    (so the independence test compares rows that the options reach)."""
    conds = mixed_conditions("ii")
    theta, x0, theta_hat0 = mixed_inputs(len(conds))
    opts = run_opts("ii", "dopri5") | {"plant": im.PlantParams()}
    stressed = im.batch_sim(theta, x0, theta_hat0, **opts, **as_rows(conds))
    plain = im.batch_sim(theta, x0, theta_hat0, **opts)
    differs = [not np.array_equal(stressed.states[i], plain.states[i]) for i in range(len(conds))]
    assert differs == [True, False, True, False, True, True]


# --------------------------------------------------------------------------------------------
# the received input never exceeds the limit
# --------------------------------------------------------------------------------------------

limit_st = st.one_of(st.floats(0.01, 30.0), st.just(math.inf))
start_st = st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))


@settings(max_examples=40)
@given(
    controller=st.sampled_from(CONTROLLERS),
    method=st.sampled_from(im.METHODS),
    limits=st.lists(limit_st, min_size=4, max_size=4),
    starts=st.lists(start_st, min_size=4, max_size=4),
    theta3_hat=st.floats(0.0, 0.5),
    d0=st.floats(-2.0, 2.0),
)
def test_received_input_within_limit(controller, method, limits, starts, theta3_hat, d0) -> None:
    """|u| <= u_max at every output time and u_peak <= u_max, failing rows included.

    Before t_reached every sample is finite; at t_reached a sample is NaN when the state there
    is the failing one (DIVERGED, SINGULAR_INPUT, also at t = 0 for a start whose input gain
    already vanishes), and after it every sample is NaN. No sample may exceed the limit.
    """
    u_max = np.array(limits)
    t_eval = np.linspace(0.0, 2.0, 101)
    res = im.batch_sim(
        PAPER,
        np.array(starts),
        [0.0, 0.0, theta3_hat],
        controller=controller,
        method=method,
        t_final=2.0,
        t_eval=t_eval,
        u_max=u_max,
        disturbance=(d0, 0.5, 3.0),
        max_steps=20_000,
    )
    for i in range(len(limits)):
        u = res.u[i]
        before = t_eval < res.t_reached[i]
        assert np.all(np.isfinite(u[before])), i
        assert not np.any(np.abs(u) > u_max[i]), i
        assert np.all(np.isnan(u[t_eval > res.t_reached[i]])), i
        assert res.u_peak[i] <= u_max[i], i


# --------------------------------------------------------------------------------------------
# a failing row changes no other row
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", im.METHODS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_failing_row_under_conditions_is_isolated(controller: str, method: str) -> None:
    """Row 2's load torque (300 N m) throws the arm out: it fails; the rest are unchanged."""
    conds = mixed_conditions(controller)
    bad = 2
    conds[bad] = {**conds[bad], "disturbance": (300.0, 0.0, 0.0)}
    theta, x0, theta_hat0 = mixed_inputs(len(conds))
    opts = run_opts(controller, method) | {"plant": im.PlantParams(), "max_steps": 200_000}
    full = im.batch_sim(theta, x0, theta_hat0, **opts, **as_rows(conds))
    assert full.status[bad] != im.Status.OK
    keep = [i for i in range(len(conds)) if i != bad]
    rest = im.batch_sim(
        theta[keep], x0[keep], theta_hat0[keep], **opts, **as_rows([conds[i] for i in keep])
    )
    assert_same_bits(fields_of(full, keep), fields_of(rest))


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------


def _rows(value: Any, n: int = 5) -> np.ndarray:
    return np.tile(np.asarray(value, dtype=float), (n, 1)) if np.ndim(value) else np.full(n, value)


def _with(base: np.ndarray, index: tuple, value: float) -> np.ndarray:
    out = base.copy()
    out[index] = value
    return out


_LIMITS = _rows(2.0)
_PLANTS = _rows(im.PlantParams().as_tuple())
_LOADS = _rows((0.1, 0.2, 3.0))

#: (argument, value, row named in the message or None)
BAD = [
    ("u_max", 0.0, None),
    ("u_max", -1.0, None),
    ("u_max", math.nan, None),
    ("u_max", -math.inf, None),
    ("u_max", _with(_LIMITS, (3,), 0.0), 3),
    ("u_max", _with(_LIMITS, (1,), math.nan), 1),
    ("u_max", _with(_LIMITS, (4,), -2.0), 4),
    ("u_max", np.ones(4), None),
    ("u_max", np.ones((5, 1)), None),
    ("plant_true", _with(_PLANTS, (2, 0), 0.0), 2),
    ("plant_true", _with(_PLANTS, (0, 0), -1.0), 0),
    ("plant_true", _with(_PLANTS, (3, 1), 0.0), 3),
    ("plant_true", _with(_PLANTS, (1, 1), -0.05), 1),
    ("plant_true", _with(_PLANTS, (4, 2), math.nan), 4),
    ("plant_true", _with(_PLANTS, (2, 5), math.inf), 2),
    ("plant_true", _with(_PLANTS, (2, 3), -math.inf), 2),
    ("plant_true", _PLANTS[:4], None),
    ("plant_true", _PLANTS[:, :5], None),
    ("plant_true", _PLANTS[0], None),
    ("disturbance", [0.0, math.nan, 1.0], None),
    ("disturbance", [math.inf, 0.0, 1.0], None),
    ("disturbance", _with(_LOADS, (4, 1), math.nan), 4),
    ("disturbance", _with(_LOADS, (0, 2), math.inf), 0),
    ("disturbance", [0.0, 0.0], None),
    ("disturbance", _LOADS[:4], None),
    ("disturbance", _LOADS[:, :2], None),
]


@pytest.mark.parametrize(
    ("name", "value", "row"), BAD, ids=[f"{b[0]}-{k}" for k, b in enumerate(BAD)]
)
def test_bad_condition_is_refused(name: str, value: Any, row: int | None) -> None:
    theta, x0, theta_hat0 = mixed_inputs(5)
    with pytest.raises(ValueError) as exc:
        im.batch_sim(theta, x0, theta_hat0, t_final=1.0, **{name: value})
    msg = str(exc.value)
    assert msg.startswith(name), msg
    if row is not None:
        assert f"row {row}" in msg, msg


def test_rk4_default_budget_refuses_tiny_step() -> None:
    """t_final/dt = 2e13 steps is beyond the default RK4 budget: refused before any work."""
    theta, x0, theta_hat0 = mixed_inputs(5)
    with pytest.raises(ValueError) as exc:
        im.batch_sim(theta, x0, theta_hat0, method="rk4", dt=1e-12)
    msg = str(exc.value)
    assert msg.startswith("dt") and "max_steps" in msg, msg


def test_rk4_explicit_budget_ends_rows_with_max_steps() -> None:
    theta, x0, theta_hat0 = mixed_inputs(5)
    res = im.batch_sim(theta, x0, theta_hat0, method="rk4", dt=1e-12, max_steps=1000)
    assert np.all(res.status == im.Status.MAX_STEPS)
    assert np.all(res.n_steps == 1000)
    assert np.all(res.t_reached == pytest.approx(1000 * 1e-12, rel=1e-9))
