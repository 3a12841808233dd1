"""The paper's simulation study: the reference scenarios under every controller (:mod:`.runs`),
the claims of its section 4 judged from them (:mod:`.claims`), ``metrics.json``'s content
(:mod:`.metrics`), the report's sections (:mod:`.report`) and the figures (:mod:`.figures`)."""

from .claims import II_CONTROLLERS, THETA3_UNKNOWN, Claim, evaluate_claims
from .figures import FIGURE_FILES, make_figures, settling_band
from .metrics import build_metrics, target_pendulum
from .report import METRIC_HEADERS, metric_row, metrics_text_table
from .runs import (
    CONTROLLER_LABELS,
    COUNT_FIELDS,
    METRIC_FIELDS,
    RECORD_FIELDS,
    SAMPLE_DT,
    SOLVER,
    default_gains,
    parameter_estimates,
    run_all,
    run_record,
    run_scenario,
    series_of,
    simulation_options,
)

__all__ = [
    "CONTROLLER_LABELS",
    "COUNT_FIELDS",
    "Claim",
    "FIGURE_FILES",
    "II_CONTROLLERS",
    "METRIC_FIELDS",
    "METRIC_HEADERS",
    "RECORD_FIELDS",
    "SAMPLE_DT",
    "SOLVER",
    "THETA3_UNKNOWN",
    "build_metrics",
    "default_gains",
    "evaluate_claims",
    "make_figures",
    "metric_row",
    "metrics_text_table",
    "parameter_estimates",
    "run_all",
    "run_record",
    "run_scenario",
    "series_of",
    "settling_band",
    "simulation_options",
    "target_pendulum",
]
