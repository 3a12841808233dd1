"""Identities of the SymPy derivations (``test_*derivation*.py``), decided deterministically."""

from __future__ import annotations

from typing import Any

import sympy as sp


def is_zero(expr: Any) -> bool:
    """Whether ``expr`` (an expression or a matrix) is identically zero as a rational function
    of its symbols and of the functions in it (``sin(x1)`` is one more variable): the
    numerator of its canonical form is expanded to 0.

    Polynomial arithmetic only, so its running time is that of the expressions. (``simplify``
    tries trigonometric and other rewrites in an order that depends on the hash seed and on
    SymPy's cache, and on one run took over ten minutes on an identity this decides in
    20 ms.) An identity that needs ``sin² + cos² = 1`` is not decided here: use ``simplify``
    there.
    """
    if isinstance(expr, sp.MatrixBase):
        return all(is_zero(e) for e in expr)
    return sp.cancel(sp.together(expr)) == 0
