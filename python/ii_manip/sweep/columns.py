"""The columns of a sweep's long table (and of its Parquet parts): inputs, optional conditions,
outputs, final states, for a sweep under a stiff method its counters of Jacobians, LU
factorisations and switches, and for a sweep with load-estimating controllers the load estimate.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..names import METRICS
from .stored import load_estimators

__all__ = [
    "OUTPUT_FIELDS",
    "STATE_NAMES",
    "FINAL_COLUMNS",
    "INPUT_COLUMNS",
    "CONDITION_COLUMNS",
    "COLUMNS",
    "LOAD_COLUMN",
    "STIFF_METHODS",
    "STIFF_COUNTERS",
    "has_load_estimate",
    "has_stiff_counters",
    "output_fields",
    "condition_names",
    "table_columns",
]

#: Scalar outputs of batch_sim kept per row, with their dtypes (state_final is split in the six
#: states every controller has; a controller's own states, such as "ii_ext"'s x4 = u, are not kept).
OUTPUT_FIELDS: dict[str, Any] = {
    "status": np.int8,
    "t_reached": np.float64,
    "n_steps": np.int64,
    "n_rejected": np.int64,
    "n_rhs": np.int64,
    **{m: np.float64 for m in METRICS},
}
STATE_NAMES = ("x1", "x2", "x3", "theta_hat1", "theta_hat2", "theta_hat3")
FINAL_COLUMNS = tuple(f"{s}_final" for s in STATE_NAMES)
INPUT_COLUMNS = {
    "theta": ("theta1", "theta2", "theta3"),
    "x0": ("x1_0", "x2_0", "x3_0"),
    "theta_hat0": ("theta_hat1_0", "theta_hat2_0", "theta_hat3_0"),
}
#: Columns of the optional conditions, each in the table only when the sweep has it:
#: the factors on the nominal plant's (D, M, B, Km, H, N), the input bound u_max [V] and the
#: load torque tau_d(t) = d0 + d1 sin(omega t) (d0, d1 [N m], omega [rad/s]).
CONDITION_COLUMNS = {
    "plant_factor": ("factor_D", "factor_M", "factor_B", "factor_Km", "factor_H", "factor_N"),
    "u_max": ("u_max",),
    "disturbance": ("d0", "d1", "omega"),
}
#: Column order of the long table and of the Parquet parts of a sweep without conditions under
#: an explicit method; the columns of its conditions follow those of θ̂(0), the stiff methods'
#: counters follow ``n_rhs`` and the load estimate the final states (:func:`table_columns`).
COLUMNS = (
    "controller",
    "sample",
    *INPUT_COLUMNS["theta"],
    *INPUT_COLUMNS["x0"],
    *INPUT_COLUMNS["theta_hat0"],
    "status",
    "t_reached",
    *FINAL_COLUMNS,
    "n_steps",
    "n_rejected",
    "n_rhs",
    *METRICS,
)


#: The column of a controller's estimate of a constant load torque d0 [N m] at the end (its
#: ``BatchResult.load_estimate``; NaN for a controller that does not estimate one), in the
#: table of a sweep where at least one controller's gains estimate a load.
LOAD_COLUMN = "load_estimate"

#: The methods whose rows count Jacobians, LU factorisations and switches.
STIFF_METHODS = ("rodas5p", "auto")
#: Their counters (``BatchResult.n_jac``, ``n_lu``, ``n_switch``), in the table of a sweep under
#: one of :data:`STIFF_METHODS` only: under "dopri5" and "rk4" they are zero in every row, and
#: the table of such a sweep stays the one it always had.
STIFF_COUNTERS: dict[str, Any] = {"n_jac": np.int64, "n_lu": np.int64, "n_switch": np.int64}


def has_load_estimate(config: dict[str, Any]) -> bool:
    """True when a controller of the sweep configuration estimates a load torque (a
    configuration without controllers or gains has none that does)."""
    gains = config.get("options", {}).get("gains", {})
    return bool(load_estimators(config.get("controllers", ()), gains))


def has_stiff_counters(config: dict[str, Any]) -> bool:
    """True when the sweep configuration's method is one of :data:`STIFF_METHODS` (a
    configuration without options has none)."""
    return config.get("options", {}).get("method") in STIFF_METHODS


def output_fields(config: dict[str, Any]) -> dict[str, Any]:
    """The per-row outputs a sweep keeps: :data:`OUTPUT_FIELDS`, with :data:`STIFF_COUNTERS`
    and :data:`LOAD_COLUMN` where the sweep has them."""
    fields = dict(OUTPUT_FIELDS)
    if has_stiff_counters(config):
        fields.update(STIFF_COUNTERS)
    if has_load_estimate(config):
        fields[LOAD_COLUMN] = np.float64
    return fields


def condition_names(config: dict[str, Any]) -> tuple[str, ...]:
    """The conditions a sweep configuration has, in :data:`CONDITION_COLUMNS` order."""
    return tuple(name for name in CONDITION_COLUMNS if name in config)


def table_columns(config: dict[str, Any]) -> tuple[str, ...]:
    """Column order of a sweep's long table: :data:`COLUMNS` with its condition columns after
    θ̂(0)'s, the stiff methods' counters (:data:`STIFF_COUNTERS`, where it has them) after
    ``n_rhs`` and its load estimate (:data:`LOAD_COLUMN`, where it has one) after the final
    states."""
    cols = COLUMNS
    if has_stiff_counters(config):
        at = cols.index("n_rhs") + 1
        cols = (*cols[:at], *STIFF_COUNTERS, *cols[at:])
    if has_load_estimate(config):
        at = cols.index(FINAL_COLUMNS[-1]) + 1
        cols = (*cols[:at], LOAD_COLUMN, *cols[at:])
    extra = tuple(c for name in condition_names(config) for c in CONDITION_COLUMNS[name])
    if not extra:
        return cols
    at = cols.index(INPUT_COLUMNS["theta_hat0"][-1]) + 1
    return (*cols[:at], *extra, *cols[at:])
