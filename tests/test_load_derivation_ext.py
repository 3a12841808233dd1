"""Symbolic derivation of the load-torque estimate of "ii_ext" (``IIExtGains(k_load > 0)``).

The state is s = (x1, x2, x3, th1_hat, th2_hat, th3_hat, x4, th4_hat): "ii_ext"'s, then the load
estimator's state. As for "ii" (tests/test_load_derivation.py), vt4 = th4_hat + k*x2 estimates a
constant load d0 (regressor D0 in x2'), th4_hat' = -k*f2_hat with f2_hat = ... + D0*vt4, and
zeta = x3 + x2^2*vt2/D0 + vt4. With w = x2^2*z2 + D0*z4 (z4 = vt4 - d0), z2' = -3 k2 x2^2 w and
z4' = -k w, and w takes the place of l2 = x2^2*z2 in "ii_ext"'s error system
(tests/test_ii_ext_derivation.py): phi' = d zeta/d x2 gains k, alpha depends on th4_hat through
vt4, and the weight of z4^2/2 in U is p4 = D0/(2 kappa k), so that U' is -(delta/2) zeta^2 -
c4 e4^2 minus the same sum of squares. SymPy proves these identities, and the compiled core is
checked against the exact (50-digit) expressions.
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

RTOL = 1e-11


@functools.cache
def sym() -> SimpleNamespace:
    x1, x2, x3 = X = sp.symbols("x1 x2 x3", real=True)
    h1, h2, h3 = H = sp.symbols("h1 h2 h3", real=True)
    x4, h4 = sp.symbols("x4 h4", real=True)
    t1, t2, t3 = T = sp.symbols("t1 t2 t3", real=True)
    d0 = sp.Symbol("d0", real=True)
    v = sp.Symbol("v", real=True)
    vt3 = sp.Symbol("vt3", real=True)
    D0, B0, N0, M0, Km0, H0 = K = sp.symbols("D0 B0 N0 M0 Km0 H0", positive=True)
    G = sp.symbols("delta k1 k2 gamma3 kappa c4 k_load", positive=True)
    delta, k1, k2, gm3, kappa, c4, kl = G
    zs = sp.symbols("z1 z2 z3 z4", real=True)
    e4s = sp.Symbol("e4", real=True)
    tenth, fifth = sp.Rational(1, 10), sp.Rational(1, 5)
    S = (*X, *H, x4, h4)

    def plant(theta: Any, load: Any, uu: Any) -> sp.Matrix:
        return sp.Matrix(
            [
                x2 + theta[0] * x1**2 + fifth * sp.sin(tenth * x1),
                D0 * x3 + theta[1] * x2**2 - B0 * x2 - N0 * sp.sin(x1) + D0 * load,
                M0 * (1 + theta[2] * x3**2) * uu - Km0 * x2 - H0 * x3,
            ]
        )

    beta3 = gm3 * M0 * x3**3 * x4 / 3
    vt = [h1 + k1 * x1**3, h2 + k2 * x2**3, h3 + beta3, h4 + kl * x2]
    f_hat = plant(vt[:3], vt[3], x4)
    phi3 = M0 * x3**2 * x4
    omega = [
        -3 * k1 * x1**2 * f_hat[0],
        -3 * k2 * x2**2 * f_hat[1],
        -gm3 * phi3 * f_hat[2] - gm3 * M0 * x3**3 / 3 * v,
        -kl * f_hat[1],
    ]

    def loop(load: Any, uu_dot: Any) -> list:
        """The closed loop's right-hand side (true plant and load; input rate uu_dot)."""
        xd = plant(T, load, x4)
        om = [o.subs(v, uu_dot) for o in omega]
        return [xd[0], xd[1], xd[2], om[0], om[1], om[2], uu_dot, om[3]]

    rhs_v = loop(d0, v)
    # in the errors: theta = vt - z, d0 = vt4 - z4; th3_hat through vt3
    theta_of_z = {t1: vt[0] - zs[0], t2: vt[1] - zs[1], t3: vt3 - zs[2], d0: vt[3] - zs[3]}
    h3_of_vt3 = {h3: vt3 - beta3}
    w = x2**2 * zs[1] + D0 * zs[3]
    ell = (x1**2 * zs[0], w, phi3 * zs[2])

    # alpha(x1, x2, x3, th2_hat, vt3, th4_hat)
    zeta = x3 + x2**2 * vt[1] / D0 + vt[3]
    dphi = zeta.diff(x2)
    dphi_spec = (2 * x2 * vt[1] + 3 * k2 * x2**4) / D0 + kl
    gain = 1 + vt3 * x3**2
    f2h = f_hat[1]
    alpha = (
        -delta * zeta
        - kappa * dphi_spec**2 * zeta
        + Km0 * x2
        + H0 * x3
        - (2 / D0) * x2 * vt[1] * f2h
    ) / (M0 * gain)
    a_x1, a_x2, a_x3, a_h2, a_vt3, a_h4 = (alpha.diff(q) for q in (x1, x2, x3, h2, vt3, h4))
    a_h4_spec = -(delta + kappa * dphi_spec**2 + 2 * x2 * vt[1]) / (M0 * gain)
    f3h_a = M0 * gain * x4 - Km0 * x2 - H0 * x3
    alpha_dot_known = (
        a_x1 * f_hat[0] + a_x2 * f2h + a_x3 * f3h_a + a_h2 * omega[1] + a_h4 * omega[3]
    )
    psi = (a_x1, a_x2, a_x3 + gm3 * phi3 * a_vt3)
    e4 = x4 - alpha
    v_spec = alpha_dot_known - c4 * e4 - M0 * gain * zeta - kappa * e4 * sum(p**2 for p in psi)
    sub_vt3 = {vt3: vt[2]}
    alpha_s = alpha.subs(sub_vt3)
    v_s = v_spec.subs(sub_vt3)
    rhs = sp.Matrix(loop(d0, v_s))
    trig = {
        sp.sin(tenth * x1): sp.Symbol("s01"),
        sp.cos(tenth * x1): sp.Symbol("c01"),
        sp.sin(x1): sp.Symbol("s1"),
        sp.cos(x1): sp.Symbol("c1_"),
    }
    p = (
        1 / (12 * kappa * k1),
        1 / (6 * kappa * k2),
        (1 / (2 * delta) + 1 / (4 * kappa)) / gm3,
        D0 / (2 * kappa * kl),
    )
    z_expr = [vt[0] - t1, vt[1] - t2, vt[2] - t3, vt[3] - d0]
    U_s = ((zeta**2 + (x4 - alpha_s) ** 2) + sum(pi * zi**2 for pi, zi in zip(p, z_expr))) / 2
    return SimpleNamespace(**locals())


def _along(m: SimpleNamespace, expr: Any) -> Any:
    """d/dt expr along the loop with v free, in the coordinates of the errors and vt3."""
    d = sum(expr.diff(si) * ri for si, ri in zip(m.S, m.rhs_v))
    return d.subs(m.theta_of_z).subs(m.h3_of_vt3)


def _zero(expr: Any) -> bool:
    m = sym()
    return sp.expand(sp.numer(sp.together(expr.subs(m.trig)))) == 0


def test_z_equations_hold_for_any_v() -> None:
    m = sym()
    want = (
        -3 * m.k1 * m.x1**4 * m.zs[0],
        -3 * m.k2 * m.x2**2 * m.w,
        -m.gm3 * m.phi3**2 * m.zs[2],
        -m.kl * m.w,
    )
    for i in range(4):
        assert _zero(_along(m, m.z_expr[i]) - want[i]), f"z{i + 1}'"


def test_the_partial_in_th4_hat_is_the_closed_form() -> None:
    m = sym()
    assert is_zero(m.a_h4 - m.a_h4_spec)
    assert is_zero(m.dphi - m.dphi_spec)


def test_zeta_error_equation() -> None:
    m = sym()
    spec = (
        -(m.delta + m.kappa * m.dphi_spec**2) * m.zeta
        - m.dphi_spec * m.w
        - m.ell[2]
        + m.M0 * m.gain * m.e4s
    )
    got = _along(m, m.zeta)
    assert _zero((got - spec).subs(m.x4, m.alpha + m.e4s))


def test_alpha_dot_is_the_known_part_minus_the_psi_terms() -> None:
    m = sym()
    got = _along(m, m.alpha_s)
    target = m.alpha_dot_known - sum(p * q for p, q in zip(m.psi, m.ell))
    assert _zero(got - target)


def test_lyapunov_derivative_is_minus_a_sum_of_squares() -> None:
    """With the error system above (w in place of l2, and z4' = -k w with its weight p4),
    U' = -(delta/2) zeta^2 - c4 e4^2 - the squares of "ii_ext", exactly."""
    m = sym()
    zt, e4, dp, ph3 = sp.symbols("zeta e4 dphi phi3", real=True)
    psis = sp.symbols("psi1 psi2 psi3", real=True)
    g = sp.Symbol("g", positive=True)
    z1, z2, z3, z4 = m.zs
    w = m.x2**2 * z2 + m.D0 * z4
    ells = (m.x1**2 * z1, w, ph3 * z3)
    zeta_dot = -(m.delta + m.kappa * dp**2) * zt - dp * ells[1] - ells[2] + m.M0 * g * e4
    e4_dot = (
        -m.c4 * e4
        - m.M0 * g * zt
        - m.kappa * e4 * sum(q**2 for q in psis)
        + sum(a * b for a, b in zip(psis, ells))
    )
    z_dot = (-3 * m.k1 * m.x1**4 * z1, -3 * m.k2 * m.x2**2 * w, -m.gm3 * ph3**2 * z3, -m.kl * w)
    u_dot = zt * zeta_dot + e4 * e4_dot + sum(pi * zi * zd for pi, zi, zd in zip(m.p, m.zs, z_dot))
    squares = (
        m.kappa * (dp * zt + ells[1] / (2 * m.kappa)) ** 2
        + m.delta / 2 * (zt + ells[2] / m.delta) ** 2
        + m.kappa * sum((e4 * pj - lj / (2 * m.kappa)) ** 2 for pj, lj in zip(psis, ells))
    )
    assert sp.expand(u_dot + m.delta / 2 * zt**2 + m.c4 * e4**2 + squares) == 0


def test_the_v_term_of_th3_hat_cancels_with_the_load_as_without() -> None:
    """e4' = v - alpha_dot_known + sum psi_j l_j for any v: the law's v gives e4' of the spec."""
    m = sym()
    e4_dot = _along(m, m.x4 - m.alpha_s)
    target = m.v - m.alpha_dot_known + sum(p * q for p, q in zip(m.psi, m.ell))
    assert _zero(e4_dot - target)


# --------------------------------------------------------------------------------------------
# the compiled core against the exact expressions
# --------------------------------------------------------------------------------------------


@functools.cache
def _fn(name: str) -> Any:
    m = sym()
    return evaluator(m, name, (*m.S, *m.T, m.d0, *m.K, *m.G))


def _exact(name: str, s, theta, d0, plant, g) -> np.ndarray:
    gv = (g.delta, g.k1, g.k2, g.gamma3, g.kappa, g.c4, g.k_load)
    vals = (*s, *theta, d0, *constants(plant), *gv)
    return evaluate(_fn(name), vals)


def _cases(im: Any, n: int, seed: int) -> list:
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        s = random_state(rng, 1.2, 5.0, 2.0)
        plant = random_plant(rng, im.PlantParams)
        g = im.IIExtGains(
            delta=rng.uniform(0.5, 3.0),
            k1=rng.uniform(0.3, 3.0),
            k2=rng.uniform(0.3, 3.0),
            gamma3=rng.uniform(0.01, 0.5),
            kappa=rng.uniform(0.001, 0.5),
            c4=rng.uniform(0.5, 5.0),
            k_load=rng.uniform(0.1, 5.0),
        )
        vt3 = s[5] + g.gamma3 * plant.M0 * s[2] ** 3 * s[6] / 3
        if 1 + vt3 * s[2] ** 2 < 0.1:
            continue
        theta = random_theta(rng)
        out.append((s, theta, float(rng.uniform(-2.0, 2.0)), plant, g))
    return out


@pytest.fixture(scope="module")
def im() -> Any:
    return pytest.importorskip("ii_manip")


def test_core_matches_sympy(im: Any) -> None:
    for s, theta, d0, plant, g in _cases(im, 25, seed=21):
        ds = im.closed_loop_rhs(s, theta, controller="ii_ext", plant=plant, gains=g)
        ds[1] += plant.D0 * d0  # the load's torque, D0*d0 in x2' only
        want = _exact("rhs", s, theta, d0, plant, g)
        mag = _exact("mag_rhs", s, theta, d0, plant, g)
        assert_rel(ds, want, mag, rtol=RTOL, what="rhs")
        u = im.lyapunov(
            s, theta, controller="ii_ext", plant=plant, gains=g, disturbance=(d0, 0.0, 0.0)
        )
        want_u = _exact("U_s", s, theta, d0, plant, g)
        assert u == pytest.approx(want_u[0], rel=1e-11)
        assert im.load_estimate(s, controller="ii_ext", gains=g) == pytest.approx(
            s[7] + g.k_load * s[1], rel=1e-15
        )
