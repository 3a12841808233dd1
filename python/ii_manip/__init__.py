"""ii_manip: simulate and stress-test adaptive controllers of a one-link manipulator with
DC-motor dynamics: Immersion-and-Invariance ("ii", and "ii_paper" as printed in Wang, Jiang,
Liu & Cao 2018), adaptive backstepping with tuning functions ("bs"), and an I&I law that also
adapts theta3 with the motor voltage as a state ("ii_ext").

The simulation core is written in Rust; :func:`batch_sim` integrates many trajectories in
parallel.
"""

from ._ii_core import __version__ as __version__
from ._validate import CONTROLLERS, METHODS
from .params import BSGains, IIExtGains, IIGains, PlantParams
from .pointwise import (
    closed_loop_rhs,
    control,
    estimate,
    initial_state,
    load_estimate,
    lyapunov,
)
from .simulate import METRICS, BatchResult, Trajectory, batch_sim, simulate
from .status import Status
from .sweep import Fixed, Normal, SweepResult, Uniform, replay, roa, sweep

__all__ = [
    "BSGains",
    "BatchResult",
    "CONTROLLERS",
    "Fixed",
    "IIExtGains",
    "IIGains",
    "METHODS",
    "METRICS",
    "Normal",
    "PlantParams",
    "Status",
    "SweepResult",
    "Trajectory",
    "Uniform",
    "batch_sim",
    "closed_loop_rhs",
    "control",
    "estimate",
    "initial_state",
    "load_estimate",
    "lyapunov",
    "replay",
    "roa",
    "simulate",
    "sweep",
]
