"""The claims of the paper's section 4, each judged from the run records (and one claim of
this project beyond the paper)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ...formatting import num, percent, seconds
from ...scenarios import get_scenario
from ..verdicts import FAILS, HOLDS, PARTLY, all_parts, in_range, of_bool, regulation

__all__ = ["Claim", "II_CONTROLLERS", "THETA3_UNKNOWN", "evaluate_claims", "settling_desc"]

#: The two I&I laws whose claims the report judges against "bs", the paper's printed one first.
II_CONTROLLERS = ("ii_paper", "ii")
#: The scenario in which theta3 is unknown to the controllers (the paper's I&I laws escape).
THETA3_UNKNOWN = "B"

Record = Mapping[str, Any]
Records = Mapping[str, Mapping[str, Record]]


@dataclass(frozen=True)
class Claim:
    """One claim of the paper beside what the simulation shows.

    Attributes
    ----------
    key : str
        Identifier used in ``metrics.json``.
    paper : str
        What the paper says.
    shows : str
        What this simulation shows, with the numbers.
    verdict : str
        "holds", "partly" or "does not hold".
    rule : str
        How the verdict follows from the numbers.
    """

    key: str
    paper: str
    shows: str
    verdict: str
    rule: str


def settling_desc(rec: Mapping[str, Any]) -> str:
    """How a run ends with respect to the settling band, in a few words."""
    if rec["settling_time"] is not None:
        return f"settles at {rec['settling_time']:.2f} s"
    if rec["escape_time"] is not None:
        return f"does not settle (run stopped: {rec['status']} at t = {rec['escape_time']:.3f} s)"
    return f"does not settle (x1 outside the band at t = {rec['t_reached']:.2f} s)"


def _settling_phrase(name: str, rec: Mapping[str, Any]) -> str:
    return f"{name} {settling_desc(rec)}"


def _regulates(rec: Mapping[str, Any]) -> bool:
    return rec["status"] == "OK" and rec["settling_time"] is not None


def _bs_settles(where: str, bs: Record) -> Claim:
    return Claim(
        key="bs_settles_10_11s",
        paper="Under adaptive backstepping the responses fluctuate strongly and settle "
        "after 10-11 s.",
        shows=f"{where}: {_settling_phrase('bs', bs)}; overshoot of x1 "
        f"{percent(bs['overshoot'])} %.",
        verdict=in_range(bs["settling_time"], 10.0, 11.0),
        rule="holds if the bs settling time lies in [10, 11] s, partly if bs settles at "
        "another time, does not hold if it does not settle.",
    )


def _ii_settles(where: str, ii: Mapping[str, Record]) -> Claim:
    return Claim(
        key="ii_settles_5_7s",
        paper="Under I&I the responses converge more rapidly, after about 5-7 s.",
        shows=f"{where}: " + "; ".join(_settling_phrase(c, r) for c, r in ii.items()) + ".",
        verdict=all_parts(in_range(r["settling_time"], 5.0, 7.0) for r in ii.values()),
        rule="for each I&I law: holds if its settling time lies in [5, 7] s, partly if it "
        "settles at another time, does not hold if it does not settle; combined over the "
        "two laws (holds only if both hold).",
    )


def _faster(where: str, ii: Mapping[str, Record], bs: Record) -> Claim:
    def faster(rec: Record) -> bool:
        ts, ts_bs = rec["settling_time"], bs["settling_time"]
        return ts is not None and (ts_bs is None or ts < ts_bs)

    return Claim(
        key="ii_settles_faster",
        paper="I&I apparently reduces the settling time compared with backstepping.",
        shows=f"{where}: settling time "
        + ", ".join(f"{c} {seconds(r['settling_time'])} s" for c, r in ii.items())
        + f" against bs {seconds(bs['settling_time'])} s.",
        verdict=all_parts(of_bool(faster(r)) for r in ii.values()),
        rule="for each I&I law: holds if it settles earlier than bs (or bs does not "
        "settle); holds overall if it holds for both laws, partly if for one.",
    )


def _overshoot(where: str, ii: Mapping[str, Record], bs: Record) -> Claim:
    def suppressed(rec: Record) -> bool:
        ov, ov_bs = rec["overshoot"], bs["overshoot"]
        if ov is None:
            return False
        return ov == 0.0 or (ov_bs is not None and ov < ov_bs)

    return Claim(
        key="overshoot_suppressed",
        paper="I&I effectively suppresses the overshoot (compared with backstepping).",
        shows=f"{where}: overshoot of x1 "
        + ", ".join(f"{c} {percent(r['overshoot'])} %" for c, r in ii.items())
        + f" against bs {percent(bs['overshoot'])} %.",
        verdict=all_parts(of_bool(suppressed(r)) for r in ii.values()),
        rule="for each I&I law: holds if its overshoot is zero or smaller than that of "
        "bs; holds overall if it holds for both laws, partly if for one.",
    )


def _estimates(where: str, ii: Mapping[str, Record], bs: Record) -> Claim:
    def more_accurate(rec: Record) -> bool:
        err, err_bs = rec["est_error"], bs["est_error"]
        return err is not None and err_bs is not None and err < err_bs

    return Claim(
        key="estimates_more_accurate",
        paper="I&I gives more accurate parameter estimates than backstepping.",
        shows=f"{where}: final estimation error (norm of estimate - theta at t_final) "
        + ", ".join(f"{c} {num(r['est_error'])}" for c, r in ii.items())
        + f" against bs {num(bs['est_error'])}.",
        verdict=all_parts(of_bool(more_accurate(r)) for r in ii.values()),
        rule="for each I&I law: holds if its final estimation error is smaller than that "
        "of bs; holds overall if it holds for both laws, partly if for one.",
    )


def _stability(metrics: Records) -> Claim:
    """Scenario by scenario, whether each law regulates x1 to the origin, against bs."""
    losses, wins, parts = 0, 0, []
    for key, scenario_runs in metrics.items():
        bs_ok = _regulates(scenario_runs["bs"])
        names = [c for c in II_CONTROLLERS if c in scenario_runs]
        ok = {c: _regulates(scenario_runs[c]) for c in names}
        losses += sum(bs_ok and not v for v in ok.values())
        wins += sum(v and not bs_ok for v in ok.values())
        described = ", ".join(
            f"{c} {'regulates' if ok[c] else settling_desc(scenario_runs[c])}" for c in names
        )
        parts.append(
            f"scenario {key}: {described}; bs {'regulates' if bs_ok else 'does not regulate'}"
        )
    return Claim(
        key="ii_improves_stability",
        paper="The I&I controller improves the system's stability compared with backstepping.",
        shows="; ".join(parts) + ".",
        verdict=regulation(wins, losses),
        rule="over all scenarios: holds if I&I regulates wherever bs does and somewhere bs "
        "does not; does not hold if bs regulates a scenario that an I&I law does not; "
        "partly if both regulate the same scenarios.",
    )


def evaluate_claims(metrics: Records, figure_scenario: str = "A") -> list[Claim]:
    """Judge each claim of the paper's section 4 from run records.

    Parameters
    ----------
    metrics : mapping
        {scenario key: {controller: record}} with records as made by
        :func:`~ii_manip.studies.paper.runs.run_record` (only the status, escape time,
        settling time, overshoot and est_error fields are used).
    figure_scenario : str
        The scenario taken as the analogue of the paper's Figures 2 and 3, in which the claims
        about settling, overshoot and estimates are judged.

    Returns
    -------
    list of Claim
    """
    runs = metrics[figure_scenario]
    bs = runs["bs"]
    ii = {c: runs[c] for c in II_CONTROLLERS if c in runs}
    where = f"scenario {figure_scenario}"
    return [
        _bs_settles(where, bs),
        _ii_settles(where, ii),
        _faster(where, ii, bs),
        _overshoot(where, ii, bs),
        _estimates(where, ii, bs),
        _stability(metrics),
        *_beyond_the_paper(metrics),
    ]


def _beyond_the_paper(metrics: Records) -> list[Claim]:
    """Claims of this project, not of the paper: judged like the paper's."""
    runs = metrics.get(THETA3_UNKNOWN, {})
    if "ii_ext" not in runs:
        return []
    ext = runs["ii_ext"]
    ok = _regulates(ext)
    learnt = ext.get("estimate_final")
    theta3 = get_scenario(THETA3_UNKNOWN).theta[2]
    close = (
        learnt is not None
        and learnt[2] is not None
        and theta3 is not None
        and abs(learnt[2] - theta3) <= 0.01 * max(abs(theta3), 1e-3)
    )
    others = ", ".join(
        f"{c} {'regulates' if _regulates(runs[c]) else settling_desc(runs[c])}"
        for c in II_CONTROLLERS
        if c in runs
    )
    estimate = "none" if not learnt or learnt[2] is None else f"{learnt[2]:.4f}"
    return [
        Claim(
            key="ii_ext_regulates_theta3_unknown",
            paper="(beyond the paper) An I&I law that adapts theta3 regulates scenario "
            f"{THETA3_UNKNOWN}, where theta3 is unknown.",
            shows=f"scenario {THETA3_UNKNOWN}: ii_ext {_settling_phrase('ii_ext', ext)}, its "
            f"estimate of theta3 ends at {estimate} (true {num(theta3)}); {others}.",
            verdict=HOLDS if ok and close else (PARTLY if ok else FAILS),
            rule="holds if ii_ext regulates the scenario and its final estimate of theta3 is "
            "within 1 % of the true value; partly if it regulates without learning theta3; "
            "does not hold if it does not regulate.",
        )
    ]
