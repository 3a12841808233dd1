"""The stiff method "rodas5p" against an independent SciPy reference on the stiff "ii_ext" rows
(``stiff_reference``: the rows, the gains and LSODA's solution)."""

from __future__ import annotations

import numpy as np
import pytest
from stiff_reference import STIFF, T_FINAL, assert_row_agrees_with_reference, box_rows

im = pytest.importorskip("ii_manip")
from ii_manip.sweep.runner import DEFAULT_THETA, DEFAULT_X0  # noqa: E402

ROWS = 12


@pytest.fixture(scope="module")
def stiff_rows():
    theta, x0, th0 = box_rows(ROWS)
    kw = dict(controller="ii_ext", gains=STIFF, t_final=T_FINAL)
    dp = im.batch_sim(theta, x0, th0, **kw)
    ro = im.batch_sim(theta, x0, th0, method="rodas5p", rtol=1e-8, atol=1e-10, **kw)
    return theta, x0, th0, dp, ro


def test_rodas5p_agrees_with_lsoda_on_the_stiff_rows(stiff_rows):
    theta, x0, th0, dp, ro = stiff_rows
    # The rows are stiff: Dormand-Prince, at its defaults, runs out of steps on some of them.
    assert np.any(dp.status == im.Status.MAX_STEPS)
    for i in range(ROWS):
        assert im.Status(int(ro.status[i])) != im.Status.MAX_STEPS, i
        assert_row_agrees_with_reference(ro, i, theta, x0, th0)


def test_rodas5p_counts_its_jacobians_and_factorisations(stiff_rows):
    *_, dp, ro = stiff_rows
    ok = ro.status == im.Status.OK
    # One Jacobian per accepted point and the first (no new point fails on these rows), one
    # LU per attempt, seven evaluations per attempt plus the starting step's one.
    np.testing.assert_array_equal(ro.n_jac[ok], ro.n_steps[ok] + 1)
    np.testing.assert_array_equal(ro.n_lu, ro.n_steps + ro.n_rejected)
    np.testing.assert_array_equal(ro.n_rhs[ok], 7 * (ro.n_steps[ok] + ro.n_rejected[ok]) + 1)
    assert np.all(dp.n_jac == 0) and np.all(dp.n_lu == 0)


# ------------------------------------------------------------------------------------------
# the method wherever one is chosen: sweeps, maps and their commands
# ------------------------------------------------------------------------------------------


def test_sweep_command_runs_rodas5p(tmp_path, capsys):
    from ii_manip.cli import main
    from ii_manip.sweep import SweepResult, sweep

    out = tmp_path / "sweep"
    box = "--theta-low 0 0 0 --theta-high 0.3 0.3 0.3 --x0-low -1 0 0 --x0-high 1 0 0".split()
    argv = ["sweep", "--n", "6", "--controllers", "ii_ext", "--seed", "0", *box]
    argv += ["--t-final", "2", "--chunk-size", "3", "--method", "rodas5p"]
    assert main([*argv, "--out", str(out), "--no-progress"]) == 0
    assert "rodas5p" in capsys.readouterr().out
    loaded = SweepResult.load(out)
    expected = sweep(
        6,
        controllers=("ii_ext",),
        theta=DEFAULT_THETA,
        x0=DEFAULT_X0,
        seed=0,
        t_final=2.0,
        chunk_size=3,
        method="rodas5p",
        progress=False,
    )
    assert loaded.equals(expected)
    # the rows are Rodas5P's: those of batch_sim with the method, and not Dormand-Prince's
    ro = im.batch_sim(
        loaded.theta, loaded.x0, loaded.theta_hat0, controller="ii_ext", t_final=2.0,
        method="rodas5p",
    )  # fmt: skip
    dp = im.batch_sim(loaded.theta, loaded.x0, loaded.theta_hat0, controller="ii_ext", t_final=2.0)
    got = loaded.outputs["ii_ext"]
    np.testing.assert_array_equal(got["n_steps"], ro.n_steps)
    np.testing.assert_array_equal(got["iae"], ro.iae)
    assert not np.array_equal(got["n_steps"], dp.n_steps)


def test_roa_command_runs_rodas5p(tmp_path, capsys):
    from ii_manip.cli import main
    from ii_manip.sweep import roa

    data = tmp_path / "roa.npz"
    argv = ["roa", "--controllers", "ii_ext", "--grid", "4", "3", "--t-final", "2"]
    argv += ["--x1-range", "-1", "1", "--x2-range", "-2", "2", "--theta-hat0", "zero"]
    argv += ["--method", "rodas5p", "--out", str(tmp_path / "roa.png"), "--data", str(data)]
    assert main([*argv, "--no-progress"]) == 0
    assert "rodas5p" in capsys.readouterr().out
    theta = np.array([0.1, 0.2, 0.3])
    expected = roa("ii_ext", theta, "zero", (-1.0, 1.0), (-2.0, 2.0), (4, 3), t_final=2.0,
                   method="rodas5p")  # fmt: skip
    with np.load(data) as z:
        np.testing.assert_array_equal(z["status_ii_ext"], expected.status)
        np.testing.assert_array_equal(z["settling_time_ii_ext"], expected.settling_time)
    x1, x2 = np.meshgrid(np.linspace(-1.0, 1.0, 4), np.linspace(-2.0, 2.0, 3))
    x0 = np.column_stack([x1.ravel(), x2.ravel(), np.zeros(x1.size)])
    one = im.batch_sim(theta, x0, np.zeros(3), controller="ii_ext", t_final=2.0, method="rodas5p")
    np.testing.assert_array_equal(expected.status.ravel(), one.status)
    np.testing.assert_array_equal(expected.settling_time.ravel(), one.settling_time)
