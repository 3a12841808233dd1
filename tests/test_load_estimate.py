"""Load-torque estimation in the compiled core ("ii" with ``IIGains(k_load > 0)``).

With a constant load d0 (N m) on the joint, the estimation errors z = vartheta - theta
(vartheta = theta_hat + beta(x)) and z4 = theta_hat4 + k_load*x2 - d0 obey
z2' = -3 k2 x2^2 (x2^2 z2 + D0 z4), z4' = -k_load (x2^2 z2 + D0 z4) at every state, and
V' = -3 k1 x1^4 z1^2 - (x2^2 z2 + D0 z4)^2 (tests/test_load_derivation.py derives them). Here:
the identities on the core at random states (Hypothesis), the shapes and the promises of the
outputs, a reference trajectory under a load, and the measured regulation on the default box.
"""

from __future__ import annotations

import math

import ii_manip as im
import numpy as np
import pytest
import reference_models as rm
from hypothesis import given, settings
from hypothesis import strategies as st
from shared_strategies import finite, plant_st, seven_states, theta_st

LOAD = im.IIGains(k_load=1.0)

gains_st = st.builds(
    im.IIGains,
    delta=st.floats(0.2, 3.0, **finite),
    k1=st.floats(0.2, 3.0, **finite),
    k2=st.floats(0.2, 3.0, **finite),
    k_load=st.floats(0.05, 5.0, **finite),
)
state_st = seven_states(3.0)


def _errors(s, theta, d0, g):
    z1 = s[3] + g.k1 * s[0] ** 3 - theta[0]
    z2 = s[4] + g.k2 * s[1] ** 3 - theta[1]
    z4 = s[6] + g.k_load * s[1] - d0
    return z1, z2, z4


@settings(max_examples=300, deadline=None)
@given(s=state_st, theta=theta_st, d0=st.floats(-2.0, 2.0), g=gains_st, p=plant_st)
def test_estimation_errors_obey_their_own_equations(s, theta, d0, g, p):
    """z1', z2', z4' by the chain rule from the core's right-hand side equal the formulas,
    whatever the control does; V' likewise."""
    s = np.array(s)
    try:
        ds = im.closed_loop_rhs(
            s, theta, controller="ii", gains=g, plant=p, disturbance=(d0, 0.0, 0.0)
        )
    except ValueError:
        return  # a singular input gain
    x1, x2 = s[0], s[1]
    z1, z2, z4 = _errors(s, theta, d0, g)
    common = x2**2 * z2 + p.D0 * z4
    d1 = (ds[3], 3 * g.k1 * x1**2 * ds[0])
    d2 = (ds[4], 3 * g.k2 * x2**2 * ds[1])
    d4 = (ds[6], g.k_load * ds[1])
    want = (-3 * g.k1 * x1**4 * z1, -3 * g.k2 * x2**2 * common, -g.k_load * common)
    for i, (terms, w) in enumerate(zip((d1, d2, d4), want)):
        scale = sum(abs(t) for t in terms) + abs(w) + 1e-300
        assert abs(sum(terms) - w) <= 1e-11 * scale, (i, sum(terms), w)
    assert ds[5] == 0.0
    # V' = z1 z1' + z2 z2'/(3 k2) + D0 z4 z4'/k_load, and the core's V is that V
    rates = [sum(d) for d in (d1, d2, d4)]
    v_dot = z1 * rates[0] + z2 * rates[1] / (3 * g.k2) + p.D0 * z4 * rates[2] / g.k_load
    bound = -3 * g.k1 * x1**4 * z1**2 - common**2
    # The rates are sums of terms that may cancel (z4' = th4_hat' + k x2', both near 1 where
    # z4' is 6e-8): their rounding is relative to the terms, and so is V''s.
    mags = [sum(abs(t) for t in d) for d in (d1, d2, d4)]
    scale = abs(z1) * mags[0] + abs(z2) * mags[1] / (3 * g.k2) + p.D0 * abs(z4) * mags[2] / g.k_load
    assert abs(v_dot - bound) <= 1e-10 * (scale + abs(bound)) + 1e-30
    z3 = s[5] - theta[2]
    want_v = 0.5 * (z1**2 + z3**2) + z2**2 / (6 * g.k2) + p.D0 * z4**2 / (2 * g.k_load)
    got_v = im.lyapunov(s, theta, controller="ii", gains=g, plant=p, disturbance=(d0, 0, 0))
    assert got_v == pytest.approx(want_v, rel=1e-13, abs=1e-300)


def test_without_k_load_nothing_changes_shape_or_value():
    """k_load = 0 is the law without a load estimate: six states, no estimate."""
    theta, x0 = [0.1, 0.2, 0.3], [0.5, 0.0, 0.0]
    a = im.batch_sim(theta, x0, [0, 0, 0.3], gains=im.IIGains(k_load=0.0), t_final=2.0)
    b = im.batch_sim(theta, x0, [0, 0, 0.3], t_final=2.0)
    assert a.state_final.shape == (1, 6)
    assert np.isnan(a.load_estimate).all() and a.load_estimate.shape == (1,)
    assert a.state_final.tobytes() == b.state_final.tobytes()
    assert im.initial_state(x0, [0, 0, 0]).shape == (6,)
    assert im.controllers.REGISTRY["ii"].state_dim_of(im.IIGains()) == 6
    for c in ("bs", "ii_ext", "ii_paper"):
        r = im.batch_sim(theta, x0, [0, 0, 0.3], controller=c, t_final=0.5)
        assert np.isnan(r.load_estimate).all()


def test_the_load_estimate_is_a_seventh_state():
    s0 = im.initial_state([0.5, 0.1, 0.0], [0.0, 0.0, 0.3], gains=LOAD)
    assert s0.tolist() == [0.5, 0.1, 0.0, 0.0, 0.0, 0.3, 0.0]
    assert im.names.state_names("ii", LOAD)[-1] == "th4_hat"
    assert im.names.csv_columns("ii", LOAD)[-2:] == ("th4_hat", "u")
    assert im.names.state_names("ii") == im.names.state_names("ii", im.IIGains())
    # the estimate of theta keeps its three columns; the load's has its own function
    assert im.estimate(s0, gains=LOAD).shape == (3,)
    assert im.load_estimate(s0, gains=LOAD) == pytest.approx(0.1)
    assert im.load_estimate([s0, s0], gains=LOAD).shape == (2,)
    with pytest.raises(ValueError, match=r"state: expected shape \(7,\)"):
        im.control(s0[:6], gains=LOAD)
    with pytest.raises(ValueError, match="state"):
        im.estimate(s0, gains=im.IIGains())


def _box(n: int, seed: int = 0) -> tuple:
    """The default box: theta ~ U[0, 0.3]^3, x1(0) ~ U[-1, 1], x2 = x3 = 0, theta3 known."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0.0, 0.3, (n, 3))
    x0 = np.zeros((n, 3))
    x0[:, 0] = rng.uniform(-1.0, 1.0, n)
    th0 = np.zeros((n, 3))
    th0[:, 2] = theta[:, 2]
    return theta, x0, th0


def test_rows_do_not_depend_on_threads_chunks_or_neighbours():
    theta, x0, th0 = _box(12, seed=3)
    kw = {"gains": LOAD, "t_final": 5.0, "disturbance": (1.0, 0.5, 2.0), "t_eval": [0, 2.5, 5]}
    one = im.batch_sim(theta, x0, th0, num_threads=1, **kw)
    two = im.batch_sim(theta, x0, th0, num_threads=2, **kw)
    assert one.state_final.shape == (12, 7) and one.states.shape == (12, 3, 7)
    for f in ("state_final", "load_estimate", "iae", "n_steps", "states", "u"):
        assert getattr(one, f).tobytes() == getattr(two, f).tobytes(), f
    for i in (0, 5, 11):
        alone = im.batch_sim(theta[i], x0[i], th0[i], **kw)
        assert alone.state_final.tobytes() == one.state_final[i : i + 1].tobytes()
        assert alone.load_estimate.tobytes() == one.load_estimate[i : i + 1].tobytes()


def test_a_failed_row_reports_the_estimate_at_its_last_state():
    # theta3 unknown from a large start: the input gain's cancellation fails (model.md §2)
    res = im.batch_sim([0.1, 0.2, 0.3], [1.5, 0.0, 0.0], [0, 0, 0], gains=LOAD, t_final=20.0)
    assert res.status[0] != im.Status.OK
    assert np.isfinite(res.state_final).all()
    want = im.load_estimate(res.state_final[0], gains=LOAD)
    assert res.load_estimate[0] == want


def test_a_reference_trajectory_under_a_constant_load_agrees():
    theta, x0, th0 = [0.1, 0.2, 0.3], [0.6, 0.0, 0.0], [0.0, 0.0, 0.3]
    g_ref = rm.IIGains(k_load=1.0)
    t = np.linspace(0.0, 10.0, 11)
    ref = rm.simulate(
        "ii", theta, x0, th0, t_final=10.0, t_eval=t, gains=g_ref, disturbance=(1.0, 0, 0)
    )
    assert ref.status == "ok"
    res = im.batch_sim(
        theta,
        x0,
        th0,
        gains=LOAD,
        t_final=10.0,
        t_eval=t,
        disturbance=(1.0, 0.0, 0.0),
        rtol=1e-11,
        atol=1e-13,
    )
    assert res.status[0] == im.Status.OK
    want = ref.state(t)
    np.testing.assert_allclose(res.states[0], want, rtol=0, atol=1e-8)
    assert res.load_estimate[0] == pytest.approx(
        rm.ii_load_estimate(ref.state_end, g_ref), abs=1e-8
    )


def test_acceptance_regulates_under_a_constant_load():
    """30 rows of the default box, d0 = 1 N m, t_final 20, dopri5 rtol 1e-6: without the
    estimate x1 stays off zero (about 0.1 rad); with k_load = 1 the median |x1(20)| is below
    1e-3 rad and the estimate is within 2 % of 1 N m in every row."""
    theta, x0, th0 = _box(30)
    kw = {"t_final": 20.0, "rtol": 1e-6, "disturbance": (1.0, 0.0, 0.0)}
    without = im.batch_sim(theta, x0, th0, **kw)
    res = im.batch_sim(theta, x0, th0, gains=LOAD, **kw)
    ok = res.status == im.Status.OK
    assert ok.all(), res.status
    x1 = np.abs(res.state_final[:, 0])
    assert np.median(np.abs(without.state_final[:, 0])) > 0.05
    assert np.median(x1) <= 1e-3, np.median(x1)
    err = np.abs(res.load_estimate - 1.0)
    assert err.max() <= 0.02, err.max()
    print(
        f"median |x1(20)|: {np.median(np.abs(without.state_final[:, 0])):.3g} without, "
        f"{np.median(x1):.3g} with k_load = 1; load estimate median error {np.median(err):.3g}, "
        f"max {err.max():.3g}"
    )


@pytest.mark.parametrize("bad", [-1.0, -1e-300, math.inf, math.nan])
def test_a_bad_k_load_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="gains.k_load"):
        im.IIGains(k_load=bad)


def test_the_printed_law_takes_no_load_estimate():
    with pytest.raises(ValueError, match="gains.k_load"):
        im.batch_sim([0.1, 0.2, 0.3], [0.5, 0, 0], controller="ii_paper", gains=LOAD)
    with pytest.raises(ValueError, match="gains.k_load"):
        im.control([0.0] * 7, controller="ii_paper", gains=LOAD)
    with pytest.raises(ValueError, match="gains.k_load"):
        im._ii_core.state_dim(controller="ii_paper", gains=[1.0, 1.0, 1.0, 0.5])
