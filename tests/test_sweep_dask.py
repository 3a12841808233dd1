"""Sweeps on Dask distributed: a real LocalCluster of worker processes gives the local rows."""

from __future__ import annotations

import logging

import pytest

distributed = pytest.importorskip("distributed")

from ii_manip.sweep import SweepResult, Uniform, sweep  # noqa: E402

THETA = Uniform((0.0, 0.0, 0.0), (0.4, 0.4, 0.4))
X0 = Uniform((-1.2, -0.5, 0.0), (1.2, 0.5, 0.0))
# THETA and X0 as options of `ii-manip sweep`.
BOX_ARGS = (
    "--theta-low 0 0 0 --theta-high 0.4 0.4 0.4 --x0-low -1.2 -0.5 0 --x0-high 1.2 0.5 0"
).split()
BASE = dict(theta=THETA, x0=X0, seed=21, t_final=2.0, progress=False)
N = 30


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    ) as cl:
        yield cl


def test_dask_executor_gives_the_local_result(cluster):
    local = sweep(N, chunk_size=N, **BASE)
    with distributed.Client(cluster) as client:
        executor = client.get_executor()
        remote = sweep(N, chunk_size=4, executor=executor, num_threads=1, **BASE)
        # Both worker processes took part.
        assert len(client.scheduler_info()["workers"]) == 2
    assert remote.equals(local)


def sweep_argv(n, chunk_size, out, *extra):
    """The command line of a small sweep into `out`, with the module's box."""
    return [
        "sweep",
        "--n",
        str(n),
        "--seed",
        "21",
        "--t-final",
        "2",
        *BOX_ARGS,
        "--chunk-size",
        str(chunk_size),
        "--out",
        str(out),
        "--no-progress",
        *extra,
    ]


def test_cli_dask_address(cluster, tmp_path, capsys):
    from ii_manip.cli import main

    out = tmp_path / "dask"
    argv = sweep_argv(N, 5, out, "--num-threads", "1", "--dask", cluster.scheduler_address)
    assert main(argv) == 0
    assert "95% CI" in capsys.readouterr().out
    assert SweepResult.load(out).equals(sweep(N, chunk_size=N, **BASE))


def test_cli_dask_options_are_exclusive(capsys):
    from ii_manip.cli import main

    assert main(["sweep", "--n", "2", "--dask", "tcp://x:1", "--dask-local", "2"]) == 2
    assert "not allowed with" in capsys.readouterr().err


def test_cli_dask_local(tmp_path, capsys):
    from ii_manip.cli import main

    out = tmp_path / "local"
    assert main(sweep_argv(8, 4, out, "--dask-local", "2")) == 0
    capsys.readouterr()
    assert SweepResult.load(out).equals(sweep(8, chunk_size=8, **BASE))
