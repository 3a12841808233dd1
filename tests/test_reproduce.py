"""Tests of ``ii-manip reproduce``, the claims it judges, and the behaviour the errata cite.

``reproduce`` runs once per module (a module-scoped fixture) into a temporary directory; the
tests then check its files: every one exists, the PNGs are images of the expected size with the
controllers' curves drawn in them, ``metrics.json`` is strict JSON with every field for every
scenario and controller, and its numbers are exactly those that ``batch_sim`` gives for the
same inputs. The verdicts are re-computed from the records and checked against synthetic
records, so a hard-coded verdict would fail.

The last group checks the physical claims of the errata (``docs/errata.md``) directly with
``batch_sim``: the sign conventions of the plant constants, omega3 = 0, scenario A regulated by
all three controllers, scenario B escaping under both I&I laws and regulated by backstepping.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import io
import json
from pathlib import Path

import ii_manip as im
import numpy as np
import pytest
from ii_manip.cli import main
from ii_manip.controllers import REGISTRY
from ii_manip.scenarios import SCENARIO_A, SCENARIO_B, SCENARIOS
from ii_manip.simulate import default_grid
from ii_manip.studies import paper
from matplotlib import image as mpimg
from states import full_state

FILES = (
    "fig2_states.png",
    "fig3_estimates.png",
    "figB_unknown_theta3.png",
    "metrics.json",
    "report.md",
)
# (height, width) in pixels: 8 x 9 in and 12 x 10 in at 100 dpi.
PNG_SIZES = {
    "fig2_states.png": (900, 800),
    "fig3_estimates.png": (900, 800),
    "figB_unknown_theta3.png": (1000, 1200),
}
# Line colours of the three controllers (matplotlib's tab:blue, tab:orange, tab:green).
CONTROLLER_RGB = {
    "ii": (0x1F, 0x77, 0xB4),
    "ii_paper": (0xFF, 0x7F, 0x0E),
    "bs": (0x2C, 0xA0, 0x2C),
}
RECORD_FIELDS = (
    "status",
    "status_code",
    "t_reached",
    "escape_time",
    "settling_time",
    "overshoot",
    "iae",
    "ise",
    "u_energy",
    "u_peak",
    "est_error",
    "n_steps",
    "n_rejected",
    "n_rhs",
    "state_final",
    "estimate_final",
)
FLOAT_FIELDS = ("t_reached", "settling_time", "overshoot", "iae", "ise", "u_energy", "u_peak")
FLOAT_FIELDS += ("est_error",)
VERDICTS = {"holds", "partly", "does not hold"}


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory) -> tuple[Path, str]:
    """Run ``ii-manip reproduce --out DIR`` once; return DIR and what it printed."""
    out = tmp_path_factory.mktemp("reproduce") / "results"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        # A small robustness study: its section and figure, not its 10^4 samples per cell
        # (tests/test_robustness.py checks the study itself).
        code = main(["reproduce", "--out", str(out), "--robustness-n", "16"])
    assert code == 0
    return out, printed.getvalue()


@pytest.fixture(scope="module")
def metrics(reproduced) -> dict:
    out, _ = reproduced

    def reject(name: str):
        raise AssertionError(f"metrics.json contains the non-JSON constant {name}")

    return json.loads((out / "metrics.json").read_text(), parse_constant=reject)


# ----------------------------------------------------------------------------------------------
# The files


def test_every_file_is_written_and_not_empty(reproduced):
    out, _ = reproduced
    for name in FILES:
        path = out / name
        assert path.is_file(), name
        assert path.stat().st_size > 0, name


def test_summary_lists_every_run_every_verdict_and_every_path(reproduced, metrics):
    out, printed = reproduced
    for name in FILES:
        assert str(out / name) in printed
    for controller in im.CONTROLLERS:
        assert controller in printed
    for claim in metrics["claims"]:
        assert claim["paper"] in printed
    for sc in metrics["scenarios"].values():
        for rec in sc["runs"].values():
            assert rec["status"] in printed


@pytest.mark.parametrize("name", sorted(PNG_SIZES))
def test_png_has_expected_size_and_is_not_blank(reproduced, name):
    out, _ = reproduced
    img = mpimg.imread(out / name)
    assert img.shape[:2] == PNG_SIZES[name]
    rgb = img[..., :3].reshape(-1, 3)
    background = np.all(rgb > 0.98, axis=1)
    # Panels, labels and curves cover a good part of a readable figure; a blank one has none.
    assert 0.03 < 1.0 - background.mean() < 0.6
    assert rgb.std() > 0.05


@pytest.mark.parametrize("name", sorted(PNG_SIZES))
def test_png_shows_every_controller(reproduced, name):
    out, _ = reproduced
    rgb = (mpimg.imread(out / name)[..., :3] * 255.0).reshape(-1, 3)
    for controller, colour in CONTROLLER_RGB.items():
        hits = np.all(np.abs(rgb - np.array(colour)) <= 6, axis=1).sum()
        # A curve drawn across a panel covers thousands of pixels; a legend entry alone ~100.
        assert hits > 400, f"{name}: no curve of {controller} ({hits} pixels)"


def test_metrics_json_has_every_field_for_every_scenario_and_controller(metrics):
    assert set(metrics["scenarios"]) == {s.key for s in SCENARIOS}
    for scenario in SCENARIOS:
        sc = metrics["scenarios"][scenario.key]
        assert sc["theta"] == list(scenario.theta)
        assert sc["x0"] == list(scenario.x0)
        assert sc["theta_hat0"] == list(scenario.theta_hat0)
        assert sc["t_final"] == scenario.t_final
        assert set(sc["runs"]) == set(im.CONTROLLERS)
        for controller, rec in sc["runs"].items():
            assert set(rec) == set(RECORD_FIELDS), (scenario.key, controller)
            assert rec["status"] == im.Status(rec["status_code"]).name
            assert (rec["escape_time"] is None) == (rec["status"] == "OK")
            assert len(rec["state_final"]) == REGISTRY[controller].state_dim
            assert len(rec["estimate_final"]) == 3
            for name in ("n_steps", "n_rejected", "n_rhs"):
                assert isinstance(rec[name], int) and rec[name] >= 0
            for name in FLOAT_FIELDS:
                assert rec[name] is None or isinstance(rec[name], float)
    for key in ("method", "rtol", "atol", "max_steps", "diverge_above", "sample_dt", "plant"):
        assert key in metrics["settings"]
    assert metrics["settings"]["rtol"] <= 1e-9


def _gains_from_json(controller: str, data: dict):
    # The gains classes turn the JSON lists of their tuple fields back into tuples.
    return REGISTRY[controller].gains(**data)


def _none_for_nan(value: float):
    return None if np.isnan(value) else float(value)


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_metrics_json_numbers_equal_batch_sim(metrics, controller):
    """Rebuild every run from the settings written in metrics.json and compare exactly."""
    st = metrics["settings"]
    for key, sc in metrics["scenarios"].items():
        options = dict(
            controller=controller,
            t_final=sc["t_final"],
            method=st["method"],
            rtol=st["rtol"],
            atol=st["atol"],
            max_steps=st["max_steps"],
            diverge_above=st["diverge_above"],
            t_eval=default_grid(sc["t_final"], st["sample_dt"]),
            plant=im.PlantParams(**st["plant"]),
            gains=_gains_from_json(controller, st["gains"][controller]),
        )
        res = im.batch_sim(
            np.array([sc["theta"]]), np.array([sc["x0"]]), np.array([sc["theta_hat0"]]), **options
        )
        rec = sc["runs"][controller]
        _assert_record_equals_row(rec, res, key)
        # The saved samples must not influence the integration: same numbers without them.
        no_samples = im.batch_sim(
            np.array([sc["theta"]]),
            np.array([sc["x0"]]),
            np.array([sc["theta_hat0"]]),
            **{**options, "t_eval": None},
        )
        assert no_samples.states is None
        _assert_record_equals_row(rec, no_samples, key)


def _assert_record_equals_row(rec: dict, res, key: str) -> None:
    assert rec["status_code"] == int(res.status[0])
    assert rec["t_reached"] == float(res.t_reached[0])
    for name in paper.METRIC_FIELDS:
        assert rec[name] == _none_for_nan(getattr(res, name)[0]), (key, name)
    for name in paper.COUNT_FIELDS:
        assert rec[name] == int(getattr(res, name)[0]), (key, name)
    assert rec["state_final"] == [_none_for_nan(v) for v in res.state_final[0]]


def test_report_has_metrics_tables_claims_and_figures(reproduced, metrics):
    out, _ = reproduced
    report = (out / "report.md").read_text()
    for key, sc in metrics["scenarios"].items():
        assert f"## Scenario {key}" in report
        for controller, rec in sc["runs"].items():
            row = "| " + " | ".join(paper.metric_row(controller, rec)) + " |"
            assert row in report, (key, controller)
    assert "| the paper says | this simulation shows | verdict |" in report
    for claim in metrics["claims"]:
        cells = [claim["paper"], claim["shows"], f"**{claim['verdict']}**"]
        row = "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"
        assert row in report
    for name in PNG_SIZES:
        assert f"]({name})" in report


# ----------------------------------------------------------------------------------------------
# The verdicts are computed from the numbers


def _records(metrics: dict) -> dict:
    return {k: copy.deepcopy(sc["runs"]) for k, sc in metrics["scenarios"].items()}


def _verdicts(records: dict) -> dict:
    return {c.key: c.verdict for c in paper.evaluate_claims(records)}


def test_claims_in_metrics_json_follow_from_its_records(metrics):
    assert len(metrics["claims"]) >= 5
    recomputed = [dataclasses.asdict(c) for c in paper.evaluate_claims(_records(metrics))]
    assert recomputed == metrics["claims"]
    for claim in metrics["claims"]:
        assert claim["verdict"] in VERDICTS


def test_claims_report_the_settling_times_they_judge(metrics):
    claims = {c["key"]: c for c in metrics["claims"]}
    runs = metrics["scenarios"]["A"]["runs"]
    for controller in ("ii", "ii_paper", "bs"):
        ts = runs[controller]["settling_time"]
        if ts is not None:
            assert f"{ts:.2f} s" in claims["ii_settles_faster"]["shows"]


@pytest.mark.parametrize(
    ("bs_settling", "expected"),
    [(10.5, "holds"), (3.0, "partly"), (12.0, "partly"), (None, "does not hold")],
)
def test_backstepping_settling_verdict(metrics, bs_settling, expected):
    records = _records(metrics)
    records["A"]["bs"]["settling_time"] = bs_settling
    assert _verdicts(records)["bs_settles_10_11s"] == expected


@pytest.mark.parametrize(
    ("ii_paper", "ii", "expected"),
    [
        (6.0, 5.5, "holds"),
        (6.0, 8.0, "partly"),
        (6.0, None, "partly"),
        (9.0, 9.5, "partly"),
        (None, None, "does not hold"),
    ],
)
def test_ii_settling_verdict(metrics, ii_paper, ii, expected):
    records = _records(metrics)
    records["A"]["ii_paper"]["settling_time"] = ii_paper
    records["A"]["ii"]["settling_time"] = ii
    assert _verdicts(records)["ii_settles_5_7s"] == expected


@pytest.mark.parametrize(
    ("ii_paper", "ii", "bs", "expected"),
    [
        (0.0, 0.0, 0.0, "holds"),
        (0.1, 0.2, 0.3, "holds"),
        (0.1, 0.4, 0.3, "partly"),
        (0.5, 0.4, 0.3, "does not hold"),
        (0.5, 0.4, 0.0, "does not hold"),
    ],
)
def test_overshoot_verdict(metrics, ii_paper, ii, bs, expected):
    records = _records(metrics)
    for c, v in (("ii_paper", ii_paper), ("ii", ii), ("bs", bs)):
        records["A"][c]["overshoot"] = v
    assert _verdicts(records)["overshoot_suppressed"] == expected


@pytest.mark.parametrize(
    ("ii_paper", "ii", "bs", "expected"),
    [(0.1, 0.2, 0.3, "holds"), (0.1, 0.4, 0.3, "partly"), (0.5, 0.4, 0.3, "does not hold")],
)
def test_estimate_accuracy_verdict(metrics, ii_paper, ii, bs, expected):
    records = _records(metrics)
    for c, v in (("ii_paper", ii_paper), ("ii", ii), ("bs", bs)):
        records["A"][c]["est_error"] = v
    assert _verdicts(records)["estimates_more_accurate"] == expected


def _set_regulated(rec: dict, ok: bool) -> None:
    if ok:
        rec.update(status="OK", status_code=0, escape_time=None, settling_time=5.0)
    else:
        rec.update(status="DIVERGED", status_code=1, escape_time=0.5, settling_time=None)


@pytest.mark.parametrize(
    ("ii_ok", "bs_ok", "expected"),
    [
        ({"A": True, "B": True}, {"A": True, "B": False}, "holds"),
        ({"A": True, "B": True}, {"A": True, "B": True}, "partly"),
        ({"A": True, "B": False}, {"A": True, "B": True}, "does not hold"),
    ],
)
def test_stability_verdict(metrics, ii_ok, bs_ok, expected):
    records = _records(metrics)
    for key in records:
        for c in ("ii", "ii_paper"):
            _set_regulated(records[key][c], ii_ok[key])
        _set_regulated(records[key]["bs"], bs_ok[key])
    assert _verdicts(records)["ii_improves_stability"] == expected


# ----------------------------------------------------------------------------------------------
# Behaviour the errata rely on, checked directly


def _run(scenario, controller: str):
    options = paper.simulation_options(controller, scenario.t_final)
    options.pop("t_eval")
    return im.batch_sim(
        np.array([scenario.theta]),
        np.array([scenario.x0]),
        np.array([scenario.theta_hat0]),
        **options,
    )


@pytest.mark.parametrize("controller", ["ii", "ii_paper"])
def test_ii_response_rings_at_the_target_pendulum_frequency(metrics, controller):
    """On the manifold the I&I loop is the target pendulum (3.1): x1 crosses zero every half
    damped period pi / (omega_n sqrt(1 - zeta^2)) with omega_n = sqrt(N0), zeta = B0/(2 omega_n).
    """
    tp = metrics["ii_target_pendulum"]
    p = im.PlantParams()
    assert tp["natural_frequency"] == pytest.approx(np.sqrt(p.N0))
    assert tp["damping_ratio"] == pytest.approx(p.B0 / (2.0 * np.sqrt(p.N0)))
    traj = im.simulate(
        np.array(SCENARIO_A.theta),
        np.array(SCENARIO_A.x0),
        np.array(SCENARIO_A.theta_hat0),
        **paper.simulation_options(controller, SCENARIO_A.t_final),
    )
    x, t = traj.states[:, 0], traj.t
    k = np.nonzero(np.sign(x[1:]) != np.sign(x[:-1]))[0]
    crossings = t[k] - x[k] * (t[k + 1] - t[k]) / (x[k + 1] - x[k])
    assert len(crossings) >= 6
    half_periods = np.diff(crossings[:6])
    np.testing.assert_allclose(half_periods, tp["damped_period"] / 2.0, rtol=0.05)


def test_plant_constants_have_the_signs_of_eq_2_1():
    """B0 = B/D, N0 = N/D, D0 = 1 + (1 - D)/D = 1/D: (2.2) then equals the physical (2.1)."""
    p = im.PlantParams(D=2.0, M=0.1, B=3.0, Km=5.0, H=0.7, N=11.0)
    assert p.B0 == pytest.approx(3.0 / 2.0)
    assert p.N0 == pytest.approx(11.0 / 2.0)
    assert p.D0 == pytest.approx(1.0 + (1.0 - 2.0) / 2.0)
    theta = np.array([0.1, 0.2, 0.3])
    six = np.array([0.4, -0.7, 0.3, 0.05, -0.02, 0.3])
    for controller in im.CONTROLLERS:
        state = full_state(six, controller, plant=p)
        rhs = im.closed_loop_rhs(state, theta, controller=controller, plant=p)
        x1, x2, x3 = state[:3]
        # eq. (2.1), written with the physical parameters, not with D0, B0, N0
        dx2 = x3 + theta[1] * x2**2 - p.B * x2 / p.D - p.N / p.D * np.sin(x1)
        dx2 += (1.0 - p.D) / p.D * x3
        assert rhs[1] == pytest.approx(dx2, rel=1e-12)


def test_printed_signs_would_make_the_target_system_unstable():
    """Target (3.1): xi2' = -N0 sin(xi1) - B0 xi2, linearised at 0: [[0, 1], [-N0, -B0]]."""
    p = im.PlantParams()

    def max_real_eig(n0: float, b0: float) -> float:
        return float(np.max(np.linalg.eigvals(np.array([[0.0, 1.0], [-n0, -b0]])).real))

    assert max_real_eig(p.N0, p.B0) < 0.0  # the signs used by ii_manip
    assert max_real_eig(-p.N / p.D, -p.B / p.D) > 0.0  # the printed -B/D = B0, -N/D = N0


@pytest.mark.parametrize("controller", ["ii", "ii_paper"])
def test_ii_never_adapts_theta3(controller):
    rng = np.random.default_rng(3)
    for _ in range(20):
        state = rng.uniform(-1.0, 1.0, 6)
        state[5] = abs(state[5])
        rhs = im.closed_loop_rhs(state, rng.uniform(0.0, 0.5, 3), controller=controller)
        assert rhs[5] == 0.0


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_scenario_a_regulates_under_every_controller(controller):
    res = _run(SCENARIO_A, controller)
    assert im.Status(int(res.status[0])) == im.Status.OK
    assert res.t_reached[0] == SCENARIO_A.t_final
    assert np.isfinite(res.settling_time[0])
    assert np.max(np.abs(res.state_final[0, :3])) < 1e-3


@pytest.mark.parametrize("controller", ["ii", "ii_paper"])
def test_scenario_b_escapes_within_a_second_under_both_ii_laws(controller):
    res = _run(SCENARIO_B, controller)
    assert im.Status(int(res.status[0])) == im.Status.DIVERGED
    assert res.t_reached[0] < 1.0
    assert np.isnan(res.settling_time[0])
    # the motor torque x3 is the state that escapes; theta3_hat stays at its wrong value 0
    assert abs(res.state_final[0, 2]) > 1e4
    assert res.state_final[0, 5] == 0.0


def test_scenario_b_regulates_under_backstepping():
    res = _run(SCENARIO_B, "bs")
    assert im.Status(int(res.status[0])) == im.Status.OK
    assert np.isfinite(res.settling_time[0])
    assert np.max(np.abs(res.state_final[0, :3])) < 1e-3
