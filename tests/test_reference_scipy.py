"""The compiled core against an independent SciPy reference (DOP853 at rtol 1e-12).

The reference (``reference_models``) is written from the model specification alone and never
calls the core. Each scenario is run once by both and compared: states on a 0.01 s grid, the
failure status and time, the metrics of the specification (section 6), and RK4's accuracy.

State norm: component i at time t is compared as

    |core_i(t) - ref_i(t)| / max(1, max_{t' <= t} |ref_i(t')|)  <=  1e-7,

i.e. absolutely while a component has stayed within [-1, 1] and relative to its running peak
once it has been larger. The integrators control the error relative to the size of each
component when the error is committed (atol + rtol*|y|), and an error committed while a
component was large is carried on in absolute terms after it has decayed, so the running peak
is the honest scale. States stay below ~10 in the main scenarios (x3 reaches ~40 in the
chattering one).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
import reference_models as rm

im = pytest.importorskip("ii_manip")

STATE_TOL = 1e-7
#: Integration tolerances of the core runs under test.
CORE_RTOL, CORE_ATOL = 1e-10, 1e-12
#: A failure must be reported within this time of the reference's.
FAIL_DT = 0.01


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run; ``expect`` is the outcome the reference must show."""

    name: str
    controller: str
    theta: tuple
    x0: tuple
    theta_hat0: tuple
    t_final: float = 20.0
    plant: Any = None  # PlantParams fields, as a dict
    gains: Any = None  # IIGains / BSGains fields, as a dict
    expect: str = "ok"  # "ok", "diverged" or "singular"
    rk4_ok: bool = True  # whether RK4 at dt = 1e-3 can follow this run

    def __post_init__(self) -> None:
        # stored as item tuples so that scenarios are hashable (they key the result caches)
        for name in ("plant", "gains"):
            value = getattr(self, name)
            if isinstance(value, dict):
                object.__setattr__(self, name, tuple(sorted(value.items())))

    @property
    def id(self) -> str:
        return f"{self.controller}-{self.name}"

    def plant_params(self) -> Any:
        return im.PlantParams(**dict(self.plant)) if self.plant else im.PlantParams()

    def gain_params(self) -> Any:
        if self.gains is None:
            return None
        cls = im.controllers.REGISTRY[self.controller].gains
        return cls(**dict(self.gains))

    @property
    def grid(self) -> np.ndarray:
        return np.linspace(0.0, self.t_final, int(round(self.t_final / 0.01)) + 1)


PAPER = (0.1, 0.2, 0.3)
VARIED_PLANT = {"D": 2.0, "M": 0.1, "B": 0.5, "Km": 5.0, "H": 1.0, "N": 5.0}


def _ii_scenarios(controller: str) -> list:
    return [
        # the specification's reference scenarios A and B (section 5)
        Scenario("A", controller, PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, 0.3)),
        Scenario("B", controller, PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, 0.0), expect="diverged"),
        Scenario(
            "C-gains",
            controller,
            (0.3, -0.2, 0.1),
            (-0.4, 0.3, 0.5),
            (0.1, 0.1, 0.1),
            gains={"delta": 2.0, "k1": 0.5, "k2": 2.0},
        ),
        Scenario(
            "D-plant",
            controller,
            (0.05, 0.1, 0.0),
            (1.0, -0.5, 0.2),
            (0.2, -0.1, 0.0),
            plant=VARIED_PLANT,
        ),
        Scenario(
            "E-gains",
            controller,
            (-0.2, 0.3, 0.5),
            (0.2, 0.4, -0.3),
            (0.1, 0.0, 0.5),
            t_final=15.0,
            gains={"delta": 0.5, "k1": 2.0, "k2": 0.5},
        ),
        # th3_hat < 0: x3 is driven into the zero of 1 + th3_hat*x3^2 in finite time
        Scenario(
            "F-singular", controller, PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, -0.05), expect="singular"
        ),
    ]


BS_SCENARIOS = [
    Scenario("A", "bs", PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, 0.3)),
    # starts on the projection boundary th3_hat = theta3_min = 0
    Scenario("B", "bs", PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, 0.0)),
    Scenario(
        "C-gains",
        "bs",
        (0.3, -0.2, 0.1),
        (-0.4, 0.3, 0.5),
        (0.1, 0.1, 0.1),
        gains={"c": (2.0, 1.0, 3.0), "gamma": (0.5, 2.0, 1.0), "theta3_min": 0.0},
        rk4_ok=False,
    ),
    Scenario(
        "D-plant", "bs", (0.05, 0.1, 0.0), (0.5, -0.2, 0.1), (0.1, -0.1, 0.05), plant=VARIED_PLANT
    ),
    Scenario(
        "E-projection",
        "bs",
        PAPER,
        (0.5, 0.0, 0.0),
        (0.0, 0.0, 0.1),
        gains={"c": (1.0, 1.0, 1.0), "gamma": (1.0, 1.0, 5.0), "theta3_min": 0.1},
    ),
    Scenario(
        "G-fast",
        "bs",
        PAPER,
        (0.5, 1.0, -2.0),
        (0.0, 0.0, 0.0),
        t_final=10.0,
        gains={"c": (3.0, 3.0, 3.0), "gamma": (1.0, 1.0, 1.0), "theta3_min": 0.0},
        rk4_ok=False,
    ),
    Scenario(
        "H-plant-gains",
        "bs",
        (0.4, -0.3, 0.8),
        (-1.0, 0.5, 0.0),
        (0.0, 0.0, 0.0),
        plant={"D": 0.8, "M": 0.1, "B": 1.5, "Km": 8.0, "H": 0.8, "N": 12.0},
        gains={"c": (1.5, 0.8, 2.0), "gamma": (2.0, 0.5, 3.0), "theta3_min": 0.0},
        rk4_ok=False,
    ),
    # a negative projection bound lets th3_hat go negative and the input gain vanish
    Scenario(
        "S-singular",
        "bs",
        PAPER,
        (0.3, 0.0, 0.0),
        (0.0, 0.0, -0.1),
        gains={"c": (1.0, 1.0, 1.0), "gamma": (1.0, 1.0, 1.0), "theta3_min": -0.2},
        expect="singular",
    ),
]

#: The theta3-adaptive I&I law: x4(0) = u(0) is chosen by the controller (e4(0) = 0), by the
#: core and the reference each on its own.
EXT_SCENARIOS = [
    Scenario("A", "ii_ext", PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, 0.3)),
    # where "ii" and "ii_paper" escape
    Scenario("B", "ii_ext", PAPER, (0.5, 0.0, 0.0), (0.0, 0.0, 0.0)),
    Scenario(
        "C-gains",
        "ii_ext",
        (0.3, 0.1, 0.25),
        (-0.8, 0.2, 0.0),
        (0.0, 0.0, 0.0),
        gains={"delta": 2.0, "k1": 0.5, "k2": 2.0, "gamma3": 0.05, "kappa": 0.003, "c4": 3.0},
    ),
    Scenario(
        "D-plant",
        "ii_ext",
        (0.05, 0.1, 0.2),
        (1.0, -0.5, 0.2),
        (0.2, -0.1, 0.1),
        plant=VARIED_PLANT,
    ),
    Scenario("E-negative", "ii_ext", (0.2, 0.3, 0.1), (-0.5, 0.5, 0.0), (0.1, 0.0, 0.4), 15.0),
]

SCENARIOS = _ii_scenarios("ii") + _ii_scenarios("ii_paper") + BS_SCENARIOS + EXT_SCENARIOS
OK_SCENARIOS = [s for s in SCENARIOS if s.expect == "ok"]
FAILING = [s for s in SCENARIOS if s.expect != "ok"]


def _ids(scenarios: list) -> list:
    return [s.id for s in scenarios]


@functools.cache
def reference(sc: Scenario, rtol: float = 1e-12, atol: float = 1e-14) -> rm.Reference:
    return rm.simulate(
        sc.controller,
        sc.theta,
        sc.x0,
        sc.theta_hat0,
        t_final=sc.t_final,
        t_eval=sc.grid,
        plant=sc.plant_params(),
        gains=sc.gain_params(),
        rtol=rtol,
        atol=atol,
    )


@functools.cache
def reference_metrics(sc: Scenario) -> dict:
    return rm.reference_metrics(reference(sc), n_samples=20_001)


@functools.cache
def core(sc: Scenario, method: str = "dopri5", dt: float = 1e-3) -> Any:
    return im.batch_sim(
        np.asarray(sc.theta),
        np.asarray(sc.x0),
        np.asarray(sc.theta_hat0),
        controller=sc.controller,
        t_final=sc.t_final,
        method=method,
        rtol=CORE_RTOL,
        atol=CORE_ATOL,
        dt=dt,
        t_eval=sc.grid,
        plant=sc.plant_params(),
        gains=sc.gain_params(),
    )


def scaled_state_error(got: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per-component max over time of the running-peak-scaled error (module docstring)."""
    peak = np.maximum.accumulate(np.maximum(np.abs(ref), 1.0), axis=0)
    return np.max(np.abs(got - ref) / peak, axis=0)


def failure_kind(ref: rm.Reference) -> str:
    """The reference's outcome, with a finite-time singularity recognised as "singular".

    The input gain g = 1 + th3_hat*x3^2 reaches zero like sqrt(t* - t) with a large constant,
    so g <= 1e-8 is only reached within ~1e-16 s of t* or less, below the time resolution there:
    DOP853 then stops with a step-size underflow while g is already tiny.
    """
    if ref.status == "solver_failure" and rm.input_gain(ref.state_end) < 1e-4:
        return "singular"
    return ref.status


# --------------------------------------------------------------------------------------------
# the scenarios do what they are meant to
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sc", SCENARIOS, ids=_ids(SCENARIOS))
def test_reference_outcome_is_the_intended_one(sc: Scenario) -> None:
    ref = reference(sc)
    assert failure_kind(ref) == sc.expect, ref.message
    if sc.name == "B" and sc.controller in ("ii", "ii_paper"):
        assert ref.t_end < 1.0  # "diverges in under a second" (specification, section 2)


# --------------------------------------------------------------------------------------------
# states on the grid
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sc", SCENARIOS, ids=_ids(SCENARIOS))
def test_states_match_reference(sc: Scenario) -> None:
    ref, res = reference(sc), core(sc)
    got, want = res.states[0], ref.states
    if sc.expect == "ok":
        keep = np.ones(sc.grid.size, bool)
    else:
        # near a blow-up the problem is ill-conditioned (any error is amplified without
        # bound); compare up to 0.02 s before the reference stops
        keep = sc.grid <= ref.t_end - 0.02
        assert keep.sum() >= 20
    assert np.all(np.isfinite(got[keep]))
    err = scaled_state_error(got[keep], want[keep])
    assert np.all(err <= STATE_TOL), f"scaled state errors {err}"


# --------------------------------------------------------------------------------------------
# failures
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sc", FAILING, ids=_ids(FAILING))
def test_failure_status_and_time(sc: Scenario) -> None:
    ref, res = reference(sc), core(sc)
    status = im.Status(int(res.status[0]))
    if sc.expect == "diverged":
        assert status == im.Status.DIVERGED
        assert np.max(np.abs(res.state_final[0])) > 1e4
    else:
        # SINGULAR_INPUT, or a step-size underflow at the singularity (see
        # failure_kind: g <= 1e-8 may lie below the time resolution)
        assert status in (im.Status.SINGULAR_INPUT, im.Status.STEP_TOO_SMALL)
        assert rm.input_gain(res.state_final[0]) < 1e-4
    assert abs(float(res.t_reached[0]) - ref.t_end) <= FAIL_DT
    after = sc.grid > res.t_reached[0]
    assert after.any()
    assert np.all(np.isnan(res.states[0][after])) and np.all(np.isnan(res.u[0][after]))
    assert np.all(np.isfinite(res.states[0][~after]))


@pytest.mark.parametrize("sc", FAILING, ids=_ids(FAILING))
def test_failed_row_integrals_cover_until_failure(sc: Scenario) -> None:
    """The integrals of a failed row cover [0, t_reached]."""
    ref, res = reference(sc), core(sc)
    t_c = float(res.t_reached[0])
    assert t_c >= ref.t_end - FAIL_DT
    # the core's last step may end a few 1e-11 s past the reference's stop: extend by the
    # integrands there (first order; |x1| and x1^2 are bounded, so exact to ~1e-20)
    dt_past = max(t_c - ref.t_end, 0.0)
    x1 = float(ref.state_end[0])
    iae, ise, u_energy = ref.integral(min(t_c, ref.t_end))
    assert res.ise[0] == pytest.approx(ise + dt_past * x1 * x1, rel=1e-8)
    assert res.iae[0] == pytest.approx(iae + dt_past * abs(x1), rel=1e-8)
    if sc.expect == "diverged":
        # u^2 is ~2e7 at the blow-up, so where exactly the row stopped (the core's step end
        # vs the located event, |dt| ~ 1e-10 s) moves u_energy by up to u^2*|dt|
        u_end = float(ref.u(ref.t_end))
        spread = 2.0 * u_end**2 * abs(t_c - ref.t_end)
        assert abs(res.u_energy[0] - u_energy) <= spread + 1e-8 * u_energy
    # (at a singular input gain u^2 ~ 1/(t* - t) is not integrable up to t*, so u_energy
    # depends on where the run stopped and is not compared)
    est = rm.estimation_error(res.state_final[0], sc.theta, sc.controller, sc.gain_params())
    assert res.est_error[0] == pytest.approx(est, rel=1e-12)


DIVERGED = [s for s in FAILING if s.expect == "diverged"]


@pytest.mark.parametrize("sc", DIVERGED, ids=_ids(DIVERGED))
def test_failed_row_u_peak_covers_until_failure(sc: Scenario) -> None:
    """u_peak includes the failing step's end, where |u| is largest during a blow-up."""
    res = core(sc)
    u_end = im.control(
        res.state_final[0],
        controller=sc.controller,
        plant=sc.plant_params(),
        gains=sc.gain_params(),
    )
    assert res.u_peak[0] >= abs(u_end) * (1.0 - 1e-12)


# --------------------------------------------------------------------------------------------
# metrics of successful runs
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sc", OK_SCENARIOS, ids=_ids(OK_SCENARIOS))
def test_metrics_match_reference(sc: Scenario) -> None:
    res, m = core(sc), reference_metrics(sc)
    assert im.Status(int(res.status[0])) == im.Status.OK

    # ISE and u energy are smooth quadratures in the core's integrated state, taken with the
    # same 5th-order steps as the states (global error ~1e-9 relative): 1e-8 is ten times
    # that; observed <= 6e-10. IAE is |signed quadrature| per step, with steps where x1
    # changes sign integrated piecewise between the roots of the step's interpolant (the
    # reference restarts at every zero of x1); observed <= 4e-10
    assert res.ise[0] == pytest.approx(m["ise"], rel=1e-8)
    assert res.u_energy[0] == pytest.approx(m["u_energy"], rel=1e-8)
    assert res.iae[0] == pytest.approx(m["iae"], rel=1e-8)

    # est_error is a norm of the final state: as accurate as the states
    assert res.est_error[0] == pytest.approx(m["est_error"], rel=STATE_TOL, abs=STATE_TOL)

    # overshoot: the core takes extrema of each step's cubic Hermite interpolant of x1, whose
    # error is ~h^4 |x1''''| / 384 (~1e-9 of |x1(0)| at these step sizes); observed <= 4e-10
    assert res.overshoot[0] == pytest.approx(m["overshoot"], abs=1e-7)

    # settling time: the last band crossing on the same interpolant; its value error over the
    # slope of x1 at the crossing is well below 1e-6 s; observed <= 2e-8 s
    if math.isnan(m["settling_time"]):
        assert math.isnan(res.settling_time[0])
    else:
        assert res.settling_time[0] == pytest.approx(m["settling_time"], abs=1e-6)


def _run_to(sc: Scenario, t_final: float) -> Any:
    """The same scenario as :func:`core`, stopped at ``t_final`` (no output grid)."""
    return im.batch_sim(
        np.asarray(sc.theta),
        np.asarray(sc.x0),
        np.asarray(sc.theta_hat0),
        controller=sc.controller,
        t_final=t_final,
        rtol=CORE_RTOL,
        atol=CORE_ATOL,
        plant=sc.plant_params(),
        gains=sc.gain_params(),
    )


@pytest.mark.parametrize("sc", OK_SCENARIOS, ids=_ids(OK_SCENARIOS))
def test_u_peak_matches_reference(sc: Scenario) -> None:
    """u_peak is max |u| over the accepted step ends (observed), so a lower bound on the peak.

    Its shortfall is at most |u''(t*)| d^2 / 2, d <= h/2 the distance from the peak time t* to
    the nearest step end. The core's step h near t* is measured by counting its steps over
    [t* - 0.02, t* + 0.02] (the step sequence does not depend on t_final before the last
    step), and allowed to be up to twice that average. Stopping a run exactly at t* samples the
    peak itself, which must then agree to the accuracy of the states.
    """
    ref, res, m = reference(sc), core(sc), reference_metrics(sc)
    peak, t_star = m["u_peak"], m["t_u_peak"]
    got = float(res.u_peak[0])
    assert got <= peak * (1.0 + 1e-9)
    d = 1e-4
    if t_star < 0.03 or t_star > sc.t_final - 0.03:
        # at an end of the interval the peak is a sample itself (u at t = 0 is recorded)
        assert got == pytest.approx(peak, rel=1e-8)
        return
    assert _run_to(sc, t_star).u_peak[0] == pytest.approx(peak, rel=1e-8)
    u_abs = np.abs(ref.u(np.array([t_star - d, t_star, t_star + d])))
    curvature = abs(u_abs[0] - 2.0 * u_abs[1] + u_abs[2]) / d**2
    n_lo = int(_run_to(sc, t_star - 0.02).n_steps[0])
    n_hi = int(_run_to(sc, t_star + 0.02).n_steps[0])
    h_avg = 0.04 / max(n_hi - n_lo, 1)
    allowed = 0.5 * curvature * h_avg**2 + 1e-9 * peak
    assert peak - got <= allowed, f"u_peak {got} vs {peak}: short by {peak - got} > {allowed}"


# --------------------------------------------------------------------------------------------
# RK4
# --------------------------------------------------------------------------------------------

#: Smooth scenarios: no projection switch, and RK4's error well above the reference's.
SMOOTH = [s for s in OK_SCENARIOS if s.id in ("ii-A", "ii-C-gains", "bs-A")]


@pytest.mark.parametrize("sc", SMOOTH, ids=_ids(SMOOTH))
def test_rk4_fourth_order(sc: Scenario) -> None:
    # a tighter reference: RK4's error at dt = 5e-4 is down to ~1e-12 for the I&I loops
    ref = reference(sc, rtol=1e-13, atol=1e-15)
    e1 = scaled_state_error(core(sc, "rk4", 1e-3).states[0], ref.states).max()
    e2 = scaled_state_error(core(sc, "rk4", 5e-4).states[0], ref.states).max()
    # global error C*dt^4 with C from these loops: ~3e-11 (I&I), ~6e-8 (bs) at dt = 1e-3
    assert e1 <= 1e-7
    # halving dt divides a fourth-order error by 16 (observed 15.6 to 16.0)
    assert 14.0 <= e1 / e2 <= 18.0, (e1, e2)


RK4_OK = [s for s in OK_SCENARIOS if s.rk4_ok]
RK4_STIFF = [s for s in OK_SCENARIOS if not s.rk4_ok]


@pytest.mark.parametrize("sc", RK4_OK, ids=_ids(RK4_OK))
def test_rk4_accuracy(sc: Scenario) -> None:
    """dt = 1e-3 on the other successful scenarios, projection switches included."""
    res = core(sc, "rk4", 1e-3)
    assert im.Status(int(res.status[0])) == im.Status.OK
    err = scaled_state_error(res.states[0], reference(sc).states).max()
    assert err <= 1e-6, err


@pytest.mark.parametrize("sc", RK4_STIFF, ids=_ids(RK4_STIFF))
def test_rk4_fails_loudly_on_stiff_adaptation(sc: Scenario) -> None:
    """In these runs th3_hat' = gamma3*M0*x3^2*u*z3 reaches ~1e4/s in the first 0.3 s.

    A fixed step of 1e-3 s then throws an RK4 stage far past the projection bound, where
    1 + th3_hat*x3^2 <= 0. The run must stop with a failure status rather than return garbage.
    """
    res = core(sc, "rk4", 1e-3)
    assert im.Status(int(res.status[0])) != im.Status.OK
    t_c = float(res.t_reached[0])
    assert t_c < 1.0
    before = sc.grid <= t_c
    assert np.all(np.isfinite(res.states[0][before]))


# --------------------------------------------------------------------------------------------
# a chattering projection (discontinuous right-hand side)
# --------------------------------------------------------------------------------------------

CHATTER = Scenario(
    "chatter", "bs", (0.05, 0.1, 0.0), (1.0, -0.5, 0.2), (0.2, -0.1, 0.0), 0.3, VARIED_PLANT
)


def test_bs_projection_chattering_converges() -> None:
    """th3_hat hits theta3_min while x3 ~ -38: the projection then switches ~1000 times in
    0.05 s (clamped for ~3e-5 s, free for ~5e-7 s), each switch a jump of th3_hat' by up to
    ~1e6/s. The reference locates every switch; the core steps across them under error
    control, so its error is first order in rtol (~1e-6 at rtol = 1e-10, above the 1e-7 of the
    smooth scenarios) but must still converge to the reference.

    Below rtol = 1e-10 the outcome depends on the last bits of the law: at rtol = 1e-11 and
    1e-12 the run can collapse onto the switching surface and end STEP_TOO_SMALL (the
    documented failure mode of a chattering projection at very tight tolerances), and the
    error is not monotone there (measured with the core's own sine and cosine: 1.3e-7 at
    3e-11, 1.1e-6 at 5e-11, STEP_TOO_SMALL at 1e-11). So the ladder ends at 3e-11.
    """
    ref = reference(CHATTER)
    assert ref.status == "ok" and ref.n_segments > 500
    errs = []
    for rtol in (1e-9, 1e-10, 3e-11):
        res = im.batch_sim(
            np.asarray(CHATTER.theta),
            np.asarray(CHATTER.x0),
            np.asarray(CHATTER.theta_hat0),
            controller="bs",
            t_final=CHATTER.t_final,
            rtol=rtol,
            atol=1e-2 * rtol,
            t_eval=CHATTER.grid,
            plant=CHATTER.plant_params(),
            max_steps=1_000_000,  # ~120k attempts at rtol = 1e-11, over the default 100k
        )
        assert im.Status(int(res.status[0])) == im.Status.OK
        errs.append(scaled_state_error(res.states[0], ref.states).max())
    # observed 6.4e-6, 5.0e-7, 1.3e-7 (libm's sine gave 1.1e-5, 8.9e-7 and, at 1e-11, 1.3e-7)
    assert errs[0] > errs[1] > errs[2]
    assert errs[0] / errs[2] >= 20.0
    assert errs[2] <= 1e-6
