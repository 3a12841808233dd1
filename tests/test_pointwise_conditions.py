"""The pointwise functions under a row's conditions: ``closed_loop_rhs`` with ``u_max``,
``plant_true``, ``disturbance`` and ``t``, ``control`` with ``u_max``, ``lyapunov`` with
``disturbance``; against the NumPy reference's right-hand side under the same conditions, and
the refusals naming the argument.
"""

from __future__ import annotations

import math

import ii_manip as im
import numpy as np
import pytest
import reference_models as rm
from hypothesis import given, settings
from hypothesis import strategies as st

TRUE = (1.2, 0.055, 0.8, 11.0, 0.45, 9.0)

state_st = st.tuples(
    st.floats(-1.0, 1.0),
    st.floats(-1.0, 1.0),
    st.floats(-1.0, 1.0),
    st.floats(-0.5, 0.5),
    st.floats(-0.5, 0.5),
    st.floats(0.0, 0.6),
    st.floats(-15.0, 15.0),
)


def _case(controller: str, load: bool):
    """Core gains, reference gains and the state length of ``controller``."""
    if controller == "ii" and load:
        return im.IIGains(k_load=0.7), rm.IIGains(k_load=0.7), 7
    return None, rm.default_gains(controller), rm.state_size(controller)


@settings(max_examples=150, deadline=None)
@given(
    controller=st.sampled_from(["ii", "ii_paper", "bs", "ii_ext"]),
    load=st.booleans(),
    s=state_st,
    u_max=st.sampled_from([None, 0.5, 3.0, 12.0]),
    true=st.booleans(),
    dist=st.tuples(st.floats(-2.0, 2.0), st.floats(-1.0, 1.0), st.floats(0.0, 5.0)),
    t=st.floats(0.0, 20.0),
)
def test_rhs_matches_the_reference_under_conditions(controller, load, s, u_max, true, dist, t):
    gains, ref_gains, n = _case(controller, load)
    s = np.array(s[:n] if n <= 7 else s)
    theta = [0.1, 0.2, 0.3]
    plant_true = im.PlantParams(*TRUE) if true else None
    try:
        got = im.closed_loop_rhs(
            s, theta, controller=controller, gains=gains, u_max=u_max,
            plant_true=plant_true, disturbance=dist, t=t,
        )  # fmt: skip
    except ValueError as e:
        assert "singular" in str(e)
        return
    cond = rm.Conditions(
        u_max=math.inf if u_max is None else u_max,
        plant_true=rm.Plant(*TRUE) if true else None,
        disturbance=dist,
    )
    want, _, u_rec = rm.rhs_conditions(t, s, theta, controller, None, ref_gains, cond)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * (1 + np.max(np.abs(want))))
    u = im.control(s, controller=controller, gains=gains, u_max=u_max)
    assert u == pytest.approx(u_rec, rel=1e-12, abs=1e-12)
    if u_max is not None:
        assert abs(u) <= u_max


def test_no_conditions_is_the_ideal_plant_bit_for_bit():
    s = [0.3, -0.2, 0.1, 0.05, 0.1, 0.3]
    for c in ("ii", "bs"):
        a = im.closed_loop_rhs(s, [0.1, 0.2, 0.3], controller=c)
        b = im.closed_loop_rhs(
            s, [0.1, 0.2, 0.3], controller=c, u_max=math.inf, disturbance=(0, 0, 3), t=1.0
        )
        assert a.tobytes() == b.tobytes()


def test_the_load_enters_x2_at_time_t():
    s, theta = [0.3, -0.2, 0.1, 0.05, 0.1, 0.3], [0.1, 0.2, 0.3]
    base = im.closed_loop_rhs(s, theta)
    d = im.closed_loop_rhs(s, theta, disturbance=(0.5, 1.0, 2.0), t=0.3)
    assert d[1] - base[1] == pytest.approx(0.5 + math.sin(0.6), rel=1e-14)
    assert np.delete(d, 1).tobytes() == np.delete(base, 1).tobytes()


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"u_max": -1.0}, "u_max"),
        ({"u_max": math.nan}, "u_max"),
        ({"disturbance": (math.nan, 0, 0)}, "disturbance"),
        ({"disturbance": (1, 2)}, "disturbance"),
        ({"plant_true": (1, 2, 3)}, "plant_true"),
        ({"plant_true": im.PlantParams(D=1e-320)}, "plant_true"),
        ({"t": math.inf}, "t"),
    ],
)
def test_bad_conditions_are_refused_by_name(kwargs, name):
    with pytest.raises((ValueError, TypeError), match=name):
        im.closed_loop_rhs([0.0] * 6, [0.1, 0.2, 0.3], **kwargs)
    if set(kwargs) == {"u_max"}:
        with pytest.raises(ValueError, match=name):
            im.control([0.0] * 6, **kwargs)
    if set(kwargs) == {"disturbance"}:
        with pytest.raises(ValueError, match=name):
            im.lyapunov([0.0] * 6, [0.1, 0.2, 0.3], **kwargs)
