"""An independent check of the robustness study's classification: rows of two of its cells
(a voltage limit, a load torque) integrated by the scipy reference (``reference_models``,
DOP853 with the saturation's switches as events), whose survived/regulated classification must
agree with the package's on at least 99 % of the rows.

The package's side is the study's own: the same sweep (seed, samples, step floor) and the
same rule (:func:`ii_manip.studies.robustness.regulated_mask`). The reference runs in two
worker processes: it is pure Python, about a second per row.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor

import ii_manip as im
import numpy as np
import pytest
import reference_models as rm
from ii_manip.studies import robustness

#: Rows per cell.
N_ROWS = 150
#: The reference's tolerances: tighter than the study's (rtol 1e-6), so that a disagreement is
#: the package's error, not the reference's.
REF_RTOL, REF_ATOL = 1e-8, 1e-11

#: (condition key, entry key, theta3 mode): cells where the controller survives some rows
#: and fails others, so that the classification has something to get wrong.
CELLS = [("u12", "ii", "unknown"), ("load", "ii", "unknown")]


def _reference_row(args: tuple) -> tuple[str, float]:
    controller, theta, x0, theta_hat0, options = args
    ref = rm.simulate(
        controller,
        theta,
        x0,
        theta_hat0,
        t_final=20.0,
        rtol=REF_RTOL,
        atol=REF_ATOL,
        **options,
    )
    return ref.status, float(ref.state_end[0])


@pytest.mark.parametrize(("cond_key", "entry_key", "mode"), CELLS)
def test_reference_agrees_with_the_study_s_classification(cond_key, entry_key, mode):
    cond = next(c for c in robustness.CONDITIONS if c.key == cond_key)
    entry = robustness.entry_of(entry_key)
    cell = robustness.run_cell(cond, mode, N_ROWS, entries=(entry,))
    out = cell.outputs[entry_key]
    survived = np.asarray(out["status"]) == int(im.Status.OK)
    regulated = robustness.regulated_mask(out, cell.x0)
    options = {}
    if "u_max" in cond.options:
        options["u_max"] = float(cond.options["u_max"])
    if "disturbance" in cond.options:
        options["disturbance"] = tuple(float(v) for v in cond.options["disturbance"])
    gains = None if entry.gains is None else entry.gains
    assert gains is None, "the reference runs the default gains here"
    jobs = [
        (entry.controller, cell.theta[i], cell.x0[i], cell.theta_hat0[i], options)
        for i in range(N_ROWS)
    ]
    with ProcessPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(_reference_row, jobs, chunksize=8))
    ref_survived = np.array([status == "ok" for status, _ in results])
    band = np.maximum(
        robustness.REGULATION_BAND[0] * np.abs(cell.x0[:, 0]), robustness.REGULATION_BAND[1]
    )
    x1_end = np.array([x1 for _, x1 in results])
    ref_regulated = ref_survived & (np.abs(x1_end) <= band)
    # both classes occur, so agreement is not the trivial one
    assert 0 < int(ref_survived.sum()) < N_ROWS, ref_survived.sum()
    agree_survived = float(np.mean(ref_survived == survived))
    agree_regulated = float(np.mean(ref_regulated == regulated))
    need = math.ceil(0.99 * N_ROWS) / N_ROWS
    assert agree_survived >= need, (agree_survived, np.flatnonzero(ref_survived != survived))
    assert agree_regulated >= need, (agree_regulated, np.flatnonzero(ref_regulated != regulated))
