"""Symbolic derivation of the load-torque estimate of "ii" (``IIGains(k_load > 0)``).

A constant load torque d0 (N m) enters x2' = D0*x3 + theta2*x2^2 - B0*x2 - N0*sin(x1) + D0*d0
as one more unknown constant with the regressor D0. I&I estimates it as theta2 is estimated:
vt4 = th4_hat + beta4(x2), beta4 = k*x2, th4_hat' = -beta4'(x2)*f2_hat with f2_hat the plant's
x2' at the estimates (vt2, vt4). The manifold x3 = -(x2^2*vt2 + D0*vt4)/D0 cancels the
estimated theta2 and load terms, so zeta = x3 + x2^2*vt2/D0 + vt4, and the law is the "ii" law
with this zeta and f2_hat.

SymPy proves here, as exact identities, for any input u and a constant load:

- the estimator is the general I&I update law omega4 = -d beta4/dx * f_hat;
- z1' = -3 k1 x1^4 z1, z2' = -3 k2 x2^2 (x2^2 z2 + D0 z4), z3' = 0, z4' = -k (x2^2 z2 + D0 z4);
- V = z1^2/2 + z2^2/(6 k2) + z3^2/2 + D0 z4^2/(2 k) has V' = -3 k1 x1^4 z1^2 - (x2^2 z2 + D0 z4)^2;
- the law follows from zeta' = -delta zeta with the estimates exact, and with any estimation
  error zeta' = -delta zeta + (terms that vanish at z = 0);
- with k = 0 and th4_hat = 0 everything is the "ii" design;

and then checks the compiled core and the NumPy reference against the exact expressions.
"""

from __future__ import annotations

import functools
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
from symbolic import is_zero

RTOL = 1e-12


@functools.cache
def sym() -> SimpleNamespace:
    x1, x2, x3 = X = sp.symbols("x1 x2 x3", real=True)
    h1, h2, h3, h4 = H = sp.symbols("h1 h2 h3 h4", real=True)  # theta_hat, th4_hat last
    t1, t2, t3 = T = sp.symbols("t1 t2 t3", real=True)  # true theta
    d0 = sp.Symbol("d0", real=True)  # true constant load, N m
    u = sp.Symbol("u", real=True)
    D0, B0, N0, M0, Km0, H0 = K = sp.symbols("D0 B0 N0 M0 Km0 H0", positive=True)
    delta, k1, k2, kl = G = sp.symbols("delta k1 k2 k_load", positive=True)
    tenth, fifth = sp.Rational(1, 10), sp.Rational(1, 5)
    S = (*X, *H)

    def plant(theta: Any, load: Any, uu: Any) -> sp.Matrix:
        return sp.Matrix(
            [
                x2 + theta[0] * x1**2 + fifth * sp.sin(tenth * x1),
                D0 * x3 + theta[1] * x2**2 - B0 * x2 - N0 * sp.sin(x1) + D0 * load,
                M0 * (1 + theta[2] * x3**2) * uu - Km0 * x2 - H0 * x3,
            ]
        )

    beta = sp.Matrix([k1 * x1**3, k2 * x2**3, 0, kl * x2])
    est = sp.Matrix(H) + beta  # (vt1, vt2, vt3 = th3_hat, vt4)
    f_hat = plant(est[:3], est[3], u)
    omega = sp.Matrix(
        [-beta[i].diff(x1) * f_hat[0] - beta[i].diff(x2) * f_hat[1] for i in range(4)]
    )
    f2h = f_hat[1]
    omega_spec = sp.Matrix([-3 * k1 * x1**2 * f_hat[0], -3 * k2 * x2**2 * f2h, 0, -kl * f2h])
    zeta = x3 + x2**2 * est[1] / D0 + est[3]
    gain_hat = M0 * (1 + h3 * x3**2)
    u_spec = (
        -delta * zeta + Km0 * x2 + H0 * x3 - (2 / D0) * x2 * (h2 + k2 * x2**3) * f2h
    ) / gain_hat

    def along(expr: Any, theta: Any, load: Any, uu: Any) -> Any:
        """d/dt of ``expr`` along the closed loop (true plant ``theta``, ``load``; input uu)."""
        xdot = plant(theta, load, uu)
        om = omega_spec.subs(u, uu)
        return sum(expr.diff(X[i]) * xdot[i] for i in range(3)) + sum(
            expr.diff(H[i]) * om[i] for i in range(4)
        )

    # estimation errors; the true parameters written as estimates minus errors
    zs = sp.symbols("z1 z2 z3 z4", real=True)
    z_expr = [est[i] - T[i] for i in range(3)] + [est[3] - d0]
    truth = {t1: est[0] - zs[0], t2: est[1] - zs[1], t3: est[2] - zs[2], d0: est[3] - zs[3]}
    common = x2**2 * zs[1] + D0 * zs[3]
    V = (
        z_expr[0] ** 2 / 2
        + z_expr[1] ** 2 / (6 * k2)
        + z_expr[2] ** 2 / 2
        + D0 * z_expr[3] ** 2 / (2 * kl)
    )
    rhs_spec = sp.Matrix.vstack(plant(T, d0, u_spec), omega_spec.subs(u, u_spec))
    return SimpleNamespace(**locals())


def _in_z(m: SimpleNamespace, expr: Any) -> Any:
    """``expr`` with the true parameters written as estimates minus errors."""
    return sp.expand(expr.subs(m.truth))


def test_estimator_is_the_general_update_law() -> None:
    m = sym()
    assert is_zero(m.omega - m.omega_spec)


def test_z_equations_hold_for_any_input() -> None:
    m = sym()
    want = [
        -3 * m.k1 * m.x1**4 * m.zs[0],
        -3 * m.k2 * m.x2**2 * m.common,
        0,
        -m.kl * m.common,
    ]
    for i in range(4):
        got = _in_z(m, m.along(m.z_expr[i], m.T, m.d0, m.u))
        assert is_zero(got - sp.expand(want[i])), f"z{i + 1}'"


def test_lyapunov_derivative_is_minus_a_square() -> None:
    m = sym()
    v_dot = _in_z(m, m.along(m.V, m.T, m.d0, m.u))
    want = -3 * m.k1 * m.x1**4 * m.zs[0] ** 2 - m.common**2
    assert is_zero(v_dot - sp.expand(want))


def test_law_from_the_zeta_requirement() -> None:
    m = sym()
    exact = {m.t1: m.est[0], m.t2: m.est[1], m.t3: m.est[2], m.d0: m.est[3]}
    z_dot = m.along(m.zeta, [m.est[0], m.est[1], m.est[2]], m.est[3], m.u).subs(exact)
    (derived,) = sp.solve(sp.Eq(z_dot, -m.delta * m.zeta), m.u)
    assert is_zero(derived - m.u_spec)


def test_zeta_error_terms_vanish_with_the_estimation_errors() -> None:
    m = sym()
    residual = _in_z(m, m.along(m.zeta, m.T, m.d0, m.u_spec) + m.delta * m.zeta)
    at_zero = residual.subs({z: 0 for z in m.zs})
    assert is_zero(at_zero)
    # the terms: the theta3 mismatch of the input, and the z2, z4 terms of vt2' and vt4'
    vt2 = m.est[1]
    want = (
        -m.M0 * m.x3**2 * m.zs[2] * m.u_spec
        - 2 * m.x2 * vt2 * m.common / m.D0
        - 3 * m.k2 * m.x2**4 * m.common / m.D0
        - m.kl * m.common
    )
    assert is_zero(residual - sp.expand(want))


def test_without_the_load_estimate_it_is_the_ii_design() -> None:
    m = sym()
    off = {m.kl: 0, m.h4: 0, m.d0: 0}
    u_ii = (
        -m.delta * (m.x3 + m.x2**2 * (m.h2 + m.k2 * m.x2**3) / m.D0)
        + m.Km0 * m.x2
        + m.H0 * m.x3
        - (2 / m.D0) * m.x2 * (m.h2 + m.k2 * m.x2**3) * m.f2h.subs(off)
    ) / m.gain_hat
    assert is_zero(m.u_spec.subs(off) - u_ii)
    assert m.omega_spec.subs(off)[3] == 0


# --------------------------------------------------------------------------------------------
# Numbers: the core and the reference against the exact expressions
# --------------------------------------------------------------------------------------------


@functools.cache
def _fn(name: str) -> Any:
    m = sym()
    return evaluator(m, name, (*m.S, *m.T, m.d0, *m.K, *m.G))


def _exact(name: str, s, theta, d0, plant, gains) -> np.ndarray:
    vals = (*s, *theta, d0, *constants(plant), gains.delta, gains.k1, gains.k2, gains.k_load)
    return evaluate(_fn(name), vals)


def _check(got, name, s, theta, d0, plant, gains, what) -> None:
    want = _exact(name, s, theta, d0, plant, gains)
    mag = _exact("mag_" + name, s, theta, d0, plant, gains)
    assert_rel(got, want, mag, rtol=RTOL, what=what)


def _cases(n: int, seed: int, plant_cls, gains_cls) -> list:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        s = random_state(rng, 1.5, 2.0)
        theta = random_theta(rng)
        plant = random_plant(rng, plant_cls)
        gains = gains_cls(
            delta=rng.uniform(0.5, 3.0),
            k1=rng.uniform(0.3, 3.0),
            k2=rng.uniform(0.3, 3.0),
            k_load=rng.uniform(0.1, 5.0),
        )
        out.append((s, theta, float(rng.uniform(-2.0, 2.0)), plant, gains))
    return out


def test_reference_matches_sympy() -> None:
    for s, theta, d0, plant, gains in _cases(30, 7, rm.Plant, rm.IIGains):
        u = rm.control_ii(s, plant, gains)
        _check(u, "u_spec", s, theta, d0, plant, gains, "u")
        cond = rm.Conditions(disturbance=(d0, 0.0, 0.0))
        ds, _, _ = rm.rhs_conditions(0.0, s, theta, "ii", plant, gains, cond)
        _check(ds, "rhs_spec", s, theta, d0, plant, gains, "rhs")
        v = rm.lyapunov_ii(s, theta, gains, plant=plant, d0=d0)
        _check(v, "V", s, theta, d0, plant, gains, "V")


@pytest.fixture(scope="module")
def im() -> Any:
    return pytest.importorskip("ii_manip")


def test_core_matches_sympy(im: Any) -> None:
    for s, theta, d0, plant, gains in _cases(30, 8, im.PlantParams, im.IIGains):
        u = im.control(s, controller="ii", plant=plant, gains=gains)
        _check(u, "u_spec", s, theta, d0, plant, gains, "u")
        # the core's right-hand side at no load; the load adds D0*d0 to x2' only
        ds = im.closed_loop_rhs(s, theta, controller="ii", plant=plant, gains=gains)
        ds[1] += plant.D0 * d0
        _check(ds, "rhs_spec", s, theta, d0, plant, gains, "rhs")
        v = im.lyapunov(s, theta, controller="ii", plant=plant, gains=gains, disturbance=(d0, 0, 0))
        _check(v, "V", s, theta, d0, plant, gains, "V")
