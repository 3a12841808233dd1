"""Distributions over 3-vectors for the sweep inputs (θ, x(0), θ̂(0)).

A distribution does not draw random numbers itself: it maps a block of independent uniform
variates, six per sample (two per component), to values. The uniforms come from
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

#: Uniform variates consumed per sample by any distribution (two per component).
UNIFORMS_PER_SAMPLE = 6

#: Symbolic choices for θ̂(0) besides a distribution: zeros, or (0, 0, θ3) ("θ3 known").
THETA_HAT0_MODES = ("zero", "theta3_known")


def _vector3(value: Any, name: str) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,):
        raise ValueError(f"{name} must be a scalar or a 3-vector, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


class Distribution:
    """Base class: a law over 3-vectors driven by uniform variates.

    Subclasses implement :meth:`transform` and :meth:`to_dict`.
    """

    kind: str = ""

    def transform(self, u: np.ndarray) -> np.ndarray:
        """Map uniforms of shape (n, 6) in [0, 1) to samples of shape (n, 3)."""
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
    low, high : scalar or 3-vector
        Bounds per component, ``low <= high``.
    """

    low: tuple[float, float, float]
    high: tuple[float, float, float]
    kind = "uniform"

    def __init__(self, low: Any, high: Any) -> None:
        lo = _vector3(low, "Uniform low")
        hi = _vector3(high, "Uniform high")
        if any(h < lo_ for lo_, h in zip(lo, hi)):
            raise ValueError(f"Uniform needs low <= high per component, got low={lo}, high={hi}")
        object.__setattr__(self, "low", lo)
        object.__setattr__(self, "high", hi)

    def transform(self, u: np.ndarray) -> np.ndarray:
        low = np.asarray(self.low)
        span = np.asarray(self.high) - low
        # low + 0 * u is exactly low, so degenerate components are exactly fixed.
        return low + span * u[:, 0::2]

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "low": list(self.low), "high": list(self.high)}


@dataclasses.dataclass(frozen=True)
class Normal(Distribution):
    """Independent normal components with the given means and standard deviations.

    Drawn by the Box–Muller transform of two uniforms per component; ``std_k == 0`` fixes
    component ``k`` at ``mean_k``.

    Parameters
    ----------
    mean, std : scalar or 3-vector
        Means and standard deviations (``std >= 0``) per component.
    """

    mean: tuple[float, float, float]
    std: tuple[float, float, float]
    kind = "normal"

    def __init__(self, mean: Any, std: Any) -> None:
        mu = _vector3(mean, "Normal mean")
        sd = _vector3(std, "Normal std")
        if any(s < 0 for s in sd):
            raise ValueError(f"Normal needs std >= 0, got {sd}")
        object.__setattr__(self, "mean", mu)
        object.__setattr__(self, "std", sd)

    def transform(self, u: np.ndarray) -> np.ndarray:
        # 1 - u lies in (0, 1], so the logarithm is finite.
        radius = np.sqrt(-2.0 * np.log1p(-u[:, 0::2]))
        z = radius * np.cos((2.0 * math.pi) * u[:, 1::2])
        return np.asarray(self.mean) + np.asarray(self.std) * z

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "mean": list(self.mean), "std": list(self.std)}


@dataclasses.dataclass(frozen=True)
class Fixed(Distribution):
    """The same 3-vector for every sample.

    Parameters
    ----------
    value : scalar or 3-vector
    """

    value: tuple[float, float, float]
    kind = "fixed"

    def __init__(self, value: Any) -> None:
        object.__setattr__(self, "value", _vector3(value, "Fixed value"))

    def transform(self, u: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.value), (u.shape[0], 3)).copy()

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "value": list(self.value)}


def as_distribution(value: Any, name: str, *, allow_modes: bool = False) -> Distribution | str:
    """Normalise a user argument: a Distribution, a constant 3-vector, or (for θ̂(0)) a mode.

    Parameters
    ----------
    value
        Distribution instance, array-like of length 3 (becomes :class:`Fixed`) or, when
        ``allow_modes``, one of :data:`THETA_HAT0_MODES`.
    name
        Argument name used in error messages.
    allow_modes
        Accept the strings in :data:`THETA_HAT0_MODES`.
    """
    if isinstance(value, Distribution):
        return value
    if isinstance(value, str):
        if allow_modes and value in THETA_HAT0_MODES:
            return value
        allowed = " or ".join(repr(m) for m in THETA_HAT0_MODES)
        hint = f", {allowed}" if allow_modes else ""
        raise ValueError(f"{name}: expected a Distribution or a 3-vector{hint}, got {value!r}")
    try:
        return Fixed(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a Distribution or a 3-vector ({exc})") from None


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
