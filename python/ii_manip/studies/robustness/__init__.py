"""Robustness of the paper's stability claim: success rates under stress conditions.

The paper compares its I&I controller with adaptive backstepping on an ideal plant: the exact
model, an unbounded input, no load. This study asks whether "I&I improves the system's
stability" survives the conditions a real drive adds (see ``docs/conditions.md``):

- ``ideal``: the model as the controllers assume it;
- ``u12``, ``u5``: the motor voltage clipped to +-12 V or +-5 V;
- ``mismatch``: each of the six physical parameters (D, M, B, Km, H, N) of the true plant
  drawn per sample from U[0.9, 1.1] times its nominal value, which the controllers keep using;
- ``load``: a load torque tau_d(t) = d0 + d1 sin(omega t) on the joint (:data:`LOAD`);
- ``all``: the three at once, with the 12 V limit.

Every condition is a :func:`ii_manip.sweep` over the default box (theta ~ U[0, 0.3]^3,
x0 = (U[-1, 1], 0, 0)) under every controller of :data:`ENTRIES` (the laws of the registry
and the remedies, each beside the law it repairs), once with theta3 known to the controllers
(theta_hat(0) = (0, 0, theta3)) and once unknown (theta_hat(0) = 0). All cells use the same
seed, so every condition and controller sees the same draws of theta and x0: the comparisons
are paired. A run survives when it reaches t_final with status OK (the sweep's success); it is
regulated when it also ends with |x1(t_final)| within :data:`REGULATION_BAND` (what a user
means by "it works": a run that ends 0.3 rad off zero survives but is not regulated). Beside
both the study reports the settled share (x1 ends in its band for good) and the median
|x1(t_final)|.

Most of the time goes to the runs that fail slowly (a stiff escape that uses up the step
budget of 100 000 steps) and to the "ii_paper" runs that succeed only after tens of thousands
of steps. "ii_ext" runs with a floor on the step (:data:`STEP_FLOOR`), which ends its wind-up
escapes at once.

The verdict on the paper's claim compares 95 % Wilson intervals of the success rates
(:func:`~ii_manip.studies.verdicts.compare`) and combines the comparisons of a condition
(:func:`~ii_manip.studies.verdicts.comparisons`).

The parts: :mod:`.conditions` (what the cells are), :mod:`.cells` (running them),
:mod:`.verdict` (the claim under each condition) and :mod:`.report` (report section, summary,
figure).
"""

from ..verdicts import compare, comparisons
from .cells import CellResult, cell_records, record_of, regulated_mask, run_cell, run_study
from .conditions import (
    CONDITIONS,
    DEFAULT_N,
    ENTRIES,
    FIGURE_FILE,
    LOAD,
    MODES,
    REGULATION_BAND,
    SEED,
    STEP_FLOOR,
    Condition,
    Entry,
    entry_of,
)
from .report import (
    detail_rows,
    make_figure,
    regulated_rows,
    report_lines,
    success_rows,
    summary_text,
)
from .verdict import evaluate

__all__ = [
    "CONDITIONS",
    "CellResult",
    "Condition",
    "DEFAULT_N",
    "ENTRIES",
    "Entry",
    "FIGURE_FILE",
    "LOAD",
    "MODES",
    "REGULATION_BAND",
    "SEED",
    "STEP_FLOOR",
    "cell_records",
    "compare",
    "comparisons",
    "detail_rows",
    "entry_of",
    "evaluate",
    "make_figure",
    "record_of",
    "regulated_mask",
    "regulated_rows",
    "report_lines",
    "run_cell",
    "run_study",
    "success_rows",
    "summary_text",
]
