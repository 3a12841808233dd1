"""The paper study's figures: scenario A's states and estimates (the paper's Figures 2 and 3)
and scenario B's escape."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ...scenarios import Scenario
from .runs import series_of

__all__ = ["FIGURE_FILES", "settling_band", "make_figures"]

FIGURE_FILES = {
    "states": "fig2_states.png",
    "estimates": "fig3_estimates.png",
    "escape": "figB_unknown_theta3.png",
}


def settling_band(scenario: Scenario) -> float:
    """Half-width of the settling band of x1 [rad] (model specification, section 6)."""
    return max(0.02 * abs(scenario.x0[0]), 1e-3)


def make_figures(
    results: Mapping[str, Mapping[str, Any]], out_dir: Path, scenarios: Sequence[Scenario]
) -> list[Path]:
    """Write the three figures; return their paths."""
    from ...plotting import trajectories
    from ...plotting.style import figures_to_files

    def nice(text: str) -> str:
        return text.replace("theta3", r"$\theta_3$")

    by_key = {s.key: s for s in scenarios}
    a, b = by_key["A"], by_key["B"]
    series_a = [series_of(t, c) for c, t in results["A"].items()]
    series_b = [series_of(t, c) for c, t in results["B"].items()]
    figures = {
        FIGURE_FILES["states"]: trajectories.figure_states(
            series_a,
            f"Scenario A ({nice(a.title)}): state response (cf. the paper's Figure 2)",
            band=settling_band(a),
            t_final=a.t_final,
        ),
        FIGURE_FILES["estimates"]: trajectories.figure_estimates(
            series_a,
            a.theta,
            f"Scenario A ({nice(a.title)}): parameter estimates (cf. the paper's Figure 3)\n"
            r"I&I: $\hat\theta + \beta(x)$, backstepping: $\hat\theta$",
            t_final=a.t_final,
        ),
        FIGURE_FILES["escape"]: trajectories.figure_escape(
            series_b,
            b.theta,
            f"Scenario B ({nice(b.title)}): "
            + r"$\hat\theta(0) = $"
            + f"({', '.join(f'{v:g}' for v in b.theta_hat0)}), "
            + r"$\theta = $"
            + f"({', '.join(f'{v:g}' for v in b.theta)})",
            t_final=b.t_final,
        ),
    }
    return figures_to_files(figures, out_dir)
