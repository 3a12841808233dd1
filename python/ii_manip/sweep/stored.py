"""How a sweep's configuration stores plain values and gains: a JSON round trip, so that the
configuration in memory is the one the manifest holds."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from ..controllers import REGISTRY

__all__ = ["_plain", "_gains_config", "load_estimators"]


def _plain(value: Any) -> Any:
    """JSON round trip: tuples become lists, floats keep their exact repr."""
    return json.loads(json.dumps(value, allow_nan=True))


#: Gains added after sweeps began to store their gains: kept out of a configuration while at
#: their defaults, so that a configuration (and its digest) without them is the one a sweep
#: stored before they existed, and those sweeps still resume; the gains classes fill them in
#: with their defaults when a configuration is read back.
_LATER_GAINS = ("anti_windup", "k_load", "gamma_load")


def _gains_entry(gains: Any) -> dict[str, Any]:
    """A gains object as stored in a configuration (:data:`_LATER_GAINS` left out at their
    defaults)."""
    defaults = dataclasses.asdict(type(gains)())
    plain = dataclasses.asdict(gains)
    return _plain({k: v for k, v in plain.items() if not (k in _LATER_GAINS and v == defaults[k])})


def _gains_config(controllers: tuple[str, ...], gains: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if gains is None:
        return {c: None for c in controllers}
    if isinstance(gains, dict):
        unknown = set(gains) - set(controllers)
        if unknown:
            raise ValueError(f"gains: controllers {sorted(unknown)} are not in {controllers}")
        for c in controllers:
            g = gains.get(c)
            out[c] = None if g is None else _gains_entry(g)
        return out
    # One gains object: it applies to the controllers of its kind, defaults to the others.
    kinds = tuple(c for c, entry in REGISTRY.items() if isinstance(gains, entry.gains))
    if not kinds:
        classes = ", ".join(dict.fromkeys(entry.gains.__name__ for entry in REGISTRY.values()))
        raise TypeError(
            f"gains must be {classes}, a dict {{controller: gains}} or None, "
            f"got {type(gains).__name__}"
        )
    if not any(c in kinds for c in controllers):
        raise ValueError(f"gains of type {type(gains).__name__} fit none of {controllers}")
    for c in controllers:
        out[c] = _gains_entry(gains) if c in kinds else None
    return out


def load_estimators(controllers: Any, stored: dict[str, Any]) -> tuple[str, ...]:
    """The controllers among ``controllers`` whose stored gains (``stored``, as
    :func:`_gains_config` makes them) estimate a load torque: their tables gain a
    ``load_estimate`` column."""
    out = []
    for c in controllers:
        entry = REGISTRY[c]
        g = stored.get(c)
        if g is not None and entry.state_dim_of(entry.gains(**g)) > entry.state_dim:
            out.append(c)
    return tuple(out)
