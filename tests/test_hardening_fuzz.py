"""Property-based fuzzing of every public entry point with hostile inputs.

``batch_sim``, ``simulate``, ``closed_loop_rhs``, ``control``, ``lyapunov``, ``sweep`` and the
parameter classes are called with generated shapes, dtypes (ints, float16/32, long double,
object, strings, bytes, complex, bool, datetimes), NaN, +-inf, subnormals, 1e308, empty and
0-length arrays, Fortran-order, strided, negative-stride, broadcast and read-only views, and
absurd options (huge ``max_steps``, tiny ``dt``, ``t_eval`` with duplicates, long ``t_eval``,
outputs beyond the machine's memory, zero/negative/huge ``num_threads``, wrong types for every
keyword).

Each generated call has a few arguments (often none) replaced by invalid ones; the others are
valid, many of them extreme (1e308, subnormals, huge budgets). The property: a call with an
invalid argument raises ValueError or TypeError whose message names one of the invalid
arguments; a call without one returns a valid result: shapes, dtypes, status range, status
consistent with the outputs, the step budget respected, and NaN only where the API allows it
(an unsettled ``settling_time``, ``t_eval`` samples after a failure). Anything else
(PanicException, OverflowError, MemoryError, SystemError, AttributeError, ...) fails the test.

Every generated call is cheap: a few rows, ``t_final <= 1``, and a bounded ``max_steps`` where
``dt`` or the tolerances are tiny or the inputs can overflow.

Example counts: the default (CI) run makes about 2,500 calls in total over the tests below.
``II_MANIP_FUZZ_EXAMPLES`` changes the total: an integer, or ``long`` for the "fuzz-long" run
of 10^5 calls (about a quarter of an hour)::

    II_MANIP_FUZZ_EXAMPLES=long python -m pytest tests/test_hardening_fuzz.py

Inputs that once triggered bugs are pinned by regression tests at the end of this module.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Callable

import ii_manip as im
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from ii_manip.controllers import REGISTRY
from ii_manip.simulate import default_grid

# --------------------------------------------------------------------------------------------
# Example budget


def _total_examples() -> int:
    raw = os.environ.get("II_MANIP_FUZZ_EXAMPLES", "").strip().lower()
    if raw in ("", "ci", "default"):
        return 2500
    if raw in ("long", "fuzz-long"):
        return 100_000
    return max(int(raw), 10)


# Share of the total per test (they sum to 1).
_SHARES = {
    "batch_sim": 0.36,
    "batch_options": 0.16,
    "simulate": 0.12,
    "pointwise": 0.22,
    "params": 0.07,
    "sweep": 0.07,
}


def fuzz_settings(name: str) -> settings:
    """Per-test settings on top of the loaded profile ("ci" or "dev")."""
    return settings(
        max_examples=max(5, round(_total_examples() * _SHARES[name])),
        suppress_health_check=[
            HealthCheck.too_slow,
            HealthCheck.data_too_large,
            HealthCheck.filter_too_much,
        ],
        deadline=None,
    )


# --------------------------------------------------------------------------------------------
# Arguments and the outcome rule

GOOD, BAD, MAYBE = "good", "bad", "maybe"


@dataclass
class Arg:
    """A generated argument and whether the API must accept it."""

    value: Any
    kind: str = GOOD  # GOOD: must be accepted; BAD: must be refused; MAYBE: either
    f64: np.ndarray | None = None  # arrays: what a correct library reads, as float64
    raw: np.ndarray | None = None  # arrays: the same even when invalid, if readable


@dataclass
class Call:
    """The arguments of one generated call."""

    args: dict[str, Arg] = field(default_factory=dict)
    # Other spellings that count as naming an argument (a plant field is named "plant.D").
    aliases: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def kinds(self, *kinds: str) -> list[str]:
        return [k for k, a in self.args.items() if a.kind in kinds]

    def values(self) -> dict[str, Any]:
        return {k: a.value for k, a in self.args.items()}

    def get(self, name: str, default: Any = None) -> Any:
        return self.args[name].value if name in self.args else default


ALLOWED = (ValueError, TypeError)


def names_in(msg: str, names: list[str], aliases: dict[str, tuple[str, ...]]) -> bool:
    """Whether ``msg`` names one of ``names`` as a word (``theta`` never matches
    ``theta_hat0``)."""
    for n in names:
        for word in (n, *aliases.get(n, ())):
            if re.search(rf"(?<![\w.]){re.escape(word)}(?!\w)", msg):
                return True
    return False


def outcome(fn: Callable[[], Any]) -> tuple[Any, BaseException | None]:
    try:
        return fn(), None
    except BaseException as exc:  # noqa: BLE001 - the point of these tests
        if type(exc) is KeyboardInterrupt:
            raise
        return None, exc


def run_call(call: Call, fn: Callable[[], Any]) -> Any:
    """Run ``fn`` and enforce the outcome rule; returns the result, or None after a refusal."""
    bad = call.kinds(BAD)
    blame = call.kinds(BAD, MAYBE)
    result, exc = outcome(fn)
    if exc is not None:
        if not isinstance(exc, ALLOWED):
            pytest.fail(f"{type(exc).__module__}.{type(exc).__name__} escaped: {exc!r}")
        msg = str(exc)
        if not blame:
            pytest.fail(f"valid call refused: {type(exc).__name__}: {msg}")
        assert names_in(msg, blame, call.aliases), (
            f"{type(exc).__name__} names none of {blame}: {msg!r}"
        )
        event("refused")
        return None
    assert not bad, f"invalid arguments {bad} were accepted"
    event("accepted")
    return result


# --------------------------------------------------------------------------------------------
# Array values

TINY = 5e-324
FINITE_SPECIAL = [
    0.0,
    -0.0,
    TINY,
    -TINY,
    sys.float_info.min,
    -sys.float_info.min,
    1e-300,
    1e308,
    -1e308,
    sys.float_info.max,
    -sys.float_info.max,
    1e10,
    -1e10,
    1e4,
    float(np.nextafter(1e4, np.inf)),
]
NONFINITE = [math.nan, math.inf, -math.inf]
MODERATE = st.one_of(
    st.floats(-2.0, 2.0, allow_nan=False, allow_subnormal=True),
    st.sampled_from([0.0, 0.1, 0.2, 0.3, 0.5, -0.5, 1.0, -1.0]),
)


@st.composite
def finite_block(draw, shape: tuple[int, ...], moderate: bool = False) -> np.ndarray:
    """Finite float64 values of ``shape``: moderate, or moderate mixed with extreme values."""
    size = int(np.prod(shape)) if shape else 1
    clean = moderate or draw(st.integers(0, 2)) > 0
    elem = MODERATE if clean else st.one_of(MODERATE, st.sampled_from(FINITE_SPECIAL))
    vals = draw(st.lists(elem, min_size=size, max_size=size))
    return np.array(vals, dtype=np.float64).reshape(shape)


GOOD_DTYPES = ["f8", "f8", "f8", "f4", "f2", "g", "i8", "i4", "i1", "u1", "u8", "O", "list"]
BAD_DTYPES = ["c16", "?", "U", "S", "M8", "O-none", "O-str", "list-bigint", "list-str"]
LAYOUTS = ["C", "C", "F", "strided", "negative", "readonly", "broadcast"]


def encode(values: np.ndarray, how: str) -> Any:
    """``values`` in the dtype or container ``how``."""
    with np.errstate(all="ignore"):
        if how in ("f8", "f4", "f2", "g"):
            return values.astype(how)
        if how[0] in "iu":
            info = np.iinfo(how)
            ints = np.clip(np.nan_to_num(values), max(info.min, -1e18), min(info.max, 1e18))
            return np.rint(ints).astype(how)
        if how == "O":
            return np.array(values.tolist(), dtype=object).reshape(values.shape)
        if how == "list":
            return values.tolist()
        if how == "c16":
            return values.astype(complex) + 1j
        if how == "?":
            return values != 0
        if how == "U":
            return values.astype(str)
        if how == "S":
            return values.astype("S8")
        if how == "M8":
            return np.zeros(values.shape, dtype="M8[s]")
        obj = np.array(values.tolist(), dtype=object).reshape(values.shape)
        if obj.size:
            obj.flat[-1] = {"O-none": None, "O-str": "abc", "list-bigint": 10**400}.get(how, "abc")
        return obj.tolist() if how.startswith("list") else obj


def relayout(a: Any, how: str) -> Any:
    """The same values as ``a`` in another memory layout (``broadcast`` repeats row 0)."""
    if not isinstance(a, np.ndarray) or a.ndim == 0 or a.size == 0 or how == "C":
        return a
    if how == "F":
        return np.asfortranarray(a)
    if how == "strided":
        return np.repeat(a, 2, axis=-1)[..., ::2]
    if how == "negative":
        flip = (slice(None, None, -1),) * a.ndim
        return np.ascontiguousarray(a[flip])[flip]
    if how == "readonly":
        out = a.copy()
        out.setflags(write=False)
        return out
    if how == "broadcast":
        return np.broadcast_to(a[:1], a.shape) if a.ndim >= 2 else a
    raise AssertionError(how)


def as_f64(encoded: Any) -> np.ndarray | None:
    """What a correct library reads from ``encoded`` (None if it cannot be read as reals)."""
    try:
        with np.errstate(all="ignore"):
            arr = np.asarray(encoded)
            if arr.dtype.kind not in "fiuO":
                return None
            return arr.astype(np.float64)
    except (TypeError, ValueError, OverflowError):
        return None


def judged(encoded: Any, shape_ok: Callable[[tuple[int, ...]], bool]) -> Arg:
    """An Arg for an encoded array: GOOD iff readable as finite reals of an accepted shape."""
    f64 = as_f64(encoded)
    ok = f64 is not None and bool(np.all(np.isfinite(f64))) and shape_ok(f64.shape)
    return Arg(encoded, GOOD if ok else BAD, f64 if ok else None, f64)


@st.composite
def array_arg(
    draw,
    shape: tuple[int, ...],
    shape_ok: Callable[[tuple[int, ...]], bool],
    wrong_shapes: list[tuple[int, ...]],
    corrupt: bool,
    moderate: bool = False,
) -> Arg:
    """A row/state array: valid (any accepted dtype and layout) or, if ``corrupt``, broken in
    its dtype, a value or its shape."""
    how = draw(st.sampled_from(GOOD_DTYPES))
    if corrupt:
        fault = draw(st.sampled_from(["dtype", "value", "shape"]))
        if fault == "shape":
            shape = draw(st.sampled_from(wrong_shapes))
        values = draw(finite_block(shape))
        if fault == "value" and values.size:
            values.flat[draw(st.integers(0, values.size - 1))] = draw(st.sampled_from(NONFINITE))
        if fault == "dtype":
            how = draw(st.sampled_from(BAD_DTYPES))
    else:
        values = draw(finite_block(shape, moderate))
    encoded = relayout(encode(values, how), draw(st.sampled_from(LAYOUTS)))
    return judged(encoded, shape_ok)


# --------------------------------------------------------------------------------------------
# Options: a pool of valid values (many of them absurd) and a pool of invalid ones


@dataclass(frozen=True)
class Pool:
    good: tuple
    bad: tuple

    def arg(self, draw, corrupt: bool) -> Arg:
        if corrupt:
            return Arg(draw(st.sampled_from(self.bad)), BAD)
        return Arg(draw(st.sampled_from(self.good)))


WRONG_TYPES = ("1", None, True, [1.0], 1j, b"1", object())
POOLS = {
    "controller": Pool(
        ("ii", "ii_paper", "bs", "ii_ext", np.str_("bs")),
        ("pid", "", "II", 1, b"ii", ["ii"], None),
    ),
    # Every method the core lists.
    "method": Pool(tuple(im.METHODS), ("euler", "RK4", "", 1, b"rk4", None, ("rk4",))),
    "t_final": Pool(
        (0.05, 0.1, 0.3, 1.0, 1, np.float32(0.25), np.float64(0.2), Fraction(1, 4), 1e-9, TINY),
        (0.0, -0.0, -1.0, math.nan, math.inf, -math.inf, 10**400, *WRONG_TYPES),
    ),
    "rtol": Pool(
        (1e-6, 1e-9, 1e-3, 1e-12, 0.5, 1e308, TINY, np.float32(1e-4), 1),
        (0.0, -1e-6, math.nan, math.inf, 10**400, *WRONG_TYPES),
    ),
    "atol": Pool(
        (1e-9, 1e-6, 1e-12, 1.0, 1e308, TINY, 1),
        (0.0, -1e-9, math.nan, -math.inf, *WRONG_TYPES),
    ),
    "dt": Pool(
        (1e-3, 1e-2, 0.05, 0.25, 1.0, 1e308, 1e-9, TINY, 1, np.float16(0.125)),
        (0.0, -1e-3, math.nan, math.inf, -math.inf, 10**400, *WRONG_TYPES),
    ),
    "min_step": Pool(
        (0.0, 0, 1e-12, 1e-6, 1e-3, 0.5, 1e308, TINY),
        (-1e-3, -TINY, math.nan, math.inf, -math.inf, 10**400, *WRONG_TYPES),
    ),
    "diverge_above": Pool(
        (1e4, 1.0, 0.5, 100, math.inf, 1e308, TINY, 1e-300, np.float32(1e3)),
        (0.0, -1.0, math.nan, -math.inf, -0.0, *WRONG_TYPES),
    ),
    "max_steps": Pool(
        (None, 1, 2, 10, 500, np.int64(50), np.uint8(3), 2**63 - 1),
        (0, -1, 2**63, 2**64, 10**30, 1.0, 10.5, np.float64(10), "10", True, [10]),
    ),
    # Pools are created per thread count and kept, so only a few small counts are valid here.
    "num_threads": Pool(
        (None, 1, 2, 3, np.int32(2)), (0, -1, -(2**70), 1025, 2**70, 1.5, "2", True, [2])
    ),
}
OPTIONS = tuple(POOLS)

#: The conditions of a real drive: options of batch_sim and simulate (u_max and disturbance
#: of sweeps too), valid (absurd ones included) or invalid.
CONDITION_POOLS = {
    "u_max": Pool(
        (None, 12.0, 5.0, 0.5, math.inf, 1e-300, 1e308, np.float32(3.0)),
        (0.0, -1.0, -0.0, math.nan, -math.inf, 10**400, "5", True, np.array([5.0, 6.0, 7.0])),
    ),
    "disturbance": Pool(
        (None, (1.0, 0.5, 2.0), (0.0, 0.0, 0.0), (-3.0, 1.0, 100.0), (1e3, 1e3, 1e3)),
        ((math.nan, 0.0, 0.0), (1.0, 2.0), (math.inf, 0.0, 0.0), "x", True, (1.0, 0.0, -math.inf)),
    ),
    "plant_true": Pool(
        (None, im.PlantParams(), im.PlantParams(D=2.0, N=5.0), im.PlantParams(B=0.0, H=0.0)),
        (1.0, im.IIGains(), im.PlantParams(D=1e-320), "plant", [im.PlantParams()]),
    ),
}
CONDITIONS = tuple(CONDITION_POOLS)
#: The conditions a sweep takes as such (its true plant comes from plant_factor).
SWEEP_CONDITIONS = ("u_max", "disturbance")

GOOD_PLANTS = (
    im.PlantParams(),
    im.PlantParams(D=2.0, M=1.0, B=0.0, Km=0.0, H=0.0, N=0.0),
    im.PlantParams(N=-10.0, B=-1.0),
    im.PlantParams(D=1e300, M=1e300, N=1e300),
    im.PlantParams(D=1e-300),  # D0 = 1e300: finite, the dynamics overflow at once
)
BAD_PLANTS = (
    im.PlantParams(D=1e-320),  # D0 = 1/D overflows
    im.PlantParams(Km=1e308),  # Km0 = Km/M overflows
    {"D": 1.0},
    (1.0,) * 6,
    im.IIGains(),
    1.0,
    im.PlantParams,
)
II_GAINS = (
    im.IIGains(),
    im.IIGains(2.0, 0.5, 3.0),
    im.IIGains(1e308, 1e308, 1e308),
    im.IIGains(TINY, TINY, TINY),
    im.IIGains(k_load=1.0),
    im.IIGains(2.0, 0.5, 3.0, TINY),
)
BS_GAINS = (
    im.BSGains(),
    im.BSGains((2.0, 3.0, 4.0), (0.5, 0.5, 0.5), 0.1),
    im.BSGains((1e308,) * 3, (1e308,) * 3, 1e308),
    im.BSGains(theta3_min=-1.0),
    im.BSGains(gamma_load=2.0),
    im.BSGains((1e308,) * 3, (1e308,) * 3, 1e308, 1e308),
)
EXT_GAINS = (
    im.IIExtGains(),
    im.IIExtGains(2.0, 0.5, 3.0, 0.3, 0.01, 1.0),
    im.IIExtGains(1e308, 1e308, 1e308, 1e308, 1e308, 1e308),
    im.IIExtGains(TINY, TINY, TINY, TINY, TINY, TINY),
    im.IIExtGains(anti_windup=False),
    im.IIExtGains(1e308, 1e308, 1e308, 1e308, 1e308, 1e308, anti_windup=False),
    im.IIExtGains(k_load=0.5),
)
#: Each gains class's pool; a gains class of the registry missing here is a KeyError at
#: import, so no controller's gains can be left out of the oracle.
POOL_OF_CLASS = {im.IIGains: II_GAINS, im.BSGains: BS_GAINS, im.IIExtGains: EXT_GAINS}


def _admits(name: str, gains: Any) -> bool:
    """Whether ``name`` takes ``gains`` of its class: the printed law has no load estimate."""
    return not (name == "ii_paper" and gains.k_load != 0.0)


#: Each controller's gains pool, from the controller registry.
GAINS_OF = {
    name: tuple(g for g in POOL_OF_CLASS[entry.gains] if _admits(name, g))
    for name, entry in REGISTRY.items()
}
#: Every gains class of the registry.
GAINS_CLASSES = tuple(dict.fromkeys(entry.gains for entry in REGISTRY.values()))
ALL_GAINS = tuple(g for pool in POOL_OF_CLASS.values() for g in pool)


def controllers_taking(gains: Any) -> tuple[str, ...]:
    """The controllers whose gains class ``gains`` is an instance of (the registry's rule:
    one gains object applies to the controllers of its kind)."""
    return tuple(name for name, entry in REGISTRY.items() if isinstance(gains, entry.gains))


def plant_arg(draw, corrupt: bool) -> Arg:
    if corrupt:
        return Arg(draw(st.sampled_from(BAD_PLANTS)), BAD)
    return Arg(draw(st.sampled_from((None, None, None, *GOOD_PLANTS))))


def gains_arg(draw, controller: Arg, corrupt: bool) -> Arg:
    """Gains for ``controller``; MAYBE where the controller itself is invalid (it is named
    first, but a gains error would be correct too)."""
    name = controller.value if controller.kind == GOOD else None
    if corrupt and name is not None:
        wrong = tuple(g for g in ALL_GAINS if g not in GAINS_OF[str(name)])
        pool = (*wrong, {"delta": 1.0}, (1.0, 1.0, 1.0), 1.0, "ii")
        return Arg(draw(st.sampled_from(pool)), BAD)
    if corrupt:
        return Arg(draw(st.sampled_from(({"delta": 1.0}, 1.0, "ii"))), BAD)
    if draw(st.booleans()):
        return Arg(None)
    if name is None:
        return Arg(draw(st.sampled_from(ALL_GAINS)), MAYBE)
    return Arg(draw(st.sampled_from(GAINS_OF[str(name)])))


def _gains_max(value: Any) -> float:
    if isinstance(value, GAINS_CLASSES):
        return max(abs(v) for v in value.as_tuple())
    return 0.0


def _gains_min_positive(value: Any) -> float:
    """The smallest nonzero gain (inf for default or no gains): the Lyapunov functions divide
    by the adaptation gains, so 1/(2·5e-324) overflows to inf, as it should."""
    if isinstance(value, GAINS_CLASSES):
        return min((abs(v) for v in value.as_tuple() if v != 0), default=math.inf)
    return math.inf


@st.composite
def t_eval_arg(draw, t_final: float, corrupt: bool) -> Arg:
    tf = t_final
    if corrupt:
        kind = draw(st.integers(0, 7))
        t = [
            np.array([0.0, tf / 2, tf / 2, tf]),  # duplicates
            np.array([tf, 0.0]),  # decreasing
            np.array([0.0, tf * 1.5 + 1e-3]),  # beyond t_final
            np.array([-1e-3, 0.0]),
            np.array([0.0, math.nan]),
            np.zeros((2, 2)),
            np.array([0.0, tf]).astype(complex),
            None,
        ][kind]
        if t is None:
            return Arg(draw(st.sampled_from([0.5, "0", [[0.0]], [True, False], b"0"])), BAD)
        return Arg(t, BAD)
    kind = draw(st.integers(0, 7))
    if kind == 0:
        return Arg(None)
    t = [
        None,
        np.array([0.0]),
        np.array([tf]),
        np.array([0.0, tf]),
        np.linspace(0.0, tf, draw(st.sampled_from([3, 11, 101]))),
        np.unique(np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=12))) * tf),
        np.linspace(0.0, tf, 10**5),  # long, still cheap for a few rows
        np.array([], dtype=np.float64),
    ][kind]
    how = draw(st.sampled_from(["f8", "f8", "f8", "f4", "O", "list", "i8"]))
    encoded = relayout(encode(t, how), draw(st.sampled_from(["C", "negative", "readonly"])))
    # float32 or int rounding can break the rules (0.1f > 0.1, duplicates): judged as read.
    f64 = as_f64(encoded)
    ok = (
        f64 is not None
        and f64.ndim == 1
        and bool(np.all(np.isfinite(f64)))
        and bool(np.all((f64 >= 0.0) & (f64 <= tf)))
        and bool(np.all(np.diff(f64) > 0))
    )
    return Arg(encoded, GOOD if ok else BAD, f64 if ok else None)


def _cap_work(draw, call: Call) -> None:
    """Keep a call cheap: bound ``max_steps`` where the work would otherwise be large (tiny
    steps, tight tolerances, or dynamics that overflow and make the steps tiny)."""
    a = call.args

    def small(name: str, default: float, limit: float) -> bool:
        v = call.get(name, default)
        return isinstance(v, (float, np.floating)) and 0 < v < limit

    extreme = any(
        arg.f64 is not None and arg.f64.size and np.max(np.abs(arg.f64)) > 1e3
        for name, arg in a.items()
        if name in ("theta", "x0", "theta_hat0", "state")
    )
    extreme = extreme or call.get("plant") is not None or _gains_max(call.get("gains")) > 1e3
    rk4 = call.get("method", "dopri5") == "rk4"
    tiny_dt = rk4 and small("dt", 1e-3, 1e-4)
    tight = not rk4 and (small("rtol", 1e-6, 1e-10) or small("atol", 1e-9, 1e-13))
    if extreme or tiny_dt or tight:
        ms = a.get("max_steps", Arg(None))
        if ms.kind == GOOD and (ms.value is None or int(ms.value) > 2000):
            a["max_steps"] = Arg(draw(st.sampled_from([1, 7, 200, 2000])))


@st.composite
def corruptions(draw, names: list[str], most: int = 2) -> set[str]:
    """Which arguments of a call to make invalid: none in about half of the calls."""
    k = min(draw(st.sampled_from([0, 0, 0, 0, 1, 1, 1, 2])), most, len(names))
    if k == 0:
        return set()
    return set(draw(st.lists(st.sampled_from(names), min_size=k, max_size=k, unique=True)))


# --------------------------------------------------------------------------------------------
# batch_sim and simulate calls

ROWS = ("theta", "x0", "theta_hat0")


@dataclass
class BatchCase:
    call: Call
    n: int | None = None  # rows, when every row argument is valid
    oversize: bool = False


def _judge_row_counts(call: Call) -> int | None:
    """N of a batch whose row arguments are each valid; marks a row-count mismatch."""
    a = call.args
    # Shapes are checked before values, so an array with a bad value counts here too.
    counts = {
        k: a[k].raw.shape[0]
        for k in ROWS
        if a[k].raw is not None and a[k].raw.ndim == 2 and a[k].raw.shape[1] == 3
    }
    if len(set(counts.values())) > 1:
        # Must be refused; any of the disagreeing arguments may be the one named.
        for k in counts:
            a[k].kind = BAD
        return None
    if any(a[k].kind != GOOD for k in ROWS):
        return None
    return next(iter(counts.values()), 1)


@st.composite
def batch_case(draw, hostile_rows: bool = True) -> BatchCase:
    call = Call(aliases={"plant": (), "gains": ()})
    a = call.args
    targets = [*(ROWS if hostile_rows else ()), *OPTIONS, *CONDITIONS, "plant", "gains"]
    targets += ["t_eval", "tolerance"]
    bad = draw(corruptions(targets))
    n = draw(st.sampled_from([1, 1, 2, 3, 4, 0]))
    for name in ROWS:
        if name == "theta_hat0" and name not in bad and draw(st.integers(0, 5)) == 0:
            a[name] = Arg(None, GOOD, np.zeros(3))
            continue
        shape = (n, 3) if draw(st.integers(0, 3)) else (3,)
        wrong = [(), (0,), (2,), (4,), (6,), (n, 2), (n, 4), (n, 3, 1), (1, n, 3), (n + 1, 3)]
        a[name] = draw(
            array_arg(
                shape,
                lambda s: s == (3,) or (len(s) == 2 and s[1] == 3),
                wrong,
                name in bad,
                moderate=not hostile_rows,
            )
        )
    for name in OPTIONS:
        if name in bad or draw(st.booleans()):
            a[name] = POOLS[name].arg(draw, name in bad)
    for name in CONDITIONS:
        if name in bad or draw(st.integers(0, 2)) == 0:
            a[name] = CONDITION_POOLS[name].arg(draw, name in bad)
    # batch_sim's default t_final (20 s) would be too much work for a fuzz case.
    if "t_final" not in a:
        a["t_final"] = Arg(0.2)
    a["plant"] = plant_arg(draw, "plant" in bad)
    a["gains"] = gains_arg(draw, a.get("controller", Arg("ii")), "gains" in bad)
    tf = float(a["t_final"].value) if a["t_final"].kind == GOOD else 1.0
    a["t_eval"] = draw(t_eval_arg(tf, "t_eval" in bad))
    if "tolerance" in bad:
        a["tolerance"] = Arg(1e-6, BAD)  # not a keyword of batch_sim
    case = BatchCase(call, _judge_row_counts(call))
    if not bad and case.n and draw(st.integers(0, 40)) == 0:
        # Outputs far beyond the machine's memory (10^5 rows x 10^6 times x 56 bytes): they
        # must be refused, quickly, before anything is allocated.
        case.oversize = True
    _cap_work(draw, call)
    return case


@dataclass
class Expect:
    """What the per-row outputs of a valid call must satisfy."""

    n: int
    t_final: float
    method: str
    max_steps: int | None
    diverge_above: float
    controller: str
    x0: np.ndarray  # (n, 3), as float64
    theta_hat0: np.ndarray  # (n, 3)
    t_eval: np.ndarray | None
    moderate: bool
    dt: float
    #: The length of the closed-loop state under the call's gains (one more with a load
    #: estimate).
    dim: int


def expect_from(call: Call, n: int) -> Expect:
    a = call.args

    def rows(name: str) -> np.ndarray:
        return np.broadcast_to(np.asarray(a[name].f64, dtype=np.float64), (n, 3))

    t_eval = a["t_eval"].f64 if a["t_eval"].value is not None else None
    moderate = (
        all(np.all(np.abs(rows(k)) <= 2.0) for k in ROWS)
        and call.get("plant") is None
        and _gains_max(call.get("gains")) <= 10.0
        and float(call.get("rtol", 1e-6)) <= 1e-2
        and float(call.get("atol", 1e-9)) <= 1e-2
        and float(call.get("dt", 1e-3)) <= 1e-2
    )
    ms = call.get("max_steps")
    ctrl = str(call.get("controller", "ii"))
    return Expect(
        dim=REGISTRY[ctrl].state_dim_of(call.get("gains")),
        n=n,
        t_final=float(call.get("t_final")),
        method=str(call.get("method", "dopri5")),
        max_steps=None if ms is None else int(ms),
        diverge_above=float(call.get("diverge_above", 1e4)),
        controller=str(call.get("controller", "ii")),
        x0=rows("x0"),
        theta_hat0=rows("theta_hat0"),
        t_eval=t_eval,
        moderate=moderate,
        dt=float(call.get("dt", 1e-3)),
    )


FLOAT_FIELDS = ("t_reached", *im.METRICS)
INT_FIELDS = ("n_steps", "n_rejected", "n_rhs")
ROW_FIELDS = ("status", "state_final", *FLOAT_FIELDS, *INT_FIELDS)


def check_rows(fields: dict[str, np.ndarray], e: Expect) -> None:
    """The per-row outputs of a BatchResult (or a sweep controller's columns) against ``e``."""
    n = e.n
    status = fields["status"]
    assert status.dtype == np.int8 and status.shape == (n,)
    assert np.all((status >= 0) & (status <= 5)), status
    for name in FLOAT_FIELDS:
        assert fields[name].dtype == np.float64 and fields[name].shape == (n,), name
    for name in INT_FIELDS:
        assert fields[name].dtype == np.int64 and fields[name].shape == (n,), name
        assert np.all(fields[name] >= 0), (name, fields[name])
    sf = fields["state_final"]
    dim = e.dim
    # A sweep keeps the six states every controller has; batch_sim and simulate all of them.
    full = sf.shape == (n, dim)
    assert sf.dtype == np.float64 and (full or sf.shape == (n, 6)), sf.shape
    assert np.all(np.isfinite(sf)), "state_final must be the last finite accepted point"
    t_reached = fields["t_reached"]
    assert np.all(np.isfinite(t_reached))
    assert np.all((t_reached >= 0.0) & (t_reached <= e.t_final)), t_reached
    ok = status == 0
    assert np.all(t_reached[ok] == e.t_final)
    steps, rej = fields["n_steps"], fields["n_rejected"]
    adaptive = e.method in ("dopri5", "rodas5p", "auto")
    budget = e.max_steps if e.max_steps is not None else (100_000 if adaptive else None)
    if budget is not None:
        assert np.all(steps + rej <= budget), (steps, rej, budget)
    if e.method == "rk4":
        assert np.all(rej == 0)
        if e.max_steps is None:
            # Fixed steps: an OK row took ceil(t_final / dt) of them (at least one).
            want = max(1, math.ceil(e.t_final / e.dt - 1e-9))
            assert np.all(np.abs(steps[ok] - want) <= 1), (steps[ok], want)
    assert np.all(fields["n_rhs"] >= steps)
    # A row that ended before its first step still holds its initial state at t = 0.
    start = steps == 0
    assert np.all(t_reached[start] == 0.0)
    assert np.array_equal(sf[start, :3], e.x0[start])
    assert np.array_equal(sf[start, 3:6], e.theta_hat0[start])
    # The status agrees with the final state (all of it: the controller's own states count).
    mag = np.max(np.abs(sf), axis=1)
    if full:
        assert np.all(mag[status == 1] > e.diverge_above), "DIVERGED inside diverge_above"
    assert np.all(mag[ok] <= e.diverge_above)
    if dim == 6:
        # (A controller with states of its own may have another input gain: "ii_ext"'s is
        # 1 + vartheta3*x3^2, tested in test_ii_ext.py.)
        with np.errstate(all="ignore"):
            gain = 1.0 + sf[:, 5] * sf[:, 2] * sf[:, 2]
        assert np.all(gain[ok] > 1e-8)
    if e.controller in ("ii", "ii_paper"):
        # theta_hat3' = 0 under I&I, so 1 + theta_hat3*x3^2 >= 1 at every state and stage
        # unless theta_hat3(0) < 0 (a NaN there is non-finite, not singular).
        assert np.array_equal(sf[:, 5], e.theta_hat0[:, 2]), "theta_hat3 changed under I&I"
        sing = status == 5
        assert np.all(e.theta_hat0[sing, 2] < 0), "SINGULAR_INPUT with theta_hat3 >= 0"
    # The load estimate: NaN exactly where the gains estimate none, else from the final state.
    if "load_estimate" in fields:
        est = fields["load_estimate"]
        assert est.dtype == np.float64 and est.shape == (n,)
        if dim > REGISTRY[e.controller].state_dim:
            assert not np.any(np.isnan(est)), est
        else:
            assert np.all(np.isnan(est)), est
    # NaN only where the API allows it.
    settle = fields["settling_time"]
    assert np.all(np.isnan(settle[~ok])), "settling_time must be NaN for a failed row"
    has = ~np.isnan(settle)
    assert np.all((settle[has] >= 0.0) & (settle[has] <= e.t_final))
    for name in ("overshoot", "iae", "u_peak", "est_error", "ise", "u_energy"):
        assert not np.any(np.isnan(fields[name])), f"{name} is NaN: {fields[name]}"
        assert np.all(fields[name] >= 0.0), (name, fields[name])
    for name in ("ise", "u_energy"):
        assert not np.any(np.signbit(fields[name])), (name, fields[name])
    if e.moderate:
        for name in ("iae", "ise", "u_energy", "u_peak", "est_error"):
            assert np.all(np.isfinite(fields[name][ok])), name
        # The overshoot is relative to |x1(0)|: it overflows (honestly, to +inf) for a
        # subnormal x1(0).
        big = np.abs(e.x0[:, 0]) > 1e-290
        assert np.all(np.isfinite(fields["overshoot"][ok & big]))


def check_samples(t: Any, states: Any, u: Any, fields: dict[str, np.ndarray], e: Expect) -> None:
    """The ``t_eval`` outputs: shapes, and recorded samples forming a prefix up to t_reached."""
    if e.t_eval is None:
        assert t is None and states is None and u is None
        return
    tt = e.t_eval
    T = tt.shape[0]
    assert t.dtype == np.float64 and np.array_equal(t, tt)
    dim = e.dim
    assert states.dtype == np.float64 and states.shape == (e.n, T, dim)
    assert u.dtype == np.float64 and u.shape == (e.n, T)
    for i in range(e.n):
        s = states[i]
        nan = np.isnan(s)
        row_nan = nan.all(axis=1)
        assert np.array_equal(nan.any(axis=1), row_nan), "a sample is partly NaN"
        # Near the float64 limit (states ~1e300, reachable only with diverge_above that
        # large) an interpolated sample can overflow: it is then NaN even before t_reached.
        near_limit = bool(np.any(np.abs(s[~row_nan]) > 1e290))
        if row_nan.any() and not near_limit:
            assert row_nan[int(np.argmax(row_nan)) :].all(), "data after a NaN sample"
        assert np.all(row_nan[tt > fields["t_reached"][i]]), "samples after t_reached"
        assert np.all(np.isnan(u[i][row_nan])), "u at a NaN sample must be NaN"
        if fields["status"][i] == 0:
            assert not row_nan.any(), "an OK row must have every sample"
            if T and tt[-1] == e.t_final:
                assert np.array_equal(s[-1], fields["state_final"][i])
        if T and tt[0] == 0.0:
            # The initial state is data even when the run cannot leave it.
            assert np.array_equal(s[0, :3], e.x0[i]) and np.array_equal(s[0, 3:6], e.theta_hat0[i])
        if e.moderate:
            assert np.all(np.isfinite(s[~row_nan]))
            gain = 1.0 + s[:, 5] * s[:, 2] ** 2
            regular = ~row_nan & (gain > 1e-6) & (np.max(np.abs(s), axis=1) < 1e3)
            assert np.all(np.isfinite(u[i][regular])), "u not finite at a regular sample"


def run_batch_case(case: BatchCase) -> None:
    vals = case.call.values()
    theta, x0, th0 = (vals.pop(k) for k in ROWS)
    if case.oversize:
        n = 10**5
        rows = [np.broadcast_to(np.array([0.1, 0.2, 0.0]), (n, 3))] * 3
        tf = float(vals["t_final"])
        vals["t_eval"] = np.linspace(0.0, tf, 10**6)
        strictly = bool(np.all(np.diff(vals["t_eval"]) > 0))
        _, exc = outcome(lambda: im.batch_sim(*rows, **vals))
        assert isinstance(exc, ValueError), f"oversize request: {exc!r}"
        assert names_in(str(exc), ["t_eval"], {}), exc
        if strictly:
            assert "GiB" in str(exc), exc
        return
    res = run_call(case.call, lambda: im.batch_sim(theta, x0, th0, **vals))
    if res is None:
        return
    assert isinstance(res, im.BatchResult) and len(res) == case.n
    e = expect_from(case.call, case.n)
    fields = {f: getattr(res, f) for f in (*ROW_FIELDS, "load_estimate")}
    check_rows(fields, e)
    check_samples(res.t, res.states, res.u, fields, e)


@fuzz_settings("batch_sim")
@given(batch_case())
def test_fuzz_batch_sim(case: BatchCase) -> None:
    run_batch_case(case)


@fuzz_settings("batch_options")
@given(batch_case(hostile_rows=False))
def test_fuzz_batch_sim_options(case: BatchCase) -> None:
    """Moderate, well-formed rows; the keyword options valid, absurd or invalid."""
    run_batch_case(case)


@st.composite
def simulate_case(draw) -> BatchCase:
    call = Call(aliases={"plant": (), "gains": ()})
    a = call.args
    options = [o for o in OPTIONS if o not in ("atol", "num_threads")]
    bad = draw(corruptions([*ROWS, *options, *CONDITIONS, "plant", "gains", "t_eval", "tolerance"]))
    for name in ROWS:
        if name == "theta_hat0" and name not in bad and draw(st.integers(0, 4)) == 0:
            a[name] = Arg(None, GOOD, np.zeros(3))
            continue
        wrong = [(1, 3), (2,), (4,), (), (0,), (3, 1)]
        a[name] = draw(array_arg((3,), lambda s: s == (3,), wrong, name in bad))
    for name in options:
        if name in bad or draw(st.booleans()):
            a[name] = POOLS[name].arg(draw, name in bad)
    for name in CONDITIONS:
        if name in bad or draw(st.integers(0, 2)) == 0:
            a[name] = CONDITION_POOLS[name].arg(draw, name in bad)
    if "t_final" not in a:
        a["t_final"] = Arg(0.3)
    a["plant"] = plant_arg(draw, "plant" in bad)
    a["gains"] = gains_arg(draw, a.get("controller", Arg("ii")), "gains" in bad)
    tf = float(a["t_final"].value) if a["t_final"].kind == GOOD else 1.0
    a["t_eval"] = draw(t_eval_arg(tf, "t_eval" in bad))
    if a["t_eval"].value is None and a["t_final"].kind == GOOD:
        a["t_eval"].f64 = default_grid(tf)  # simulate's default: 0.01 s on [0, t_final]
    if "tolerance" in bad:
        a["tolerance"] = Arg(1e-6, BAD)  # not a keyword of simulate
    _cap_work(draw, call)
    return BatchCase(call, 1)


@fuzz_settings("simulate")
@given(simulate_case())
def test_fuzz_simulate(case: BatchCase) -> None:
    vals = case.call.values()
    theta, x0, th0 = (vals.pop(k) for k in ROWS)
    tr = run_call(case.call, lambda: im.simulate(theta, x0, th0, **vals))
    if tr is None:
        return
    assert isinstance(tr, im.Trajectory) and isinstance(tr.status, im.Status)
    for f in INT_FIELDS:
        assert type(getattr(tr, f)) is int, f
    for f in FLOAT_FIELDS:
        assert type(getattr(tr, f)) is float, f
    e = expect_from(case.call, 1)
    e.t_eval = case.call.args["t_eval"].f64
    if case.call.args["t_eval"].value is None:
        assert tr.t[0] == 0.0 and tr.t[-1] == e.t_final
    fields = {
        "status": np.array([int(tr.status)], dtype=np.int8),
        "state_final": tr.state_final.reshape(1, -1),
        **{f: np.array([getattr(tr, f)], dtype=np.float64) for f in FLOAT_FIELDS},
        **{f: np.array([getattr(tr, f)], dtype=np.int64) for f in INT_FIELDS},
    }
    check_rows(fields, e)
    check_samples(tr.t, tr.states[None], tr.u[None], fields, e)


# --------------------------------------------------------------------------------------------
# closed_loop_rhs, control, lyapunov


@st.composite
def pointwise_case(draw) -> tuple[str, Call]:
    fn = draw(st.sampled_from(["closed_loop_rhs", "control", "lyapunov"]))
    call = Call(aliases={"plant": (), "gains": ()})
    a = call.args
    names = ["state"] if fn == "control" else ["state", "theta"]
    bad = draw(corruptions([*names, "controller", "plant", "gains"]))
    if "controller" in bad or draw(st.booleans()):
        a["controller"] = POOLS["controller"].arg(draw, "controller" in bad)
    ctrl = a.get("controller", Arg("ii"))
    a["plant"] = plant_arg(draw, "plant" in bad)
    a["gains"] = gains_arg(draw, ctrl, "gains" in bad)
    dim = 6
    if ctrl.kind == GOOD:
        good_gains = a["gains"].kind == GOOD
        info = REGISTRY[str(ctrl.value)]
        dim = info.state_dim_of(a["gains"].value) if good_gains else info.state_dim
    for name, size in {"state": dim, "theta": 3}.items():
        if name not in names:
            continue
        wrong = [(size - 1,), (1, size), (), (0,), (size, 1), (size + 3,)]
        a[name] = draw(array_arg((size,), lambda s, k=size: s == (k,), wrong, name in bad))
    s = a["state"].f64
    if fn != "lyapunov" and a["state"].kind == GOOD and dim != 6:
        # "ii_ext"'s input gain 1 + vartheta3*x3^2 depends on the plant and the gains: a
        # refusal naming the state may be correct at any state.
        a["state"].kind = MAYBE
    elif fn != "lyapunov" and a["state"].kind == GOOD:
        with np.errstate(all="ignore"):
            gains = (1.0 + s[5] * s[2] * s[2], 1.0 + s[5] * (s[2] * s[2]))
        if not all(g > 1e-6 for g in gains):
            # No finite control at (or within rounding of) a singular input gain: a refusal
            # naming the state is correct there.
            a["state"].kind = MAYBE
    return fn, call


@fuzz_settings("pointwise")
@given(pointwise_case())
def test_fuzz_pointwise(case: tuple[str, Call]) -> None:
    fn, call = case
    vals = call.values()
    positional = [vals.pop("state")] + ([vals.pop("theta")] if fn != "control" else [])
    out = run_call(call, lambda: getattr(im, fn)(*positional, **vals))
    if out is None:
        return
    if fn == "closed_loop_rhs":
        ctrl = str(vals.get("controller", "ii"))
        dim = REGISTRY[ctrl].state_dim_of(vals.get("gains"))
        assert isinstance(out, np.ndarray) and out.dtype == np.float64 and out.shape == (dim,)
        if ctrl in ("ii", "ii_paper"):
            assert out[5] == 0.0, "theta_hat3' must be 0 under I&I"
    else:
        assert type(out) is float
    moderate = (
        all(np.all(np.abs(call.args[k].f64) <= 2.0) for k in ("state", "theta") if k in call.args)
        and vals.get("plant") is None
        and _gains_max(vals.get("gains")) <= 10.0
        and _gains_min_positive(vals.get("gains")) >= 1e-6
    )
    if moderate:
        assert np.all(np.isfinite(out)), out


# --------------------------------------------------------------------------------------------
# PlantParams, IIGains, BSGains

FIELD_GOOD = (1.0, 0.5, 2, np.float32(3.0), np.int64(2), 1e308, TINY, Fraction(1, 2))
# Strings, bytes and bools were once converted by float() and accepted (FIELD_LENIENT, also
# pinned by test_parameter_classes_refuse_non_numbers), ints beyond the float64 range raised
# OverflowError.
FIELD_LENIENT = ("1", b"1", True)
FIELD_BAD = (math.nan, math.inf, -math.inf, None, 1j, [1.0], "abc", object(), 10**400)
FIELD_BAD += FIELD_LENIENT
FIELD_SIGNED = (0.0, -1.0, -TINY)  # valid where the field may be <= 0
CLASS_FIELDS = {
    "PlantParams": ("D", "M", "B", "Km", "H", "N"),
    "IIGains": ("delta", "k1", "k2"),
    "BSGains": ("c", "gamma", "theta3_min"),
}
POSITIVE_FIELDS = ("D", "M", "delta", "k1", "k2", "c", "gamma")


def field_arg(draw, name: str, corrupt: bool) -> Arg:
    positive = name in POSITIVE_FIELDS
    if corrupt:
        pool = FIELD_BAD + (FIELD_SIGNED if positive else ())
        return Arg(draw(st.sampled_from(pool)), BAD)
    return Arg(draw(st.sampled_from(FIELD_GOOD + (() if positive else FIELD_SIGNED))))


@st.composite
def params_case(draw) -> tuple[str, Call]:
    cls = draw(st.sampled_from(sorted(CLASS_FIELDS)))
    call = Call()
    prefix = "plant." if cls == "PlantParams" else "gains."
    names = draw(st.lists(st.sampled_from(CLASS_FIELDS[cls]), unique=True, max_size=3))
    bad = draw(corruptions(names))
    for name in names:
        call.aliases[name] = (prefix + name,)
        if name not in ("c", "gamma"):
            call.args[name] = field_arg(draw, name, name in bad)
            continue
        if name in bad and draw(st.integers(0, 3)) == 0:
            call.args[name] = Arg(draw(st.sampled_from([1.0, "abc", None, (1.0, 1.0)])), BAD)
            continue
        items = [field_arg(draw, name, False) for _ in range(3)]
        if name in bad:
            items[draw(st.integers(0, 2))] = field_arg(draw, name, True)
        kinds = {x.kind for x in items}
        kind = BAD if BAD in kinds else (MAYBE if MAYBE in kinds else GOOD)
        call.args[name] = Arg(tuple(x.value for x in items), kind)
    return cls, call


@fuzz_settings("params")
@given(params_case())
def test_fuzz_parameter_classes(case: tuple[str, Call]) -> None:
    cls, call = case
    obj = run_call(call, lambda: getattr(im, cls)(**call.values()))
    if obj is None:
        return
    for v in obj.as_tuple():
        assert type(v) is float and math.isfinite(v)


# --------------------------------------------------------------------------------------------
# sweep


def distribution_arg(draw, name: str, corrupt: bool) -> Arg:
    if corrupt:
        pool = [[math.nan, 0, 0], "abc", [[0, 0, 0]], [0, 0], None, [1j, 0, 0], object()]
        return Arg(draw(st.sampled_from(pool)), BAD)
    pick = draw(st.integers(0, 7))
    three = st.lists(st.floats(-1, 1), min_size=3, max_size=3)
    if pick <= 2:
        lo = draw(three)
        return Arg(im.Uniform(lo, [x + draw(st.floats(0, 1)) for x in lo]))
    if pick == 3:
        return Arg(im.Normal(draw(st.floats(-1, 1)), draw(st.floats(0, 0.5))))
    if pick == 4:
        return Arg(im.Fixed(draw(three)))
    if pick == 5:
        return Arg(draw(st.one_of(three, st.floats(-1, 1))))
    if pick == 6 and name == "theta_hat0":
        return Arg(draw(st.sampled_from(["zero", "theta3_known"])))
    # Valid distributions whose samples overflow: the batch refuses the non-finite rows.
    return Arg(draw(st.sampled_from([im.Normal(0.0, 1e308), im.Uniform(-1e308, 1e308)])), MAYBE)


@st.composite
def sweep_case(draw) -> Call:
    call = Call(aliases={"plant": (), "gains": ()})
    a = call.args
    options = [o for o in OPTIONS if o not in ("controller", "atol")]
    targets = ["n", "controllers", *ROWS, "seed", "chunk_size", *options, "plant", "gains"]
    targets += list(SWEEP_CONDITIONS)
    targets += ["max_in_flight", "executor", "out", "tolerance"]
    bad = draw(corruptions(targets))
    # (10**10 samples: summaries far beyond memory, refused before anything is allocated.)
    a["n"] = (
        Arg(draw(st.sampled_from([0, -1, 1.5, "3", None, True, 2.0, 10**10, 10**12])), BAD)
        if "n" in bad
        else Arg(draw(st.sampled_from([1, 2, 3, 5, 8])))
    )
    good_ctrls = [("ii",), ("bs",), ("ii", "bs"), "ii_paper", ["ii_paper", "ii"], im.CONTROLLERS]
    wrong_ctrls = [(), ("pid",), ("ii", "ii"), ("",), (None,), ("ii", 1), 1, None, b"ii"]
    a["controllers"] = (
        Arg(draw(st.sampled_from(wrong_ctrls)), BAD)
        if "controllers" in bad
        else Arg(draw(st.sampled_from(good_ctrls)))
    )
    for name in ROWS:
        if name in bad or draw(st.booleans()):
            a[name] = distribution_arg(draw, name, name in bad)
    a["seed"] = (
        Arg(draw(st.sampled_from([-1, 2**64, 1.5, "0", None, True])), BAD)
        if "seed" in bad
        else Arg(draw(st.sampled_from([0, 1, 2**64 - 1, np.uint64(7), 12345])))
    )
    a["chunk_size"] = (
        Arg(draw(st.sampled_from([0, -1, 1.5, "2", True])), BAD)
        if "chunk_size" in bad
        else Arg(draw(st.sampled_from([None, 1, 2, 3, 10**12])))
    )
    for name in options:
        if name in bad or draw(st.booleans()):
            a[name] = POOLS[name].arg(draw, name in bad)
    for name in SWEEP_CONDITIONS:
        if name in bad or draw(st.integers(0, 2)) == 0:
            a[name] = CONDITION_POOLS[name].arg(draw, name in bad)
    if "t_final" not in a:
        a["t_final"] = Arg(0.1)
    a["max_in_flight"] = (
        Arg(draw(st.sampled_from([0, -1, 1.5, "2", True, [1]])), BAD)
        if "max_in_flight" in bad
        else Arg(draw(st.sampled_from([None, 1, 2, 5])))
    )
    if "executor" in bad:
        a["executor"] = Arg(draw(st.sampled_from(["a", 1, object()])), BAD)
    if "out" in bad:
        a["out"] = Arg(draw(st.sampled_from([5, ["a"], 1.5])), BAD)
    if "tolerance" in bad:
        a["tolerance"] = Arg(1e-6, BAD)  # not a keyword of sweep
    a["plant"] = plant_arg(draw, "plant" in bad)
    ctrls = a["controllers"].value
    if a["controllers"].kind != GOOD:
        ctrls = []
    elif isinstance(ctrls, str):
        ctrls = [ctrls]
    else:
        ctrls = list(ctrls)
    first = Arg(ctrls[0] if ctrls else None, a["controllers"].kind)
    g = gains_arg(draw, first, "gains" in bad)
    if isinstance(g.value, GAINS_CLASSES) and a["controllers"].kind == GOOD:
        # One gains object applies to the controllers of its kind and must fit one of them.
        kinds = controllers_taking(g.value)
        g.kind = GOOD if any(c in kinds for c in ctrls) else BAD
        # ... and must be admissible for each of them it applies to: "ii_paper" shares "ii"'s
        # gains class but refuses a load estimate (naming gains.k_load).
        if not all(_admits(c, g.value) for c in ctrls if c in kinds):
            g.kind = BAD
    a["gains"] = g
    _cap_work(draw, call)
    return call


@fuzz_settings("sweep")
@given(sweep_case())
def test_fuzz_sweep(call: Call) -> None:
    vals = call.values()
    n = vals.pop("n")
    res = run_call(call, lambda: im.sweep(n, progress=False, **vals))
    if res is None:
        return
    assert isinstance(res, im.SweepResult)
    n = int(n)
    assert np.array_equal(res.sample, np.arange(n))
    for name in ROWS:
        arr = getattr(res, name)
        assert arr.shape == (n, 3) and np.all(np.isfinite(arr)), name
    ctrls = vals["controllers"]
    ctrls = (ctrls,) if isinstance(ctrls, str) else tuple(ctrls)
    assert res.controllers == ctrls
    ms = vals.get("max_steps")
    for c in ctrls:
        e = Expect(
            n=n,
            t_final=float(vals["t_final"]),
            method=str(vals.get("method", "dopri5")),
            max_steps=None if ms is None else int(ms),
            diverge_above=float(vals.get("diverge_above", 1e4)),
            controller=c,
            x0=res.x0,
            theta_hat0=res.theta_hat0,
            t_eval=None,
            moderate=False,
            dt=float(vals.get("dt", 1e-3)),
            dim=REGISTRY[c].state_dim_of(_gains_of_sweep(vals.get("gains"), c)),
        )
        check_rows(res.outputs[c], e)


def _gains_of_sweep(gains: Any, controller: str) -> Any:
    """The gains a sweep gives ``controller`` (its ``gains=`` rule: a dict by controller, or
    one gains object for the controllers of its kind)."""
    if isinstance(gains, dict):
        return gains.get(controller)
    return gains if isinstance(gains, REGISTRY[controller].gains) else None


# --------------------------------------------------------------------------------------------
# Former known bugs, kept as regression tests for the inputs the strategies above leave out.


def assert_named_refusal(fn: Callable[[], Any], arg: str) -> None:
    _, exc = outcome(fn)
    assert isinstance(exc, ALLOWED), f"expected ValueError/TypeError, got {exc!r}"
    assert names_in(str(exc), [arg], {}), f"{arg!r} not named in {str(exc)!r}"


@pytest.mark.parametrize(
    ("make", "arg"),
    [
        (lambda: im.PlantParams(D=10**400), "plant.D"),
        (lambda: im.IIGains(k1=10**400), "gains.k1"),
        (lambda: im.BSGains(c=(1.0, 10**400, 1.0)), "gains.c[1]"),
    ],
    ids=["PlantParams", "IIGains", "BSGains"],
)
def test_parameter_classes_refuse_overflowing_ints(make, arg):
    try:
        make()
    except ALLOWED as exc:
        assert names_in(str(exc), [arg], {}), exc
    else:
        pytest.fail("10**400 accepted")


@pytest.mark.parametrize("value", FIELD_LENIENT, ids=["str", "bytes", "bool"])
def test_parameter_classes_refuse_non_numbers(value):
    assert_named_refusal(lambda: im.PlantParams(D=value), "plant.D")
    assert_named_refusal(lambda: im.IIGains(k1=value), "gains.k1")


@pytest.mark.parametrize("value", [0, -1])
def test_sweep_refuses_max_in_flight_not_positive(value):
    _, exc = outcome(lambda: im.sweep(3, max_in_flight=value, t_final=0.1, progress=False))
    assert isinstance(exc, ValueError) and "max_in_flight" in str(exc), exc


@pytest.mark.parametrize(
    ("kwargs", "arg"),
    [
        ({"controllers": 1}, "controllers"),
        ({"controllers": None}, "controllers"),
        ({"max_in_flight": "a"}, "max_in_flight"),
        ({"executor": "a"}, "executor"),
        ({"out": 5}, "out"),
    ],
    ids=["controllers-int", "controllers-none", "max_in_flight-str", "executor-str", "out-int"],
)
def test_sweep_type_errors_name_the_argument(kwargs, arg):
    assert_named_refusal(lambda: im.sweep(3, t_final=0.1, progress=False, **kwargs), arg)


@pytest.mark.parametrize(
    "kwargs",
    [{"t_final": np.float32(0.25)}, {"max_steps": np.int64(50)}, {"t_final": Fraction(1, 4)}],
    ids=["float32", "int64", "fraction"],
)
def test_sweep_accepts_numpy_scalar_options(kwargs):
    res = im.sweep(3, progress=False, **{"t_final": 0.1, **kwargs})
    assert res.n_samples == 3


SWEEP_HUGE_N = r"""
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (3 * 2**30, 3 * 2**30))
import ii_manip as im
try:
    im.sweep(10**10, t_final=0.1, progress=False)
except ValueError as exc:
    print("ValueError", exc)
    sys.exit(0 if "n" in str(exc) else 3)
except BaseException as exc:
    print(type(exc).__name__, exc)
    sys.exit(2)
sys.exit(1)
"""


def test_sweep_refuses_huge_n_before_allocating():
    # In a child limited to 3 GiB of address space, so that the bug cannot exhaust the memory
    # of the machine running the tests.
    proc = subprocess.run(
        [sys.executable, "-c", SWEEP_HUGE_N], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr[-2000:]


@pytest.mark.parametrize("arg", ["theta", "x0", "theta_hat0", "disturbance"])
@pytest.mark.parametrize("value", [True, [True, False, True]])
def test_sweep_refuses_booleans_for_its_vectors(arg: str, value: Any) -> None:
    # numpy reads True as 1.0, so sweep(disturbance=True) once ran a load of (1, 1, 1).
    assert_named_refusal(
        lambda: im.sweep(1, controllers=("ii",), t_final=0.1, progress=False, **{arg: value}),
        arg,
    )


@pytest.mark.parametrize(
    ("arg", "value"),
    [("u_max", 10**400), ("t_final", Fraction(10**400)), ("rtol", Fraction(10**400))],
)
def test_sweep_refuses_numbers_beyond_float64(arg: str, value: Any) -> None:
    # float(10**400) raises OverflowError, which once escaped sweep(u_max=10**400) unnamed.
    assert_named_refusal(
        lambda: im.sweep(1, controllers=("ii",), t_final=0.1, progress=False, **{arg: value}),
        arg,
    )
