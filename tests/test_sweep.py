"""Sweeps: sampling by (seed, i), determinism across chunking/threads/executors, statistics,
Parquet output, replay, plots and the ``sweep`` command."""

from __future__ import annotations

import concurrent.futures as cf
import io
import json
import math
import multiprocessing

import ii_manip as im
import numpy as np
import pytest
from ii_manip.sweep import Fixed, Normal, SweepResult, Uniform, replay, sweep, wilson_interval
from ii_manip.sweep.config import batch_kwargs
from ii_manip.sweep.progress import ProgressBar
from ii_manip.sweep.result import METRICS, STATUS_NAMES
from ii_manip.sweep.sampling import philox4x32, sample_inputs, uniforms

# Small and short: the point here is bookkeeping and determinism, not physics. The box mixes
# regulating and diverging runs so that both branches of every statistic are exercised.
THETA = Uniform((0.0, 0.0, 0.0), (0.4, 0.4, 0.4))
X0 = Uniform((-1.2, -0.5, 0.0), (1.2, 0.5, 0.0))
# THETA and X0 as options of `ii-manip sweep`.
BOX_ARGS = (
    "--theta-low 0 0 0 --theta-high 0.4 0.4 0.4 --x0-low -1.2 -0.5 0 --x0-high 1.2 0.5 0"
).split()
BASE = dict(theta=THETA, x0=X0, seed=7, t_final=3.0, progress=False)
N = 48


@pytest.fixture(scope="module")
def reference() -> SweepResult:
    return sweep(N, chunk_size=N, **BASE)


# ---------------------------------------------------------------------------------- sampling


def _philox_one(ctr, key):
    out = philox4x32([np.array([w], dtype=np.uint32) for w in ctr], key)
    return [int(w[0]) for w in out]


def test_philox_known_answers():
    # Known-answer vectors of Philox4x32-10 published with the Random123 library.
    assert _philox_one([0, 0, 0, 0], (0, 0)) == [0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8]
    assert _philox_one([0xFFFFFFFF] * 4, (0xFFFFFFFF, 0xFFFFFFFF)) == [
        0x408F276D,
        0x41C83B0E,
        0xA20BC7C6,
        0x6D5451FD,
    ]
    assert _philox_one(
        [0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344], (0xA4093822, 0x299F31D0)
    ) == [0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1]


def test_uniforms_depend_only_on_seed_and_index():
    idx = np.arange(1000)
    whole = uniforms(11, idx, 0)
    assert whole.shape == (1000, 6)
    assert np.all((whole >= 0.0) & (whole < 1.0))
    pieces = np.concatenate([uniforms(11, idx[a:b], 0) for a, b in [(0, 3), (3, 500), (500, 1000)]])
    assert np.array_equal(whole, pieces)
    perm = np.random.default_rng(0).permutation(1000)
    assert np.array_equal(uniforms(11, idx[perm], 0), whole[perm])
    # Indices beyond 2**32 use the high counter word.
    big = np.array([2**32 + 5, 5], dtype=np.uint64)
    assert not np.array_equal(*uniforms(11, big, 0))
    assert not np.array_equal(uniforms(12, idx, 0), whole)
    assert not np.array_equal(uniforms(11, idx, 1), whole)
    # A crude uniformity check: every column's mean and variance.
    assert np.allclose(whole.mean(axis=0), 0.5, atol=0.04)
    assert np.allclose(whole.var(axis=0), 1 / 12, atol=0.01)


def test_uniform_bounds_and_fixed_components():
    d = Uniform((0.1, -1.0, 0.25), (0.2, 1.0, 0.25))
    th, x, th_hat = sample_inputs(3, np.arange(500), d, d, "zero")
    assert np.all((th[:, 0] >= 0.1) & (th[:, 0] < 0.2))
    assert np.all((th[:, 1] >= -1.0) & (th[:, 1] < 1.0))
    assert np.all(th[:, 2] == 0.25)  # low == high is exactly fixed
    assert not np.array_equal(th, x)  # independent streams per input
    assert np.all(th_hat == 0.0)


def test_normal_moments_and_fixed():
    d = Normal((1.0, -2.0, 0.0), (0.5, 2.0, 0.0))
    z = d.transform(uniforms(5, np.arange(40_000), 0))
    # Deterministic draw; the bounds are ~5 standard errors of the estimates.
    assert np.allclose(z[:, :2].mean(axis=0), [1.0, -2.0], atol=5 * np.array([0.5, 2.0]) / 200)
    assert np.allclose(z[:, :2].std(axis=0), [0.5, 2.0], rtol=0.02)
    assert np.all(z[:, 2] == 0.0)
    assert np.all(np.isfinite(z))
    f = Fixed((1.0, 2.0, 3.0)).transform(uniforms(5, np.arange(3), 0))
    assert np.array_equal(f, np.tile([1.0, 2.0, 3.0], (3, 1)))


def test_theta3_known_mode():
    th, _, th_hat = sample_inputs(2, np.arange(50), THETA, X0, "theta3_known")
    assert np.all(th_hat[:, :2] == 0.0)
    assert np.array_equal(th_hat[:, 2], th[:, 2])


@pytest.mark.parametrize(
    "make",
    [
        lambda: Uniform((1, 0, 0), (0, 0, 0)),
        lambda: Uniform((0, 0), (1, 1)),
        lambda: Normal(0.0, -1.0),
        lambda: Fixed((0.0, float("nan"), 0.0)),
    ],
)
def test_bad_distributions(make):
    with pytest.raises(ValueError):
        make()


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"n": 0}, ValueError, "n must be"),
        ({"n": 4.0}, TypeError, "n must be"),
        ({"n": True}, TypeError, "n must be"),
        ({"chunk_size": np.float64(2)}, TypeError, "chunk_size"),
        ({"controllers": ("ii", "nope")}, ValueError, "nope"),
        ({"theta_hat0": "guess"}, ValueError, "theta_hat0"),
        ({"t_eval": [0.0, 1.0]}, TypeError, "t_eval"),
        ({"colour": "red"}, TypeError, "colour"),
        ({"seed": -1}, ValueError, "seed"),
        ({"chunk_size": 0}, ValueError, "chunk_size"),
        ({"method": "euler"}, ValueError, "method"),
    ],
)
def test_bad_sweep_arguments(kwargs, error, match):
    args = {"n": 4, **BASE, **kwargs}
    with pytest.raises(error, match=match):
        sweep(**args)


# ------------------------------------------------------------------------------ determinism


def test_rows_are_batch_sim_of_the_sampled_inputs(reference):
    idx = np.arange(N)
    th, x, th_hat = sample_inputs(BASE["seed"], idx, THETA, X0, "zero")
    assert np.array_equal(reference.theta, th)
    assert np.array_equal(reference.x0, x)
    assert np.array_equal(reference.theta_hat0, th_hat)
    assert np.array_equal(reference.sample, idx)
    for c in ("ii", "bs"):
        direct = im.batch_sim(th, x, th_hat, **batch_kwargs(reference.config, c))
        out = reference.outputs[c]
        for name in ("status", "t_reached", "n_steps", "n_rejected", "n_rhs", *METRICS):
            assert np.array_equal(out[name], getattr(direct, name), equal_nan=True), name
        assert np.array_equal(out["state_final"], direct.state_final, equal_nan=True)
    statuses = np.concatenate([reference.outputs[c]["status"] for c in ("ii", "bs")])
    assert (statuses == 0).any() and (statuses != 0).any(), "the box should mix outcomes"


@pytest.mark.parametrize("chunk_size", [1, 7, 20])
def test_same_rows_for_any_chunk_size(reference, chunk_size):
    assert sweep(N, chunk_size=chunk_size, **BASE).equals(reference)


def test_numpy_integers_for_n_and_chunk_size(reference):
    got = sweep(np.int64(N), chunk_size=np.int32(7), **BASE)
    assert got.equals(reference) and type(got.config["n"]) is int


def test_same_rows_for_any_thread_count(reference):
    for threads in (1, 2):
        assert sweep(N, chunk_size=10, num_threads=threads, **BASE).equals(reference)


def test_same_rows_on_thread_and_process_executors(reference):
    with cf.ThreadPoolExecutor(max_workers=2) as ex:
        assert sweep(N, chunk_size=9, executor=ex, num_threads=1, **BASE).equals(reference)
    # "spawn": a forked child would inherit the parent's thread-pool state without its threads.
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=2, mp_context=ctx) as ex:
        assert sweep(N, chunk_size=16, executor=ex, num_threads=1, **BASE).equals(reference)


def test_first_samples_do_not_depend_on_n(reference):
    short = sweep(10, chunk_size=3, **BASE)
    for c in short.controllers:
        for name, arr in short.outputs[c].items():
            assert np.array_equal(arr, reference.outputs[c][name][:10], equal_nan=True)


def test_task_exception_propagates():
    class Broken(cf.ThreadPoolExecutor):
        def submit(self, fn, *args, **kwargs):
            def fail(*a, **k):
                raise RuntimeError("worker lost")

            return super().submit(fail, *args, **kwargs)

    with Broken(max_workers=1) as ex, pytest.raises(RuntimeError, match="worker lost"):
        sweep(8, chunk_size=2, executor=ex, **BASE)


# ------------------------------------------------------------------------------- statistics


def test_wilson_interval_known_values():
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.4901624, abs=1e-6)
    assert high == pytest.approx(0.9433178, abs=1e-6)
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775328, abs=1e-6)
    assert wilson_interval(10, 10)[1] == 1.0
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_summary_equals_numpy_on_the_table(reference):
    df = reference.to_pandas()
    assert len(df) == 2 * N
    summary = reference.summary()
    assert list(summary.index) == ["ii", "bs"]
    for c in ("ii", "bs"):
        rows = df[df["controller"] == c]
        status = rows["status"].to_numpy()
        ok = status == 0
        row = summary.loc[c]
        assert row["n"] == N and row["ok"] == ok.sum()
        assert row["success_rate"] == ok.mean()
        assert (row["ci_low"], row["ci_high"]) == wilson_interval(int(ok.sum()), N)
        for code, name in enumerate(STATUS_NAMES):
            if code:
                assert row[name] == np.count_nonzero(status == code)
        settled = ok & np.isfinite(rows["settling_time"].to_numpy())
        assert row["settled"] == settled.sum()
        for m in METRICS:
            v = rows[m].to_numpy()[ok]
            v = v[np.isfinite(v)]
            assert row[f"{m}_count"] == v.size
            if v.size:
                assert row[f"{m}_mean"] == pytest.approx(np.mean(v), rel=1e-12, abs=0)
                for q, name in zip((0.05, 0.5, 0.95), ("q05", "q50", "q95")):
                    assert row[f"{m}_{name}"] == pytest.approx(np.quantile(v, q), rel=1e-12)
            else:
                assert math.isnan(row[f"{m}_mean"])


def test_to_pandas_layout(reference):
    df = reference.to_pandas()
    assert list(df["controller"].cat.categories) == ["ii", "bs"]
    assert df["sample"].tolist() == list(range(N)) * 2
    ii = df[df["controller"] == "ii"].reset_index(drop=True)
    bs = df[df["controller"] == "bs"].reset_index(drop=True)
    inputs = [c for c in df.columns if c.startswith("theta") and c.endswith(("1", "2", "3"))]
    assert ii[inputs].equals(bs[inputs])  # the same samples under both controllers
    assert np.array_equal(
        ii["x1_final"], reference.outputs["ii"]["state_final"][:, 0], equal_nan=True
    )


# ---------------------------------------------------------------------------- output, replay


def test_parquet_output_and_load(tmp_path, reference):
    import pandas as pd

    out = tmp_path / "run"
    result = sweep(N, chunk_size=10, out=out, **BASE)
    assert result.equals(reference)
    parts = sorted((out / "parts").glob("part-*.parquet"))
    assert len(parts) == 5
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["seed"] == 7 and manifest["config"]["chunk_size"] == 10
    assert manifest["config"]["theta"] == THETA.to_dict()
    assert SweepResult.load(out).equals(result)
    table = pd.read_parquet(out / "parts")
    assert len(table) == 2 * N
    assert set(table["controller"].astype(str)) == {"ii", "bs"}
    with pytest.raises(FileExistsError, match="resume"):
        sweep(N, chunk_size=10, out=out, **BASE)
    single = tmp_path / "one.parquet"
    result.to_parquet(single)
    assert len(pd.read_parquet(single)) == 2 * N


def test_replay_reproduces_rows(tmp_path, reference):
    out = tmp_path / "run"
    sweep(12, chunk_size=5, out=out, **BASE)
    for i in (0, 5, 11):
        for c in ("ii", "bs"):
            traj = replay(reference, i, controller=c)
            row = {name: reference.outputs[c][name][i] for name in reference.outputs[c]}
            assert int(traj.status) == row["status"]
            assert traj.t_reached == row["t_reached"]
            assert np.array_equal(traj.state_final, row["state_final"], equal_nan=True)
            for m in METRICS:
                a, b = getattr(traj, m), row[m]
                assert (math.isnan(a) and math.isnan(b)) or a == b, m  # t_eval adds no steps
            assert traj.t[0] == 0.0 and traj.states.shape == (len(traj.t), 6)
    # The same sample from a seed, from a directory, and on a custom grid.
    by_seed = replay(7, 5, controller="bs", theta=THETA, x0=X0, theta_hat0="zero", t_final=3.0)
    by_dir = replay(out, 5, controller="bs")
    assert by_seed.t_reached == by_dir.t_reached and by_seed.iae == by_dir.iae
    grid = np.linspace(0.0, 1.0, 11)
    assert np.array_equal(replay(reference, 3, t_eval=grid).t, grid)
    with pytest.raises(ValueError, match="sample index"):
        replay(reference, N)


def test_plot(reference):
    fig = reference.plot()
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible()]
    assert "settling_time" in titles
    # theta1..3, x1_0, x2_0 vary in this sweep; x3_0 and theta_hat0 do not.
    assert {f"success vs {c}" for c in ("theta1", "theta2", "theta3", "x1_0", "x2_0")} <= set(
        titles
    )
    assert "success vs x3_0" not in titles
    fig.savefig(io.BytesIO(), format="png")


# ------------------------------------------------------------------------- progress and CLI


def test_progress_bar_line():
    stream = io.StringIO()
    bar = ProgressBar(1000, initial=100, stream=stream, log_interval=0.0)
    bar.update(400)
    bar.close()
    text = stream.getvalue()
    assert "500/1,000 samples" in text and "50.0%" in text
    assert "/s" in text and "ETA" in text
    assert text.rstrip().splitlines()[-1].count("500/1,000") == 1


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_in_a_log_is_whole_lines_and_few():
    stream = io.StringIO()
    bar = ProgressBar(1000, stream=stream, label="roa ii", unit="cells", log_interval=3600.0)
    for _ in range(10):
        bar.update(100)
        bar.refresh()
    bar.close("finished")
    text = stream.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    # The start, the end (nothing in between: the interval has not passed), the message.
    assert len(lines) == 3, lines
    assert lines[0].startswith("roa ii") and "0/1,000 cells" in lines[0]
    assert "1,000/1,000 cells" in lines[1] and "100.0%" in lines[1]
    assert lines[2] == "finished"


def test_progress_on_a_terminal_is_redrawn_in_place(monkeypatch):
    stream = _Terminal()
    bar = ProgressBar(1000, initial=100, stream=stream, min_interval=0.0)
    for _ in range(9):
        bar.update(100)
    bar.close("finished")
    text = stream.getvalue()
    # One line, redrawn after each carriage return, ended once, then the message.
    assert text.count("\n") == 2 and text.endswith("\nfinished\n")
    draws = text.split("\n")[0].split("\r")
    assert len(draws) > 2 and "1000/1000" in draws[-1] and "sweep" in draws[-1]
    # In Jupyter stderr is no terminal, but the bar is still drawn in place (tqdm.auto).
    from ii_manip.sweep import progress

    monkeypatch.setattr(progress, "_in_notebook", lambda: True)
    captured = io.StringIO()
    monkeypatch.setattr(progress.sys, "stderr", captured)
    bar = ProgressBar(10)
    bar.update(10)
    bar.close()
    assert isinstance(bar._bar, progress._InPlace) and "\r" in captured.getvalue()


def test_progress_disabled_writes_nothing():
    stream = _Terminal()
    bar = ProgressBar(10, stream=stream, enabled=False)
    bar.update(5)
    bar.refresh()
    bar.close("finished")
    assert stream.getvalue() == ""


def test_progress_false_is_silent(capsys):
    sweep(6, chunk_size=2, **{**BASE, "progress": False})
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""
    sweep(6, chunk_size=2, **{**BASE, "progress": True})
    assert "6/6 samples" in capsys.readouterr().err


def test_cli_sweep(tmp_path, capsys):
    from ii_manip.cli import main

    out = tmp_path / "cli"
    argv = [
        "sweep",
        "--n",
        "20",
        "--controllers",
        "ii",
        "bs",
        "--seed",
        "3",
        *BOX_ARGS,
        "--t-final",
        "3",
        "--chunk-size",
        "8",
        "--out",
        str(out),
        "--no-progress",
    ]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "95% CI" in text and "settling_time" in text
    assert (out / "summary.png").stat().st_size > 0
    assert (out / "summary.csv").exists()
    loaded = SweepResult.load(out)
    expected = sweep(20, theta=THETA, x0=X0, seed=3, t_final=3.0, chunk_size=8, progress=False)
    assert loaded.equals(expected)
    assert main(argv) == 1  # exists, no --resume
    assert "resume" in capsys.readouterr().err
    assert main([*argv, "--resume"]) == 0
