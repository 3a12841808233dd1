"""SweepResult: the per-sample summaries of a sweep, its statistics, table and plots.

In memory the inputs are stored once per sample and the outputs once per (controller, sample),
as preallocated numpy columns (about 355 bytes per sample with two controllers), so a sweep of
10^6 samples fits in a few hundred MB. The long table (one row per sample and controller) is
built on demand by :meth:`SweepResult.columns` and :meth:`SweepResult.to_pandas`, and is the
layout of the Parquet parts. The columns of the optional conditions (plant factors, input
bound, disturbance) are in the table only when the sweep has them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from .. import _ii_core

__all__ = [
    "SweepResult",
    "wilson_interval",
    "METRICS",
    "INPUT_COLUMNS",
    "CONDITION_COLUMNS",
    "OUTPUT_FIELDS",
    "STATUS_NAMES",
    "format_summary",
]

#: Per-trajectory metrics of batch_sim (the model specification, section 6).
METRICS = ("settling_time", "overshoot", "iae", "ise", "u_energy", "u_peak", "est_error")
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
#: Column order of the long table and of the Parquet parts of a sweep without conditions; the
#: columns of its conditions follow those of θ̂(0) (:func:`table_columns`).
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


def condition_names(config: dict[str, Any]) -> tuple[str, ...]:
    """The conditions a sweep configuration has, in :data:`CONDITION_COLUMNS` order."""
    return tuple(name for name in CONDITION_COLUMNS if name in config)


def table_columns(config: dict[str, Any]) -> tuple[str, ...]:
    """Column order of a sweep's long table: :data:`COLUMNS` with its condition columns."""
    extra = tuple(c for name in condition_names(config) for c in CONDITION_COLUMNS[name])
    if not extra:
        return COLUMNS
    at = COLUMNS.index(INPUT_COLUMNS["theta_hat0"][-1]) + 1
    return (*COLUMNS[:at], *extra, *COLUMNS[at:])


#: The status names in code order, as the compiled core lists them.
STATUS_NAMES: tuple[str, ...] = _ii_core.STATUS_NAMES
_Z95 = 1.959963984540054  # standard normal 97.5% quantile
_QUANTILES = (0.05, 0.5, 0.95)


def wilson_interval(successes: int, n: int, z: float = _Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95% for the default ``z``).

    Returns ``(nan, nan)`` when ``n == 0``.
    """
    if n <= 0:
        return (math.nan, math.nan)
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    center = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    # At k = 0 and k = n the bounds are exactly 0 and 1; rounding would miss them by an ulp.
    low = 0.0 if successes == 0 else max(0.0, center - half)
    high = 1.0 if successes == n else min(1.0, center + half)
    return (low, high)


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
            out = {name: np.empty(m, dtype=dt) for name, dt in OUTPUT_FIELDS.items()}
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
                    names = CONDITION_COLUMNS[cond]
                    if target.ndim == 1:
                        target[sl] = columns[names[0]][rows]
                    else:
                        for j, name in enumerate(names):
                            target[sl, j] = columns[name][rows]
            elif not np.array_equal(self.sample[sl], samples):
                raise ValueError("chunk columns: controllers cover different samples")
            out = self.outputs[c]
            for name in OUTPUT_FIELDS:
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
        for _input, names, arr in self._input_arrays():
            for j, name in enumerate(names):
                cols[name] = np.tile(arr[:, j], len(ctrls))
        for name, dt in OUTPUT_FIELDS.items():
            cols[name] = np.concatenate([self.outputs[c][name] for c in ctrls]).astype(dt)
        for j, fname in enumerate(FINAL_COLUMNS):
            cols[fname] = np.concatenate([self.outputs[c]["state_final"][:, j] for c in ctrls])
        return {name: cols[name] for name in table_columns(self.config)}

    def _input_arrays(self) -> list[tuple[str, tuple[str, ...], np.ndarray]]:
        """(input, column names, (m, k) values) of every input and condition of the sweep."""
        out = [(attr, names, getattr(self, attr)) for attr, names in INPUT_COLUMNS.items()]
        for cond, arr in self.conditions.items():
            out.append((cond, CONDITION_COLUMNS[cond], arr.reshape(len(arr), -1)))
        return out

    def to_pandas(self):
        """The long table as a pandas DataFrame (``controller`` is categorical)."""
        import pandas as pd

        cols = self.columns()
        df = pd.DataFrame(cols)
        df["controller"] = pd.Categorical.from_codes(cols["controller"], list(self.controllers))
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
    def summary(self):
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
        rows: dict[str, dict[str, Any]] = {}
        for c in self.controllers:
            out = self.outputs[c]
            status = out["status"]
            n = int(status.size)
            ok_mask = status == 0
            ok = int(ok_mask.sum())
            low, high = wilson_interval(ok, n)
            row: dict[str, Any] = {
                "n": n,
                "ok": ok,
                "success_rate": ok / n if n else math.nan,
                "ci_low": low,
                "ci_high": high,
                "settled": int(np.count_nonzero(ok_mask & np.isfinite(out["settling_time"]))),
            }
            for code, name in enumerate(STATUS_NAMES[1:], start=1):
                row[name] = int(np.count_nonzero(status == code))
            for m in METRICS:
                values = out[m][ok_mask]
                values = values[np.isfinite(values)]
                row[f"{m}_count"] = int(values.size)
                if values.size:
                    row[f"{m}_mean"] = float(np.mean(values))
                    q = np.quantile(values, _QUANTILES)
                else:
                    row[f"{m}_mean"] = math.nan
                    q = [math.nan] * len(_QUANTILES)
                for level, value in zip(("q05", "q50", "q95"), q):
                    row[f"{m}_{level}"] = float(value)
            rows[c] = row
        return rows

    def plot(self, *, bins: int = 30, figure=None):
        """Summary figure: metric histograms (successful runs) and success rate per input.

        The second row shows, for every component of θ, x(0) and θ̂(0) that varies over the
        sweep, the fraction of successful runs in equal-width bins of that component; further
        rows show the same for the conditions that vary (plant factors, u_max, disturbance),
        and the title names the conditions.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from matplotlib.figure import Figure

        hist_metrics = ("settling_time", "overshoot", "iae", "u_peak", "u_energy", "est_error")
        varying = []
        conditions = []
        for attr, names, arr in self._input_arrays():
            for j, name in enumerate(names):
                # ptp of a constant infinite bound is NaN, which is not > 0: no panel.
                if arr.size and np.ptp(arr[:, j]) > 0:
                    (conditions if attr in CONDITION_COLUMNS else varying).append((name, arr[:, j]))
        ncols = max(len(hist_metrics), len(varying), 1)
        extra_rows = -(-len(conditions) // ncols)
        fig = (
            figure
            if figure is not None
            else Figure(figsize=(3.2 * ncols, 3.2 * (2 + extra_rows)), layout="constrained")
        )
        axes = fig.subplots(2 + extra_rows, ncols, squeeze=False)
        for k, m in enumerate(hist_metrics):
            ax = axes[0, k]
            for c in self.controllers:
                out = self.outputs[c]
                v = out[m][(out["status"] == 0) & np.isfinite(out[m])]
                if v.size:
                    ax.hist(v, bins=bins, histtype="step", label=c)
            ax.set_title(m)
            ax.set_xlabel(m)
        axes[0, 0].set_ylabel("successful runs")
        for ax in axes[0]:
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize="small")
                break
        for k in range(len(hist_metrics), ncols):
            axes[0, k].set_visible(False)
        for k, (name, values) in enumerate(varying):
            self._success_panel(axes[1, k], name, values, bins)
        if varying:
            axes[1, 0].set_ylabel("success rate")
        for k in range(len(varying), ncols):
            axes[1, k].set_visible(False)
        for k in range(extra_rows * ncols):
            ax = axes[2 + k // ncols, k % ncols]
            if k < len(conditions):
                self._success_panel(ax, *conditions[k], bins)
                if k % ncols == 0:
                    ax.set_ylabel("success rate")
            else:
                ax.set_visible(False)
        title = (
            f"sweep: {self.n_samples:,} samples, seed {self.config['seed']}, "
            f"t_final {self.config['options']['t_final']} s, {self.config['options']['method']}"
        )
        described = describe_conditions(self.config)
        fig.suptitle(title if not described else f"{title}\n{described}")
        return fig

    def _success_panel(self, ax, name: str, values: np.ndarray, bins: int) -> None:
        """Success rate of every controller in equal-width bins of one input component."""
        edges = np.linspace(values.min(), values.max(), min(bins, 20) + 1)
        which = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, len(edges) - 2)
        centers = 0.5 * (edges[:-1] + edges[1:])
        counts = np.bincount(which, minlength=len(centers))
        for c in self.controllers:
            ok = np.bincount(which, weights=self.outputs[c]["status"] == 0, minlength=len(centers))
            with np.errstate(invalid="ignore", divide="ignore"):
                ax.plot(centers, ok / counts, marker=".", label=c)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(name)
        ax.set_title(f"success vs {name}")


def _vector_text(values: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:g}" for v in values) + ")"


def _law_text(law: Any, unit: str = "") -> str:
    """A short description of a distribution's configuration dict (or of a number).

    Constants read "= value", distributions "uniform on [low, high]" or "normal, mean ..., std
    ...", with common values written once.
    """
    if not isinstance(law, dict):
        return f"= {law:g}{unit}"
    kind = law["kind"]
    if kind == "fixed":
        values = law["value"]
        return f"= {values[0]:g}{unit}" if len(values) == 1 else f"= {_vector_text(values)}"
    a, b = (law["low"], law["high"]) if kind == "uniform" else (law["mean"], law["std"])
    if len(set(a)) == 1 and len(set(b)) == 1:
        a_text, b_text = f"{a[0]:g}", f"{b[0]:g}"
    else:
        a_text, b_text = _vector_text(a), _vector_text(b)
    if kind == "uniform":
        return f"uniform on [{a_text}, {b_text}]{unit}"
    return f"normal, mean {a_text}, std {b_text}{unit}"


def describe_conditions(config: dict[str, Any]) -> str:
    """One line naming a sweep's conditions ("" for a sweep without any)."""
    parts = []
    if "plant_factor" in config:
        parts.append(f"plant factors (D, M, B, Km, H, N) {_law_text(config['plant_factor'])}")
    if "u_max" in config:
        parts.append(f"u_max {_law_text(config['u_max'], ' V')}")
    if "disturbance" in config:
        parts.append(f"disturbance (d0, d1, omega) {_law_text(config['disturbance'])}")
    return "; ".join(parts)


def summary_frame(records: dict[str, dict[str, Any]]):
    """The :meth:`SweepResult.summary` frame of :meth:`SweepResult.summary_records`' dict."""
    import pandas as pd

    return pd.DataFrame(list(records.values()), index=pd.Index(list(records), name="controller"))


def format_summary(summary, metrics: Sequence[str] = METRICS) -> str:
    """Plain-text tables of a :meth:`SweepResult.summary` frame (for the CLI).

    ``summary`` may also be the ``{controller: row}`` dict of
    :meth:`SweepResult.summary_records`, which spares the import of pandas.
    """
    lines = []
    head = ["controller", "n", "ok", "success", "95% CI", "settled", *STATUS_NAMES[1:]]
    body = []
    records = summary if isinstance(summary, dict) else summary.to_dict("index")
    for c, row in records.items():
        body.append(
            [
                str(c),
                f"{int(row['n']):,}",
                f"{int(row['ok']):,}",
                f"{100 * row['success_rate']:.2f}%",
                f"[{100 * row['ci_low']:.2f}%, {100 * row['ci_high']:.2f}%]",
                f"{int(row['settled']):,}",
                *(f"{int(row[s]):,}" for s in STATUS_NAMES[1:]),
            ]
        )
    lines.extend(_table(head, body))
    lines.append("")
    head = ["metric (successful runs)", "controller", "count", "mean", "q05", "q50", "q95"]
    body = []
    for m in metrics:
        for c, row in records.items():
            body.append(
                [m, str(c), f"{int(row[m + '_count']):,}"]
                + [f"{row[f'{m}_{s}']:.4g}" for s in ("mean", "q05", "q50", "q95")]
            )
    lines.extend(_table(head, body))
    return "\n".join(lines)


def _table(head: list[str], body: list[list[str]]) -> list[str]:
    widths = [max(len(r[i]) for r in [head, *body]) for i in range(len(head))]
    # First column left-aligned (names), the others right-aligned (numbers).
    fmt = "  ".join(f"{{:{'<' if i == 0 else '>'}{w}}}" for i, w in enumerate(widths))
    out = [fmt.format(*head), "  ".join("-" * w for w in widths)]
    out.extend(fmt.format(*r) for r in body)
    return out
