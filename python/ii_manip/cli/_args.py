"""The argument types and option groups shared by the commands, written once.

Every type raises ``argparse.ArgumentTypeError`` with a message that quotes the value, so that
argparse reports ``--flag: 'value' is not ...`` and exits with status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
from collections.abc import Sequence
from typing import Any

from .._validate import METHODS
from ..controllers import REGISTRY
from ..solver import DEFAULT, DEFAULT_T_FINAL

__all__ = [
    "ArgumentParser",
    "finite_float",
    "positive_float",
    "positive_int",
    "count",
    "u_max",
    "percent",
    "initial_estimates",
    "add_conditions",
    "add_gains",
    "add_t_final",
    "gains_of",
    "add_solver_options",
    "solver_options",
]

# argparse (before Python 3.13) reads "-1e-3" or "-inf" as an unknown option rather than a
# negative number; this pattern makes every float spelling a value, so that the type check
# below can accept it or reject it with a clear message.
_NEGATIVE_NUMBER = re.compile(
    r"^-(\d+\.?\d*([eE][-+]?\d+)?|\.\d+([eE][-+]?\d+)?|inf|infinity|nan)$", re.IGNORECASE
)


class ArgumentParser(argparse.ArgumentParser):
    """An ArgumentParser that takes any negative float literal as a value."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def finite_float(text: str) -> float:
    """argparse type: a finite float ("nan", "inf" and non-numbers are rejected)."""
    value = _number(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    value = finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not positive")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not positive")
    return value


def count(text: str) -> int:
    """argparse type of a sample count that may be 0 (``--robustness-n``: 0 skips the study)."""
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is negative (0 skips the study)")
    return value


def u_max(text: str) -> float:
    """argparse type of ``--u-max``: a positive number, ``inf`` for no bound."""
    value = _number(text)
    if not value > 0.0:  # also refuses nan
        raise argparse.ArgumentTypeError(f"{text!r} is not positive (use inf for no bound)")
    return value


def percent(text: str) -> float:
    """argparse type of ``--plant-tolerance``: a percentage in [0, 100)."""
    value = _number(text)
    if not 0.0 <= value < 100.0:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not in [0, 100): the factors of D and M must stay positive"
        )
    return value


def initial_estimates(values: list[str], modes: tuple[str, ...]) -> Any:
    """The value of ``--theta-hat0``: one of `modes` or three numbers (ValueError otherwise)."""
    if len(values) == 1 and values[0] in modes:
        return values[0]
    if len(values) == 3:
        try:
            return [float(v) for v in values]
        except ValueError:
            pass
    raise ValueError(f"--theta-hat0: expected {' or '.join(modes)} or three numbers, got {values}")


_U_MAX_HELP = (
    "input bound [V]: the plant receives the control clipped to [-V, V] (an amplifier's "
    "saturation); the controllers compute with the unclipped value, except ii_ext with "
    "anti-windup (its default), which keeps its voltage state within the bound; inf for no "
    "bound (default: no bound)"
)
_DISTURBANCE_HELP = (
    "load torque d0 + d1 sin(omega t) [N m] on the joint, omega in rad/s, unknown to the "
    "controllers (those whose gains estimate a load, k_load or gamma_load > 0, estimate a "
    "constant one) (default: none)"
)


def add_conditions(parser: argparse.ArgumentParser) -> None:
    """``--u-max`` and ``--disturbance``, the constant conditions of sweeps and maps."""
    parser.add_argument("--u-max", type=u_max, default=None, metavar="V", help=_U_MAX_HELP)
    parser.add_argument(
        "--disturbance",
        nargs=3,
        type=finite_float,
        default=None,
        metavar=("D0", "D1", "OMEGA"),
        help=_DISTURBANCE_HELP,
    )


def _gain_setting(text: str) -> tuple[str, str]:
    """argparse type of one ``--gains`` value: ``NAME=VALUE``."""
    name, sep, value = text.partition("=")
    if not sep or not name or not value:
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=VALUE")
    return name, value


def add_gains(parser: argparse.ArgumentParser) -> None:
    """``--gains NAME=VALUE ...``: gains other than the defaults, for the controllers that
    have a gain of that name (:func:`gains_of`)."""
    parser.add_argument(
        "--gains",
        nargs="+",
        type=_gain_setting,
        default=[],
        metavar="NAME=VALUE",
        help="gains other than the defaults, each applied to every chosen controller that has "
        "a gain of that name (e.g. k1=2 gamma3=0.7 anti_windup=false); names a controller "
        "lacks are an error unless another chosen controller has them",
    )


_TRUE, _FALSE = ("true", "yes", "on", "1"), ("false", "no", "off", "0")


def _gain_value(name: str, text: str, default: Any) -> Any:
    """`text` as the value of gain `name`, of the type of its `default` (bool or float)."""
    if isinstance(default, bool):
        if text.lower() in _TRUE:
            return True
        if text.lower() in _FALSE:
            return False
        raise ValueError(f"--gains: {name}={text!r} is not a boolean (true or false)")
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"--gains: {name}={text!r} is not a number") from None


def gains_of(settings: Sequence[tuple[str, str]], controllers: Sequence[str]) -> Any:
    """The ``gains=`` of :func:`ii_manip.sweep`, :func:`ii_manip.roa` and
    :func:`ii_manip.simulate` from ``--gains`` settings: ``{controller: gains}`` for the
    controllers that have one of the named gains (the rest keep their defaults), None without
    settings. A name no chosen controller has is a ValueError naming it and the gains there
    are; invalid values are refused by the gains classes (naming the gain)."""
    if not settings:
        return None
    out: dict[str, Any] = {}
    used: set[str] = set()
    for c in controllers:
        cls = REGISTRY[c].gains
        fields = {f.name: f.default for f in dataclasses.fields(cls)}
        mine = {n: _gain_value(n, v, fields[n]) for n, v in settings if n in fields}
        if mine:
            out[c] = cls(**mine)
            used.update(mine)
    unknown = [n for n, _ in settings if n not in used]
    if unknown:
        known = sorted({f.name for c in controllers for f in dataclasses.fields(REGISTRY[c].gains)})
        raise ValueError(
            f"--gains: {', '.join(unknown)} is no gain of {', '.join(controllers)} "
            f"(their gains: {', '.join(known)})"
        )
    return out


def add_t_final(parser: argparse.ArgumentParser) -> None:
    """``--t-final``, the final time of every command that integrates."""
    parser.add_argument(
        "--t-final",
        type=positive_float,
        default=DEFAULT_T_FINAL,
        metavar="S",
        help="final time [s] (default: %(default)s)",
    )


def add_solver_options(parser: argparse.ArgumentParser) -> None:
    """``--t-final``, the integrator's flags with :data:`ii_manip.solver.DEFAULT`'s defaults,
    the thread count and ``--no-progress``."""
    add_t_final(parser)
    parser.add_argument(
        "--method",
        choices=METHODS,
        default=DEFAULT.method,
        help="integrator (default: %(default)s)",
    )
    parser.add_argument(
        "--rtol",
        type=positive_float,
        default=DEFAULT.rtol,
        help="dopri5, rodas5p and auto relative tolerance (default: %(default)g)",
    )
    parser.add_argument(
        "--atol",
        type=positive_float,
        default=DEFAULT.atol,
        help="dopri5, rodas5p and auto absolute tolerance (default: %(default)g)",
    )
    parser.add_argument(
        "--dt", type=positive_float, default=DEFAULT.dt, help="rk4 step [s] (default: %(default)g)"
    )
    parser.add_argument(
        "--max-steps",
        type=positive_int,
        default=DEFAULT.max_steps,
        help="step limit per trajectory (default: batch_sim's)",
    )
    parser.add_argument(
        "--num-threads",
        type=positive_int,
        default=None,
        help="threads per batch_sim call (default: all cores)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def solver_options(args: argparse.Namespace) -> dict[str, Any]:
    """The ``batch_sim`` options of the flags of :func:`add_solver_options`."""
    return {
        "t_final": args.t_final,
        "method": args.method,
        "rtol": args.rtol,
        "atol": args.atol,
        "dt": args.dt,
        "max_steps": args.max_steps,
    }
