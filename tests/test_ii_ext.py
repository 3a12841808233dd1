"""The theta3-adaptive I&I controller ("ii_ext") in the compiled core: its invariants at random
states (Hypothesis) and along trajectories, and the shapes of its outputs.

The closed loop's state is (x1, x2, x3, theta_hat1, theta_hat2, theta_hat3, x4) with x4 = u.
With the estimates vartheta = theta_hat + beta(x), beta = (k1*x1^3, k2*x2^3, gamma3*M0*x3^3*x4/3),
the estimation errors z = vartheta - theta obey z1' = -3*k1*x1^4*z1, z2' = -3*k2*x2^4*z2 and
z3' = -gamma3*phi3^2*z3 (phi3 = M0*x3^2*x4), and U' <= -(delta/2)*zeta^2 - c4*e4^2.
"""

from __future__ import annotations

import math

import ii_manip as im
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shared_strategies import finite, plant_st, seven_states, theta_st

EXT = "ii_ext"


def _c(p: im.PlantParams) -> dict:
    return {k: getattr(p, k) for k in ("D0", "B0", "N0", "M0", "Km0", "H0")}


def estimates(s: np.ndarray, g: im.IIExtGains, p: im.PlantParams) -> np.ndarray:
    """vartheta = theta_hat + beta(x) for states of shape (..., 7)."""
    m0 = _c(p)["M0"]
    s = np.asarray(s, dtype=float)
    return np.stack(
        [
            s[..., 3] + g.k1 * s[..., 0] ** 3,
            s[..., 4] + g.k2 * s[..., 1] ** 3,
            s[..., 5] + g.gamma3 * m0 * s[..., 2] ** 3 * s[..., 6] / 3.0,
        ],
        axis=-1,
    )


def alpha_zeta(s: np.ndarray, g: im.IIExtGains, p: im.PlantParams) -> tuple[float, float]:
    """The desired input alpha and the off-manifold coordinate zeta, from the design."""
    k = _c(p)
    x1, x2, x3 = s[0], s[1], s[2]
    est2 = s[4] + g.k2 * x2**3
    est3 = estimates(s, g, p)[2]
    f2 = k["D0"] * x3 + est2 * x2**2 - k["B0"] * x2 - k["N0"] * math.sin(x1)
    zeta = x3 + x2**2 * est2 / k["D0"]
    dphi = (2 * x2 * est2 + 3 * g.k2 * x2**4) / k["D0"]
    num = (
        -g.delta * zeta
        - g.kappa * dphi**2 * zeta
        + k["Km0"] * x2
        + k["H0"] * x3
        - 2.0 / k["D0"] * x2 * est2 * f2
    )
    return num / (k["M0"] * (1.0 + est3 * x3**2)), zeta


gains_st = st.builds(
    im.IIExtGains,
    delta=st.floats(0.2, 3.0, **finite),
    k1=st.floats(0.2, 3.0, **finite),
    k2=st.floats(0.2, 3.0, **finite),
    gamma3=st.floats(1e-3, 1.0, **finite),
    kappa=st.floats(1e-3, 1.0, **finite),
    c4=st.floats(0.5, 5.0, **finite),
)
state_st = seven_states(20.0)


@settings(max_examples=300, deadline=None)
@given(s=state_st, theta=theta_st, g=gains_st, p=plant_st)
def test_estimation_errors_obey_their_own_equations(s, theta, g, p):
    """z_i' + Gamma_i * phi_i^2 * z_i = 0 at any state, whatever the control does."""
    s = np.array(s)
    m0 = _c(p)["M0"]
    try:
        ds = im.closed_loop_rhs(s, theta, controller=EXT, gains=g, plant=p)
    except ValueError:
        return  # a singular input gain: no finite law here
    x1, x2, x3, x4 = s[0], s[1], s[2], s[6]
    z = estimates(s, g, p) - np.array(theta)
    # d/dt vartheta_i, from the state's derivative by the chain rule.
    d1 = (ds[3], 3 * g.k1 * x1**2 * ds[0])
    d2 = (ds[4], 3 * g.k2 * x2**2 * ds[1])
    d3 = (ds[5], g.gamma3 * m0 * x3**2 * x4 * ds[2], g.gamma3 * m0 * x3**3 * ds[6] / 3.0)
    want = (
        -3 * g.k1 * x1**4 * z[0],
        -3 * g.k2 * x2**4 * z[1],
        -g.gamma3 * (m0 * x3**2 * x4) ** 2 * z[2],
    )
    for i, (terms, w) in enumerate(zip((d1, d2, d3), want)):
        scale = sum(abs(t) for t in terms) + abs(w) + 1e-300
        assert abs(sum(terms) - w) <= 1e-11 * scale, (i, sum(terms), w)


def _lyapunov_rate(s, theta, g, p) -> tuple[float, float]:
    """U' along the closed loop by Richardson-extrapolated central differences, and its error
    estimate."""
    ds = im.closed_loop_rhs(s, theta, controller=EXT, gains=g, plant=p)
    scale = max(np.max(np.abs(s)), 1.0) / max(np.max(np.abs(ds)), 1e-300)

    def central(h):
        up = im.lyapunov(s + h * ds, theta, controller=EXT, gains=g, plant=p)
        down = im.lyapunov(s - h * ds, theta, controller=EXT, gains=g, plant=p)
        return (up - down) / (2 * h)

    h = 1e-4 * scale
    coarse, fine = central(h), central(h / 2)
    rate = fine + (fine - coarse) / 3.0
    return rate, abs(fine - coarse)


@settings(max_examples=200, deadline=None)
@given(s=state_st, theta=theta_st, g=gains_st)
def test_lyapunov_function_decreases_at_the_designed_rate(s, theta, g):
    """U' <= -(delta/2)*zeta^2 - c4*e4^2 at every state (up to the difference's error)."""
    p = im.PlantParams()
    s = np.array(s)
    try:
        rate, err = _lyapunov_rate(s, theta, g, p)
    except ValueError:
        return
    alpha, zeta = alpha_zeta(s, g, p)
    e4 = s[6] - alpha
    bound = -(g.delta / 2) * zeta**2 - g.c4 * e4**2
    u = im.lyapunov(s, theta, controller=EXT, gains=g, plant=p)
    assert rate <= bound + 10 * err + 1e-9 * (abs(bound) + u + 1.0), (rate, bound, err)


def test_lyapunov_function_is_the_designed_one():
    """U = zeta^2/2 + e4^2/2 + sum(p_i z_i^2)/2 with the design's weights."""
    g = im.IIExtGains(delta=1.3, k1=0.7, k2=1.1, gamma3=0.2, kappa=0.05, c4=2.0)
    p = im.PlantParams()
    s = np.array([0.4, -0.3, 0.2, 0.1, -0.2, 0.3, 1.5])
    theta = np.array([0.1, 0.2, 0.3])
    alpha, zeta = alpha_zeta(s, g, p)
    z = estimates(s, g, p) - theta
    w = (
        1 / (12 * g.kappa * g.k1),
        1 / (6 * g.kappa * g.k2),
        (0.5 / g.delta + 0.25 / g.kappa) / g.gamma3,
    )
    want = 0.5 * (zeta**2 + (s[6] - alpha) ** 2 + sum(wi * zi**2 for wi, zi in zip(w, z)))
    got = im.lyapunov(s, theta, controller=EXT, gains=g, plant=p)
    assert got == pytest.approx(want, rel=1e-13)


def test_lyapunov_function_with_the_smallest_gains_is_finite():
    """Gains of 5e-324 make the weights 1/(12 kappa k1) ... infinite; U at the zero state is
    still 0 (not inf * 0 = NaN), and a nonzero estimation error gives a number, not NaN."""
    tiny = 5e-324
    g = im.IIExtGains(tiny, tiny, tiny, tiny, tiny, tiny)
    zero = np.zeros(7)
    assert im.lyapunov(zero, [0.0, 0.0, 0.0], controller=EXT, gains=g) == 0.0
    u = im.lyapunov(zero, [0.0, 0.0, 1e-300], controller=EXT, gains=g)
    assert not math.isnan(u) and u > 0.0


def test_initial_input_makes_the_input_error_zero():
    g = im.IIExtGains(gamma3=0.3)
    p = im.PlantParams()
    for x0, th0 in [
        ([0.5, 0.0, 0.0], [0.0, 0.0, 0.0]),
        ([-0.7, 0.4, 0.3], [0.1, -0.2, 0.2]),
        ([0.2, -0.5, -0.6], [0.0, 0.3, 0.1]),
    ]:
        s = im.initial_state(x0, th0, controller=EXT, gains=g, plant=p)
        assert s.shape == (7,)
        assert np.array_equal(s[:6], np.r_[x0, th0])
        alpha, _ = alpha_zeta(s, g, p)
        assert s[6] == pytest.approx(alpha, rel=1e-12, abs=1e-12)
    # x3(0) = 0: the static law, alpha with theta_hat3 in place of vartheta3.
    s = im.initial_state([0.5, 0.2, 0.0], [0.0, 0.1, 0.3], controller=EXT, gains=g, plant=p)
    assert s[6] == pytest.approx(alpha_zeta(s, g, p)[0], rel=1e-14)


def _run(theta, x0, th0, g=None, t_final=10.0, **kw):
    t = np.linspace(0.0, t_final, 2001)
    res = im.batch_sim(
        np.atleast_2d(theta),
        np.atleast_2d(x0),
        np.atleast_2d(th0),
        controller=EXT,
        gains=g,
        t_final=t_final,
        t_eval=t,
        rtol=1e-10,
        atol=1e-12,
        **kw,
    )
    return t, res


def test_outputs_carry_the_input_as_a_seventh_state():
    theta = np.array([[0.1, 0.2, 0.3]] * 5)
    x0 = np.array([[0.5, 0.0, 0.0], [-0.5, 0.5, 0.0], [0.3, 0.0, 0.2], [0.1, 0.1, 0.1], [0, 0, 0]])
    th0 = np.zeros((5, 3))
    t, res = _run(theta, x0, th0, t_final=2.0)
    assert res.state_final.shape == (5, 7)
    assert res.states.shape == (5, t.size, 7)
    assert np.array_equal(res.u, res.states[:, :, 6])
    assert np.array_equal(res.states[:, -1, :], res.state_final)
    for r in range(5):
        s0 = im.initial_state(x0[r], th0[r], controller=EXT)
        assert np.array_equal(res.states[r, 0], s0)


@pytest.mark.parametrize(
    "theta, x0, th0",
    [
        ([0.1, 0.2, 0.3], [0.5, 0.0, 0.0], [0.0, 0.0, 0.0]),
        ([0.3, 0.1, 0.25], [-0.8, 0.2, 0.0], [0.0, 0.0, 0.0]),
        ([0.05, 0.3, 0.1], [0.6, -0.3, 0.1], [0.2, 0.0, 0.4]),
    ],
)
def test_invariants_along_trajectories(theta, x0, th0):
    """|z_i| never increases; vartheta3 stays between theta3 and vartheta3(0); the input gain
    stays >= 1 when theta3 >= 0 and vartheta3(0) >= 0 (theta_hat3(0) >= 0 is not enough when
    x3(0) != 0: vartheta3(0) = theta_hat3(0) + gamma3*M0*x3(0)^3*x4(0)/3)."""
    g = im.IIExtGains()
    p = im.PlantParams()
    t, res = _run(theta, x0, th0, g=g, t_final=10.0)
    assert im.Status(int(res.status[0])) == im.Status.OK
    s = res.states[0]
    est = estimates(s, g, p)
    z = est - np.array(theta)
    for i in range(3):
        a = np.abs(z[:, i])
        slack = 1e-8 * max(a[0], 1e-12)
        assert np.all(np.diff(a) <= slack), i
    lo, hi = sorted((theta[2], est[0, 2]))
    assert np.all(est[:, 2] >= lo - 1e-9) and np.all(est[:, 2] <= hi + 1e-9)
    assert est[0, 2] >= 0.0
    gain = 1.0 + est[:, 2] * s[:, 2] ** 2
    assert np.all(gain >= 1.0 - 1e-12)


def test_scenario_b_is_regulated_and_theta3_learned():
    """Where both I&I laws of the paper escape (theta3 unknown), ii_ext regulates."""
    theta = [0.1, 0.2, 0.3]
    t, res = _run(theta, [0.5, 0.0, 0.0], [0.0, 0.0, 0.0], t_final=20.0)
    assert im.Status(int(res.status[0])) == im.Status.OK
    assert res.settling_time[0] < 20.0
    assert abs(res.state_final[0, 0]) < 1e-3
    ii = im.batch_sim([theta], [[0.5, 0.0, 0.0]], [[0.0, 0.0, 0.0]], controller="ii", t_final=20.0)
    assert im.Status(int(ii.status[0])) != im.Status.OK


def test_gains_are_validated_by_name():
    with pytest.raises(ValueError, match="gains.gamma3"):
        im.IIExtGains(gamma3=0.0)
    with pytest.raises(ValueError, match="gains.kappa"):
        im.IIExtGains(kappa=-1.0)
    with pytest.raises(TypeError, match="IIExtGains"):
        im.batch_sim([[0.1, 0.2, 0.3]], [[0.5, 0, 0]], controller=EXT, gains=im.IIGains())
    with pytest.raises(ValueError, match="state"):
        im.closed_loop_rhs([0.0] * 6, [0.1, 0.2, 0.3], controller=EXT)


# --------------------------------------------------------------------------------------------
# a non-default batch on the lanes against the independent reference
# --------------------------------------------------------------------------------------------

EXT_PLANT = im.PlantParams(D=1.25, M=0.08, B=0.7, Km=6.0, H=0.9, N=7.0)
EXT_GAINS = im.IIExtGains(delta=1.5, k1=0.7, k2=1.3, gamma3=0.3, kappa=0.004, c4=3.0)
#: (theta, x0, theta_hat0): both signs of x1(0), theta3 known and not, x2(0) and x3(0) nonzero.
EXT_ROWS = (
    ((0.1, 0.2, 0.3), (0.5, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ((0.3, -0.2, 0.1), (-0.4, 0.3, 0.2), (0.1, 0.1, 0.1)),
    ((0.05, 0.1, 0.25), (0.8, -0.5, 0.1), (0.2, -0.1, 0.05)),
    ((0.2, 0.3, 0.5), (-0.7, 0.2, 0.0), (0.0, 0.0, 0.5)),
    ((0.25, 0.05, 0.15), (0.3, 0.1, -0.1), (0.0, 0.2, 0.0)),
)
EXT_T = 8.0
# (The reference reads parameters by attribute: the package's PlantParams and IIExtGains serve.)
EXT_GRID = np.linspace(0.0, EXT_T, 801)


def _ext_batch(rtol: float, atol: float, method: str = "dopri5"):
    theta, x0, th0 = (np.array([r[k] for r in EXT_ROWS]) for k in range(3))
    return im.batch_sim(
        theta,
        x0,
        th0,
        controller=EXT,
        plant=EXT_PLANT,
        gains=EXT_GAINS,
        t_final=EXT_T,
        t_eval=EXT_GRID,
        rtol=rtol,
        atol=atol,
        method=method,
    )


def test_nondefault_batch_matches_the_reference():
    import reference_models as rm

    res = _ext_batch(1e-10, 1e-12)
    for i, (theta, x0, th0) in enumerate(EXT_ROWS):
        ref = rm.simulate(
            EXT,
            theta,
            x0,
            th0,
            t_final=EXT_T,
            t_eval=EXT_GRID,
            plant=EXT_PLANT,
            gains=EXT_GAINS,
            rtol=1e-12,
            atol=1e-14,
        )
        assert im.Status(int(res.status[i])) == im.Status.OK and ref.status == "ok", i
        peak = np.maximum.accumulate(np.maximum(np.abs(ref.states), 1.0), axis=0)
        err = np.max(np.abs(res.states[i] - ref.states) / peak)
        assert err <= 1e-7, (i, err)
        # u is the seventh state, sampled with it
        assert np.array_equal(res.u[i], res.states[i, :, 6])


def test_step_control_matches_an_independent_dormand_prince():
    """At the default tolerances the core takes the steps an independent Dormand-Prince of
    the same documented step control takes (test_guard_accuracy's, in plain Python)."""
    import reference_models as rm
    from test_guard_accuracy import independent_dopri5

    res = _ext_batch(1e-6, 1e-9)
    for i, (theta, _x0, _th0) in enumerate(EXT_ROWS):
        y0 = res.states[i, 0]

        def f(s, theta=theta):
            return rm.rhs(s, theta, EXT, EXT_PLANT, EXT_GAINS)

        ind = independent_dopri5(f, y0, EXT_T, EXT_GRID, 1e-6, 1e-9)
        got = (int(res.n_steps[i]), int(res.n_rejected[i]), int(res.n_rhs[i]))
        want = (ind["n_steps"], ind["n_rejected"], ind["n_rhs"])
        assert abs(got[0] - want[0]) <= 2 and abs(got[1] - want[1]) <= 2, (i, got, want)


def test_without_a_real_initial_input_the_start_is_of_least_e4_and_regular():
    """x0 = (0, -0.5, 1), gamma3 = 1: no real x4 makes e4(0) = 0. The core starts from the x4
    of least |e4(0)| among the inputs of positive gain 1 + vartheta3 x3^2, which keeps that gain
    above half of 1 + theta_hat3 x3^2; the static law (alpha with theta_hat3(0) for vartheta3)
    would make it negative, a singular start."""
    g = im.IIExtGains(gamma3=1.0)
    p = im.PlantParams()
    x0, th0 = [0.0, -0.5, 1.0], [0.0, 0.0, 0.0]
    s = im.initial_state(x0, th0, controller=EXT, gains=g, plant=p)
    assert np.isfinite(s[6])
    gain = lambda st: 1.0 + estimates(st, g, p)[2] * st[2] ** 2  # noqa: E731
    assert gain(s) >= 0.5
    static = im.initial_state(x0, th0, controller=EXT, gains=im.IIExtGains(gamma3=1e-300), plant=p)
    assert gain(static) < 0.0  # what the static law would start from
    alpha, _ = alpha_zeta(s, g, p)
    e4 = s[6] - alpha
    assert e4 != pytest.approx(0.0)  # there is no root
    for dx in (-1e-4, 1e-4, -0.01, 0.01):
        t = s.copy()
        t[6] += dx
        assert gain(t) > 0.0 and abs(t[6] - alpha_zeta(t, g, p)[0]) > abs(e4)
    res = im.batch_sim([0.1, 0.2, 0.3], x0, th0, controller=EXT, gains=g, t_final=1.0)
    assert np.all(np.isfinite(res.state_final))
    assert res.status[0] != im.Status.SINGULAR_INPUT


def test_a_regular_start_without_a_real_initial_input_gets_a_finite_input():
    """Default gains, theta = theta_hat(0) = 0, x0 = (0, 1, -1): the quadratic for x4(0) has no
    real root (b^2 + 4an = 400 - 10240); the input at t = 0 is finite and the row runs."""
    x0 = [0.0, 1.0, -1.0]
    res = im.batch_sim([0.0, 0.0, 0.0], x0, [0.0, 0.0, 0.0], controller=EXT, t_eval=[0.0])
    assert np.isfinite(res.u[0, 0])
    assert res.status[0] != im.Status.SINGULAR_INPUT
    s = im.initial_state(x0, [0.0, 0.0, 0.0], controller=EXT)
    assert np.isfinite(im.control(s, controller=EXT))
    np.testing.assert_array_equal(res.states[0, 0], s)


@settings(max_examples=25, deadline=None)
@given(
    theta=st.tuples(st.floats(0.0, 0.4), st.floats(0.0, 0.4), st.floats(0.0, 0.5)),
    x0=st.tuples(st.floats(-0.9, 0.9), st.floats(-0.5, 0.5), st.floats(-0.3, 0.3)),
    th0=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(0.0, 0.6)),
    g=st.builds(
        im.IIExtGains,
        delta=st.floats(0.5, 2.0),
        k1=st.floats(0.5, 2.0),
        k2=st.floats(0.5, 2.0),
        gamma3=st.floats(0.01, 0.3),
        kappa=st.floats(1e-3, 0.01),
        c4=st.floats(1.0, 5.0),
    ),
)
def test_invariants_along_random_trajectories(theta, x0, th0, g):
    """The invariants above for random theta, x0, theta_hat(0) and gains (vartheta3(0) >= 0),
    on whatever part of the run exists (a run may leave the bound or its step budget: the
    guarantee on x1 is local)."""
    p = im.PlantParams()
    s0 = im.initial_state(x0, th0, controller=EXT, gains=g, plant=p)
    est0 = estimates(s0, g, p)
    if est0[2] < 0.0:
        return
    t, res = _run(theta, x0, th0, g=g, t_final=5.0)
    s = res.states[0]
    s = s[np.all(np.isfinite(s), axis=1)]
    assert len(s) >= 1
    est = estimates(s, g, p)
    z = est - np.array(theta)
    # vartheta_i = theta_hat_i + beta_i is a sum of integrated terms that cancel as z_i -> 0:
    # the global integration error (rtol 1e-10) moves it by a small multiple of 1e-10 times
    # the size of those terms, which bounds how far a sampled |z_i| may seem to grow.
    beta = est - s[:, 3:6]
    tol = 1e-8 * np.max(np.abs(s[:, 3:6]) + np.abs(beta), axis=0) + 1e-12
    for i in range(3):
        a = np.abs(z[:, i])
        assert np.all(np.diff(a) <= 1e-8 * a[0] + tol[i]), i
    lo, hi = sorted((theta[2], est0[2]))
    assert np.all(est[:, 2] >= lo - tol[2]) and np.all(est[:, 2] <= hi + tol[2])
    assert np.all(1.0 + est[:, 2] * s[:, 2] ** 2 >= 1.0 - tol[2] * s[:, 2] ** 2)
