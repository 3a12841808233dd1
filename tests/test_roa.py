"""Region-of-attraction maps: cell-by-cell agreement with batch_sim, layout, plots, CLI."""

from __future__ import annotations

import ii_manip as im
import numpy as np
import pytest
from ii_manip.plotting.roa import STATUS_COLORS
from ii_manip.sweep import RoaResult, plot_roa, roa

THETA = np.array([0.1, 0.2, 0.3])
OPTS = dict(t_final=3.0)


@pytest.fixture(scope="module")
def small() -> RoaResult:
    return roa("ii", THETA, "zero", (-1.0, 1.0), (-2.0, 2.0), (5, 4), **OPTS)


@pytest.mark.parametrize("controller", ["ii", "bs"])
@pytest.mark.parametrize("theta_hat0", ["zero", "theta3_known", (0.05, -0.1, 0.2)])
def test_cells_agree_with_batch_sim(controller, theta_hat0):
    res = roa(controller, THETA, theta_hat0, (-1.0, 1.0), (-2.0, 2.0), (5, 4), x3=0.1, **OPTS)
    assert res.status.shape == (4, 5) and res.settling_time.shape == (4, 5)
    x1 = np.linspace(-1.0, 1.0, 5)
    x2 = np.linspace(-2.0, 2.0, 4)
    assert np.array_equal(res.x1, x1) and np.array_equal(res.x2, x2)
    if theta_hat0 == "zero":
        th_hat = np.zeros(3)
    elif theta_hat0 == "theta3_known":
        th_hat = np.array([0.0, 0.0, 0.3])
    else:
        th_hat = np.array(theta_hat0)
    assert np.array_equal(res.theta_hat0, th_hat)
    for j in range(4):
        for i in range(5):
            one = im.batch_sim(
                THETA, np.array([[x1[i], x2[j], 0.1]]), th_hat, controller=controller, **OPTS
            )
            assert res.status[j, i] == one.status[0], (j, i)
            assert np.array_equal(res.settling_time[j, i], one.settling_time[0], equal_nan=True)
            assert res.t_reached[j, i] == one.t_reached[0]


def test_splitting_into_tasks_does_not_change_the_map(small):
    again = roa("ii", THETA, "zero", (-1.0, 1.0), (-2.0, 2.0), (5, 4), rows_per_task=1, **OPTS)
    assert np.array_equal(again.status, small.status)
    assert np.array_equal(again.settling_time, small.settling_time, equal_nan=True)
    assert np.array_equal(again.initial_states()[:, :2], small.initial_states()[:, :2])


def test_theta3_unknown_fails_where_known_regulates():
    # The model specification's example: x0 = (0.5, 0, 0) diverges with θ̂(0) = 0 and
    # regulates with θ̂(0) = (0, 0, θ3), under both I&I laws.
    for controller in ("ii", "ii_paper"):
        unknown = roa(controller, THETA, "zero", (0.5, 0.6), (0.0, 0.1), 2, t_final=5.0)
        known = roa(controller, THETA, "theta3_known", (0.5, 0.6), (0.0, 0.1), 2, t_final=5.0)
        assert unknown.status[0, 0] != im.Status.OK
        assert known.status[0, 0] == im.Status.OK


def test_fractions(small):
    assert small.success_fraction == np.mean(small.status == 0)
    assert 0.0 <= small.settled_fraction <= small.success_fraction


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("pid", THETA), "controller"),
        (("ii", [0.1, 0.2]), "theta"),
        (("ii", THETA, "guess"), "theta_hat0"),
        (("ii", THETA, "zero", (1.0, -1.0)), "x1_range"),
        (("ii", THETA, "zero", (-1.0, 1.0), (-1.0, 1.0), 1), "resolution"),
    ],
)
def test_bad_arguments(args, match):
    with pytest.raises(ValueError, match=match):
        roa(*args)


def test_failure_colours_are_distinct():
    colours = list(STATUS_COLORS.values())
    assert len(set(colours)) == len(colours)
    assert set(STATUS_COLORS) >= {s.name for s in im.Status if s != im.Status.OK}


def test_plot_side_by_side(small):
    bs = roa("bs", THETA, "zero", (-1.0, 1.0), (-2.0, 2.0), (5, 4), **OPTS)
    fig = plot_roa([small, bs])
    maps = [ax for ax in fig.axes if ax.get_title().startswith(("ii", "bs"))]
    assert [ax.get_title().split(":")[0] for ax in maps] == ["ii", "bs"]
    title = fig._suptitle.get_text()
    assert "θ = (0.1, 0.2, 0.3)" in title and "θ̂(0) = (0, 0, 0)" in title and "t_final = 3" in title
    assert title.endswith(", dopri5")


def test_maps_of_two_methods_name_them_per_panel(small):
    rk4 = roa("ii", THETA, "zero", (-1.0, 1.0), (-2.0, 2.0), (5, 4), method="rk4", **OPTS)
    fig = plot_roa([small, rk4])
    maps = [ax for ax in fig.axes if ax.get_title().startswith("ii")]
    assert [ax.get_title().split(":")[0] for ax in maps] == ["ii, dopri5", "ii, rk4"]
    title = fig._suptitle.get_text()
    assert "dopri5" not in title and "rk4" not in title


def test_cli_roa(tmp_path, capsys):
    from ii_manip.cli import main

    png = tmp_path / "roa.png"
    data = tmp_path / "roa.npz"
    argv = [
        "roa",
        "--controllers",
        "ii",
        "bs",
        "--grid",
        "5",
        "4",
        "--t-final",
        "3",
        "--x1-range",
        "-1",
        "1",
        "--x2-range",
        "-2",
        "2",
        "--theta-hat0",
        "zero",
        "--out",
        str(png),
        "--data",
        str(data),
        "--no-progress",
    ]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "ii" in text and "bs" in text and "settled" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with np.load(data) as z:
        expected = roa("bs", THETA, "zero", (-1.0, 1.0), (-2.0, 2.0), (5, 4), **OPTS)
        assert np.array_equal(z["status_bs"], expected.status)
        assert np.array_equal(z["x1"], expected.x1)
