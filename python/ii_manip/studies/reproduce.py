"""``ii-manip reproduce``: run the paper's study and the robustness study, and write what they
find.

:func:`reproduce` runs the reference scenarios A and B (see :mod:`ii_manip.scenarios`) under
every controller of ``ii_manip.CONTROLLERS`` at tight tolerance and writes into its directory:

- ``fig2_states.png``: x1, x2, x3 of scenario A (the paper's Figure 2);
- ``fig3_estimates.png``: the parameter estimates of scenario A (the paper's Figure 3);
- ``figB_unknown_theta3.png``: scenario B, with the escape times marked;
- ``metrics.json``: settings, scenarios and, for each scenario and controller, the status, the
  escape time, the seven metrics, the step counts and the final state; then the claims;
- ``report.md``: the same as tables, and for every claim of the paper's section 4 what the paper
  says beside what the simulation shows, with a verdict computed from the numbers;
- ``robustness.png`` and the ``robustness`` entry of ``metrics.json``: the stability claim
  under a voltage limit, model mismatch and a load torque (:mod:`ii_manip.studies.robustness`).

Everything in the report is computed from the simulation results; nothing is hard-coded.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..formatting import text_table
from ..scenarios import SCENARIOS
from ..solver import SolverSettings
from .paper.figures import FIGURE_FILES, make_figures
from .paper.metrics import build_metrics
from .paper.report import (
    claims_lines,
    ii_ext_lines,
    pendulum_lines,
    scenario_lines,
    settings_lines,
    summary_rows,
)
from .paper.runs import SOLVER, run_all
from .robustness.cells import run_study
from .robustness.conditions import DEFAULT_N
from .robustness.report import make_figure, report_lines, summary_text

__all__ = ["METRICS_FILE", "REPORT_FILE", "FIGURE_FILES", "reproduce", "render_report", "summary"]

METRICS_FILE = "metrics.json"
REPORT_FILE = "report.md"


def reproduce(
    out_dir: Path | str,
    solver: SolverSettings = SOLVER,
    robustness_n: int = DEFAULT_N,
    progress: bool = False,
) -> tuple[dict[str, Any], list[Path]]:
    """Run everything and write figures, ``metrics.json`` and ``report.md`` into `out_dir`.

    `robustness_n` is the number of samples per cell of the robustness study (0: no study);
    `progress` prints a line per finished cell of it on stderr.

    Returns
    -------
    metrics : dict
        The content of ``metrics.json``.
    paths : list of Path
        The files written.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results = run_all(SCENARIOS, solver)
    metrics = build_metrics(results, SCENARIOS, solver)
    paths = make_figures(results, out_dir, SCENARIOS)
    if robustness_n:
        metrics["robustness"] = run_study(robustness_n, progress=progress)
        paths.append(make_figure(metrics["robustness"], out_dir))
    metrics_path = out_dir / METRICS_FILE
    # allow_nan=False: every NaN must already be None, so the file is strict JSON.
    metrics_path.write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    report_path = out_dir / REPORT_FILE
    report_path.write_text(render_report(metrics))
    return metrics, [*paths, metrics_path, report_path]


def render_report(metrics: Mapping[str, Any]) -> str:
    """``report.md`` from the content of ``metrics.json``."""
    out: list[str] = [
        "# Reproduction of the paper's simulation study",
        "",
        "Wang, Jiang, Liu, Cao, *Adaptive stable control of manipulator system based on "
        "immersion and invariance*, Mathematical Modelling and Analysis 23(3), 2018, section 4, "
        f"re-run by `ii-manip reproduce` (ii_manip {metrics['ii_manip_version']}).",
        "",
        "Controllers: `ii_paper` is the I&I law exactly as printed in the paper, `ii` the "
        "re-derived I&I law (the printed one drops a term), `bs` adaptive backstepping with "
        "tuning functions, which the paper compares against but does not write down; "
        "`ii_ext`, beyond the paper, an I&I law that also adapts theta3 (see its section "
        "below). The differences between the paper and this simulator are listed in "
        "`docs/errata.md`.",
        "",
        "## Settings",
        "",
        *settings_lines(metrics),
        "",
    ]
    out += [
        *scenario_lines(metrics),
        *claims_lines(metrics),
        *pendulum_lines(metrics),
        *ii_ext_lines(metrics),
        *report_lines(metrics.get("robustness")),
        "## Figures",
        "",
        f"![Scenario A: states]({FIGURE_FILES['states']})",
        "",
        f"![Scenario A: parameter estimates]({FIGURE_FILES['estimates']})",
        "",
        f"![Scenario B: unknown theta3]({FIGURE_FILES['escape']})",
        "",
    ]
    return "\n".join(out)


def summary(metrics: Mapping[str, Any]) -> str:
    """The short terminal summary: status and key metrics per run, then the verdicts."""
    headers = (
        "scenario",
        "controller",
        "status",
        "escape [s]",
        "settling [s]",
        "overshoot [%]",
        "final est. error",
    )
    claims = [(c["verdict"], c["paper"]) for c in metrics["claims"]]
    text = (
        text_table(headers, summary_rows(metrics))
        + "\n\nThe paper's claims:\n"
        + text_table(("verdict", "claim"), claims)
    )
    study = summary_text(metrics.get("robustness"))
    return text + ("\n\n" + study if study else "")
