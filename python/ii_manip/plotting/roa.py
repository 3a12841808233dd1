"""Region-of-attraction maps: settling time where a run settled, a flat colour per failure
status elsewhere (the figures of :func:`ii_manip.sweep.roa` results)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.colors import ListedColormap, to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..formatting import map_conditions, vector
from ..names import STATUS_NAMES

__all__ = ["STATUS_COLORS", "draw_map", "new_axes", "plot_roa"]

#: Colour of each failure status (and of OK runs that never settled) in region maps.
STATUS_COLORS = {
    "OK, not settled": "#bdbdbd",
    "DIVERGED": "#d62728",
    "NONFINITE": "#000000",
    "MAX_STEPS": "#ff7f0e",
    "STEP_TOO_SMALL": "#9467bd",
    "SINGULAR_INPUT": "#e377c2",
}


def new_axes() -> Any:
    """The axes of a new one-map figure."""
    return Figure(figsize=(5.5, 4.5), layout="constrained").subplots()


def draw_map(
    ax: Any, result: Any, *, vmax: float | None, colorbar: bool, method: bool = False
) -> None:
    """Draw one region map (a :class:`ii_manip.sweep.RoaResult`) on `ax`; `method` names the
    integration method in the panel's title."""
    extent = (
        result.x1[0] - 0.5 * (result.x1[1] - result.x1[0]),
        result.x1[-1] + 0.5 * (result.x1[1] - result.x1[0]),
        result.x2[0] - 0.5 * (result.x2[1] - result.x2[0]),
        result.x2[-1] + 0.5 * (result.x2[1] - result.x2[0]),
    )
    ok = result.status == 0
    settled = ok & np.isfinite(result.settling_time)
    t = np.ma.masked_where(~settled, result.settling_time)
    top = vmax if vmax is not None else (float(t.max()) if settled.any() else 1.0)
    top = top if top > 0 else 1.0  # all settled at t = 0: keep a valid colour scale
    image = ax.imshow(
        t,
        origin="lower",
        extent=extent,
        aspect="auto",
        cmap="viridis",
        vmin=0.0,
        vmax=top,
        interpolation="nearest",
    )
    # Every non-settled cell gets the flat colour of its class, drawn over the settling map.
    category = np.full(result.status.shape, -1)
    labels = list(STATUS_COLORS)
    category[ok & ~settled] = 0
    for code, name in enumerate(STATUS_NAMES[1:], start=1):
        category[result.status == code] = labels.index(name)
    overlay = np.ma.masked_where(category < 0, category)
    cmap = ListedColormap([to_rgba(STATUS_COLORS[k]) for k in labels])
    ax.imshow(
        overlay,
        origin="lower",
        extent=extent,
        aspect="auto",
        cmap=cmap,
        vmin=-0.5,
        vmax=len(labels) - 0.5,
        interpolation="nearest",
    )
    present = [k for i, k in enumerate(labels) if np.any(category == i)]
    if present:
        ax.legend(
            handles=[Patch(color=STATUS_COLORS[k], label=k) for k in present],
            loc="upper right",
            fontsize="x-small",
            framealpha=0.8,
        )
    if colorbar:
        ax.figure.colorbar(image, ax=ax, label="settling time [s]")
    ax.set_xlabel("x1(0) [rad]")
    ax.set_ylabel("x2(0) [rad/s]")
    name = f"{result.controller}, {result.options['method']}" if method else result.controller
    ax.set_title(
        f"{name}: {100 * result.success_fraction:.1f}% OK, "
        f"{100 * result.settled_fraction:.1f}% settled"
    )


def plot_roa(results: Sequence[Any], *, figure: Any = None) -> Figure:
    """Side-by-side region maps sharing one settling-time scale, inputs in the title (and the
    method in each panel's title where the maps' methods differ).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not results:
        raise ValueError("plot_roa needs at least one RoaResult")
    fig = (
        figure
        if figure is not None
        else Figure(figsize=(5.5 * len(results), 4.8), layout="constrained")
    )
    axes = fig.subplots(1, len(results), squeeze=False)[0]
    finite = [r.settling_time[(r.status == 0) & np.isfinite(r.settling_time)] for r in results]
    finite = [f for f in finite if f.size]
    vmax = max(float(f.max()) for f in finite) if finite else 1.0
    methods = {r.options["method"] for r in results}
    for ax, r in zip(axes, results):
        draw_map(ax, r, vmax=vmax, colorbar=r is results[-1], method=len(methods) > 1)
    first = results[0]
    mode = "" if first.theta_hat0_mode == "given" else f" ({first.theta_hat0_mode})"
    opts = first.options
    title = (
        f"Region of attraction: θ = {vector(first.theta)}, "
        f"θ̂(0) = {vector(first.theta_hat0)}{mode}, x3(0) = {first.x3:g}, "
        f"t_final = {opts['t_final']:g} s" + (f", {opts['method']}" if len(methods) == 1 else "")
    )
    described = map_conditions(first.plant_factor, first.u_max, first.disturbance)
    fig.suptitle(title if not described else f"{title}\n{described}")
    return fig
