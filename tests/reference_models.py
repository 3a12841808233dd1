"""Independent reference implementation of the closed loops of the model specification.

Everything here is plain Python/NumPy/SciPy written from the model specification alone: it never
imports or calls the compiled core, so agreement between the two is evidence that both are right.
The backstepping partial derivatives are derived by hand (see :func:`bs_terms`); the symbolic test
suite re-derives them with SymPy and checks this module against that derivation.

Parameter objects are duck-typed: anything with the attributes ``D, M, B, Km, H, N`` is a plant,
``delta, k1, k2`` are I&I gains and ``c, gamma, theta3_min`` are backstepping gains, so the
package's own dataclasses and the small ones below are interchangeable.

State ordering everywhere: ``s = (x1, x2, x3, th1_hat, th2_hat, th3_hat)``.

``"ii_ext"`` (the theta3-adaptive I&I controller, written from its own specification) extends
the state by the motor voltage: ``s = (x1, x2, x3, th1_hat, th2_hat, th3_hat, x4)`` with
``x4 = u``; the controller's output is ``v = u'``. Its gains are ``delta, k1, k2, gamma3, kappa,
c4`` (:class:`IIExtGains`). It is listed in :data:`CONTROLLERS_EXT` but not in
:data:`CONTROLLERS`, which names the controllers every core-versus-reference test iterates over.

The closed loops can also run under operating conditions (:class:`Conditions`): a limit on the
input the plant receives, a true plant that differs from the controller's nominal model, and a
time-dependent load torque. Without them everything is the nominal loop of the specification.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from scipy.integrate import solve_ivp

#: The controllers of the model specification (the compiled core has all of them).
CONTROLLERS = ("ii", "ii_paper", "bs")
#: Every controller this module implements: CONTROLLERS and the theta3-adaptive "ii_ext".
CONTROLLERS_EXT = CONTROLLERS + ("ii_ext",)

#: The input gain 1 + th3_hat*x3^2 is treated as singular at or below this value.
SINGULAR_GAIN = 1e-8


@dataclass(frozen=True)
class Plant:
    """Physical plant parameters (paper values as defaults)."""

    D: float = 1.0
    M: float = 0.05
    B: float = 1.0
    Km: float = 10.0
    H: float = 0.5
    N: float = 10.0


@dataclass(frozen=True)
class IIGains:
    """I&I gains: ``delta`` for the off-manifold decay, ``k1, k2`` in beta; ``k_load > 0``
    ("ii" only) estimates a constant load torque d0 as vt4 = th4_hat + k_load*x2, th4_hat the
    seventh state (:func:`estimator_ii`)."""

    delta: float = 1.0
    k1: float = 1.0
    k2: float = 1.0
    k_load: float = 0.0


@dataclass(frozen=True)
class IIExtGains:
    """ "ii_ext" gains: ``delta, k1, k2`` as for "ii"; ``gamma3`` adapts theta3, ``kappa`` is the
    nonlinear damping and ``c4`` the decay rate of the input error e4 = x4 - alpha.

    The defaults are the package's, chosen by measurement (``benches/ii_ext_tuning.py``).
    ``anti_windup``: under a voltage limit, x4 is confined to [-u_max, u_max] by projecting
    v = x4' smoothly (:func:`anti_windup_rate`: 0 on the limit where v pushes outward), and
    th3_hat' uses that same x4'; x4(0) is clipped to the limit (:func:`rhs_conditions`,
    :func:`simulate`).
    """

    delta: float = 1.0
    k1: float = 1.0
    k2: float = 1.0
    gamma3: float = 0.1
    kappa: float = 0.001
    c4: float = 5.0
    anti_windup: bool = True


@dataclass(frozen=True)
class BSGains:
    """Backstepping gains c, adaptation gains gamma and the theta3 projection bound."""

    c: tuple = (1.0, 1.0, 1.0)
    gamma: tuple = (1.0, 1.0, 1.0)
    theta3_min: float = 0.0


@dataclass(frozen=True)
class Consts:
    """Derived plant constants D0, B0, N0, M0, Km0, H0."""

    D0: float
    B0: float
    N0: float
    M0: float
    Km0: float
    H0: float


def consts(plant: Any = None) -> Consts:
    """Derived constants of a plant (``None`` means the paper's plant)."""
    p = Plant() if plant is None else plant
    return Consts(
        D0=1.0 / p.D,
        B0=p.B / p.D,
        N0=p.N / p.D,
        M0=1.0 / p.M,
        Km0=p.Km / p.M,
        H0=p.H / p.M,
    )


def default_gains(controller: str) -> Any:
    """Default gains of a controller."""
    if controller in ("ii", "ii_paper"):
        return IIGains()
    if controller == "bs":
        return BSGains()
    if controller == "ii_ext":
        return IIExtGains()
    raise ValueError(f"unknown controller {controller!r}")


def state_size(controller: str, gains: Any = None) -> int:
    """Length of the closed-loop state of ``controller`` (7 for "ii_ext", else 6), one more
    with a load estimate (:func:`estimates_load`)."""
    if controller == "ii_ext":
        return 7
    if controller in CONTROLLERS:
        return 6 + estimates_load(controller, gains)
    raise ValueError(f"unknown controller {controller!r}")


def estimates_load(controller: str, gains: Any) -> bool:
    """Whether ``controller`` with ``gains`` estimates a load torque (its last state)."""
    return controller == "ii" and gains is not None and getattr(gains, "k_load", 0.0) > 0.0


# --------------------------------------------------------------------------------------------
# Plant
# --------------------------------------------------------------------------------------------


def plant_rhs(x: Sequence[float], u: float, theta: Sequence[float], plant: Any = None) -> list:
    """Plant vector field, eq. (2.2) with the corrected signs."""
    k = consts(plant)
    x1, x2, x3 = float(x[0]), float(x[1]), float(x[2])
    t1, t2, t3 = float(theta[0]), float(theta[1]), float(theta[2])
    return [
        x2 + t1 * x1 * x1 + 0.2 * math.sin(0.1 * x1),
        k.D0 * x3 + t2 * x2 * x2 - k.B0 * x2 - k.N0 * math.sin(x1),
        k.M0 * (1.0 + t3 * x3 * x3) * u - k.Km0 * x2 - k.H0 * x3,
    ]


def input_gain(s: Sequence[float]) -> float:
    """The estimated input gain 1 + th3_hat*x3^2."""
    return 1.0 + float(s[5]) * float(s[2]) ** 2


def _check_gain(s: Sequence[float]) -> float:
    g = input_gain(s)
    if not g > SINGULAR_GAIN:
        raise ValueError(f"singular input gain 1 + th3_hat*x3^2 = {g!r}")
    return g


# --------------------------------------------------------------------------------------------
# I&I ("ii" and "ii_paper")
# --------------------------------------------------------------------------------------------


def _ii_hats(s: Sequence[float], k: Consts, gains: Any) -> tuple:
    """f1_hat, f2_hat and zeta of the specification, section 2; with a load estimate
    vt4 = th4_hat + k_load*x2 (the seventh state), f2_hat gains D0*vt4 and zeta gains vt4."""
    x1, x2, x3, h1, h2 = (float(v) for v in s[:5])
    f1 = x2 + x1 * x1 * (h1 + gains.k1 * x1**3) + 0.2 * math.sin(0.1 * x1)
    f2 = k.D0 * x3 + x2 * x2 * (h2 + gains.k2 * x2**3) - k.B0 * x2 - k.N0 * math.sin(x1)
    zeta = x3 + x2 * x2 * (h2 + gains.k2 * x2**3) / k.D0
    if getattr(gains, "k_load", 0.0) > 0.0:
        vt4 = float(s[6]) + gains.k_load * x2
        f2 += k.D0 * vt4
        zeta += vt4
    return f1, f2, zeta


def control_ii(s: Sequence[float], plant: Any = None, gains: Any = None, *, paper: bool = False):
    """I&I control law: re-derived ("ii") or as printed in the paper (``paper=True``)."""
    k = consts(plant)
    gains = IIGains() if gains is None else gains
    g = _check_gain(s)
    x2, x3, h2 = float(s[1]), float(s[2]), float(s[4])
    _, f2, zeta = _ii_hats(s, k, gains)
    if paper:
        # the printed law differentiates x2^2*(h2 + beta2) as if h2 were absent
        coupling = gains.k2 * x2**4
    else:
        coupling = x2 * (h2 + gains.k2 * x2**3)
    num = -gains.delta * zeta + k.Km0 * x2 + k.H0 * x3 - (2.0 / k.D0) * coupling * f2
    return num / (k.M0 * g)


def control_ii_paper(s: Sequence[float], plant: Any = None, gains: Any = None) -> float:
    """The paper's printed I&I law (drops the 2*x2*th2_hat term)."""
    return control_ii(s, plant, gains, paper=True)


def estimator_ii(s: Sequence[float], plant: Any = None, gains: Any = None) -> list:
    """I&I update laws omega = (th1_hat', th2_hat', th3_hat'), then th4_hat' = -k_load*f2_hat
    with a load estimate."""
    k = consts(plant)
    gains = IIGains() if gains is None else gains
    f1, f2, _ = _ii_hats(s, k, gains)
    x1, x2 = float(s[0]), float(s[1])
    out = [-3.0 * gains.k1 * x1 * x1 * f1, -3.0 * gains.k2 * x2 * x2 * f2, 0.0]
    if getattr(gains, "k_load", 0.0) > 0.0:
        out.append(-gains.k_load * f2)
    return out


def rhs_ii(
    t: float, s: Sequence[float], theta, plant: Any = None, gains: Any = None, *, paper=False
):
    """Closed-loop right-hand side under an I&I law (``t`` is unused: autonomous)."""
    u = control_ii(s, plant, gains, paper=paper)
    return np.array(plant_rhs(s[:3], u, theta, plant) + estimator_ii(s, plant, gains))


def rhs_ii_paper(t: float, s: Sequence[float], theta, plant: Any = None, gains: Any = None):
    """Closed-loop right-hand side under the paper's printed I&I law."""
    return rhs_ii(t, s, theta, plant, gains, paper=True)


def ii_z(s: Sequence[float], theta: Sequence[float], gains: Any = None) -> np.ndarray:
    """I&I estimation error z = th_hat - theta + beta(x)."""
    gains = IIGains() if gains is None else gains
    beta = (gains.k1 * float(s[0]) ** 3, gains.k2 * float(s[1]) ** 3, 0.0)
    return np.array([float(s[3 + i]) - float(theta[i]) + beta[i] for i in range(3)])


def lyapunov_ii(
    s: Sequence[float], theta: Sequence[float], gains: Any = None, *, plant: Any = None, d0=0.0
) -> float:
    """I&I Lyapunov function 0.5*|z|^2; with a load estimate (true constant load ``d0``)
    z1^2/2 + z2^2/(6 k2) + z3^2/2 + D0 z4^2/(2 k_load), z4 = th4_hat + k_load*x2 - d0."""
    z = ii_z(s, theta, gains)
    if gains is None or not getattr(gains, "k_load", 0.0) > 0.0:
        return 0.5 * float(z @ z)
    z4 = float(s[6]) + gains.k_load * float(s[1]) - d0
    return (
        0.5 * (z[0] ** 2 + z[2] ** 2)
        + z[1] ** 2 / (6.0 * gains.k2)
        + consts(plant).D0 * z4**2 / (2.0 * gains.k_load)
    )


def ii_load_estimate(s: Sequence[float], gains: Any) -> float:
    """The load estimate vt4 = th4_hat + k_load*x2 (NaN without one)."""
    if not getattr(gains, "k_load", 0.0) > 0.0:
        return math.nan
    return float(s[6]) + gains.k_load * float(s[1])


# --------------------------------------------------------------------------------------------
# Adaptive backstepping with tuning functions ("bs")
# --------------------------------------------------------------------------------------------


@dataclass
class BSTerms:
    """Intermediate quantities of the backstepping design at one state.

    ``da1`` = (d alpha1/d x1, d alpha1/d th1_hat, d alpha1/d th2_hat) and
    ``da2`` = (d alpha2/d x1, d alpha2/d x2, d alpha2/d th1_hat, d alpha2/d th2_hat);
    alpha1 does not depend on x2, neither alpha depends on th3_hat.
    """

    z: tuple
    alpha1: float
    alpha2: float
    da1: tuple
    da2: tuple
    tau2: tuple
    w3_12: tuple
    v: float
    u: float
    tau3: tuple
    theta_hat_dot: tuple


def bs_terms(
    s: Sequence[float], plant: Any = None, gains: Any = None, *, mode: str = "projected"
) -> BSTerms:
    """All backstepping quantities at state ``s``, with hand-derived partial derivatives.

    ``mode`` selects the th3_hat update: ``"projected"`` (the specification's rule), ``"free"``
    (never clipped) or ``"clamped"`` (th3_hat' = 0); the last two are the smooth pieces the
    reference integrator switches between at the projection boundary.

    Derivation (c = cos(0.1 x1), sn = sin(0.1 x1), a = d alpha1/d x1)::

        alpha1 = -c1 x1 - 0.2 sn - h1 x1^2
        a      = -c1 - 0.02 c - 2 h1 x1,   da/dx1 = 0.002 sn - 2 h1,   da/dh1 = -2 x1
        z2     = x2 - alpha1               dz2/dx1 = -a, dz2/dx2 = 1, dz2/dh1 = x1^2
        tau2_1 = x1^3 - a x1^2 z2,  tau2_2 = x2^2 z2
        D0 alpha2 = -x1 - c2 z2 - g2 + a (x2 + g1) + a x1^2 h1 - x2^2 h2
                    - g1_ x1^2 tau2_1                                 (g1_ = gamma1)

    and the partials of D0*alpha2 follow by the product rule (written out below).
    """
    k = consts(plant)
    gains = BSGains() if gains is None else gains
    c1, c2, c3 = (float(v) for v in gains.c)
    gm1, gm2, gm3 = (float(v) for v in gains.gamma)
    x1, x2, x3, h1, h2, h3 = (float(v) for v in s)
    g = _check_gain(s)

    sn, cs = math.sin(0.1 * x1), math.cos(0.1 * x1)
    g1 = 0.2 * sn
    dg1 = 0.02 * cs
    g2 = -k.B0 * x2 - k.N0 * math.sin(x1)
    dg2_x1 = -k.N0 * math.cos(x1)
    dg2_x2 = -k.B0
    g3 = -k.Km0 * x2 - k.H0 * x3
    phi1, phi2 = x1 * x1, x2 * x2

    # step 1
    z1 = x1
    alpha1 = -c1 * z1 - g1 - h1 * phi1
    a = -c1 - dg1 - 2.0 * h1 * x1
    a_x1 = 0.002 * sn - 2.0 * h1
    a_h1 = -2.0 * x1
    da1_h1 = -phi1  # d alpha1 / d th1_hat (other theta partials vanish)

    # step 2
    z2 = x2 - alpha1
    tau2_1 = phi1 * z1 - a * phi1 * z2
    tau2_2 = phi2 * z2
    n2 = (
        -z1
        - c2 * z2
        - g2
        + a * (x2 + g1)
        + a * phi1 * h1
        - phi2 * h2
        - gm1 * phi1 * tau2_1  # d alpha1/d th1_hat * gamma1 * tau2_1 = -x1^2 gamma1 tau2_1
    )
    alpha2 = n2 / k.D0
    # partial derivatives of n2 = D0*alpha2; tau2_1 = x1^3 - a x1^2 z2
    dtau_x1 = 3.0 * x1**2 - a_x1 * phi1 * z2 - a * 2.0 * x1 * z2 - a * phi1 * (-a)
    dtau_x2 = -a * phi1
    dtau_h1 = -a_h1 * phi1 * z2 - a * phi1 * phi1
    n2_x1 = (
        -1.0
        + c2 * a
        - dg2_x1
        + a_x1 * (x2 + g1)
        + a * dg1
        + a_x1 * phi1 * h1
        + a * 2.0 * x1 * h1
        - gm1 * (2.0 * x1 * tau2_1 + phi1 * dtau_x1)
    )
    n2_x2 = -c2 - dg2_x2 + a - 2.0 * x2 * h2 - gm1 * phi1 * dtau_x2
    n2_h1 = -c2 * phi1 + a_h1 * (x2 + g1) + a_h1 * phi1 * h1 + a * phi1 - gm1 * phi1 * dtau_h1
    n2_h2 = -phi2
    a2_x1, a2_x2, a2_h1, a2_h2 = (d / k.D0 for d in (n2_x1, n2_x2, n2_h1, n2_h2))

    # step 3
    z3 = x3 - alpha2
    w3_1 = -a2_x1 * phi1
    w3_2 = -a2_x2 * phi2
    tau3_1 = tau2_1 + w3_1 * z3
    tau3_2 = tau2_2 + w3_2 * z3
    v = (
        -k.D0 * z2
        - c3 * z3
        - g3
        + a2_x1 * (x2 + g1)
        + a2_x2 * (k.D0 * x3 + g2)
        - (w3_1 * h1 + w3_2 * h2)
        + a2_h1 * gm1 * tau3_1
        + a2_h2 * gm2 * tau3_2
        + z2 * da1_h1 * gm1 * w3_1
    )
    u = v / (k.M0 * g)
    tau3_3 = k.M0 * x3 * x3 * u * z3
    h3_dot = gm3 * tau3_3
    if mode == "clamped" or (mode == "projected" and h3 <= gains.theta3_min and h3_dot < 0.0):
        h3_dot = 0.0  # projection keeps th3_hat >= theta3_min
    return BSTerms(
        z=(z1, z2, z3),
        alpha1=alpha1,
        alpha2=alpha2,
        da1=(a, da1_h1, 0.0),
        da2=(a2_x1, a2_x2, a2_h1, a2_h2),
        tau2=(tau2_1, tau2_2, 0.0),
        w3_12=(w3_1, w3_2),
        v=v,
        u=u,
        tau3=(tau3_1, tau3_2, tau3_3),
        theta_hat_dot=(gm1 * tau3_1, gm2 * tau3_2, h3_dot),
    )


def control_bs(s: Sequence[float], plant: Any = None, gains: Any = None) -> float:
    """Adaptive backstepping control law u."""
    return bs_terms(s, plant, gains).u


def rhs_bs(t: float, s: Sequence[float], theta, plant: Any = None, gains: Any = None):
    """Closed-loop right-hand side under adaptive backstepping (``t`` unused)."""
    bt = bs_terms(s, plant, gains)
    return np.array(plant_rhs(s[:3], bt.u, theta, plant) + list(bt.theta_hat_dot))


def lyapunov_bs(s: Sequence[float], theta: Sequence[float], plant: Any = None, gains: Any = None):
    """Backstepping Lyapunov function V_bs of the specification, section 4."""
    gains = BSGains() if gains is None else gains
    z = bs_terms(s, plant, gains).z
    v = 0.5 * sum(zi * zi for zi in z)
    for i in range(3):
        v += 0.5 * (float(theta[i]) - float(s[3 + i])) ** 2 / float(gains.gamma[i])
    return v


# --------------------------------------------------------------------------------------------
# I&I with theta3 adapted by dynamic extension ("ii_ext")
# --------------------------------------------------------------------------------------------


@dataclass
class IIExtTerms:
    """Intermediate quantities of the "ii_ext" design at one state.

    ``est`` = (vt1, vt2, vt3), the estimates th_hat + beta(x); ``f_hat`` = (f1_hat, f2_hat,
    f3_hat); ``dalpha`` = (d alpha/d x1, d alpha/d x2, d alpha/d x3, d alpha/d th2_hat,
    d alpha/d vt3), partials of alpha(x1, x2, x3, th2_hat, vt3) with vt3 held fixed;
    ``psi`` = (psi1, psi2, psi3); ``v`` = u' (the controller's output); ``theta_hat_dot`` the
    estimator.
    """

    est: tuple
    f_hat: tuple
    phi: float
    dphi: float
    zeta: float
    gain: float
    alpha: float
    dalpha: tuple
    alpha_dot_known: float
    psi: tuple
    e4: float
    v: float
    theta_hat_dot: tuple


def ii_ext_estimates(s: Sequence[float], plant: Any = None, gains: Any = None) -> np.ndarray:
    """The estimates vt = th_hat + beta(x) of "ii_ext" (beta3 = gamma3*M0*x3^3*x4/3)."""
    k = consts(plant)
    gains = IIExtGains() if gains is None else gains
    x1, x2, x3, h1, h2, h3, x4 = (float(v) for v in s[:7])
    return np.array(
        [
            h1 + gains.k1 * x1**3,
            h2 + gains.k2 * x2**3,
            h3 + gains.gamma3 * k.M0 * x3**3 * x4 / 3.0,
        ]
    )


def ii_ext_input_gain(s: Sequence[float], plant: Any = None, gains: Any = None) -> float:
    """The estimated input gain 1 + vt3*x3^2 of "ii_ext"."""
    return 1.0 + float(ii_ext_estimates(s, plant, gains)[2]) * float(s[2]) ** 2


def _ii_ext_alpha_parts(x1, x2, x3, h2, vt3, k: Consts, gains: Any) -> tuple:
    """alpha(x1, x2, x3, th2_hat, vt3) and its five partial derivatives (vt3 held fixed).

    Derivation (vt2 = h2 + k2 x2^3, q = 2 x2 vt2/D0, K = delta + kappa phi'^2, g = 1 + vt3 x3^2)::

        f2    = D0 x3 + x2^2 vt2 - B0 x2 - N0 sin(x1)
        phi   = x2^2 vt2/D0,  phi' = (2 x2 vt2 + 3 k2 x2^4)/D0,  phi'' = (2 vt2 + 18 k2 x2^3)/D0
        zeta  = x3 + phi
        n     = -K zeta + Km0 x2 + H0 x3 - q f2,   alpha = n/(M0 g)
        n_x1  = q N0 cos(x1)
        n_x2  = -2 kappa phi' phi'' zeta - K phi' + Km0 - q_x2 f2 - q (D0 phi' - B0)
        n_x3  = -K + H0 - q D0
        n_h2  = -2 kappa phi' (2 x2/D0) zeta - K x2^2/D0 - (2 x2/D0) f2 - q x2^2
        with q_x2 = (2 vt2 + 6 k2 x2^3)/D0; alpha_x3 = n_x3/(M0 g) - alpha 2 vt3 x3/g and
        alpha_vt3 = -alpha x3^2/g (the other partials are n_*/(M0 g)).
    """
    vt2 = h2 + gains.k2 * x2**3
    f2 = k.D0 * x3 + x2 * x2 * vt2 - k.B0 * x2 - k.N0 * math.sin(x1)
    phi = x2 * x2 * vt2 / k.D0
    dphi = (2.0 * x2 * vt2 + 3.0 * gains.k2 * x2**4) / k.D0
    ddphi = (2.0 * vt2 + 18.0 * gains.k2 * x2**3) / k.D0
    zeta = x3 + phi
    q = 2.0 * x2 * vt2 / k.D0
    q_x2 = (2.0 * vt2 + 6.0 * gains.k2 * x2**3) / k.D0
    kk = gains.delta + gains.kappa * dphi * dphi
    g = 1.0 + vt3 * x3 * x3
    if not g > SINGULAR_GAIN:
        raise ValueError(f"singular input gain 1 + vt3*x3^2 = {g!r}")
    den = k.M0 * g
    n = -kk * zeta + k.Km0 * x2 + k.H0 * x3 - q * f2
    n_x1 = q * k.N0 * math.cos(x1)
    n_x2 = (
        -2.0 * gains.kappa * dphi * ddphi * zeta
        - kk * dphi
        + k.Km0
        - q_x2 * f2
        - q * (k.D0 * dphi - k.B0)
    )
    n_x3 = -kk + k.H0 - q * k.D0
    n_h2 = (
        -2.0 * gains.kappa * dphi * (2.0 * x2 / k.D0) * zeta
        - kk * x2 * x2 / k.D0
        - (2.0 * x2 / k.D0) * f2
        - q * x2 * x2
    )
    alpha = n / den
    dalpha = (
        n_x1 / den,
        n_x2 / den,
        n_x3 / den - alpha * 2.0 * vt3 * x3 / g,
        n_h2 / den,
        -alpha * x3 * x3 / g,
    )
    return alpha, dalpha, f2, phi, dphi, zeta, g


def ii_ext_alpha(
    x: Sequence[float], th2_hat: float, vt3: float, plant: Any = None, gains: Any = None
) -> float:
    """The virtual law alpha(x1, x2, x3, th2_hat, vt3) of "ii_ext" (the target of x4 = u)."""
    gains = IIExtGains() if gains is None else gains
    x1, x2, x3 = (float(v) for v in x[:3])
    return _ii_ext_alpha_parts(x1, x2, x3, float(th2_hat), float(vt3), consts(plant), gains)[0]


def ii_ext_terms(s: Sequence[float], plant: Any = None, gains: Any = None) -> IIExtTerms:
    """All "ii_ext" quantities at the 7-state ``s`` = (x1, x2, x3, th_hat1..3, x4)."""
    k = consts(plant)
    gains = IIExtGains() if gains is None else gains
    x1, x2, x3, h1, h2, h3, x4 = (float(v) for v in s[:7])
    vt1, vt2, vt3 = (float(v) for v in ii_ext_estimates(s, plant, gains))
    alpha, da, f2, phi, dphi, zeta, g = _ii_ext_alpha_parts(x1, x2, x3, h2, vt3, k, gains)
    f1 = x2 + vt1 * x1 * x1 + 0.2 * math.sin(0.1 * x1)
    f3 = k.M0 * g * x4 - k.Km0 * x2 - k.H0 * x3
    phi3 = k.M0 * x3 * x3 * x4
    h1_dot = -3.0 * gains.k1 * x1 * x1 * f1
    h2_dot = -3.0 * gains.k2 * x2 * x2 * f2
    alpha_dot_known = da[0] * f1 + da[1] * f2 + da[2] * f3 + da[3] * h2_dot
    psi = (da[0], da[1], da[2] + gains.gamma3 * phi3 * da[4])
    e4 = x4 - alpha
    v = (
        alpha_dot_known
        - gains.c4 * e4
        - k.M0 * g * zeta
        - gains.kappa * e4 * (psi[0] ** 2 + psi[1] ** 2 + psi[2] ** 2)
    )
    # the second term cancels d beta3/d x4 * x4' = (gamma3 M0 x3^3/3) v in vt3'
    h3_dot = -gains.gamma3 * phi3 * f3 - gains.gamma3 * k.M0 * x3**3 / 3.0 * v
    return IIExtTerms(
        est=(vt1, vt2, vt3),
        f_hat=(f1, f2, f3),
        phi=phi,
        dphi=dphi,
        zeta=zeta,
        gain=g,
        alpha=alpha,
        dalpha=da,
        alpha_dot_known=alpha_dot_known,
        psi=psi,
        e4=e4,
        v=v,
        theta_hat_dot=(h1_dot, h2_dot, h3_dot),
    )


def control_ii_ext(s: Sequence[float], plant: Any = None, gains: Any = None) -> float:
    """The plant input of "ii_ext": u = x4, a state (checked for a singular estimated gain)."""
    g = ii_ext_input_gain(s, plant, gains)
    if not g > SINGULAR_GAIN:
        raise ValueError(f"singular input gain 1 + vt3*x3^2 = {g!r}")
    return float(s[6])


def ii_ext_v(s: Sequence[float], plant: Any = None, gains: Any = None) -> float:
    """The controller's output v = u' of "ii_ext"."""
    return ii_ext_terms(s, plant, gains).v


def estimator_ii_ext(s: Sequence[float], plant: Any = None, gains: Any = None) -> list:
    """The "ii_ext" update laws (th1_hat', th2_hat', th3_hat')."""
    return list(ii_ext_terms(s, plant, gains).theta_hat_dot)


def rhs_ii_ext(t: float, s: Sequence[float], theta, plant: Any = None, gains: Any = None):
    """The 7-state "ii_ext" closed-loop right-hand side (``t`` unused): plant, estimator, v."""
    tm = ii_ext_terms(s, plant, gains)
    return np.array(plant_rhs(s[:3], float(s[6]), theta, plant) + list(tm.theta_hat_dot) + [tm.v])


def ii_ext_z(s: Sequence[float], theta: Sequence[float], plant: Any = None, gains: Any = None):
    """The "ii_ext" estimation error z = vt - theta = th_hat + beta(x) - theta."""
    return ii_ext_estimates(s, plant, gains) - np.asarray(theta, float)[:3]


def ii_ext_weights(gains: Any = None) -> tuple:
    """The weights (p1, p2, p3) of z1^2/2, z2^2/2, z3^2/2 in the "ii_ext" Lyapunov function.

    p1 = 1/(12 kappa k1), p2 = 1/(6 kappa k2), p3 = (1/(2 delta) + 1/(4 kappa))/gamma3: the
    smallest weights for which completing the squares gives
    U' <= -(delta/2) zeta^2 - c4 e4^2.
    """
    gains = IIExtGains() if gains is None else gains
    return (
        1.0 / (12.0 * gains.kappa * gains.k1),
        1.0 / (6.0 * gains.kappa * gains.k2),
        (1.0 / (2.0 * gains.delta) + 1.0 / (4.0 * gains.kappa)) / gains.gamma3,
    )


def lyapunov_ii_ext(s: Sequence[float], theta, plant: Any = None, gains: Any = None) -> float:
    """U = zeta^2/2 + e4^2/2 + sum p_i z_i^2/2 of "ii_ext"."""
    gains = IIExtGains() if gains is None else gains
    tm = ii_ext_terms(s, plant, gains)
    z = ii_ext_z(s, theta, plant, gains)
    p = ii_ext_weights(gains)
    return 0.5 * (tm.zeta**2 + tm.e4**2 + sum(pi * zi * zi for pi, zi in zip(p, z)))


def ii_ext_initial_input(
    x0: Sequence[float],
    theta_hat0: Sequence[float] | None = None,
    plant: Any = None,
    gains: Any = None,
) -> float:
    """x4(0) = u(0) for which e4(0) = 0.

    x4 = alpha(x0, th2_hat, th3_hat + c x4) with c = gamma3 M0 x3^3/3. Since
    alpha = n/(M0 (1 + vt3 x3^2)) with n independent of x4, this is the quadratic

        a x4^2 + b x4 - n = 0,   a = M0 c x3^2 = gamma3 M0^2 x3^5/3,   b = M0 (1 + th3_hat x3^2).

    The root that tends to the static law n/b as gamma3 -> 0 is 2n/(b + sign(b) sqrt(b^2 + 4an)),
    written so that it stays accurate as a -> 0 (x3 = 0 gives a = 0 and x4 = n/b exactly).
    """
    k = consts(plant)
    gains = IIExtGains() if gains is None else gains
    h = (0.0, 0.0, 0.0) if theta_hat0 is None else tuple(float(v) for v in theta_hat0)
    x1, x2, x3 = (float(v) for v in x0[:3])
    b = k.M0 * (1.0 + h[2] * x3 * x3)
    if not b > SINGULAR_GAIN * k.M0:
        raise ValueError(f"singular input gain 1 + th3_hat*x3^2 = {b / k.M0!r} at the start")
    # n = alpha * M0 * g for any vt3: evaluate alpha at vt3 = th3_hat
    n = _ii_ext_alpha_parts(x1, x2, x3, h[1], h[2], k, gains)[0] * b
    a = gains.gamma3 * k.M0 * k.M0 * x3**5 / 3.0
    disc = b * b + 4.0 * a * n
    if not disc >= 0.0:
        raise ValueError(
            "no real initial input makes e4(0) = 0 (the quadratic in x4 has discriminant "
            f"{disc!r} < 0): the start is outside the reach of this gamma3"
        )
    x4 = 2.0 * n / (b + math.sqrt(disc))
    g = 1.0 + (h[2] + gains.gamma3 * k.M0 * x3**3 * x4 / 3.0) * x3 * x3
    if not g > SINGULAR_GAIN:
        raise ValueError(f"singular input gain 1 + vt3*x3^2 = {g!r} at the start")
    return x4


# --------------------------------------------------------------------------------------------
# Dispatch by controller name
# --------------------------------------------------------------------------------------------


def control(s: Sequence[float], controller: str, plant: Any = None, gains: Any = None) -> float:
    """Control input u of ``controller`` at state ``s`` (for "ii_ext" the state x4)."""
    if controller == "ii":
        return control_ii(s, plant, gains)
    if controller == "ii_paper":
        return control_ii_paper(s, plant, gains)
    if controller == "bs":
        return control_bs(s, plant, gains)
    if controller == "ii_ext":
        return control_ii_ext(s, plant, gains)
    raise ValueError(f"unknown controller {controller!r}")


def rhs(s: Sequence[float], theta, controller: str, plant: Any = None, gains: Any = None):
    """Closed-loop right-hand side of ``controller`` at state ``s``."""
    if controller == "ii":
        return rhs_ii(0.0, s, theta, plant, gains)
    if controller == "ii_paper":
        return rhs_ii_paper(0.0, s, theta, plant, gains)
    if controller == "bs":
        return rhs_bs(0.0, s, theta, plant, gains)
    if controller == "ii_ext":
        return rhs_ii_ext(0.0, s, theta, plant, gains)
    raise ValueError(f"unknown controller {controller!r}")


def _rhs_and_u(s, theta, controller: str, plant: Any, gains: Any, mode="projected") -> tuple:
    """Right-hand side and u together (the reference integrator needs both per stage)."""
    if controller == "bs":
        bt = bs_terms(s, plant, gains, mode=mode)
        return plant_rhs(s[:3], bt.u, theta, plant) + list(bt.theta_hat_dot), bt.u
    if controller == "ii_ext":
        return list(rhs_ii_ext(0.0, s, theta, plant, gains)), float(s[6])
    u = control_ii(s, plant, gains, paper=controller == "ii_paper")
    return plant_rhs(s[:3], u, theta, plant) + estimator_ii(s, plant, gains), u


def lyapunov(s: Sequence[float], theta, controller: str, plant: Any = None, gains: Any = None):
    """Lyapunov function of ``controller``."""
    if controller in ("ii", "ii_paper"):
        return lyapunov_ii(s, theta, gains, plant=plant)
    if controller == "bs":
        return lyapunov_bs(s, theta, plant, gains)
    if controller == "ii_ext":
        return lyapunov_ii_ext(s, theta, plant, gains)
    raise ValueError(f"unknown controller {controller!r}")


def estimation_error(
    s: Sequence[float], theta, controller: str, gains: Any = None, plant: Any = None
) -> float:
    """Final estimation error of the specification, section 6.

    For "ii_ext" it is |th_hat + beta(x) - theta| with beta3 = gamma3*M0*x3^3*x4/3, which
    needs the plant (``None``: the paper's).
    """
    if controller in ("ii", "ii_paper"):
        return float(np.linalg.norm(ii_z(s, theta, gains)))
    if controller == "ii_ext":
        return float(np.linalg.norm(ii_ext_z(s, theta, plant, gains)))
    return float(np.linalg.norm(np.asarray(s[3:6], float) - np.asarray(theta, float)))


# --------------------------------------------------------------------------------------------
# Operating conditions: input saturation, a plant that differs from the model, a load torque
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Conditions:
    """The conditions a closed loop may run under, besides the nominal case.

    ``u_max``: the plant receives sat(u) = clip(u, -u_max, u_max) (``inf``: no limit). The
    controller's own equations (estimators, the "ii_ext" state x4) keep the commanded u.
    ``plant_true``: the plant whose vector field is integrated (``None``: the nominal plant the
    controller is designed for). ``disturbance`` = (d0, d1, omega): the load torque
    tau_d(t) = d0 + d1*sin(omega*t) on the joint, D*q'' + B*q' + N*sin(q) = tau + tau_d, so
    x2' gains tau_d(t)/D of the true plant.
    """

    u_max: float = math.inf
    plant_true: Any = None
    disturbance: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        u_max = float(self.u_max)
        if not u_max > 0.0:
            raise ValueError(f"u_max: must be > 0, got {u_max!r}")
        dist = tuple(float(v) for v in self.disturbance)
        if len(dist) != 3 or not all(math.isfinite(v) for v in dist):
            raise ValueError(f"disturbance: expected 3 finite numbers, got {dist!r}")
        if self.plant_true is not None and not (self.plant_true.D > 0 and self.plant_true.M > 0):
            raise ValueError("plant_true: D and M must be > 0")
        object.__setattr__(self, "u_max", u_max)
        object.__setattr__(self, "disturbance", dist)

    def tau_d(self, t: float) -> float:
        """The load torque d0 + d1*sin(omega*t) at time ``t``."""
        d0, d1, omega = self.disturbance
        return d0 + d1 * math.sin(omega * t)

    def saturate(self, u: Any) -> Any:
        """What the plant receives for the commanded input(s) ``u``."""
        if math.isinf(self.u_max):
            return u
        if np.ndim(u):
            return np.clip(u, -self.u_max, self.u_max)
        return min(max(float(u), -self.u_max), self.u_max)


#: The three smooth pieces of sat(u): u itself, +u_max and -u_max.
SAT_PIECES = ("free", "upper", "lower")


def sat_piece(u_cmd: float, u_max: float) -> str:
    """The piece of sat that applies to the commanded input ``u_cmd``."""
    if u_cmd > u_max:
        return "upper"
    if u_cmd < -u_max:
        return "lower"
    return "free"


def anti_windup(controller: str, gains: Any, u_max: float) -> bool:
    """Whether ``controller`` confines its input state x4 to the limit ``u_max``."""
    return controller == "ii_ext" and gains.anti_windup and math.isfinite(u_max)


#: The anti-windup's layer below the limit, as a fraction of u_max (the core's AW_LAYER).
AW_LAYER = 0.01


def anti_windup_rate(x4: float, v: float, u_max: float) -> float:
    """The anti-windup's x4' from the law's v: v, scaled by room/layer within the layer of
    width AW_LAYER*u_max below the limit that v pushes towards (room: the distance to that
    limit, negative beyond it)."""
    room = u_max - x4 if v > 0.0 else u_max + x4
    layer = AW_LAYER * u_max
    return v * (room / layer) if room < layer else v


def _controller_part(
    s, controller: str, plant: Any, gains: Any, mode="projected", u_max: float = math.inf
) -> tuple:
    """The commanded u and the controller's own derivatives, all from the nominal plant.

    The derivatives are the estimator (th_hat') and, for "ii_ext", x4' = v (with anti-windup
    under a finite ``u_max``, the projected rate of :func:`anti_windup_rate`, which th3_hat's
    cancelling term -(gamma3 M0 x3^3/3) x4' uses too); none of them depends on what the plant
    actually receives or on the true plant.
    """
    if controller == "bs":
        bt = bs_terms(s, plant, gains, mode=mode)
        return bt.u, list(bt.theta_hat_dot)
    if controller == "ii_ext":
        tm = ii_ext_terms(s, plant, gains)
        if not anti_windup(controller, gains, u_max):
            return float(s[6]), list(tm.theta_hat_dot) + [tm.v]
        rate = anti_windup_rate(float(s[6]), tm.v, u_max)
        k = consts(plant)
        h3_dot = tm.theta_hat_dot[2] + gains.gamma3 * k.M0 * float(s[2]) ** 3 / 3 * (tm.v - rate)
        return float(s[6]), [tm.theta_hat_dot[0], tm.theta_hat_dot[1], h3_dot, rate]
    return control_ii(s, plant, gains, paper=controller == "ii_paper"), estimator_ii(
        s, plant, gains
    )


def rhs_conditions(
    t: float,
    s: Sequence[float],
    theta,
    controller: str,
    plant: Any = None,
    gains: Any = None,
    cond: Conditions | None = None,
    *,
    mode: str = "projected",
    piece: str | None = None,
) -> tuple:
    """Closed-loop right-hand side under ``cond``: (derivative list, u commanded, u received).

    The plant's vector field uses ``cond.plant_true`` (or the nominal ``plant``), the received
    input sat(u) and the load torque at ``t``; the controller's part uses the nominal plant and
    the commanded u. ``piece`` (one of :data:`SAT_PIECES`) forces a smooth piece of sat, which
    the reference integrator needs between the saturation switches; ``None`` applies sat itself.
    """
    cond = Conditions() if cond is None else cond
    gains = default_gains(controller) if gains is None else gains
    u_cmd, ctrl = _controller_part(s, controller, plant, gains, mode, cond.u_max)
    if piece is None:
        u_rec = cond.saturate(u_cmd)
    elif piece == "free":
        u_rec = u_cmd
    elif piece == "upper":
        u_rec = cond.u_max
    elif piece == "lower":
        u_rec = -cond.u_max
    else:
        raise ValueError(f"unknown piece {piece!r}")
    true_plant = plant if cond.plant_true is None else cond.plant_true
    xdot = plant_rhs(s[:3], u_rec, theta, true_plant)
    if cond.disturbance != (0.0, 0.0, 0.0):
        xdot[1] += consts(true_plant).D0 * cond.tau_d(t)
    return xdot + ctrl, u_cmd, u_rec


def _saturation_events(piece: str, u_max: float, n: int, controller: str, plant: Any, gains: Any):
    """Terminal events where the commanded u leaves the current piece of sat.

    Free: u_cmd rises through u_max or falls through -u_max. Upper (lower): u_cmd falls back
    through u_max (rises back through -u_max). The events return the index of the piece
    entered, through their ``enter`` attribute.
    """

    def u_cmd(y: np.ndarray) -> float:
        if controller == "ii_ext":
            return float(y[6])  # the state x4 (a watched event needs nothing else)
        # u does not depend on the projection piece of "bs" (only th3_hat' does)
        return float(control(y[:n], controller, plant, gains))

    def up(t: float, y: np.ndarray) -> float:
        return u_cmd(y) - u_max

    def down(t: float, y: np.ndarray) -> float:
        return u_cmd(y) + u_max

    if piece == "free":
        up.direction, up.enter = 1.0, "upper"
        down.direction, down.enter = -1.0, "lower"
        events = [up, down]
    elif piece == "upper":
        up.direction, up.enter = -1.0, "free"
        events = [up]
    else:
        down.direction, down.enter = 1.0, "free"
        events = [down]
    for ev in events:
        ev.terminal = True
    return events


# --------------------------------------------------------------------------------------------
# Reference integration
# --------------------------------------------------------------------------------------------


class PiecewiseSolution:
    """Dense output glued from the smooth segments of a reference integration."""

    def __init__(self, rows: int = 9) -> None:
        self.rows = rows  # state and the three integrals
        self.starts: list = []
        self.pieces: list = []

    def append(self, t0: float, piece: Any) -> None:
        self.starts.append(t0)
        self.pieces.append(piece)

    def __call__(self, t: Any) -> np.ndarray:
        t = np.asarray(t, float)
        flat = np.atleast_1d(t)
        idx = np.clip(np.searchsorted(self.starts, flat, side="right") - 1, 0, None)
        out = np.empty((self.rows, flat.size))
        for k in np.unique(idx):
            sel = idx == k
            out[:, sel] = self.pieces[k](flat[sel])
        return out if t.ndim else out[:, 0]


@dataclass
class Reference:
    """A reference trajectory.

    ``status`` is ``"ok"``, ``"diverged"`` (some |state| reached ``diverge_above``),
    ``"singular"`` (the input gain reached ``SINGULAR_GAIN``) or ``"solver_failure"`` (SciPy
    could not continue, e.g. the step size underflowed at a finite-time singularity).
    ``integrals`` holds (IAE, ISE, u energy) over ``[0, t_end]``, integrated as extra states;
    the u energy is that of the input the plant received. States have :func:`state_size`
    components (7 for "ii_ext", whose last one is the commanded u). ``conditions`` are the
    operating conditions of the run (:class:`Conditions`; the nominal case by default).
    """

    controller: str
    theta: np.ndarray
    plant: Any
    gains: Any
    status: str
    t_end: float
    state_end: np.ndarray
    integrals: np.ndarray
    sol: PiecewiseSolution
    message: str = ""
    n_segments: int = 1
    t_eval: np.ndarray | None = None
    states: np.ndarray | None = field(default=None, repr=False)
    conditions: Conditions = field(default_factory=Conditions)

    @property
    def n_state(self) -> int:
        """Length of the closed-loop state (6, or 7 for "ii_ext")."""
        return state_size(self.controller, self.gains)

    def state(self, t: Any) -> np.ndarray:
        """Dense reference state(s) at time(s) ``t`` within ``[0, t_end]``, shape (..., n)."""
        return np.moveaxis(self.sol(np.asarray(t, float))[: self.n_state], 0, -1)

    def integral(self, t: Any) -> np.ndarray:
        """(IAE, ISE, u energy) over ``[0, t]``, shape (..., 3)."""
        return np.moveaxis(self.sol(np.asarray(t, float))[self.n_state :], 0, -1)

    def u_cmd(self, t: Any) -> np.ndarray:
        """The commanded control input at time(s) ``t`` (evaluated from the dense state)."""
        st = np.atleast_2d(self.state(t))
        out = np.array([control(row, self.controller, self.plant, self.gains) for row in st])
        return out if np.ndim(t) else out[0]

    def u(self, t: Any) -> np.ndarray:
        """The input the plant received at time(s) ``t``: sat(u_cmd) (u_cmd without a limit)."""
        return self.conditions.saturate(self.u_cmd(t))


def _bs_mode(s: np.ndarray, plant: Any, gains: Any) -> str:
    """Which smooth piece of the projected backstepping update applies at ``s``.

    The unprojected th3_hat' is gamma3*M0*x3^2*u*z3, so on the boundary its sign just after
    ``s`` is that of u*z3 even when x3 = 0 makes it vanish at ``s`` itself (e.g. x3(0) = 0).
    """
    bt = bs_terms(s, plant, gains, mode="free")
    if s[5] <= gains.theta3_min and bt.u * bt.z[2] < 0.0:
        return "clamped"
    return "free"


def _projection_events(mode: str, plant: Any, gains: Any) -> list:
    """Terminal events where the projected th3_hat update changes between its pieces.

    Free: th3_hat falls to theta3_min. Clamped: the unprojected th3_hat' = gamma3*M0*x3^2*u*z3
    turns positive, i.e. u or z3 changes sign. The factors are watched separately because u and
    z3 can cross zero within a fraction of a millisecond of each other (a short window where
    th3_hat' > 0 that a sign test of the product at step ends would miss).
    """
    if mode == "free":

        def reach_min(t: float, y: np.ndarray) -> float:
            return y[5] - gains.theta3_min

        reach_min.terminal = True
        reach_min.direction = -1.0
        return [reach_min]

    def u_zero(t: float, y: np.ndarray) -> float:
        return bs_terms(y[:6], plant, gains, mode="clamped").u

    def z3_zero(t: float, y: np.ndarray) -> float:
        return bs_terms(y[:6], plant, gains, mode="clamped").z[2]

    for ev in (u_zero, z3_zero):
        ev.terminal = True
    return [u_zero, z3_zero]


def simulate(
    controller: str,
    theta: Sequence[float],
    x0: Sequence[float],
    theta_hat0: Sequence[float] | None = None,
    *,
    t_final: float = 20.0,
    t_eval: np.ndarray | None = None,
    plant: Any = None,
    gains: Any = None,
    rtol: float = 1e-12,
    atol: float = 1e-14,
    diverge_above: float = 1e4,
    max_segments: int = 10_000,
    u_max: float | None = None,
    plant_true: Any = None,
    disturbance: Sequence[float] | None = None,
) -> Reference:
    """Integrate a closed loop with SciPy's DOP853 and terminal failure events.

    The state is augmented with the three integral metrics, so they are computed by the same
    high-order quadrature as the trajectory itself. The integration is split wherever the
    right-hand side is not smooth, so that DOP853 never steps across a kink:

    - at every zero of x1 (the IAE integrand |x1| is integrated as sign*x1 in between);
    - for "bs", where th3_hat reaches theta3_min while decreasing (from there th3_hat' = 0,
      the projection) and where the unprojected th3_hat' turns positive again (a sign change
      of u or z3 while clamped).

    For "ii_ext", ``x0`` is (x1, x2, x3), and then x4(0) = u(0) is the value that makes
    e4(0) = 0 (:func:`ii_ext_initial_input`), or (x1, x2, x3, x4) to set u(0) explicitly; the
    singular event watches the estimated gain 1 + vt3*x3^2.

    ``u_max``, ``plant_true`` and ``disturbance`` set the operating conditions
    (:class:`Conditions`; each ``None`` by default, the nominal loop, which is then integrated
    by exactly the same arithmetic as without them). The controller always computes with
    ``plant``. With a finite ``u_max`` the integration is also split where the commanded u
    crosses +-u_max, and each segment integrates one smooth piece of sat (u, +u_max or -u_max).
    sat is continuous, so the right-hand side is continuous at a switch and only its time
    derivative jumps: an error dt in a located switch time changes the state by
    O(|jump of f'| * dt^2). The switch times are roots of the DOP853 dense output (accurate to
    about the integration tolerance) refined by SciPy's event locator to a few ulps, so the
    reference keeps its smooth-case accuracy (~rtol relative) across the kinks.
    """
    if controller not in CONTROLLERS_EXT:
        raise ValueError(f"unknown controller {controller!r}")
    gains = default_gains(controller) if gains is None else gains
    theta = np.asarray(theta, float)
    th0 = np.zeros(3) if theta_hat0 is None else np.asarray(theta_hat0, float)
    x0 = np.asarray(x0, float)
    n = state_size(controller, gains)
    if u_max is None and plant_true is None and disturbance is None:
        cond = None  # the nominal loop, through the original right-hand side
    else:
        cond = Conditions(
            u_max=math.inf if u_max is None else u_max,
            plant_true=plant_true,
            disturbance=(0.0, 0.0, 0.0) if disturbance is None else tuple(disturbance),
        )
    # with anti-windup x4 stays within the limit (to the integrator's error), so the received
    # input is x4 and sat never switches
    saturating = (
        cond is not None
        and math.isfinite(cond.u_max)
        and not anti_windup(controller, gains, cond.u_max)
    )
    if controller == "ii_ext":
        u0 = x0[3] if x0.size > 3 else ii_ext_initial_input(x0, th0, plant, gains)
        if cond is not None and anti_windup(controller, gains, cond.u_max):
            u0 = min(max(u0, -cond.u_max), cond.u_max)
        y = np.concatenate([x0[:3], th0, [u0], np.zeros(3)])

        def gain_of(s: np.ndarray) -> float:
            return ii_ext_input_gain(s, plant, gains)

    else:
        # th4_hat(0) = 0 with a load estimate
        y = np.concatenate([x0, th0, np.zeros(n - 6), np.zeros(3)])
        gain_of = input_gain
    if not gain_of(y[:n]) > SINGULAR_GAIN:
        raise ValueError("singular input gain at the initial state")

    def diverged(t: float, y: np.ndarray) -> float:
        return float(np.max(np.abs(y[:n]))) - diverge_above

    diverged.terminal = True
    diverged.direction = 1.0

    def singular(t: float, y: np.ndarray) -> float:
        return gain_of(y[:n]) - SINGULAR_GAIN

    singular.terminal = True
    singular.direction = -1.0

    sol = PiecewiseSolution(n + 3)
    t0, status, message, n_seg = 0.0, "ok", "", 0
    # the projection piece persists across x1 zeros and toggles only at its own switch events
    # (re-deciding it from the state there would see the root's rounding, not the direction)
    mode = _bs_mode(y[:6], plant, gains) if controller == "bs" else "projected"
    # the piece of sat likewise changes only at its own events
    piece = "free"
    if saturating:
        piece = sat_piece(_controller_part(y[:n], controller, plant, gains)[0], cond.u_max)
    while True:
        n_seg += 1
        if n_seg > max_segments:
            raise RuntimeError("too many smooth segments (chattering?)")
        s0 = y[:n]
        # sign of x1 on this segment (x1 = 0 at a restart: the side it moves to)
        sign = math.copysign(
            1.0, s0[0] if s0[0] != 0.0 else rhs(s0, theta, controller, plant, gains)[0]
        )
        if mode == "clamped":
            y[5] = gains.theta3_min  # on the boundary exactly

        def fun(t: float, y: np.ndarray, sign=sign, mode=mode, piece=piece) -> np.ndarray:
            s = y[:n]
            if not gain_of(s) > SINGULAR_GAIN:  # also catches NaN
                # only inside a trial stage beyond the singular event: make the solver shrink
                # the step so that the event locator (not an exception) ends the integration
                return np.full(n + 3, np.nan)
            if cond is None:
                ds, u = _rhs_and_u(s, theta, controller, plant, gains, mode)
            else:
                ds, _, u = rhs_conditions(
                    t, s, theta, controller, plant, gains, cond, mode=mode, piece=piece
                )
            return np.array(ds + [sign * s[0], s[0] * s[0], u * u])

        def x1_zero(t: float, y: np.ndarray, sign=sign) -> float:
            return sign * y[0]

        x1_zero.terminal = True
        x1_zero.direction = -1.0
        events = [diverged, singular, x1_zero]
        if controller == "bs":
            events.extend(_projection_events(mode, plant, gains))
        sat_events = []
        if saturating:
            sat_events = _saturation_events(piece, cond.u_max, n, controller, plant, gains)
            events.extend(sat_events)

        seg = solve_ivp(
            fun,
            (t0, t_final),
            y,
            method="DOP853",
            rtol=rtol,
            atol=atol,
            dense_output=True,
            events=events,
        )
        sol.append(t0, seg.sol)
        t_end = float(seg.t[-1])
        y = seg.y[:, -1].copy()
        if seg.status == 0:
            break
        if seg.status < 0:
            status, message = "solver_failure", str(seg.message)
            break
        if seg.t_events[0].size:
            status = "diverged"
            break
        if seg.t_events[1].size:
            status = "singular"
            break
        if t_end <= t0:
            raise RuntimeError(f"no progress at t = {t0} (mode {mode})")
        t0 = t_end
        entered = [
            ev.enter
            for ev, te in zip(sat_events, seg.t_events[len(events) - len(sat_events) :])
            if te.size
        ]
        if seg.t_events[2].size:
            y[0] = 0.0  # the event is the zero of x1
        elif entered:
            piece = entered[0]
        elif controller == "bs":
            mode = "free" if mode == "clamped" else "clamped"

    ref = Reference(
        controller=controller,
        theta=theta,
        plant=plant,
        gains=gains,
        status=status,
        t_end=t_end,
        state_end=y[:n].copy(),
        integrals=y[n:].copy(),
        sol=sol,
        message=message,
        n_segments=n_seg,
        conditions=Conditions() if cond is None else cond,
    )
    if t_eval is not None:
        te = np.asarray(t_eval, float)
        ref.t_eval = te
        states = np.full((te.size, n), np.nan)
        inside = te <= t_end
        if inside.any():
            states[inside] = ref.state(te[inside])
        ref.states = states
    return ref


# --------------------------------------------------------------------------------------------
# Metrics from a dense reference
# --------------------------------------------------------------------------------------------


def _refine_max(f: Callable[[float], float], ts: np.ndarray, vals: np.ndarray) -> tuple:
    """(max, argmax) of ``f`` near its largest sample, refined by golden-section search."""
    i = int(np.argmax(vals))
    lo, hi = float(ts[max(i - 1, 0)]), float(ts[min(i + 1, ts.size - 1)])
    gr = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - gr * (b - a), a + gr * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(80):
        if fc > fd:
            b, d, fd = d, c, fc
            c = b - gr * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + gr * (b - a)
            fd = f(d)
    candidates = [(float(vals[i]), float(ts[i])), (fc, c), (fd, d), (f(lo), lo), (f(hi), hi)]
    return max(candidates)


def reference_metrics(ref: Reference, n_samples: int = 200_001) -> dict:
    """The metrics of the specification, section 6, from a dense reference.

    Peaks come from a fine uniform sampling of the dense output, refined around the best sample
    by golden-section search (``t_u_peak`` is where |u| peaks); the settling time is the last
    band crossing located by bisection on the dense output. Integrals come from the augmented
    state.
    """
    t_end = ref.t_end
    ts = np.linspace(0.0, t_end, n_samples)
    st = ref.state(ts)
    x1 = st[:, 0]
    x10 = float(x1[0])
    u = ref.conditions.saturate(
        np.array([control(row, ref.controller, ref.plant, ref.gains) for row in st])
    )

    def abs_u(t: float) -> float:
        return abs(float(ref.u(t)))

    u_peak, t_u_peak = _refine_max(abs_u, ts, np.abs(u))

    if x10 == 0.0:
        overshoot = 0.0
    else:
        sgn = math.copysign(1.0, x10)
        opposite = -sgn * x1  # excursion to the side opposite x1(0)
        if np.max(opposite) <= 0.0:
            overshoot = 0.0
        else:

            def opp(t: float) -> float:
                return -sgn * float(ref.state(t)[0])

            overshoot = max(0.0, _refine_max(opp, ts, opposite)[0]) / abs(x10)

    band = max(0.02 * abs(x10), 1e-3)
    outside = np.abs(x1) > band
    if ref.status != "ok" or outside[-1]:
        settling = math.nan
    elif not outside.any():
        settling = 0.0
    else:
        j = int(np.nonzero(outside)[0][-1])  # last sample outside; j+1 is inside
        a, b = ts[j], ts[j + 1]
        for _ in range(100):
            m = 0.5 * (a + b)
            if abs(float(ref.state(m)[0])) > band:
                a = m
            else:
                b = m
        settling = 0.5 * (a + b)

    iae, ise, u_energy = (float(v) for v in ref.integrals)
    return {
        "iae": iae,
        "ise": ise,
        "u_energy": u_energy,
        "u_peak": u_peak,
        "t_u_peak": t_u_peak,
        "overshoot": overshoot,
        "settling_time": settling,
        "est_error": estimation_error(
            ref.state_end, ref.theta, ref.controller, ref.gains, ref.plant
        ),
    }
