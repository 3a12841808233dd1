"""The robustness study's figure: the shares that survive and that are regulated, with their
95 % Wilson intervals, per condition and controller, one panel per theta3 mode."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .style import RC, Figure, color, label, plt, save

__all__ = ["figure_success"]

Panel = tuple[str, Mapping[str, Sequence[Mapping[str, Any]]]]


def figure_success(
    panels: Sequence[Panel], conditions: Sequence[str], title: str, path: Path
) -> Path:
    """Write the figure to `path` and return it.

    Parameters
    ----------
    panels : sequence of (title, {controller: records})
        One panel per theta3 mode; each controller's records (``success_rate``, ``ci_low``,
        ``ci_high``, drawn filled; ``regulated_rate``, ``regulated_low``, ``regulated_high``
        where present, drawn hollow beside them) in the order of `conditions`.
    conditions : sequence of str
        The conditions' titles, the x axis.
    title : str
        Figure title.
    path : Path
        Where to write the PNG.
    """
    with plt.rc_context(RC):
        fig = Figure(figsize=(12.0, 8.0), layout="constrained")
        axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
        x = np.arange(len(conditions), dtype=float)
        n_ctrl = max((len(recs) for _, recs in panels), default=0)
        width = 0.8 / max(n_ctrl, 1)
        for ax, (panel_title, by_controller) in zip(axes, panels):
            for j, (c, recs) in enumerate(by_controller.items()):
                at = x + (j - (len(by_controller) - 1) / 2) * width
                shares: list[tuple[str, str, str, float, str, str | None]] = [
                    ("success_rate", "ci_low", "ci_high", 0.0, "o", label(c))
                ]
                if all("regulated_rate" in r for r in recs):
                    shares.append(
                        ("regulated_rate", "regulated_low", "regulated_high", 0.3, "s", None)
                    )
                for key, lo, hi, shift, marker, name in shares:
                    rate = np.array([100.0 * r[key] for r in recs])
                    low = np.array([100.0 * r[lo] for r in recs])
                    high = np.array([100.0 * r[hi] for r in recs])
                    ax.errorbar(
                        at + shift * width,
                        rate,
                        yerr=np.vstack([rate - low, high - rate]),
                        fmt=marker,
                        color=color(c) or f"C{j}",
                        markerfacecolor="white" if name is None else None,
                        markersize=6,
                        capsize=3,
                        elinewidth=1.4,
                        label=name,
                    )
            ax.set_ylim(-3.0, 103.0)
            ax.set_ylabel("survives (filled), regulated (hollow) [%]")
            ax.set_title(panel_title)
        axes[-1].set_xticks(x, list(conditions))
        axes[-1].set_xlabel("condition")
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncols=n_ctrl)
        fig.suptitle(title)
    return save(fig, path)
