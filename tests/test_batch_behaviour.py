"""Behaviour of batches: row independence, determinism, failure reporting, result layout.

Each trajectory of a batch is integrated on its own, so a row's result may depend on nothing
but its own inputs and the shared options: not on the other rows, their failures, the batch
size, the row position or the number of threads. All comparisons here are bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import ii_manip as im
import numpy as np
import pytest
from states import full_state

THETA = np.array([0.1, 0.2, 0.3])
# Scenario B of the model specification (theta3 unknown) diverges in under a second under both
# I&I laws; scenario A (th3_hat(0) = theta3) and its neighbours regulate.
SCENARIO_B = (np.array([0.5, 0.0, 0.0]), np.array([0.0, 0.0, 0.0]))
DIVERGING_ROW = 2

PER_ROW = (
    "status",
    "t_reached",
    "state_final",
    "n_steps",
    "n_rejected",
    "n_rhs",
    "n_jac",
    "n_lu",
    "n_switch",
    "settling_time",
    "overshoot",
    "iae",
    "ise",
    "u_energy",
    "u_peak",
    "est_error",
)
METRICS = ("settling_time", "overshoot", "iae", "ise", "u_energy", "u_peak", "est_error")


def mixed_batch(n: int = 6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (theta, x0, theta_hat0) with regulating rows and the diverging scenario B."""
    theta = np.tile(THETA, (n, 1))
    x0 = np.linspace([0.5, 0.0, 0.0], [-0.5, 0.3, -0.2], n)
    theta_hat0 = np.tile([0.0, 0.0, 0.3], (n, 1))
    x0[DIVERGING_ROW], theta_hat0[DIVERGING_ROW] = SCENARIO_B
    return theta, x0, theta_hat0


def random_batch(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return a random batch; rows with th3_hat(0) != theta3 may fail under I&I."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0.0, 0.5, (n, 3))
    x0 = rng.uniform(-1.0, 1.0, (n, 3))
    theta_hat0 = rng.uniform(-0.5, 0.5, (n, 3))
    known = rng.random(n) < 0.7
    theta_hat0[known, 2] = theta[known, 2]
    return theta, x0, theta_hat0


def rows_of(res: im.BatchResult, idx: Any) -> dict[str, np.ndarray]:
    """Return the per-row arrays of ``res`` restricted to rows ``idx``."""
    out = {name: getattr(res, name)[idx] for name in PER_ROW}
    if res.states is not None:
        out["states"] = res.states[idx]
        out["u"] = res.u[idx]
    return out


def assert_rows_identical(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for name in a:
        va, vb = np.asarray(a[name]), np.asarray(b[name])
        assert va.dtype == vb.dtype and va.shape == vb.shape, name
        assert np.array_equal(va, vb, equal_nan=va.dtype.kind == "f"), name


def assert_results_identical(a: im.BatchResult, b: im.BatchResult) -> None:
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if va is None or vb is None:
            assert va is None and vb is None, f.name
        else:
            assert va.dtype == vb.dtype and va.shape == vb.shape, f.name
            assert np.array_equal(va, vb, equal_nan=va.dtype.kind == "f"), f.name


@pytest.mark.parametrize("method", im.METHODS)
@pytest.mark.parametrize("controller", ["ii", "ii_paper"])
def test_failing_row_is_isolated(controller, method):
    theta, x0, th0 = mixed_batch()
    opts: dict[str, Any] = {
        "controller": controller,
        "method": method,
        "t_final": 5.0,
        "t_eval": np.linspace(0.0, 5.0, 101),
    }
    res = im.batch_sim(theta, x0, th0, **opts)
    status = res.status
    # A fixed rk4 step can jump from finite to overflow, which is NONFINITE rather than DIVERGED.
    assert status[DIVERGING_ROW] in (im.Status.DIVERGED, im.Status.NONFINITE)
    assert res.t_reached[DIVERGING_ROW] < 1.0
    if status[DIVERGING_ROW] == im.Status.DIVERGED:
        # The status is that of the step which crossed the bound, and state_final is its end.
        assert np.max(np.abs(res.state_final[DIVERGING_ROW])) > 1e4
    assert np.isnan(res.settling_time[DIVERGING_ROW])
    for name in METRICS[1:]:
        # Defined on [0, t_reached]; a diverging fixed step can make them huge, so not finite.
        assert not np.isnan(getattr(res, name)[DIVERGING_ROW]), name

    others = [i for i in range(len(res)) if i != DIVERGING_ROW]
    assert np.all(status[others] == im.Status.OK)
    assert np.all(res.t_reached[others] == 5.0)
    for i in others:
        alone = im.batch_sim(theta[i], x0[i : i + 1], th0[i : i + 1], **opts)
        assert_rows_identical(rows_of(res, [i]), rows_of(alone, [0]))


@pytest.mark.parametrize("method", im.METHODS)
def test_samples_after_failure_are_nan(method):
    theta, x0, th0 = mixed_batch()
    t_eval = np.linspace(0.0, 2.0, 401)
    res = im.batch_sim(theta, x0, th0, method=method, t_final=2.0, t_eval=t_eval)
    t_fail = res.t_reached[DIVERGING_ROW]
    assert res.status[DIVERGING_ROW] != im.Status.OK and 0.0 < t_fail < 2.0
    after = res.t > t_fail
    assert after.any() and (~after).any()
    assert np.all(np.isnan(res.states[DIVERGING_ROW, after]))
    assert np.all(np.isnan(res.u[DIVERGING_ROW, after]))
    # Samples up to the failure come from accepted steps and are finite.
    assert np.all(np.isfinite(res.states[DIVERGING_ROW, ~after]))
    assert np.all(np.isfinite(res.u[DIVERGING_ROW, ~after]))
    assert np.all(np.isfinite(np.delete(res.states, DIVERGING_ROW, axis=0)))


@pytest.mark.parametrize(
    ("controller", "method"), [("ii", "dopri5"), ("ii_paper", "rk4"), ("bs", "dopri5")]
)
def test_results_do_not_depend_on_threads(controller, method):
    theta, x0, th0 = random_batch(24, seed=1)
    opts: dict[str, Any] = {
        "controller": controller,
        "method": method,
        "t_final": 3.0,
        "dt": 2e-3,
        "t_eval": np.linspace(0.0, 3.0, 31),
    }
    one = im.batch_sim(theta, x0, th0, num_threads=1, **opts)
    two = im.batch_sim(theta, x0, th0, num_threads=2, **opts)
    default = im.batch_sim(theta, x0, th0, **opts)
    assert_results_identical(one, two)
    assert_results_identical(one, default)


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_sub_batch_equals_rows_of_full_batch(controller):
    theta, x0, th0 = random_batch(20, seed=2)
    opts: dict[str, Any] = {
        "controller": controller,
        "t_final": 3.0,
        "t_eval": np.linspace(0.0, 3.0, 16),
    }
    full = im.batch_sim(theta, x0, th0, **opts)
    if controller not in ("bs", "ii_ext"):
        # The random batch must exercise failures next to successes ("bs" and "ii_ext", which
        # adapt theta3 and start regular, survive all of it).
        assert np.any(full.status != im.Status.OK) and np.any(full.status == im.Status.OK)
    for idx in ([3, 7, 11], slice(5, 13), [19, 0]):
        sub = im.batch_sim(theta[idx], x0[idx], th0[idx], num_threads=2, **opts)
        assert_rows_identical(rows_of(sub, slice(None)), rows_of(full, idx))


@pytest.mark.parametrize("method", im.METHODS)
@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_simulate_equals_row_zero_of_batch(controller, method):
    theta, x0, th0 = mixed_batch()
    opts: dict[str, Any] = {"controller": controller, "method": method, "t_final": 1.5}
    traj = im.simulate(theta[0], x0[0], th0[0], **opts)

    # Default t_eval: a 0.01 s grid on [0, t_final].
    assert traj.t[0] == 0.0 and traj.t[-1] == 1.5 and len(traj.t) == 151
    assert np.allclose(np.diff(traj.t), 0.01, rtol=0, atol=1e-12)

    res = im.batch_sim(theta, x0, th0, t_eval=traj.t, **opts)
    assert isinstance(traj.status, im.Status) and traj.status == res.status[0]
    for name in ("t_reached", *METRICS):
        got, want = getattr(traj, name), getattr(res, name)[0]
        assert isinstance(got, float), name
        assert got == want or (math.isnan(got) and math.isnan(want)), name
    for name in ("n_steps", "n_rejected", "n_rhs", "n_jac", "n_lu", "n_switch"):
        got = getattr(traj, name)
        assert isinstance(got, int) and got == getattr(res, name)[0], name
    assert np.array_equal(traj.state_final, res.state_final[0])
    assert np.array_equal(traj.t, res.t)
    assert np.array_equal(traj.states, res.states[0], equal_nan=True)
    assert np.array_equal(traj.u, res.u[0], equal_nan=True)


def test_batch_result_layout():
    theta, x0, th0 = mixed_batch(5)
    n, n_t = 5, 21
    res = im.batch_sim(theta, x0, th0, t_final=2.0, t_eval=np.linspace(0.0, 2.0, n_t))
    assert isinstance(res, im.BatchResult) and len(res) == n
    expected = {
        "status": ((n,), np.int8),
        "t_reached": ((n,), np.float64),
        "state_final": ((n, 6), np.float64),
        "n_steps": ((n,), np.int64),
        "n_rejected": ((n,), np.int64),
        "n_rhs": ((n,), np.int64),
        "n_jac": ((n,), np.int64),
        "n_lu": ((n,), np.int64),
        "n_switch": ((n,), np.int64),
        "load_estimate": ((n,), np.float64),
        "t": ((n_t,), np.float64),
        "states": ((n, n_t, 6), np.float64),
        "u": ((n, n_t), np.float64),
        **{name: ((n,), np.float64) for name in METRICS},
    }
    assert {f.name for f in dataclasses.fields(res)} == set(expected)
    for name, (shape, dtype) in expected.items():
        value = getattr(res, name)
        assert isinstance(value, np.ndarray), name
        assert value.shape == shape and value.dtype == dtype, (name, value.shape, value.dtype)
    assert set(np.unique(res.status)) <= {int(s) for s in im.Status}
    assert np.array_equal(res.t, np.linspace(0.0, 2.0, n_t))
    # The first sample is the initial state, exactly.
    assert np.array_equal(res.states[:, 0, :3], x0)
    assert np.array_equal(res.states[:, 0, 3:], th0)
    assert np.all(res.n_steps > 0) and np.all(res.n_rhs > res.n_steps)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.status = res.status  # type: ignore[misc]

    bare = im.batch_sim(theta, x0, th0, t_final=2.0)
    assert bare.t is None and bare.states is None and bare.u is None
    assert_rows_identical(
        {k: v for k, v in rows_of(bare, slice(None)).items()},
        {k: v for k, v in rows_of(res, slice(None)).items() if k not in ("states", "u")},
    )


@pytest.mark.parametrize(
    ("t_final", "dt"), [(1.0, 1e-3), (1.0, 0.1), (1.0, 0.3), (2.5, 0.01), (0.7, 0.02)]
)
def test_rk4_step_count(t_final, dt):
    theta, x0, th0 = mixed_batch()
    keep = [i for i in range(len(theta)) if i != DIVERGING_ROW]
    res = im.batch_sim(
        theta[keep], x0[keep], th0[keep], method="rk4", dt=dt, t_final=t_final, controller="ii"
    )
    assert np.all(res.status == im.Status.OK)
    assert np.all(res.t_reached == t_final)
    assert np.all(res.n_steps == math.ceil(t_final / dt)), (res.n_steps, math.ceil(t_final / dt))
    assert np.all(res.n_rejected == 0)
    assert np.all(res.n_rhs >= 4 * res.n_steps)


@pytest.mark.parametrize("method", im.METHODS)
@pytest.mark.parametrize("max_steps", [1, 10, 57])
def test_max_steps_stops_the_row(method, max_steps):
    theta, x0, th0 = mixed_batch()
    keep = [i for i in range(len(theta)) if i != DIVERGING_ROW]
    t_eval = np.linspace(0.0, 20.0, 201)
    res = im.batch_sim(
        theta[keep],
        x0[keep],
        th0[keep],
        method=method,
        t_final=20.0,
        max_steps=max_steps,
        t_eval=t_eval,
    )
    assert np.all(res.status == im.Status.MAX_STEPS)
    assert np.all(res.n_steps + res.n_rejected <= max_steps)
    assert np.all(res.t_reached < 20.0)
    assert np.all(np.isfinite(res.state_final))
    assert np.all(np.isnan(res.settling_time))
    after = res.t[None, :] > res.t_reached[:, None]
    assert np.all(np.isnan(res.states[after]))
    if method == "rk4":
        assert np.all(res.n_steps == max_steps) and np.all(res.n_rejected == 0)
        assert np.allclose(res.t_reached, max_steps * 1e-3, rtol=1e-12)


@pytest.mark.parametrize(
    ("controller", "method"),
    [
        ("ii", "dopri5"),
        # The diverging row's last rk4 step ends near 1e198 (x2 ~ 8e65 cubed): the error norm
        # must be computed scaled, or it overflows to inf.
        ("ii", "rk4"),
        ("ii_paper", "dopri5"),
        ("ii_paper", "rk4"),
        ("bs", "dopri5"),
        ("bs", "rk4"),
    ],
)
def test_est_error_is_taken_at_t_reached(controller, method):
    """est_error = |th_hat + beta(x) - theta| (I&I) or |th_hat - theta| (bs) at state_final.

    This holds for failed rows too, however large their final state: the norm of a vector of
    finite components is finite unless it exceeds the float range.
    """
    theta, x0, th0 = mixed_batch()
    res = im.batch_sim(theta, x0, th0, controller=controller, method=method, t_final=3.0)
    s = res.state_final
    err = s[:, 3:] - theta
    if controller != "bs":
        gains = im.IIGains()
        err[:, 0] += gains.k1 * s[:, 0] ** 3
        err[:, 1] += gains.k2 * s[:, 1] ** 3
    # math.hypot scales internally, so it cannot overflow on a representable result.
    expected = np.array([math.hypot(*row) for row in err])
    assert np.all(np.isfinite(expected))
    np.testing.assert_allclose(res.est_error, expected, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("method", im.METHODS)
@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_singular_initial_row_fails_alone(controller, method):
    """A row starting at 1 + th3_hat x3^2 < 0 is SINGULAR_INPUT at t = 0; the others run on.

    ("ii_ext"'s gain 1 + vartheta3 x3^2 is then negative too, whatever x4(0) it chooses.)
    """
    theta, x0, th0 = mixed_batch()
    x0[DIVERGING_ROW], th0[DIVERGING_ROW] = [0.0, 0.0, 1.0], [0.0, 0.0, -2.0]
    opts: dict[str, Any] = {"controller": controller, "method": method, "t_final": 1.0}
    res = im.batch_sim(theta, x0, th0, t_eval=[0.0, 0.5, 1.0], **opts)
    s0 = full_state(np.concatenate([x0[DIVERGING_ROW], th0[DIVERGING_ROW]]), controller)
    assert res.status[DIVERGING_ROW] == im.Status.SINGULAR_INPUT
    assert res.t_reached[DIVERGING_ROW] == 0.0 and res.n_steps[DIVERGING_ROW] == 0
    assert np.array_equal(res.state_final[DIVERGING_ROW], s0)
    # The t = 0 sample is the initial state; u is undefined there, and nothing follows.
    assert np.array_equal(res.states[DIVERGING_ROW, 0], s0)
    assert np.all(np.isnan(res.states[DIVERGING_ROW, 1:])) and np.all(
        np.isnan(res.u[DIVERGING_ROW])
    )
    # (Other rows may fail on their own: "bs" is stiff for rk4 at the default dt.)
    others = [i for i in range(len(res)) if i != DIVERGING_ROW]
    alone = im.batch_sim(theta[others], x0[others], th0[others], t_eval=[0.0, 0.5, 1.0], **opts)
    assert_rows_identical(rows_of(res, others), rows_of(alone, slice(None)))
