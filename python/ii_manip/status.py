"""Per-trajectory status codes."""

from __future__ import annotations

import enum


class Status(enum.IntEnum):
    """How a trajectory ended (the values of ``BatchResult.status``).

    Failures are data, not exceptions: one failing row never changes another row.
    See the "Failure modes" section of the documentation for what each code means and what the
    outputs hold after it.
    """

    OK = 0
    """Reached ``t_final``."""
    DIVERGED = 1
    """A state left ``[-diverge_above, diverge_above]``."""
    NONFINITE = 2
    """A state became NaN or infinite, or only such steps could be produced."""
    MAX_STEPS = 3
    """The step budget (``max_steps``) ran out before ``t_final``."""
    STEP_TOO_SMALL = 4
    """The adaptive step fell below the minimum step."""
    SINGULAR_INPUT = 5
    """The input gain ``1 + theta_hat3 * x3**2`` reached ``1e-8``: no finite control exists."""


def _check_against_core() -> None:
    """The members must be the core's statuses, by name and in code order."""
    from . import _ii_core

    names = tuple(s.name for s in Status)
    codes = tuple(int(s) for s in Status)
    if names != tuple(_ii_core.STATUS_NAMES) or codes != tuple(range(len(names))):
        raise ImportError(
            f"ii_manip.status: the compiled core's statuses are {_ii_core.STATUS_NAMES} (codes "
            f"0, 1, ...), Status has {dict(zip(names, codes))}; rebuild the extension "
            "(pip install -e .) or bring Status up to date"
        )


_check_against_core()
