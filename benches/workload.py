"""The benchmark workload, its constants, and the result type every peer returns.

The workload is fixed so that figures from different machines and runs compare: N trajectories
of the "ii" closed loop with the paper's plant constants, drawn as one row of five uniforms per
trajectory from ``numpy.random.default_rng(12345)``:

- theta = 0.5 * (u1, u2, u3)                (theta ~ U[0, 0.5]^3)
- x0 = (u4 - 0.5, u5 - 0.5, 0)             (x1, x2 ~ U[-0.5, 0.5], x3 = 0)
- theta_hat0 = (0, 0, theta3)              (theta3 known, the other two estimated)

integrated on t in [0, 20] with divergence declared when any state exceeds 1e4 in magnitude.
The same rows also run the adaptive-backstepping ("bs") loop with ii_manip's default gains.
This module holds data only; every peer writes the closed-loop right-hand side in its own code.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

SEED = 12345
T_FINAL = 20.0
DIVERGE_ABOVE = 1e4
RK4_DT = 1e-3
RTOL = 1e-6
ATOL = 1e-9
MAX_STEPS = 100_000  # attempted steps for the adaptive methods, as in ii_manip's default

# Plant constants of the model specification, section 1, for the paper's physical values
# D = 1, M = 0.05, B = 1, Km = 10, H = 0.5, N = 10.
_D, _M, _B, _KM, _H, _N = 1.0, 0.05, 1.0, 10.0, 0.5, 10.0
D0 = 1.0 / _D
B0 = _B / _D
N0 = _N / _D
M0 = 1.0 / _M
KM0 = _KM / _M
H0 = _H / _M

# I&I design gains (paper: k1 = k2 = delta = 1).
DELTA = 1.0
K1 = 1.0
K2 = 1.0

# Backstepping design gains, ii_manip's BSGains defaults: c = (c1, c2, c3), Gamma = diag(gamma),
# and the projection bound that keeps th3_hat >= theta3_min.
BS_C = (1.0, 1.0, 1.0)
BS_GAMMA = (1.0, 1.0, 1.0)
BS_THETA3_MIN = 0.0

# Below this the input gain 1 + th3_hat * x3^2 counts as singular (as in ii_manip).
SINGULAR_EPS = 1e-8


class Status(enum.IntEnum):
    """Outcome codes, numerically equal to ``ii_manip.Status`` so results compare directly."""

    OK = 0
    DIVERGED = 1
    NONFINITE = 2
    MAX_STEPS = 3
    STEP_TOO_SMALL = 4
    SINGULAR_INPUT = 5


@dataclass(frozen=True)
class Workload:
    """Initial conditions and parameters of N trajectories, each a (N, 3) float64 array."""

    theta: np.ndarray
    x0: np.ndarray
    theta_hat0: np.ndarray

    def __len__(self) -> int:
        return self.theta.shape[0]

    @property
    def y0(self) -> np.ndarray:
        """Closed-loop initial states (N, 6) = (x1, x2, x3, th1_hat, th2_hat, th3_hat)."""
        return np.concatenate([self.x0, self.theta_hat0], axis=1)

    def subset(self, rows: np.ndarray) -> Workload:
        """The trajectories at ``rows``, in that order."""
        return Workload(
            np.ascontiguousarray(self.theta[rows]),
            np.ascontiguousarray(self.x0[rows]),
            np.ascontiguousarray(self.theta_hat0[rows]),
        )


@dataclass(frozen=True)
class PeerResult:
    """What every method returns for N trajectories (summary only, no trajectory storage).

    Attributes
    ----------
    status : (N,) int8 array of ``Status`` codes.
    t_reached : (N,) float64, the time at which integration stopped.
    state_final : (N, 6) float64, the state at ``t_reached``.
    n_steps : (N,) int64, accepted steps.
    n_rhs : (N,) int64, right-hand-side evaluations (estimated where a library hides them; the
        peer's docstring says how).
    """

    status: np.ndarray
    t_reached: np.ndarray
    state_final: np.ndarray
    n_steps: np.ndarray
    n_rhs: np.ndarray

    def __len__(self) -> int:
        return self.status.shape[0]


def make_workload(n: int, seed: int = SEED) -> Workload:
    """Draw the first ``n`` trajectories of the benchmark workload.

    Parameters
    ----------
    n : int
        Number of trajectories.
    seed : int
        Seed of ``numpy.random.default_rng``; the benchmark uses 12345.

    Returns
    -------
    Workload
        Row i depends only on the first i + 1 rows of uniforms, so a smaller n gives a prefix
        of a larger one.
    """
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    u = np.random.default_rng(seed).random((n, 5))
    theta = 0.5 * u[:, :3]
    x0 = np.column_stack([u[:, 3] - 0.5, u[:, 4] - 0.5, np.zeros(n)])
    theta_hat0 = np.column_stack([np.zeros(n), np.zeros(n), theta[:, 2]])
    return Workload(np.ascontiguousarray(theta), x0, theta_hat0)


def rk4_step_count(t_final: float = T_FINAL, dt: float = RK4_DT) -> int:
    """Number of fixed RK4 steps on [0, t_final]; the last one is shortened to land on t_final.

    A relative slack of 1e-9 keeps 20 / 1e-3 (which is not exact in binary) at 20000 steps
    instead of adding a step of length ~1e-15.
    """
    return max(1, int(np.ceil(t_final / dt - 1e-9)))
