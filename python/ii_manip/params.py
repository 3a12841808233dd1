"""Plant parameters and controller gains (immutable)."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Union

import numpy as np

__all__ = ["PlantParams", "IIGains", "BSGains", "IIExtGains", "Gains"]


def _check(name: str, value: object, positive: bool) -> float:
    # Real numbers only (numpy scalars included): float() would also take strings, bytes and
    # bools, which are almost certainly mistakes in a parameter.
    if isinstance(value, (bool, np.bool_, str, bytes)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name}: expected a real number, got {type(value).__name__}")
    try:
        value = float(value)
    except OverflowError:
        raise ValueError(f"{name}: {value!r} is beyond the float64 range") from None
    if not math.isfinite(value) or (positive and value <= 0.0):
        need = "finite and > 0" if positive else "finite"
        raise ValueError(f"{name}: must be {need}, got {value}")
    return value


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the one-link manipulator and its DC motor.

    The defaults are the paper's (section 4): ``D = 1, M = 0.05, B = 1, Km = 10, H = 0.5,
    N = 10``. The equations use the derived constants ``D0 = 1/D, B0 = B/D, N0 = N/D,
    M0 = 1/M, Km0 = Km/M, H0 = H/M``.

    Examples
    --------
    >>> p = PlantParams()
    >>> (p.D0, p.B0, p.N0, p.M0, p.Km0, p.H0)
    (1.0, 1.0, 10.0, 20.0, 200.0, 10.0)
    """

    D: float = 1.0
    M: float = 0.05
    B: float = 1.0
    Km: float = 10.0
    H: float = 0.5
    N: float = 10.0

    def __post_init__(self) -> None:
        for name in ("D", "M"):
            object.__setattr__(self, name, _check(f"plant.{name}", getattr(self, name), True))
        for name in ("B", "Km", "H", "N"):
            object.__setattr__(self, name, _check(f"plant.{name}", getattr(self, name), False))

    @property
    def D0(self) -> float:
        return 1.0 / self.D

    @property
    def B0(self) -> float:
        return self.B / self.D

    @property
    def N0(self) -> float:
        return self.N / self.D

    @property
    def M0(self) -> float:
        return 1.0 / self.M

    @property
    def Km0(self) -> float:
        return self.Km / self.M

    @property
    def H0(self) -> float:
        return self.H / self.M

    def as_tuple(self) -> tuple[float, float, float, float, float, float]:
        """``(D, M, B, Km, H, N)``."""
        return (self.D, self.M, self.B, self.Km, self.H, self.N)


@dataclass(frozen=True)
class IIGains:
    """Gains of the I&I controllers ("ii" and "ii_paper").

    Parameters
    ----------
    delta : float
        Rate of the off-manifold coordinate, ``zeta' = -delta * zeta``.
    k1, k2 : float
        Gains of the adjustment functions ``beta1 = k1 * x1**3``, ``beta2 = k2 * x2**3``.
    k_load : float
        Load-torque estimation, "ii" only (``>= 0``; "ii_paper" takes only 0). 0, the
        default, is the law without it. Above 0 the controller estimates a constant load
        torque ``d0`` (N m) on the joint as ``theta_hat4 + k_load * x2``, with ``theta_hat4``
        one more last column of the closed-loop state (``th4_hat``), and cancels it on its
        manifold; ``BatchResult.load_estimate`` is the estimate at the end of a run.
    """

    delta: float = 1.0
    k1: float = 1.0
    k2: float = 1.0
    k_load: float = 0.0

    def __post_init__(self) -> None:
        for name in ("delta", "k1", "k2"):
            object.__setattr__(self, name, _check(f"gains.{name}", getattr(self, name), True))
        object.__setattr__(self, "k_load", _nonnegative("gains.k_load", self.k_load))

    def as_tuple(self) -> tuple[float, ...]:
        return (self.delta, self.k1, self.k2, self.k_load)


def _nonnegative(name: str, value: object) -> float:
    value = _check(name, value, False)
    if value < 0.0:
        raise ValueError(f"{name}: must be finite and >= 0, got {value}")
    return value


def _triple(name: str, value: object) -> tuple[float, float, float]:
    try:
        items: tuple[object, ...] = tuple(value)  # type: ignore[arg-type]
    except TypeError:
        raise TypeError(f"{name}: expected 3 numbers, got {type(value).__name__}") from None
    if len(items) != 3:
        raise ValueError(f"{name}: expected 3 numbers, got {len(items)}")
    return tuple(_check(f"{name}[{i}]", v, True) for i, v in enumerate(items))  # type: ignore[return-value]


@dataclass(frozen=True)
class BSGains:
    """Gains of adaptive backstepping with tuning functions ("bs").

    Parameters
    ----------
    c : 3 floats
        Error-coordinate gains ``c1, c2, c3 > 0``.
    gamma : 3 floats
        Adaptation gains, ``Gamma = diag(gamma) > 0``.
    theta3_min : float
        Projection bound: ``theta_hat3`` is not allowed to decrease below it.
    gamma_load : float
        Adaptation gain of a constant load torque ``d0`` (N m; ``>= 0``). 0, the default, is
        the law without it. Above 0, ``d0`` is one more unknown of step 2 (regressor ``D0``
        in ``x2'``), its estimate ``d_hat`` one more last column of the closed-loop state
        (``th4_hat``), updated by ``d_hat' = gamma_load * tau3[load]``;
        ``BatchResult.load_estimate`` is ``d_hat`` at the end of a run.
    """

    c: tuple[float, float, float] = (1.0, 1.0, 1.0)
    gamma: tuple[float, float, float] = (1.0, 1.0, 1.0)
    theta3_min: float = 0.0
    gamma_load: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "c", _triple("gains.c", self.c))
        object.__setattr__(self, "gamma", _triple("gains.gamma", self.gamma))
        object.__setattr__(self, "theta3_min", _check("gains.theta3_min", self.theta3_min, False))
        object.__setattr__(self, "gamma_load", _nonnegative("gains.gamma_load", self.gamma_load))

    def as_tuple(self) -> tuple[float, ...]:
        return (*self.c, *self.gamma, self.theta3_min, self.gamma_load)


@dataclass(frozen=True)
class IIExtGains:
    """Gains of the I&I controller that also adapts theta3 ("ii_ext").

    The motor voltage is a state of this controller (``x4 = u``); it adapts theta3 through
    ``beta3 = gamma3 * M0 * x3**3 * x4 / 3`` and steers ``x4`` to the I&I input ``alpha``.

    Parameters
    ----------
    delta : float
        Rate of the off-manifold coordinate ``zeta`` (as in "ii").
    k1, k2 : float
        Gains of the adjustment functions ``beta1 = k1 * x1**3``, ``beta2 = k2 * x2**3``.
    gamma3 : float
        Adaptation gain of theta3. Larger learns theta3 faster and makes the loop stiffer.
    kappa : float
        Nonlinear damping of the estimation errors' effect on ``zeta`` and ``e4 = x4 - alpha``.
    c4 : float
        Rate of the input error ``e4``.
    anti_windup : bool
        Where a row has a voltage limit (``u_max``), keep ``x4`` (the voltage the plant
        receives) within it: over the last 1 % below the limit the law pushes towards, ``x4'``
        is the law's ``v`` scaled by the room left, so it is 0 on the limit, and theta_hat3's
        update uses that same ``x4'``, so the estimation-error identities hold under the
        limit; ``x4(0)`` is clipped to it. ``False`` is the law that does not know the limit
        (it winds up). No effect without a limit.
    k_load : float
        Load-torque estimation as in :class:`IIGains` (``>= 0``; 0, the default, is the law
        without it): the estimate ``theta_hat4 + k_load * x2`` of a constant load ``d0``
        (N m), ``theta_hat4`` one more last column of the state, after ``x4``.
    """

    delta: float = 1.0
    k1: float = 1.0
    k2: float = 1.0
    gamma3: float = 0.1
    kappa: float = 0.001
    c4: float = 5.0
    anti_windup: bool = True
    k_load: float = 0.0

    def __post_init__(self) -> None:
        for name in ("delta", "k1", "k2", "gamma3", "kappa", "c4"):
            object.__setattr__(self, name, _check(f"gains.{name}", getattr(self, name), True))
        flag = self.anti_windup
        if not isinstance(flag, (bool, np.bool_)):
            raise ValueError(
                f"gains.anti_windup: expected True or False, got {flag!r} ({type(flag).__name__})"
            )
        object.__setattr__(self, "anti_windup", bool(flag))
        object.__setattr__(self, "k_load", _nonnegative("gains.k_load", self.k_load))

    def as_tuple(self) -> tuple[float, ...]:
        """The gains as the core takes them, ``anti_windup`` as 1.0 (on) or 0.0 (off)."""
        flag = 1.0 if self.anti_windup else 0.0
        return (self.delta, self.k1, self.k2, self.gamma3, self.kappa, self.c4, flag, self.k_load)


Gains = Union[IIGains, BSGains, IIExtGains]
