"""Reproduce the paper's simulation study and set its claims beside the results.

``ii-manip reproduce [--out DIR]`` runs the reference scenarios A and B (see
:mod:`ii_manip.scenarios`) under every controller of ``ii_manip.CONTROLLERS`` at tight
tolerance and writes into DIR:

- ``fig2_states.png``: x1, x2, x3 of scenario A (the paper's Figure 2);
- ``fig3_estimates.png``: the parameter estimates of scenario A (the paper's Figure 3);
- ``figB_unknown_theta3.png``: scenario B, with the escape times marked;
- ``metrics.json``: settings, scenarios and, for each scenario and controller, the status, the
  escape time, the seven metrics, the step counts and the final state; then the claims;
- ``report.md``: the same as tables, and for every claim of the paper's section 4 what the paper
  says beside what the simulation shows, with a verdict computed from the numbers;
- ``robustness.png`` and the ``robustness`` entry of ``metrics.json``: the stability claim
  under a voltage limit, model mismatch and a load torque (:mod:`ii_manip.robustness`).

Everything in the report is computed from the simulation results; nothing is hard-coded.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import ii_manip as im
from ii_manip import robustness
from ii_manip.controllers import REGISTRY
from ii_manip.params import Gains
from ii_manip.scenarios import SCENARIOS, Scenario, get_scenario

#: Metric fields of a result, in the order the tables show them (model specification, sec. 6).
METRIC_FIELDS = im.METRICS
#: Integrator work counters of a result.
COUNT_FIELDS = ("n_steps", "n_rejected", "n_rhs")
#: Every field of one run record in ``metrics.json``.
RECORD_FIELDS = (
    "status",
    "status_code",
    "t_reached",
    "escape_time",
    *METRIC_FIELDS,
    *COUNT_FIELDS,
    "state_final",
    "estimate_final",
)
#: The two I&I laws whose claims the report judges against "bs", the paper's printed one first.
II_CONTROLLERS = ("ii_paper", "ii")

#: Each controller's name in tables, legends and titles (from the registry).
CONTROLLER_LABELS = {c: entry.label for c, entry in REGISTRY.items()}

HOLDS, PARTLY, FAILS = "holds", "partly", "does not hold"

FIGURE_FILES = {
    "states": "fig2_states.png",
    "estimates": "fig3_estimates.png",
    "escape": "figB_unknown_theta3.png",
}
METRICS_FILE = "metrics.json"
REPORT_FILE = "report.md"


@dataclass(frozen=True)
class SolverSettings:
    """Integrator options used for every reproduced run.

    The tolerances are far tighter than the figures need, so that the metrics are properties
    of the closed loop and not of the integrator.
    """

    method: str = "dopri5"
    rtol: float = 1e-10
    atol: float = 1e-12
    max_steps: int = 1_000_000
    diverge_above: float = 1e4
    #: Spacing of the saved samples [s] (figures, CSV); metrics do not depend on it.
    sample_dt: float = 0.01


SOLVER = SolverSettings()


def sample_times(t_final: float, dt: float) -> np.ndarray:
    """Times 0, dt, 2 dt, ... up to `t_final`, with `t_final` itself always the last one."""
    n = int(math.floor(t_final / dt + 1e-9))
    t = dt * np.arange(n + 1)
    if t_final - t[-1] > 1e-9 * max(1.0, t_final):
        t = np.append(t, t_final)
    else:
        t[-1] = t_final
    return t


def default_gains(controller: str) -> Gains:
    """The design gains of `controller`: the defaults of its gains class.

    For I&I these are the paper's delta = k1 = k2 = 1.
    """
    if controller not in im.CONTROLLERS:
        raise ValueError(f"controller: unknown {controller!r} (expected one of {im.CONTROLLERS})")
    return REGISTRY[controller].gains()


def simulation_options(
    controller: str, t_final: float, solver: SolverSettings = SOLVER
) -> dict[str, Any]:
    """Keyword arguments of :func:`ii_manip.simulate` / :func:`ii_manip.batch_sim` for one run."""
    return {
        "controller": controller,
        "t_final": t_final,
        "method": solver.method,
        "rtol": solver.rtol,
        "atol": solver.atol,
        "max_steps": solver.max_steps,
        "diverge_above": solver.diverge_above,
        "t_eval": sample_times(t_final, solver.sample_dt),
        "plant": im.PlantParams(),
        "gains": default_gains(controller),
    }


def run_scenario(
    scenario: Scenario,
    controllers: Sequence[str] = im.CONTROLLERS,
    solver: SolverSettings = SOLVER,
) -> dict[str, Any]:
    """Simulate `scenario` under each controller; return {controller: Trajectory}."""
    return {
        c: im.simulate(
            np.asarray(scenario.theta, dtype=float),
            np.asarray(scenario.x0, dtype=float),
            np.asarray(scenario.theta_hat0, dtype=float),
            **simulation_options(c, scenario.t_final, solver),
        )
        for c in controllers
    }


def parameter_estimates(
    states: np.ndarray, controller: str, plant: im.PlantParams | None = None
) -> np.ndarray:
    """The controller's estimate of theta from closed-loop states (..., 6) or (..., 7).

    For the I&I laws of the paper (the controllers that take :class:`~ii_manip.IIGains`) the
    estimate is th_hat + beta(x) with beta = (k1*x1^3, k2*x2^3, 0); for "ii_ext" beta3 is
    gamma3*M0*x3^3*x4/3 of the plant (the paper's by default); for backstepping it is th_hat.
    The controllers' default gains.
    """
    states = np.asarray(states, dtype=float)
    est = states[..., 3:6].copy()
    entry = REGISTRY.get(controller)
    if entry is not None and issubclass(entry.gains, (im.IIGains, im.IIExtGains)):
        gains = entry.gains()
        est[..., 0] += gains.k1 * states[..., 0] ** 3
        est[..., 1] += gains.k2 * states[..., 1] ** 3
        if isinstance(gains, im.IIExtGains):
            m0 = (plant or im.PlantParams()).M0
            est[..., 2] += gains.gamma3 * m0 * states[..., 2] ** 3 * states[..., 6] / 3.0
    return est


def _finite_or_none(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def run_record(traj: Any, controller: str) -> dict[str, Any]:
    """The JSON-ready record of one trajectory: every field of :data:`RECORD_FIELDS`.

    NaN (a settling time that does not exist, ...) becomes None, written as null.
    """
    status = im.Status(int(traj.status))
    failed = status != im.Status.OK
    record: dict[str, Any] = {
        "status": status.name,
        "status_code": int(status),
        "t_reached": float(traj.t_reached),
        "escape_time": float(traj.t_reached) if failed else None,
    }
    for name in METRIC_FIELDS:
        record[name] = _finite_or_none(getattr(traj, name))
    for name in COUNT_FIELDS:
        record[name] = int(getattr(traj, name))
    state_final = np.asarray(traj.state_final, dtype=float)
    record["state_final"] = [_finite_or_none(v) for v in state_final]
    record["estimate_final"] = [
        _finite_or_none(v) for v in parameter_estimates(state_final, controller)
    ]
    return record


# ----------------------------------------------------------------------------------------------
# The claims of the paper's section 4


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


def _combine(verdicts: Iterable[str]) -> str:
    """holds if every part holds, does not hold if none does (even partly), else partly."""
    verdicts = list(verdicts)
    if all(v == HOLDS for v in verdicts):
        return HOLDS
    if all(v == FAILS for v in verdicts):
        return FAILS
    return PARTLY


def _from_bool(ok: bool) -> str:
    return HOLDS if ok else FAILS


def _fmt_time(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def _fmt_num(value: float | None, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def _fmt_pct(value: float | None) -> str:
    return "-" if value is None else f"{100.0 * value:.1f}"


def _settling_desc(rec: Mapping[str, Any]) -> str:
    if rec["settling_time"] is not None:
        return f"settles at {rec['settling_time']:.2f} s"
    if rec["escape_time"] is not None:
        return f"does not settle (run stopped: {rec['status']} at t = {rec['escape_time']:.3f} s)"
    return f"does not settle (x1 outside the band at t = {rec['t_reached']:.2f} s)"


def _settling_phrase(name: str, rec: Mapping[str, Any]) -> str:
    return f"{name} {_settling_desc(rec)}"


def _in_range(value: float | None, low: float, high: float) -> str:
    if value is None:
        return FAILS
    return HOLDS if low <= value <= high else PARTLY


def _regulates(rec: Mapping[str, Any]) -> bool:
    return rec["status"] == "OK" and rec["settling_time"] is not None


def evaluate_claims(
    metrics: Mapping[str, Mapping[str, Mapping[str, Any]]],
    figure_scenario: str = "A",
) -> list[Claim]:
    """Judge each claim of the paper's section 4 from run records.

    Parameters
    ----------
    metrics : mapping
        {scenario key: {controller: record}} with records as made by :func:`run_record`
        (only the status, escape time, settling time, overshoot and est_error fields are used).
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
    claims = []

    claims.append(
        Claim(
            key="bs_settles_10_11s",
            paper="Under adaptive backstepping the responses fluctuate strongly and settle "
            "after 10-11 s.",
            shows=f"{where}: {_settling_phrase('bs', bs)}; overshoot of x1 "
            f"{_fmt_pct(bs['overshoot'])} %.",
            verdict=_in_range(bs["settling_time"], 10.0, 11.0),
            rule="holds if the bs settling time lies in [10, 11] s, partly if bs settles at "
            "another time, does not hold if it does not settle.",
        )
    )

    claims.append(
        Claim(
            key="ii_settles_5_7s",
            paper="Under I&I the responses converge more rapidly, after about 5-7 s.",
            shows=f"{where}: " + "; ".join(_settling_phrase(c, r) for c, r in ii.items()) + ".",
            verdict=_combine(_in_range(r["settling_time"], 5.0, 7.0) for r in ii.values()),
            rule="for each I&I law: holds if its settling time lies in [5, 7] s, partly if it "
            "settles at another time, does not hold if it does not settle; combined over the "
            "two laws (holds only if both hold).",
        )
    )

    def faster(rec: Mapping[str, Any]) -> bool:
        ts, ts_bs = rec["settling_time"], bs["settling_time"]
        return ts is not None and (ts_bs is None or ts < ts_bs)

    claims.append(
        Claim(
            key="ii_settles_faster",
            paper="I&I apparently reduces the settling time compared with backstepping.",
            shows=f"{where}: settling time "
            + ", ".join(f"{c} {_fmt_time(r['settling_time'])} s" for c, r in ii.items())
            + f" against bs {_fmt_time(bs['settling_time'])} s.",
            verdict=_combine(_from_bool(faster(r)) for r in ii.values()),
            rule="for each I&I law: holds if it settles earlier than bs (or bs does not "
            "settle); holds overall if it holds for both laws, partly if for one.",
        )
    )

    def suppressed(rec: Mapping[str, Any]) -> bool:
        ov, ov_bs = rec["overshoot"], bs["overshoot"]
        if ov is None:
            return False
        return ov == 0.0 or (ov_bs is not None and ov < ov_bs)

    claims.append(
        Claim(
            key="overshoot_suppressed",
            paper="I&I effectively suppresses the overshoot (compared with backstepping).",
            shows=f"{where}: overshoot of x1 "
            + ", ".join(f"{c} {_fmt_pct(r['overshoot'])} %" for c, r in ii.items())
            + f" against bs {_fmt_pct(bs['overshoot'])} %.",
            verdict=_combine(_from_bool(suppressed(r)) for r in ii.values()),
            rule="for each I&I law: holds if its overshoot is zero or smaller than that of "
            "bs; holds overall if it holds for both laws, partly if for one.",
        )
    )

    def more_accurate(rec: Mapping[str, Any]) -> bool:
        err, err_bs = rec["est_error"], bs["est_error"]
        return err is not None and err_bs is not None and err < err_bs

    claims.append(
        Claim(
            key="estimates_more_accurate",
            paper="I&I gives more accurate parameter estimates than backstepping.",
            shows=f"{where}: final estimation error (norm of estimate - theta at t_final) "
            + ", ".join(f"{c} {_fmt_num(r['est_error'])}" for c, r in ii.items())
            + f" against bs {_fmt_num(bs['est_error'])}.",
            verdict=_combine(_from_bool(more_accurate(r)) for r in ii.values()),
            rule="for each I&I law: holds if its final estimation error is smaller than that "
            "of bs; holds overall if it holds for both laws, partly if for one.",
        )
    )

    # Stability: compare, scenario by scenario, whether each law regulates x1 to the origin.
    losses, wins, parts = 0, 0, []
    for key, scenario_runs in metrics.items():
        bs_ok = _regulates(scenario_runs["bs"])
        names = [c for c in II_CONTROLLERS if c in scenario_runs]
        ok = {c: _regulates(scenario_runs[c]) for c in names}
        losses += sum(bs_ok and not v for v in ok.values())
        wins += sum(v and not bs_ok for v in ok.values())
        described = ", ".join(
            f"{c} {'regulates' if ok[c] else _settling_desc(scenario_runs[c])}" for c in names
        )
        parts.append(
            f"scenario {key}: {described}; bs {'regulates' if bs_ok else 'does not regulate'}"
        )
    if losses == 0 and wins > 0:
        stability = HOLDS
    elif losses > 0:
        stability = FAILS
    else:
        stability = PARTLY
    claims.append(
        Claim(
            key="ii_improves_stability",
            paper="The I&I controller improves the system's stability compared with backstepping.",
            shows="; ".join(parts) + ".",
            verdict=stability,
            rule="over all scenarios: holds if I&I regulates wherever bs does and somewhere bs "
            "does not; does not hold if bs regulates a scenario that an I&I law does not; "
            "partly if both regulate the same scenarios.",
        )
    )
    claims.extend(_beyond_the_paper(metrics))
    return claims


#: The scenario in which theta3 is unknown to the controllers (the paper's I&I laws escape).
THETA3_UNKNOWN = "B"


def _beyond_the_paper(metrics: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> list[Claim]:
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
        f"{c} {'regulates' if _regulates(runs[c]) else _settling_desc(runs[c])}"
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
            f"estimate of theta3 ends at {estimate} (true {_fmt_num(theta3)}); {others}.",
            verdict=HOLDS if ok and close else (PARTLY if ok else FAILS),
            rule="holds if ii_ext regulates the scenario and its final estimate of theta3 is "
            "within 1 % of the true value; partly if it regulates without learning theta3; "
            "does not hold if it does not regulate.",
        )
    ]


# ----------------------------------------------------------------------------------------------
# Tables and the report


METRIC_HEADERS = (
    "controller",
    "status",
    "escape time [s]",
    "settling time [s]",
    "overshoot [%]",
    "IAE [rad s]",
    "ISE [rad^2 s]",
    "control energy [V^2 s]",
    "peak |u| [V]",
    "final est. error",
    "steps",
)


def metric_row(controller: str, rec: Mapping[str, Any]) -> list[str]:
    """One table row of a run record, formatted as in :data:`METRIC_HEADERS`."""
    return [
        controller,
        rec["status"],
        "-" if rec["escape_time"] is None else f"{rec['escape_time']:.3f}",
        _fmt_time(rec["settling_time"]),
        _fmt_pct(rec["overshoot"]),
        _fmt_num(rec["iae"], 4),
        _fmt_num(rec["ise"], 4),
        _fmt_num(rec["u_energy"], 4),
        _fmt_num(rec["u_peak"], 4),
        _fmt_num(rec["est_error"], 4),
        str(rec["n_steps"]),
    ]


def text_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A plain-text table with aligned columns."""
    widths = [max(len(str(x)) for x in col) for col in zip(headers, *rows)]
    lines = ["  ".join(str(h).ljust(w) for h, w in zip(headers, widths)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    for row in rows:
        lines.append("  ".join(str(x).ljust(w) for x, w in zip(row, widths)).rstrip())
    return "\n".join(lines)


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub-flavoured Markdown table; '|' inside cells is escaped."""

    def cell(x: Any) -> str:
        return str(x).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in headers) + " |"]
    lines.append("|" + "|".join("---" for _ in headers) + "|")
    for row in rows:
        lines.append("| " + " | ".join(cell(x) for x in row) + " |")
    return "\n".join(lines)


def metrics_text_table(runs: Mapping[str, Mapping[str, Any]]) -> str:
    """Plain-text metrics table of one scenario: {controller: record}."""
    return text_table(METRIC_HEADERS, [metric_row(c, r) for c, r in runs.items()])


def _package_version() -> str:
    return im.__version__


def target_pendulum(plant: im.PlantParams) -> dict[str, float]:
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
    plant = im.PlantParams()
    records = {
        s.key: {c: run_record(traj, c) for c, traj in results[s.key].items()} for s in scenarios
    }
    claims = evaluate_claims(records)
    return {
        "ii_manip_version": _package_version(),
        "settings": {
            **dataclasses.asdict(solver),
            "plant": dataclasses.asdict(plant),
            "gains": {
                c: dataclasses.asdict(default_gains(c))
                for c in im.CONTROLLERS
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
        "ii_target_pendulum": {k: _finite_or_none(v) for k, v in target_pendulum(plant).items()},
    }


def _settings_lines(metrics: Mapping[str, Any]) -> list[str]:
    st = metrics["settings"]
    p = im.PlantParams(**st["plant"])

    def recorded(gains_class: type) -> Any:
        # The first recorded gains of the controllers that take gains_class.
        return next(
            (
                g
                for c, g in st["gains"].items()
                if g and c in REGISTRY and REGISTRY[c].gains is gains_class
            ),
            None,
        )

    ii_g = recorded(im.IIGains)
    bs_g = recorded(im.BSGains)
    ext_g = recorded(im.IIExtGains)
    lines = [
        f"- Plant (paper, section 4): D = {p.D:g}, M = {p.M:g}, B = {p.B:g}, Km = {p.Km:g}, "
        f"H = {p.H:g}, N = {p.N:g}, hence D0 = {p.D0:g}, B0 = {p.B0:g}, N0 = {p.N0:g}, "
        f"M0 = {p.M0:g}, Km0 = {p.Km0:g}, H0 = {p.H0:g}.",
    ]
    if ii_g:
        lines.append(
            f"- I&I gains: delta = {ii_g['delta']:g}, k1 = {ii_g['k1']:g}, k2 = {ii_g['k2']:g} "
            "(beta = (k1 x1^3, k2 x2^3, 0), as in the paper)."
        )
    if bs_g:
        lines.append(
            f"- Backstepping gains (the paper gives none; our choice): c = {tuple(bs_g['c'])}, "
            f"Gamma = diag{tuple(bs_g['gamma'])}, theta3_min = {bs_g['theta3_min']:g}."
        )
    if ext_g:
        lines.append(
            "- Gains of the theta3-adaptive I&I law (beyond the paper; chosen by measurement): "
            + ", ".join(f"{k} = {v:g}" for k, v in ext_g.items())
            + "."
        )
    lines.append(
        f"- Integrator: {st['method']}, rtol = {st['rtol']:g}, atol = {st['atol']:g}, at most "
        f"{st['max_steps']} steps; a run fails (and its escape time is recorded) when a state "
        f"exceeds {st['diverge_above']:g} in magnitude."
    )
    lines.append(
        f"- Settling time: the last time |x1| is outside the band {st['settling_band']}, "
        "undefined if the run fails or ends outside the band. Overshoot: the largest excursion "
        "of x1 past 0, relative to |x1(0)|. IAE, ISE and control energy are integrals over the "
        "run; the final estimation error is |estimate - theta| at the end of the run "
        "(estimate = theta_hat + beta(x) for I&I, theta_hat for backstepping)."
    )
    return lines


def _ii_ext_lines(metrics: Mapping[str, Any]) -> list[str]:
    if not any("ii_ext" in sc["runs"] for sc in metrics["scenarios"].values()):
        return []
    return [
        "## Beyond the paper: an I&I law that adapts theta3 (`ii_ext`)",
        "",
        "The paper's I&I law never adapts theta3: its regressor M0 x3^2 u contains the input, "
        "so no adjustment function beta3(x) can follow it, and with theta_hat3(0) != theta3 the "
        "law cancels the motor terms with the wrong gain. `ii_ext` makes the input a state, "
        "x4 = u, with the controller's output v = u'. Then theta3's regressor "
        "phi3 = M0 x3^2 x4 is a function of the state, and with beta3 = gamma3 M0 x3^3 x4 / 3 "
        "and the estimator th3_hat' = -gamma3 phi3 f3_hat - (gamma3 M0 x3^3 / 3) v the "
        "estimation error z3 = th3_hat + beta3 - theta3 obeys z3' = -gamma3 phi3^2 z3 whatever "
        "v is, as z1 and z2 do under the paper's design. The desired input alpha is the re-"
        "derived I&I law with the estimate vartheta3 for theta_hat3 and a nonlinear damping "
        "term; one backstepping step steers e4 = x4 - alpha to zero.",
        "",
        "What is guaranteed (proved symbolically in the test suite and checked on the "
        "simulator at random states): U = zeta^2/2 + e4^2/2 + sum(p_i z_i^2)/2 has "
        "U' <= -(delta/2) zeta^2 - c4 e4^2 at every state, so every |z_i| is non-increasing, "
        "zeta and e4 tend to zero, and the estimate of theta3 stays between theta3 and its "
        "initial value (the input gain 1 + vartheta3 x3^2 stays >= 1 when theta3 >= 0 and "
        "vartheta3(0) >= 0). What is not: x1 has no control of its own "
        "(x1' = x2 + theta1 x1^2 + ...), so, as in the paper, its guarantee is local.",
        "",
    ]


def _pendulum_lines(metrics: Mapping[str, Any]) -> list[str]:
    tp = metrics.get("ii_target_pendulum")
    if not tp or tp["damped_period"] is None:
        return []
    a = metrics["scenarios"].get("A", {}).get("runs", {})
    sims = ", ".join(
        f"{c} {_fmt_pct(a[c]['overshoot'])} % and {_fmt_time(a[c]['settling_time'])} s"
        for c in II_CONTROLLERS
        if c in a
    )
    return [
        "## Why the I&I response oscillates",
        "",
        "The I&I design makes the torque follow the manifold on which the arm obeys the "
        "target system (3.1), the uncontrolled damped pendulum xi1'' = -N0 sin(xi1) - B0 xi1'. "
        f"Linearised, it has natural frequency {tp['natural_frequency']:.3g} rad/s and damping "
        f"ratio {tp['damping_ratio']:.3g}: a damped period of {tp['damped_period']:.3g} s, an "
        f"overshoot of {_fmt_pct(tp['overshoot'])} % and a 2 % settling time of "
        f"{tp['settling_time_2pct']:.3g} s. The simulated I&I runs of scenario A show "
        f"{sims} (overshoot and settling time). Backstepping instead imposes its own error "
        "dynamics (gains c1, c2, c3) on z1 = x1, z2, z3"
        + (
            f": overshoot {_fmt_pct(a['bs']['overshoot'])} %, settling time "
            f"{_fmt_time(a['bs']['settling_time'])} s."
            if "bs" in a
            else "."
        ),
        "",
    ]


def render_report(metrics: Mapping[str, Any]) -> str:
    """``report.md`` from the content of ``metrics.json``."""
    out = [
        "# Reproduction of the paper's simulation study",
        "",
        "Wang, Jiang, Liu, Cao, *Adaptive stable control of manipulator system based on "
        "immersion and invariance*, Mathematical Modelling and Analysis 23(3), 2018, section 4, "
        f"re-run by `ii-manip reproduce` (ii_manip {metrics['ii_manip_version']}).",
        "",
        "Controllers: `ii_paper` is the I&I law exactly as printed in the paper, `ii` the "
        "re-derived I&I law (the printed one drops a term), `bs` adaptive backstepping with "
        "tuning functions, which the paper compares against but does not write down; "
        "`ii_ext`, beyond the paper, an I&I law that also adapts theta3 (see its section "
        "below). The differences between the paper and this simulator are listed in "
        "`docs/errata.md`.",
        "",
        "## Settings",
        "",
        *_settings_lines(metrics),
        "",
    ]
    for key, sc in metrics["scenarios"].items():
        out += [
            f"## Scenario {key}: {sc['title']}",
            "",
            sc["description"],
            "",
            markdown_table(METRIC_HEADERS, [metric_row(c, r) for c, r in sc["runs"].items()]),
            "",
        ]
    out += [
        "## The paper's claims beside this simulation",
        "",
        "The claims are those of the paper's section 4; scenario A stands in for the "
        "paper's Figures 2 and 3, whose parameters and initial conditions the paper does not "
        "give.",
        "",
        markdown_table(
            ("the paper says", "this simulation shows", "verdict"),
            [(c["paper"], c["shows"], f"**{c['verdict']}**") for c in metrics["claims"]],
        ),
        "",
        "How each verdict is computed:",
        "",
        *[f"- {c['paper']} {c['rule'][0].upper()}{c['rule'][1:]}" for c in metrics["claims"]],
        "",
        *_pendulum_lines(metrics),
        *_ii_ext_lines(metrics),
        *robustness.report_lines(metrics.get("robustness")),
        "## Figures",
        "",
        f"![Scenario A: states]({FIGURE_FILES['states']})",
        "",
        f"![Scenario A: parameter estimates]({FIGURE_FILES['estimates']})",
        "",
        f"![Scenario B: unknown theta3]({FIGURE_FILES['escape']})",
        "",
    ]
    return "\n".join(out)


# ----------------------------------------------------------------------------------------------
# Figures


def series_of(traj: Any, controller: str) -> Any:
    """A :class:`ii_manip.plots.Series` of one trajectory."""
    from ii_manip.plots import Series

    failed = im.Status(int(traj.status)) != im.Status.OK
    settling = float(traj.settling_time)
    state_final = np.asarray(traj.state_final, dtype=float)
    return Series(
        key=controller,
        label=CONTROLLER_LABELS.get(controller, controller),
        t=np.asarray(traj.t, dtype=float),
        states=np.asarray(traj.states, dtype=float),
        estimates=parameter_estimates(traj.states, controller),
        u=np.asarray(traj.u, dtype=float),
        settling_time=settling if math.isfinite(settling) else None,
        escape_time=float(traj.t_reached) if failed else None,
        final_state=state_final if failed else None,
        final_estimates=parameter_estimates(state_final, controller) if failed else None,
    )


def settling_band(scenario: Scenario) -> float:
    """Half-width of the settling band of x1 [rad] (model specification, section 6)."""
    return max(0.02 * abs(scenario.x0[0]), 1e-3)


def make_figures(
    results: Mapping[str, Mapping[str, Any]], out_dir: Path, scenarios: Sequence[Scenario]
) -> list[Path]:
    """Write the three figures; return their paths."""
    from ii_manip import plots

    def nice(text: str) -> str:
        return text.replace("theta3", r"$\theta_3$")

    by_key = {s.key: s for s in scenarios}
    a, b = by_key["A"], by_key["B"]
    series_a = [series_of(t, c) for c, t in results["A"].items()]
    series_b = [series_of(t, c) for c, t in results["B"].items()]
    figures = {
        FIGURE_FILES["states"]: plots.figure_states(
            series_a,
            f"Scenario A ({nice(a.title)}): state response (cf. the paper's Figure 2)",
            band=settling_band(a),
            t_final=a.t_final,
        ),
        FIGURE_FILES["estimates"]: plots.figure_estimates(
            series_a,
            a.theta,
            f"Scenario A ({nice(a.title)}): parameter estimates (cf. the paper's Figure 3)\n"
            r"I&I: $\hat\theta + \beta(x)$, backstepping: $\hat\theta$",
            t_final=a.t_final,
        ),
        FIGURE_FILES["escape"]: plots.figure_escape(
            series_b,
            b.theta,
            f"Scenario B ({nice(b.title)}): "
            + r"$\hat\theta(0) = $"
            + f"({', '.join(f'{v:g}' for v in b.theta_hat0)}), "
            + r"$\theta = $"
            + f"({', '.join(f'{v:g}' for v in b.theta)})",
            t_final=b.t_final,
        ),
    }
    return plots.figures_to_files(figures, out_dir)


# ----------------------------------------------------------------------------------------------
# The whole reproduction and its command


def run_all(
    scenarios: Sequence[Scenario] = SCENARIOS, solver: SolverSettings = SOLVER
) -> dict[str, dict[str, Any]]:
    """{scenario key: {controller: Trajectory}} for every scenario and controller."""
    return {s.key: run_scenario(s, im.CONTROLLERS, solver) for s in scenarios}


def reproduce(
    out_dir: Path | str,
    solver: SolverSettings = SOLVER,
    robustness_n: int = robustness.DEFAULT_N,
    progress: bool = False,
) -> tuple[dict, list[Path]]:
    """Run everything and write figures, ``metrics.json`` and ``report.md`` into `out_dir`.

    `robustness_n` is the number of samples per cell of the robustness study (0: no study);
    `progress` prints a line per finished cell of it on stderr.

    Returns
    -------
    metrics : dict
        The content of ``metrics.json``.
    paths : list of Path
        The files written.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results = run_all(SCENARIOS, solver)
    metrics = build_metrics(results, SCENARIOS, solver)
    paths = make_figures(results, out_dir, SCENARIOS)
    if robustness_n:
        metrics["robustness"] = robustness.run_study(robustness_n, progress=progress)
        paths.append(robustness.make_figure(metrics["robustness"], out_dir))
    metrics_path = out_dir / METRICS_FILE
    # allow_nan=False: every NaN must already be None, so the file is strict JSON.
    metrics_path.write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    report_path = out_dir / REPORT_FILE
    report_path.write_text(render_report(metrics))
    return metrics, [*paths, metrics_path, report_path]


def summary(metrics: Mapping[str, Any]) -> str:
    """The short terminal summary: status and key metrics per run, then the verdicts."""
    headers = ("scenario", "controller", "status", "escape [s]", "settling [s]", "overshoot [%]")
    headers += ("final est. error",)
    rows = []
    for key, sc in metrics["scenarios"].items():
        for c, r in sc["runs"].items():
            rows.append(
                [
                    key,
                    c,
                    r["status"],
                    "-" if r["escape_time"] is None else f"{r['escape_time']:.3f}",
                    _fmt_time(r["settling_time"]),
                    _fmt_pct(r["overshoot"]),
                    _fmt_num(r["est_error"], 4),
                ]
            )
    claims = [(c["verdict"], c["paper"]) for c in metrics["claims"]]
    text = (
        text_table(headers, rows)
        + "\n\nThe paper's claims:\n"
        + text_table(("verdict", "claim"), claims)
    )
    study = robustness.summary_text(metrics.get("robustness"))
    return text + ("\n\n" + study if study else "")


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``reproduce`` subcommand."""
    parser = subparsers.add_parser(
        "reproduce",
        help="re-run the paper's simulation study: figures, metrics.json, report.md",
        description=(
            "Run the reference scenarios A (theta3 known) and B (theta3 unknown) under the "
            f"controllers {', '.join(im.CONTROLLERS)} at tight tolerance; write the figures "
            f"({', '.join(FIGURE_FILES.values())}), {METRICS_FILE} and {REPORT_FILE}, which "
            "sets each claim of the paper's section 4 beside the simulated numbers."
        ),
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        default=Path("results"),
        help="directory to write into, created if needed (default: %(default)s)",
    )
    parser.add_argument(
        "--robustness-n",
        metavar="N",
        type=robustness.sample_count,
        default=robustness.DEFAULT_N,
        help="samples per cell of the robustness study (condition x theta3 known/unknown); "
        "0 skips it (default: %(default)s)",
    )
    return parser


def run(args: argparse.Namespace) -> int:
    """Execute ``reproduce``; return the exit code."""
    metrics, paths = reproduce(args.out, robustness_n=args.robustness_n, progress=True)
    print(summary(metrics))
    print("\nWrote:")
    for path in paths:
        print(f"  {path}")
    return 0
