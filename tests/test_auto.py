"""The switching method "auto": Dormand-Prince with Hairer's stiffness test, handing a row to
Rodas5P where it turns stiff, against the SciPy reference on the stiff "ii_ext" rows
(``stiff_reference``), and Dormand-Prince itself, bit for bit, where no row turns stiff."""

from __future__ import annotations

import numpy as np
import pytest
from stiff_reference import STIFF, T_FINAL, assert_row_agrees_with_reference, box_rows

im = pytest.importorskip("ii_manip")

ROWS = 8


@pytest.fixture(scope="module")
def stiff_rows():
    theta, x0, th0 = box_rows(ROWS)
    kw = dict(controller="ii_ext", gains=STIFF, t_final=T_FINAL)
    auto = im.batch_sim(theta, x0, th0, method="auto", rtol=1e-8, atol=1e-10, **kw)
    default = im.batch_sim(theta, x0, th0, method="auto", **kw)
    return theta, x0, th0, auto, default


def test_auto_agrees_with_lsoda_on_the_stiff_rows(stiff_rows):
    theta, x0, th0, auto, _ = stiff_rows
    for i in range(ROWS):
        assert_row_agrees_with_reference(auto, i, theta, x0, th0)


def test_auto_switches_on_the_stiff_rows_and_counts_the_switches(stiff_rows):
    *_, auto = stiff_rows  # at the default tolerances
    assert auto.n_switch.dtype == np.int64 and auto.n_switch.shape == (ROWS,)
    # Some rows of the box hold Dormand-Prince's step at its stability limit in their
    # transient; a switch to Rodas5P takes a Jacobian, and its steps are attempts of the
    # budget like Dormand-Prince's.
    switched = auto.n_switch > 0
    assert np.any(switched), auto.n_switch
    assert np.all(auto.n_jac[switched] >= 1) and np.all(auto.n_lu[switched] >= 1)
    assert np.all(auto.n_lu <= auto.n_steps + auto.n_rejected)
    assert np.all(auto.status == im.Status.OK)
    # The rows that never switch are Dormand-Prince's, bit for bit.
    theta, x0, th0 = box_rows(ROWS)
    dp = im.batch_sim(theta, x0, th0, controller="ii_ext", gains=STIFF, t_final=T_FINAL)
    calm = ~switched
    assert np.all(auto.n_jac[calm] == 0)
    np.testing.assert_array_equal(auto.n_steps[calm], dp.n_steps[calm])
    np.testing.assert_array_equal(auto.state_final[calm], dp.state_final[calm])


def test_auto_is_dopri5_where_no_row_turns_stiff():
    theta, x0, th0 = box_rows(16)
    th0[:, 2] = theta[:, 2]  # theta_3 known, default gains
    t_eval = np.linspace(0.0, 20.0, 41)
    for controller in im.CONTROLLERS:
        kw = dict(controller=controller, t_final=20.0, t_eval=t_eval)
        auto = im.batch_sim(theta, x0, th0, method="auto", **kw)
        dp = im.batch_sim(theta, x0, th0, method="dopri5", **kw)
        assert np.all(dp.n_switch == 0), controller
        calm = auto.n_switch == 0
        # Under "ii_ext" some rows hold Dormand-Prince at its stability limit in their
        # transient and switch (there and back); the other laws' rows do not, on these rows
        # (on 300 rows of the box, 2 under "bs" do).
        assert np.all(calm) or controller == "ii_ext", (controller, auto.n_switch)
        assert np.all(auto.n_switch[~calm] == 2), (controller, auto.n_switch)
        assert np.all(auto.n_jac[calm] == 0) and np.all(auto.n_lu[calm] == 0), controller
        names = ("status", "n_steps", "n_rejected", "n_rhs", "state_final", "states", "u")
        for name in (*names, "iae", "ise", "u_energy", "u_peak", "settling_time"):
            got, want = getattr(auto, name)[calm], getattr(dp, name)[calm]
            np.testing.assert_array_equal(got, want, err_msg=f"{controller} {name}")


def test_simulate_runs_auto_and_reports_the_switches(stiff_rows):
    theta, x0, th0, _, auto = stiff_rows
    i = int(np.argmax(auto.n_switch > 0))
    tr = im.simulate(theta[i], x0[i], th0[i], controller="ii_ext", gains=STIFF, method="auto")
    assert isinstance(tr.n_switch, int) and tr.n_switch == auto.n_switch[i] >= 1
    assert tr.status == im.Status.OK and tr.n_steps == auto.n_steps[i]


def test_sweep_command_runs_auto(tmp_path, capsys):
    from ii_manip.cli import main
    from ii_manip.sweep import SweepResult

    out = tmp_path / "sweep"
    box = "--theta-low 0 0 0 --theta-high 0.3 0.3 0.3 --x0-low -1 0 0 --x0-high 1 0 0".split()
    argv = ["sweep", "--n", "4", "--controllers", "ii_ext", "--seed", "0", *box]
    argv += ["--t-final", "2", "--chunk-size", "2", "--method", "auto"]
    assert main([*argv, "--out", str(out), "--no-progress"]) == 0
    assert "auto" in capsys.readouterr().out
    loaded = SweepResult.load(out)
    one = im.batch_sim(
        loaded.theta, loaded.x0, loaded.theta_hat0, controller="ii_ext", t_final=2.0,
        method="auto",
    )  # fmt: skip
    np.testing.assert_array_equal(loaded.outputs["ii_ext"]["n_steps"], one.n_steps)
