"""A sweep's rows recomputed by ``batch_sim``, for the tests that compare a sweep's columns with
what a user would get calling the core on the same rows."""

from __future__ import annotations

import ii_manip as im
import numpy as np
from ii_manip.sweep import SweepResult
from ii_manip.sweep.config import batch_kwargs, decode_conditions, decode_inputs
from ii_manip.sweep.sampling import sample_all


def direct(result: SweepResult, controller: str) -> im.BatchResult:
    """``batch_sim`` on the sweep's rows, as a user would call it."""
    config = result.config
    idx = np.arange(config["n"], dtype=np.int64)
    theta, x0, th_hat, conditions = sample_all(
        config["seed"], idx, *decode_inputs(config), decode_conditions(config)
    )
    return im.batch_sim(
        theta, x0, th_hat, **batch_kwargs(config, controller, conditions=conditions)
    )
