"""Argument validation of the public entry points.

Every bad call must raise ValueError or TypeError whose message names the offending argument
(and, for a bad row of a batch, the row number); good calls in unusual but legitimate forms
(lists, integer or float32 arrays, Fortran-order or negative-stride or read-only views, a (3,)
row broadcast to all rows) must give exactly the result of the canonical float64 call.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any, Callable

import ii_manip as im
import numpy as np
import pytest
from states import full_state

N = 6
BAD_ROW = 4  # a row index that appears nowhere else in the messages (shapes are (6, 3))
T_FINAL = 0.5

THETA = np.tile([0.1, 0.2, 0.3], (N, 1))
X0 = np.linspace([0.5, 0.0, 0.0], [-0.4, 0.2, 0.1], N)
THETA_HAT0 = np.tile([0.0, 0.0, 0.3], (N, 1))
STATE = np.array([0.5, 0.1, -0.2, 0.05, 0.1, 0.3])


def assert_rejected(call: Callable[[], Any], arg: str, row: int | None = None) -> str:
    """Assert ``call()`` raises ValueError/TypeError naming ``arg`` (and ``row``)."""
    with pytest.raises((ValueError, TypeError)) as info:
        call()
    msg = str(info.value)
    # \b keeps "theta" from matching inside "theta_hat0".
    assert re.search(rf"\b{re.escape(arg)}\b", msg), f"{arg!r} not named in: {msg!r}"
    if row is not None:
        assert re.search(rf"\b{row}\b", msg), f"row {row} not named in: {msg!r}"
    return msg


def batch(**overrides: Any) -> im.BatchResult:
    """Call ``batch_sim`` with good defaults, replaced by ``overrides``."""
    kwargs: dict[str, Any] = {
        "theta": THETA,
        "x0": X0,
        "theta_hat0": THETA_HAT0,
        "t_final": T_FINAL,
    }
    kwargs.update(overrides)
    return im.batch_sim(kwargs.pop("theta"), kwargs.pop("x0"), kwargs.pop("theta_hat0"), **kwargs)


def single(**overrides: Any) -> im.Trajectory:
    """Call ``simulate`` with good defaults, replaced by ``overrides``."""
    kwargs: dict[str, Any] = {
        "theta": THETA[0],
        "x0": X0[0],
        "theta_hat0": THETA_HAT0[0],
        "t_final": T_FINAL,
    }
    kwargs.update(overrides)
    return im.simulate(kwargs.pop("theta"), kwargs.pop("x0"), kwargs.pop("theta_hat0"), **kwargs)


def with_bad_row(a: np.ndarray, value: float, col: int = 1) -> np.ndarray:
    out = np.array(a, dtype=float)
    out[BAD_ROW, col] = value
    return out


def assert_identical(a: Any, b: Any) -> None:
    """Assert two BatchResult/Trajectory objects are equal bit for bit (NaN equal to NaN)."""
    assert type(a) is type(b)
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if va is None or vb is None:
            assert va is None and vb is None, f.name
        elif isinstance(va, np.ndarray):
            assert va.dtype == vb.dtype and va.shape == vb.shape, f.name
            assert np.array_equal(va, vb, equal_nan=va.dtype.kind == "f"), f.name
        elif isinstance(va, float):
            assert va == vb or (np.isnan(va) and np.isnan(vb)), f.name
        else:
            assert va == vb, f.name


# --------------------------------------------------------------------------------------------
# batch_sim


@pytest.mark.parametrize(
    ("arg", "value"),
    [
        ("theta", np.zeros((N, 2))),
        ("theta", np.zeros((N, 4))),
        ("theta", np.zeros((N, 3, 1))),
        ("theta", np.zeros(2)),
        ("theta", np.float64(0.1)),
        ("x0", np.zeros((N - 1, 3))),
        ("x0", np.zeros((N, 6))),
        ("x0", np.zeros((1, N, 3))),
        ("theta_hat0", np.zeros((N + 1, 3))),
        ("theta_hat0", np.zeros((N, 2))),
    ],
)
def test_batch_wrong_shapes(arg, value):
    assert_rejected(lambda: batch(**{arg: value}), arg)


@pytest.mark.parametrize("arg", ["theta", "x0", "theta_hat0"])
@pytest.mark.parametrize(
    "value",
    [
        np.full((N, 3), 0.1 + 0.1j),
        np.array([[0.1, None, 0.3]] * N, dtype=object),
        np.array([["a", "b", "c"]] * N),
        np.ones((N, 3), dtype=bool),
        # astype(float) would parse the string and take the bool as 1.0.
        np.array([["0.1", 0.2, 0.3]] * N, dtype=object),
        np.array([[True, 0.2, 0.3]] * N, dtype=object),
    ],
    ids=["complex", "object", "str", "bool", "object-numeric-str", "object-bool"],
)
def test_batch_wrong_dtypes(arg, value):
    assert_rejected(lambda: batch(**{arg: value}), arg)


@pytest.mark.parametrize("arg", ["theta", "x0", "theta_hat0"])
def test_batch_refuses_masked_values(arg):
    good = {"theta": THETA, "x0": X0, "theta_hat0": THETA_HAT0}[arg]
    mask = np.zeros(good.shape, dtype=bool)
    mask[BAD_ROW, 1] = True
    masked = np.ma.masked_array(good, mask=mask)
    with pytest.raises(ValueError, match=rf"^{arg}: has masked values"):
        batch(**{arg: masked})
    # Without masked values it is just its data.
    assert_identical(batch(**{arg: np.ma.masked_array(good)}), batch(**{arg: good}))


@pytest.mark.parametrize("arg", ["theta", "x0", "theta_hat0"])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_batch_nonfinite_rows_named(arg, value):
    good = {"theta": THETA, "x0": X0, "theta_hat0": THETA_HAT0}[arg]
    assert_rejected(lambda: batch(**{arg: with_bad_row(good, value)}), arg, row=BAD_ROW)


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_batch_nonfinite_broadcast_row(value):
    assert_rejected(lambda: batch(theta=np.array([0.1, value, 0.3])), "theta")


@pytest.mark.parametrize(
    ("arg", "value"),
    [
        ("t_final", 0.0),
        ("t_final", -1.0),
        ("t_final", np.nan),
        ("rtol", 0.0),
        ("rtol", -1e-6),
        ("rtol", np.nan),
        ("atol", 0.0),
        ("atol", -1e-9),
        ("atol", np.nan),
        ("t_final", np.inf),
        ("num_threads", -1),
        ("num_threads", 0),
        ("max_steps", 0),
        ("max_steps", -5),
        ("min_step", -1.0),
        ("diverge_above", 0.0),
        ("diverge_above", np.nan),
    ],
)
def test_batch_bad_scalar_options(arg, value):
    assert_rejected(lambda: batch(**{arg: value}), arg)


@pytest.mark.parametrize(
    ("arg", "value"),
    [("rtol", True), ("t_final", "1"), ("num_threads", 1.5), ("max_steps", 10.0)],
)
def test_batch_scalar_options_of_wrong_type(arg, value):
    assert_rejected(lambda: batch(**{arg: value}), arg)


@pytest.mark.parametrize("value", [0.0, -1e-3, np.nan])
def test_batch_bad_dt(value):
    assert_rejected(lambda: batch(method="rk4", dt=value), "dt")


@pytest.mark.parametrize(
    "t_eval",
    [
        [-0.1, 0.2, 0.4],
        [0.0, 0.2, T_FINAL + 0.1],
        [0.0, 0.3, 0.2],
        [0.0, 0.2, 0.2],
        [0.0, np.nan, 0.4],
        np.zeros((2, 2)),
    ],
    ids=["below-0", "beyond-t_final", "decreasing", "repeated", "nan", "2d"],
)
def test_batch_bad_t_eval(t_eval):
    assert_rejected(lambda: batch(t_eval=t_eval), "t_eval")


def test_batch_unknown_controller_and_method():
    assert_rejected(lambda: batch(controller="pid"), "controller")
    assert_rejected(lambda: batch(controller=None), "controller")
    assert_rejected(lambda: batch(method="euler"), "method")


@pytest.mark.parametrize(
    ("controller", "gains"),
    [
        ("ii", im.BSGains()),
        ("ii_paper", im.BSGains()),
        ("bs", im.IIGains()),
        ("ii", {"delta": 1.0, "k1": 1.0, "k2": 1.0}),
        ("bs", (1.0, 1.0, 1.0)),
    ],
)
def test_batch_gains_of_wrong_type(controller, gains):
    assert_rejected(lambda: batch(controller=controller, gains=gains), "gains")


def test_batch_plant_of_wrong_type():
    assert_rejected(lambda: batch(plant={"D": 1.0}), "plant")
    assert_rejected(lambda: batch(plant=im.IIGains()), "plant")


@pytest.mark.parametrize(
    ("controller", "make", "field"),
    [
        ("ii", lambda: im.IIGains(delta=-1.0), "delta"),
        ("ii", lambda: im.IIGains(k1=0.0), "k1"),
        ("ii_paper", lambda: im.IIGains(k2=np.nan), "k2"),
        ("bs", lambda: im.BSGains(c=(1.0, -1.0, 1.0)), "c"),
        ("bs", lambda: im.BSGains(gamma=(1.0, 1.0, 0.0)), "gamma"),
        ("bs", lambda: im.BSGains(theta3_min=np.inf), "theta3_min"),
    ],
)
def test_nonpositive_or_nonfinite_gains(controller, make, field):
    # Rejected where the gains are built or where they are used; either way, named.
    assert_rejected(lambda: batch(controller=controller, gains=make()), field)


@pytest.mark.parametrize("field", ["D", "M", "B", "Km", "H", "N"])
def test_bad_plant_parameters(field):
    # D and M are divided by; B, Km, H, N may vanish (no friction, no gravity, ...).
    if field in ("D", "M"):
        assert_rejected(lambda: batch(plant=im.PlantParams(**{field: 0.0})), field)
    assert_rejected(lambda: batch(plant=im.PlantParams(**{field: np.nan})), field)
    assert_rejected(lambda: batch(plant=im.PlantParams(**{field: np.inf})), field)


# --------------------------------------------------------------------------------------------
# simulate


@pytest.mark.parametrize(
    ("arg", "value"),
    [
        ("theta", np.zeros((2, 3))),
        ("theta", np.zeros(2)),
        ("x0", np.zeros(4)),
        ("x0", np.zeros((1, 3))),
        ("theta_hat0", np.zeros(6)),
    ],
)
def test_simulate_wrong_shapes(arg, value):
    assert_rejected(lambda: single(**{arg: value}), arg)


@pytest.mark.parametrize("arg", ["theta", "x0", "theta_hat0"])
def test_simulate_bad_values(arg):
    good = {"theta": THETA[0], "x0": X0[0], "theta_hat0": THETA_HAT0[0]}[arg]
    bad = np.array(good)
    bad[1] = np.nan
    assert_rejected(lambda: single(**{arg: bad}), arg)
    assert_rejected(lambda: single(**{arg: good.astype(complex)}), arg)


def test_simulate_bad_options():
    assert_rejected(lambda: single(t_final=0.0), "t_final")
    assert_rejected(lambda: single(rtol=-1.0), "rtol")
    assert_rejected(lambda: single(atol=0.0), "atol")
    assert_rejected(lambda: single(method="rk4", dt=0.0), "dt")
    assert_rejected(lambda: single(t_eval=[0.0, 2 * T_FINAL]), "t_eval")
    assert_rejected(lambda: single(t_eval=[0.2, 0.1]), "t_eval")
    assert_rejected(lambda: single(controller="lqr"), "controller")
    assert_rejected(lambda: single(method="rk45"), "method")
    assert_rejected(lambda: single(controller="bs", gains=im.IIGains()), "gains")
    assert_rejected(lambda: single(num_threads=-2), "num_threads")


# --------------------------------------------------------------------------------------------
# closed_loop_rhs, control, lyapunov


@pytest.mark.parametrize("fn", ["closed_loop_rhs", "lyapunov"])
def test_state_theta_functions_reject_bad_arrays(fn):
    f = getattr(im, fn)
    theta = THETA[0]
    assert_rejected(lambda: f(STATE[:5], theta), "state")
    assert_rejected(lambda: f(STATE.reshape(2, 3), theta), "state")
    assert_rejected(lambda: f(np.tile(STATE, (2, 1)), theta), "state")
    assert_rejected(lambda: f(STATE.astype(complex), theta), "state")
    assert_rejected(lambda: f(np.array(["a"] * 6), theta), "state")
    assert_rejected(lambda: f(STATE, theta[:2]), "theta")
    assert_rejected(lambda: f(STATE, np.tile(theta, (2, 1))), "theta")
    assert_rejected(lambda: f(STATE, theta.astype(complex)), "theta")


@pytest.mark.parametrize("fn", ["closed_loop_rhs", "lyapunov", "control"])
def test_functions_reject_bad_options(fn):
    f = getattr(im, fn)
    args = (STATE,) if fn == "control" else (STATE, THETA[0])
    assert_rejected(lambda: f(*args, controller="pid"), "controller")
    assert_rejected(lambda: f(*args, controller="bs", gains=im.IIGains()), "gains")
    assert_rejected(lambda: f(*args, controller="ii", gains=im.BSGains()), "gains")
    assert_rejected(lambda: f(*args, plant={"D": 1.0}), "plant")


def test_control_rejects_bad_state():
    assert_rejected(lambda: im.control(STATE[:3]), "state")
    assert_rejected(lambda: im.control(STATE.astype(complex)), "state")


@pytest.mark.parametrize("controller", im.CONTROLLERS)
@pytest.mark.parametrize("fn", ["closed_loop_rhs", "control"])
def test_singular_input_gain_rejected(fn, controller):
    # 1 + th3_hat * x3^2 = 1 - 1 * 1 = 0
    state = np.array([0.1, 0.0, 1.0, 0.0, 0.0, -1.0])
    f = getattr(im, fn)
    args = (state,) if fn == "control" else (state, THETA[0])
    with pytest.raises(ValueError):
        f(*args, controller=controller)


# --------------------------------------------------------------------------------------------
# Good calls in odd forms give the canonical result exactly.


def _canonical(**overrides: Any) -> im.BatchResult:
    return batch(t_eval=np.linspace(0.0, T_FINAL, 11), **overrides)


def _readonly(a: np.ndarray) -> np.ndarray:
    out = np.array(a)
    out.setflags(write=False)
    return out


def _negative_stride(a: np.ndarray) -> np.ndarray:
    out = np.ascontiguousarray(a[::-1, ::-1])[::-1, ::-1]
    assert out.strides[0] < 0 and out.strides[1] < 0
    return out


@pytest.mark.parametrize(
    "transform",
    [
        lambda a: a.tolist(),
        np.asfortranarray,
        _negative_stride,
        _readonly,
        lambda a: np.repeat(a, 2, axis=1)[:, ::2],  # non-contiguous column stride
    ],
    ids=["list", "fortran", "negative-stride", "read-only", "strided"],
)
def test_batch_accepts_array_likes(transform):
    expected = _canonical()
    got = batch(
        theta=transform(THETA),
        x0=transform(X0),
        theta_hat0=transform(THETA_HAT0),
        t_eval=np.linspace(0.0, T_FINAL, 11).tolist(),
    )
    assert_identical(got, expected)


def test_batch_accepts_object_arrays_of_numbers():
    mixed = np.array([[0.1, 0, 10**3]] * N, dtype=object)
    assert_identical(batch(theta=mixed), batch(theta=mixed.astype(np.float64)))


def test_batch_accepts_int_and_float32():
    x0_int = np.array([[1, 0, 0], [0, 1, 0], [-1, 0, 0]])
    th_int = np.zeros((3, 3), dtype=np.int32)
    expected = batch(
        theta=np.tile(THETA[0], (3, 1)), x0=x0_int.astype(float), theta_hat0=th_int.astype(float)
    )
    got = batch(theta=np.tile(THETA[0], (3, 1)), x0=x0_int, theta_hat0=th_int)
    assert_identical(got, expected)

    theta32 = THETA.astype(np.float32)
    x0_32 = X0.astype(np.float32)
    expected = batch(theta=theta32.astype(float), x0=x0_32.astype(float))
    assert_identical(batch(theta=theta32, x0=x0_32), expected)


def test_batch_broadcasts_a_single_row():
    expected = _canonical()
    assert_identical(batch(theta=THETA[0], t_eval=np.linspace(0.0, T_FINAL, 11)), expected)
    x0_row = np.tile(X0[2], (N, 1))
    expected = _canonical(x0=x0_row)
    assert_identical(batch(x0=X0[2], t_eval=np.linspace(0.0, T_FINAL, 11)), expected)
    assert_identical(
        batch(theta_hat0=THETA_HAT0[0], t_eval=np.linspace(0.0, T_FINAL, 11)), _canonical()
    )


def test_batch_theta_hat0_none_is_zeros():
    assert_identical(batch(theta_hat0=None), batch(theta_hat0=np.zeros((N, 3))))


def test_simulate_and_pointwise_functions_accept_array_likes():
    t_eval = np.linspace(0.0, T_FINAL, 11)
    expected = single(t_eval=t_eval)
    got = single(
        theta=THETA[0].tolist(),
        x0=tuple(X0[0]),
        theta_hat0=_readonly(THETA_HAT0[0]),
        t_eval=t_eval.tolist(),
    )
    assert_identical(got, expected)
    got = single(theta=THETA[0].astype(np.float32).astype(float), x0=np.array([1, 0, 0]))
    assert_identical(got, single(theta=THETA[0].astype(np.float32), x0=np.array([1.0, 0.0, 0.0])))

    for controller in im.CONTROLLERS:
        state = full_state(STATE, controller)
        rev = state[::-1].copy()[::-1]
        assert rev.strides[0] < 0
        rhs = im.closed_loop_rhs(state, THETA[0], controller=controller)
        assert np.array_equal(
            im.closed_loop_rhs(rev, THETA[0].tolist(), controller=controller), rhs
        )
        assert np.array_equal(
            im.closed_loop_rhs(state.tolist(), THETA[0], controller=controller), rhs
        )
        u = im.control(state, controller=controller)
        assert im.control(_readonly(state), controller=controller) == u
        assert im.control(tuple(state), controller=controller) == u
        v = im.lyapunov(state, THETA[0], controller=controller)
        assert im.lyapunov(state.tolist(), tuple(THETA[0]), controller=controller) == v
    state_int = np.array([1, 0, 0, 0, 0, 0])
    assert np.array_equal(
        im.closed_loop_rhs(state_int, [0, 0, 0]),
        im.closed_loop_rhs(state_int.astype(float), THETA[0] * 0),
    )
