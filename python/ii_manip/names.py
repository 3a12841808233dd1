"""The lists of names the package shares: metrics, statuses, plant fields, state and column
names. Taken from the compiled core where it exports them; the state names are sized by each
controller's state length (``CONTROLLER_STATE_DIM``), so a controller with states of its own
gets a column for each of them.

Examples
--------
>>> from ii_manip.names import csv_columns
>>> csv_columns("ii_ext")
('t', 'x1', 'x2', 'x3', 'th1_hat', 'th2_hat', 'th3_hat', 'x4', 'u')
"""

from __future__ import annotations

import dataclasses

from . import _ii_core
from .controllers import REGISTRY
from .params import PlantParams

__all__ = [
    "METRICS",
    "STATUS_NAMES",
    "PLANT_FIELDS",
    "COMMON_STATES",
    "state_names",
    "csv_columns",
]

#: Names of the per-trajectory metrics, in the order of the model specification (the core's).
METRICS: tuple[str, ...] = tuple(_ii_core.METRICS)
#: The status names in code order, as the compiled core lists them.
STATUS_NAMES: tuple[str, ...] = tuple(_ii_core.STATUS_NAMES)
#: The physical plant parameters, in the order of ``plant_factor`` and of ``plant_true`` rows.
PLANT_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(PlantParams))
#: The six states every controller's closed loop has: the plant's, then the estimates.
COMMON_STATES = ("x1", "x2", "x3", "th1_hat", "th2_hat", "th3_hat")
#: The name of the load estimator's state, the last column of a load-estimating controller.
LOAD_STATE = "th4_hat"


def state_names(controller: str, gains: object = None) -> tuple[str, ...]:
    """Names of `controller`'s closed-loop states under `gains` (None: its defaults):
    :data:`COMMON_STATES`, then its own states numbered on from the plant's (``x4`` = u for
    "ii_ext"), then :data:`LOAD_STATE` where the gains estimate a load torque.

    Raises
    ------
    ValueError
        For a name that is not a controller of the core.

    Examples
    --------
    >>> from ii_manip.params import IIGains
    >>> state_names("ii", IIGains(k_load=1.0))[-2:]
    ('th3_hat', 'th4_hat')
    """
    dims = _ii_core.CONTROLLER_STATE_DIM
    if controller not in dims:
        raise ValueError(
            f"controller: unknown {controller!r} (expected one of {tuple(_ii_core.CONTROLLERS)})"
        )
    own = int(dims[controller]) - len(COMMON_STATES)
    names = (*COMMON_STATES, *(f"x{4 + i}" for i in range(own)))
    if gains is None:
        return names
    load = REGISTRY[controller].state_dim_of(gains) > len(names)
    return (*names, LOAD_STATE) if load else names


def csv_columns(controller: str, gains: object = None) -> tuple[str, ...]:
    """Columns of a trajectory's CSV under `controller` and `gains`: ``t``, its states, then
    ``u``."""
    return ("t", *state_names(controller, gains), "u")
