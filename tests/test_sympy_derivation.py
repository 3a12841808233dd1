"""Symbolic re-derivation of the control laws of the model specification, checked against the core.

SymPy derives each law from its design requirement (not from the printed formula), proves the
invariants of the specification (z-dynamics, Lyapunov derivatives) as exact identities, and then
serves as an exact oracle: the derived expressions are evaluated in 50-digit arithmetic at random
states and compared with the compiled core and with the independent NumPy reference.

Constants 0.2 and 0.1 of the plant are exact rationals here so that the identities hold exactly.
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
    RTOL,
    assert_rel,
    constants,
    evaluate,
    evaluator,
    random_plant,
    random_state,
    random_theta,
)
from symbolic import is_zero

CONTROLLERS = ("ii", "ii_paper", "bs")

# --------------------------------------------------------------------------------------------
# The symbolic model
# --------------------------------------------------------------------------------------------


@functools.cache
def sym() -> SimpleNamespace:
    """Build every symbolic expression once (about a second)."""
    x1, x2, x3 = X = sp.symbols("x1 x2 x3", real=True)
    h1, h2, h3 = H = sp.symbols("h1 h2 h3", real=True)  # theta_hat
    t1, t2, t3 = T = sp.symbols("t1 t2 t3", real=True)  # true theta
    u = sp.Symbol("u", real=True)
    D0, B0, N0, M0, Km0, H0 = K = sp.symbols("D0 B0 N0 M0 Km0 H0", positive=True)
    delta, k1, k2 = G_ii = sp.symbols("delta k1 k2", positive=True)
    c1, c2, c3, gm1, gm2, gm3 = G_bs = sp.symbols("c1 c2 c3 gamma1 gamma2 gamma3", positive=True)
    tenth, fifth = sp.Rational(1, 10), sp.Rational(1, 5)
    S = X + H

    def plant(theta: Any, uu: Any) -> sp.Matrix:
        return sp.Matrix(
            [
                x2 + theta[0] * x1**2 + fifth * sp.sin(tenth * x1),
                D0 * x3 + theta[1] * x2**2 - B0 * x2 - N0 * sp.sin(x1),
                M0 * (1 + theta[2] * x3**2) * uu - Km0 * x2 - H0 * x3,
            ]
        )

    # ---- I&I -------------------------------------------------------------------------------
    beta = sp.Matrix([k1 * x1**3, k2 * x2**3, 0])
    est = sp.Matrix(H) + beta  # the estimate of theta
    f_hat = plant(est, u)  # rows 1, 2 do not contain u
    # general I&I update law omega_i = -d beta_i/dx1 * f1_hat - d beta_i/dx2 * f2_hat
    omega = sp.Matrix(
        [-beta[i].diff(x1) * f_hat[0] - beta[i].diff(x2) * f_hat[1] for i in range(3)]
    )
    zeta = x3 + x2**2 * (h2 + beta[1]) / D0

    def zeta_dot(dzeta_dx2: Any, uu: Any) -> Any:
        """zeta' along the plant with the estimates exact, for a given d zeta/d x2."""
        fh = plant(est, uu)
        return (
            zeta.diff(x1) * fh[0]
            + dzeta_dx2 * fh[1]
            + zeta.diff(x3) * fh[2]
            + sum(zeta.diff(H[i]) * omega[i] for i in range(3))
        )

    # the law from the requirement zeta' = -delta*zeta (correct chain rule)
    (u_ii_derived,) = sp.solve(sp.Eq(zeta_dot(zeta.diff(x2), u), -delta * zeta), u)
    # the paper's chain rule: d/dx2 [x2^2 (h2 + beta2)] taken as 2 beta2 x2 + x2^2 beta2'
    paper_dzeta_dx2 = (2 * beta[1] * x2 + x2**2 * beta[1].diff(x2)) / D0
    (u_paper_derived,) = sp.solve(sp.Eq(zeta_dot(paper_dzeta_dx2, u), -delta * zeta), u)

    f2h = f_hat[1]
    gain_hat = M0 * (1 + h3 * x3**2)
    u_ii_spec = (-delta * zeta + Km0 * x2 + H0 * x3 - (2 / D0) * x2 * (h2 + k2 * x2**3) * f2h) / (
        gain_hat
    )
    u_paper_spec = (-delta * zeta + Km0 * x2 + H0 * x3 - (2 / D0) * k2 * x2**4 * f2h) / gain_hat
    omega_spec = sp.Matrix([-3 * k1 * x1**2 * f_hat[0], -3 * k2 * x2**2 * f2h, 0])

    z_ii = sp.Matrix(H) - sp.Matrix(T) + beta
    V_ii = (z_ii.T * z_ii)[0] / 2

    def ii_rhs(uu: Any) -> sp.Matrix:
        return sp.Matrix.vstack(plant(T, uu), omega_spec)

    # ---- backstepping ----------------------------------------------------------------------
    Gam = sp.diag(gm1, gm2, gm3)
    hh = sp.Matrix(H)
    phi1, phi2 = x1**2, x2**2
    g1 = fifth * sp.sin(tenth * x1)
    g2 = -B0 * x2 - N0 * sp.sin(x1)
    g3 = -Km0 * x2 - H0 * x3

    def dth(e: Any) -> sp.Matrix:
        return sp.Matrix([[e.diff(h) for h in H]])

    z1 = x1
    alpha1 = -c1 * z1 - g1 - h1 * phi1
    tau1 = sp.Matrix([phi1 * z1, 0, 0])
    z2 = x2 - alpha1
    w2 = sp.Matrix([-alpha1.diff(x1) * phi1, phi2, 0])
    tau2 = tau1 + w2 * z2
    alpha2 = (
        -z1
        - c2 * z2
        - g2
        + alpha1.diff(x1) * (x2 + g1)
        - (w2.T * hh)[0]
        + (dth(alpha1) * Gam * tau2)[0]
    ) / D0

    def bs_v(a2: Any, p1: Any, p2: Any, q: Any) -> tuple:
        """v, z3 and tau3 for alpha2 value a2 and partials (p1, p2) in x and q in theta_hat."""
        z3 = x3 - a2
        w3 = sp.Matrix([-p1 * phi1, -p2 * phi2, M0 * x3**2 * u])
        tau3 = tau2 + w3 * z3
        v = (
            -D0 * z2
            - c3 * z3
            - g3
            + p1 * (x2 + g1)
            + p2 * (D0 * x3 + g2)
            - (w3[0] * h1 + w3[1] * h2)
            + (q * Gam * tau3)[0]
            + z2 * (dth(alpha1) * Gam * w3)[0]
        )
        return v, z3, tau3

    v_bs, z3_bs, tau3_bs = bs_v(alpha2, alpha2.diff(x1), alpha2.diff(x2), dth(alpha2))
    u_bs = v_bs / gain_hat
    bs_rhs_u = sp.Matrix.vstack(plant(T, u), Gam * tau3_bs)  # projection inactive
    bs_rhs = bs_rhs_u.subs(u, u_bs)
    V_bs = (z1**2 + z2**2 + z3_bs**2) / 2 + sum(
        (T[i] - H[i]) ** 2 / G_bs[3 + i] for i in range(3)
    ) / 2

    # named expressions the numerical tests evaluate
    ii_rhs_ii = ii_rhs(u_ii_spec)
    ii_rhs_paper = ii_rhs(u_paper_spec)
    dropped_u = -(2 / D0) * x2 * h2 * f2h / gain_hat
    chk_alpha1, chk_alpha2, chk_u = alpha1, alpha2, u_bs
    chk_da1_x1 = alpha1.diff(x1)
    chk_da2_x1, chk_da2_x2 = alpha2.diff(x1), alpha2.diff(x2)
    chk_da2_h1, chk_da2_h2 = alpha2.diff(h1), alpha2.diff(h2)

    # every local (symbols, expressions, local functions) becomes an attribute
    return SimpleNamespace(**locals())


# --------------------------------------------------------------------------------------------
# Numerical evaluation
# --------------------------------------------------------------------------------------------


def _args(controller: str) -> tuple:
    m = sym()
    gains = m.G_ii if controller in ("ii", "ii_paper") else m.G_bs
    return (*m.S, *m.T, *m.K, *gains)


@functools.cache
def exact_fn(name: str, controller: str) -> Any:
    """A 50-digit evaluator of a named expression of ``sym()``."""
    return evaluator(sym(), name, _args(controller))


def _gain_values(controller: str, gains: Any) -> tuple:
    if controller in ("ii", "ii_paper"):
        return (gains.delta, gains.k1, gains.k2)
    return (*gains.c, *gains.gamma)


def exact(name: str, controller: str, s, theta, plant, gains) -> np.ndarray:
    """Evaluate a symbolic expression exactly (50 digits) and round to float64."""
    vals = (*s, *theta, *constants(plant), *_gain_values(controller, gains))
    return evaluate(exact_fn(name, controller), vals)


def project(controller: str, s, rhs: np.ndarray, gains: Any) -> np.ndarray:
    """Apply the theta3 projection of the backstepping update law."""
    out = np.array(rhs, float)
    if controller == "bs" and s[5] <= gains.theta3_min and out[5] < 0.0:
        out[5] = 0.0
    return out


def check(got, name: str, controller: str, s, theta, plant, gains, rtol=RTOL, what="") -> None:
    """Compare ``got`` with the exact value of the named expression, on its condition scale."""
    want = exact(name, controller, s, theta, plant, gains)
    mag = exact("mag_" + name, controller, s, theta, plant, gains)
    if controller == "bs" and name == "bs_rhs":
        want = project(controller, s, want, gains)
    assert_rel(got, want, mag, rtol=rtol, what=what or name)


def random_case(rng: np.random.Generator, controller: str, plant_cls, ii_cls, bs_cls):
    """A random state, true theta, plant and gains (input gain kept away from singular)."""
    s = random_state(rng, 1.5)
    theta = random_theta(rng)
    plant = random_plant(rng, plant_cls)
    if controller in ("ii", "ii_paper"):
        gains = ii_cls(
            delta=rng.uniform(0.5, 3.0), k1=rng.uniform(0.3, 3.0), k2=rng.uniform(0.3, 3.0)
        )
    else:
        gains = bs_cls(
            c=tuple(rng.uniform(0.5, 3.0, 3)),
            gamma=tuple(rng.uniform(0.3, 3.0, 3)),
            theta3_min=float(rng.choice([0.0, rng.uniform(-0.2, 0.5)])),
        )
    return s, theta, plant, gains


def ref_cases(controller: str, n: int, seed: int) -> list:
    """Random cases built from the reference's own parameter classes."""
    rng = np.random.default_rng(seed)
    return [random_case(rng, controller, rm.Plant, rm.IIGains, rm.BSGains) for _ in range(n)]


@pytest.fixture(scope="module")
def im() -> Any:
    """The installed package (tests needing the compiled core skip without it)."""
    mod = pytest.importorskip("ii_manip")
    if not hasattr(mod, "closed_loop_rhs"):
        pytest.skip("ii_manip core not available yet")
    return mod


def core_cases(im: Any, controller: str, n: int, seed: int) -> list:
    """Random cases built from the package's parameter classes."""
    rng = np.random.default_rng(seed)
    return [random_case(rng, controller, im.PlantParams, im.IIGains, im.BSGains) for _ in range(n)]


# --------------------------------------------------------------------------------------------
# (a) the "ii" law from zeta' = -delta*zeta
# --------------------------------------------------------------------------------------------


def test_ii_estimator_is_the_general_update_law() -> None:
    m = sym()
    assert is_zero(m.omega - m.omega_spec)


def test_ii_law_rederived_from_zeta_decay() -> None:
    m = sym()
    assert is_zero(m.u_ii_derived - m.u_ii_spec)
    # and the law really gives zeta' = -delta*zeta with exact estimates
    assert is_zero(m.zeta_dot(m.zeta.diff(m.x2), m.u_ii_spec) + m.delta * m.zeta)


def test_control_ii_core_matches_sympy(im: Any) -> None:
    for s, theta, plant, gains in core_cases(im, "ii", 40, seed=101):
        got = im.control(s, controller="ii", plant=plant, gains=gains)
        check(got, "u_ii_spec", "ii", s, theta, plant, gains, what="u ii")


def test_closed_loop_rhs_ii_core_matches_sympy(im: Any) -> None:
    for s, theta, plant, gains in core_cases(im, "ii", 40, seed=102):
        got = im.closed_loop_rhs(s, theta, controller="ii", plant=plant, gains=gains)
        check(got, "ii_rhs_ii", "ii", s, theta, plant, gains, what="rhs ii")


# --------------------------------------------------------------------------------------------
# (b) "ii_paper" = "ii" minus the dropped 2*x2*th2_hat term
# --------------------------------------------------------------------------------------------


def test_paper_law_is_the_paper_chain_rule() -> None:
    m = sym()
    assert is_zero(m.u_paper_derived - m.u_paper_spec)


def test_ii_minus_paper_is_the_dropped_term() -> None:
    m = sym()
    assert is_zero(m.u_ii_spec - m.u_paper_spec - m.dropped_u)


def test_paper_law_breaks_zeta_decay_by_the_residual() -> None:
    m = sym()
    residual = m.zeta_dot(m.zeta.diff(m.x2), m.u_paper_spec) + m.delta * m.zeta
    assert is_zero(residual - 2 * m.h2 * m.x2 * m.f2h / m.D0)


def test_control_ii_paper_core_matches_sympy(im: Any) -> None:
    for s, theta, plant, gains in core_cases(im, "ii_paper", 40, seed=103):
        u_ii = im.control(s, controller="ii", plant=plant, gains=gains)
        u_paper = im.control(s, controller="ii_paper", plant=plant, gains=gains)
        check(u_paper, "u_paper_spec", "ii", s, theta, plant, gains, what="u paper")
        # the difference of two computed laws carries the rounding error of both laws
        mag = exact("mag_u_ii_spec", "ii", s, theta, plant, gains)
        mag = mag + exact("mag_u_paper_spec", "ii", s, theta, plant, gains)
        want = exact("dropped_u", "ii", s, theta, plant, gains)
        assert_rel(u_ii - u_paper, want, mag, what="u_ii - u_paper")


def test_closed_loop_rhs_ii_paper_core_matches_sympy(im: Any) -> None:
    for s, theta, plant, gains in core_cases(im, "ii_paper", 40, seed=104):
        got = im.closed_loop_rhs(s, theta, controller="ii_paper", plant=plant, gains=gains)
        check(got, "ii_rhs_paper", "ii", s, theta, plant, gains, what="rhs ii_paper")


# --------------------------------------------------------------------------------------------
# (c) the z-dynamics of I&I hold for any u
# --------------------------------------------------------------------------------------------


def test_ii_z_dynamics_for_any_u() -> None:
    m = sym()
    rhs = m.ii_rhs(m.u)  # u stays a free symbol
    zdot = m.z_ii.jacobian(m.S) * rhs
    assert is_zero(zdot[0] + 3 * m.k1 * m.x1**4 * m.z_ii[0])
    assert is_zero(zdot[1] + 3 * m.k2 * m.x2**4 * m.z_ii[1])
    assert is_zero(zdot[2])
    vdot = (m.z_ii.T * zdot)[0]
    target = -3 * m.k1 * m.x1**4 * m.z_ii[0] ** 2 - 3 * m.k2 * m.x2**4 * m.z_ii[1] ** 2
    assert sp.expand(vdot - target) == 0


# --------------------------------------------------------------------------------------------
# (d) backstepping
# --------------------------------------------------------------------------------------------


def test_bs_alphas_ignore_theta3_hat_and_v_has_no_loop() -> None:
    m = sym()
    assert m.alpha1.diff(m.h3) == 0
    assert is_zero(m.alpha2.diff(m.h3))
    # the u-dependent third components of w3 and tau3 never reach v
    assert not m.v_bs.has(m.u)


def test_bs_lyapunov_derivative_symbolic() -> None:
    """V_bs' = -c1 z1^2 - c2 z2^2 - c3 z3^2 with the projection inactive.

    alpha2 enters V_bs' through its value and its first partial derivatives only. Keeping those
    partials as free symbols makes the identity cheap to expand, and an identity that holds for
    arbitrary partials holds in particular for the true ones.
    """
    m = sym()
    a2, p1, p2, q1, q2 = sp.symbols("a2 p1 p2 q1 q2")
    q = sp.Matrix([[q1, q2, 0]])  # d alpha2/d th3_hat = 0 (checked above)
    v, z3, tau3 = m.bs_v(a2, p1, p2, q)
    rhs = list(m.plant(m.T, m.u)) + list(m.Gam * tau3)
    z3dot = rhs[2] - (p1 * rhs[0] + p2 * rhs[1] + q1 * rhs[3] + q2 * rhs[4])
    v_rest = (m.z1**2 + m.z2**2) / 2 + sum(
        (m.T[i] - m.H[i]) ** 2 / m.G_bs[3 + i] for i in range(3)
    ) / 2
    vdot = sum(v_rest.diff(si) * ri for si, ri in zip(m.S, rhs)) + z3 * z3dot
    expr = sp.expand(vdot + m.c1 * m.z1**2 + m.c2 * m.z2**2 + m.c3 * z3**2)
    # V' is affine in u: the u-coefficient is z3 times the estimated input gain, so u = v/gain
    # turns it into z3*v
    coeff_u = expr.coeff(m.u)
    assert sp.expand(coeff_u - z3 * m.gain_hat) == 0
    residual = (expr - coeff_u * m.u + z3 * v).subs(a2, m.alpha2)
    trig = {
        sp.sin(m.tenth * m.x1): sp.Symbol("s01"),
        sp.cos(m.tenth * m.x1): sp.Symbol("c01"),
        sp.sin(m.x1): sp.Symbol("s1"),
        sp.cos(m.x1): sp.Symbol("c1_"),
    }
    # all derivatives are taken already, so the trigonometric terms are independent symbols
    assert sp.expand(residual.subs(trig) * m.D0) == 0


@functools.cache
def _bs_numeric() -> tuple:
    """Float64 evaluators of the concrete SymPy backstepping closed loop and V_bs'."""
    m = sym()
    args = _args("bs")
    rhs = sp.lambdify(args, m.bs_rhs, modules="numpy", cse=True)
    grad = sp.lambdify(args, sp.Matrix([m.V_bs]).jacobian(m.S), modules="numpy", cse=True)
    z = sp.lambdify(args, [m.z1, m.z2, m.z3_bs], modules="numpy", cse=True)
    return rhs, grad, z


def test_bs_lyapunov_derivative_concrete_numeric() -> None:
    """The same identity with the true partials, numerically (a check of the lambdified loop)."""
    rhs_f, grad_f, z_f = _bs_numeric()
    for s, theta, plant, gains in ref_cases("bs", 30, seed=105):
        args = (*s, *theta, *constants(plant), *_gain_values("bs", gains))
        r = np.asarray(rhs_f(*args), float).ravel()
        grad = np.asarray(grad_f(*args), float).ravel()
        z = np.asarray(z_f(*args), float)
        vdot = grad @ r
        target = -float(np.dot(gains.c, z * z))
        # V' is a sum of products of gradient and rhs entries, which cancel down to the target
        scale = float(np.abs(grad) @ np.abs(r))
        assert abs(vdot - target) <= 1e-12 * scale


def test_reference_bs_partials_match_sympy() -> None:
    """The hand-derived partial derivatives of the NumPy reference against SymPy."""
    for s, theta, plant, gains in ref_cases("bs", 30, seed=106):
        bt = rm.bs_terms(s, plant, gains)
        got = {
            "alpha1": bt.alpha1,
            "alpha2": bt.alpha2,
            "da1_x1": bt.da1[0],
            "da2_x1": bt.da2[0],
            "da2_x2": bt.da2[1],
            "da2_h1": bt.da2[2],
            "da2_h2": bt.da2[3],
            "u": bt.u,
        }
        for name, value in got.items():
            check(value, "chk_" + name, "bs", s, theta, plant, gains)


RHS_NAME = {"ii": "ii_rhs_ii", "ii_paper": "ii_rhs_paper", "bs": "bs_rhs"}
U_NAME = {"ii": "u_ii_spec", "ii_paper": "u_paper_spec", "bs": "u_bs"}
V_NAME = {"ii": "V_ii", "ii_paper": "V_ii", "bs": "V_bs"}


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_reference_rhs_matches_sympy(controller: str) -> None:
    """The NumPy reference closed loops against the exact SymPy ones (no core needed)."""
    for s, theta, plant, gains in ref_cases(controller, 30, seed=107):
        got = rm.rhs(s, theta, controller, plant, gains)
        check(got, RHS_NAME[controller], controller, s, theta, plant, gains)
        got = rm.lyapunov(s, theta, controller, plant, gains)
        check(got, V_NAME[controller], controller, s, theta, plant, gains)


def test_closed_loop_rhs_bs_core_matches_sympy(im: Any) -> None:
    for s, theta, plant, gains in core_cases(im, "bs", 40, seed=108):
        got = im.closed_loop_rhs(s, theta, controller="bs", plant=plant, gains=gains)
        check(got, "bs_rhs", "bs", s, theta, plant, gains, what="rhs bs")
        u = im.control(s, controller="bs", plant=plant, gains=gains)
        check(u, "u_bs", "bs", s, theta, plant, gains, what="u bs")


# --------------------------------------------------------------------------------------------
# the core against the independent NumPy reference
# --------------------------------------------------------------------------------------------


def _mag(name: str, controller: str, s, theta, plant, gains) -> np.ndarray:
    return exact("mag_" + name, controller, s, theta, plant, gains)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_core_matches_reference_models(im: Any, controller: str) -> None:
    for s, theta, plant, gains in core_cases(im, controller, 40, seed=109):
        kw = {"controller": controller, "plant": plant, "gains": gains}
        args = (controller, s, theta, plant, gains)
        assert_rel(
            im.closed_loop_rhs(s, theta, **kw),
            rm.rhs(s, theta, controller, plant, gains),
            _mag(RHS_NAME[controller], *args),
            what=f"rhs {controller}",
        )
        assert_rel(
            im.control(s, **kw),
            rm.control(s, controller, plant, gains),
            _mag(U_NAME[controller], *args),
            what=f"u {controller}",
        )
        assert_rel(
            im.lyapunov(s, theta, **kw),
            rm.lyapunov(s, theta, controller, plant, gains),
            _mag(V_NAME[controller], *args),
            what=f"lyapunov {controller}",
        )


def test_core_bs_projection_matches_reference(im: Any) -> None:
    """States on the projection boundary, where th3_hat' is clipped to zero or not."""
    rng = np.random.default_rng(110)
    clipped = 0
    for s, theta, plant, gains in core_cases(im, "bs", 60, seed=111):
        s = s.copy()
        s[5] = gains.theta3_min - float(rng.choice([0.0, rng.uniform(0.0, 0.1)]))
        if 1.0 + s[5] * s[2] ** 2 <= 1e-3:
            continue
        want = rm.rhs(s, theta, "bs", plant, gains)
        clipped += want[5] == 0.0
        got = im.closed_loop_rhs(s, theta, controller="bs", plant=plant, gains=gains)
        mag = _mag("bs_rhs", "bs", s, theta, plant, gains)
        assert_rel(got, want, mag, what="rhs bs at the projection boundary")
    assert clipped >= 10  # the clipped branch was exercised
