"""Sweeps and region maps of load-estimating controllers: their tables gain a column of the
load estimate, equal to ``batch_sim``'s ``load_estimate`` for the same rows, bit for bit; a
sweep or map without load estimation keeps its table as it was."""

from __future__ import annotations

import warnings

import ii_manip as im
import numpy as np
import pyarrow.parquet as pq
import pytest
from ii_manip.sweep import SweepResult, Uniform, roa, sweep
from ii_manip.sweep.columns import COLUMNS, FINAL_COLUMNS, LOAD_COLUMN, table_columns
from sweep_rows import direct

THETA = Uniform((0.0, 0.0, 0.0), (0.3, 0.3, 0.3))
X0 = Uniform((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0))
LOAD = (1.0, 0.0, 0.0)
#: "ii" estimates the load, "bs" does not: the column is there, NaN in the rows of "bs".
GAINS = {"ii": im.IIGains(k_load=1.0)}
BASE = dict(
    theta=THETA,
    x0=X0,
    theta_hat0="theta3_known",
    seed=5,
    t_final=4.0,
    progress=False,
    disturbance=LOAD,
)
N = 12


@pytest.fixture(scope="module")
def loaded() -> SweepResult:
    return sweep(N, controllers=("ii", "bs"), gains=GAINS, chunk_size=5, **BASE)


def test_the_column_follows_the_final_states_and_holds_the_estimates(loaded):
    cols = table_columns(loaded.config)
    assert LOAD_COLUMN not in COLUMNS
    assert cols.index(LOAD_COLUMN) == cols.index(FINAL_COLUMNS[-1]) + 1
    table = loaded.columns()
    assert tuple(table) == cols
    ii = direct(loaded, "ii")
    assert np.array_equal(loaded.load_estimate["ii"], ii.load_estimate)
    assert np.all(np.isnan(loaded.load_estimate["bs"]))
    # Rows ordered by (controller, sample): the first N are "ii"'s.
    assert np.array_equal(table[LOAD_COLUMN][:N], ii.load_estimate)
    # The estimates are estimates of the 1 N m load, not a placeholder.
    assert np.all(np.isfinite(ii.load_estimate)) and np.median(ii.load_estimate) > 0.5
    assert tuple(loaded.to_pandas().columns) == cols


def test_a_sweep_without_load_estimation_keeps_its_table():
    plain = sweep(4, controllers=("ii", "bs"), **BASE)
    assert LOAD_COLUMN not in table_columns(plain.config)
    assert plain.load_estimate is None
    assert LOAD_COLUMN not in plain.columns()
    # Gains at their defaults estimate nothing either.
    same = sweep(4, controllers=("ii",), gains=im.IIGains(), **BASE)
    assert same.load_estimate is None


def test_the_parts_hold_the_column_and_load_back_equal(loaded, tmp_path):
    again = sweep(N, controllers=("ii", "bs"), gains=GAINS, chunk_size=5, out=tmp_path, **BASE)
    assert again.equals(loaded)
    part = pq.read_table(tmp_path / "parts" / "part-000000.parquet")
    assert LOAD_COLUMN in part.column_names
    assert SweepResult.load(tmp_path).equals(loaded)


def test_a_part_without_the_column_is_recomputed_on_resume(loaded, tmp_path):
    sweep(N, controllers=("ii", "bs"), gains=GAINS, chunk_size=5, out=tmp_path, **BASE)
    # A part as a version before the column would have written it.
    path = tmp_path / "parts" / "part-000001.parquet"
    table = pq.read_table(path)
    pq.write_table(
        table.drop_columns([LOAD_COLUMN]).replace_schema_metadata(table.schema.metadata), path
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        resumed = sweep(
            N,
            controllers=("ii", "bs"),
            gains=GAINS,
            chunk_size=5,
            out=tmp_path,
            resume=True,
            **BASE,
        )
    assert [str(w.message) for w in caught if "discarding" in str(w.message)] == [
        f"discarding invalid sweep part {path}"
    ]
    assert resumed.equals(loaded)
    assert LOAD_COLUMN in pq.read_table(path).column_names


def test_region_map_of_a_load_estimating_controller():
    args = ("ii", (0.1, 0.2, 0.15), "theta3_known", (-1.0, 1.0), (-1.0, 1.0), (3, 2))
    res = roa(*args, gains=im.IIGains(k_load=1.0), disturbance=LOAD, t_final=4.0)
    assert res.load_estimate is not None and res.load_estimate.shape == (2, 3)
    x0 = res.initial_states()
    th = np.broadcast_to(res.theta, x0.shape)
    expected = im.batch_sim(
        th,
        x0,
        np.broadcast_to(res.theta_hat0, x0.shape),
        controller="ii",
        gains=im.IIGains(k_load=1.0),
        disturbance=np.asarray(LOAD),
        t_final=4.0,
    )
    assert np.array_equal(res.load_estimate.ravel(), expected.load_estimate)
    assert np.array_equal(res.status.ravel(), expected.status)
    plain = roa(*args, disturbance=LOAD, t_final=4.0)
    assert plain.load_estimate is None


def test_cli_roa_writes_the_load_estimates(tmp_path):
    from ii_manip.cli import main

    data = tmp_path / "roa.npz"
    argv = ["roa", "--controllers", "ii", "bs", "--grid", "3", "2", "--t-final", "3"]
    argv += ["--disturbance", "1", "0", "0", "--gains", "k_load=1", "--data", str(data)]
    assert main([*argv, "--no-progress"]) == 0
    with np.load(data) as z:
        assert "load_estimate_ii" in z and "load_estimate_bs" not in z
        assert z["load_estimate_ii"].shape == z["status_ii"].shape
        assert np.all(np.isfinite(z["load_estimate_ii"]))
