"""The benchmark peers in ``benches/`` must stay correct, or their speeds mean nothing.

Each available peer is checked against scipy's DOP853 at rtol 1e-10 on a handful of
trajectories: four rows of the benchmark workload plus the two reference scenarios of the
model specification (theta3 unknown, which diverges in under a second, and theta3 known,
which regulates) and one more diverging row, so that status detection is exercised too.
The accuracy bounds are the runner's own gates. The numba and JAX parts are skipped when
those packages are missing; their compilation is most of this file's run time.

The backstepping ("bs") peers are checked the same way on the bs loop, and the SymPy-generated
law of ``bs_law.py`` against ii_manip's own right-hand side at random states: as plain Python
(needs SymPy only; building the law takes about a second) and, with numba, compiled.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))

import peer_numpy  # noqa: E402
import peer_scipy  # noqa: E402
import run  # noqa: E402
import workload as wl  # noqa: E402


def _cases() -> wl.Workload:
    base = wl.make_workload(4)
    theta = np.vstack([base.theta, [[0.1, 0.2, 0.3], [0.1, 0.2, 0.3], [0.5, 0.5, 0.5]]])
    x0 = np.vstack([base.x0, [[0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [-0.5, 0.5, 0.0]]])
    theta_hat0 = np.vstack([base.theta_hat0, [[0.0, 0.0, 0.0], [0.0, 0.0, 0.3], [0.0, 0.0, 0.0]]])
    return wl.Workload(theta, x0, theta_hat0)


EXPECTED_STATUS = [0, 0, 0, 0, 1, 0, 1]


@pytest.fixture(scope="module")
def cases() -> wl.Workload:
    return _cases()


@pytest.fixture(scope="module")
def reference(cases: wl.Workload) -> wl.PeerResult:
    return peer_scipy.reference(cases)


def _assert_agrees(res: wl.PeerResult, ref: wl.PeerResult, family: str) -> None:
    np.testing.assert_array_equal(res.status, ref.status)
    ok = ref.status == wl.Status.OK
    err = np.max(np.abs(res.state_final[ok] - ref.state_final[ok]))
    assert err <= run.ACCURACY_GATE[family], err
    np.testing.assert_array_equal(res.t_reached[ok], wl.T_FINAL)
    # A diverged row stops within one step of the reference's crossing time.
    div = ~ok
    assert np.all(np.abs(res.t_reached[div] - ref.t_reached[div]) < 2e-3)
    assert np.all(res.n_rhs > 0)


def test_workload_is_the_specified_draw() -> None:
    w = wl.make_workload(5)
    u = np.random.default_rng(12345).random((5, 5))
    np.testing.assert_array_equal(w.theta, 0.5 * u[:, :3])
    np.testing.assert_array_equal(w.x0[:, :2], u[:, 3:] - 0.5)
    np.testing.assert_array_equal(w.x0[:, 2], 0.0)
    np.testing.assert_array_equal(w.theta_hat0[:, :2], 0.0)
    np.testing.assert_array_equal(w.theta_hat0[:, 2], w.theta[:, 2])
    # A smaller batch is a prefix of a larger one.
    np.testing.assert_array_equal(wl.make_workload(3).y0, w.y0[:3])
    assert wl.rk4_step_count() == 20_000
    assert wl.rk4_step_count(1.0005, 1e-3) == 1001


def test_reference_statuses(reference: wl.PeerResult) -> None:
    # The model specification: theta3 unknown diverges in under a second, known regulates.
    np.testing.assert_array_equal(reference.status, EXPECTED_STATUS)
    assert reference.t_reached[4] < 1.0


def test_scipy_rk45_agrees(cases: wl.Workload, reference: wl.PeerResult) -> None:
    _assert_agrees(peer_scipy.solve(cases), reference, "dopri5")


def test_numpy_rk4_agrees(cases: wl.Workload, reference: wl.PeerResult) -> None:
    res = peer_numpy.rk4(cases)
    _assert_agrees(res, reference, "rk4")
    ok = reference.status == wl.Status.OK
    np.testing.assert_array_equal(res.n_rhs[ok], 4 * 20_000)


def test_numba_agrees(cases: wl.Workload, reference: wl.PeerResult) -> None:
    pytest.importorskip("numba")
    import peer_numba

    rk4 = peer_numba.rk4(cases)
    _assert_agrees(rk4, reference, "rk4")
    # Same RK4 arithmetic as the numpy peer, so the two agree to rounding.
    np.testing.assert_allclose(rk4.state_final, peer_numpy.rk4(cases).state_final, atol=1e-12)

    dp = peer_numba.dopri5(cases)
    _assert_agrees(dp, reference, "dopri5")
    # scipy's RK45 is the same Dormand-Prince pair with the same controller, norm and initial
    # step; only the end-of-interval rule differs (worth at most one step).
    rk45 = peer_scipy.solve(cases)
    assert np.all(np.abs(dp.n_rhs - rk45.n_rhs) <= 6)
    ok = reference.status == wl.Status.OK
    np.testing.assert_allclose(dp.state_final[ok], rk45.state_final[ok], atol=1e-9)


def test_jax_agrees(cases: wl.Workload, reference: wl.PeerResult) -> None:
    pytest.importorskip("jax")
    pytest.importorskip("diffrax")
    import peer_jax

    _assert_agrees(peer_jax.dopri5(cases), reference, "dopri5")
    counted, estimated = peer_jax.count_rhs_once(cases.theta[0], cases.y0[0], t_final=0.5)
    assert counted == estimated


# --------------------------------------------------------------------------------------------
# The backstepping ("bs") loop
# --------------------------------------------------------------------------------------------

#: Largest relative difference of the generated law from ii_manip's right-hand side, relative to
#: the largest component of the right-hand side (measured: 3e-14 on 2000 states).
LAW_RTOL = 1e-10
#: Largest final-state difference of the numba bs peer from batch_sim(controller="bs"): the same
#: step control, but the law's rounding differs, and on this loop that can change which steps
#: are taken (measured: 5.3e-5 at most on the first 1000 workload rows, in th3_hat).
BS_VS_CORE = 5e-4


@pytest.fixture(scope="module")
def im():
    return pytest.importorskip("ii_manip")


@pytest.fixture(scope="module")
def bs_cases(cases: wl.Workload) -> wl.Workload:
    """The cases above plus workload row 29, whose th3_hat starts at 7.6e-4 and is projected."""
    extra = wl.make_workload(30).subset(np.array([29]))
    return wl.Workload(
        np.vstack([cases.theta, extra.theta]),
        np.vstack([cases.x0, extra.x0]),
        np.vstack([cases.theta_hat0, extra.theta_hat0]),
    )


@pytest.fixture(scope="module")
def bs_reference(bs_cases: wl.Workload) -> wl.PeerResult:
    return peer_scipy.reference(bs_cases, controller="bs")


def _law_cases(n: int, seed: int) -> tuple:
    """Random states and true parameters; a quarter on the projection boundary th3_hat = 0."""
    rng = np.random.default_rng(seed)
    s = np.column_stack(
        [rng.uniform(-1.5, 1.5, (n, 3)), rng.uniform(-1.0, 1.0, (n, 2)), rng.uniform(0, 1, n)]
    )
    s[: n // 4, 5] = 0.0
    return s, rng.uniform(0.0, 0.5, (n, 3))


def _assert_law_matches_core(law, im) -> None:
    states, thetas = _law_cases(200, seed=7)
    projected = 0
    for s, theta in zip(states, thetas):
        want = im.closed_loop_rhs(s, theta, controller="bs")
        got = law(s, theta)
        scale = np.max(np.abs(want))
        np.testing.assert_allclose(got, want, rtol=LAW_RTOL, atol=LAW_RTOL * scale)
        projected += s[5] == 0.0 and want[5] == 0.0
    assert projected > 10  # the projection branch ran


def test_bs_scipy_law_matches_core(im) -> None:
    states, thetas = _law_cases(50, seed=8)
    for s, theta in zip(states, thetas):
        want = im.closed_loop_rhs(s, theta, controller="bs")
        got = peer_scipy.make_rhs_bs(theta)(0.0, s)
        np.testing.assert_allclose(got, want, rtol=LAW_RTOL, atol=LAW_RTOL * np.max(np.abs(want)))


def test_bs_generated_law_matches_core(im) -> None:
    pytest.importorskip("sympy")
    import bs_law

    rhs = bs_law.python_rhs()

    def law(s: np.ndarray, theta: np.ndarray) -> np.ndarray:
        out = np.empty(6)
        rhs(s, *(float(v) for v in theta), out)
        return out

    _assert_law_matches_core(law, im)


def test_bs_reference_regulates(bs_reference: wl.PeerResult) -> None:
    # Backstepping regulates every case, the unknown-theta3 scenario included.
    np.testing.assert_array_equal(bs_reference.status, wl.Status.OK)


def test_numba_bs_agrees(im, bs_cases: wl.Workload, bs_reference: wl.PeerResult) -> None:
    pytest.importorskip("numba")
    import peer_numba_bs

    _assert_law_matches_core(peer_numba_bs.rhs, im)

    res = peer_numba_bs.dopri5(bs_cases)
    np.testing.assert_array_equal(res.status, bs_reference.status)
    err = np.max(np.abs(res.state_final - bs_reference.state_final))
    assert err <= run.ACCURACY_GATE_BS["dopri5"], err
    np.testing.assert_array_equal(res.t_reached, wl.T_FINAL)

    core = im.batch_sim(
        bs_cases.theta, bs_cases.x0, bs_cases.theta_hat0, controller="bs", t_final=wl.T_FINAL
    )
    np.testing.assert_array_equal(res.status, core.status)
    np.testing.assert_allclose(res.state_final, core.state_final, rtol=0, atol=BS_VS_CORE)
    # The same step control: the step counts agree in total and, less closely, row by row (not
    # exactly: accept or reject can turn on the law's last bits, see benches/README.md; measured
    # on the 10^4 workload rows: under 1e-3 in total, at most 18 steps or 9.7 % in a row).
    # The peer counts 2 evaluations for the initial step and 6 per attempt.
    assert abs(res.n_steps.sum() - core.n_steps.sum()) <= 0.02 * core.n_steps.sum()
    assert np.all(np.abs(res.n_steps - core.n_steps) <= 0.15 * core.n_steps)
    assert np.all((res.n_rhs - 2) % 6 == 0)
