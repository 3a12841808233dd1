"""The verdict rules of both studies, each written once.

A verdict is one of :data:`HOLDS`, :data:`PARTLY`, :data:`FAILS` ("does not hold") and, for
the statistical comparisons of the robustness study, :data:`UNDECIDED`. The rules:

- :func:`of_bool`, :func:`in_range`: one measured claim;
- :func:`all_parts`: a claim made of parts (one per I&I law) holds only if every part does;
- :func:`regulation`: "I&I improves stability", from how often an I&I law regulates where the
  reference does not (a win) or the other way round (a loss);
- :func:`compare`, :func:`comparisons`: "a law is more stable than the reference" from two
  95 % Wilson intervals, and a condition's verdict from its comparisons.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

__all__ = [
    "HOLDS",
    "PARTLY",
    "FAILS",
    "UNDECIDED",
    "of_bool",
    "in_range",
    "all_parts",
    "regulation",
    "compare",
    "comparisons",
]

HOLDS, PARTLY, FAILS, UNDECIDED = "holds", "partly", "does not hold", "undecided"


def of_bool(ok: bool) -> str:
    """holds if `ok`, else does not hold."""
    return HOLDS if ok else FAILS


def in_range(value: float | None, low: float, high: float) -> str:
    """holds if `value` lies in [low, high], partly if it exists elsewhere, else does not hold."""
    if value is None:
        return FAILS
    return HOLDS if low <= value <= high else PARTLY


def all_parts(verdicts: Iterable[str]) -> str:
    """holds if every part holds, does not hold if none does (even partly), else partly."""
    verdicts = list(verdicts)
    if all(v == HOLDS for v in verdicts):
        return HOLDS
    if all(v == FAILS for v in verdicts):
        return FAILS
    return PARTLY


def regulation(wins: int, losses: int) -> str:
    """holds if there are wins and no losses, does not hold with any loss, else partly."""
    if losses == 0 and wins > 0:
        return HOLDS
    if losses > 0:
        return FAILS
    return PARTLY


def compare(law: Mapping[str, Any], reference: Mapping[str, Any]) -> str:
    """Verdict of "`law` is more stable than `reference`" from two records' Wilson intervals.

    "holds" if the law's interval lies entirely above the reference's (``ci_low`` of the law
    greater than ``ci_high`` of the reference), "does not hold" if entirely below, "undecided"
    if the intervals overlap.
    """
    if law["ci_low"] > reference["ci_high"]:
        return HOLDS
    if law["ci_high"] < reference["ci_low"]:
        return FAILS
    return UNDECIDED


def comparisons(verdicts: Iterable[str]) -> str:
    """A condition's verdict from its comparisons (:func:`compare`).

    "holds" if at least one comparison holds and none fails; "does not hold" if at least one
    fails and none holds; "partly" if some hold and some fail; "undecided" if all are
    undecided (or there are none).
    """
    verdicts = list(verdicts)
    wins = verdicts.count(HOLDS)
    losses = verdicts.count(FAILS)
    if wins and losses:
        return PARTLY
    if wins:
        return HOLDS
    if losses:
        return FAILS
    return UNDECIDED
