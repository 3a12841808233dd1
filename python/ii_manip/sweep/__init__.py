"""Monte Carlo sweeps and region-of-attraction maps on top of :func:`ii_manip.batch_sim`.

- :func:`sweep` runs ``n`` samples of (θ, x(0), θ̂(0)) under each controller, in chunks on any
  ``concurrent.futures.Executor``, with a progress bar, atomic Parquet output and resume;
  optionally under sampled stress conditions: factors on the plant's parameters
  (``plant_factor``), an input bound (``u_max``) and a load torque (``disturbance``);
- :func:`replay` re-runs one sample with a trajectory grid;
- :func:`roa` maps status and settling time over a grid of initial states (with the same
  conditions as constants).

Sample ``i`` depends only on ``(seed, i)``, so results do not depend on chunking, executor or
thread count.
"""

from .distributions import Distribution, Fixed, Normal, Uniform
from .result import SweepResult
from .roa import RoaResult, plot_roa, roa
from .runner import replay, sweep
from .store import SweepConfigError
from .summary import format_summary, wilson_interval

__all__ = [
    "sweep",
    "replay",
    "roa",
    "plot_roa",
    "SweepResult",
    "RoaResult",
    "SweepConfigError",
    "Distribution",
    "Uniform",
    "Normal",
    "Fixed",
    "wilson_interval",
    "format_summary",
]
