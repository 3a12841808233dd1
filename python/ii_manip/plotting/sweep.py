"""The summary figure of a sweep: metric histograms over the successful runs and the success
rate against every input and condition that varies (``SweepResult.plot``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..formatting import sweep_conditions
from .style import color

__all__ = ["plot_summary"]


def plot_summary(result: Any, *, bins: int = 30, figure: Any = None) -> Figure:
    """Summary figure: metric histograms (successful runs) and success rate per input.

    The second row shows, for every component of θ, x(0) and θ̂(0) that varies over the
    sweep, the fraction of successful runs in equal-width bins of that component; further
    rows show the same for the conditions that vary (plant factors, u_max, disturbance),
    and the title names the conditions.

    Returns
    -------
    matplotlib.figure.Figure
    """
    hist_metrics = ("settling_time", "overshoot", "iae", "u_peak", "u_energy", "est_error")
    varying: list[tuple[str, np.ndarray]] = []
    conditions: list[tuple[str, np.ndarray]] = []
    for attr, names, arr in result.input_arrays():
        for j, name in enumerate(names):
            # ptp of a constant infinite bound is NaN, which is not > 0: no panel.
            if arr.size and np.ptp(arr[:, j]) > 0:
                (conditions if attr in result.conditions else varying).append((name, arr[:, j]))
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
        for c in result.controllers:
            out = result.outputs[c]
            v = out[m][(out["status"] == 0) & np.isfinite(out[m])]
            if v.size:
                ax.hist(v, bins=bins, histtype="step", label=c, color=color(c))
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
        _success_panel(result, axes[1, k], name, values, bins)
    if varying:
        axes[1, 0].set_ylabel("success rate")
    for k in range(len(varying), ncols):
        axes[1, k].set_visible(False)
    for k in range(extra_rows * ncols):
        ax = axes[2 + k // ncols, k % ncols]
        if k < len(conditions):
            _success_panel(result, ax, *conditions[k], bins)
            if k % ncols == 0:
                ax.set_ylabel("success rate")
        else:
            ax.set_visible(False)
    title = (
        f"sweep: {result.n_samples:,} samples, seed {result.config['seed']}, "
        f"t_final {result.config['options']['t_final']} s, {result.config['options']['method']}"
    )
    described = sweep_conditions(result.config)
    fig.suptitle(title if not described else f"{title}\n{described}")
    return fig


def _success_panel(result: Any, ax: Any, name: str, values: np.ndarray, bins: int) -> None:
    """Success rate of every controller in equal-width bins of one input component."""
    edges = np.linspace(values.min(), values.max(), min(bins, 20) + 1)
    which = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, len(edges) - 2)
    centers = 0.5 * (edges[:-1] + edges[1:])
    counts = np.bincount(which, minlength=len(centers))
    for c in result.controllers:
        ok = np.bincount(which, weights=result.outputs[c]["status"] == 0, minlength=len(centers))
        with np.errstate(invalid="ignore", divide="ignore"):
            ax.plot(centers, ok / counts, marker=".", label=c, color=color(c))
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(name)
    ax.set_title(f"success vs {name}")
