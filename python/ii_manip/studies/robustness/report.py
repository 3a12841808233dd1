"""The robustness study's section of ``report.md``, its terminal summary and its figure."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ...formatting import markdown_table, num, percent, text_table
from .conditions import FIGURE_FILE
from .verdict import rate, regulated_rate

__all__ = [
    "success_rows",
    "regulated_rows",
    "detail_rows",
    "report_lines",
    "summary_text",
    "make_figure",
]


def _controllers(study: Mapping[str, Any]) -> list[str]:
    return list(study["settings"]["controllers"])


def _gains_text(gains: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in gains.items())


def _rate_rows(study: Mapping[str, Any], regulated: bool) -> list[list[str]]:
    titles = {c["key"]: c["title"] for c in study["conditions"]}
    mode_titles = {m["key"]: m["title"] for m in study["modes"]}
    which = "comparisons_regulated" if regulated else "comparisons"
    verdicts = {c["condition"]: c.get(which, {}) for c in study["claims"]}
    fmt = regulated_rate if regulated else rate
    rows = []
    for cond, by_mode in study["cells"].items():
        for mode, cell in by_mode.items():
            recs = cell["controllers"]
            per_law = verdicts.get(cond, {}).get(mode, {})
            rows.append(
                [
                    titles.get(cond, cond),
                    mode_titles.get(mode, mode),
                    *(fmt(recs[c]) for c in _controllers(study)),
                    ", ".join(f"{c}: {v}" for c, v in per_law.items()) or "-",
                ]
            )
    return rows


def success_rows(study: Mapping[str, Any]) -> list[list[str]]:
    """Rows of the success table: condition, theta3 mode, one cell per controller (the share
    that survives, status OK, with its interval), the I&I laws' verdicts against bs."""
    return _rate_rows(study, regulated=False)


def regulated_rows(study: Mapping[str, Any]) -> list[list[str]]:
    """Rows of the regulation table: as :func:`success_rows`, for the regulated share."""
    return _rate_rows(study, regulated=True)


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
                medians = f"{num(r['x1_final_median'])} / {num(r['u_peak_median'])}"
                cells.append(f"{percent(settled)} % / {medians}")
            rows.append([titles.get(cond, cond), mode_titles.get(mode, mode), *cells])
    return rows


def report_lines(study: Mapping[str, Any] | None) -> list[str]:
    """The report's section on the study (empty without a study)."""
    if not study:
        return []
    st = study["settings"]
    ctrls = _controllers(study)
    conditions = [
        f"- `{c['key']}` ({c['title']}): {c['description']}." for c in study["conditions"]
    ]
    entries = [
        f"- `{e['key']}`: {e['description']} (`{e['controller']}`"
        + ("" if not e.get("changed") else f", {_gains_text(e['changed'])}")
        + ")."
        for e in st.get("entries", [])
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
        "The controllers, each remedy beside the law it repairs:",
        "",
        *entries,
        "",
        f"Every cell uses seed {st['seed']}, so all conditions and controllers see the same "
        f"draws of theta and x0. A run survives when it reaches the end: {st['success']}. "
        f"Shares that survive, with their {st['interval']} (ii-manip reproduce took "
        f"{study['elapsed_s']:.1f} s for this study):",
        "",
        markdown_table(("condition", "theta3", *ctrls, "I&I against bs"), success_rows(study)),
        "",
        f"Shares that are regulated, {st.get('regulated', 'regulated')}, with their interval "
        '(what a user means by "it works": a run that survives 0.3 rad off zero is not '
        "regulated):",
        "",
        markdown_table(("condition", "theta3", *ctrls, "I&I against bs"), regulated_rows(study)),
        "",
        "Per controller: settled share (OK and x1 ends inside its band), then over the "
        "successful runs the median |x1(t_final)| [rad] and the median peak |u| the plant "
        "received [V]:",
        "",
        markdown_table(("condition", "theta3", *ctrls), detail_rows(study)),
        "",
        markdown_table(
            ("the paper says", "this study shows", "verdict (survives)", "verdict (regulated)"),
            [
                (
                    c["paper"],
                    c["shows"],
                    f"**{c['verdict']}**",
                    f"**{c.get('verdict_regulated', '-')}**",
                )
                for c in study["claims"]
            ],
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
    ctrls = _controllers(study)
    return (
        f"Stability under stress ({study['settings']['n_per_cell']:,} samples per cell, "
        f"{study['elapsed_s']:.1f} s):\n"
        + "survives (status OK):\n"
        + text_table(("condition", "theta3", *ctrls, "I&I against bs"), success_rows(study))
        + "\n\nregulated (OK and x1 ends within its band):\n"
        + text_table(("condition", "theta3", *ctrls, "I&I against bs"), regulated_rows(study))
        + "\n\n"
        + text_table(
            ("survives", "regulated", "claim"),
            [(c["verdict"], c.get("verdict_regulated", "-"), c["paper"]) for c in study["claims"]],
        )
    )


def make_figure(study: Mapping[str, Any], out_dir: Path | str) -> Path:
    """Success rate with its 95 % Wilson interval per condition and controller, one panel per
    theta3 mode; written as :data:`FIGURE_FILE` into `out_dir`.
    """
    from ...plotting.robustness import figure_success

    ctrls = _controllers(study)
    conds = study["conditions"]
    panels = []
    for mode in study["modes"]:
        recs = {
            c: [study["cells"][cond["key"]][mode["key"]]["controllers"][c] for cond in conds]
            for c in ctrls
        }
        title = f"{mode['title']} (theta_hat(0) = " + (
            "(0, 0, theta3))" if mode["key"] == "known" else "0)"
        )
        panels.append((title, recs))
    title = (
        "Survives (filled) and regulated (hollow) with 95 % Wilson interval, "
        f"{study['settings']['n_per_cell']:,} samples per cell "
        "(theta ~ U[0, 0.3]^3, x1(0) ~ U[-1, 1])"
    )
    path = Path(out_dir) / FIGURE_FILE
    return figure_success(panels, [c["title"] for c in conds], title, path)
