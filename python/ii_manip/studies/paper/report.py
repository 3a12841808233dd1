"""The paper part of ``report.md`` and of the terminal summary: the metric tables, the
settings, the claims beside the numbers, and the sections on the I&I oscillation and on
"ii_ext"."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ...controllers import REGISTRY
from ...formatting import markdown_table, num, percent, seconds, text_table
from ...params import BSGains, IIExtGains, IIGains, PlantParams
from .claims import II_CONTROLLERS

__all__ = [
    "METRIC_HEADERS",
    "metric_row",
    "metrics_text_table",
    "settings_lines",
    "scenario_lines",
    "claims_lines",
    "pendulum_lines",
    "ii_ext_lines",
    "summary_rows",
]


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
        seconds(rec["settling_time"]),
        percent(rec["overshoot"]),
        num(rec["iae"], 4),
        num(rec["ise"], 4),
        num(rec["u_energy"], 4),
        num(rec["u_peak"], 4),
        num(rec["est_error"], 4),
        str(rec["n_steps"]),
    ]


def metrics_text_table(runs: Mapping[str, Mapping[str, Any]]) -> str:
    """Plain-text metrics table of one scenario: {controller: record}."""
    return text_table(METRIC_HEADERS, [metric_row(c, r) for c, r in runs.items()])


def settings_lines(metrics: Mapping[str, Any]) -> list[str]:
    st = metrics["settings"]
    p = PlantParams(**st["plant"])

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

    ii_g = recorded(IIGains)
    bs_g = recorded(BSGains)
    ext_g = recorded(IIExtGains)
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


def ii_ext_lines(metrics: Mapping[str, Any]) -> list[str]:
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


def pendulum_lines(metrics: Mapping[str, Any]) -> list[str]:
    tp = metrics.get("ii_target_pendulum")
    if not tp or tp["damped_period"] is None:
        return []
    a = metrics["scenarios"].get("A", {}).get("runs", {})
    sims = ", ".join(
        f"{c} {percent(a[c]['overshoot'])} % and {seconds(a[c]['settling_time'])} s"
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
        f"overshoot of {percent(tp['overshoot'])} % and a 2 % settling time of "
        f"{tp['settling_time_2pct']:.3g} s. The simulated I&I runs of scenario A show "
        f"{sims} (overshoot and settling time). Backstepping instead imposes its own error "
        "dynamics (gains c1, c2, c3) on z1 = x1, z2, z3"
        + (
            f": overshoot {percent(a['bs']['overshoot'])} %, settling time "
            f"{seconds(a['bs']['settling_time'])} s."
            if "bs" in a
            else "."
        ),
        "",
    ]


def scenario_lines(metrics: Mapping[str, Any]) -> list[str]:
    """A section per scenario: its description and its metric table."""
    out: list[str] = []
    for key, sc in metrics["scenarios"].items():
        out += [
            f"## Scenario {key}: {sc['title']}",
            "",
            sc["description"],
            "",
            markdown_table(METRIC_HEADERS, [metric_row(c, r) for c, r in sc["runs"].items()]),
            "",
        ]
    return out


def claims_lines(metrics: Mapping[str, Any]) -> list[str]:
    """The paper's claims beside this simulation, and how each verdict is computed."""
    return [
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
    ]


def summary_rows(metrics: Mapping[str, Any]) -> list[list[str]]:
    """Rows of the terminal summary: status and key metrics per scenario and controller."""
    rows = []
    for key, sc in metrics["scenarios"].items():
        for c, r in sc["runs"].items():
            rows.append(
                [
                    key,
                    c,
                    r["status"],
                    "-" if r["escape_time"] is None else f"{r['escape_time']:.3f}",
                    seconds(r["settling_time"]),
                    percent(r["overshoot"]),
                    num(r["est_error"], 4),
                ]
            )
    return rows
