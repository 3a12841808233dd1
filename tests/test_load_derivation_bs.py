"""Symbolic derivation of backstepping's load-torque estimate ("bs" with ``gamma_load > 0``).

A constant load torque d0 (N m) enters x2' with the regressor D0: one more unknown of step 2 of
the tuning-function design (Krstic, Kanellakopoulos, Kokotovic 1995, ch. 4), with the parameter
vector (theta1, theta2, theta3, d0) and Gamma = diag(gamma1, gamma2, gamma3, gamma_load):

- w2 = (-d alpha1/dx1 * phi1, phi2, 0, D0), tau2 = tau1 + w2 z2;
- alpha2 = [-z1 - c2 z2 - g2 + d alpha1/dx1 (x2 + g1) - w2^T th_hat + d alpha1/d th_hat Gamma
  tau2] / D0 (so d alpha2 / d d_hat = -1);
- w3 = (-d alpha2/dx1 phi1, -d alpha2/dx2 phi2, M0 x3^2 u, -d alpha2/dx2 D0), tau3 = tau2 + w3 z3,
  v as for "bs" with these w3, tau3; the update th_hat' = Gamma tau3, d_hat' = gamma_load tau3[4].

SymPy proves V_bs' = -c1 z1^2 - c2 z2^2 - c3 z3^2 for
V_bs = (z1^2 + z2^2 + z3^2)/2 + sum (theta_i - th_hat_i)^2/(2 gamma_i)
       + (d0 - d_hat)^2/(2 gamma_load)
(projection inactive), that without the load the design is "bs", and checks the compiled core
against the exact (50-digit) expressions.
"""

from __future__ import annotations

import functools
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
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
from test_sympy_derivation import sym as bs_sym

RTOL = 1e-11


@functools.cache
def sym() -> SimpleNamespace:
    x1, x2, x3 = X = sp.symbols("x1 x2 x3", real=True)
    h1, h2, h3, h4 = H = sp.symbols("h1 h2 h3 h4", real=True)  # h4 = d_hat
    t1, t2, t3 = T = sp.symbols("t1 t2 t3", real=True)
    d0 = sp.Symbol("d0", real=True)
    u = sp.Symbol("u", real=True)
    D0, B0, N0, M0, Km0, H0 = K = sp.symbols("D0 B0 N0 M0 Km0 H0", positive=True)
    G = sp.symbols("c1 c2 c3 gamma1 gamma2 gamma3 gamma_load", positive=True)
    c1, c2, c3, gm1, gm2, gm3, gml = G
    tenth, fifth = sp.Rational(1, 10), sp.Rational(1, 5)
    S = (*X, h1, h2, h3, h4)
    Gam = sp.diag(gm1, gm2, gm3, gml)
    hh = sp.Matrix(H)
    phi1, phi2 = x1**2, x2**2
    g1 = fifth * sp.sin(tenth * x1)
    g2 = -B0 * x2 - N0 * sp.sin(x1)
    g3 = -Km0 * x2 - H0 * x3

    def plant(uu: Any) -> sp.Matrix:
        return sp.Matrix(
            [
                x2 + t1 * phi1 + g1,
                D0 * x3 + t2 * phi2 + g2 + D0 * d0,
                M0 * (1 + t3 * x3**2) * uu + g3,
            ]
        )

    def dth(e: Any) -> sp.Matrix:
        return sp.Matrix([[e.diff(h) for h in H]])

    z1 = x1
    alpha1 = -c1 * z1 - g1 - h1 * phi1
    tau1 = sp.Matrix([phi1 * z1, 0, 0, 0])
    z2 = x2 - alpha1
    w2 = sp.Matrix([-alpha1.diff(x1) * phi1, phi2, 0, D0])
    tau2 = tau1 + w2 * z2
    alpha2 = (
        -z1
        - c2 * z2
        - g2
        + alpha1.diff(x1) * (x2 + g1)
        - (w2.T * hh)[0]
        + (dth(alpha1) * Gam * tau2)[0]
    ) / D0
    z3 = x3 - alpha2
    w3 = sp.Matrix(
        [-alpha2.diff(x1) * phi1, -alpha2.diff(x2) * phi2, M0 * x3**2 * u, -alpha2.diff(x2) * D0]
    )
    tau3 = tau2 + w3 * z3
    v = (
        -D0 * z2
        - c3 * z3
        - g3
        + alpha2.diff(x1) * (x2 + g1)
        + alpha2.diff(x2) * (D0 * x3 + g2)
        - (w3[0] * h1 + w3[1] * h2 + w3[3] * h4)
        + (dth(alpha2) * Gam * tau3)[0]
        + z2 * (dth(alpha1) * Gam * w3)[0]
    )
    u_law = v / (M0 * (1 + h3 * x3**2))
    upd = Gam * tau3
    rhs_u = sp.Matrix.vstack(plant(u), upd)
    rhs = rhs_u.subs(u, u_law)
    V = (z1**2 + z2**2 + z3**2) / 2 + sum((T[i] - H[i]) ** 2 / (2 * G[3 + i]) for i in range(3))
    V = V + (d0 - h4) ** 2 / (2 * gml)
    return SimpleNamespace(**locals())


def _trig_as_symbols(expr: Any) -> Any:
    """``expr`` with x1's sines and cosines as symbols of their own."""
    m = sym()
    trig = {
        sp.sin(m.tenth * m.x1): sp.Symbol("s01"),
        sp.cos(m.tenth * m.x1): sp.Symbol("c01"),
        sp.sin(m.x1): sp.Symbol("s1"),
        sp.cos(m.x1): sp.Symbol("c1_"),
    }
    return expr.subs(trig)


def _zero(expr: Any) -> bool:
    """Exact test of a rational identity in x1's sines and cosines as symbols."""
    return sp.expand(sp.numer(sp.together(_trig_as_symbols(expr)))) == 0


def _laurent_zero(expr: Any) -> bool:
    """Exact test of an identity whose denominators are all monomials (a Laurent polynomial
    in the symbols and x1's sines and cosines): expanding it gives its canonical form."""
    return sp.expand(_trig_as_symbols(expr)) == 0


def test_alpha2_falls_by_one_with_the_load_estimate() -> None:
    m = sym()
    assert is_zero(m.alpha2.diff(m.h4) + 1)
    assert m.alpha1.diff(m.h4) == 0


def test_the_input_never_enters_v() -> None:
    """alpha1, alpha2 have no th_hat3: the u in w3[3], tau3[3] drops out of v."""
    m = sym()
    assert is_zero(m.v.diff(m.u))


def test_lyapunov_derivative_is_minus_the_c_terms() -> None:
    m = sym()
    grad = sp.Matrix([m.V]).jacobian(m.S)
    v_dot = (grad * m.rhs_u)[0]
    want = -m.c1 * m.z1**2 - m.c2 * m.z2**2 - m.c3 * m.z3**2
    # V' is affine in u: V' = a + b u. With u = v / (M0 (1 + h3 x3^2)) the identity
    # V' = want is (a - want) M0 (1 + h3 x3^2) + b v = 0, a Laurent polynomial (the other
    # denominators are monomials in D0 and the gammas), so expanding it decides it exactly
    # without bringing the whole expression over one denominator.
    a, b = v_dot.subs(m.u, 0), v_dot.diff(m.u)
    assert b.diff(m.u) == 0
    assert _laurent_zero((a - want) * m.M0 * (1 + m.h3 * m.x3**2) + b * m.v)


def test_without_the_load_it_is_bs() -> None:
    m = sym()
    b = bs_sym()
    off = {m.h4: 0, m.d0: 0, m.gml: 0}
    assert is_zero(m.u_law.subs(off) - b.u_bs)
    assert is_zero(m.upd[:3, 0].subs(off) - b.Gam * b.tau3_bs)


# --------------------------------------------------------------------------------------------
# the compiled core against the exact expressions
# --------------------------------------------------------------------------------------------


@functools.cache
def _fn(name: str) -> Any:
    m = sym()
    return evaluator(m, name, (*m.S, *m.T, m.d0, *m.K, *m.G))


def _exact(name: str, s, theta, d0, plant, g) -> np.ndarray:
    gv = (*g.c, *g.gamma, g.gamma_load)
    vals = (*s, *theta, d0, *constants(plant), *gv)
    return evaluate(_fn(name), vals)


@pytest.fixture(scope="module")
def im() -> Any:
    return pytest.importorskip("ii_manip")


def test_core_matches_sympy(im: Any) -> None:
    rng = np.random.default_rng(31)
    for _ in range(25):
        s = random_state(rng, 1.5, 2.0)
        theta = random_theta(rng)
        plant = random_plant(rng, im.PlantParams)
        # theta3_min below th_hat3: the projection is inactive
        g = im.BSGains(
            c=tuple(rng.uniform(0.5, 3.0, 3)),
            gamma=tuple(rng.uniform(0.3, 3.0, 3)),
            theta3_min=-1.0,
            gamma_load=float(rng.uniform(0.1, 5.0)),
        )
        d0 = float(rng.uniform(-2.0, 2.0))
        ds = im.closed_loop_rhs(s, theta, controller="bs", plant=plant, gains=g)
        ds[1] += plant.D0 * d0
        want = _exact("rhs", s, theta, d0, plant, g)
        assert_rel(ds, want, _exact("mag_rhs", s, theta, d0, plant, g), rtol=RTOL, what="rhs")
        got_v = im.lyapunov(s, theta, controller="bs", plant=plant, gains=g, disturbance=(d0, 0, 0))
        assert got_v == pytest.approx(_exact("V", s, theta, d0, plant, g)[0], rel=1e-11)
        assert im.load_estimate(s, controller="bs", gains=g) == s[6]
