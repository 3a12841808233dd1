"""Sweeps under the stiff methods keep their rows' counters of Jacobians, LU factorisations and
switches: the columns ``n_jac``, ``n_lu``, ``n_switch`` are in the table (in memory and in the
Parquet parts) exactly when the sweep's method is "rodas5p" or "auto", equal to ``batch_sim``'s
for the same rows, bit for bit; a sweep under "dopri5" or "rk4" keeps its table and its parts."""

from __future__ import annotations

import warnings

import ii_manip as im
import numpy as np
import pyarrow.parquet as pq
import pytest
from ii_manip._validate import METHODS
from ii_manip.sweep import SweepResult, Uniform, sweep
from ii_manip.sweep.columns import (
    COLUMNS,
    FINAL_COLUMNS,
    LOAD_COLUMN,
    STIFF_COUNTERS,
    STIFF_METHODS,
    table_columns,
)
from ii_manip.sweep.config import build_config
from sweep_rows import direct

COUNTERS = ("n_jac", "n_lu", "n_switch")
#: The stiff "ii_ext" gains of the benchmarks: "auto" switches to Rodas5P in some rows.
STIFF = im.IIExtGains(gamma3=0.7, kappa=0.5, c4=2.0)
BASE = dict(
    theta=Uniform((0.0, 0.0, 0.0), (0.3, 0.3, 0.3)),
    x0=Uniform((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
    seed=0,
    t_final=4.0,
    progress=False,
)
CONTROLLERS = ("ii_ext", "bs")
N = 12
CHUNK = 5

#: The columns of a sweep's table before the counters existed, as its stored parts hold them.
PLAIN_COLUMNS = (
    "controller",
    "sample",
    "theta1",
    "theta2",
    "theta3",
    "x1_0",
    "x2_0",
    "x3_0",
    "theta_hat1_0",
    "theta_hat2_0",
    "theta_hat3_0",
    "status",
    "t_reached",
    "x1_final",
    "x2_final",
    "x3_final",
    "theta_hat1_final",
    "theta_hat2_final",
    "theta_hat3_final",
    "n_steps",
    "n_rejected",
    "n_rhs",
    "settling_time",
    "overshoot",
    "iae",
    "ise",
    "u_energy",
    "u_peak",
    "est_error",
)


def run(method: str, **kwargs) -> SweepResult:
    return sweep(
        N,
        controllers=CONTROLLERS,
        gains=STIFF,
        chunk_size=CHUNK,
        method=method,
        **BASE,
        **kwargs,
    )


@pytest.fixture(scope="module", params=STIFF_METHODS)
def stiff(request) -> SweepResult:
    return run(request.param)


def config_of(method: str) -> dict:
    return build_config(
        N,
        controllers=CONTROLLERS,
        theta_hat0="zero",
        chunk_size=CHUNK,
        method=method,
        **{k: v for k, v in BASE.items() if k != "progress"},
    )


def test_the_counters_are_columns_exactly_under_the_stiff_methods():
    assert set(STIFF_COUNTERS) == set(COUNTERS)
    assert not set(COUNTERS) & set(COLUMNS)
    assert set(STIFF_METHODS) < set(METHODS)
    for method in METHODS:
        cols = table_columns(config_of(method))
        if method in STIFF_METHODS:
            at = cols.index("n_rhs") + 1
            assert cols[at : at + 3] == COUNTERS
            assert tuple(c for c in cols if c not in COUNTERS) == COLUMNS
        else:
            assert cols == COLUMNS == PLAIN_COLUMNS


def test_the_columns_hold_batch_sims_counters(stiff):
    method = stiff.config["options"]["method"]
    table = stiff.columns()
    assert tuple(table) == table_columns(stiff.config)
    assert tuple(stiff.to_pandas().columns) == tuple(table)
    for k, c in enumerate(CONTROLLERS):
        want = direct(stiff, c)
        for name in COUNTERS:
            got = stiff.outputs[c][name]
            assert got.dtype == np.int64
            assert np.array_equal(got, getattr(want, name)), (c, name)
            # Rows ordered by (controller, sample).
            assert np.array_equal(table[name][k * N : (k + 1) * N], getattr(want, name))
        for name in ("status", "n_steps", "n_rejected", "n_rhs"):
            assert np.array_equal(stiff.outputs[c][name], getattr(want, name)), (c, name)
    # Counts of a stiff method, not zeros: Rodas5P factorises once per attempted step, and
    # "auto" switches in some of the stiff rows.
    ext = stiff.outputs["ii_ext"]
    tried = ext["n_steps"] + ext["n_rejected"]
    if method == "rodas5p":
        assert np.array_equal(ext["n_lu"], tried)
        assert np.all(ext["n_jac"] > 0) and np.all(ext["n_switch"] == 0)
    else:
        assert np.any(ext["n_switch"] > 0) and np.any(ext["n_jac"] > 0)
        assert np.all(ext["n_lu"] <= tried)


def test_the_parts_hold_the_counters_and_read_back_equal(stiff, tmp_path):
    method = stiff.config["options"]["method"]
    again = run(method, out=tmp_path)
    assert again.equals(stiff)
    part = pq.read_table(tmp_path / "parts" / "part-000000.parquet")
    # A part holds the table's columns (in the order the chunk computed them).
    assert set(part.column_names) == set(table_columns(stiff.config))
    for name in COUNTERS:
        assert part.schema.field(name).type == "int64"
    assert SweepResult.load(tmp_path).equals(stiff)


def test_a_resumed_sweep_reads_the_counters_back(stiff, tmp_path):
    method = stiff.config["options"]["method"]
    run(method, out=tmp_path)
    # An interrupted run: the last chunk never finished.
    (tmp_path / "parts" / "part-000002.parquet").unlink()
    assert not SweepResult.load(tmp_path, allow_partial=True).complete
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resumed = run(method, out=tmp_path, resume=True)
    assert resumed.equals(stiff)
    for c in CONTROLLERS:
        for name in COUNTERS:
            assert np.array_equal(resumed.outputs[c][name], stiff.outputs[c][name])


def test_a_part_without_the_counters_is_recomputed_on_resume(stiff, tmp_path):
    method = stiff.config["options"]["method"]
    run(method, out=tmp_path)
    # A part as a version before the counters would have written it.
    path = tmp_path / "parts" / "part-000001.parquet"
    table = pq.read_table(path)
    pq.write_table(
        table.drop_columns(list(COUNTERS)).replace_schema_metadata(table.schema.metadata), path
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        resumed = run(method, out=tmp_path, resume=True)
    assert [str(w.message) for w in caught if "discarding" in str(w.message)] == [
        f"discarding invalid sweep part {path}"
    ]
    assert resumed.equals(stiff)
    assert set(pq.read_table(path).column_names) == set(table_columns(stiff.config))


@pytest.mark.parametrize("method", ["dopri5", "rk4"])
def test_an_explicit_sweep_keeps_its_table_and_its_parts(method, tmp_path):
    first = run(method, out=tmp_path)
    assert tuple(first.columns()) == PLAIN_COLUMNS
    assert tuple(first.to_pandas().columns) == PLAIN_COLUMNS
    assert not set(COUNTERS) & set(first.outputs["ii_ext"])
    parts = sorted((tmp_path / "parts").glob("part-*.parquet"))
    assert len(parts) == 3
    for part in parts:
        assert set(pq.read_table(part).column_names) == set(PLAIN_COLUMNS)
    stamps = [p.stat().st_mtime_ns for p in parts]
    # Its parts are the table's: a resume keeps every one of them.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resumed = run(method, out=tmp_path, resume=True)
    assert resumed.equals(first)
    assert [p.stat().st_mtime_ns for p in parts] == stamps


def test_counters_and_load_estimate_together():
    res = sweep(
        6,
        controllers=("ii", "bs"),
        gains={"ii": im.IIGains(k_load=1.0)},
        method="rodas5p",
        disturbance=(1.0, 0.0, 0.0),
        **BASE,
    )
    cols = table_columns(res.config)
    assert cols.index("n_jac") == cols.index("n_rhs") + 1
    assert cols.index(LOAD_COLUMN) == cols.index(FINAL_COLUMNS[-1]) + 1
    assert tuple(res.columns()) == cols
    want = direct(res, "ii")
    for name in (*COUNTERS, LOAD_COLUMN):
        assert np.array_equal(res.outputs["ii"][name], getattr(want, name), equal_nan=True)
