"""Figures of closed-loop trajectories: the paper's Figures 2 and 3, the escape figure of
scenario B and the one-run figure of ``ii-manip simulate --plot``.

The figures take plain arrays wrapped in :class:`Series`, so this module knows nothing about the
simulator but each controller's line style (:mod:`.style`); the studies and the command line
build the series. Sizes and fonts are chosen to be readable at 100 % zoom: 8 x 9 in at 100 dpi
for a single column of panels, fonts of 10-12 pt, every axis labelled with its quantity and
unit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .style import (
    COLUMN_SIZE,
    PARAMETER_UNITS,
    RC,
    STATE_LABELS,
    TIME_LABEL,
    TRUE_STYLE,
    WIDE_SIZE,
    Figure,
    line_style,
    plt,
)

__all__ = ["Series", "figure_states", "figure_estimates", "figure_escape", "figure_trajectory"]


@dataclass(frozen=True)
class Series:
    """One sampled closed-loop trajectory, ready to plot.

    Attributes
    ----------
    key : str
        Controller name (one of ``ii_manip.CONTROLLERS``); selects the colour and line style
        of its entry in the controller registry.
    label : str
        Legend text.
    t : ndarray, shape (T,)
        Sample times [s].
    states : ndarray, shape (T, 6) or (T, 7)
        (x1, x2, x3, th1_hat, th2_hat, th3_hat) at the samples; NaN after a failure.
    estimates : ndarray, shape (T, 3)
        The controller's estimate of theta at the samples (th_hat + beta(x) for I&I).
    u : ndarray, shape (T,)
        Control input [V] at the samples.
    settling_time : float or None
        Settling time of x1 [s], None when x1 does not settle.
    escape_time : float or None
        Time [s] at which the run failed (state beyond the divergence bound, ...), None if it
        reached t_final.
    final_state : ndarray, shape (6,) or (7,), or None
        State at `escape_time`, drawn as a marker so that the escape is visible even though the
        regular samples stop before it.
    final_estimates : ndarray, shape (3,) or None
        Estimates at `escape_time`.
    """

    key: str
    label: str
    t: np.ndarray
    states: np.ndarray
    estimates: np.ndarray
    u: np.ndarray
    settling_time: float | None = None
    escape_time: float | None = None
    final_state: np.ndarray | None = None
    final_estimates: np.ndarray | None = None

    @property
    def style(self) -> dict[str, Any]:
        """Line properties of this controller (a plain line for a key that is none)."""
        return line_style(self.key)


def _with_final(series: Series, values: np.ndarray, final: np.ndarray | None):
    """Sample times and values, extended by the state at the escape time if there is one."""
    if series.escape_time is None or final is None:
        return series.t, values
    keep = series.t < series.escape_time
    return (
        np.append(series.t[keep], series.escape_time),
        np.append(values[keep], final),
    )


def figure_states(
    series: Sequence[Series], title: str, band: float | None = None, t_final: float = 20.0
) -> Figure:
    """x1, x2, x3 against t in three stacked panels (the paper's Figure 2).

    Parameters
    ----------
    series : sequence of Series
        One per controller.
    title : str
        Figure title.
    band : float, optional
        Half-width of the settling band of x1 [rad]; shaded, with each settling time marked.
    t_final : float
        Right end of the time axis [s].
    """
    with plt.rc_context(RC):
        fig, axes = plt.subplots(3, 1, sharex=True, figsize=COLUMN_SIZE, layout="constrained")
        for i, ax in enumerate(axes):
            for s in series:
                ax.plot(s.t, s.states[:, i], label=s.label, **s.style)
            ax.axhline(0.0, color="0.4", linewidth=0.8)
            ax.set_ylabel(STATE_LABELS[i])
        if band is not None:
            axes[0].axhspan(
                -band, band, color="0.6", alpha=0.3, label=f"settling band ±{band:g} rad"
            )
            for s in series:
                if s.settling_time is not None:
                    axes[0].axvline(
                        s.settling_time,
                        color=s.style.get("color"),
                        linestyle=":",
                        linewidth=1.5,
                        label=f"{s.key} settles at {s.settling_time:.2f} s",
                    )
        axes[-1].set_xlabel(TIME_LABEL)
        axes[-1].set_xlim(0.0, t_final)
        fig.suptitle(title)
        fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=2)
    return fig


def figure_estimates(
    series: Sequence[Series], theta: Sequence[float], title: str, t_final: float = 20.0
) -> Figure:
    """Estimates of theta1, theta2, theta3 against t, true values dashed (the paper's Figure 3).

    The estimate drawn is whatever each series carries: th_hat + beta(x) for I&I, th_hat for
    backstepping.
    """
    with plt.rc_context(RC):
        fig, axes = plt.subplots(3, 1, sharex=True, figsize=COLUMN_SIZE, layout="constrained")
        for i, ax in enumerate(axes):
            for s in series:
                ax.plot(s.t, s.estimates[:, i], label=s.label, **s.style)
            ax.axhline(theta[i], label="true value", **TRUE_STYLE)
            ax.set_ylabel(f"estimate of $\\theta_{i + 1}$ [{PARAMETER_UNITS[i]}]")
        axes[-1].set_xlabel(TIME_LABEL)
        axes[-1].set_xlim(0.0, t_final)
        fig.suptitle(title)
        fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=2)
    return fig


def _spans_decades(series: Sequence[Series], row: int) -> bool:
    """True if state `row` of some series grows beyond 100 (an escape): use a symlog axis."""
    peaks = [np.nanmax(np.abs(s.states[:, row]), initial=0.0) for s in series]
    peaks += [abs(s.final_state[row]) for s in series if s.final_state is not None]
    finite = [p for p in peaks if np.isfinite(p)]
    return bool(finite) and max(finite) > 100.0


def figure_escape(
    series: Sequence[Series], theta: Sequence[float], title: str, t_final: float = 20.0
) -> Figure:
    """States and the theta3 estimate of a scenario in which some runs fail.

    Two columns: the whole interval on the left, the first moments (up to twice the latest
    escape time) on the right. The state axes are symmetric-logarithmic (linear within ±1) so
    that a state escaping to the divergence bound and one regulated to zero are both visible;
    states that stay below 100 in magnitude keep a linear axis.
    Each escape time is marked by a vertical dotted line and a cross at the state where the run
    stopped.
    """
    escapes = [s.escape_time for s in series if s.escape_time is not None]
    t_zoom = min(t_final, 2.0 * max(escapes)) if escapes else min(t_final, 2.0)
    labels = (*STATE_LABELS, f"estimate of $\\theta_3$ [{PARAMETER_UNITS[2]}]")
    with plt.rc_context(RC):
        fig, axes = plt.subplots(4, 2, sharex="col", figsize=WIDE_SIZE, layout="constrained")
        for row in range(4):
            for col, t_end in enumerate((t_final, t_zoom)):
                ax = axes[row, col]
                for s in series:
                    if row < 3:
                        final = None if s.final_state is None else s.final_state[row]
                        t, y = _with_final(s, s.states[:, row], final)
                    else:
                        final = None if s.final_estimates is None else s.final_estimates[2]
                        t, y = _with_final(s, s.estimates[:, 2], final)
                    ax.plot(t, y, label=s.label, **s.style)
                    if s.escape_time is not None:
                        ax.axvline(
                            s.escape_time,
                            color=s.style.get("color"),
                            linestyle=":",
                            linewidth=1.5,
                            label=f"{s.key} escapes at t = {s.escape_time:.3f} s",
                        )
                        if final is not None and np.isfinite(final):
                            ax.plot(
                                [s.escape_time],
                                [final],
                                marker="x",
                                markersize=9,
                                color=s.style.get("color"),
                            )
                if row < 3:
                    if _spans_decades(series, row):
                        ax.set_yscale("symlog", linthresh=1.0)
                    ax.axhline(0.0, color="0.4", linewidth=0.8)
                else:
                    ax.axhline(theta[2], label="true value", **TRUE_STYLE)
                ax.set_xlim(0.0, t_end)
                if col == 0:
                    ax.set_ylabel(labels[row])
            axes[0, 0].set_title("whole run")
            axes[0, 1].set_title(f"first {t_zoom:.2g} s")
        for ax in axes[-1]:
            ax.set_xlabel(TIME_LABEL)
        fig.suptitle(title)
        handles, names = axes[3, 0].get_legend_handles_labels()
        fig.legend(handles, names, loc="outside lower center", ncols=3)
    return fig


def figure_trajectory(
    series: Series,
    theta: Any,
    title: str,
    lyapunov: np.ndarray | None = None,
    t_final: float | None = None,
) -> Figure:
    """One trajectory: states and input on the left, estimates and V on the right.

    Parameters
    ----------
    series : Series
        The trajectory.
    theta : sequence of 3 floats
        True parameters, drawn dashed in the estimate panels.
    title : str
        Figure title.
    lyapunov : ndarray, shape (T,), optional
        The controller's Lyapunov function at the samples (logarithmic axis if it spans more
        than a decade).
    t_final : float, optional
        Right end of the time axis [s]; default: the last sample.
    """
    t_end = float(series.t[-1]) if t_final is None else t_final
    with plt.rc_context(RC):
        fig, axes = plt.subplots(4, 2, sharex=True, figsize=WIDE_SIZE, layout="constrained")
        left = [series.states[:, 0], series.states[:, 1], series.states[:, 2], series.u]
        for ax, y, label in zip(axes[:, 0], left, (*STATE_LABELS, "u [V]")):
            ax.plot(series.t, y, **series.style)
            ax.axhline(0.0, color="0.4", linewidth=0.8)
            ax.set_ylabel(label)
        for i in range(3):
            ax = axes[i, 1]
            ax.plot(series.t, series.estimates[:, i], label=series.label, **series.style)
            ax.axhline(theta[i], label="true value", **TRUE_STYLE)
            ax.set_ylabel(f"estimate of $\\theta_{i + 1}$ [{PARAMETER_UNITS[i]}]")
        ax = axes[3, 1]
        positive = None if lyapunov is None else lyapunov[np.isfinite(lyapunov) & (lyapunov > 0)]
        if positive is not None and positive.size:
            ax.plot(series.t, lyapunov, **series.style)
            # A logarithmic axis only helps when V falls by more than a decade.
            if positive.max() > 10.0 * positive.min():
                ax.set_yscale("log")
            ax.set_ylabel("Lyapunov function V [-]")
        else:
            ax.set_axis_off()
        if series.escape_time is not None:
            for ax in axes.flat:
                ax.axvline(
                    series.escape_time,
                    color="red",
                    linestyle=":",
                    linewidth=1.5,
                    # one legend entry: the legend is built from this panel
                    label=f"run stopped at t = {series.escape_time:.3f} s"
                    if ax is axes[0, 1]
                    else None,
                )
        for ax in axes[-1]:
            ax.set_xlabel(TIME_LABEL)
        axes[-1, 0].set_xlim(0.0, t_end)
        fig.suptitle(title)
        fig.legend(*axes[0, 1].get_legend_handles_labels(), loc="outside lower center", ncols=2)
    return fig
