"""Sweeps and region maps honour ``plant``, ``gains`` and every solver option.

A small ``ii_manip.sweep`` and ``ii_manip.roa`` with non-default values of everything are
compared, bit for bit, with direct ``batch_sim`` calls on the same inputs; then each option is
changed on its own, and the sweep or map must change with it (and still equal the direct
call). An option dropped or replaced by its default on the way to the core would fail.
"""

from __future__ import annotations

import functools
from typing import Any

import ii_manip as im
import numpy as np
import pytest
from guard_support import (
    BS_GAINS,
    DIVERGE_ABOVE,
    II_GAINS,
    PLANT,
    assert_same_bits,
    bits,
)
from ii_manip.sweep import Uniform
from ii_manip.sweep.result import OUTPUT_FIELDS
from ii_manip.sweep.sampling import sample_inputs

CONTROLLERS = ("ii", "ii_paper", "bs")
#: Different gains for each controller, so that a sweep handing one controller's gains to
#: another would be seen.
GAINS = {
    "ii": II_GAINS,
    "ii_paper": im.IIGains(delta=0.8, k1=1.2, k2=0.9),
    "bs": BS_GAINS,
}
THETA = Uniform((0.0, -0.1, 0.05), (0.4, 0.4, 0.5))
X0 = Uniform((-1.2, -1.0, -0.3), (1.2, 1.0, 0.3))
#: th3_hat(0) >= theta3_min of BS_GAINS.
THETA_HAT0 = Uniform((-0.1, -0.1, 0.05), (0.3, 0.3, 0.5))
N, SEED, CHUNK = 24, 5, 7  # chunks of 7, 7, 7 and 3 samples

#: Solver options, none at its default; per method.
OPTIONS = {
    "dopri5": {
        "t_final": 3.0,
        "rtol": 1e-7,
        "atol": 1e-10,
        "max_steps": 5000,
        "min_step": 1e-12,
        "diverge_above": DIVERGE_ABOVE,
    },
    "rk4": {"t_final": 3.0, "dt": 2e-3, "max_steps": 5000, "diverge_above": DIVERGE_ABOVE},
}
OTHER_PLANT = im.PlantParams(D=0.9, M=0.06, B=1.2, Km=9.0, H=0.6, N=11.0)

#: One change at a time, with the controllers whose rows it must change (None: all of them).
VARIANTS: dict[str, list[tuple[str, dict[str, Any], Any]]] = {
    "dopri5": [
        ("plant", {"plant": OTHER_PLANT}, None),
        ("gains of ii_paper", {"gains": {**GAINS, "ii_paper": II_GAINS}}, ("ii_paper",)),
        ("gains of bs", {"gains": {**GAINS, "bs": im.BSGains(theta3_min=0.05)}}, ("bs",)),
        ("method", {"method": "rk4", "dt": 1e-3}, None),
        ("rtol", {"rtol": 1e-5}, None),
        ("atol", {"atol": 1e-5}, None),
        ("max_steps", {"max_steps": 40}, None),
        ("min_step", {"min_step": 5e-3}, None),
        ("t_final", {"t_final": 2.5}, None),
        ("diverge_above", {"diverge_above": 1e4}, None),
    ],
    "rk4": [
        ("plant", {"plant": OTHER_PLANT}, None),
        ("gains of ii", {"gains": {**GAINS, "ii": GAINS["ii_paper"]}}, ("ii",)),
        ("dt", {"dt": 1e-3}, None),
        ("max_steps", {"max_steps": 700}, None),
        ("t_final", {"t_final": 2.5}, None),
        # (no "bs" row under rk4 here crosses 5: the stiff ones fail with SINGULAR_INPUT first)
        ("diverge_above", {"diverge_above": 2.0}, None),
    ],
}


def run_sweep(base_method: str, **change: Any) -> im.SweepResult:
    kwargs: dict[str, Any] = {
        "controllers": CONTROLLERS,
        "theta": THETA,
        "x0": X0,
        "theta_hat0": THETA_HAT0,
        "seed": SEED,
        "chunk_size": CHUNK,
        "progress": False,
        "plant": PLANT,
        "gains": GAINS,
        "method": base_method,
        **OPTIONS[base_method],
    }
    kwargs.update(change)
    return im.sweep(N, **kwargs)


def direct(res: im.SweepResult, controller: str, base_method: str, **change: Any) -> im.BatchResult:
    """The sweep's rows of ``controller`` as one batch_sim call on the sweep's own inputs."""
    opts: dict[str, Any] = {
        "plant": PLANT,
        "method": base_method,
        **OPTIONS[base_method],
        **change,
    }
    gains = opts.pop("gains", GAINS)
    return im.batch_sim(
        res.theta, res.x0, res.theta_hat0, controller=controller, gains=gains[controller], **opts
    )


def sweep_bits(res: im.SweepResult, controller: str) -> list[np.ndarray]:
    out = res.outputs[controller]
    return [bits(out[name]) for name in (*OUTPUT_FIELDS, "state_final")]


def same(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b))


@functools.cache
def base_sweep(method: str) -> im.SweepResult:
    return run_sweep(method)


@pytest.mark.parametrize("method", list(OPTIONS))
def test_sweep_rows_equal_batch_sim(method: str) -> None:
    res = base_sweep(method)
    # the inputs are the sweep's samples (i depends on (seed, i) only), inside their boxes
    want = sample_inputs(SEED, np.arange(N), THETA, X0, THETA_HAT0)
    for got, exp, box in zip((res.theta, res.x0, res.theta_hat0), want, (THETA, X0, THETA_HAT0)):
        assert_same_bits(got, exp, "inputs")
        assert np.all((got >= box.low) & (got <= box.high))
    for c in CONTROLLERS:
        batch = direct(res, c, method)
        for name in (*OUTPUT_FIELDS, "state_final"):
            assert_same_bits(res.outputs[c][name], getattr(batch, name), f"{c}: {name}")
        status = res.outputs[c]["status"]
        assert np.any(status == im.Status.OK), (c, status)
    # the bound stops some rows (the diverge_above variant below moves them)
    assert any(np.any(res.outputs[c]["status"] == im.Status.DIVERGED) for c in CONTROLLERS)


@pytest.mark.parametrize(("method", "label"), [(m, v[0]) for m in VARIANTS for v in VARIANTS[m]])
def test_each_sweep_option_changes_the_rows(method: str, label: str) -> None:
    res0 = base_sweep(method)
    (change, affected) = next((c, a) for name, c, a in VARIANTS[method] if name == label)
    res = run_sweep(method, **change)
    for c in CONTROLLERS:
        batch = direct(res, c, method, **change)
        for name in (*OUTPUT_FIELDS, "state_final"):
            assert_same_bits(res.outputs[c][name], getattr(batch, name), f"{label}, {c}: {name}")
        moved = not same(sweep_bits(res, c), sweep_bits(res0, c))
        if affected is None or c in affected:
            assert moved, f"{label}: the rows of {c} did not change"
        else:
            assert not moved, f"{label}: the rows of {c} changed"


@pytest.mark.parametrize("gains", [II_GAINS, BS_GAINS], ids=["IIGains", "BSGains"])
def test_one_gains_object_applies_to_its_kind(gains: Any) -> None:
    """A single IIGains goes to both I&I laws, a BSGains to "bs"; the others get defaults."""
    res = run_sweep("dopri5", gains=gains)
    for c in CONTROLLERS:
        fits = isinstance(gains, im.BSGains) == (c == "bs")
        batch = direct(res, c, "dopri5", gains={c: gains if fits else None})
        for name in (*OUTPUT_FIELDS, "state_final"):
            assert_same_bits(res.outputs[c][name], getattr(batch, name), f"{c}: {name}")


# ------------------------------------------------------------------------------------------
# region-of-attraction maps
# ------------------------------------------------------------------------------------------

ROA_THETA = np.array([0.15, 0.25, 0.3])
ROA_THETA_HAT0 = np.array([0.05, -0.05, 0.25])
ROA_GRID = {"x1_range": (-1.0, 0.9), "x2_range": (-0.8, 1.0), "resolution": (6, 5)}
ROA_X3 = 0.2
ROA_OPTIONS = {
    "dopri5": {**OPTIONS["dopri5"], "t_final": 6.0},
    "rk4": {**OPTIONS["rk4"], "t_final": 6.0},
}
ROA_VARIANTS = {
    "dopri5": [
        ("plant", {"plant": OTHER_PLANT}),
        ("gains", "other gains"),
        ("method", {"method": "rk4", "dt": 1e-3}),
        ("rtol", {"rtol": 1e-5}),
        ("atol", {"atol": 1e-5}),
        ("max_steps", {"max_steps": 60}),
        ("min_step", {"min_step": 5e-3}),
        ("t_final", {"t_final": 5.0}),
        ("diverge_above", {"diverge_above": 1e4}),
    ],
    "rk4": [
        ("plant", {"plant": OTHER_PLANT}),
        ("gains", "other gains"),
        ("dt", {"dt": 1e-3}),
        ("max_steps", {"max_steps": 2000}),
        ("t_final", {"t_final": 5.0}),
        ("diverge_above", {"diverge_above": 1e4}),
    ],
}
OTHER_GAINS = {
    "ii": im.IIGains(delta=0.8, k1=1.2, k2=0.9),
    "ii_paper": im.IIGains(delta=2.0, k1=0.5, k2=1.5),
    "bs": im.BSGains(c=(1.0, 2.0, 1.5), gamma=(1.5, 0.5, 1.0), theta3_min=0.1),
}


def run_roa(controller: str, base_method: str, **change: Any) -> Any:
    kwargs: dict[str, Any] = {
        **ROA_GRID,
        "x3": ROA_X3,
        "rows_per_task": 2,  # tasks of 2, 2 and 1 grid rows
        "plant": PLANT,
        "gains": GAINS[controller],
        "method": base_method,
        **ROA_OPTIONS[base_method],
    }
    kwargs.update(change)
    return im.roa(controller, ROA_THETA, ROA_THETA_HAT0, **kwargs)


def roa_direct(controller: str, base_method: str, **change: Any) -> im.BatchResult:
    """Every cell of the map as one batch_sim call, with the grid built here."""
    nx, ny = ROA_GRID["resolution"]
    x1 = np.linspace(*ROA_GRID["x1_range"], nx)
    x2 = np.linspace(*ROA_GRID["x2_range"], ny)
    g1, g2 = np.meshgrid(x1, x2)  # cell [j, i] is (x1[i], x2[j])
    x0 = np.column_stack([g1.ravel(), g2.ravel(), np.full(g1.size, ROA_X3)])
    opts: dict[str, Any] = {
        "plant": PLANT,
        "gains": GAINS[controller],
        "method": base_method,
        **ROA_OPTIONS[base_method],
        **change,
    }
    return im.batch_sim(ROA_THETA, x0, ROA_THETA_HAT0, controller=controller, **opts)


def assert_map_equals(res: Any, batch: im.BatchResult, what: str) -> None:
    shape = res.status.shape
    for name in ("status", "settling_time", "t_reached"):
        assert_same_bits(getattr(res, name), getattr(batch, name).reshape(shape), f"{what}: {name}")


def map_bits(res: Any) -> list[np.ndarray]:
    return [bits(getattr(res, name)) for name in ("status", "settling_time", "t_reached")]


@pytest.mark.parametrize("method", list(ROA_OPTIONS))
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_roa_honours_every_option(controller: str, method: str) -> None:
    base_map = run_roa(controller, method)
    assert base_map.status.shape == (5, 6)
    assert_map_equals(base_map, roa_direct(controller, method), "base")
    # the map has cells that settle and cells that fail (so that options can move settling
    # times, statuses and failure times)
    assert np.any(np.isfinite(base_map.settling_time)), base_map.settling_time
    assert np.any(base_map.status != im.Status.OK), base_map.status
    base_bits = map_bits(base_map)
    for label, change in ROA_VARIANTS[method]:
        if change == "other gains":
            change = {"gains": OTHER_GAINS[controller]}
        other = run_roa(controller, method, **change)
        assert_map_equals(other, roa_direct(controller, method, **change), label)
        assert not same(map_bits(other), base_bits), f"{label}: the map did not change"
