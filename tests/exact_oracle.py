"""The exact oracle of the SymPy derivations (``test_*derivation*.py``) and their random cases.

A derived expression is evaluated in 50-digit arithmetic (mpmath) and compared with a float64
evaluation of it (the compiled core, or the NumPy reference) on the expression's condition
scale. The random cases draw a closed-loop state, the true theta and a plant from one
generator, each in a fixed order, so that a test's cases are those of its seed.
"""

from __future__ import annotations

from typing import Any

import mpmath
import numpy as np
import reference_models as rm
import sympy as sp

#: Relative tolerance for float64 evaluations against the exact (50-digit) value.
RTOL = 1e-12


def magnitude(expr: Any) -> Any:
    """The condition scale of evaluating ``expr`` in floating point.

    Every sum is replaced by the sum of the magnitudes of its terms (recursively), so the value
    bounds what the terms were before they cancelled; the rounding error of any sensible float
    evaluation is a modest multiple of machine epsilon times this. A quotient's relative error
    is that of its denominator, hence the ``|b|**e * |b|_mag/|b|`` rule for negative powers.
    """
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(magnitude)
    if expr.is_Number or expr.is_Symbol:
        return sp.Abs(expr)
    if expr.is_Add:
        return sp.Add(*(magnitude(a) for a in expr.args))
    if expr.is_Mul:
        return sp.Mul(*(magnitude(a) for a in expr.args))
    if expr.is_Pow and expr.exp.is_Number:
        base, e = expr.args
        if e > 0:
            return magnitude(base) ** e
        return sp.Abs(base) ** e * sp.Abs(e) * magnitude(base) / sp.Abs(base)
    if isinstance(expr, (sp.sin, sp.cos)):
        # |f(a)| plus the propagated error of the argument (|f'| <= 1)
        return sp.Abs(expr) + magnitude(expr.args[0])
    raise TypeError(f"no magnitude rule for {expr.func}")


def assert_rel(got, want, mag, rtol: float = RTOL, what: str = "") -> None:
    """Component-wise agreement relative to the condition scale ``mag`` (see :func:`magnitude`).

    Plain relative error would be meaningless for a component that is small only because its
    large terms cancel (x3' sums terms of size M0*|u| and Km0*|x2| in the hundreds).
    """
    got = np.atleast_1d(np.asarray(got, float))
    want = np.atleast_1d(np.asarray(want, float))
    mag = np.atleast_1d(np.asarray(mag, float))
    scale = np.maximum(np.maximum(np.abs(want), mag), np.finfo(float).tiny)
    err = np.abs(got - want) / scale
    assert np.all(err <= rtol), f"{what}: rel err {err.max():.3e} > {rtol:.0e}\n{got}\n{want}"


def evaluator(m: Any, name: str, args: tuple) -> Any:
    """A 50-digit evaluator over ``args`` of the expression ``name`` of the derivation ``m``;
    ``mag_`` + name is its condition scale (:func:`magnitude`)."""
    expr = magnitude(getattr(m, name[4:])) if name.startswith("mag_") else getattr(m, name)
    return sp.lambdify(args, expr, modules="mpmath", cse=True)


def evaluate(fn: Any, vals: Any) -> np.ndarray:
    """``fn`` (an :func:`evaluator`) at ``vals`` in 50 digits, rounded to float64: a flat
    array, of one value for a scalar expression."""
    with mpmath.workdps(50):
        out = fn(*(mpmath.mpf(float(v)) for v in vals))
        if hasattr(out, "tolist"):
            return np.array([float(v) for v in np.array(out.tolist(), dtype=object).ravel()])
        return np.array([float(out)])


def constants(plant: Any) -> tuple:
    """The derived constants (D0, B0, N0, M0, Km0, H0) of ``plant``, in the derivations' order."""
    k = rm.consts(plant)
    return (k.D0, k.B0, k.N0, k.M0, k.Km0, k.H0)


def random_state(rng: np.random.Generator, x: float, *own: float) -> np.ndarray:
    """x1, x2, x3 in [-x, x], theta_hat1, theta_hat2 in [-1, 1], theta_hat3 in [0, 1], then one
    value in [-a, a] for each a of ``own`` (the controller's own states, in their order)."""
    return np.concatenate(
        [
            rng.uniform(-x, x, 3),
            rng.uniform(-1.0, 1.0, 2),
            rng.uniform(0.0, 1.0, 1),
            *(rng.uniform(-a, a, 1) for a in own),
        ]
    )


def random_theta(rng: np.random.Generator) -> np.ndarray:
    """The true theta: theta1, theta2 in [-0.5, 0.5], theta3 in [0, 1]."""
    return np.concatenate([rng.uniform(-0.5, 0.5, 2), rng.uniform(0.0, 1.0, 1)])


def random_plant(rng: np.random.Generator, plant_cls: Any) -> Any:
    """A plant of ``plant_cls`` (the package's ``PlantParams`` or the reference's ``Plant``)."""
    return plant_cls(
        D=rng.uniform(0.5, 2.0),
        M=rng.uniform(0.02, 0.2),
        B=rng.uniform(0.5, 2.0),
        Km=rng.uniform(5.0, 20.0),
        H=rng.uniform(0.2, 1.0),
        N=rng.uniform(5.0, 15.0),
    )
