"""Robustness of the paper's stability claim: success rates under stress conditions.

The paper compares its I&I controller with adaptive backstepping on an ideal plant: the exact
model, an unbounded input, no load. This study asks whether "I&I improves the system's
stability" survives the conditions a real drive adds (see ``docs/conditions.md``):

- ``ideal``: the model as the controllers assume it;
- ``u12``, ``u5``: the motor voltage clipped to +-12 V or +-5 V;
- ``mismatch``: each of the six physical parameters (D, M, B, Km, H, N) of the true plant
  drawn per sample from U[0.9, 1.1] times its nominal value, which the controllers keep using;
- ``load``: a load torque tau_d(t) = d0 + d1 sin(omega t) on the joint (:data:`LOAD`);
- ``all``: the three at once, with the 12 V limit.

Every condition is a :func:`ii_manip.sweep` over the default box (theta ~ U[0, 0.3]^3,
x0 = (U[-1, 1], 0, 0)) under every controller of the registry, once with theta3 known to the
controllers (theta_hat(0) = (0, 0, theta3)) and once unknown (theta_hat(0) = 0). All cells use
the same seed, so every condition and controller sees the same draws of theta and x0: the
comparisons are paired. A run succeeds when it reaches t_final with status OK (the sweep's
success); beside it the study reports the settled share (OK and x1 ends in its band), which a
load torque takes to zero for every controller, and the median |x1(t_final)|.

At :data:`DEFAULT_N` samples per cell this is 480 000 trajectories; most of the time goes to
the runs that fail slowly (a stiff escape that uses up the step budget of 100 000 steps) and to
the "ii_paper" runs that succeed only after tens of thousands of steps. "ii_ext" runs with a
floor on the step (:data:`STEP_FLOOR`), which ends its wind-up escapes at once.

The verdict on the paper's claim compares 95 % Wilson intervals of the success rates
(:func:`compare`) and combines the comparisons of a condition (:func:`combine`).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import ii_manip as im
from ii_manip.controllers import REGISTRY
from ii_manip.sweep import Uniform, wilson_interval

__all__ = [
    "CONDITIONS",
    "Condition",
    "DEFAULT_N",
    "FIGURE_FILE",
    "LOAD",
    "MODES",
    "SEED",
    "cell_records",
    "combine",
    "compare",
    "evaluate",
    "make_figure",
    "record_of",
    "report_lines",
    "run_cell",
    "run_study",
    "sample_count",
    "success_rows",
    "detail_rows",
    "summary_text",
]

#: Samples per cell (condition, theta3 mode) in ``ii-manip reproduce``.
DEFAULT_N = 10_000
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

#: Verdict of one comparison or of a condition.
HOLDS, FAILS, UNDECIDED, PARTLY = "holds", "does not hold", "undecided", "partly"
#: The I&I laws whose claim is judged (the paper's printed law first) and the reference.
II_LAWS = ("ii_paper", "ii")
REFERENCE = "bs"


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


def _mode(key: str) -> tuple[str, str, str]:
    for m in MODES:
        if m[0] == key:
            return m
    raise ValueError(f"mode: unknown {key!r} (expected one of {[m[0] for m in MODES]})")


# ----------------------------------------------------------------------------------------------
# Running the cells


def sample_count(text: str) -> int:
    """argparse type of ``--robustness-n``: an integer >= 0 (0 skips the study)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is negative (0 skips the study)")
    return value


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


@dataclass(frozen=True)
class CellResult:
    """The sweeps of one cell, one per controller, with the same samples.

    Attributes
    ----------
    controllers : tuple of str
        The controllers, in the order run.
    outputs : Mapping
        ``outputs[controller]``: the sweep's per-sample outputs of that controller.
    """

    controllers: tuple[str, ...]
    outputs: Mapping[str, Mapping[str, np.ndarray]]


def run_cell(
    condition: Condition,
    mode: str,
    n: int,
    *,
    controllers: Sequence[str] = im.CONTROLLERS,
    seed: int = SEED,
) -> CellResult:
    """The sweeps of one cell: `n` samples of the default box under `condition`.

    Each controller runs in a sweep of its own (with the same seed, so the same samples), so
    that it can take its floor on the step from :data:`STEP_FLOOR`.

    Parameters
    ----------
    condition : Condition
        The stress condition; its ``options`` go to :func:`ii_manip.sweep`.
    mode : str
        "known" (theta_hat(0) = (0, 0, theta3)) or "unknown" (theta_hat(0) = 0).
    n : int
        Number of samples.
    controllers : sequence of str
        Controllers to run (default: all of the registry).
    seed : int
        Sweep seed; the same for every cell, so the cells share their draws of theta and x0.

    Returns
    -------
    CellResult
    """
    _, theta_hat0, _ = _mode(mode)
    outputs: dict[str, Mapping[str, np.ndarray]] = {}
    for c in controllers:
        floor = {"min_step": STEP_FLOOR[c]} if c in STEP_FLOOR else {}
        result = im.sweep(
            n,
            controllers=(c,),
            theta_hat0=theta_hat0,
            seed=seed,
            progress=False,
            **dict(condition.options),
            **floor,
        )
        outputs[c] = result.outputs[c]
    return CellResult(tuple(controllers), outputs)


def record_of(result: Any, controller: str) -> dict[str, Any]:
    """The study's record of one controller in one cell, from its sweep result.

    Returns
    -------
    dict
        ``n``, ``ok`` (status OK), ``success_rate`` and its 95 % Wilson interval
        ``ci_low``/``ci_high``, ``settled`` (OK and x1 ends in its band), the count of every
        failure status (``failures``), and over the successful runs the medians of
        ``|x1(t_final)|`` and of the peak ``|u|`` the plant received (None without any).
    """
    out = result.outputs[controller]
    status = np.asarray(out["status"])
    n = int(status.size)
    ok_mask = status == int(im.Status.OK)
    ok = int(ok_mask.sum())
    low, high = wilson_interval(ok, n)
    failures = {
        s.name: int(np.count_nonzero(status == int(s))) for s in im.Status if s != im.Status.OK
    }
    x1_final = np.abs(np.asarray(out["state_final"])[ok_mask, 0])
    u_peak = np.asarray(out["u_peak"])[ok_mask]
    u_peak = u_peak[np.isfinite(u_peak)]
    return {
        "n": n,
        "ok": ok,
        "success_rate": ok / n if n else None,
        "ci_low": low,
        "ci_high": high,
        "settled": int(np.count_nonzero(ok_mask & np.isfinite(out["settling_time"]))),
        "failures": failures,
        "x1_final_median": float(np.median(x1_final)) if x1_final.size else None,
        "u_peak_median": float(np.median(u_peak)) if u_peak.size else None,
    }


def _paired(result: Any, a: str, b: str) -> dict[str, int]:
    """Samples where exactly one of `a`, `b` succeeds (the discordant pairs)."""
    ok_a = np.asarray(result.outputs[a]["status"]) == int(im.Status.OK)
    ok_b = np.asarray(result.outputs[b]["status"]) == int(im.Status.OK)
    return {"only_first": int(np.sum(ok_a & ~ok_b)), "only_second": int(np.sum(ok_b & ~ok_a))}


def cell_records(result: Any) -> dict[str, Any]:
    """Records of every controller of a cell's sweep, and the paired counts against bs."""
    controllers = tuple(result.controllers)
    return {
        "controllers": {c: record_of(result, c) for c in controllers},
        "paired_vs_bs": {
            c: _paired(result, c, REFERENCE)
            for c in controllers
            if c != REFERENCE and REFERENCE in controllers
        },
    }


def _options_json(options: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in options.items():
        if hasattr(value, "to_dict"):
            out[key] = value.to_dict()
        elif isinstance(value, (tuple, list)):
            out[key] = [float(v) for v in value]
        else:
            out[key] = float(value)
    return out


def _success_text() -> str:
    """What a success is, with the sweep's integrator settings (its defaults)."""
    from ii_manip.sweep.config import BATCH_OPTIONS as opts

    budget = (
        "batch_sim's default step budget"
        if opts["max_steps"] is None
        else f"at most {opts['max_steps']} steps"
    )
    floors = ", ".join(f"{c}: steps >= {h:g} s" for c, h in STEP_FLOOR.items())
    return (
        f"status OK, i.e. reached t_final = {opts['t_final']:g} s without a state beyond "
        f"{opts['diverge_above']:g} in magnitude ({opts['method']}, rtol = {opts['rtol']:g}, "
        f"atol = {opts['atol']:g}, {budget}; {floors})"
    )


def run_study(
    n: int = DEFAULT_N,
    *,
    conditions: Sequence[Condition] = CONDITIONS,
    controllers: Sequence[str] = im.CONTROLLERS,
    seed: int = SEED,
    progress: bool = False,
) -> dict[str, Any]:
    """Run every cell (condition x theta3 mode) and judge the paper's claim under each condition.

    Parameters
    ----------
    n : int
        Samples per cell (``ii-manip reproduce`` uses :data:`DEFAULT_N`).
    conditions : sequence of Condition
        The conditions (default :data:`CONDITIONS`).
    controllers : sequence of str
        The controllers (default: all of the registry).
    seed : int
        Seed of every cell.
    progress : bool
        Print one line per finished cell on stderr.

    Returns
    -------
    dict
        JSON-ready: ``settings``, ``conditions``, ``modes``, ``cells``
        (``cells[condition][mode]`` as made by :func:`cell_records`), ``claims`` (from
        :func:`evaluate`) and ``elapsed_s``, the wall time of the study.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: expected a positive integer, got {n!r}")
    started = time.perf_counter()
    cells: dict[str, dict[str, Any]] = {}
    for cond in conditions:
        cells[cond.key] = {}
        for mode, _, mode_title in MODES:
            t0 = time.perf_counter()
            result = run_cell(cond, mode, int(n), controllers=controllers, seed=seed)
            cells[cond.key][mode] = cell_records(result)
            if progress:
                print(
                    f"robustness: {cond.title}, {mode_title}: {time.perf_counter() - t0:.1f} s",
                    file=sys.stderr,
                    flush=True,
                )
    study: dict[str, Any] = {
        "settings": {
            "n_per_cell": int(n),
            "seed": int(seed),
            "controllers": list(controllers),
            "theta": "U[0, 0.3]^3",
            "x0": "(U[-1, 1], 0, 0)",
            "success": _success_text(),
            "interval": "95 % Wilson score interval",
        },
        "conditions": [
            {
                "key": c.key,
                "title": c.title,
                "description": c.description,
                "options": _options_json(c.options),
            }
            for c in conditions
        ],
        "modes": [{"key": k, "theta_hat0": h, "title": t} for k, h, t in MODES],
        "cells": cells,
    }
    study["claims"] = evaluate(study)
    study["elapsed_s"] = time.perf_counter() - started
    return study


# ----------------------------------------------------------------------------------------------
# Verdicts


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


def combine(verdicts: Iterable[str]) -> str:
    """A condition's verdict from its comparisons.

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


def _pct(x: float | None, digits: int = 1) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{100.0 * x:.{digits}f}"


def _rate(rec: Mapping[str, Any]) -> str:
    # Two decimals: at 10^4 samples the interval of 100 % is [99.96, 100.00].
    rate, low, high = (_pct(rec[k], 2) for k in ("success_rate", "ci_low", "ci_high"))
    return f"{rate} % [{low}, {high}]"


def _law_text(law: str, rec: Mapping[str, Any], paired: Mapping[str, int] | None) -> str:
    text = f"{law} {_rate(rec)}"
    if paired:
        text += (
            f" (succeeds alone in {paired['only_first']:,} samples, "
            f"bs alone in {paired['only_second']:,})"
        )
    return text


def evaluate(study: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The paper's stability claim judged under each condition of a study.

    Under each condition, each I&I law of the paper ("ii_paper", "ii") is compared with "bs"
    by :func:`compare`, with theta3 known and with theta3 unknown; :func:`combine` makes the
    condition's verdict of these (up to four) comparisons. Laws or modes missing from the
    study are left out.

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
        comparisons: dict[str, dict[str, str]] = {}
        parts = []
        for mode, cell in by_mode.items():
            recs = cell["controllers"]
            if REFERENCE not in recs:
                continue
            laws = [c for c in II_LAWS if c in recs]
            comparisons[mode] = {c: compare(recs[c], recs[REFERENCE]) for c in laws}
            paired = cell.get("paired_vs_bs", {})
            rates = ", ".join(_law_text(c, recs[c], paired.get(c)) for c in laws)
            parts.append(
                f"{mode_titles.get(mode, mode)}: {rates} against bs {_rate(recs[REFERENCE])}"
                f" ({', '.join(f'{c} {v}' for c, v in comparisons[mode].items())})"
            )
        verdict = combine(v for per_law in comparisons.values() for v in per_law.values())
        claims.append(
            {
                "key": f"ii_improves_stability_{cond}",
                "condition": cond,
                "paper": "The I&I controller improves the system's stability compared with "
                f"backstepping (here: {titles.get(cond, cond)}).",
                "shows": "success rate [95 % interval]: " + "; ".join(parts) + ".",
                "verdict": verdict,
                "comparisons": comparisons,
                "rule": "each I&I law (ii_paper, ii) against bs, theta3 known and unknown: "
                "holds if the law's 95 % Wilson interval of the success rate lies entirely "
                "above that of bs, does not hold if entirely below, undecided if they "
                "overlap; the condition: holds if some comparison holds and none does not, "
                "does not hold if some does not and none holds, partly if both occur, "
                "undecided if every comparison is undecided.",
            }
        )
    return claims


# ----------------------------------------------------------------------------------------------
# Tables, report section, terminal summary, figure


def _controllers(study: Mapping[str, Any]) -> list[str]:
    return list(study["settings"]["controllers"])


def success_rows(study: Mapping[str, Any]) -> list[list[str]]:
    """Rows of the success table: condition, theta3 mode, one cell per controller, verdict."""
    titles = {c["key"]: c["title"] for c in study["conditions"]}
    mode_titles = {m["key"]: m["title"] for m in study["modes"]}
    verdicts = {c["condition"]: c["comparisons"] for c in study["claims"]}
    rows = []
    for cond, by_mode in study["cells"].items():
        for mode, cell in by_mode.items():
            recs = cell["controllers"]
            per_law = verdicts.get(cond, {}).get(mode, {})
            rows.append(
                [
                    titles.get(cond, cond),
                    mode_titles.get(mode, mode),
                    *(_rate(recs[c]) for c in _controllers(study)),
                    ", ".join(f"{c}: {v}" for c, v in per_law.items()) or "-",
                ]
            )
    return rows


def _num(x: float | None, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def detail_rows(study: Mapping[str, Any]) -> list[list[str]]:
    """Rows of the detail table: per controller settled %, median |x1(t_f)|, median peak |u|."""
    titles = {c["key"]: c["title"] for c in study["conditions"]}
    mode_titles = {m["key"]: m["title"] for m in study["modes"]}
    rows = []
    for cond, by_mode in study["cells"].items():
        for mode, cell in by_mode.items():
            recs = cell["controllers"]
            cells = []
            for c in _controllers(study):
                r = recs[c]
                settled = r["settled"] / r["n"] if r["n"] else None
                cells.append(
                    f"{_pct(settled)} % / {_num(r['x1_final_median'])} / {_num(r['u_peak_median'])}"
                )
            rows.append([titles.get(cond, cond), mode_titles.get(mode, mode), *cells])
    return rows


def report_lines(study: Mapping[str, Any] | None) -> list[str]:
    """The report's section on the study (empty without a study)."""
    if not study:
        return []
    from ii_manip.reproduce import markdown_table

    st = study["settings"]
    ctrls = _controllers(study)
    conditions = [
        f"- `{c['key']}` ({c['title']}): {c['description']}." for c in study["conditions"]
    ]
    return [
        "## Stability under stress: voltage limit, model mismatch, load torque",
        "",
        "The paper judges stability on the ideal plant only. Here every controller runs "
        f"{st['n_per_cell']:,} samples of the default box (theta ~ {st['theta']}, x0 = "
        f"{st['x0']}) per cell, with theta3 known to the controllers (theta_hat(0) = "
        "(0, 0, theta3)) and unknown (theta_hat(0) = 0), under these conditions (what each "
        "models and what it does to each law's guarantees: `docs/conditions.md`):",
        "",
        *conditions,
        "",
        f"Every cell uses seed {st['seed']}, so all conditions and controllers see the same "
        f"draws of theta and x0. A run succeeds when it reaches the end: {st['success']}. "
        f"Success rates with their {st['interval']} (ii-manip reproduce took "
        f"{study['elapsed_s']:.1f} s for this study):",
        "",
        markdown_table(("condition", "theta3", *ctrls, "I&I against bs"), success_rows(study)),
        "",
        "Per controller: settled share (OK and x1 ends inside its band), then over the "
        "successful runs the median |x1(t_final)| [rad] and the median peak |u| the plant "
        "received [V]:",
        "",
        markdown_table(("condition", "theta3", *ctrls), detail_rows(study)),
        "",
        markdown_table(
            ("the paper says", "this study shows", "verdict"),
            [(c["paper"], c["shows"], f"**{c['verdict']}**") for c in study["claims"]],
        ),
        "",
        "How each verdict is computed: "
        + (study["claims"][0]["rule"] if study["claims"] else "no conditions were run."),
        "",
        f"![Success rate per condition and controller]({FIGURE_FILE})",
        "",
    ]


def summary_text(study: Mapping[str, Any] | None) -> str:
    """The terminal summary of the study: success table, verdicts and its wall time."""
    if not study:
        return ""
    from ii_manip.reproduce import text_table

    ctrls = _controllers(study)
    return (
        f"Stability under stress ({study['settings']['n_per_cell']:,} samples per cell, "
        f"{study['elapsed_s']:.1f} s):\n"
        + text_table(("condition", "theta3", *ctrls, "I&I against bs"), success_rows(study))
        + "\n\n"
        + text_table(("verdict", "claim"), [(c["verdict"], c["paper"]) for c in study["claims"]])
    )


def make_figure(study: Mapping[str, Any], out_dir: Path | str) -> Path:
    """Success rate with its 95 % Wilson interval per condition and controller, one panel per
    theta3 mode; written as :data:`FIGURE_FILE` into `out_dir`.
    """
    from ii_manip import plots

    ctrls = _controllers(study)
    conds = study["conditions"]
    modes = study["modes"]
    with plots.plt.rc_context(plots._RC):
        fig = plots.Figure(figsize=(12.0, 8.0), layout="constrained")
        axes = fig.subplots(len(modes), 1, sharex=True, squeeze=False)[:, 0]
        x = np.arange(len(conds), dtype=float)
        width = 0.8 / max(len(ctrls), 1)
        for ax, mode in zip(axes, modes):
            for j, c in enumerate(ctrls):
                recs = [
                    study["cells"][cond["key"]][mode["key"]]["controllers"][c] for cond in conds
                ]
                rate = np.array([100.0 * r["success_rate"] for r in recs])
                low = np.array([100.0 * r["ci_low"] for r in recs])
                high = np.array([100.0 * r["ci_high"] for r in recs])
                style = REGISTRY[c].style
                ax.errorbar(
                    x + (j - (len(ctrls) - 1) / 2) * width,
                    rate,
                    yerr=np.vstack([rate - low, high - rate]),
                    fmt="o",
                    color=style.get("color"),
                    markersize=7,
                    capsize=4,
                    elinewidth=1.6,
                    label=REGISTRY[c].label,
                )
            ax.set_ylim(-3.0, 103.0)
            ax.set_ylabel("success rate [%]")
            ax.set_title(
                f"{mode['title']} (theta_hat(0) = "
                + ("(0, 0, theta3))" if mode["key"] == "known" else "0)")
            )
        axes[-1].set_xticks(x, [c["title"] for c in conds])
        axes[-1].set_xlabel("condition")
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncols=len(ctrls))
        fig.suptitle(
            f"Success rate with 95 % Wilson interval, {study['settings']['n_per_cell']:,} "
            "samples per cell (theta ~ U[0, 0.3]^3, x1(0) ~ U[-1, 1])"
        )
    return plots.save(fig, Path(out_dir) / FIGURE_FILE)
