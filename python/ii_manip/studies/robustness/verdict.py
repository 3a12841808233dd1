"""The robustness study's verdict on the paper's stability claim under each condition."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ...formatting import percent
from ..verdicts import compare, comparisons
from .conditions import II_LAWS, REFERENCE

__all__ = ["evaluate", "rate"]


def rate(rec: Mapping[str, Any]) -> str:
    # Two decimals: at 10^4 samples the interval of 100 % is [99.96, 100.00].
    rate, low, high = (percent(rec[k], 2) for k in ("success_rate", "ci_low", "ci_high"))
    return f"{rate} % [{low}, {high}]"


def _law_text(law: str, rec: Mapping[str, Any], paired: Mapping[str, int] | None) -> str:
    text = f"{law} {rate(rec)}"
    if paired:
        text += (
            f" (succeeds alone in {paired['only_first']:,} samples, "
            f"bs alone in {paired['only_second']:,})"
        )
    return text


def evaluate(study: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The paper's stability claim judged under each condition of a study.

    Under each condition, each I&I law of the paper ("ii_paper", "ii") is compared with "bs"
    by :func:`~ii_manip.studies.verdicts.compare`, with theta3 known and with theta3 unknown;
    :func:`~ii_manip.studies.verdicts.comparisons` makes the condition's verdict of these
    (up to four) comparisons. Laws or modes missing from the study are left out.

    Returns
    -------
    list of dict
        One per condition: ``key``, ``condition``, ``paper``, ``shows``, ``verdict``,
        ``comparisons`` ({mode: {law: verdict}}) and ``rule``.
    """
    titles = {c["key"]: c["title"] for c in study["conditions"]}
    mode_titles = {m["key"]: m["title"] for m in study["modes"]}
    claims = []
    for cond, by_mode in study["cells"].items():
        per_mode: dict[str, dict[str, str]] = {}
        parts = []
        for mode, cell in by_mode.items():
            recs = cell["controllers"]
            if REFERENCE not in recs:
                continue
            laws = [c for c in II_LAWS if c in recs]
            per_mode[mode] = {c: compare(recs[c], recs[REFERENCE]) for c in laws}
            paired = cell.get("paired_vs_bs", {})
            rates = ", ".join(_law_text(c, recs[c], paired.get(c)) for c in laws)
            parts.append(
                f"{mode_titles.get(mode, mode)}: {rates} against bs {rate(recs[REFERENCE])}"
                f" ({', '.join(f'{c} {v}' for c, v in per_mode[mode].items())})"
            )
        verdict = comparisons(v for per_law in per_mode.values() for v in per_law.values())
        claims.append(
            {
                "key": f"ii_improves_stability_{cond}",
                "condition": cond,
                "paper": "The I&I controller improves the system's stability compared with "
                f"backstepping (here: {titles.get(cond, cond)}).",
                "shows": "success rate [95 % interval]: " + "; ".join(parts) + ".",
                "verdict": verdict,
                "comparisons": per_mode,
                "rule": "each I&I law (ii_paper, ii) against bs, theta3 known and unknown: "
                "holds if the law's 95 % Wilson interval of the success rate lies entirely "
                "above that of bs, does not hold if entirely below, undecided if they "
                "overlap; the condition: holds if some comparison holds and none does not, "
                "does not hold if some does not and none holds, partly if both occur, "
                "undecided if every comparison is undecided.",
            }
        )
    return claims
