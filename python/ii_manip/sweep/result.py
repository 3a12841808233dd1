"""SweepResult: the per-sample summaries of a sweep, its statistics, table and plots.

In memory the inputs are stored once per sample and the outputs once per (controller, sample),
as preallocated numpy columns (about 355 bytes per sample with two controllers, 48 more under
"rodas5p" or "auto"), so a sweep of 10^6 samples fits in a few hundred MB. The long table (one
row per sample and controller) is built on demand by :meth:`SweepResult.columns` and
:meth:`SweepResult.to_pandas`, and is the layout of the Parquet parts. The columns of the
optional conditions (plant factors, input bound, disturbance) are in the table only when the
sweep has them, and so are the counters of Jacobians, LU factorisations and switches
(``n_jac``, ``n_lu``, ``n_switch``), when its method is "rodas5p" or "auto", and the column of
the load estimate (``load_estimate``), when one of its controllers' gains estimates a load
torque.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any

import numpy as np

from ..names import METRICS, STATUS_NAMES
from .columns import (
    CONDITION_COLUMNS,
    FINAL_COLUMNS,
    INPUT_COLUMNS,
    LOAD_COLUMN,
    OUTPUT_FIELDS,
    condition_names,
    has_load_estimate,
    output_fields,
    table_columns,
)
from .summary import format_summary, summary_frame, summary_records, wilson_interval

__all__ = [
    "SweepResult",
    "wilson_interval",
    "METRICS",
    "INPUT_COLUMNS",
    "CONDITION_COLUMNS",
    "OUTPUT_FIELDS",
    "LOAD_COLUMN",
    "STATUS_NAMES",
    "format_summary",
    "summary_frame",
]


class SweepResult:
    """Per-sample summaries of a sweep: one row per sample and controller.

    Attributes
    ----------
    config : dict
        The full configuration (as in the manifest).
    sample : (m,) int64
        Sample indices held, ascending (all of ``range(n)`` for a finished sweep).
    theta, x0, theta_hat0 : (m, 3) float64
        Inputs of each sample (shared by all controllers).
    conditions : dict
        The sweep's optional conditions per sample, for those it has: ``"plant_factor"``
        (m, 6), ``"u_max"`` (m,), ``"disturbance"`` (m, 3); see also :attr:`plant_factor`,
        :attr:`plant_true`, :attr:`u_max`, :attr:`disturbance`.
    outputs : dict
        ``outputs[controller][field]``: (m,) arrays for the fields of :data:`OUTPUT_FIELDS`
        (and ``"n_jac"``, ``"n_lu"``, ``"n_switch"`` where the sweep's method is "rodas5p" or
        "auto", ``"load_estimate"`` where a controller of the sweep estimates a load torque)
        and ``"state_final"`` of shape (m, 6): the six states every controller has.
    """

    def __init__(
        self,
        config: dict[str, Any],
        sample: np.ndarray,
        theta: np.ndarray,
        x0: np.ndarray,
        theta_hat0: np.ndarray,
        outputs: dict[str, dict[str, np.ndarray]],
        conditions: dict[str, np.ndarray] | None = None,
    ) -> None:
        self.config = config
        self.sample = sample
        self.theta = theta
        self.x0 = x0
        self.theta_hat0 = theta_hat0
        self.outputs = outputs
        self.conditions = {} if conditions is None else conditions

    # ------------------------------------------------------------------ construction
    @classmethod
    def allocate(cls, config: dict[str, Any], samples: np.ndarray) -> SweepResult:
        """Uninitialised result with room for ``samples`` (filled by :meth:`fill`)."""
        m = len(samples)
        outputs = {}
        for c in config["controllers"]:
            out = {name: np.empty(m, dtype=dt) for name, dt in output_fields(config).items()}
            out["state_final"] = np.empty((m, 6))
            outputs[c] = out
        conditions = {}
        for name in condition_names(config):
            k = len(CONDITION_COLUMNS[name])
            conditions[name] = np.empty(m) if k == 1 else np.empty((m, k))
        return cls(
            config,
            np.asarray(samples, dtype=np.int64),
            np.empty((m, 3)),
            np.empty((m, 3)),
            np.empty((m, 3)),
            outputs,
            conditions,
        )

    def fill(self, offset: int, columns: dict[str, np.ndarray]) -> None:
        """Copy one chunk's long-format columns into rows ``offset:offset + k``."""
        codes = columns["controller"]
        for ci, c in enumerate(self.config["controllers"]):
            rows: Any = np.flatnonzero(codes == ci)
            k = len(rows)
            if k and rows[-1] - rows[0] == k - 1:
                # One run of rows (as run_chunk and the parts lay them out): views, no gathers.
                rows = slice(int(rows[0]), int(rows[0]) + k)
            sl = slice(offset, offset + k)
            samples = columns["sample"][rows]
            if ci == 0:
                self.sample[sl] = samples
                for attr, names in INPUT_COLUMNS.items():
                    target = getattr(self, attr)
                    for j, name in enumerate(names):
                        target[sl, j] = columns[name][rows]
                for cond, target in self.conditions.items():
                    cond_names = CONDITION_COLUMNS[cond]
                    if target.ndim == 1:
                        target[sl] = columns[cond_names[0]][rows]
                    else:
                        for j, name in enumerate(cond_names):
                            target[sl, j] = columns[name][rows]
            elif not np.array_equal(self.sample[sl], samples):
                raise ValueError("chunk columns: controllers cover different samples")
            out = self.outputs[c]
            for name in out:
                if name != "state_final":
                    out[name][sl] = columns[name][rows]
            for j, name in enumerate(FINAL_COLUMNS):
                out["state_final"][sl, j] = columns[name][rows]

    @classmethod
    def load(cls, directory: str | os.PathLike[str], *, allow_partial: bool = False) -> SweepResult:
        """Read a sweep directory written with ``out=``.

        Parameters
        ----------
        directory : the sweep's output directory
        allow_partial : accept a sweep with missing chunks (an interrupted run); otherwise
            raise ValueError naming how many are missing
        """
        from pathlib import Path

        from .store import chunk_ranges, finished_chunks, read_manifest, read_part

        path = Path(directory)
        config = read_manifest(path)["config"]
        ranges = chunk_ranges(config["n"], config["chunk_size"])
        done = sorted(finished_chunks(path, config))
        if len(done) < len(ranges) and not allow_partial:
            raise ValueError(
                f"{path}: {len(ranges) - len(done)} of {len(ranges)} chunks are missing "
                "(resume the sweep, or pass allow_partial=True)"
            )
        samples = np.concatenate(
            [np.arange(*ranges[c], dtype=np.int64) for c in done] or [np.empty(0, np.int64)]
        )
        result = cls.allocate(config, samples)
        offset = 0
        for c in done:
            result.fill(offset, read_part(path, c, config))
            offset += ranges[c][1] - ranges[c][0]
        return result

    # ------------------------------------------------------------------ basic views
    @property
    def controllers(self) -> tuple[str, ...]:
        return tuple(self.config["controllers"])

    @property
    def plant_factor(self) -> np.ndarray | None:
        """(m, 6) factors on the nominal plant's (D, M, B, Km, H, N), or None."""
        return self.conditions.get("plant_factor")

    @property
    def plant_true(self) -> np.ndarray | None:
        """(m, 6) true plant (D, M, B, Km, H, N) of each sample (nominal times factors), or None.

        These are the ``plant_true`` rows the sweep passed to ``batch_sim``.
        """
        if "plant_factor" not in self.conditions:
            return None
        from .config import plant_vector

        return plant_vector(self.config) * self.conditions["plant_factor"]

    @property
    def u_max(self) -> np.ndarray | None:
        """(m,) input bound of each sample [V], or None."""
        return self.conditions.get("u_max")

    @property
    def disturbance(self) -> np.ndarray | None:
        """(m, 3) load torque (d0, d1, omega) of each sample, or None."""
        return self.conditions.get("disturbance")

    @property
    def load_estimate(self) -> dict[str, np.ndarray] | None:
        """``{controller: (m,) estimate of the load torque d0 [N m] at the end}`` (NaN for a
        controller that does not estimate one), or None for a sweep without load estimation."""
        if not has_load_estimate(self.config):
            return None
        return {c: self.outputs[c][LOAD_COLUMN] for c in self.controllers}

    @property
    def n_samples(self) -> int:
        return int(len(self.sample))

    @property
    def complete(self) -> bool:
        """True when every sample of the configuration is present."""
        return self.n_samples == self.config["n"]

    def __len__(self) -> int:
        return self.n_samples * len(self.controllers)

    def __repr__(self) -> str:
        state = "complete" if self.complete else "partial"
        return (
            f"SweepResult({self.n_samples:,} of {self.config['n']:,} samples, "
            f"controllers={self.controllers}, seed={self.config['seed']}, {state})"
        )

    def columns(self, controllers: Iterable[str] | None = None) -> dict[str, np.ndarray]:
        """The long table as numpy columns, rows ordered by (controller, sample)."""
        ctrls = list(self.controllers if controllers is None else controllers)
        m = self.n_samples
        cols: dict[str, np.ndarray] = {}
        codes = [self.controllers.index(c) for c in ctrls]
        cols["controller"] = np.repeat(np.asarray(codes, dtype=np.int8), m)
        cols["sample"] = np.tile(self.sample, len(ctrls))
        for _input, names, arr in self.input_arrays():
            for j, name in enumerate(names):
                cols[name] = np.tile(arr[:, j], len(ctrls))
        for name, dt in output_fields(self.config).items():
            cols[name] = np.concatenate([self.outputs[c][name] for c in ctrls]).astype(dt)
        for j, fname in enumerate(FINAL_COLUMNS):
            cols[fname] = np.concatenate([self.outputs[c]["state_final"][:, j] for c in ctrls])
        return {name: cols[name] for name in table_columns(self.config)}

    def input_arrays(self) -> list[tuple[str, tuple[str, ...], np.ndarray]]:
        """(input, column names, (m, k) values) of every input and condition of the sweep."""
        out: list[tuple[str, tuple[str, ...], np.ndarray]] = [
            (attr, names, getattr(self, attr)) for attr, names in INPUT_COLUMNS.items()
        ]
        for cond, arr in self.conditions.items():
            out.append((cond, CONDITION_COLUMNS[cond], arr.reshape(len(arr), -1)))
        return out

    def to_pandas(self) -> Any:
        """The long table as a pandas DataFrame (``controller`` is categorical)."""
        import pandas as pd

        cols = self.columns()
        df = pd.DataFrame(cols)
        # pandas-stubs type from_codes's codes as integer arrays only; these are int8 codes.
        df["controller"] = pd.Categorical.from_codes(  # type: ignore[call-overload]
            cols["controller"], list(self.controllers)
        )
        return df

    def to_parquet(self, path: str | os.PathLike[str]) -> None:
        """Write the long table to one Parquet file."""
        import pyarrow.parquet as pq

        from .store import _arrow_table

        pq.write_table(_arrow_table(self.columns(), list(self.controllers), {}), path)

    def equals(self, other: SweepResult) -> bool:
        """Exact equality of configuration and every value (NaN equal to NaN).

        The chunk size is not compared: it changes the layout on disk, never a row.
        """
        mine = {k: v for k, v in self.config.items() if k != "chunk_size"}
        theirs = {k: v for k, v in other.config.items() if k != "chunk_size"}
        if mine != theirs:
            return False
        if not np.array_equal(self.sample, other.sample):
            return False
        for attr in ("theta", "x0", "theta_hat0"):
            if not np.array_equal(getattr(self, attr), getattr(other, attr), equal_nan=True):
                return False
        if set(self.conditions) != set(other.conditions):
            return False
        for name, arr in self.conditions.items():
            if not np.array_equal(arr, other.conditions[name], equal_nan=True):
                return False
        for c in self.controllers:
            for name, arr in self.outputs[c].items():
                if not np.array_equal(arr, other.outputs[c][name], equal_nan=arr.dtype.kind == "f"):
                    return False
        return True

    # ------------------------------------------------------------------ statistics
    def summary(self) -> Any:
        """Per-controller statistics as a pandas DataFrame indexed by controller.

        Columns: ``n``; ``ok`` (status OK) and ``success_rate`` with its 95% Wilson interval
        ``ci_low``, ``ci_high``; ``settled`` (OK and a finite settling time); one count per
        failure status (``DIVERGED`` ...); and for each metric ``<m>_mean``, ``<m>_q05``,
        ``<m>_q50``, ``<m>_q95`` over the successful runs where the metric is finite
        (``settling_time`` is NaN for an OK run that never entered its band), with
        ``<m>_count`` the number of values used. Quantiles are numpy's default (linear).
        """
        return summary_frame(self.summary_records())

    def summary_records(self) -> dict[str, dict[str, Any]]:
        """The rows of :meth:`summary` as ``{controller: {column: value}}``, without pandas.

        Counts are ``int`` and statistics ``float``, as ``summary().to_dict("index")`` gives
        them; :func:`format_summary` takes either form.
        """
        return summary_records(self.controllers, self.outputs)

    def plot(self, *, bins: int = 30, figure: Any = None) -> Any:
        """Summary figure: metric histograms (successful runs) and success rate per input.

        The second row shows, for every component of θ, x(0) and θ̂(0) that varies over the
        sweep, the fraction of successful runs in equal-width bins of that component; further
        rows show the same for the conditions that vary (plant factors, u_max, disturbance),
        and the title names the conditions.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..plotting.sweep import plot_summary

        return plot_summary(self, bins=bins, figure=figure)
