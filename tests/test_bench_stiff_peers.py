"""The stiff benchmark's SciPy peers (``benches/peer_scipy_stiff.py``) must solve the problem the
package solves and count what they claim, or the peers table compares nothing.

The peers' "ii_ext" law is checked against ii_manip's own right-hand side at random states, as
plain Python (always) and compiled (with numba); its counting against SciPy's own counters on
a short solve; and its outcomes and final states against ``batch_sim``'s Rodas5P on a few of the
benchmark's stiff rows.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import reference_models as rm  # noqa: E402

im = pytest.importorskip("ii_manip")
pytest.importorskip("scipy")

import peer_scipy_stiff as ps  # noqa: E402
import stiff_rodas5p  # noqa: E402
from ii_manip.sweep.runner import DEFAULT_THETA, DEFAULT_X0  # noqa: E402
from ii_manip.sweep.sampling import sample_inputs  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

STIFF = stiff_rodas5p.STIFF
GAINS = ps.gains_vector(STIFF)
#: Largest difference of the peers' law from ii_manip's right-hand side, relative to the largest
#: component of the right-hand side (measured: 5e-14 on 500 states).
LAW_RTOL = 1e-10


def _law_cases(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random 7-states (x4 = u included) and true parameters."""
    rng = np.random.default_rng(seed)
    s = np.column_stack(
        [rng.uniform(-1.5, 1.5, (n, 3)), rng.uniform(-1.0, 1.0, (n, 3)), rng.uniform(-5, 5, n)]
    )
    return s, rng.uniform(0.0, 0.5, (n, 3))


def _assert_law_matches_core(law) -> None:
    states, thetas = _law_cases(300, seed=11)
    checked = singular = 0
    for s, theta in zip(states, thetas):
        got = np.empty(ps.STATE_DIM)
        law(s, theta, GAINS, got)
        try:
            want = im.closed_loop_rhs(s, theta, controller="ii_ext", gains=STIFF)
        except ValueError:  # singular estimated input gain: no finite control
            assert np.all(np.isnan(got))
            singular += 1
            continue
        scale = np.max(np.abs(want))
        np.testing.assert_allclose(got, want, rtol=LAW_RTOL, atol=LAW_RTOL * scale)
        checked += 1
    assert checked > 200 and singular > 10


def test_the_workload_plant_is_the_default_plant():
    # The peers' law takes the workload's constants; the stiff rows run on PlantParams().
    p = im.PlantParams()
    assert (p.D, p.M, p.B, p.Km, p.H, p.N) == (1.0, 0.05, 1.0, 10.0, 0.5, 10.0)


def test_the_law_matches_the_core():
    _assert_law_matches_core(ps.law)


def test_the_compiled_law_matches_the_core():
    pytest.importorskip("numba")
    assert ps.COMPILED and ps.rhs is not ps.law
    _assert_law_matches_core(ps.rhs)


def test_a_singular_input_gain_gives_nan():
    # vt3 = th3_hat = -1 at x3 = 1 (x4 = 0): 1 + vt3 x3^2 = 0.
    s = np.array([0.1, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0])
    with pytest.raises(ValueError):
        im.closed_loop_rhs(s, [0.1, 0.1, 0.1], controller="ii_ext", gains=STIFF)
    out = np.zeros(ps.STATE_DIM)
    ps.rhs(s, np.array([0.1, 0.1, 0.1]), GAINS, out)
    assert np.all(np.isnan(out))


def _rows(k: int) -> tuple[np.ndarray, ...]:
    theta, x0, th0 = sample_inputs(0, np.arange(k), DEFAULT_THETA, DEFAULT_X0, "zero")
    y0 = np.array(
        [[*x0[i], *th0[i], rm.ii_ext_initial_input(x0[i], th0[i], None, STIFF)] for i in range(k)]
    )
    return theta, x0, th0, y0


def test_the_initial_input_is_the_packages():
    x0 = np.array([[0.5, 0.3, 0.2]])
    th0 = np.array([[0.05, 0.1, 0.2]])
    r = im.batch_sim(
        np.array([[0.1, 0.2, 0.3]]), x0, th0, controller="ii_ext", gains=STIFF, t_eval=[0.0]
    )
    want = rm.ii_ext_initial_input(x0[0], th0[0], None, STIFF)
    assert want != 0.0
    np.testing.assert_allclose(r.states[0, 0, 6], want, rtol=1e-13)


@pytest.mark.parametrize("method", ps.METHODS)
def test_the_counts_are_scipys(method):
    # Row 2 of the benchmark: both methods form Jacobians in its first 0.6 s (6 and 29).
    theta, _, _, y0 = (a[2:3] for a in _rows(3))
    calls = 0

    def f(_t, y):
        nonlocal calls
        calls += 1
        out = np.empty(ps.STATE_DIM)
        ps.law(y, theta[0], GAINS, out)
        return out

    t_final = 0.6
    sol = solve_ivp(f, (0.0, t_final), y0[0], method=method, rtol=1e-6, atol=1e-9)
    assert sol.status == 0 and sol.njev > 0
    if method == "LSODA":
        # ODEPACK counts its difference Jacobians' evaluations in nfev.
        assert calls == sol.nfev
        outside = sol.nfev - ps.STATE_DIM * sol.njev
    else:
        # SciPy's num_jac calls the function outside nfev: 7 per Jacobian, a few more to refine.
        assert sol.nfev + ps.STATE_DIM * sol.njev <= calls <= sol.nfev + 2 * ps.STATE_DIM * sol.njev
        outside = sol.nfev
    got = ps.solve(
        method,
        theta,
        y0,
        GAINS,
        rtol=1e-6,
        atol=1e-9,
        t_final=t_final,
        jac_rhs=stiff_rodas5p.JAC_RHS,
    )
    assert got.ok.tolist() == [True]
    assert got.n_rhs.tolist() == [calls]
    assert got.njev.tolist() == [sol.njev]
    assert got.rhs_eq.tolist() == [outside + stiff_rodas5p.JAC_RHS * sol.njev]
    np.testing.assert_array_equal(got.state_final[0], sol.y[:, -1])
    assert got.wall[0] > 0.0


@pytest.mark.parametrize("method", ps.METHODS)
def test_the_peers_solve_the_packages_rows(method):
    theta, x0, th0, y0 = _rows(3)
    t_final = 1.0
    core = im.batch_sim(
        theta, x0, th0, controller="ii_ext", gains=STIFF, method="rodas5p", t_final=t_final
    )
    assert np.all(core.status == im.Status.OK)
    got = ps.solve(method, theta, y0, GAINS, rtol=1e-6, atol=1e-9, t_final=t_final, jac_rhs=8)
    assert np.all(got.ok)
    # Both at rtol 1e-6: the final states agree to a few times the tolerances' scale (measured
    # on these rows: below 1e-6).
    np.testing.assert_allclose(got.state_final, core.state_final, rtol=0, atol=1e-4)


def test_diverging_and_unknown_methods():
    with pytest.raises(ValueError, match="method"):
        ps.solve(
            "BDF",
            np.zeros((1, 3)),
            np.zeros((1, 7)),
            GAINS,
            rtol=1e-6,
            atol=1e-9,
            t_final=1.0,
            jac_rhs=8,
        )
    # A row that starts just inside the divergence bound crosses it at once: the terminal
    # event ends it, not OK.
    theta, _, _, y0 = _rows(1)
    y0 = y0.copy()
    y0[0, 0] = 0.999e4
    got = ps.solve("LSODA", theta, y0, GAINS, rtol=1e-6, atol=1e-9, t_final=1.0, jac_rhs=8)
    assert got.ok.tolist() == [False]
