"""The derivations' zero test (symbolic.py) decides what it claims to, and no more."""

import sympy as sp
from symbolic import is_zero

x, y = sp.symbols("x y")


def test_rational_identities_are_zero():
    assert is_zero((x**2 - 1) / (x - 1) - (x + 1))
    assert is_zero(sp.sin(x) * (y + 1) / (y + 1) - sp.sin(x))
    assert is_zero(sp.Matrix([x - x, (x * y - y * x) / (1 + x**2)]))


def test_what_is_not_identically_zero_is_not():
    assert not is_zero(x)
    assert not is_zero((x + 1) ** 2 - x**2 - 1)
    assert not is_zero(sp.Matrix([0, x - y]))
    # a trigonometric identity is beyond it: such checks keep sp.simplify
    assert not is_zero(sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1)
