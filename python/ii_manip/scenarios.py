"""The reference scenarios of the model specification (section 5), as data.

The paper gives no true parameter vector, initial state or initial estimate for its Figures 2
and 3; these two scenarios are the project's choice and are used by ``ii-manip reproduce``,
``ii-manip demo`` and the tests. The plant constants and design gains are the paper's (section 4:
D = 1, M = 0.05, B = 1, Km = 10, H = 0.5, N = 10, delta = 1, k1 = k2 = 1), which are the
defaults of :class:`ii_manip.PlantParams` and :class:`ii_manip.IIGains`.
"""

from __future__ import annotations

from dataclasses import dataclass

Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class Scenario:
    """One initial-value problem of the closed loop.

    Attributes
    ----------
    key : str
        Short identifier ("A", "B") used in file names, JSON keys and on the command line.
    title : str
        A few words for figure titles and tables.
    description : str
        One sentence saying what the scenario tests.
    theta : tuple of 3 floats
        True plant parameters (theta1, theta2, theta3).
    x0 : tuple of 3 floats
        Initial plant state (q [rad], q' [rad/s], tau [N m]).
    theta_hat0 : tuple of 3 floats
        Initial parameter estimates (theta1_hat, theta2_hat, theta3_hat).
    t_final : float
        End of the simulated interval [s].
    """

    key: str
    title: str
    description: str
    theta: Vector3
    x0: Vector3
    theta_hat0: Vector3
    t_final: float


SCENARIO_A = Scenario(
    key="A",
    title="theta3 known",
    description=(
        "theta = (0.1, 0.2, 0.3), x0 = (0.5, 0, 0), theta_hat(0) = (0, 0, 0.3): the input-gain "
        "parameter theta3, which I&I never adapts, starts at its true value."
    ),
    theta=(0.1, 0.2, 0.3),
    x0=(0.5, 0.0, 0.0),
    theta_hat0=(0.0, 0.0, 0.3),
    t_final=20.0,
)

SCENARIO_B = Scenario(
    key="B",
    title="theta3 unknown",
    description=(
        "The same as A with theta_hat(0) = (0, 0, 0): theta3 is unknown, so the I&I law cancels "
        "the motor terms with the wrong input gain."
    ),
    theta=(0.1, 0.2, 0.3),
    x0=(0.5, 0.0, 0.0),
    theta_hat0=(0.0, 0.0, 0.0),
    t_final=20.0,
)

#: All reference scenarios, in the order reports list them.
SCENARIOS: tuple[Scenario, ...] = (SCENARIO_A, SCENARIO_B)


def get_scenario(key: str) -> Scenario:
    """Return the scenario whose key is `key` (case-insensitive).

    Raises
    ------
    KeyError
        If no scenario has that key; the message lists the known keys.
    """
    for scenario in SCENARIOS:
        if scenario.key.lower() == key.lower():
            return scenario
    known = ", ".join(s.key for s in SCENARIOS)
    raise KeyError(f"unknown scenario {key!r} (known: {known})")
