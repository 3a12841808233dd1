"""Load-torque estimation in "ii_ext" (``k_load``) and "bs" (``gamma_load``), in the compiled
core: shapes and promises of the outputs, a reference trajectory under a constant load (SciPy's
DOP853 on the exact right-hand side the SymPy derivations build), and the measured regulation on
the default box.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import ii_manip as im
import numpy as np
import pytest
import sympy as sp
import test_load_derivation_bs as bs_derivation
import test_load_derivation_ext as ext_derivation
from scipy.integrate import solve_ivp

CASES = {
    "ii_ext": (im.IIExtGains(), im.IIExtGains(k_load=1.0), ext_derivation),
    "bs": (im.BSGains(), im.BSGains(gamma_load=1.0), bs_derivation),
}


def _box(n: int, seed: int = 0) -> tuple:
    """The default box: theta ~ U[0, 0.3]^3, x1(0) ~ U[-1, 1], x2 = x3 = 0, theta3 known."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0.0, 0.3, (n, 3))
    x0 = np.zeros((n, 3))
    x0[:, 0] = rng.uniform(-1.0, 1.0, n)
    th0 = np.zeros((n, 3))
    th0[:, 2] = theta[:, 2]
    return theta, x0, th0


@pytest.mark.parametrize("controller", sorted(CASES))
def test_shapes_and_the_initial_state(controller):
    plain, load, _ = CASES[controller]
    dim = im.controllers.REGISTRY[controller].state_dim
    assert im.controllers.REGISTRY[controller].state_dim_of(plain) == dim
    assert im.controllers.REGISTRY[controller].state_dim_of(load) == dim + 1
    s0 = im.initial_state([0.4, 0.1, 0.0], [0.0, 0.0, 0.2], controller=controller, gains=load)
    assert s0.shape == (dim + 1,) and s0[-1] == 0.0
    without = im.initial_state([0.4, 0.1, 0.0], [0.0, 0.0, 0.2], controller=controller)
    assert without.shape == (dim,)
    assert im.names.state_names(controller, load)[-1] == "th4_hat"
    res = im.batch_sim(
        [0.1, 0.2, 0.3],
        [0.4, 0.0, 0.0],
        [0, 0, 0.3],
        controller=controller,
        gains=load,
        t_final=1.0,
        t_eval=[0.0, 1.0],
    )
    assert res.state_final.shape == (1, dim + 1) and res.states.shape == (1, 2, dim + 1)
    assert res.load_estimate[0] == im.load_estimate(
        res.state_final[0], controller=controller, gains=load
    )


@pytest.mark.parametrize("controller", sorted(CASES))
def test_rows_do_not_depend_on_threads_or_neighbours(controller):
    _, load, _ = CASES[controller]
    theta, x0, th0 = _box(9, seed=4)
    kw = {"controller": controller, "gains": load, "t_final": 4.0, "disturbance": (1.0, 0.5, 2.0)}
    one = im.batch_sim(theta, x0, th0, num_threads=1, **kw)
    two = im.batch_sim(theta, x0, th0, num_threads=2, **kw)
    for f in ("status", "state_final", "load_estimate", "iae", "n_rhs"):
        assert getattr(one, f).tobytes() == getattr(two, f).tobytes(), f
    alone = im.batch_sim(theta[7], x0[7], th0[7], **kw)
    assert alone.state_final.tobytes() == one.state_final[7:8].tobytes()


def _reference(controller: str, s0: np.ndarray, theta, d0: float, gains: Any, t: np.ndarray):
    """DOP853 on the derivation's exact right-hand side (float64 NumPy), default plant."""
    m = CASES[controller][2].sym()
    p = im.PlantParams()
    k = (p.D0, p.B0, p.N0, p.M0, p.Km0, p.H0)
    gv = gains.as_tuple()
    # the derivations have no anti_windup (no voltage limit here) and no theta3_min (its
    # projection stays inactive: the caller's bound is far below)
    gv = gv[:6] + gv[7:]
    f = sp.lambdify((*m.S, *m.T, m.d0, *m.K, *m.G), list(m.rhs), modules="numpy", cse=True)

    def fun(_t: float, y: np.ndarray) -> np.ndarray:
        return np.array(f(*y, *theta, d0, *k, *gv), dtype=float)

    sol = solve_ivp(fun, (0.0, t[-1]), s0, method="DOP853", rtol=1e-12, atol=1e-13, t_eval=t)
    assert sol.status == 0
    return sol.y.T


@pytest.mark.parametrize("controller", sorted(CASES))
def test_a_reference_trajectory_under_a_constant_load_agrees(controller):
    _, load, _ = CASES[controller]
    theta, x0, th0 = [0.1, 0.2, 0.3], [0.5, 0.0, 0.0], [0.0, 0.0, 0.3]
    if controller == "bs":
        # a start from which th_hat3 dips only slightly below 0 (by 0.03): the reference has
        # no projection, so the bound is put far below, where the input gain stays regular
        load = dataclasses.replace(load, theta3_min=-10.0)
        x0 = [0.1, 0.0, 0.0]
    t = np.linspace(0.0, 8.0, 9)
    s0 = im.initial_state(x0, th0, controller=controller, gains=load)
    want = _reference(controller, s0, theta, 1.0, load, t)
    res = im.batch_sim(
        theta,
        x0,
        th0,
        controller=controller,
        gains=load,
        t_final=8.0,
        t_eval=t,
        disturbance=(1.0, 0.0, 0.0),
        rtol=1e-11,
        atol=1e-13,
    )
    assert res.status[0] == im.Status.OK
    scale = np.maximum(np.abs(want).max(axis=0), 1.0)
    err = np.abs(res.states[0] - want) / scale
    assert err.max() <= 1e-7, err.max(axis=0)


#: (controller, gains, whether every row's estimate is within 2 %, not only the median's):
#: backstepping's estimate with gamma_load = 1 converges in the median row (error 1.4e-4) but
#: not in the slowest (0.22 at 20 s); gamma_load = 5 brings every row within 6e-5.
ACCEPTANCE = [
    ("ii_ext", im.IIExtGains(k_load=1.0), True),
    ("bs", im.BSGains(gamma_load=1.0), False),
    ("bs", im.BSGains(gamma_load=5.0), True),
]


@pytest.mark.parametrize(("controller", "load", "every_row"), ACCEPTANCE)
def test_acceptance_regulates_under_a_constant_load(controller, load, every_row):
    """30 rows of the default box, d0 = 1 N m, t_final 20, dopri5 rtol 1e-6: the median
    |x1(20)| is at most 1e-3 rad with the estimate (not without it), and the estimate is
    within 2 % of 1 N m (in the median row, or in every row)."""
    plain = CASES[controller][0]
    theta, x0, th0 = _box(30)
    kw = {"controller": controller, "t_final": 20.0, "rtol": 1e-6, "disturbance": (1, 0, 0)}
    without = im.batch_sim(theta, x0, th0, gains=plain, **kw)
    res = im.batch_sim(theta, x0, th0, gains=load, **kw)
    assert (res.status == im.Status.OK).all(), res.status
    x1 = np.abs(res.state_final[:, 0])
    off = np.median(np.abs(without.state_final[:, 0]))
    assert off > 0.02
    assert np.median(x1) <= 1e-3, np.median(x1)
    err = np.abs(res.load_estimate - 1.0)
    assert np.median(err) <= 0.02, np.median(err)
    if every_row:
        assert err.max() <= 0.02, err.max()
    print(
        f"{controller}: median |x1(20)| {off:.3g} without, {np.median(x1):.3g} with; load "
        f"estimate median error {np.median(err):.3g}, max {err.max():.3g}"
    )
