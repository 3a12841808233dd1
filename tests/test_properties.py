"""Property tests of the Lyapunov and invariance identities of the model specification.

The model specification (section 4) lists what must hold for the two controllers:

* I&I ("ii" and "ii_paper"), for any control law: with z = th_hat - theta + beta(x),
  z1' = -3 k1 x1^4 z1, z2' = -3 k2 x2^4 z2, z3' = 0, hence V = |z|^2 / 2 is nonincreasing;
  z(0) = 0 is invariant; on that manifold "ii" gives zeta' = -delta zeta exactly, while the
  printed law "ii_paper" leaves the residual 2 th2_hat x2 f2_hat / D0.
* adaptive backstepping ("bs"): V_bs' = -c1 z1^2 - c2 z2^2 - c3 z3^2 while the projection of
  th3_hat is inactive, and V_bs' is at most that while it is active.

Every check goes through the public API (``closed_loop_rhs``, ``control``, ``lyapunov``,
``simulate``); the reference quantities (z, zeta, the backstepping stabilising functions and the
gradient of V_bs) are computed here, independently of the compiled core, from the formulas of the
specification.

Tolerances of pointwise identities are relative to the size of the terms that cancel in the
chain rule (not to the result, which can be far smaller), because floating-point rounding scales
with those terms.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Callable, NamedTuple

import ii_manip as im
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

EPS = np.finfo(float).eps
# Subnormal inputs can make every summand underflow; this floor only absorbs that.
TINY = 1e-300
# Relative tolerance of the pointwise I&I identities: the right-hand sides involve about ten
# floating-point operations per component, so rounding is a few eps of the cancelling terms;
# 1e-12 (~4500 eps) leaves a wide margin and still exposes any wrong term (an O(1) error).
REL_II = 1e-12


# --------------------------------------------------------------------------------------------
# Strategies: bounded, physically sensible states and parameters.


def _box(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(min_value=lo, max_value=hi, allow_nan=False, allow_infinity=False)


_unit = _box(-1.0, 1.0)
_gain = _box(0.5, 2.0)

plants = st.builds(
    im.PlantParams,
    D=_box(0.5, 2.0),
    M=_box(0.02, 0.2),
    B=_box(0.5, 2.0),
    Km=_box(5.0, 20.0),
    H=_box(0.2, 1.0),
    N=_box(5.0, 20.0),
)
thetas = st.tuples(_box(0.0, 0.5), _box(0.0, 0.5), _box(0.0, 0.5)).map(np.array)
ii_gains = st.builds(im.IIGains, delta=_gain, k1=_gain, k2=_gain)
ii_controllers = st.sampled_from(["ii", "ii_paper"])
x_states = st.tuples(_unit, _unit, _unit)
estimates = st.tuples(_box(-0.5, 0.5), _box(-0.5, 0.5), _box(0.0, 0.5))


class Consts(NamedTuple):
    """Plant constants of the model specification, section 1, computed here (not by the core)."""

    D0: float
    B0: float
    N0: float
    M0: float
    Km0: float
    H0: float


def consts(plant: im.PlantParams) -> Consts:
    """Return (D0, B0, N0, M0, Km0, H0) of ``plant``."""
    return Consts(
        1.0 / plant.D,
        plant.B / plant.D,
        plant.N / plant.D,
        1.0 / plant.M,
        plant.Km / plant.M,
        plant.H / plant.M,
    )


def ii_z(state: np.ndarray, theta: np.ndarray, gains: im.IIGains) -> np.ndarray:
    """Return z = th_hat - theta + beta(x) for one state (6,) or many (..., 6)."""
    x1, x2 = state[..., 0], state[..., 1]
    beta = np.stack([gains.k1 * x1**3, gains.k2 * x2**3, np.zeros_like(x1)], axis=-1)
    return state[..., 3:] - theta + beta


def ii_zeta(state: np.ndarray, gains: im.IIGains, c: Consts) -> np.ndarray:
    """Return the off-manifold coordinate zeta = x3 + x2^2 (th2_hat + k2 x2^3) / D0."""
    x2, x3, a2 = state[..., 1], state[..., 2], state[..., 4]
    return x3 + x2**2 * (a2 + gains.k2 * x2**3) / c.D0


def plant_term_sizes(state: Sequence[float], theta: np.ndarray, c: Consts, u: float) -> np.ndarray:
    """Return, per plant state, the sum of the absolute values of the summands of x_i'.

    This is the scale of the rounding error of the core's x_i' (the summands cancel).
    """
    x1, x2, x3 = state[:3]
    return np.array(
        [
            abs(x2) + theta[0] * x1**2 + abs(0.2 * math.sin(0.1 * x1)),
            c.D0 * abs(x3) + theta[1] * x2**2 + c.B0 * abs(x2) + c.N0 * abs(math.sin(x1)),
            c.M0 * (1.0 + theta[2] * x3**2) * abs(u) + c.Km0 * abs(x2) + c.H0 * abs(x3),
        ]
    )


# --------------------------------------------------------------------------------------------
# I&I: pointwise identities.


def _ii_chain_rule(
    state: np.ndarray, theta: np.ndarray, controller: str, plant: im.PlantParams, gains: im.IIGains
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (z, z' by the chain rule from the core's rhs, rounding scale of each z_i')."""
    rhs = im.closed_loop_rhs(state, theta, controller=controller, plant=plant, gains=gains)
    assert rhs.shape == (6,) and rhs.dtype == np.float64
    x1, x2 = state[0], state[1]
    k1, k2 = gains.k1, gains.k2
    z = ii_z(state, theta, gains)
    dbeta = np.array([3.0 * k1 * x1**2, 3.0 * k2 * x2**2, 0.0])
    dz = rhs[3:] + dbeta * rhs[:3]
    c = consts(plant)
    u = im.control(state, controller=controller, plant=plant, gains=gains)
    sizes = plant_term_sizes(state, theta, c, u)
    # th_i_hat' = -3 k_i x_i^2 f_i_hat: its summands are those of x_i' with theta_i replaced by
    # th_i_hat + beta_i; both sides of the cancellation contribute.
    fhat_sizes = sizes[:2] + np.array([x1**2, x2**2]) * (
        np.abs(state[3:5]) + np.abs([k1 * x1**3, k2 * x2**3])
    )
    scale = np.concatenate([dbeta[:2] * (sizes[:2] + fhat_sizes), [abs(rhs[5])]])
    return z, dz, scale


@given(
    x=x_states,
    th_hat=estimates,
    theta=thetas,
    controller=ii_controllers,
    plant=plants,
    gains=ii_gains,
)
def test_ii_z_dynamics_pointwise(x, th_hat, theta, controller, plant, gains):
    """z1' = -3 k1 x1^4 z1, z2' = -3 k2 x2^4 z2 and z3' = 0, whatever the control law."""
    state = np.array(x + th_hat)
    z, dz, scale = _ii_chain_rule(state, theta, controller, plant, gains)
    expected = np.array(
        [-3.0 * gains.k1 * x[0] ** 4 * z[0], -3.0 * gains.k2 * x[1] ** 4 * z[1], 0.0]
    )
    tol = REL_II * (scale + np.abs(expected)) + TINY
    assert np.all(np.abs(dz - expected) <= tol), (dz, expected, tol)
    # omega_3 = 0 is structural: th3_hat is never adapted.
    assert dz[2] == 0.0


@given(
    x=x_states,
    th_hat=estimates,
    theta=thetas,
    controller=ii_controllers,
    plant=plants,
    gains=ii_gains,
)
def test_ii_lyapunov_derivative_pointwise(x, th_hat, theta, controller, plant, gains):
    """V = |z|^2/2 (as returned by ``lyapunov``) has V' = -3 k1 x1^4 z1^2 - 3 k2 x2^4 z2^2."""
    state = np.array(x + th_hat)
    z, dz, scale = _ii_chain_rule(state, theta, controller, plant, gains)

    v = im.lyapunov(state, theta, controller=controller, plant=plant, gains=gains)
    z_sizes = np.abs(state[3:]) + np.abs(theta) + np.abs(z - state[3:] + theta)
    assert abs(v - 0.5 * z @ z) <= 1e-13 * (np.abs(z) @ z_sizes) + TINY

    # grad V . rhs: dV/dx_i = z_i beta_i'(x_i), dV/dth_i_hat = z_i, so V' = z . z'.
    v_dot = z @ dz
    expected = -3.0 * gains.k1 * x[0] ** 4 * z[0] ** 2 - 3.0 * gains.k2 * x[1] ** 4 * z[1] ** 2
    assert expected <= 0.0
    tol = REL_II * (np.abs(z) @ scale + abs(expected)) + TINY
    assert abs(v_dot - expected) <= tol, (v_dot, expected, tol)


@given(
    x=x_states,
    th_hat=estimates,
    theta=thetas,
    controller=ii_controllers,
    plant=plants,
    gains=ii_gains,
)
def test_zeta_residual_pointwise(x, th_hat, theta, controller, plant, gains):
    """zeta' + delta zeta equals the residual derived from the model specification.

    With u from the law and P = th2_hat + k2 x2^3, the chain rule gives

        zeta' + delta zeta = M0 (theta3 - th3_hat) x3^2 u - (2 x2 P + 3 k2 x2^4) x2^2 z2 / D0
                             [ + 2 th2_hat x2 f2_hat / D0   for "ii_paper" ]

    so on the manifold z = 0 with th3_hat = theta3, "ii" has zeta' = -delta zeta exactly and
    "ii_paper" has the residual 2 th2_hat x2 f2_hat / D0 of the specification.
    """
    state = np.array(x + th_hat)
    x1, x2, x3, _, a2, a3 = state
    c = consts(plant)
    k2, delta = gains.k2, gains.delta
    rhs = im.closed_loop_rhs(state, theta, controller=controller, plant=plant, gains=gains)
    u = im.control(state, controller=controller, plant=plant, gains=gains)
    zeta = ii_zeta(state, gains, c)
    p = a2 + k2 * x2**3
    dzeta_dx2 = (2.0 * x2 * p + 3.0 * k2 * x2**4) / c.D0
    lhs = rhs[2] + dzeta_dx2 * rhs[1] + x2**2 / c.D0 * rhs[4] + delta * zeta

    z2 = ii_z(state, theta, gains)[1]
    f2hat = c.D0 * x3 + x2**2 * p - c.B0 * x2 - c.N0 * math.sin(x1)
    paper_term = 2.0 * a2 * x2 * f2hat / c.D0
    residual = c.M0 * (theta[2] - a3) * x3**2 * u - dzeta_dx2 * x2**2 * z2
    if controller == "ii_paper":
        residual += paper_term

    sizes = plant_term_sizes(state, theta, c, u)
    scale = (
        sizes[2]
        + abs(dzeta_dx2) * (sizes[1] + x2**2 * abs(p))
        + x2**2 / c.D0 * abs(rhs[4])
        + delta * (abs(x3) + x2**2 * abs(p) / c.D0)
        + abs(paper_term)
    )
    assert abs(lhs - residual) <= REL_II * scale + TINY, (lhs, residual, scale)


# --------------------------------------------------------------------------------------------
# Backstepping: an independent SymPy reference for z and the gradient of V_bs.


class BSReference(NamedTuple):
    """Lambdified backstepping quantities: ``f(*state, *theta, *c, *gamma, D0, B0, N0)``."""

    values: Callable[..., list[float]]  # -> [V_bs, dV/ds_1..6, z1, z2, z3]


@functools.lru_cache(maxsize=1)
def bs_reference() -> BSReference:
    """Build V_bs, its gradient and z from the model specification, section 3, with SymPy."""
    x1, x2, x3, a1, a2, a3 = sp.symbols("x1 x2 x3 a1 a2 a3", real=True)
    t1, t2, t3 = sp.symbols("theta1 theta2 theta3", real=True)
    c1, c2, c3 = sp.symbols("c1 c2 c3", positive=True)
    g1_, g2_, g3_ = sp.symbols("gamma1 gamma2 gamma3", positive=True)
    d0, b0, n0 = sp.symbols("D0 B0 N0", positive=True)
    th_hat = sp.Matrix([a1, a2, a3])
    gamma = sp.diag(g1_, g2_, g3_)

    phi1, g1 = x1**2, sp.Rational(1, 5) * sp.sin(x1 / 10)
    phi2, g2 = x2**2, -b0 * x2 - n0 * sp.sin(x1)

    z1 = x1
    alpha1 = -c1 * z1 - g1 - a1 * phi1
    tau1 = sp.Matrix([phi1 * z1, 0, 0])
    da1_dx1 = sp.diff(alpha1, x1)
    da1_dth = sp.Matrix([[sp.diff(alpha1, a) for a in (a1, a2, a3)]])

    z2 = x2 - alpha1
    w2 = sp.Matrix([-da1_dx1 * phi1, phi2, 0])
    tau2 = tau1 + w2 * z2
    alpha2 = (
        -z1 - c2 * z2 - g2 + da1_dx1 * (x2 + g1) - (w2.T * th_hat)[0] + (da1_dth * gamma * tau2)[0]
    ) / d0
    z3 = x3 - alpha2
    theta = (t1, t2, t3)
    v_bs = (z1**2 + z2**2 + z3**2) / 2 + sum(
        (th - a) ** 2 / g for th, a, g in zip(theta, (a1, a2, a3), (g1_, g2_, g3_))
    ) / 2
    state = (x1, x2, x3, a1, a2, a3)
    grad = [sp.diff(v_bs, s) for s in state]
    args = (*state, *theta, c1, c2, c3, g1_, g2_, g3_, d0, b0, n0)
    return BSReference(sp.lambdify(args, [v_bs, *grad, z1, z2, z3], modules="math", cse=True))


def _bs_eval(state: np.ndarray, theta: np.ndarray, gains: im.BSGains, c: Consts):
    out = bs_reference().values(*state, *theta, *gains.c, *gains.gamma, c.D0, c.B0, c.N0)
    return out[0], np.array(out[1:7]), np.array(out[7:10])


@st.composite
def bs_cases(draw: st.DrawFn, projection_active: bool):
    """Draw (state, theta, plant, gains) with th3_hat above or at/below theta3_min."""
    theta = draw(thetas)
    # The projection bound must not exclude the true theta3 (the inequality needs it).
    theta3_min = draw(_box(0.0, float(theta[2])))
    gains = im.BSGains(
        c=draw(st.tuples(_gain, _gain, _gain)),
        gamma=draw(st.tuples(_gain, _gain, _gain)),
        theta3_min=theta3_min,
    )
    x = draw(x_states)
    a12 = draw(st.tuples(_box(-0.5, 0.5), _box(-0.5, 0.5)))
    if projection_active:
        a3 = draw(_box(theta3_min - 0.5, theta3_min))
    else:
        a3 = draw(_box(theta3_min, theta3_min + 0.5).filter(lambda a: a > theta3_min))
    return np.array(x + a12 + (a3,)), theta, draw(plants), gains


# Backstepping's u has about a thousand operations, with cancellation inside, so its rounding
# is larger than that of I&I relative to the scale used here; measured worst cases over these
# strategies stay below 1e-14 (for the core and for a plain float64 evaluation of the
# specification's formulas), and 1e-11 keeps a wide margin while any wrong term (an O(1)
# relative error of V') still fails.
REL_BS = 1e-11


def _bs_vdot(state, theta, plant, gains):
    c = consts(plant)
    rhs = im.closed_loop_rhs(state, theta, controller="bs", plant=plant, gains=gains)
    u = im.control(state, controller="bs", plant=plant, gains=gains)
    v_ref, grad, z = _bs_eval(state, theta, gains, c)
    v = im.lyapunov(state, theta, controller="bs", plant=plant, gains=gains)
    # The core's V_bs must be the reference V_bs, or the gradient below is of something else.
    assert abs(v - v_ref) <= 1e-12 * max(abs(v_ref), 1.0), (v, v_ref)
    sizes = np.concatenate([plant_term_sizes(state, theta, c, u), np.abs(rhs[3:])])
    scale = np.abs(grad) @ sizes
    return grad @ rhs, z, rhs, u, scale, c


@given(case=bs_cases(projection_active=False))
def test_bs_lyapunov_derivative_projection_inactive(case):
    """V_bs' = -c1 z1^2 - c2 z2^2 - c3 z3^2 and th_hat' = Gamma tau3 while th3_hat > theta3_min."""
    state, theta, plant, gains = case
    v_dot, z, rhs, u, scale, c = _bs_vdot(state, theta, plant, gains)
    expected = -float(np.dot(gains.c, z**2))
    assert abs(v_dot - expected) <= REL_BS * (scale + abs(expected)) + TINY, (v_dot, expected)
    # tau3_3 = w3_3 z3 = M0 x3^2 u z3.
    tau33 = c.M0 * state[2] ** 2 * u * z[2]
    assert abs(rhs[5] - gains.gamma[2] * tau33) <= REL_BS * (abs(rhs[5]) + scale) + TINY


@given(case=bs_cases(projection_active=True))
def test_bs_lyapunov_derivative_projection_active(case):
    """At th3_hat <= theta3_min the projection can only lower V_bs' below -sum c_i z_i^2.

    Exactly: th3_hat' = 0 when Gamma tau3 points below the bound, which leaves the extra term
    (theta3 - th3_hat) tau3_3 <= 0 (theta3 >= theta3_min >= th3_hat, tau3_3 < 0).
    """
    state, theta, plant, gains = case
    v_dot, z, rhs, u, scale, c = _bs_vdot(state, theta, plant, gains)
    bound = -float(np.dot(gains.c, z**2))
    tau33 = c.M0 * state[2] ** 2 * u * z[2]
    tol = REL_BS * (scale + abs(bound)) + TINY
    assert v_dot <= bound + tol, (v_dot, bound)
    if gains.gamma[2] * tau33 < 0.0:
        assert rhs[5] == 0.0
        assert abs(v_dot - (bound + (theta[2] - state[5]) * tau33)) <= tol
    else:
        assert abs(rhs[5] - gains.gamma[2] * tau33) <= REL_BS * (abs(rhs[5]) + scale) + TINY
        assert abs(v_dot - bound) <= tol


# --------------------------------------------------------------------------------------------
# Along trajectories.

RTOL = 1e-9
ATOL = 1e-12
T_FINAL = 10.0
T_EVAL = np.linspace(0.0, T_FINAL, 201)


def _computed_states(traj: im.Trajectory) -> np.ndarray:
    """Return the samples up to t_reached, followed by state_final if the run stopped early.

    Samples after a failure are NaN by contract; state_final is the end of the last accepted
    step, so it continues the sequence.
    """
    done = traj.t <= traj.t_reached
    assert np.all(np.isfinite(traj.states[done]))
    if traj.status == im.Status.OK:
        return traj.states[done]
    return np.vstack([traj.states[done], traj.state_final])


def _lyapunov_series(states, theta, controller, plant, gains) -> np.ndarray:
    return np.array(
        [im.lyapunov(s, theta, controller=controller, plant=plant, gains=gains) for s in states]
    )


def _z_tolerance(states: np.ndarray, theta: np.ndarray, gains: im.IIGains) -> np.ndarray:
    """Tolerance on |z_i(t_{k+1})| - |z_i(t_k)| for the sample pairs of ``states``.

    Once z_i has decayed, what is left is the integrator's error in z_i = th_i_hat - theta_i +
    k_i x_i^3, which scales with the size of its summands (3 |beta_i| because a relative state
    error is tripled by the cube), not with z_i(0).
    """
    beta = np.abs(ii_z(states, theta, gains) - states[:, 3:] + theta)
    size = 1.0 + np.abs(states[:, 3:]) + np.abs(theta) + 3.0 * beta
    return 10.0 * RTOL * np.maximum(size[1:], size[:-1])


@settings(max_examples=20)
@given(
    x0=x_states,
    th12=st.tuples(_box(-0.5, 0.5), _box(-0.5, 0.5)),
    theta=thetas,
    controller=ii_controllers,
    gains=ii_gains,
)
def test_ii_lyapunov_nonincreasing_along_trajectories(x0, th12, theta, controller, gains):
    """V(t_{k+1}) <= V(t_k) + tol and every |z_i| is nonincreasing (theta3 known)."""
    th0 = np.array([*th12, theta[2]])
    traj = im.simulate(
        theta,
        np.array(x0),
        th0,
        controller=controller,
        gains=gains,
        t_final=T_FINAL,
        rtol=RTOL,
        atol=ATOL,
        t_eval=T_EVAL,
    )
    states = _computed_states(traj)
    v = _lyapunov_series(states, theta, controller, None, gains)
    tol = 10.0 * RTOL * max(v[0], 1.0)
    assert np.all(np.diff(v) <= tol), np.max(np.diff(v))
    z = np.abs(ii_z(states, theta, gains))
    rise = np.diff(z, axis=0) - _z_tolerance(states, theta, gains)
    assert np.all(rise <= 0.0), np.max(rise, axis=0)


@settings(max_examples=15)
@given(
    x0=x_states,
    th_hat0=st.tuples(_box(-0.5, 0.5), _box(-0.5, 0.5), _box(0.0, 0.5)),
    theta=thetas,
)
def test_bs_lyapunov_nonincreasing_along_trajectories(x0, th_hat0, theta):
    """V_bs(t_{k+1}) <= V_bs(t_k) + tol under the default gains (theta3_min = 0).

    V_bs bounds z and th_hat, hence the state: a row may stop on the step budget or a step
    size collapse (the projection makes th3_hat' jump, at rates up to ~1e5 near the corners of
    the box), never on divergence; the property is checked on what was computed.
    """
    traj = im.simulate(
        theta,
        np.array(x0),
        np.array(th_hat0),
        controller="bs",
        t_final=T_FINAL,
        rtol=RTOL,
        atol=ATOL,
        t_eval=T_EVAL,
    )
    assert traj.status in (im.Status.OK, im.Status.MAX_STEPS, im.Status.STEP_TOO_SMALL)
    states = _computed_states(traj)
    v = _lyapunov_series(states, theta, "bs", None, None)
    tol = 10.0 * RTOL * max(v[0], 1.0)
    assert np.all(np.diff(v) <= tol), np.max(np.diff(v))


# Invariance of z = 0: z is a cubic function of the state, which an explicit Runge-Kutta
# method does not conserve exactly; each step leaves a local error of the order of the step's
# error tolerance and the contracting z-dynamics keep it from growing. 100 * rtol * (state size)
# bounds it with margin.
INV_RTOL = 1e-10
INV_ATOL = 1e-13


def _on_manifold(theta: np.ndarray, x0: np.ndarray, gains: im.IIGains) -> np.ndarray:
    """Return th_hat0 = theta - beta(x0), so that z(0) = 0."""
    return theta - np.array([gains.k1 * x0[0] ** 3, gains.k2 * x0[1] ** 3, 0.0])


def _simulate_on_manifold(theta, x0, controller, gains):
    return im.simulate(
        theta,
        x0,
        _on_manifold(theta, x0, gains),
        controller=controller,
        gains=gains,
        t_final=T_FINAL,
        rtol=INV_RTOL,
        atol=INV_ATOL,
        t_eval=T_EVAL,
    )


@settings(max_examples=15)
@given(x0=x_states, theta=thetas, controller=ii_controllers, gains=ii_gains)
def test_ii_manifold_is_invariant(x0, theta, controller, gains):
    """z(0) = 0 implies z(t) = 0 (to integrator tolerance) for both I&I laws."""
    x0 = np.array(x0)
    traj = _simulate_on_manifold(theta, x0, controller, gains)
    assert traj.status == im.Status.OK
    scale = max(1.0, float(np.max(np.abs(traj.states))))
    z = ii_z(traj.states, theta, gains)
    assert np.max(np.abs(z)) <= 100.0 * INV_RTOL * scale, np.max(np.abs(z), axis=0)


@settings(max_examples=15)
@given(x0=x_states, theta=thetas, gains=ii_gains)
def test_ii_zeta_decays_exponentially_on_manifold(x0, theta, gains):
    """For "ii" with z(0) = 0: zeta(t) = zeta(0) exp(-delta t)."""
    x0 = np.array(x0)
    traj = _simulate_on_manifold(theta, x0, "ii", gains)
    assert traj.status == im.Status.OK
    c = consts(im.PlantParams())
    zeta = ii_zeta(traj.states, gains, c)
    err = zeta - zeta[0] * np.exp(-gains.delta * traj.t)
    scale = max(1.0, float(np.max(np.abs(traj.states))))
    assert np.max(np.abs(err)) <= 100.0 * INV_RTOL * scale, np.max(np.abs(err))


def test_ii_paper_violates_zeta_decay_by_the_specified_residual():
    """The printed law "ii_paper" breaks zeta(t) = zeta(0) exp(-delta t) when x2, th2_hat != 0.

    The deviation e = zeta - zeta(0) exp(-delta t) obeys e' = -delta e + R with
    R = 2 th2_hat x2 f2_hat / D0 on the manifold, so e(t) = int_0^t exp(-delta (t-s)) R(s) ds;
    "ii" under the same conditions has e ~ 0.
    """
    theta = np.array([0.1, 0.2, 0.3])
    x0 = np.array([0.5, 0.3, 0.0])
    gains = im.IIGains()
    c = consts(im.PlantParams())
    # Fine enough that the trapezoid rule below is accurate to ~3e-7 of max |e|.
    t_eval = np.linspace(0.0, 5.0, 20001)

    def deviation(controller: str) -> tuple[np.ndarray, np.ndarray]:
        traj = im.simulate(
            theta,
            x0,
            _on_manifold(theta, x0, gains),
            controller=controller,
            t_final=5.0,
            rtol=INV_RTOL,
            atol=INV_ATOL,
            t_eval=t_eval,
        )
        assert traj.status == im.Status.OK
        zeta = ii_zeta(traj.states, gains, c)
        return zeta - zeta[0] * np.exp(-gains.delta * t_eval), traj.states

    tol = 100.0 * INV_RTOL
    e_ii, _ = deviation("ii")
    assert np.max(np.abs(e_ii)) <= tol
    e_paper, states = deviation("ii_paper")
    assert states[0, 4] != 0.0 and states[0, 1] != 0.0
    assert np.max(np.abs(e_paper)) > 1e4 * tol

    # The same residual, pointwise from the core's right-hand side along the trajectory ...
    x1, x2, x3, a2 = states[:, 0], states[:, 1], states[:, 2], states[:, 4]
    f2hat = c.D0 * x3 + x2**2 * (a2 + gains.k2 * x2**3) - c.B0 * x2 - c.N0 * np.sin(x1)
    r = 2.0 * a2 * x2 * f2hat / c.D0
    for s, r_k in zip(states[::1000], r[::1000]):
        rhs = im.closed_loop_rhs(s, theta, controller="ii_paper", gains=gains)
        p = s[4] + gains.k2 * s[1] ** 3
        dzeta = rhs[2] + (2 * s[1] * p + 3 * gains.k2 * s[1] ** 4) / c.D0 * rhs[1]
        dzeta += s[1] ** 2 / c.D0 * rhs[4]
        zeta = s[2] + s[1] ** 2 * p / c.D0
        assert dzeta + gains.delta * zeta == pytest.approx(r_k, rel=1e-6, abs=1e-9)

    # ... and integrated: e(t) = int exp(-delta (t - s)) R(s) ds, by the exponential trapezoid.
    h = t_eval[1] - t_eval[0]
    decay = math.exp(-gains.delta * h)
    e_ref = np.zeros_like(e_paper)
    for k in range(1, len(t_eval)):
        e_ref[k] = decay * e_ref[k - 1] + 0.5 * h * (decay * r[k - 1] + r[k])
    assert np.max(np.abs(e_paper - e_ref)) <= 1e-5 * np.max(np.abs(e_paper))
