"""The statistics of a sweep: success rates with their Wilson intervals, failure counts and
metric quantiles per controller, as records, a pandas frame or plain-text tables."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..formatting import aligned_table
from ..names import METRICS, STATUS_NAMES

__all__ = ["wilson_interval", "summary_records", "summary_frame", "format_summary"]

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


def summary_records(
    controllers: Sequence[str], outputs: Mapping[str, Mapping[str, np.ndarray]]
) -> dict[str, dict[str, Any]]:
    """The rows of :meth:`SweepResult.summary` as ``{controller: {column: value}}``, without pandas.

    Counts are ``int`` and statistics ``float``, as ``summary().to_dict("index")`` gives
    them; :func:`format_summary` takes either form.
    """
    rows: dict[str, dict[str, Any]] = {}
    for c in controllers:
        out = outputs[c]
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
            q: Any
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


def summary_frame(records: dict[str, dict[str, Any]]) -> Any:
    """The :meth:`SweepResult.summary` frame of :meth:`SweepResult.summary_records`' dict."""
    import pandas as pd

    return pd.DataFrame(list(records.values()), index=pd.Index(list(records), name="controller"))


def format_summary(summary: Any, metrics: Sequence[str] = METRICS) -> str:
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
    lines.extend(aligned_table(head, body))
    lines.append("")
    head = ["metric (successful runs)", "controller", "count", "mean", "q05", "q50", "q95"]
    body = []
    for m in metrics:
        for c, row in records.items():
            body.append(
                [m, str(c), f"{int(row[m + '_count']):,}"]
                + [f"{row[f'{m}_{s}']:.4g}" for s in ("mean", "q05", "q50", "q95")]
            )
    lines.extend(aligned_table(head, body))
    return "\n".join(lines)
