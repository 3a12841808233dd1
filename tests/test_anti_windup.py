"""ii_ext's anti-windup in the compiled core: x4 (the voltage the plant receives) confined to
the row's voltage limit by projecting v = x4' smoothly over a layer below the limit, the
estimation-error identity kept under the limit, and the law without it (``anti_windup=False``)
unchanged.

The pointwise identity at states on the limit is checked in the core's own tests
(``crates/ii_core/tests/anti_windup.rs``); the SymPy derivation of the projected loop is in
``test_ii_ext_derivation.py``. Here: the gains' argument, trajectories against the scipy
reference with the projection, and invariants along random trajectories (Hypothesis).
"""

from __future__ import annotations

import ii_manip as im
import numpy as np
import pytest
import reference_models as rm
from hypothesis import given, settings
from hypothesis import strategies as st
from ii_manip.controllers import REGISTRY

EXT = "ii_ext"
OFF = im.IIExtGains(anti_windup=False)
GRID = np.linspace(0.0, 20.0, 401)


def z3_of(states: np.ndarray, theta3: float, g: im.IIExtGains) -> np.ndarray:
    """z3 = theta_hat3 + gamma3 M0 x3^3 x4 / 3 - theta3 along states of shape (..., 7)."""
    m0 = im.PlantParams().M0
    return states[..., 5] + g.gamma3 * m0 * states[..., 2] ** 3 * states[..., 6] / 3.0 - theta3


@pytest.mark.parametrize("bad", ["yes", 1, 0, 1.0, None, [True]])
def test_anti_windup_must_be_a_boolean(bad):
    with pytest.raises(ValueError, match=r"^gains\.anti_windup: expected True or False"):
        im.IIExtGains(anti_windup=bad)


def test_anti_windup_is_on_by_default_and_a_flag_for_the_core():
    assert im.IIExtGains().anti_windup is True
    assert im.IIExtGains(anti_windup=np.bool_(False)).anti_windup is False
    at = REGISTRY[EXT].gain_names.index("anti_windup")
    assert im.IIExtGains().as_tuple()[at] == 1.0 and OFF.as_tuple()[at] == 0.0


def test_without_a_limit_anti_windup_changes_no_bit():
    rng = np.random.default_rng(5)
    theta = rng.uniform(0.0, 0.3, (16, 3))
    x0 = np.c_[rng.uniform(-1.0, 1.0, 16), np.zeros((16, 2))]
    on = im.batch_sim(theta, x0, controller=EXT, t_eval=GRID)
    off = im.batch_sim(theta, x0, controller=EXT, gains=OFF, t_eval=GRID)
    for name in ("status", "states", "u", "n_rhs", "state_final"):
        np.testing.assert_array_equal(getattr(on, name), getattr(off, name), err_msg=name)


@pytest.mark.parametrize("u_max", [12.0, 5.0])
def test_limited_rows_match_the_reference_with_the_projection(u_max):
    """Rows that ride the limit, against the scipy reference (DOP853 on the projected rate,
    which is continuous, so no events) at rtol 1e-10: the core at rtol 1e-9 agrees to ~1e-5
    of each state's running peak."""
    rows = [((0.1, 0.2, 0.3), (0.9, 0.0, 0.0)), ((0.25, 0.05, 0.2), (-0.8, 0.0, 0.0))]
    t_eval = np.linspace(0.0, 10.0, 201)
    for theta, x0 in rows:
        res = im.batch_sim(
            theta, x0, controller=EXT, t_final=10.0, rtol=1e-9, atol=1e-12, u_max=u_max,
            t_eval=t_eval,
        )  # fmt: skip
        ref = rm.simulate(
            EXT, theta, x0, t_final=10.0, t_eval=t_eval, rtol=1e-10, atol=1e-12, u_max=u_max
        )
        assert ref.status == "ok" and im.Status(int(res.status[0])) == im.Status.OK
        got, want = res.states[0], ref.states
        # the row rides the limit: x4 enters the projection's layer below it, and stays
        # within the limit up to the reference's own tolerance (its dense output between
        # steps can pass the limit by rounding: 5.000000000000011 for u_max = 5 on one CPU)
        assert (1.0 - rm.AW_LAYER) * u_max <= np.max(np.abs(want[:, 6])) <= u_max * (1 + 1e-10)
        peak = np.maximum.accumulate(np.maximum(np.abs(want), 1.0), axis=0)
        err = np.max(np.abs(got - want) / peak, axis=0)
        assert np.all(err <= 1e-5), (theta, x0, err)


def test_the_unaware_law_is_kept_and_winds_up():
    """anti_windup=False: x4 leaves the limit while the plant receives the clipped input, and
    the run agrees with the reference's law without the projection until it blows up (the
    core ends it MAX_STEPS at about t = 0.11 s, crawling towards the blow-up)."""
    res = im.batch_sim(
        (0.1, 0.2, 0.3), (0.9, 0.0, 0.0), controller=EXT, gains=OFF, u_max=5.0, t_eval=GRID
    )
    x4 = res.states[0, :, 6]
    beyond = np.abs(x4) > 5.0
    assert beyond.any()
    np.testing.assert_array_equal(res.u[0, beyond], np.clip(x4[beyond], -5.0, 5.0))
    early = np.linspace(0.0, 0.08, 33)
    got = im.batch_sim(
        (0.1, 0.2, 0.3), (0.9, 0.0, 0.0), controller=EXT, gains=OFF, u_max=5.0, t_eval=early,
        t_final=0.08, rtol=1e-9, atol=1e-12,
    )  # fmt: skip
    ref = rm.simulate(
        EXT,
        (0.1, 0.2, 0.3),
        (0.9, 0.0, 0.0),
        t_final=0.08,
        t_eval=early,
        u_max=5.0,
        rtol=1e-10,
        atol=1e-12,
        gains=rm.IIExtGains(anti_windup=False),
    )
    assert np.max(np.abs(ref.states[:, 6])) > 5.0  # the reference winds up too
    np.testing.assert_allclose(got.states[0], ref.states, rtol=1e-5, atol=1e-6)


@settings(max_examples=20, deadline=None)
@given(
    theta=st.tuples(st.floats(0.0, 0.3), st.floats(0.0, 0.3), st.floats(0.0, 0.3)),
    x1=st.floats(-1.0, 1.0),
    u_max=st.floats(3.0, 12.0),
)
def test_x4_within_the_limit_and_z3_shrinking_along_trajectories(theta, x1, u_max):
    res = im.batch_sim(theta, (x1, 0.0, 0.0), controller=EXT, u_max=u_max, t_eval=GRID)
    s = res.states[0]
    s = s[~np.isnan(s[:, 0])]
    # The flow never leaves the limit (x4' is 0 or inward on it); the numerical solution keeps
    # that to its integration error: Dormand-Prince's weights are not all positive
    # (b5 = -2187/6784) and neither is its dense output's, so a step or a sample on the limit
    # can land slightly beyond it. Allowed: 100 rtol (1e-6) of u_max; measured at most
    # 2.5e-5 u_max over 10^3 rows of the default box (benches/ii_ext_anti_windup.py).
    assert np.all(np.abs(s[:, 6]) <= u_max * (1.0 + 100 * 1e-6))
    # the plant receives x4 itself, clipped only where an integration error carried it past
    u = res.u[0, : s.shape[0]]
    np.testing.assert_array_equal(u, np.clip(s[:, 6], -u_max, u_max))
    # z3(t) = z3(0) exp(-gamma3 int phi3^2): one sign, |z3| not increasing, to the integration
    # error of the terms z3 is made of (theta_hat3 and beta3 = gamma3 M0 x3^3 x4 / 3, each
    # integrated to rtol 1e-6 of its size, which can be 10^4 times |z3|): ten times rtol of
    # their largest size along the run
    g = im.IIExtGains()
    m0 = im.PlantParams().M0
    beta3 = g.gamma3 * m0 * s[:, 2] ** 3 * s[:, 6] / 3.0
    scale = max(float(np.max(np.abs(s[:, 5]) + np.abs(beta3))), theta[2], 1e-3)
    tol = 10 * 1e-6 * scale
    z3 = z3_of(s, theta[2], g)
    assert np.all(z3 * np.sign(z3[0]) >= -tol)
    assert np.all(np.diff(np.abs(z3)) <= tol)
