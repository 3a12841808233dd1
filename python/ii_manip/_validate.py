"""Conversion and checking of user arguments, shared by the public functions.

Every error names the argument it is about; values the core can check (finiteness of rows,
ranges of options) are checked there, so this module only deals with types and shapes.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from . import _ii_core
from .controllers import REGISTRY
from .params import PlantParams

if TYPE_CHECKING:
    from ._ii_core import _Controller, _Method

#: The plant's six constants (D, M, B, Km, H, N), as the core takes them.
Plant = tuple[float, float, float, float, float, float]

#: The controllers' and the integration methods' names, as the compiled core lists them.
CONTROLLERS: tuple[str, ...] = _ii_core.CONTROLLERS
METHODS: tuple[str, ...] = _ii_core.METHODS


def real_array(name: str, value: Any) -> np.ndarray:
    """``value`` as a float64 array; only real numeric input (ints, floats) is accepted."""
    if isinstance(value, np.ma.MaskedArray):
        # The mask says which values not to use; the core has no such notion, and reading the
        # data underneath would silently use them.
        if np.ma.is_masked(value):
            raise ValueError(f"{name}: has masked values; fill or drop them first")
        arr = np.asarray(value.data)
    elif isinstance(value, np.ndarray):
        arr = value
    else:
        try:
            arr = np.asarray(value)
        except (ValueError, TypeError, OverflowError) as exc:
            raise ValueError(f"{name}: cannot be read as an array ({exc})") from None
    kind = arr.dtype.kind
    if kind == "O" and arr.size > 0:
        # astype would also parse strings ("1.5") and take bools as numbers.
        if not all(_is_real_number(v) for v in arr.flat):
            raise TypeError(f"{name}: expected real numbers, got an object array")
        try:
            arr = arr.astype(np.float64)
        except OverflowError:
            # A Python int beyond the float64 range (e.g. 10**400) in a list.
            raise ValueError(f"{name}: a value is too large for a float64") from None
        except (TypeError, ValueError):
            raise TypeError(f"{name}: expected real numbers, got an object array") from None
        kind = "f"
    if kind not in "fiu" and not (kind == "O" and arr.size == 0):
        raise TypeError(f"{name}: expected a real numeric array, got dtype {arr.dtype}")
    # np.asarray keeps a 0-d input 0-d (np.ascontiguousarray would make it shape (1,), so a
    # scalar would pass for a one-element vector and the error messages would show (1,)).
    return np.asarray(arr, dtype=np.float64, order="C")


def _is_real_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _ready_rows(value: Any) -> bool:
    """Already what the core takes: a C-contiguous float64 (N, 3) array."""
    return (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.ndim == 2
        and value.shape[1] == 3
        and value.flags.c_contiguous
    )


def rows3(
    inputs: Sequence[tuple[str, Any]],
) -> tuple[int, tuple[np.ndarray, ...]]:
    """Reads (N, 3) row arrays (a (3,) array broadcasts to all rows) with a common N."""
    # The common case, taken without copies or conversions (it matters for small batches).
    n: int | None = None
    if all(_ready_rows(v) for _, v in inputs):
        n = int(inputs[0][1].shape[0])
        if all(v.shape[0] == n for _, v in inputs):
            return n, tuple(v for _, v in inputs)
        n = None
    arrays = []
    for name, value in inputs:
        arr = real_array(name, value)
        if arr.ndim == 1 and arr.shape[0] == 3:
            # Checked here rather than after broadcasting, so that the message does not speak
            # of a row the caller never wrote, and an empty batch refuses it too.
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                j = int(bad[0])
                raise ValueError(f"{name}: column {j} is {arr[j]}; inputs must be finite")
        elif arr.ndim == 2 and arr.shape[1] == 3:
            if n is None:
                n = arr.shape[0]
            elif arr.shape[0] != n:
                raise ValueError(
                    f"{name}: has {arr.shape[0]} rows but {inputs[0][0]} and the others have {n}"
                )
        else:
            raise ValueError(f"{name}: expected shape (N, 3) or (3,), got {arr.shape}")
        arrays.append(arr)
    n = 1 if n is None else n
    out = tuple(np.ascontiguousarray(np.broadcast_to(a, (n, 3)), dtype=np.float64) for a in arrays)
    return n, out


def vector(name: str, value: Any, length: int) -> list[float]:
    """A 1-D real vector of exactly ``length`` values, as a Python list."""
    arr = real_array(name, value)
    if arr.shape != (length,):
        raise ValueError(f"{name}: expected shape ({length},), got {arr.shape}")
    return arr.tolist()


def real(name: str, value: Any, *, positive: bool = False, allow_inf: bool = False) -> float:
    if type(value) is float:
        # The common case, without the abstract-class checks (they dominate small calls).
        x = value
    else:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise TypeError(f"{name}: expected a real number, got {type(value).__name__}")
        try:
            x = float(value)
        except OverflowError:
            # An int (or Fraction) beyond the float64 range, e.g. 10**400.
            raise ValueError(
                f"{name}: must be finite, got a {type(value).__name__} too large for a float64"
            ) from None
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise ValueError(f"{name}: must be finite, got {x}")
    if positive and x <= 0.0:
        raise ValueError(f"{name}: must be > 0, got {x}")
    return x


def integer(name: str, value: Any, *, low: int, high: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name}: expected an integer, got {type(value).__name__}")
    i = int(value)
    if not low <= i <= high:
        raise ValueError(f"{name}: must be in [{low}, {high}], got {i}")
    return i


def controller(value: Any) -> _Controller:
    if not isinstance(value, str):
        raise TypeError(f"controller: expected a string, got {type(value).__name__}")
    if value not in CONTROLLERS:
        raise ValueError(f"controller: unknown controller {value!r}; expected one of {CONTROLLERS}")
    return cast("_Controller", value)


def method(value: Any) -> _Method:
    if not isinstance(value, str):
        raise TypeError(f"method: expected a string, got {type(value).__name__}")
    if value not in METHODS:
        raise ValueError(f"method: unknown method {value!r}; expected one of {METHODS}")
    return cast("_Method", value)


def gains(ctrl: str, value: Any) -> list | None:
    """The gains as the flat list the core takes, checked against the controller."""
    if value is None:
        return None
    want = REGISTRY[ctrl].gains
    if not isinstance(value, want):
        raise TypeError(
            f"gains: controller {ctrl!r} takes {want.__name__} (or None), "
            f"got {type(value).__name__}"
        )
    return list(cast(Any, value).as_tuple())


_DEFAULT_PLANT = PlantParams().as_tuple()


def plant(value: Any, name: str = "plant") -> Plant:
    if value is None:
        return _DEFAULT_PLANT
    if not isinstance(value, PlantParams):
        raise TypeError(f"{name}: expected PlantParams or None, got {type(value).__name__}")
    # Each field can be finite while a derived constant overflows (D = 1e-320 makes D0 = 1/D
    # infinite, Km = 1e308 makes Km0 = Km/M infinite); the equations would then be NaN.
    for derived in ("D0", "B0", "N0", "M0", "Km0", "H0"):
        c = getattr(value, derived)
        if not math.isfinite(c):
            raise ValueError(
                f"{name}: the derived constant {derived} is {c} for {value}; "
                "every one of D0 = 1/D, B0 = B/D, N0 = N/D, M0 = 1/M, Km0 = Km/M, H0 = H/M "
                "must be finite"
            )
    return value.as_tuple()


def u_max(value: Any, n: int) -> np.ndarray | None:
    """The voltage limit as an (N,) array (a number applies to every row), or None."""
    if value is None:
        return None
    if _is_real_number(value):
        x = real("u_max", value, allow_inf=True)
        if not x > 0.0:
            raise ValueError(f"u_max: must be > 0 (inf for no limit), got {x}")
        return np.full(n, x)
    arr = real_array("u_max", value)
    if arr.shape != (n,):
        raise ValueError(f"u_max: expected a number or shape ({n},), got shape {arr.shape}")
    return arr


def plant_true(value: Any, n: int) -> np.ndarray | None:
    """The true plant as an (N, 6) array of (D, M, B, Km, H, N) rows, or None."""
    if value is None:
        return None
    if isinstance(value, PlantParams):
        row = np.array(plant(value, "plant_true"), dtype=np.float64)
        return np.ascontiguousarray(np.broadcast_to(row, (n, 6)))
    if isinstance(value, (bool, np.bool_)) or _is_real_number(value):
        raise TypeError(f"plant_true: expected PlantParams or an (N, 6) array, got {value!r}")
    arr = real_array("plant_true", value)
    if arr.shape != (n, 6):
        raise ValueError(
            f"plant_true: expected PlantParams or shape ({n}, 6) of (D, M, B, Km, H, N) rows, "
            f"got shape {arr.shape}"
        )
    return arr


def disturbance(value: Any, n: int) -> np.ndarray | None:
    """The load torque's (d0, d1, omega) as an (N, 3) array (a 3-vector applies to every row)."""
    if value is None:
        return None
    arr = real_array("disturbance", value)
    if arr.shape == (3,):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            j = int(bad[0])
            name = ("d0", "d1", "omega")[j]
            raise ValueError(f"disturbance: {name} is {arr[j]}; it must be finite")
        return np.ascontiguousarray(np.broadcast_to(arr, (n, 3)))
    if arr.shape != (n, 3):
        raise ValueError(
            f"disturbance: expected (d0, d1, omega) or shape ({n}, 3), got shape {arr.shape}"
        )
    return arr
