"""The integrator's settings as one object, with their defaults written once.

:func:`ii_manip.batch_sim` takes its defaults from :data:`DEFAULT`, sweeps and region maps
forward the same keys, the reproduction of the paper tightens them (:data:`TIGHT`) and the
command line offers them as flags.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

__all__ = ["SolverSettings", "DEFAULT", "TIGHT", "DEFAULT_T_FINAL"]

#: End time of a run when none is given [s].
DEFAULT_T_FINAL = 20.0


@dataclass(frozen=True)
class SolverSettings:
    """How a trajectory is integrated and when it is stopped.

    Attributes
    ----------
    method : str
        One of :data:`ii_manip.METHODS`: "dopri5" (adaptive Dormand-Prince 5(4), with
        `rtol`, `atol`, `min_step`), "rk4" (classic Runge-Kutta with the fixed step `dt`),
        "rodas5p" (the stiff Rosenbrock method Rodas5P) or "auto" (Dormand-Prince switching a
        row to Rodas5P where it turns stiff); see :func:`ii_manip.batch_sim`.
    rtol, atol : float
        Tolerances of "dopri5", "rodas5p" and "auto".
    dt : float
        Step of "rk4" [s].
    max_steps : int or None
        Attempted-step budget per trajectory; None: ``batch_sim``'s default per method.
    min_step : float
        Smallest step "dopri5", "rodas5p" or "auto" may take [s].
    diverge_above : float
        A state beyond this magnitude ends the run as DIVERGED.
    """

    method: str = "dopri5"
    rtol: float = 1e-6
    atol: float = 1e-9
    dt: float = 1e-3
    max_steps: int | None = None
    min_step: float = 0.0
    diverge_above: float = 1e4

    def options(self) -> dict[str, Any]:
        """The settings as keyword arguments of :func:`ii_manip.batch_sim`."""
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> SolverSettings:
        """A copy with some settings changed."""
        return dataclasses.replace(self, **changes)


#: ``batch_sim``'s defaults.
DEFAULT = SolverSettings()
#: The settings of the reproduced paper runs: tolerances far tighter than the figures need, so
#: that the metrics are properties of the closed loop and not of the integrator.
TIGHT = SolverSettings(rtol=1e-10, atol=1e-12, max_steps=1_000_000)
