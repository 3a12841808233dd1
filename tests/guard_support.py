"""Shared inputs and bit-exact comparisons of the guard tests (test_guard_*.py).

The non-default case changes every plant parameter (so that none of the derived constants
D0, B0, N0, M0, Km0, H0 keeps its default value, in particular D0 != 1 and B0 != 1), every
controller gain (with a positive backstepping projection bound theta3_min) and the divergence
bound. A path of the engine that silently used a default constant, or another row's, would
then change the rows it computes.

"Identical" here means the same bit patterns: -0.0 differs from 0.0 and NaN payloads count.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import ii_manip as im
import numpy as np
from ii_manip.controllers import REGISTRY

#: Every parameter changed: D0 = 0.8, B0 = 0.56, N0 = 5.6, M0 = 12.5, Km0 = 75, H0 = 11.25.
PLANT = im.PlantParams(D=1.25, M=0.08, B=0.7, Km=6.0, H=0.9, N=7.0)
II_GAINS = im.IIGains(delta=1.5, k1=0.7, k2=1.3)
#: theta3_min > 0 keeps the input gain 1 + th3_hat*x3^2 >= 1 while th3_hat(0) >= theta3_min.
BS_GAINS = im.BSGains(c=(1.5, 1.2, 2.0), gamma=(0.8, 1.5, 2.5), theta3_min=0.05)
#: Every gain off its default; gamma3 larger than the default to make theta3 learnt quickly.
EXT_GAINS = im.IIExtGains(delta=1.5, k1=0.7, k2=1.3, gamma3=0.3, kappa=0.004, c4=3.0)
#: Far below the default 1e4: several rows cross it without blowing up.
DIVERGE_ABOVE = 5.0

#: (theta, x0, theta_hat0) of the non-default batch. Under PLANT and the gains above the batch
#: holds regulating rows, rows stopped by DIVERGE_ABOVE during a finite transient (they regulate
#: with the default bound), rows that blow up, and for "ii_paper" a singular input gain.
ROWS = (
    ((0.1, 0.2, 0.3), (0.5, 0.0, 0.0), (0.0, 0.0, 0.3)),
    ((0.3, -0.2, 0.1), (-0.4, 0.3, 0.5), (0.1, 0.1, 0.1)),
    ((0.05, 0.1, 0.0), (1.0, -0.5, 0.2), (0.2, -0.1, 0.05)),
    ((-0.2, 0.3, 0.5), (0.2, 0.4, -0.3), (0.1, 0.0, 0.5)),
    # theta3 not known: th3_hat(0) = 0.05 (theta3_min itself under "bs")
    ((0.1, 0.2, 0.3), (0.5, 0.0, 0.0), (0.0, 0.0, 0.05)),
    # a fast start: x2(0) = 2.5 drives x3 past the bound at once
    ((0.2, 0.1, 0.2), (0.0, 2.5, 0.0), (0.0, 0.0, 0.2)),
    # the equilibrium (every derivative is exactly zero), with a negative zero in it
    ((0.2, 0.1, 0.2), (0.0, -0.0, 0.0), (0.0, 0.0, 0.2)),
    # negative zeros in x1(0) and th1_hat(0)
    ((0.15, 0.05, 0.25), (-0.0, 0.6, -0.4), (-0.0, 0.1, 0.25)),
    ((0.0, 0.0, 0.1), (1.3, 0.0, 0.0), (0.0, 0.0, 0.1)),
    ((0.4, -0.3, 0.8), (-1.0, 0.5, 0.0), (0.0, 0.0, 0.8)),
    # x3(0) = 4 next to the bound
    ((0.1, 0.2, 0.3), (0.3, -1.5, 4.0), (0.0, 0.0, 0.3)),
    ((0.25, 0.25, 0.05), (0.7, 0.2, -0.1), (0.3, 0.2, 0.05)),
    # theta3 under-estimated
    ((0.1, 0.2, 0.4), (-0.6, -0.2, 0.1), (0.05, 0.1, 0.2)),
    ((0.05, -0.1, 0.15), (0.2, 0.1, 0.0), (0.0, 0.0, 0.15)),
    # th3_hat(0) < 0 under the I&I laws (raised to theta3_min under "bs")
    ((0.1, 0.2, 0.3), (0.5, 0.0, 0.1), (0.0, 0.0, -0.05)),
)
#: The row that starts (and stays) at the equilibrium.
EQUILIBRIUM_ROW = 6


def gains_for(controller: str) -> Any:
    """The non-default gains of ``controller``."""
    by_class = {im.IIGains: II_GAINS, im.BSGains: BS_GAINS, im.IIExtGains: EXT_GAINS}
    return by_class[REGISTRY[controller].gains]


def batch_inputs(controller: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(theta, x0, theta_hat0) of :data:`ROWS`; under "bs" th3_hat(0) >= theta3_min."""
    theta = np.array([r[0] for r in ROWS])
    x0 = np.array([r[1] for r in ROWS])
    theta_hat0 = np.array([r[2] for r in ROWS])
    if controller == "bs":
        theta_hat0[:, 2] = np.maximum(theta_hat0[:, 2], BS_GAINS.theta3_min)
    return theta, x0, theta_hat0


def nondefault_options(controller: str, method: str) -> dict[str, Any]:
    """batch_sim options of the non-default case (a t_eval grid is added by the caller)."""
    return {
        "controller": controller,
        "method": method,
        "plant": PLANT,
        "gains": gains_for(controller),
        "diverge_above": DIVERGE_ABOVE,
        "dt": 2e-3,
    }


# ------------------------------------------------------------------------------------------
# bit-exact comparison
# ------------------------------------------------------------------------------------------

#: Every field of a BatchResult.
FIELDS = tuple(f.name for f in dataclasses.fields(im.BatchResult))
#: The fields with one entry per row (all but the shared output times).
ROW_FIELDS = tuple(name for name in FIELDS if name != "t")


def bits(a: Any) -> np.ndarray:
    """The bit patterns of a float64 array (as uint64), other arrays as they are."""
    a = np.ascontiguousarray(a)
    if a.dtype.kind == "f":
        assert a.dtype == np.float64, a.dtype
        return a.view(np.uint64)
    return a


def assert_same_bits(a: Any, b: Any, what: str) -> None:
    """``a`` and ``b`` have the same dtype, shape and bit pattern; the message names the first
    differing entry with both values and their bits."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype, f"{what}: dtype {a.dtype} vs {b.dtype}"
    assert a.shape == b.shape, f"{what}: shape {a.shape} vs {b.shape}"
    ba, bb = bits(a), bits(b)
    if not np.array_equal(ba, bb):
        where = np.argwhere(ba != bb)
        idx = tuple(int(i) for i in where[0])
        raise AssertionError(
            f"{what}: {len(where)} entries differ, first at {idx}: "
            f"{a[idx]!r} (bits {int(ba[idx]):#x}) vs {b[idx]!r} (bits {int(bb[idx]):#x})"
        )


def rows_of(res: im.BatchResult, idx: Any) -> dict[str, np.ndarray]:
    """The per-row fields of ``res`` for rows ``idx`` (a slice or index list), as arrays."""
    out = {}
    for name in ROW_FIELDS:
        value = getattr(res, name)
        if value is not None:
            out[name] = np.asarray(value)[idx]
    return out


def assert_rows_same_bits(a: dict[str, np.ndarray], b: dict[str, np.ndarray], what: str) -> None:
    """Two :func:`rows_of` selections agree in every field, bit for bit."""
    assert a.keys() == b.keys(), f"{what}: fields {sorted(a)} vs {sorted(b)}"
    for name in a:
        assert_same_bits(a[name], b[name], f"{what}: {name}")


def assert_results_same_bits(a: im.BatchResult, b: im.BatchResult, what: str) -> None:
    """Two batch results agree in every field (output times included), bit for bit."""
    for name in FIELDS:
        va, vb = getattr(a, name), getattr(b, name)
        if va is None or vb is None:
            assert va is None and vb is None, f"{what}: {name} missing on one side"
        else:
            assert_same_bits(va, vb, f"{what}: {name}")
