"""The robustness study's conditions and theta3 modes, its controllers (laws with their gains,
the remedies beside the laws they repair), its sample count and seed, the settling band of
"regulated", and the floor on the step of the controllers that need one."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ...params import BSGains, IIExtGains, IIGains
from ...sweep import Uniform

__all__ = [
    "CONDITIONS",
    "Condition",
    "DEFAULT_N",
    "ENTRIES",
    "Entry",
    "FIGURE_FILE",
    "II_LAWS",
    "LOAD",
    "MODES",
    "REFERENCE",
    "REGULATION_BAND",
    "SEED",
    "STEP_FLOOR",
    "entry_of",
    "mode_of",
]

#: Samples per cell (condition, theta3 mode) in ``ii-manip reproduce``: chosen to keep the
#: command within about three minutes on two cores with the eight controllers (the whole
#: command at 500 per cell, wheel build (fat LTO), 2-core VM otherwise idle: 2 min 33 s wall,
#: 224 s of CPU; at 1,000 per cell the study alone took 397 s of CPU; the remedies cost: "ii_ext"
#: riding a voltage limit takes up to 85 000 steps in rows that succeed, and the
#: load-estimating controllers run on the scalar path). The 95 % Wilson interval is then
#: +-4.4 percentage points at a rate of 50 %, +-0.9 at 99 %, [99.24, 100] at 100 %;
#: ``--robustness-n 10000`` runs the full study (intervals under a third as wide).
DEFAULT_N = 500
#: Seed of every cell: the same draws of theta and x0 under every condition.
SEED = 0
#: The figure written next to the report.
FIGURE_FILE = "robustness.png"

#: The voltage limits [V]: a common 12 V supply, and a weak 5 V one.
U_MAX_HIGH, U_MAX_LOW = 12.0, 5.0
#: Relative tolerance of the six physical parameters in the mismatch condition.
TOLERANCE = 0.10
#: Load torque (d0 [N m], d1 [N m], omega [rad/s]); docs/conditions.md gives the reasons:
#: d0 is a tenth of the gravity torque N = 10 N m (a static tilt of arcsin(0.1) = 0.1 rad for
#: an arm that does not push back), d1 half of it, and omega = 2 rad/s lies below the natural
#: frequency sqrt(N0) = 3.16 rad/s of the damped pendulum the I&I laws leave the arm as.
LOAD = (1.0, 0.5, 2.0)

#: The I&I laws whose claim is judged (the paper's printed law first) and the reference.
II_LAWS = ("ii_paper", "ii")
REFERENCE = "bs"

#: A run is regulated when it survives (status OK) and |x1(t_final)| is at most
#: max(fraction * |x1(0)|, floor): the sweep's settling band (2 %), with a floor of 1e-3 rad
#: for starts near zero.
REGULATION_BAND = (0.02, 1e-3)


@dataclass(frozen=True)
class Entry:
    """One controller of the study: a law of the registry with its gains.

    Attributes
    ----------
    key : str
        Identifier in ``metrics.json``, the tables and the figure.
    controller : str
        The law (a name of ``ii_manip.CONTROLLERS``).
    gains : object or None
        Its gains (None: the defaults).
    description : str
        What it is, for the report.
    """

    key: str
    controller: str
    gains: Any = None
    description: str = ""


#: The study's controllers, each remedy beside the law it repairs: the laws with their
#: default gains; "ii_ext" without its anti-windup (the law that winds up, to show what the
#: anti-windup fixes); and "ii", "bs", "ii_ext" estimating a constant load torque. The load
#: gains: k_load = 1 for the I&I laws; gamma_load = 5 for backstepping, whose estimate at
#: gamma_load = 1 was still 0.22 N m off in the slowest of 30 rows of the default box after
#: 20 s under a constant 1 N m (every row within 6e-5 N m at 5).
ENTRIES: tuple[Entry, ...] = (
    Entry("ii_paper", "ii_paper", description="the I&I law as printed in the paper"),
    Entry("ii", "ii", description="the re-derived I&I law"),
    Entry(
        "ii_load",
        "ii",
        IIGains(k_load=1.0),
        "the re-derived I&I law estimating a constant load torque",
    ),
    Entry("bs", "bs", description="adaptive backstepping with tuning functions"),
    Entry(
        "bs_load",
        "bs",
        BSGains(gamma_load=5.0),
        "adaptive backstepping estimating a constant load torque",
    ),
    Entry(
        "ii_ext_windup",
        "ii_ext",
        IIExtGains(anti_windup=False),
        "I&I adapting theta3, unaware of the voltage limit (its input state winds up)",
    ),
    Entry(
        "ii_ext",
        "ii_ext",
        description="I&I adapting theta3, with anti-windup (its input state kept within the limit)",
    ),
    Entry(
        "ii_ext_load",
        "ii_ext",
        IIExtGains(k_load=1.0),
        "I&I adapting theta3, with anti-windup, estimating a constant load torque",
    ),
)


def entry_of(key: str, entries: tuple[Entry, ...] = ENTRIES) -> Entry:
    """The entry of `entries` whose key is `key` (ValueError naming the known keys)."""
    for e in entries:
        if e.key == key:
            return e
    raise ValueError(f"controllers: unknown {key!r} (expected one of {[e.key for e in entries]})")


@dataclass(frozen=True)
class Condition:
    """One stress condition of the study.

    Attributes
    ----------
    key : str
        Identifier in ``metrics.json`` and the figure.
    title : str
        Short name in tables.
    description : str
        What the condition models.
    options : Mapping
        Keyword arguments it adds to :func:`ii_manip.sweep` (``u_max``, ``plant_factor``,
        ``disturbance``).
    """

    key: str
    title: str
    description: str
    options: Mapping[str, Any] = field(default_factory=dict)


_MISMATCH = Uniform((1.0 - TOLERANCE,) * 6, (1.0 + TOLERANCE,) * 6)

CONDITIONS: tuple[Condition, ...] = (
    Condition("ideal", "ideal plant", "the plant is the controllers' model, input unbounded"),
    Condition(
        "u12",
        f"|u| <= {U_MAX_HIGH:g} V",
        f"the plant receives the control clipped to +-{U_MAX_HIGH:g} V",
        {"u_max": U_MAX_HIGH},
    ),
    Condition(
        "u5",
        f"|u| <= {U_MAX_LOW:g} V",
        f"the plant receives the control clipped to +-{U_MAX_LOW:g} V",
        {"u_max": U_MAX_LOW},
    ),
    Condition(
        "mismatch",
        f"+-{100 * TOLERANCE:g} % plant",
        f"D, M, B, Km, H, N of the true plant each U[{1 - TOLERANCE:g}, {1 + TOLERANCE:g}] "
        "times nominal, per sample; the controllers use the nominal values",
        {"plant_factor": _MISMATCH},
    ),
    Condition(
        "load",
        "load torque",
        f"tau_d = {LOAD[0]:g} + {LOAD[1]:g} sin({LOAD[2]:g} t) N m on the joint",
        {"disturbance": LOAD},
    ),
    Condition(
        "load_const",
        "constant load",
        f"tau_d = {LOAD[0]:g} N m on the joint, the constant part of the load alone (what a "
        "constant load estimate can cancel)",
        {"disturbance": (LOAD[0], 0.0, 0.0)},
    ),
    Condition(
        "all",
        "all at once",
        f"the +-{U_MAX_HIGH:g} V limit, the +-{100 * TOLERANCE:g} % plant and the load torque",
        {"u_max": U_MAX_HIGH, "plant_factor": _MISMATCH, "disturbance": LOAD},
    ),
)

#: (key, theta_hat0 of the sweep, title): theta3 known to the controllers, or not.
MODES: tuple[tuple[str, str, str], ...] = (
    ("known", "theta3_known", "theta3 known"),
    ("unknown", "zero", "theta3 unknown"),
)


def mode_of(key: str) -> tuple[str, str, str]:
    """The entry of :data:`MODES` whose key is `key` (ValueError naming the known keys)."""
    for m in MODES:
        if m[0] == key:
            return m
    raise ValueError(f"mode: unknown {key!r} (expected one of {[m[0] for m in MODES]})")


#: A floor on the step (``min_step`` of :func:`ii_manip.batch_sim`) per controller. Under a
#: voltage limit "ii_ext" winds up: its own states x4 and vartheta3 blow up in finite time and
#: Dormand-Prince crawls towards the blow-up (85 908 accepted steps for the last 4e-5 s of a
#: run from (0.5, 0, 0) at 7.4 V) until the step budget ends it as MAX_STEPS. A floor of
#: 1e-7 s, a millionth of the motor's electrical time constant M/H = 0.1 s, ends such runs at
#: once as STEP_TOO_SMALL. Measured at 10^4 samples per cell: it changes the outcome of 6
#: "ii_ext" runs in each "all" cell and of none elsewhere; at 12 V it cuts "ii_ext"'s time per
#: 1000 runs from 2.95 s to 0.03 s (the whole study: 142 s on two idle cores). The other laws keep
#: no floor: backstepping's projection chatters with steps below it in runs that succeed (a
#: third of them under the ideal plant would fail), and one "ii_paper" run in the combined
#: condition succeeds only without it.
STEP_FLOOR: Mapping[str, float] = {"ii_ext": 1e-7}
