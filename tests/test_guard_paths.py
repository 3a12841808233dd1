"""Every row is the same bits whichever path, lane, thread count or chunk computed it.

Batches of four or more rows run in SIMD lanes under every controller, smaller batches on the
scalar path; the rows are split into chunks whose length depends on the batch size and
the thread count. None of that may change a row. These tests run the non-default case of
``guard_support`` (every plant constant, gain and the divergence bound changed) so that a
constant mixed up on one path only would show, and compare bit patterns (-0.0 is not 0.0).
"""

from __future__ import annotations

from typing import Any

import ii_manip as im
import numpy as np
import pytest
from guard_support import (
    DIVERGE_ABOVE,
    PLANT,
    ROWS,
    assert_results_same_bits,
    assert_rows_same_bits,
    batch_inputs,
    gains_for,
    nondefault_options,
    rows_of,
)

CASES = [(c, m) for c in im.CONTROLLERS for m in im.METHODS]
CASE_IDS = [f"{c}-{m}" for c, m in CASES]

T_FINAL = 8.0
#: Uneven output times, with 0 and t_final among them.
T_EVAL = np.concatenate([[0.0, 1e-3, 0.01, 0.0125], np.linspace(0.05, T_FINAL, 30)])


@pytest.mark.parametrize(("controller", "method"), CASES, ids=CASE_IDS)
def test_nondefault_batch_rows_equal_one_row_calls(controller: str, method: str) -> None:
    """A batch of the non-default rows equals the same rows run one by one, in every field.

    One-row calls always take the scalar path; the batch takes the lane path.
    """
    theta, x0, th0 = batch_inputs(controller)
    n = len(theta)
    assert n >= 12
    opts: dict[str, Any] = {**nondefault_options(controller, method), "t_final": T_FINAL}
    batch = im.batch_sim(theta, x0, th0, t_eval=T_EVAL, **opts)

    # the batch exercises what it is meant to: regulating rows, and rows stopped by the bound
    status = batch.status
    assert np.sum(status == im.Status.OK) >= 4 and np.sum(status != im.Status.OK) >= 3, status
    diverged = np.flatnonzero(status == im.Status.DIVERGED)
    assert diverged.size >= 1, status
    peaks = np.max(np.abs(batch.state_final[diverged]), axis=1)
    assert np.all(peaks > DIVERGE_ABOVE), peaks
    # at least one of them was stopped by this bound, not by a blow-up: it ends just past 5,
    # and under the default bound the same row runs on past that time
    assert np.min(peaks) < 2.0 * DIVERGE_ABOVE, peaks
    default_bound = im.batch_sim(theta, x0, th0, **{**opts, "diverge_above": 1e4})
    assert np.any(default_bound.t_reached[diverged] > batch.t_reached[diverged])

    for i in range(n):
        alone = im.batch_sim(theta[i], x0[i : i + 1], th0[i : i + 1], t_eval=T_EVAL, **opts)
        assert_rows_same_bits(rows_of(batch, [i]), rows_of(alone, [0]), f"row {i}")


PLANT_FIELDS = ("D", "M", "B", "Km", "H", "N")


def _changed(obj: Any, name: str) -> Any:
    """``obj`` with field ``name`` moved by 10 % (or a tuple's entries one by one)."""
    value = getattr(obj, name)
    if isinstance(value, tuple):
        return [
            type(obj)(
                **{
                    **obj.__dict__,
                    name: tuple(v * (1.1 if j == k else 1.0) for j, v in enumerate(value)),
                }
            )
            for k in range(len(value))
        ]
    return [type(obj)(**{**obj.__dict__, name: value * 1.1})]


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_every_constant_reaches_the_rows(controller: str) -> None:
    """Each plant parameter and each gain changes some row of the non-default batch.

    So the comparisons above would see a path that used a default (or a wrong) value for
    any one of them. For the I&I laws th3_hat is constant, so theta3_min is only a "bs"
    gain; it is moved to 0.3, above some rows' th3_hat(0).
    """
    theta, x0, th0 = batch_inputs(controller)
    opts: dict[str, Any] = {**nondefault_options(controller, "dopri5"), "t_final": 3.0}
    base = im.batch_sim(theta, x0, th0, **opts)
    variants: list[tuple[str, dict[str, Any]]] = []
    for name in PLANT_FIELDS:
        variants += [(f"plant.{name}", {"plant": p}) for p in _changed(PLANT, name)]
    gains = gains_for(controller)
    names = ("delta", "k1", "k2") if controller != "bs" else ("c", "gamma")
    for name in names:
        variants += [(f"gains.{name}", {"gains": g}) for g in _changed(gains, name)]
    if controller == "bs":
        variants.append(
            ("gains.theta3_min", {"gains": im.BSGains(gains.c, gains.gamma, theta3_min=0.3)})
        )
    for label, change in variants:
        other = im.batch_sim(theta, x0, th0, **{**opts, **change})
        assert not np.array_equal(
            other.state_final.view(np.uint64), base.state_final.view(np.uint64)
        ), label


# ------------------------------------------------------------------------------------------
# thread counts and chunk layouts
# ------------------------------------------------------------------------------------------

#: Batch sizes: 3 (scalar path under every controller), 5 (one partly filled lane group),
#: 37 and 150 (chunks of uneven length, some with idle lanes, for every thread count).
SIZES = (3, 5, 37, 150)
THREADS = (1, 2, 3, 8, None)


def pool(controller: str, n: int = max(SIZES), seed: int = 11) -> tuple[np.ndarray, ...]:
    """The non-default rows followed by random ones (regulating, diverging, some singular
    under the I&I laws), with negative zeros sprinkled in."""
    rng = np.random.default_rng(seed)
    m = n - len(ROWS)
    theta = np.column_stack([rng.uniform(-0.1, 0.4, (m, 2)), rng.uniform(0.0, 0.5, m)])
    x0 = rng.uniform([-1.2, -1.0, -0.5], [1.2, 1.0, 0.5], (m, 3))
    th0 = rng.uniform(-0.1, 0.3, (m, 3))
    known = rng.random(m) < 0.6
    th0[known, 2] = theta[known, 2]
    th0[~known, 2] = rng.uniform(-0.1, 0.4, int(np.sum(~known)))
    x0[::7, 2] = -0.0
    th0[::5, 0] = -0.0
    first = batch_inputs(controller)
    theta, x0, th0 = (np.concatenate([a, b]) for a, b in zip(first, (theta, x0, th0)))
    if controller == "bs":
        th0[:, 2] = np.maximum(th0[:, 2], gains_for("bs").theta3_min)
    return theta, x0, th0


@pytest.mark.parametrize(("controller", "method"), CASES, ids=CASE_IDS)
def test_threads_and_chunks_do_not_change_a_bit(controller: str, method: str) -> None:
    theta, x0, th0 = pool(controller)
    opts: dict[str, Any] = {
        **nondefault_options(controller, method),
        "t_final": 2.0,
        "t_eval": np.linspace(0.0, 2.0, 21),
    }
    full = None
    for n in sorted(SIZES, reverse=True):
        runs = {k: im.batch_sim(theta[:n], x0[:n], th0[:n], num_threads=k, **opts) for k in THREADS}
        if full is None:
            full = runs[1]
            # the pool mixes successes and failures
            assert np.any(full.status == im.Status.OK) and np.any(full.status != im.Status.OK)
        for k in THREADS[1:]:
            assert_results_same_bits(runs[k], runs[1], f"n={n}, num_threads={k} vs 1")
        assert_rows_same_bits(
            rows_of(runs[1], slice(None)), rows_of(full, slice(0, n)), f"n={n} vs first rows"
        )


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_consecutive_batches_keep_their_own_constants(controller: str) -> None:
    """Batches with different plants and gains run back to back on the same worker pool each
    get their own constants (a path that kept the previous call's would fail)."""
    theta, x0, th0 = pool(controller, 40)
    opts: dict[str, Any] = {**nondefault_options(controller, "dopri5"), "t_final": 2.0}
    other_gains = {
        im.BSGains: im.BSGains(c=(2.0, 0.8, 1.2), gamma=(1.2, 0.7, 1.8), theta3_min=0.02),
        im.IIGains: im.IIGains(delta=0.8, k1=1.4, k2=0.6),
        im.IIExtGains: im.IIExtGains(delta=0.8, k1=1.4, k2=0.6, gamma3=0.05, kappa=0.01, c4=2.0),
    }
    other = {
        "plant": im.PlantParams(D=0.9, M=0.04, B=1.3, Km=11.0, H=0.4, N=12.0),
        "gains": other_gains[im.controllers.REGISTRY[controller].gains],
    }
    a1 = im.batch_sim(theta, x0, th0, **opts)
    b1 = im.batch_sim(theta, x0, th0, **{**opts, **other})
    a2 = im.batch_sim(theta, x0, th0, **opts)
    b2 = im.batch_sim(theta, x0, th0, **{**opts, **other})
    assert not np.array_equal(a1.state_final, b1.state_final)
    assert_results_same_bits(a1, a2, "first case, again")
    assert_results_same_bits(b1, b2, "second case, again")
