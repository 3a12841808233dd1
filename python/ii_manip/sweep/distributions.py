"""Distributions over vectors for the sweep inputs.

The inputs θ, x(0), θ̂(0) and the disturbance (d0, d1, ω) have three components, the plant
factors on (D, M, B, Km, H, N) six, and a sampled input bound ``u_max`` one: a distribution
has 1, 3 or 6 components (:data:`SIZES`); built from scalars alone it has three.

A distribution does not draw random numbers itself: it maps a block of independent uniform
variates, two per component and sample, to values. The uniforms come from
:mod:`ii_manip.sweep.sampling`, which makes sample ``i`` a function of ``(seed, i)`` alone.
Every distribution round-trips through a plain JSON-able dict so that a sweep's manifest holds
its full configuration.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

__all__ = [
    "Distribution",
    "Uniform",
    "Normal",
    "Fixed",
    "THETA_HAT0_MODES",
    "as_distribution",
    "distribution_from_dict",
]

#: Uniform variates consumed per sample by a distribution of three components (two each).
UNIFORMS_PER_SAMPLE = 6
#: Component counts a distribution may have: u_max; θ, x(0), θ̂(0), disturbance; plant factors.
SIZES = (1, 3, 6)
#: Largest distance from the mean, in standard deviations, that :class:`Normal` can reach: the
#: uniforms are multiples of 2**-53 below 1, so the Box–Muller radius is at most
#: sqrt(-2 log 2**-53) = 8.5717...; widened by a relative 1e-9 for rounding.
NORMAL_REACH = math.sqrt(-2.0 * math.log(2.0**-53)) * (1.0 + 1e-9)

#: Symbolic choices for θ̂(0) besides a distribution: zeros, or (0, 0, θ3) ("θ3 known").
THETA_HAT0_MODES = ("zero", "theta3_known")


def _array(value: Any, name: str) -> np.ndarray:
    """A finite scalar or vector as a float array, with errors naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or a vector of numbers, got {value!r}") from None
    if arr.ndim > 1:
        raise ValueError(f"{name} must be a scalar or a vector, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _vectors(name: str, **values: Any) -> tuple[tuple[float, ...], ...]:
    """The parameters of a distribution as tuples of one common length in :data:`SIZES`.

    Scalars are broadcast to the length of the vectors given with them, or to three when all
    are scalars (the length of θ, x(0) and θ̂(0)).
    """
    arrays = {key: _array(v, f"{name} {key}") for key, v in values.items()}
    lengths = {a.size for a in arrays.values() if a.ndim == 1}
    if len(lengths) > 1:
        shapes = ", ".join(f"{key} has {a.size}" for key, a in arrays.items())
        raise ValueError(f"{name}: the parameters must have the same length ({shapes})")
    size = lengths.pop() if lengths else 3
    if size not in SIZES:
        raise ValueError(
            f"{name}: {size} components; a sweep input has 1 (u_max), 3 (theta, x0, "
            "theta_hat0, disturbance) or 6 (plant_factor)"
        )
    return tuple(tuple(float(x) for x in np.broadcast_to(a, (size,))) for a in arrays.values())


class Distribution:
    """Base class: a law over vectors of 1, 3 or 6 components driven by uniform variates.

    Subclasses implement :meth:`transform`, :meth:`bounds` and :meth:`to_dict`.
    """

    kind: str = ""

    @property
    def size(self) -> int:
        """Number of components."""
        raise NotImplementedError

    def transform(self, u: np.ndarray) -> np.ndarray:
        """Map uniforms of shape (n, 2 * size) in [0, 1) to samples of shape (n, size)."""
        raise NotImplementedError

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lowest, highest) value each component can take, as (size,) arrays.

        The interval is closed and may be slightly wider than the values actually drawn; it is
        what the sweep checks when an input must stay positive.
        """
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description, inverse of :func:`distribution_from_dict`."""
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class Uniform(Distribution):
    """Independent uniform components on ``[low_k, high_k)``.

    A component with ``low_k == high_k`` is fixed at that value exactly.

    Parameters
    ----------
    low, high : scalar or vector of 1, 3 or 6 components
        Bounds per component, ``low <= high``; scalars alone make three components, a scalar
        next to a vector takes the vector's length.
    """

    low: tuple[float, ...]
    high: tuple[float, ...]
    kind = "uniform"

    def __init__(self, low: Any, high: Any) -> None:
        lo, hi = _vectors("Uniform", low=low, high=high)
        if any(h < lo_ for lo_, h in zip(lo, hi)):
            raise ValueError(f"Uniform needs low <= high per component, got low={lo}, high={hi}")
        object.__setattr__(self, "low", lo)
        object.__setattr__(self, "high", hi)

    def transform(self, u: np.ndarray) -> np.ndarray:
        low = np.asarray(self.low)
        span = np.asarray(self.high) - low
        # low + 0 * u is exactly low, so degenerate components are exactly fixed.
        return low + span * u[:, 0::2]

    @property
    def size(self) -> int:
        return len(self.low)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.low), np.asarray(self.high)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "low": list(self.low), "high": list(self.high)}


@dataclasses.dataclass(frozen=True)
class Normal(Distribution):
    """Independent normal components with the given means and standard deviations.

    Drawn by the Box–Muller transform of two uniforms per component; ``std_k == 0`` fixes
    component ``k`` at ``mean_k``. With the sweep's 53-bit uniforms a draw lies within
    :data:`NORMAL_REACH` (about 8.57) standard deviations of its mean.

    Parameters
    ----------
    mean, std : scalar or vector of 1, 3 or 6 components
        Means and standard deviations (``std >= 0``) per component; lengths as for
        :class:`Uniform`.
    """

    mean: tuple[float, ...]
    std: tuple[float, ...]
    kind = "normal"

    def __init__(self, mean: Any, std: Any) -> None:
        mu, sd = _vectors("Normal", mean=mean, std=std)
        if any(s < 0 for s in sd):
            raise ValueError(f"Normal needs std >= 0, got {sd}")
        object.__setattr__(self, "mean", mu)
        object.__setattr__(self, "std", sd)

    def transform(self, u: np.ndarray) -> np.ndarray:
        # 1 - u lies in (0, 1], so the logarithm is finite.
        radius = np.sqrt(-2.0 * np.log1p(-u[:, 0::2]))
        z = radius * np.cos((2.0 * math.pi) * u[:, 1::2])
        return np.asarray(self.mean) + np.asarray(self.std) * z

    @property
    def size(self) -> int:
        return len(self.mean)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        mean, reach = np.asarray(self.mean), NORMAL_REACH * np.asarray(self.std)
        return mean - reach, mean + reach

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "mean": list(self.mean), "std": list(self.std)}


@dataclasses.dataclass(frozen=True)
class Fixed(Distribution):
    """The same vector for every sample.

    Parameters
    ----------
    value : scalar (three equal components) or vector of 1, 3 or 6 components
    """

    value: tuple[float, ...]
    kind = "fixed"

    def __init__(self, value: Any) -> None:
        (vec,) = _vectors("Fixed", value=value)
        object.__setattr__(self, "value", vec)

    def transform(self, u: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.value), (u.shape[0], self.size)).copy()

    @property
    def size(self) -> int:
        return len(self.value)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.value), np.asarray(self.value)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "value": list(self.value)}


def as_distribution(
    value: Any, name: str, *, allow_modes: bool = False, size: int = 3
) -> Distribution | str:
    """Normalise a user argument: a Distribution, a constant vector, or (for θ̂(0)) a mode.

    Parameters
    ----------
    value
        Distribution instance of ``size`` components, array-like of length ``size`` or a
        scalar (becomes :class:`Fixed`) or, when ``allow_modes``, one of
        :data:`THETA_HAT0_MODES`.
    name
        Argument name used in error messages.
    allow_modes
        Accept the strings in :data:`THETA_HAT0_MODES`.
    size
        Number of components the input has (3 for θ, x(0), θ̂(0)).
    """
    what = "a 3-vector" if size == 3 else f"{size} numbers"
    if isinstance(value, Distribution):
        if value.size != size:
            raise ValueError(
                f"{name}: expected a Distribution of {size} components, got {value.size} "
                f"({value!r})"
            )
        return value
    if isinstance(value, str):
        if allow_modes and value in THETA_HAT0_MODES:
            return value
        allowed = " or ".join(repr(m) for m in THETA_HAT0_MODES)
        hint = f", {allowed}" if allow_modes else ""
        raise ValueError(f"{name}: expected a Distribution or {what}{hint}, got {value!r}")
    if _is_boolean(value):
        # numpy would read True as 1.0: a flag is no value of theta, x(0) or a load.
        raise TypeError(f"{name}: expected a Distribution or {what}, got the boolean {value!r}")
    try:
        # A scalar stands for that value in every component.
        fixed = Fixed(np.full(size, value, dtype=float) if np.ndim(value) == 0 else value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a Distribution or {what} ({exc})") from None
    if fixed.size != size:
        raise ValueError(f"{name}: expected a Distribution or {what}, got {value!r}")
    return fixed


def _is_boolean(value: Any) -> bool:
    """A bool, or an array-like of them."""
    if isinstance(value, (bool, np.bool_)):
        return True
    try:
        return bool(np.asarray(value).dtype == np.bool_)
    except (TypeError, ValueError):  # not array-like: Fixed names the argument
        return False


def distribution_to_config(value: Distribution | str) -> dict[str, Any] | str:
    """Config form of :func:`as_distribution`'s result (modes stay strings)."""
    return value if isinstance(value, str) else value.to_dict()


def distribution_from_dict(config: dict[str, Any] | str) -> Distribution | str:
    """Rebuild a distribution (or θ̂(0) mode) from its config form."""
    if isinstance(config, str):
        return as_distribution(config, "theta_hat0", allow_modes=True)
    kind = config.get("kind")
    if kind == "uniform":
        return Uniform(config["low"], config["high"])
    if kind == "normal":
        return Normal(config["mean"], config["std"])
    if kind == "fixed":
        return Fixed(config["value"])
    raise ValueError(f"unknown distribution kind {kind!r} in configuration")
