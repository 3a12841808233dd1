"""``--gains NAME=VALUE ...`` of ``simulate``, ``sweep`` and ``roa``: each setting applies to
the chosen controllers that have a gain of that name, the runs equal the API's with the same
gains objects, and bad settings are errors that name the gain."""

from __future__ import annotations

import argparse

import ii_manip as im
import numpy as np
import pytest
from ii_manip.cli import main
from ii_manip.cli._args import gains_of
from ii_manip.names import csv_columns
from ii_manip.studies import paper
from ii_manip.sweep import SweepResult

SIM = ["simulate", "--controller", "ii", "--theta", "0.1", "0.2", "0.3", "--x0", "0.5", "0", "0"]


def test_gains_of_applies_each_name_to_the_controllers_that_have_it():
    got = gains_of([("k1", "2"), ("gamma3", "0.7")], ["ii", "bs", "ii_ext"])
    assert got == {
        "ii": im.IIGains(k1=2.0),
        "ii_ext": im.IIExtGains(k1=2.0, gamma3=0.7),
    }
    assert gains_of([], ["ii"]) is None
    # booleans in the usual spellings
    for text, flag in [("false", False), ("Off", False), ("0", False), ("true", True), ("1", True)]:
        assert gains_of([("anti_windup", text)], ["ii_ext"]) == {
            "ii_ext": im.IIExtGains(anti_windup=flag)
        }


@pytest.mark.parametrize(
    ("settings", "controllers", "message"),
    [
        ([("gamma3", "0.7")], ["ii", "bs"], "--gains: gamma3 is no gain of ii, bs"),
        ([("k1", "two")], ["ii"], "--gains: k1='two' is not a number"),
        ([("anti_windup", "maybe")], ["ii_ext"], "anti_windup='maybe' is not a boolean"),
        ([("k1", "-1")], ["ii"], "gains.k1"),
    ],
)
def test_gains_of_refuses_bad_settings_naming_the_gain(settings, controllers, message):
    with pytest.raises(ValueError, match=message):
        gains_of(settings, controllers)


def test_a_setting_without_equals_is_an_argument_error(capsys):
    assert main([*SIM, "--gains", "k1"]) == 2
    assert "'k1' is not NAME=VALUE" in capsys.readouterr().err


def test_an_unknown_gain_exits_1_naming_it(capsys):
    assert main([*SIM, "--t-final", "1", "--gains", "gamma3=0.7"]) == 1
    assert "gamma3 is no gain of ii" in capsys.readouterr().err


def test_simulate_with_gains_is_the_api_run_with_them(tmp_path, capsys):
    path = tmp_path / "run.csv"
    assert main([*SIM, "--t-final", "2", "--gains", "k1=2", "k2=0.5", "--csv", str(path)]) == 0
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    options = paper.simulation_options("ii", 2.0)
    args = (np.array([0.1, 0.2, 0.3]), np.array([0.5, 0.0, 0.0]), np.zeros(3))
    traj = im.simulate(*args, **{**options, "gains": im.IIGains(k1=2.0, k2=0.5)})
    np.testing.assert_array_equal(data[:, 0], traj.t)
    np.testing.assert_array_equal(data[:, 1:7], traj.states)
    # and it is not the run with the default gains
    default = im.simulate(*args, **options)
    assert np.nanmax(np.abs(np.asarray(default.states) - data[:, 1:7])) > 1e-3


def test_sweep_with_gains_is_the_api_sweep_with_them(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", "--n", "12", "--controllers", "ii_ext", "ii", "--u-max", "5"]
    args += ["--gains", "anti_windup=false", "k1=2", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    got = SweepResult.load(out)
    want = im.sweep(
        12,
        controllers=("ii_ext", "ii"),
        u_max=5.0,
        gains={"ii_ext": im.IIExtGains(anti_windup=False, k1=2.0), "ii": im.IIGains(k1=2.0)},
        progress=False,
    )
    assert got.equals(want)


def test_roa_with_gains_is_the_api_map_with_them(tmp_path, capsys):
    npz = tmp_path / "roa.npz"
    args = ["roa", "--controllers", "ii_ext", "--theta", "0.1", "0.2", "0.3", "--grid", "3"]
    args += ["--u-max", "5", "--gains", "anti_windup=false", "--t-final", "2"]
    args += ["--data", str(npz), "--no-progress"]
    assert main(args) == 0
    saved = np.load(npz)
    ref = im.roa(
        "ii_ext",
        np.array([0.1, 0.2, 0.3]),
        "zero",
        (-1.5, 1.5),
        (-3.0, 3.0),
        3,
        u_max=5.0,
        gains=im.IIExtGains(anti_windup=False),
        t_final=2.0,
        progress=False,
    )
    np.testing.assert_array_equal(saved["status_ii_ext"], ref.status)


def test_every_integrating_command_takes_gains():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    from ii_manip.cli import roa, simulate, sweep

    for module in (simulate, sweep, roa):
        module.add_parser(sub)
    assert parser.parse_args([*SIM, "--gains", "k1=2"]).gains == [("k1", "2")]


def test_simulate_with_a_load_estimate_writes_its_column_and_plots(tmp_path, capsys):
    """k_load > 0 adds the estimator's state column: the CSV names it and the plot's
    estimates are computed under the run's gains."""
    path, png = tmp_path / "run.csv", tmp_path / "run.png"
    args = [*SIM, "--t-final", "1", "--gains", "k_load=1", "--csv", str(path), "--plot", str(png)]
    assert main(args) == 0
    header = path.read_text().splitlines()[0].split(",")
    assert header == list(csv_columns("ii", im.IIGains(k_load=1.0)))
    assert header[-2] == "th4_hat" and len(header) == 9
    assert png.stat().st_size > 0
