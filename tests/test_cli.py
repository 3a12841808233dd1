"""Tests of the ``ii-manip`` command line: help, demo, simulate, bad arguments, the registry.

Most calls go through :func:`ii_manip.cli.main` in-process (fast, and its exit code is returned
rather than raised); a few go through ``python -m ii_manip`` and the installed console script in
a subprocess, to check the entry points themselves.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

import ii_manip as im
import numpy as np
import pytest
from ii_manip.cli import COMMANDS, Command, build_parser, main
from ii_manip.cli import reproduce as reproduce_command
from ii_manip.names import csv_columns
from ii_manip.studies import paper
from matplotlib import image as mpimg

SIM = ["simulate", "--controller", "ii", "--theta", "0.1", "0.2", "0.3", "--x0", "0.5", "0", "0"]


def _run_cli(args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(args, capture_output=True, text=True, timeout=120, check=False)


def _console_script() -> str:
    """Path of the installed ``ii-manip`` script (next to the interpreter, or on PATH)."""
    here = Path(sys.executable).parent / "ii-manip"
    found = str(here) if here.exists() else shutil.which("ii-manip")
    if found is None:
        pytest.skip("the ii-manip console script is not installed in this environment")
    return found


# ----------------------------------------------------------------------------------------------
# Help and entry points


def test_help_lists_every_command(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("demo", "simulate", "reproduce"):
        assert name in out


@pytest.mark.parametrize(
    ("command", "options"),
    [
        ("demo", ["--scenario"]),
        ("reproduce", ["--out"]),
        (
            "simulate",
            ["--controller", "--theta", "--x0", "--theta-hat0", "--t-final", "--plot", "--csv"],
        ),
    ],
)
def test_every_command_has_help(capsys, command, options):
    assert main([command, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: ii-manip {command}")
    for option in options:
        assert option in out


def test_no_command_is_an_error(capsys):
    assert main([]) == 2
    assert "required: COMMAND" in capsys.readouterr().err


def test_python_dash_m_runs_the_cli():
    proc = _run_cli([sys.executable, "-m", "ii_manip", "--help"])
    assert proc.returncode == 0, proc.stderr
    assert "usage: ii-manip" in proc.stdout
    for name in ("demo", "simulate", "reproduce"):
        assert name in proc.stdout


def test_console_script_runs_the_cli():
    proc = _run_cli([_console_script(), "simulate", "--help"])
    assert proc.returncode == 0, proc.stderr
    assert "usage: ii-manip simulate" in proc.stdout


# ----------------------------------------------------------------------------------------------
# demo


def test_demo_prints_scenario_a_for_the_three_controllers(capsys):
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "Scenario A" in out
    lines = out.splitlines()
    for controller in im.CONTROLLERS:
        rows = [ln for ln in lines if ln.split()[:1] == [controller]]
        assert len(rows) == 1, controller
        assert "OK" in rows[0].split()  # every controller regulates scenario A
    assert "settling time [s]" in out


# ----------------------------------------------------------------------------------------------
# simulate


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return lines[0].split(","), data


@pytest.mark.parametrize(
    ("t_final", "rows"),
    [("1.5", 151), ("0.255", 27), ("20", 2001)],
)
def test_simulate_csv_columns_and_rows_match_the_options(tmp_path, capsys, t_final, rows):
    path = tmp_path / "run.csv"
    args = [*SIM, "--theta-hat0", "0", "0", "0.3", "--t-final", t_final, "--csv", str(path)]
    assert main(args) == 0
    assert f"wrote {path}" in capsys.readouterr().out
    header, data = _read_csv(path)
    assert header == list(csv_columns("ii"))
    assert data.shape == (rows, len(csv_columns("ii")))
    t = data[:, 0]
    assert t[0] == 0.0 and t[-1] == float(t_final)
    assert np.all(np.diff(t) > 0.0) and np.all(np.diff(t) <= 0.01 + 1e-12)


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_simulate_csv_names_every_column_of_every_controller(tmp_path, capsys, controller):
    path = tmp_path / f"{controller}.csv"
    args = ["simulate", "--controller", controller, "--theta", "0.1", "0.2", "0.3"]
    args += ["--x0", "0.5", "0", "0", "--theta-hat0", "0", "0", "0.3", "--t-final", "0.5"]
    assert main([*args, "--csv", str(path)]) == 0
    capsys.readouterr()
    header, data = _read_csv(path)
    dim = im.controllers.REGISTRY[controller].state_dim
    assert len(header) == data.shape[1] == dim + 2, (header, data.shape)
    assert header[0] == "t" and header[-1] == "u"
    assert header[1:7] == ["x1", "x2", "x3", "th1_hat", "th2_hat", "th3_hat"]
    assert len(set(header)) == len(header)
    options = paper.simulation_options(controller, 0.5)
    traj = im.simulate([0.1, 0.2, 0.3], [0.5, 0.0, 0.0], [0.0, 0.0, 0.3], **options)
    np.testing.assert_array_equal(data[:, 1 : 1 + dim], traj.states)
    np.testing.assert_array_equal(data[:, -1], traj.u)


def test_simulate_csv_holds_the_trajectory_of_the_api(tmp_path, capsys):
    path = tmp_path / "run.csv"
    assert main([*SIM, "--controller", "bs", "--t-final", "2", "--csv", str(path)]) == 0
    capsys.readouterr()
    _, data = _read_csv(path)
    traj = im.simulate(
        np.array([0.1, 0.2, 0.3]),
        np.array([0.5, 0.0, 0.0]),
        np.zeros(3),
        **paper.simulation_options("bs", 2.0),
    )
    np.testing.assert_array_equal(data[:, 0], traj.t)
    np.testing.assert_array_equal(data[:, 1:7], traj.states)
    np.testing.assert_array_equal(data[:, 7], traj.u)


def test_simulate_prints_status_and_metrics(capsys):
    assert main([*SIM, "--theta-hat0", "0", "0", "0.3"]) == 0
    out = capsys.readouterr().out
    for label in ("status", "settling time [s]", "overshoot [%]", "IAE", "ISE", "peak |u| [V]"):
        assert label in out
    assert "OK" in out


def test_simulate_reports_an_escape(capsys):
    assert main([*SIM, "--t-final", "5"]) == 0  # scenario B under ii: the state escapes
    out = capsys.readouterr().out
    assert "DIVERGED" in out
    escape_row = next(ln for ln in out.splitlines() if ln.startswith("escape time [s]"))
    assert float(escape_row.split()[-1]) < 1.0


def test_simulate_plot_writes_a_png(tmp_path, capsys):
    path = tmp_path / "run.png"
    assert main([*SIM, "--theta-hat0", "0", "0", "0.3", "--t-final", "5", "--plot", str(path)]) == 0
    assert f"wrote {path}" in capsys.readouterr().out
    img = mpimg.imread(path)
    assert img.shape[:2] == (1000, 1200)
    assert img[..., :3].std() > 0.05


def test_simulate_accepts_negative_numbers_in_every_spelling(tmp_path, capsys):
    path = tmp_path / "neg.csv"
    args = ["simulate", "--controller", "ii_paper", "--theta", "0.1", "0.2", "0.3"]
    args += ["--x0", "-5e-1", "-.1", "-0", "--theta-hat0", "-1E-2", "0", "0.3"]
    assert main([*args, "--t-final", "0.5", "--csv", str(path)]) == 0
    capsys.readouterr()
    _, data = _read_csv(path)
    np.testing.assert_array_equal(data[0, 1:7], [-0.5, -0.1, 0.0, -0.01, 0.0, 0.3])


# ----------------------------------------------------------------------------------------------
# Bad arguments


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["fly"], "invalid choice: 'fly'"),
        (["simulate", "--theta", "0", "0", "0", "--x0", "0.5", "0", "0"], "--controller"),
        (["simulate", "--controller", "ii", "--x0", "0.5", "0", "0"], "--theta"),
        ([*SIM[:3], "--theta", "0.1", "0.2", *SIM[7:]], "--theta: expected 3 arguments"),
        ([*SIM, "--theta-hat0"], "--theta-hat0: expected 3 arguments"),
        ([*SIM, "--t-final"], "--t-final: expected one argument"),
        ([*SIM[:3], "--theta", "0.1", "abc", "0.3", *SIM[7:]], "'abc' is not a number"),
        ([*SIM[:7], "--x0", "0.5", "0", "1,5"], "--x0: '1,5' is not a number"),
        ([*SIM[:3], "--theta", "nan", "0", "0", *SIM[7:]], "'nan' is not a finite number"),
        ([*SIM[:7], "--x0", "-inf", "0", "0"], "--x0: '-inf' is not a finite number"),
        ([*SIM, "--t-final", "0"], "--t-final: '0' is not positive"),
        ([*SIM, "--t-final", "inf"], "'inf' is not a finite number"),
        (["simulate", "--controller", "pid", *SIM[3:]], "invalid choice: 'pid'"),
        ([*SIM[:3], "--theta", "1", "2", "3", "4", *SIM[7:]], "unrecognized arguments: 4"),
        (["reproduce", "--out"], "--out: expected one argument"),
        (["demo", "--scenario", "C"], "invalid choice: 'C'"),
    ],
)
def test_bad_arguments_exit_2_with_a_clear_message(capsys, args, message):
    assert main(args) == 2
    captured = capsys.readouterr()
    assert message in captured.err
    assert "usage: ii-manip" in captured.err
    assert captured.out == ""


def test_unwritable_output_exits_1_with_a_clear_message(tmp_path, capsys):
    path = tmp_path / "no_such_dir" / "run.csv"
    assert main([*SIM, "--t-final", "0.1", "--csv", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("ii-manip simulate: error:")
    assert "no_such_dir" in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["simulate", "--controller", "pid"], "invalid choice: 'pid'"),
        (
            ["simulate", "--controller", "ii", "--theta", "0.1", "x", "0", "--x0", "1", "0", "0"],
            "'x' is not a number",
        ),
    ],
)
@pytest.mark.parametrize("entry", ["python -m ii_manip", "ii-manip"])
def test_bad_arguments_through_the_entry_points(entry, args, message):
    prefix = [sys.executable, "-m", "ii_manip"] if entry != "ii-manip" else [_console_script()]
    proc = _run_cli([*prefix, *args])
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr


# ----------------------------------------------------------------------------------------------
# The registry


def test_one_registry_entry_adds_a_command(capsys):
    seen = []

    def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
        parser = subparsers.add_parser("hello", help="say hello")
        parser.add_argument("--name", default="world")
        return parser

    def run(args: argparse.Namespace) -> int:
        seen.append(args.name)
        return 7

    parser = build_parser((*COMMANDS, Command(add_parser, run)))
    args = parser.parse_args(["hello", "--name", "arm"])
    assert args._run(args) == 7 and seen == ["arm"]
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
    assert "hello" in capsys.readouterr().out


def test_registry_accepts_a_module_name():
    # ".reproduce" (ii_manip.cli.reproduce) is registered by name: its add_parser and run
    # define the command; an absolute name works as well.
    assert ".reproduce" in COMMANDS
    for name in (".reproduce", "ii_manip.cli.reproduce"):
        args = build_parser((name,)).parse_args(["reproduce", "--out", "x"])
        assert args._run is reproduce_command.run and args.out == Path("x")
