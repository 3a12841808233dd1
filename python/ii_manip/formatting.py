"""Text helpers shared by the reports, the summaries and the command line: tables and numbers.

Nothing here knows about the simulator; every function takes plain values.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

__all__ = [
    "vector",
    "num",
    "seconds",
    "percent",
    "text_table",
    "aligned_table",
    "markdown_table",
    "law",
    "sweep_conditions",
    "map_conditions",
]


def vector(values: Iterable[float]) -> str:
    """``(1, 0.5, -2)``: the values in ``%g``, in parentheses."""
    return "(" + ", ".join(f"{v:g}" for v in values) + ")"


def num(value: float | None, digits: int = 3) -> str:
    """`value` to `digits` significant digits; "-" for None."""
    return "-" if value is None else f"{value:.{digits}g}"


def seconds(value: float | None) -> str:
    """A time with two decimals; "-" for None."""
    return "-" if value is None else f"{value:.2f}"


def percent(value: float | None, digits: int = 1) -> str:
    """A fraction as a percentage with `digits` decimals; "-" for None, NaN or infinity."""
    if value is None or not math.isfinite(value):
        return "-"
    return f"{100.0 * value:.{digits}f}"


def text_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A plain-text table, every column left-aligned (text)."""
    widths = [max(len(str(x)) for x in col) for col in zip(headers, *rows)]
    lines = ["  ".join(str(h).ljust(w) for h, w in zip(headers, widths)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    for row in rows:
        lines.append("  ".join(str(x).ljust(w) for x, w in zip(row, widths)).rstrip())
    return "\n".join(lines)


def aligned_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """The lines of a plain-text table of names and numbers: the first column left-aligned,
    the others right-aligned."""
    widths = [max(len(r[i]) for r in [headers, *rows]) for i in range(len(headers))]
    fmt = "  ".join(f"{{:{'<' if i == 0 else '>'}{w}}}" for i, w in enumerate(widths))
    out = [fmt.format(*headers), "  ".join("-" * w for w in widths)]
    out.extend(fmt.format(*r) for r in rows)
    return out


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured Markdown table; '|' inside cells is escaped."""

    def cell(x: Any) -> str:
        return str(x).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in headers) + " |"]
    lines.append("|" + "|".join("---" for _ in headers) + "|")
    for row in rows:
        lines.append("| " + " | ".join(cell(x) for x in row) + " |")
    return "\n".join(lines)


def law(spec: Any, unit: str = "") -> str:
    """A short description of a distribution's configuration dict (or of a number).

    Constants read "= value", distributions "uniform on [low, high]" or "normal, mean ..., std
    ...", with common values written once.
    """
    if not isinstance(spec, dict):
        return f"= {spec:g}{unit}"
    kind = spec["kind"]
    if kind == "fixed":
        values = spec["value"]
        return f"= {values[0]:g}{unit}" if len(values) == 1 else f"= {vector(values)}"
    a, b = (spec["low"], spec["high"]) if kind == "uniform" else (spec["mean"], spec["std"])
    if len(set(a)) == 1 and len(set(b)) == 1:
        a_text, b_text = f"{a[0]:g}", f"{b[0]:g}"
    else:
        a_text, b_text = vector(a), vector(b)
    if kind == "uniform":
        return f"uniform on [{a_text}, {b_text}]{unit}"
    return f"normal, mean {a_text}, std {b_text}{unit}"


def sweep_conditions(config: dict[str, Any]) -> str:
    """One line naming a sweep configuration's conditions ("" for a sweep without any)."""
    parts = []
    if "plant_factor" in config:
        parts.append(f"plant factors (D, M, B, Km, H, N) {law(config['plant_factor'])}")
    if "u_max" in config:
        parts.append(f"u_max {law(config['u_max'], ' V')}")
    if "disturbance" in config:
        parts.append(f"disturbance (d0, d1, omega) {law(config['disturbance'])}")
    return "; ".join(parts)


def map_conditions(plant_factor: Any, u_max: float | None, disturbance: Any) -> str:
    """One line naming a region map's constant conditions ("" for a map without any)."""
    parts = []
    if plant_factor is not None:
        parts.append(f"plant factors (D, M, B, Km, H, N) = {vector(plant_factor)}")
    if u_max is not None:
        parts.append(f"u_max = {u_max:g} V")
    if disturbance is not None:
        parts.append(f"disturbance (d0, d1, omega) = {vector(disturbance)}")
    return ", ".join(parts)
