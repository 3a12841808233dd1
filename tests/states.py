"""Closed-loop states of every controller from the six values all of them share.

A controller's state is (x1, x2, x3, theta_hat1, theta_hat2, theta_hat3) followed by states of
its own ("ii_ext": x4 = u). Tests written for the six take the controller's own states as the
controller starts them (``ii_manip.initial_state``), so a test reads the same for every
controller.
"""

from __future__ import annotations

from typing import Any

import ii_manip as im
import numpy as np
from ii_manip.controllers import REGISTRY


def full_state(six: Any, controller: str, *, plant: Any = None, gains: Any = None) -> np.ndarray:
    """``six`` extended by ``controller``'s own states, as it would start them from there."""
    s = np.asarray(six, dtype=float)
    if REGISTRY[controller].state_dim == s.size:
        return s.copy()
    return im.initial_state(s[:3], s[3:6], controller=controller, plant=plant, gains=gains)


def state_dim(controller: str) -> int:
    return REGISTRY[controller].state_dim
