"""The content of ``metrics.json``'s paper part: settings, scenarios, run records, claims, and
the linearised target system the I&I design leaves the arm as."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

from ..._ii_core import __version__
from ..._validate import CONTROLLERS
from ...params import PlantParams
from ...scenarios import SCENARIOS, Scenario
from ...solver import SolverSettings
from .claims import evaluate_claims
from .runs import SAMPLE_DT, SOLVER, default_gains, finite_or_none, run_record

__all__ = ["target_pendulum", "build_metrics"]


def target_pendulum(plant: PlantParams) -> dict[str, float]:
    """Linearisation at the origin of the I&I target system (3.1), xi1'' = -N0 sin(xi1) - B0 xi1'.

    On the manifold the I&I closed loop *is* this system (the design shapes only the torque),
    so its damping predicts the angle response: natural frequency sqrt(N0), damping ratio
    B0 / (2 sqrt(N0)), and, for the linear second-order system, the period of the damped
    oscillation, the overshoot exp(-pi zeta / sqrt(1 - zeta^2)) and the 2 % settling time
    -ln(0.02 sqrt(1 - zeta^2)) / (zeta omega_n).
    """
    omega_n = math.sqrt(plant.N0)
    zeta = plant.B0 / (2.0 * omega_n)
    root = math.sqrt(1.0 - zeta**2) if zeta < 1.0 else float("nan")
    return {
        "natural_frequency": omega_n,
        "damping_ratio": zeta,
        "damped_period": 2.0 * math.pi / (omega_n * root),
        "overshoot": math.exp(-math.pi * zeta / root),
        "settling_time_2pct": -math.log(0.02 * root) / (zeta * omega_n),
    }


def build_metrics(
    results: Mapping[str, Mapping[str, Any]],
    scenarios: Sequence[Scenario] = SCENARIOS,
    solver: SolverSettings = SOLVER,
) -> dict[str, Any]:
    """The content of ``metrics.json`` from {scenario key: {controller: Trajectory}}."""
    plant = PlantParams()
    records = {
        s.key: {c: run_record(traj, c) for c, traj in results[s.key].items()} for s in scenarios
    }
    claims = evaluate_claims(records)
    return {
        "ii_manip_version": __version__,
        "settings": {
            **solver.options(),
            "sample_dt": SAMPLE_DT,
            "plant": dataclasses.asdict(plant),
            "gains": {
                c: dataclasses.asdict(default_gains(c))
                for c in CONTROLLERS
                if any(c in runs for runs in results.values())
            },
            "settling_band": "max(0.02*|x1(0)|, 1e-3) rad",
        },
        "scenarios": {
            s.key: {
                "title": s.title,
                "description": s.description,
                "theta": list(s.theta),
                "x0": list(s.x0),
                "theta_hat0": list(s.theta_hat0),
                "t_final": s.t_final,
                "runs": records[s.key],
            }
            for s in scenarios
        },
        "claims": [dataclasses.asdict(c) for c in claims],
        "ii_target_pendulum": {k: finite_or_none(v) for k, v in target_pendulum(plant).items()},
    }
