"""Symbolic derivation of the theta3-adaptive I&I controller ("ii_ext"), and the reference.

SymPy derives the estimator, the virtual law alpha and the output v = u' of "ii_ext" from their
design requirements, proves the z-equations and the error system of the specification of the
theta3-adaptive I&I controller as exact identities, shows that the derivative of its Lyapunov
function is -(delta/2) zeta^2 - c4 e4^2 minus a sum of squares, and then serves as an exact
(50-digit) oracle for the NumPy reference in ``reference_models``. Nothing here needs the
compiled core.

Coordinates: the closed-loop state is s = (x1, x2, x3, th1_hat, th2_hat, th3_hat, x4) with
x4 = u. alpha is a function of (x1, x2, x3, th2_hat, vt3), vt3 = th3_hat + beta3(x3, x4) an
argument of its own; identities that involve alpha along the loop are checked in the
coordinates (x, th1_hat, th2_hat, vt3, x4), i.e. after th3_hat = vt3 - beta3, and with the true
parameters written as theta = vt - z.
"""

from __future__ import annotations

import functools
import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import reference_models as rm
import sympy as sp
from exact_oracle import (
    assert_rel,
    constants,
    evaluate,
    evaluator,
    random_plant,
    random_state,
    random_theta,
)
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from symbolic import is_zero

#: Relative tolerance for float64 evaluations against the exact (50-digit) value.
RTOL = 1e-12


@functools.cache
def sym() -> SimpleNamespace:
    """Build the symbolic "ii_ext" design once (a few seconds)."""
    x1, x2, x3 = X = sp.symbols("x1 x2 x3", real=True)
    h1, h2, h3 = H = sp.symbols("h1 h2 h3", real=True)  # theta_hat
    x4 = sp.Symbol("x4", real=True)  # u
    t1, t2, t3 = T = sp.symbols("t1 t2 t3", real=True)  # true theta
    v = sp.Symbol("v", real=True)  # u', free unless substituted
    vt3 = sp.Symbol("vt3", real=True)  # vt3 as an argument of alpha
    A = sp.Symbol("A", real=True)  # the unknown value of alpha while it is being derived
    D0, B0, N0, M0, Km0, H0 = K = sp.symbols("D0 B0 N0 M0 Km0 H0", positive=True)
    delta, k1, k2, gm3, kappa, c4 = G = sp.symbols("delta k1 k2 gamma3 kappa c4", positive=True)
    zs = sp.symbols("z1 z2 z3", real=True)
    e4s = sp.Symbol("e4", real=True)
    tenth, fifth = sp.Rational(1, 10), sp.Rational(1, 5)
    S = (*X, *H, x4)

    def plant(theta: Any, uu: Any) -> sp.Matrix:
        return sp.Matrix(
            [
                x2 + theta[0] * x1**2 + fifth * sp.sin(tenth * x1),
                D0 * x3 + theta[1] * x2**2 - B0 * x2 - N0 * sp.sin(x1),
                M0 * (1 + theta[2] * x3**2) * uu - Km0 * x2 - H0 * x3,
            ]
        )

    # ---- adjustment functions, estimates and the estimator ---------------------------------
    beta = sp.Matrix([k1 * x1**3, k2 * x2**3, gm3 * M0 * x3**3 * x4 / 3])
    est = sp.Matrix(H) + beta
    f_hat = plant(est, x4)
    phi3 = M0 * x3**2 * x4
    # the general I&I law: th_hat' = -(d beta/d x) f_hat - (d beta/d x4) v
    omega = sp.Matrix(
        [
            -sum(beta[i].diff(X[j]) * f_hat[j] for j in range(3)) - beta[i].diff(x4) * v
            for i in range(3)
        ]
    )
    omega_spec = sp.Matrix(
        [
            -3 * k1 * x1**2 * f_hat[0],
            -3 * k2 * x2**2 * f_hat[1],
            -gm3 * phi3 * f_hat[2] - gm3 * M0 * x3**3 / 3 * v,
        ]
    )
    z = est - sp.Matrix(T)

    def loop(uu_dot: Any) -> sp.Matrix:
        """Closed-loop right-hand side for a given u' (a symbol or the law)."""
        return sp.Matrix.vstack(plant(T, x4), omega_spec.subs(v, uu_dot), sp.Matrix([uu_dot]))

    rhs_v = loop(v)  # v free

    # ---- alpha from the zeta requirement ---------------------------------------------------
    vt2 = h2 + k2 * x2**3
    zeta = x3 + x2**2 * vt2 / D0
    dphi = zeta.diff(x2)
    dphi_spec = (2 * x2 * vt2 + 3 * k2 * x2**4) / D0
    est_a = sp.Matrix([est[0], est[1], vt3])
    f_hat_a = plant(est_a, A)  # the estimated plant with u = A and vt3 as an argument
    zeta_dot_exact = sum(zeta.diff(si) * ri for si, ri in zip(S, rhs_v)).subs(dict(zip(T, est_a)))
    zeta_dot_exact = zeta_dot_exact.subs(x4, A)
    (alpha_derived,) = sp.solve(sp.Eq(zeta_dot_exact, -(delta + kappa * dphi**2) * zeta), A)
    f2h = f_hat[1]
    gain = 1 + vt3 * x3**2
    alpha = (
        -delta * zeta - kappa * dphi_spec**2 * zeta + Km0 * x2 + H0 * x3 - (2 / D0) * x2 * vt2 * f2h
    ) / (M0 * gain)
    u_ii = (-delta * zeta + Km0 * x2 + H0 * x3 - (2 / D0) * x2 * vt2 * f2h) / (
        M0 * (1 + h3 * x3**2)
    )

    # ---- v and its ingredients -------------------------------------------------------------
    a_x1, a_x2, a_x3, a_h2, a_vt3 = (alpha.diff(q) for q in (x1, x2, x3, h2, vt3))
    f3h_a = M0 * gain * x4 - Km0 * x2 - H0 * x3  # f3_hat with vt3 as an argument
    alpha_dot_known = a_x1 * f_hat[0] + a_x2 * f2h + a_x3 * f3h_a + a_h2 * omega_spec[1]
    psi = (a_x1, a_x2, a_x3 + gm3 * phi3 * a_vt3)
    e4 = x4 - alpha
    v_spec = alpha_dot_known - c4 * e4 - M0 * gain * zeta - kappa * e4 * sum(p**2 for p in psi)
    sub_vt3 = {vt3: est[2]}  # back to the state coordinates
    alpha_s = alpha.subs(sub_vt3)
    v_s = v_spec.subs(sub_vt3)
    rhs = loop(v_s)
    ell = (x1**2 * zs[0], x2**2 * zs[1], phi3 * zs[2])
    theta_of_z = {T[i]: est[i] - zs[i] for i in range(3)}
    h3_of_vt3 = {h3: vt3 - beta[2]}

    # ---- the Lyapunov function -------------------------------------------------------------
    p1 = 1 / (12 * kappa * k1)
    p2 = 1 / (6 * kappa * k2)
    p3 = (1 / (2 * delta) + 1 / (4 * kappa)) / gm3
    U_s = (zeta**2 + (x4 - alpha_s) ** 2 + p1 * z[0] ** 2 + p2 * z[1] ** 2 + p3 * z[2] ** 2) / 2
    trig = {
        sp.sin(tenth * x1): sp.Symbol("s01"),
        sp.cos(tenth * x1): sp.Symbol("c01"),
        sp.sin(x1): sp.Symbol("s1"),
        sp.cos(x1): sp.Symbol("c1_"),
    }

    # named expressions the numerical tests evaluate (functions of S, T, K, G)
    chk_rhs = rhs
    chk_v = v_s
    chk_alpha = alpha_s
    chk_da_x1, chk_da_x2, chk_da_x3, chk_da_h2, chk_da_vt3 = (
        d.subs(sub_vt3) for d in (a_x1, a_x2, a_x3, a_h2, a_vt3)
    )
    chk_psi3 = psi[2].subs(sub_vt3)
    chk_zeta = zeta
    chk_est = est
    chk_U = U_s
    chk_e4 = x4 - alpha_s
    return SimpleNamespace(**locals())


def free_of_trig(expr: Any) -> Any:
    """``expr`` with the trigonometric functions of x1 as independent symbols.

    Every derivative is taken already, so an identity in the symbols is one in x1.
    """
    return expr.subs(sym().trig)


def is_zero_rational(expr: Any) -> bool:
    """Exact test of a rational-function identity: the expanded numerator vanishes."""
    return sp.expand(sp.numer(sp.together(free_of_trig(expr)))) == 0


# --------------------------------------------------------------------------------------------
# the estimator and the z-equations
# --------------------------------------------------------------------------------------------


def test_estimator_is_the_general_update_law() -> None:
    """th_hat' = -(d beta/d x) f_hat - (d beta/d x4) v is the specification's estimator."""
    m = sym()
    assert is_zero(m.omega - m.omega_spec)


def test_z_equations_hold_for_any_v() -> None:
    m = sym()
    zdot = m.z.jacobian(m.S) * m.rhs_v  # v is a free symbol here
    assert is_zero(zdot[0] + 3 * m.k1 * m.x1**4 * m.z[0])
    assert is_zero(zdot[1] + 3 * m.k2 * m.x2**4 * m.z[1])
    assert is_zero(zdot[2] + m.gm3 * m.phi3**2 * m.z[2])
    # z3' does not contain v at all: d beta3/d x4 * v is cancelled by the estimator
    assert sp.expand(zdot[2]).coeff(m.v) == 0


def test_z3_equation_needs_the_v_term_of_the_estimator() -> None:
    """Without the -(gamma3 M0 x3^3/3) v term, z3' = (gamma3 M0 x3^3/3) v - gamma3 phi3^2 z3."""
    m = sym()
    rhs = m.rhs_v.copy()
    rhs[5] = -m.gm3 * m.phi3 * m.f_hat[2]
    z3dot = (m.z.jacobian(m.S) * rhs)[2]
    assert is_zero(z3dot + m.gm3 * m.phi3**2 * m.z[2] - m.gm3 * m.M0 * m.x3**3 * m.v / 3)


# --------------------------------------------------------------------------------------------
# anti-windup: x4 confined to [-u_max, u_max] by projecting v
# --------------------------------------------------------------------------------------------


#: The layer below the limit, a fraction of u_max (the core's AW_LAYER).
AW_LAYER = sp.Rational(1, 100)


def projected(x4: Any, v: Any, u_max: Any) -> Any:
    """The anti-windup's x4': v scaled by room/layer within the layer of width AW_LAYER*u_max
    below the limit v pushes towards (room: the distance to that limit), v elsewhere."""
    layer = AW_LAYER * u_max
    room = sp.Piecewise((u_max - x4, v > 0), (u_max + x4, True))
    return sp.Piecewise((v * room / layer, room < layer), (v, True))


def test_z_equations_hold_with_the_projected_input_rate() -> None:
    """x4' = sigma v (sigma = 1 inside the limit or inward, 0 where the projection holds x4),
    used both as x4' and in th3_hat's cancelling term: z3' = -gamma3 phi3^2 z3 on every piece,
    with phi3 = M0 x3^2 x4 the regressor of the voltage the plant receives (x4 itself)."""
    m = sym()
    sigma = sp.Symbol("sigma")
    for piece in (0, 1):
        zdot = m.z.jacobian(m.S) * m.loop(piece * m.v)
        assert is_zero(zdot[0] + 3 * m.k1 * m.x1**4 * m.z[0])
        assert is_zero(zdot[1] + 3 * m.k2 * m.x2**4 * m.z[1])
        assert is_zero(zdot[2] + m.gm3 * m.phi3**2 * m.z[2])
    # projecting x4' but keeping the unprojected v in th3_hat' breaks the identity by exactly
    # (gamma3 M0 x3^3/3)(sigma - 1) v: the estimator must see the x4' the state gets
    rhs = m.loop(sigma * m.v)
    rhs[5] = m.omega_spec[2]
    z3dot = (m.z.jacobian(m.S) * rhs)[2]
    residual = m.gm3 * m.M0 * m.x3**3 / 3 * (sigma - 1) * m.v
    assert is_zero(z3dot + m.gm3 * m.phi3**2 * m.z[2] - residual)


def test_projection_keeps_x4_within_the_limit() -> None:
    """At x4 = u_max the projected x4' is <= 0 and at x4 = -u_max it is >= 0, whatever v is
    (so |x4| <= u_max is invariant); it is continuous in x4 at the layer's edge and in v at 0,
    so an explicit step control sees no switch; away from the layer it is v itself; beyond the
    limit (an integration error) it points back."""
    v = sp.Symbol("v", real=True)
    um = sp.Symbol("u_max", positive=True)
    pos, neg = sp.Symbol("p", positive=True), sp.Symbol("q", negative=True)
    at_upper, at_lower = projected(um, v, um), projected(-um, v, um)
    assert at_upper.subs(v, pos) == 0 and sp.simplify(at_upper.subs(v, neg) - neg) == 0
    assert at_lower.subs(v, neg) == 0 and sp.simplify(at_lower.subs(v, pos) - pos) == 0
    inside = projected(um * sp.Rational(1, 3), v, um)
    assert is_zero(inside.subs(v, pos) - pos)
    assert is_zero(inside.subs(v, neg) - neg)
    # continuity: at the layer's inner edge both pieces give v, and v -> 0 gives 0 everywhere
    edge = um * (1 - AW_LAYER)
    assert is_zero((pos * (um - edge) / (AW_LAYER * um)) - pos)
    for x4 in (um, edge, um * sp.Rational(995, 1000), -um * sp.Rational(995, 1000)):
        assert sp.limit(projected(x4, v, um), v, 0, "+") == 0
        assert sp.limit(projected(x4, v, um), v, 0, "-") == 0
    # beyond the limit it points back, towards the limit
    assert sp.simplify(projected(2 * um, pos, um)) == -100 * pos
    assert sp.simplify(projected(-2 * um, neg, um)) == -100 * neg


def test_lyapunov_bound_holds_where_the_limit_is_not_active() -> None:
    """Where the projection passes v through, the closed loop is the unprojected one, so
    U' <= -(delta/2) zeta^2 - c4 e4^2 holds as derived (the sum of squares above); where it
    scales v by sigma = room/layer, U' gains e4 * (sigma - 1) * v from e4' and nothing else
    (z' does not change)."""
    m = sym()
    assert is_zero(projected(m.x4, m.v, sp.oo) - m.v)
    # with x4' scaled, z' is unchanged (shown above) and zeta' does not contain x4' at all
    zeta_dot_v = sp.expand(sum(m.zeta.diff(si) * ri for si, ri in zip(m.S, m.rhs_v)))
    assert zeta_dot_v.coeff(m.v) == 0


# --------------------------------------------------------------------------------------------
# alpha
# --------------------------------------------------------------------------------------------


def test_alpha_derived_from_the_zeta_requirement() -> None:
    """With exact estimates and x4 = alpha, zeta' = -(delta + kappa phi'^2) zeta."""
    m = sym()
    assert is_zero(m.dphi - m.dphi_spec)
    assert is_zero(m.alpha_derived - m.alpha)


def test_alpha_is_the_ii_law_without_damping_and_theta3_adaptation() -> None:
    m = sym()
    assert is_zero(m.alpha.subs({m.kappa: 0, m.vt3: m.h3}) - m.u_ii)


def test_alpha_along_the_loop_contains_no_v() -> None:
    """alpha depends on x4 and th3_hat only through vt3, and vt3' contains no v."""
    m = sym()
    grad = sp.Matrix([m.alpha_s]).jacobian(m.S)
    adot = (grad * m.rhs_v)[0]
    assert is_zero(adot.diff(m.v))


def test_alpha_dot_is_the_known_part_minus_the_psi_terms() -> None:
    """d/dt alpha(s) = alpha_dot_k - (psi1 l1 + psi2 l2 + psi3 l3), exactly, for any v."""
    m = sym()
    grad = sp.Matrix([m.alpha_s]).jacobian(m.S)
    adot = (grad * m.rhs_v)[0].subs(m.theta_of_z).subs(m.h3_of_vt3)
    target = m.alpha_dot_known - sum(p * q for p, q in zip(m.psi, m.ell))
    assert is_zero_rational(adot - target)


# --------------------------------------------------------------------------------------------
# the error system of the specification, section 2
# --------------------------------------------------------------------------------------------


def test_zeta_error_equation() -> None:
    m = sym()
    zeta_dot = sum(m.zeta.diff(si) * ri for si, ri in zip(m.S, m.rhs_v))
    zeta_dot = zeta_dot.subs(m.theta_of_z).subs(m.h3_of_vt3)
    spec = (
        -(m.delta + m.kappa * m.dphi_spec**2) * m.zeta
        - m.dphi_spec * m.ell[1]
        - m.ell[2]
        + m.M0 * m.gain * m.e4s
    )
    # an identity in x4 holds in particular at x4 = alpha + e4
    assert is_zero(free_of_trig((zeta_dot - spec).subs(m.x4, m.alpha + m.e4s)))


def test_v_derived_from_the_e4_requirement_and_the_e4_error_equation() -> None:
    """e4' = v - alpha_dot_k + sum psi_j l_j (previous test); asking for the specification's
    e4' = -c4 e4 - M0 g zeta - kappa e4 sum psi^2 + sum psi_j l_j determines v, and it is the
    specification's v.

    alpha_dot_k, psi_j, zeta, g and e4 enter the remaining algebra only as values, so they are
    symbols here; the previous tests tie them to the concrete loop.
    """
    m = sym()
    adk, ps1, ps2, ps3, zt, g, e4, ell1, ell2, ell3 = sp.symbols(
        "adk psi1 psi2 psi3 zeta g e4 l1 l2 l3", real=True
    )
    psis, ells = (ps1, ps2, ps3), (ell1, ell2, ell3)
    e4_dot = m.v - adk + sum(p * q for p, q in zip(psis, ells))
    target = (
        -m.c4 * e4
        - m.M0 * g * zt
        - m.kappa * e4 * sum(p**2 for p in psis)
        + sum(p * q for p, q in zip(psis, ells))
    )
    (v_derived,) = sp.solve(sp.Eq(e4_dot, target), m.v)
    v_spec = adk - m.c4 * e4 - m.M0 * g * zt - m.kappa * e4 * sum(p**2 for p in psis)
    assert sp.expand(v_derived - v_spec) == 0
    # and the concrete v is that expression of the concrete ingredients
    concrete = v_spec.subs(
        {adk: m.alpha_dot_known, ps1: m.psi[0], ps2: m.psi[1], ps3: m.psi[2]}
    ).subs({zt: m.zeta, g: m.gain, e4: m.e4})
    assert sp.expand(concrete - m.v_spec) == 0


# --------------------------------------------------------------------------------------------
# the Lyapunov function
# --------------------------------------------------------------------------------------------


def lyapunov_terms(p: tuple | None = None) -> tuple:
    """U' + (delta/2) zeta^2 + c4 e4^2 from the error system, and the squares it equals minus.

    zeta, e4, phi', psi_j, x1, x2, phi3 and z are independent symbols: U' is a polynomial in
    them once the error system (proved above) is substituted. ``p`` replaces the weights.
    """
    m = sym()
    zt, e4, dp, ph3 = sp.symbols("zeta e4 dphi phi3", real=True)
    psis = sp.symbols("psi1 psi2 psi3", real=True)
    g = sp.Symbol("g", positive=True)
    z1, z2, z3 = m.zs
    ells = (m.x1**2 * z1, m.x2**2 * z2, ph3 * z3)
    zeta_dot = -(m.delta + m.kappa * dp**2) * zt - dp * ells[1] - ells[2] + m.M0 * g * e4
    e4_dot = (
        -m.c4 * e4
        - m.M0 * g * zt
        - m.kappa * e4 * sum(p**2 for p in psis)
        + sum(p * q for p, q in zip(psis, ells))
    )
    z_dot = (-3 * m.k1 * m.x1**4 * z1, -3 * m.k2 * m.x2**4 * z2, -m.gm3 * ph3**2 * z3)
    p = (m.p1, m.p2, m.p3) if p is None else p
    u_dot = zt * zeta_dot + e4 * e4_dot + sum(pi * zi * zd for pi, zi, zd in zip(p, m.zs, z_dot))
    lhs = u_dot + m.delta / 2 * zt**2 + m.c4 * e4**2
    squares = (
        m.kappa * (dp * zt + ells[1] / (2 * m.kappa)) ** 2
        + m.delta / 2 * (zt + ells[2] / m.delta) ** 2
        + m.kappa * sum((e4 * pj - lj / (2 * m.kappa)) ** 2 for pj, lj in zip(psis, ells))
    )
    return lhs, squares, ells


def test_lyapunov_derivative_is_minus_a_sum_of_squares() -> None:
    """U' = -(delta/2) zeta^2 - c4 e4^2 - kappa (phi' zeta + l2/(2 kappa))^2
    - (delta/2) (zeta + l3/delta)^2 - kappa sum_j (e4 psi_j - l_j/(2 kappa))^2, exactly."""
    lhs, squares, _ = lyapunov_terms()
    assert sp.expand(lhs + squares) == 0


def test_lyapunov_weights_are_the_least_for_this_completion() -> None:
    """With any p_i scaled by (1 - eps), U' + (delta/2) zeta^2 + c4 e4^2 + squares is
    +eps p_i rate_i l_i^2 > 0: no smaller weight gives the bound where the squares vanish."""
    m = sym()
    rates = (3 * m.k1, 3 * m.k2, m.gm3)
    eps = sp.Symbol("eps", positive=True)
    for i in range(3):
        p = [m.p1, m.p2, m.p3]
        p[i] = (1 - eps) * p[i]
        lhs, squares, ells = lyapunov_terms(tuple(p))
        want = eps * (m.p1, m.p2, m.p3)[i] * rates[i] * ells[i] ** 2
        assert sp.expand(lhs + squares - want) == 0


# --------------------------------------------------------------------------------------------
# numerical checks of the concrete loop
# --------------------------------------------------------------------------------------------


def _args() -> tuple:
    m = sym()
    return (*m.S, *m.T, *m.K, *m.G)


def _gain_values(gains: Any) -> tuple:
    return (gains.delta, gains.k1, gains.k2, gains.gamma3, gains.kappa, gains.c4)


@functools.cache
def _udot_numeric() -> tuple:
    """Float64 evaluators of U' by the chain rule through the concrete closed loop."""
    m = sym()
    args = _args()
    grad = sp.lambdify(args, sp.Matrix([m.U_s]).jacobian(m.S), modules="numpy", cse=True)
    rhs = sp.lambdify(args, m.rhs, modules="numpy", cse=True)
    ze = sp.lambdify(args, [m.zeta, m.x4 - m.alpha_s], modules="numpy", cse=True)
    return grad, rhs, ze


def random_case(rng: np.random.Generator) -> tuple:
    """A random 7-state, true theta, plant and gains (estimated input gain >= 0.1)."""
    while True:
        s = random_state(rng, 1.5, 10.0)
        theta = random_theta(rng)
        plant = random_plant(rng, rm.Plant)
        gains = rm.IIExtGains(
            delta=rng.uniform(0.5, 3.0),
            k1=rng.uniform(0.3, 3.0),
            k2=rng.uniform(0.3, 3.0),
            gamma3=float(np.exp(rng.uniform(math.log(1e-3), 0.0))),
            kappa=float(np.exp(rng.uniform(math.log(1e-3), 0.0))),
            c4=rng.uniform(0.5, 5.0),
        )
        if rm.ii_ext_input_gain(s, plant, gains) >= 0.1:
            return s, theta, plant, gains


unit = st.floats(min_value=0.0, max_value=1.0, allow_nan=False)


@settings(max_examples=150, deadline=None)
@given(st.lists(unit, min_size=23, max_size=23))
def test_lyapunov_bound_at_random_states(u: list) -> None:
    """U' <= -(delta/2) zeta^2 - c4 e4^2, with U' from the gradient of U and the loop itself."""
    r = np.asarray(u)

    def lerp(i: int, lo: float, hi: float) -> float:
        return lo + (hi - lo) * float(r[i])

    s = [lerp(0, -1.5, 1.5), lerp(1, -1.5, 1.5), lerp(2, -1.5, 1.5)]
    s += [lerp(3, -1.0, 1.0), lerp(4, -1.0, 1.0), lerp(5, 0.0, 1.0), lerp(6, -10.0, 10.0)]
    theta = (lerp(7, -0.5, 0.5), lerp(8, -0.5, 0.5), lerp(9, 0.0, 1.0))
    plant = rm.Plant(
        D=lerp(10, 0.5, 2.0),
        M=lerp(11, 0.02, 0.2),
        B=lerp(12, 0.5, 2.0),
        Km=lerp(13, 5.0, 20.0),
        H=lerp(14, 0.2, 1.0),
        N=lerp(15, 5.0, 15.0),
    )
    gains = rm.IIExtGains(
        delta=lerp(16, 0.5, 3.0),
        k1=lerp(17, 0.3, 3.0),
        k2=lerp(18, 0.3, 3.0),
        gamma3=10.0 ** lerp(19, -3.0, 0.0),
        kappa=10.0 ** lerp(20, -3.0, 0.0),
        c4=lerp(21, 0.5, 5.0),
    )
    assume(rm.ii_ext_input_gain(s, plant, gains) > 0.05)
    grad_f, rhs_f, ze_f = _udot_numeric()
    args = (*s, *theta, *constants(plant), *_gain_values(gains))
    grad = np.asarray(grad_f(*args), float).ravel()
    rhs = np.asarray(rhs_f(*args), float).ravel()
    zeta, e4 = (float(v) for v in ze_f(*args))
    u_dot = float(grad @ rhs)
    bound = -gains.delta / 2 * zeta**2 - gains.c4 * e4**2
    scale = float(np.abs(grad) @ np.abs(rhs))  # the terms of U' before they cancel
    assert u_dot <= bound + 1e-10 * scale


# --------------------------------------------------------------------------------------------
# the NumPy reference against the exact derivation
# --------------------------------------------------------------------------------------------


@functools.cache
def exact_fn(name: str) -> Any:
    """A 50-digit evaluator of a named expression of ``sym()`` (``mag_`` + name: its scale)."""
    return evaluator(sym(), name, _args())


def exact(name: str, s, theta, plant, gains) -> np.ndarray:
    vals = (*s, *theta, *constants(plant), *_gain_values(gains))
    return evaluate(exact_fn(name), vals)


def check(got, name: str, s, theta, plant, gains, rtol: float = RTOL) -> None:
    want = exact(name, s, theta, plant, gains)
    mag = exact("mag_" + name, s, theta, plant, gains)
    assert_rel(got, want, mag, rtol=rtol, what=name)


def ref_cases(n: int, seed: int) -> list:
    rng = np.random.default_rng(seed)
    return [random_case(rng) for _ in range(n)]


def test_reference_terms_match_sympy() -> None:
    for s, theta, plant, gains in ref_cases(25, seed=301):
        tm = rm.ii_ext_terms(s, plant, gains)
        check(tm.alpha, "chk_alpha", s, theta, plant, gains)
        for d, name in zip(tm.dalpha, ("x1", "x2", "x3", "h2", "vt3")):
            check(d, "chk_da_" + name, s, theta, plant, gains)
        check(tm.psi[2], "chk_psi3", s, theta, plant, gains)
        check(tm.zeta, "chk_zeta", s, theta, plant, gains)
        check(tm.e4, "chk_e4", s, theta, plant, gains)
        check(tm.v, "chk_v", s, theta, plant, gains)
        check(rm.ii_ext_estimates(s, plant, gains), "chk_est", s, theta, plant, gains)
        alpha = rm.ii_ext_alpha(s[:3], s[4], tm.est[2], plant, gains)
        check(alpha, "chk_alpha", s, theta, plant, gains)


def test_reference_rhs_and_lyapunov_match_sympy() -> None:
    for s, theta, plant, gains in ref_cases(25, seed=302):
        check(rm.rhs(s, theta, "ii_ext", plant, gains), "chk_rhs", s, theta, plant, gains)
        check(rm.rhs_ii_ext(0.0, s, theta, plant, gains), "chk_rhs", s, theta, plant, gains)
        check(rm.lyapunov(s, theta, "ii_ext", plant, gains), "chk_U", s, theta, plant, gains)
        z = rm.ii_ext_z(s, theta, plant, gains)
        check(z + np.asarray(theta), "chk_est", s, theta, plant, gains)
        assert rm.control(s, "ii_ext", plant, gains) == s[6]
        err = rm.estimation_error(s, theta, "ii_ext", gains, plant)
        assert err == pytest.approx(float(np.linalg.norm(z)), rel=1e-15)


def test_reference_weights() -> None:
    g = rm.IIExtGains(delta=2.0, k1=0.5, k2=4.0, gamma3=0.2, kappa=0.1, c4=1.0)
    p1, p2, p3 = rm.ii_ext_weights(g)
    assert p1 == pytest.approx(1.0 / (12 * 0.1 * 0.5))
    assert p2 == pytest.approx(1.0 / (6 * 0.1 * 4.0))
    assert p3 == pytest.approx((1.0 / 4.0 + 1.0 / 0.4) / 0.2)


# --------------------------------------------------------------------------------------------
# the initial input x4(0)
# --------------------------------------------------------------------------------------------


def test_initial_input_root_symbolic() -> None:
    """2n/(b + sqrt(b^2 + 4an)) solves a x^2 + b x - n = 0 and tends to n/b as a -> 0."""
    a, n = sp.symbols("a n", real=True)
    b = sp.Symbol("b", positive=True)
    root = 2 * n / (b + sp.sqrt(b**2 + 4 * a * n))
    assert is_zero(sp.expand(a * root**2 + b * root - n))
    assert sp.limit(root, a, 0) == n / b


def test_initial_input_zeroes_e4() -> None:
    rng = np.random.default_rng(303)
    done = 0
    for s, theta, plant, gains in ref_cases(60, seed=304):
        x0 = s[:3].copy()
        if rng.uniform() < 0.3:
            x0[2] = 0.0
        th0 = s[3:6]
        try:
            x4 = rm.ii_ext_initial_input(x0, th0, plant, gains)
        except ValueError:
            continue  # no real root for this draw (see the dedicated test)
        s0 = np.concatenate([x0, th0, [x4]])
        # e4(0) = x4 - alpha(s0) against the exact alpha at the same state
        alpha = exact("chk_alpha", s0, theta, plant, gains)[0]
        mag = exact("mag_chk_alpha", s0, theta, plant, gains)[0]
        assert abs(x4 - alpha) <= 1e-12 * max(abs(alpha), mag, 1.0)
        assert abs(rm.ii_ext_terms(s0, plant, gains).e4) <= 1e-11 * max(mag, 1.0)
        done += 1
    assert done >= 40


def test_initial_input_is_the_static_law_when_x3_is_zero() -> None:
    g = rm.IIExtGains(gamma3=0.5)
    x0, th0 = (0.4, -0.3, 0.0), (0.1, 0.2, 0.3)
    x4 = rm.ii_ext_initial_input(x0, th0, None, g)
    assert x4 == rm.ii_ext_alpha(x0, th0[1], th0[2], None, g)


def test_initial_input_tends_to_the_static_law() -> None:
    x0, th0 = (0.4, -0.3, 0.7), (0.1, 0.2, 0.3)
    static = rm.ii_ext_alpha(x0, th0[1], th0[2], None, rm.IIExtGains(kappa=0.01))
    prev = math.inf
    for gm3 in (1e-2, 1e-4, 1e-6, 1e-8, 1e-12, 1e-300, 0.0):
        x4 = rm.ii_ext_initial_input(x0, th0, None, rm.IIExtGains(gamma3=gm3, kappa=0.01))
        assert math.isfinite(x4)
        gap = abs(x4 - static)
        assert gap <= prev
        prev = gap
    assert prev == 0.0
    # a leading coefficient that underflows (tiny x3) is the static law, not a division by zero
    x0_tiny = (0.4, -0.3, 1e-80)
    x4 = rm.ii_ext_initial_input(x0_tiny, th0, None, rm.IIExtGains(gamma3=1.0))
    assert x4 == pytest.approx(rm.ii_ext_alpha(x0_tiny, th0[1], th0[2]), rel=1e-15)


def test_initial_input_without_real_root_raises() -> None:
    """b^2 + 4 a n < 0: x3 > 0 makes a > 0, and x2 < 0 a large negative n (Km0 x2)."""
    g = rm.IIExtGains(gamma3=1.0)
    x0, th0 = (0.0, -0.5, 1.0), (0.0, 0.0, 0.0)
    k = rm.consts(None)
    n = rm.ii_ext_alpha(x0, th0[1], th0[2], None, g) * k.M0
    a = g.gamma3 * k.M0**2 * x0[2] ** 5 / 3
    assert k.M0**2 + 4 * a * n < 0  # the premise of this test
    with pytest.raises(ValueError, match="no real initial input"):
        rm.ii_ext_initial_input(x0, th0, None, g)


# --------------------------------------------------------------------------------------------
# the module's dispatchers and a reference trajectory
# --------------------------------------------------------------------------------------------


def test_dispatch_lists() -> None:
    assert "ii_ext" not in rm.CONTROLLERS  # the core-versus-reference tests iterate over these
    assert rm.CONTROLLERS_EXT == (*rm.CONTROLLERS, "ii_ext")
    assert isinstance(rm.default_gains("ii_ext"), rm.IIExtGains)
    assert rm.state_size("ii_ext") == 7
    assert all(rm.state_size(c) == 6 for c in rm.CONTROLLERS)


def test_reference_trajectory_scenario_b() -> None:
    """Scenario B: "ii" escapes, "ii_ext" learns theta3; U, |z_i| nonincreasing."""
    theta, x0 = (0.1, 0.2, 0.3), (0.5, 0.0, 0.0)
    assert rm.simulate("ii", theta, x0, t_final=2.0, rtol=1e-9, atol=1e-12).status != "ok"
    te = np.linspace(0.0, 10.0, 401)
    ref = rm.simulate("ii_ext", theta, x0, t_final=10.0, t_eval=te, rtol=1e-10, atol=1e-12)
    assert ref.status == "ok"
    assert ref.states.shape == (te.size, 7)
    s0 = ref.states[0]
    assert abs(rm.ii_ext_terms(s0).e4) < 1e-12
    U = np.array([rm.lyapunov(row, theta, "ii_ext") for row in ref.states])
    z = np.array([rm.ii_ext_z(row, theta) for row in ref.states])
    assert np.all(np.diff(U) <= 1e-7 * U[0])
    assert np.all(np.diff(np.abs(z), axis=0) <= 1e-8)
    assert abs(z[-1, 2]) < 1e-3  # theta3 learned
    assert abs(ref.state_end[0]) < 0.01
    assert np.allclose(ref.u(te[:5]), ref.states[:5, 6])


def test_input_gain_at_least_one_needs_vt3_at_start_nonnegative() -> None:
    """The specification's section 2 says th3 >= 0 and th3_hat(0) >= 0 give 1 + vt3 x3^2 >= 1.

    vt3 stays between theta3 and vt3(0), and vt3(0) = th3_hat(0) + gamma3 M0 x3(0)^3 x4(0)/3,
    which is negative for this start with th3_hat(0) = 0 (x3(0) > 0, x4(0) < 0): the premise
    that holds is vt3(0) >= 0 (true whenever x3(0) = 0, as in the default sweep box).
    """
    g = rm.IIExtGains(gamma3=0.01)
    x0, th0 = (0.0, -0.5, 0.5), (0.0, 0.0, 0.0)
    x4 = rm.ii_ext_initial_input(x0, th0, None, g)
    s0 = np.array([*x0, *th0, x4])
    assert x4 < 0.0
    assert rm.ii_ext_estimates(s0, None, g)[2] < 0.0
    assert rm.ii_ext_input_gain(s0, None, g) < 1.0
    assert abs(rm.ii_ext_terms(s0, None, g).e4) < 1e-12


# --------------------------------------------------------------------------------------------
# the compiled core against the exact derivation
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def im() -> Any:
    """The installed package (these tests skip without it)."""
    return pytest.importorskip("ii_manip")


def _core_params(im: Any, plant: Any, gains: Any) -> tuple:
    p = im.PlantParams(D=plant.D, M=plant.M, B=plant.B, Km=plant.Km, H=plant.H, N=plant.N)
    g = im.IIExtGains(
        delta=gains.delta,
        k1=gains.k1,
        k2=gains.k2,
        gamma3=gains.gamma3,
        kappa=gains.kappa,
        c4=gains.c4,
    )
    return p, g


def test_core_rhs_control_and_lyapunov_match_sympy(im: Any) -> None:
    """The core's 7-state right-hand side (plant, estimator and v), u = x4 and U, at random
    states, plants and gains, against the exact derivation."""
    for s, theta, plant, gains in ref_cases(40, seed=311):
        p, g = _core_params(im, plant, gains)
        kw = {"controller": "ii_ext", "plant": p, "gains": g}
        check(im.closed_loop_rhs(s, theta, **kw), "chk_rhs", s, theta, plant, gains)
        check(im.lyapunov(s, theta, **kw), "chk_U", s, theta, plant, gains)
        assert im.control(s, **kw) == s[6]


def test_core_initial_input_matches_the_reference(im: Any) -> None:
    for s, _theta, plant, gains in ref_cases(25, seed=312):
        p, g = _core_params(im, plant, gains)
        try:
            want = rm.ii_ext_initial_input(s[:3], s[3:6], plant, gains)
        except ValueError:
            continue  # singular gain or no real root: see test_ii_ext.py
        got = im.initial_state(s[:3], s[3:6], controller="ii_ext", plant=p, gains=g)
        assert np.array_equal(got[:6], np.asarray(s[:6], float))
        assert got[6] == pytest.approx(want, rel=1e-12, abs=1e-13)
