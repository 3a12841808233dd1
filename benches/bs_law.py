"""The adaptive-backstepping ("bs") closed loop, derived with SymPy and printed as Python source.

The law is the three-step tuning-function design of the model specification, section 3
(Krstic, Kanellakopoulos and Kokotovic 1995, ch. 4), with the workload's plant constants and
ii_manip's default gains (``workload.BS_C``, ``BS_GAMMA``, ``BS_THETA3_MIN``) as exact
rationals. With phi1 = x1^2, phi2 = x2^2, g1 = 0.2 sin(0.1 x1), g2 = -B0 x2 - N0 sin x1,
g3 = -Km0 x2 - H0 x3 and Gamma = diag(gamma):

- step 1: z1 = x1, alpha1 = -c1 z1 - g1 - th1_hat phi1, tau1 = (phi1 z1, 0, 0);
- step 2: z2 = x2 - alpha1, w2 = (-dalpha1/dx1 phi1, phi2, 0), tau2 = tau1 + w2 z2,
  alpha2 = [-z1 - c2 z2 - g2 + dalpha1/dx1 (x2 + g1) - w2' th_hat
            + dalpha1/dth_hat Gamma tau2] / D0;
- step 3: z3 = x3 - alpha2, w3 = (-dalpha2/dx1 phi1, -dalpha2/dx2 phi2, M0 x3^2 u),
  tau3 = tau2 + w3 z3,
  v = -D0 z2 - c3 z3 - g3 + dalpha2/dx1 (x2 + g1) + dalpha2/dx2 (D0 x3 + g2)
      - (w3_1 th1_hat + w3_2 th2_hat) + dalpha2/dth_hat Gamma tau3 + z2 dalpha1/dth_hat Gamma w3,
  u = v / (M0 (1 + th3_hat x3^2)), th_hat' = Gamma tau3, and the projection: th3_hat' = 0 where
  th3_hat <= theta3_min and (Gamma tau3)_3 < 0.

SymPy differentiates alpha1 and alpha2 (``derive``). Neither depends on th3_hat, so the
u-dependent third components of w3 and tau3 drop out of v (checked there). v, z3, tau3_1, tau3_2
and the first two plant rows are assembled as the steps above write them and are not expanded
(SymPy only flattens sums and distributes numeric factors, as it always does), and
``sympy.cse`` pulls out the subexpressions they share, all six together (``source``): the
chain z1, alpha1, z2, alpha2 and the partial derivatives (whose product-rule trees repeat the
same factors) comes back as some thirty temporaries. The printed function evaluates those,
then u, the plant's third row, Gamma tau3 and the projection in a few fixed lines. The CSE
result has 123 operations by ``sympy.count_ops`` (``op_count``), a few times the I&I loop's
thirty or so.

This is the peer a user would write: derive, CSE, print. An earlier version expanded each
output into a sum of monomials in the state and the sines and cosines of x1 and x1/10 before
CSE (``op_count(expand=True)``: 6,528 operations; v alone has about 1,300 terms, the
"computing expansion" the paper holds against backstepping), and ran 20 or more times slower
on the benchmark workload.

This module needs only SymPy. ``peer_numba_bs.py`` compiles the printed function with numba;
``python_rhs`` runs it as plain Python, which the tests use to check the derivation without
numba. Building the source takes about a second; ``peer_numba_bs.py`` writes it to a module on
disk once so that numba can cache the compiled code.
"""

from __future__ import annotations

import functools
from types import SimpleNamespace
from typing import Callable

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter
from workload import B0, BS_C, BS_GAMMA, BS_THETA3_MIN, D0, H0, KM0, M0, N0

#: The signature of the printed function, the one ``peer_numba.dopri5_one`` calls.
SIGNATURE = "(y, th1, th2, th3, out)"


def _exact(x: float) -> sp.Rational:
    """A float as the rational it is exactly (20.0 -> 20, 0.05 -> its binary value)."""
    return sp.Rational(float(x))


@functools.cache
def derive() -> SimpleNamespace:
    """The design of the module docstring in SymPy; every local is an attribute.

    Returns the unexpanded expressions: ``alpha1``, ``alpha2``, their partial derivatives,
    ``v``, ``z3``, ``tau3`` (3-vector; its third entry has the symbol ``u``), ``plant`` (the
    three plant rows with true parameters ``th1, th2, th3`` and input ``u``) and the symbols.
    """
    x1, x2, x3 = X = sp.symbols("x1 x2 x3", real=True)
    h1, h2, h3 = H = sp.symbols("h1 h2 h3", real=True)  # th_hat
    t1, t2, t3 = sp.symbols("th1 th2 th3", real=True)  # true theta
    u = sp.Symbol("u", real=True)
    d0, b0, n0, m0, km0, hh0 = (_exact(v) for v in (D0, B0, N0, M0, KM0, H0))
    c1, c2, c3 = (_exact(v) for v in BS_C)
    gamma = sp.diag(*(_exact(v) for v in BS_GAMMA))
    tenth, fifth = sp.Rational(1, 10), sp.Rational(1, 5)
    th_hat = sp.Matrix(H)

    def dth(e: sp.Expr) -> sp.Matrix:
        return sp.Matrix([[e.diff(h) for h in H]])

    phi1, phi2 = x1**2, x2**2
    g1 = fifth * sp.sin(tenth * x1)
    g2 = -b0 * x2 - n0 * sp.sin(x1)
    g3 = -km0 * x2 - hh0 * x3
    plant = sp.Matrix(
        [
            x2 + t1 * phi1 + g1,
            d0 * x3 + t2 * phi2 + g2,
            m0 * (1 + t3 * x3**2) * u + g3,
        ]
    )

    # Step 1.
    z1 = x1
    alpha1 = -c1 * z1 - g1 - h1 * phi1
    tau1 = sp.Matrix([phi1 * z1, 0, 0])
    da1_dx1 = alpha1.diff(x1)
    # Step 2.
    z2 = x2 - alpha1
    w2 = sp.Matrix([-da1_dx1 * phi1, phi2, 0])
    tau2 = tau1 + w2 * z2
    alpha2 = (
        -z1
        - c2 * z2
        - g2
        + da1_dx1 * (x2 + g1)
        - (w2.T * th_hat)[0]
        + (dth(alpha1) * gamma * tau2)[0]
    ) / d0
    da2_dx1, da2_dx2 = alpha2.diff(x1), alpha2.diff(x2)
    # Step 3.
    z3 = x3 - alpha2
    w3 = sp.Matrix([-da2_dx1 * phi1, -da2_dx2 * phi2, m0 * x3**2 * u])
    tau3 = tau2 + w3 * z3
    v = (
        -d0 * z2
        - c3 * z3
        - g3
        + da2_dx1 * (x2 + g1)
        + da2_dx2 * (d0 * x3 + g2)
        - (w3[0] * h1 + w3[1] * h2)
        + (dth(alpha2) * gamma * tau3)[0]
        + z2 * (dth(alpha1) * gamma * w3)[0]
    )
    gain = m0 * (1 + h3 * x3**2)
    if alpha1.diff(h3) != 0 or alpha2.diff(h3) != 0 or v.has(u):
        raise AssertionError("alpha1 and alpha2 should not depend on th3_hat, nor v on u")
    del dth
    return SimpleNamespace(**locals())


class _Printer(PythonCodePrinter):
    """Python source with rationals as float literals (0.1, not 1/10) and math.sin/cos."""

    def _print_Rational(self, expr: sp.Rational) -> str:
        return repr(float(expr))

    def _print_Half(self, expr: sp.Rational) -> str:
        return "0.5"


def _outputs() -> list:
    """(name, expression) of the quantities the CSE pass computes, unexpanded."""
    d = derive()
    v_, z3_, t31_, t32_, f1, f2 = sp.symbols("v z3 tau31 tau32 f1 f2", real=True)
    return [
        (v_, d.v),
        (z3_, d.z3),
        (t31_, d.tau3[0]),
        (t32_, d.tau3[1]),
        (f1, d.plant[0]),
        (f2, d.plant[1]),
    ]


def _cse(expand: bool = False) -> tuple:
    """``sympy.cse`` of the outputs together; ``expand`` first expands each into monomials."""
    exprs = [sp.expand(e) if expand else e for _, e in _outputs()]
    return sp.cse(exprs, symbols=sp.numbered_symbols("r"))


def op_count(expand: bool = False) -> int:
    """``sympy.count_ops`` of the CSE result (subexpressions and reduced outputs).

    The fixed lines ``source`` prints after it (u, the plant's third row, the update law and
    the projection, a dozen operations) are not included. ``expand=True`` counts the variant
    that expands the law into monomials before CSE (measured: 6,528, against 123 unexpanded).
    """
    temps, reduced = _cse(expand)
    return sum(sp.count_ops(e) for _, e in temps) + sum(sp.count_ops(e) for e in reduced)


@functools.cache
def source(name: str = "rhs") -> str:
    """Python source of ``def name(y, th1, th2, th3, out)``, the closed-loop right-hand side.

    ``y`` = (x1, x2, x3, th1_hat, th2_hat, th3_hat); the six derivatives are written into
    ``out``. The body uses ``math`` and plain float arithmetic only, so numba compiles it as is.
    """
    d = derive()
    p = _Printer()
    named = _outputs()
    temps, reduced = _cse()
    z3_, t31_, t32_ = (sym for sym, _ in named[1:4])

    gamma = [_exact(g) for g in BS_GAMMA]
    lines = [f"def {name}{SIGNATURE}:"]
    lines.append('    """The "bs" closed-loop right-hand side (generated by bs_law.py)."""')
    for i, s in enumerate(("x1", "x2", "x3", "h1", "h2", "h3")):
        lines.append(f"    {s} = y[{i}]")
    for sym, e in temps:
        lines.append(f"    {sym} = {p.doprint(e)}")
    for (sym, _), e in zip(named, reduced):
        lines.append(f"    {sym} = {p.doprint(e)}")
    lines.append(f"    u = v / ({p.doprint(d.gain)})")
    lines.append("    out[0] = f1")
    lines.append("    out[1] = f2")
    lines.append(f"    out[2] = {p.doprint(d.plant[2])}")
    lines.append(f"    out[3] = {p.doprint(gamma[0] * t31_)}")
    lines.append(f"    out[4] = {p.doprint(gamma[1] * t32_)}")
    th3_dot = gamma[2] * d.m0 * d.x3**2 * d.u * z3_  # (Gamma tau3)_3, tau2_3 = 0
    lines.append(f"    th3_dot = {p.doprint(th3_dot)}")
    lines.append("    # Projection: th3_hat stays >= theta3_min.")
    lines.append(f"    if h3 <= {float(BS_THETA3_MIN)!r} and th3_dot < 0.0:")
    lines.append("        th3_dot = 0.0")
    lines.append("    out[5] = th3_dot")
    return "\n".join(lines) + "\n"


def python_rhs() -> Callable:
    """The printed right-hand side run as plain Python (slow; for checks without numba)."""
    namespace: dict = {}
    exec(compile("import math\n" + source(), "<bs_law>", "exec"), namespace)
    return namespace["rhs"]
