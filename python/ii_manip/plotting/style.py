"""The one style of every figure: sizes, fonts, the controllers' colours and labels (from the
registry, :data:`ii_manip.controllers.REGISTRY`), and how a figure is saved.

Every matplotlib import of the package is under :mod:`ii_manip.plotting`; importing this
module selects the Agg backend (the figures are only ever written to files, and a headless
machine has no display for an interactive backend).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..controllers import REGISTRY  # noqa: E402

__all__ = [
    "DPI",
    "COLUMN_SIZE",
    "WIDE_SIZE",
    "RC",
    "TIME_LABEL",
    "STATE_LABELS",
    "PARAMETER_UNITS",
    "TRUE_STYLE",
    "Figure",
    "plt",
    "line_style",
    "label",
    "color",
    "save",
    "figures_to_files",
]

#: Resolution of every saved figure [dots per inch].
DPI = 100
#: Size of a one-column figure of stacked panels [in]; 800 x 900 pixels at DPI.
COLUMN_SIZE = (8.0, 9.0)
#: Size of the two-column figures (scenario B, ``simulate --plot``) [in].
WIDE_SIZE = (12.0, 10.0)

#: Fonts and grid of every figure (``plt.rc_context(RC)``).
RC: dict[Any, Any] = {
    "font.size": 11,
    "axes.titlesize": 12,
    "axes.labelsize": 11,
    "xtick.labelsize": 10,
    "ytick.labelsize": 10,
    "legend.fontsize": 10,
    "figure.titlesize": 13,
    "axes.grid": True,
    "grid.alpha": 0.3,
}

STATE_LABELS = (
    r"$x_1 = q$ [rad]",
    r"$x_2 = \dot q$ [rad/s]",
    r"$x_3 = \tau$ [N m]",
)
# theta1*x1^2 is an angular rate, theta2*x2^2 an angular acceleration, theta3*x3^2 is
# dimensionless: hence the units of the three parameters.
PARAMETER_UNITS = ("1/(rad s)", "1/rad", r"1/(N m)$^2$")
TIME_LABEL = "t [s]"

_DEFAULT_STYLE = {"linewidth": 1.9}
#: The dashed black line of a true value.
TRUE_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.3}


def line_style(key: str) -> dict[str, Any]:
    """Line properties of controller `key` (a plain line for a key that is none)."""
    entry = REGISTRY.get(key)
    return dict(entry.style if entry is not None else _DEFAULT_STYLE)


def color(key: str) -> Any:
    """The colour of controller `key` (None, matplotlib's next colour, for a key that is none)."""
    return line_style(key).get("color")


def label(key: str) -> str:
    """The name of controller `key` in legends and titles (the key itself if it is none)."""
    entry = REGISTRY.get(key)
    return entry.label if entry is not None else key


def save(fig: Figure, path: Path | str) -> Path:
    """Write `fig` as PNG at :data:`DPI` and close it.

    The PNG carries no software-version metadata, so regenerating a figure with the same
    results gives the same file.
    """
    path = Path(path)
    fig.savefig(path, dpi=DPI, format="png", metadata={"Software": None})
    plt.close(fig)
    return path


def figures_to_files(figures: Mapping[str, Figure], out_dir: Path) -> list[Path]:
    """Save each figure under `out_dir` with its mapping key as file name; return the paths."""
    return [save(fig, Path(out_dir) / name) for name, fig in figures.items()]
