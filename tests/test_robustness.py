"""Tests of the robustness study of ``ii-manip reproduce`` (:mod:`ii_manip.robustness`).

The statistics are checked against independent computations (SciPy's Wilson interval, counts
made here from the status codes), the verdict rule on constructed records, and a small run of
the whole study against direct sweeps of the same configurations: the same success counts,
and the same draws of theta and x0 in every condition (the comparison is paired).
"""

from __future__ import annotations

import contextlib
import io
import json

import ii_manip as im
import numpy as np
import pytest
from ii_manip.cli import main
from ii_manip.cli import reproduce as reproduce_command
from ii_manip.controllers import REGISTRY
from ii_manip.studies import reproduce, robustness
from ii_manip.sweep import Uniform
from matplotlib import image as mpimg
from matplotlib.colors import to_rgb
from scipy.stats import binomtest

#: Samples per cell of the small study run here.
N_SMALL = 24
#: The entries' keys, in the study's order.
KEYS = [e.key for e in robustness.ENTRIES]

#: What each condition must add to a sweep (the study's documented configuration).
EXPECTED_OPTIONS = {
    "ideal": {},
    "u12": {"u_max": 12.0},
    "u5": {"u_max": 5.0},
    "mismatch": {"plant_factor": Uniform((0.9,) * 6, (1.1,) * 6)},
    "load": {"disturbance": (1.0, 0.5, 2.0)},
    "load_const": {"disturbance": (1.0, 0.0, 0.0)},
    "all": {
        "u_max": 12.0,
        "plant_factor": Uniform((0.9,) * 6, (1.1,) * 6),
        "disturbance": (1.0, 0.5, 2.0),
    },
}
THETA_HAT0 = {"known": "theta3_known", "unknown": "zero"}


@pytest.fixture(scope="module")
def study() -> dict:
    return robustness.run_study(N_SMALL)


# ----------------------------------------------------------------------------------------------
# Records and their statistics


def _fake_out(status, settling, x1_final, u_peak):
    status = np.asarray(status, dtype=np.int8)
    state_final = np.zeros((status.size, 6))
    state_final[:, 0] = x1_final
    return {
        "status": status,
        "settling_time": np.asarray(settling, dtype=float),
        "state_final": state_final,
        "u_peak": np.asarray(u_peak, dtype=float),
    }


@pytest.mark.parametrize(("ok", "n"), [(0, 7), (7, 7), (3, 10), (9_871, 10_000), (1, 2)])
def test_record_counts_and_wilson_interval(ok, n):
    rng = np.random.default_rng(ok + 13 * n)
    status = np.zeros(n, dtype=np.int8)
    fail = rng.choice(n, size=n - ok, replace=False)
    status[fail] = rng.choice([1, 3, 4], size=fail.size)
    settling = np.where(status == 0, rng.uniform(1, 9, n), np.nan)
    settling[: n // 3] = np.nan  # some successful runs that do not settle
    x1 = rng.normal(size=n) * rng.choice([1.0, 1e-2, 1e-4], size=n)
    u_peak = rng.uniform(0.0, 20.0, n)
    x0 = np.c_[rng.uniform(-1.0, 1.0, n), np.zeros((n, 2))]
    rec = robustness.record_of(_fake_out(status, settling, x1, u_peak), x0)
    assert rec["n"] == n and rec["ok"] == ok
    assert rec["success_rate"] == ok / n
    ci = binomtest(ok, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert rec["ci_low"] == pytest.approx(ci.low, abs=1e-12)
    assert rec["ci_high"] == pytest.approx(ci.high, abs=1e-12)
    assert rec["ci_low"] <= rec["success_rate"] <= rec["ci_high"]
    assert rec["settled"] == int(np.sum((status == 0) & np.isfinite(settling)))
    # regulated: OK and |x1(t_final)| <= max(0.02 |x1(0)|, 1e-3), counted here by hand
    regulated = sum(
        1 for i in range(n) if status[i] == 0 and abs(x1[i]) <= max(0.02 * abs(x0[i, 0]), 1e-3)
    )
    assert rec["regulated"] == regulated and rec["regulated_rate"] == regulated / n
    ci = binomtest(regulated, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert rec["regulated_low"] == pytest.approx(ci.low, abs=1e-12)
    assert rec["regulated_high"] == pytest.approx(ci.high, abs=1e-12)
    assert rec["failures"]["DIVERGED"] == int(np.sum(status == 1))
    assert rec["failures"]["MAX_STEPS"] == int(np.sum(status == 3))
    assert sum(rec["failures"].values()) == n - ok
    if ok:
        assert rec["x1_final_median"] == pytest.approx(np.median(np.abs(x1[status == 0])))
        assert rec["u_peak_median"] == pytest.approx(np.median(u_peak[status == 0]))
    else:
        assert rec["x1_final_median"] is None and rec["u_peak_median"] is None


def test_intervals_shrink_like_one_over_root_n():
    widths = []
    for n in (100, 10_000):
        rec = robustness.record_of(
            _fake_out([0] * (n // 2) + [1] * (n // 2), [1.0] * n, [0.0] * n, [1.0] * n),
            np.zeros((n, 3)),
        )
        widths.append(rec["ci_high"] - rec["ci_low"])
    assert widths[0] / widths[1] == pytest.approx(10.0, rel=0.02)


# ----------------------------------------------------------------------------------------------
# The verdict rule


def _rec(low: float, high: float, reg: tuple[float, float] | None = None) -> dict:
    reg_low, reg_high = (low, high) if reg is None else reg
    return {
        "ci_low": low,
        "ci_high": high,
        "success_rate": (low + high) / 2,
        "regulated_low": reg_low,
        "regulated_high": reg_high,
        "regulated_rate": (reg_low + reg_high) / 2,
    }


@pytest.mark.parametrize(
    ("law", "bs", "expected"),
    [
        ((0.90, 0.95), (0.50, 0.60), "holds"),
        ((0.50, 0.60), (0.90, 0.95), "does not hold"),
        ((0.50, 0.70), (0.65, 0.80), "undecided"),
        ((0.60, 0.70), (0.50, 0.60), "undecided"),  # touching intervals overlap
        ((0.9963, 1.0), (0.9963, 1.0), "undecided"),
    ],
)
def test_compare_uses_the_intervals(law, bs, expected):
    assert robustness.compare(_rec(*law), _rec(*bs)) == expected


@pytest.mark.parametrize(
    ("verdicts", "expected"),
    [
        (["holds", "holds", "undecided", "holds"], "holds"),
        (["undecided", "does not hold"], "does not hold"),
        (["holds", "does not hold", "undecided"], "partly"),
        (["undecided", "undecided"], "undecided"),
        ([], "undecided"),
    ],
)
def test_combine(verdicts, expected):
    assert robustness.comparisons(verdicts) == expected


def _constructed_study(intervals: dict) -> dict:
    """A study dict whose records have the given intervals {cond: {mode: {ctrl: (lo, hi)}}}."""
    cells = {
        cond: {
            mode: {"controllers": {c: {**_rec(*iv), "n": 100} for c, iv in recs.items()}}
            for mode, recs in by_mode.items()
        }
        for cond, by_mode in intervals.items()
    }
    return {
        "conditions": [{"key": k, "title": f"title of {k}"} for k in intervals],
        "modes": [{"key": m, "title": f"theta3 {m}"} for m in ("known", "unknown")],
        "cells": cells,
    }


def test_evaluate_judges_every_condition_from_its_numbers():
    hi, mid, lo = (0.9, 0.95), (0.6, 0.7), (0.1, 0.2)
    study = _constructed_study(
        {
            # bs better with theta3 unknown, tie with theta3 known -> does not hold
            "a": {
                "known": {"ii": hi, "ii_paper": hi, "bs": hi, "ii_ext": lo},
                "unknown": {"ii": mid, "ii_paper": lo, "bs": hi, "ii_ext": hi},
            },
            # both laws above bs in one mode, ties in the other -> holds
            "b": {
                "known": {"ii": hi, "ii_paper": hi, "bs": lo, "ii_ext": lo},
                "unknown": {"ii": mid, "ii_paper": mid, "bs": mid, "ii_ext": lo},
            },
            # one law above, one below -> partly
            "c": {
                "known": {"ii": hi, "ii_paper": lo, "bs": mid, "ii_ext": hi},
                "unknown": {"ii": mid, "ii_paper": mid, "bs": mid, "ii_ext": hi},
            },
            # overlaps only -> undecided (ii_ext's lead does not count: not the paper's law)
            "d": {
                "known": {"ii": mid, "ii_paper": mid, "bs": mid, "ii_ext": hi},
                "unknown": {"ii": mid, "ii_paper": mid, "bs": mid, "ii_ext": hi},
            },
        }
    )
    claims = {c["condition"]: c for c in robustness.evaluate(study)}
    assert {k: c["verdict"] for k, c in claims.items()} == {
        "a": "does not hold",
        "b": "holds",
        "c": "partly",
        "d": "undecided",
    }
    assert claims["a"]["comparisons"] == {
        "known": {"ii_paper": "undecided", "ii": "undecided"},
        "unknown": {"ii_paper": "does not hold", "ii": "does not hold"},
    }
    assert "title of b" in claims["b"]["paper"]
    assert "65.00 % [60.00, 70.00]" in claims["b"]["shows"]
    # here every regulated share equals the success rate: the same verdicts
    assert all(c["verdict_regulated"] == c["verdict"] for c in claims.values())


def test_evaluate_judges_regulation_on_its_own_intervals():
    """Every law survives as often as bs, but only bs regulates (a load torque): the claim
    is undecided on survival and does not hold on regulation."""
    same, good, bad = (0.9, 0.95), (0.8, 0.9), (0.0, 0.05)
    cells = {
        "load": {
            mode: {
                "controllers": {
                    "ii": {**_rec(*same, reg=bad), "n": 100},
                    "ii_paper": {**_rec(*same, reg=bad), "n": 100},
                    "bs": {**_rec(*same, reg=good), "n": 100},
                }
            }
            for mode in ("known", "unknown")
        }
    }
    study = {
        "conditions": [{"key": "load", "title": "load"}],
        "modes": [{"key": m, "title": m} for m in ("known", "unknown")],
        "cells": cells,
    }
    (claim,) = robustness.evaluate(study)
    assert claim["verdict"] == "undecided"
    assert claim["verdict_regulated"] == "does not hold"
    assert claim["comparisons_regulated"]["known"] == {
        "ii_paper": "does not hold",
        "ii": "does not hold",
    }


# ----------------------------------------------------------------------------------------------
# The study, run small


def test_conditions_are_the_documented_ones():
    assert {c.key: dict(c.options) for c in robustness.CONDITIONS} == EXPECTED_OPTIONS
    assert {m[0]: m[1] for m in robustness.MODES} == THETA_HAT0


def test_entries_are_the_laws_and_the_remedies():
    """Every law of the registry with its default gains, and "ii_ext" without anti-windup
    beside it; keys unique, each entry's gains of its law's class."""
    assert len(set(KEYS)) == len(KEYS)
    defaults = {e.controller for e in robustness.ENTRIES if e.gains is None}
    assert defaults == set(im.CONTROLLERS)
    for e in robustness.ENTRIES:
        if e.gains is not None:
            assert isinstance(e.gains, REGISTRY[e.controller].gains), e.key
    windup = robustness.entry_of("ii_ext_windup")
    assert windup.controller == "ii_ext" and windup.gains == im.IIExtGains(anti_windup=False)
    assert KEYS.index("ii_ext_windup") + 1 == KEYS.index("ii_ext")  # side by side
    # each law that can estimate a load, beside its load-estimating entry
    for law in ("ii", "bs", "ii_ext"):
        e = robustness.entry_of(f"{law}_load")
        assert e.controller == law and KEYS.index(e.key) == KEYS.index(law) + 1
        load = getattr(e.gains, "k_load", None) or getattr(e.gains, "gamma_load", None)
        assert load is not None and load > 0
    with pytest.raises(ValueError, match="unknown 'nope'"):
        robustness.entry_of("nope")


def test_study_has_every_condition_mode_and_controller(study):
    assert study["settings"]["n_per_cell"] == N_SMALL
    assert list(study["cells"]) == list(EXPECTED_OPTIONS)
    for by_mode in study["cells"].values():
        assert set(by_mode) == set(THETA_HAT0)
        for cell in by_mode.values():
            assert list(cell["controllers"]) == KEYS
            for rec in cell["controllers"].values():
                assert rec["n"] == N_SMALL
    assert [c["condition"] for c in study["claims"]] == list(EXPECTED_OPTIONS)
    # strict JSON, as metrics.json needs
    json.dumps(study, allow_nan=False)
    assert study["elapsed_s"] > 0.0


def test_study_tables_show_every_cell(study):
    for rows in (robustness.success_rows(study), robustness.regulated_rows(study)):
        assert len(rows) == len(EXPECTED_OPTIONS) * len(THETA_HAT0)
        for row in rows:
            assert len(row) == 2 + len(KEYS) + 1
    section = "\n".join(robustness.report_lines(study))
    for cond in study["conditions"]:
        assert cond["title"].replace("|", "\\|") in section
    for c in KEYS:
        assert f"| {c} " in section
        assert f"- `{c}`: " in section
    assert "anti_windup=False" in section
    for claim in study["claims"]:
        assert f"**{claim['verdict']}**" in section
        assert f"**{claim['verdict_regulated']}**" in section
    text = robustness.summary_text(study)
    assert f"{study['elapsed_s']:.1f} s" in text
    for c in KEYS:
        assert c in text


def test_study_counts_equal_direct_sweeps_with_the_same_draws(study):
    draws = None
    for cond, options in EXPECTED_OPTIONS.items():
        for mode, theta_hat0 in THETA_HAT0.items():
            cell = study["cells"][cond][mode]
            outs = {}
            for e in robustness.ENTRIES:
                floor = robustness.STEP_FLOOR.get(e.controller)
                direct = im.sweep(
                    N_SMALL,
                    controllers=(e.controller,),
                    theta_hat0=theta_hat0,
                    seed=robustness.SEED,
                    progress=False,
                    gains=e.gains,
                    **({} if floor is None else {"min_step": floor}),
                    **options,
                )
                # Every cell and entry sees the same theta and x0: the comparison is paired.
                if draws is None:
                    draws = (direct.theta.copy(), direct.x0.copy())
                np.testing.assert_array_equal(direct.theta, draws[0])
                np.testing.assert_array_equal(direct.x0, draws[1])
                out = direct.outputs[e.controller]
                outs[e.key] = out
                status = out["status"]
                rec = cell["controllers"][e.key]
                ok = status == 0
                assert rec["ok"] == int(np.sum(ok)), (cond, mode, e.key)
                assert rec["settled"] == int(np.sum(ok & np.isfinite(out["settling_time"])))
                band = np.maximum(0.02 * np.abs(direct.x0[:, 0]), 1e-3)
                regulated = ok & (np.abs(out["state_final"][:, 0]) <= band)
                assert rec["regulated"] == int(np.sum(regulated)), (cond, mode, e.key)
            ok_bs = outs["bs"]["status"] == 0
            for c, pair in cell["paired_vs_bs"].items():
                ok_c = outs[c]["status"] == 0
                assert pair == {
                    "only_first": int(np.sum(ok_c & ~ok_bs)),
                    "only_second": int(np.sum(ok_bs & ~ok_c)),
                }


@pytest.mark.parametrize("key", ["u12", "u5", "all"])
def test_the_step_floor_changes_no_success_of_the_laws_it_applies_to(key):
    """The floor only shortens runs that fail anyway: with and without it the same samples
    succeed, for every entry of a law with a floor (under a voltage limit the unaware
    "ii_ext"'s wind-up escapes, which the floor ends at once as STEP_TOO_SMALL instead of
    letting them run into the step budget)."""
    cond = next(c for c in robustness.CONDITIONS if c.key == key)
    for e in robustness.ENTRIES:
        floor = robustness.STEP_FLOOR.get(e.controller)
        if floor is None:
            continue
        for theta_hat0 in THETA_HAT0.values():
            runs = [
                im.sweep(
                    48,
                    controllers=(e.controller,),
                    theta_hat0=theta_hat0,
                    seed=robustness.SEED,
                    progress=False,
                    gains=e.gains,
                    **dict(cond.options),
                    **extra,
                ).outputs[e.controller]["status"]
                for extra in ({}, {"min_step": floor})
            ]
            np.testing.assert_array_equal(runs[0] == 0, runs[1] == 0, err_msg=e.key)
            if e.key == "ii_ext_windup":
                assert np.any(runs[0] != 0), "no failing run to shorten"
                assert np.any(runs[1] == int(im.Status.STEP_TOO_SMALL))


def test_study_verdicts_follow_from_its_records(study):
    assert robustness.evaluate(study) == study["claims"]
    for claim in study["claims"]:
        recs = study["cells"][claim["condition"]]
        for mode, per_law in claim["comparisons"].items():
            bs = recs[mode]["controllers"]["bs"]
            for law, verdict in per_law.items():
                rec = recs[mode]["controllers"][law]
                if rec["ci_low"] > bs["ci_high"]:
                    assert verdict == "holds"
                elif rec["ci_high"] < bs["ci_low"]:
                    assert verdict == "does not hold"
                else:
                    assert verdict == "undecided"


def test_figure_is_written_with_every_controller(study, tmp_path):
    path = robustness.make_figure(study, tmp_path)
    assert path == tmp_path / robustness.FIGURE_FILE
    img = mpimg.imread(path)
    assert img.shape[:2] == (800, 1200)
    rgb = (img[..., :3] * 255.0).reshape(-1, 3)
    for c in (k for k in KEYS if k in REGISTRY):
        colour = 255.0 * np.array(to_rgb(REGISTRY[c].style["color"]))
        hits = np.all(np.abs(rgb - colour) <= 6, axis=1).sum()
        # markers and error bars of six conditions in two panels; a legend entry alone ~60
        assert hits > 300, (c, hits)


# ----------------------------------------------------------------------------------------------
# The hook in ii-manip reproduce


def test_reproduce_default_runs_the_study_s_default_samples_per_cell():
    import argparse

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    reproduce_command.add_parser(sub)
    assert parser.parse_args(["reproduce"]).robustness_n == robustness.DEFAULT_N
    assert robustness.DEFAULT_N >= 500
    assert parser.parse_args(["reproduce", "--robustness-n", "0"]).robustness_n == 0
    with pytest.raises(SystemExit), contextlib.redirect_stderr(io.StringIO()):
        parser.parse_args(["reproduce", "--robustness-n", "-1"])


def test_reproduce_writes_the_study(tmp_path):
    out = tmp_path / "results"
    printed, progress = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(progress):
        assert main(["reproduce", "--out", str(out), "--robustness-n", "8"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    st = metrics["robustness"]
    assert st["settings"]["n_per_cell"] == 8
    assert (out / robustness.FIGURE_FILE).is_file()
    assert str(out / robustness.FIGURE_FILE) in printed.getvalue()
    report = (out / "report.md").read_text()
    assert "## Stability under stress" in report
    assert f"]({robustness.FIGURE_FILE})" in report
    for claim in st["claims"]:
        assert claim["paper"] in printed.getvalue()
    assert "samples per cell" in printed.getvalue()
    # one progress line per cell
    assert progress.getvalue().count("robustness: ") == len(EXPECTED_OPTIONS) * 2
    # the paper's claims are untouched by the study
    assert all(not c["key"].startswith("ii_improves_stability_") for c in metrics["claims"])


def test_reproduce_without_the_study(tmp_path):
    metrics, paths = reproduce.reproduce(tmp_path, robustness_n=0)
    assert "robustness" not in metrics
    assert not (tmp_path / robustness.FIGURE_FILE).exists()
    assert "Stability under stress" not in (tmp_path / "report.md").read_text()
