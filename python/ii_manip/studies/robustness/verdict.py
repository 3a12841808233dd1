"""The robustness study's verdict on the paper's stability claim under each condition."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ...formatting import percent
from ..verdicts import compare, comparisons
from .conditions import II_LAWS, REFERENCE

__all__ = ["evaluate", "rate", "regulated_rate", "as_regulated"]


def rate(rec: Mapping[str, Any]) -> str:
    """The success rate with its interval, in percent."""
    # Two decimals: at 10^4 samples the interval of 100 % is [99.96, 100.00].
    rate, low, high = (percent(rec[k], 2) for k in ("success_rate", "ci_low", "ci_high"))
    return f"{rate} % [{low}, {high}]"


def as_regulated(rec: Mapping[str, Any]) -> dict[str, Any]:
    """`rec` with the regulated share in place of the success rate (for :func:`compare`)."""
    return {
        **rec,
        "success_rate": rec["regulated_rate"],
        "ci_low": rec["regulated_low"],
        "ci_high": rec["regulated_high"],
    }


def regulated_rate(rec: Mapping[str, Any]) -> str:
    """The regulated share with its interval, in percent."""
    return rate(as_regulated(rec))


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
    by :func:`~ii_manip.studies.verdicts.compare`, with theta3 known and with theta3 unknown,
    once on the success rate (``verdict``) and once on the regulated share
    (``verdict_regulated``); :func:`~ii_manip.studies.verdicts.comparisons` makes a condition's
    verdict of its (up to four) comparisons. Laws or modes missing from the study are left out.

    Returns
    -------
    list of dict
        One per condition: ``key``, ``condition``, ``paper``, ``shows``, ``verdict``,
        ``comparisons`` ({mode: {law: verdict}}), ``verdict_regulated``,
        ``comparisons_regulated`` and ``rule``.
    """
    titles = {c["key"]: c["title"] for c in study["conditions"]}
    mode_titles = {m["key"]: m["title"] for m in study["modes"]}
    claims = []
    for cond, by_mode in study["cells"].items():
        per_mode: dict[str, dict[str, str]] = {}
        per_mode_reg: dict[str, dict[str, str]] = {}
        parts = []
        for mode, cell in by_mode.items():
            recs = cell["controllers"]
            if REFERENCE not in recs:
                continue
            laws = [c for c in II_LAWS if c in recs]
            ref = recs[REFERENCE]
            per_mode[mode] = {c: compare(recs[c], ref) for c in laws}
            per_mode_reg[mode] = {
                c: compare(as_regulated(recs[c]), as_regulated(ref)) for c in laws
            }
            paired = cell.get("paired_vs_bs", {})
            rates = ", ".join(_law_text(c, recs[c], paired.get(c)) for c in laws)
            regulated = ", ".join(f"{c} {regulated_rate(recs[c])}" for c in laws)
            parts.append(
                f"{mode_titles.get(mode, mode)}: {rates} against bs {rate(ref)}"
                f" ({', '.join(f'{c} {v}' for c, v in per_mode[mode].items())}); "
                f"regulated {regulated} against bs {regulated_rate(ref)}"
                f" ({', '.join(f'{c} {v}' for c, v in per_mode_reg[mode].items())})"
            )
        verdict = comparisons(v for per_law in per_mode.values() for v in per_law.values())
        verdict_reg = comparisons(v for per_law in per_mode_reg.values() for v in per_law.values())
        claims.append(
            {
                "key": f"ii_improves_stability_{cond}",
                "condition": cond,
                "paper": "The I&I controller improves the system's stability compared with "
                f"backstepping (here: {titles.get(cond, cond)}).",
                "shows": "success rate [95 % interval]: " + "; ".join(parts) + ".",
                "verdict": verdict,
                "comparisons": per_mode,
                "verdict_regulated": verdict_reg,
                "comparisons_regulated": per_mode_reg,
                "rule": "each I&I law (ii_paper, ii) against bs, theta3 known and unknown: "
                "holds if the law's 95 % Wilson interval of the success rate lies entirely "
                "above that of bs, does not hold if entirely below, undecided if they "
                "overlap; the condition: holds if some comparison holds and none does not, "
                "does not hold if some does not and none holds, partly if both occur, "
                "undecided if every comparison is undecided. The same rule on the regulated "
                "share gives the verdict on regulation.",
            }
        )
    return claims
