"""Crash safety of sweeps: resume after SIGKILL, clean stop on Ctrl-C (SIGINT), refusal of a
mismatched configuration, and recovery from damaged or foreign parts."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import ii_manip as im
import numpy as np
import pytest
from ii_manip.sweep import Fixed, SweepConfigError, SweepResult, Uniform, sweep
from ii_manip.sweep.runner import ChunkTask, run_chunk
from ii_manip.sweep.store import read_part

THETA = Uniform((0.0, 0.0, 0.0), (0.4, 0.4, 0.4))
X0 = Uniform((-1.2, -0.5, 0.0), (1.2, 0.5, 0.0))
SMALL = dict(theta=THETA, x0=X0, seed=5, t_final=2.0, progress=False)

# The child process runs a sweep described by a JSON argument. A "delay" wraps every chunk in a
# thread executor that sleeps first, so that a kill reliably lands mid-run however fast the
# core is; rows do not depend on the executor.
CHILD = r"""
import concurrent.futures as cf, json, signal, sys, time
from ii_manip.sweep import Fixed, Uniform, sweep

# A child started from a shell's background job inherits SIGINT as ignored; a user's Python
# has this handler.
signal.signal(signal.SIGINT, signal.default_int_handler)

spec = json.loads(sys.argv[1])
executor = None
if spec.get("delay"):
    class Slow(cf.ThreadPoolExecutor):
        def submit(self, fn, *args, **kwargs):
            def slow(*a, **k):
                time.sleep(spec["delay"])
                return fn(*a, **k)
            return super().submit(slow, *args, **kwargs)
    executor = Slow(max_workers=1)
dist = {"uniform": lambda d: Uniform(d["low"], d["high"]), "fixed": lambda d: Fixed(d["value"])}
try:
    sweep(
        spec["n"],
        controllers=tuple(spec["controllers"]),
        theta=dist[spec["theta"]["kind"]](spec["theta"]),
        x0=dist[spec["x0"]["kind"]](spec["x0"]),
        theta_hat0=spec["theta_hat0"],
        seed=spec["seed"],
        chunk_size=spec["chunk_size"],
        out=spec["out"],
        executor=executor,
        progress=False,
        **spec["options"],
    )
except KeyboardInterrupt:
    sys.exit(130)
"""


def _spawn(spec: dict) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", CHILD, json.dumps(spec)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _parts(directory: Path) -> list[Path]:
    return sorted((directory / "parts").glob("part-*.parquet"))


def _wait_for_parts(proc: subprocess.Popen, directory: Path, count: int, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while len(_parts(directory)) < count:
        if proc.poll() is not None:
            raise AssertionError(f"child ended early ({proc.returncode}): {proc.stderr.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"no {count} parts after {timeout} s")
        time.sleep(0.02)


def test_resume_after_sigkill_equals_uninterrupted_run(tmp_path):
    out = tmp_path / "killed"
    n, chunk = 40, 4
    spec = {
        "n": n,
        "controllers": ["ii", "bs"],
        "theta": THETA.to_dict(),
        "x0": X0.to_dict(),
        "theta_hat0": "zero",
        "seed": 5,
        "chunk_size": chunk,
        "out": str(out),
        "options": {"t_final": 2.0},
        "delay": 0.25,
    }
    proc = _spawn(spec)
    _wait_for_parts(proc, out, 3, timeout=60)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    proc.stdout.close()
    proc.stderr.close()
    survivors = {p.name: p.stat().st_mtime_ns for p in _parts(out)}
    assert 3 <= len(survivors) < n // chunk, "the kill must land mid-run"
    with pytest.raises(ValueError, match="missing"):
        SweepResult.load(out)
    partial = SweepResult.load(out, allow_partial=True)
    assert 0 < partial.n_samples < n

    resumed = sweep(n, chunk_size=chunk, out=out, resume=True, **SMALL)
    uninterrupted = sweep(n, chunk_size=chunk, **SMALL)
    assert resumed.equals(uninterrupted)
    assert SweepResult.load(out).equals(uninterrupted)
    # Finished chunks were skipped, not rewritten.
    for name, mtime in survivors.items():
        assert (out / "parts" / name).stat().st_mtime_ns == mtime
    assert len(_parts(out)) == n // chunk
    assert not list((out / "parts").glob(".*"))  # no temporary files left


def _seconds_per_trajectory(t_final: float, rows: int) -> float:
    """Wall time per trajectory of the regulating workload below (rk4, fixed step)."""
    t0 = time.perf_counter()
    im.batch_sim(
        np.array([0.1, 0.2, 0.3]),
        np.column_stack([np.linspace(0.2, 0.5, rows), np.zeros(rows), np.zeros(rows)]),
        np.array([0.0, 0.0, 0.3]),
        controller="ii",
        method="rk4",
        t_final=t_final,
    )
    return (time.perf_counter() - t0) / rows


def test_ctrl_c_stops_inside_a_chunk_and_leaves_a_resumable_directory(tmp_path):
    # Chunks of trajectories that regulate (θ3 known), integrated with fixed-step rk4 over
    # 100 s so that every row costs the same; the chunk size is chosen so that one chunk takes
    # about five seconds here (the measurement sizes the work, it asserts nothing). SIGINT goes
    # out as soon as part 0 is on disk, deep inside chunk 1's batch_sim: a driver that noticed
    # Ctrl-C only between chunks would write part 1 before it stopped.
    # (Much longer horizons are avoided on purpose: the states decay into subnormal numbers,
    # whose arithmetic is far slower, and the cost would stop being predictable.)
    t_final = 100.0
    chunk = int(min(4000, max(2, np.ceil(5.0 / _seconds_per_trajectory(t_final, 8)))))
    options = {"t_final": t_final, "method": "rk4"}
    theta, x0 = Fixed((0.1, 0.2, 0.3)), Uniform((0.2, 0.0, 0.0), (0.5, 0.0, 0.0))
    out = tmp_path / "interrupted"
    spec = {
        "n": 3 * chunk,
        "controllers": ["ii"],
        "theta": theta.to_dict(),
        "x0": x0.to_dict(),
        "theta_hat0": "theta3_known",
        "seed": 1,
        "chunk_size": chunk,
        "out": str(out),
        "options": options,
    }
    proc = _spawn(spec)
    _wait_for_parts(proc, out, 1, timeout=120)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)  # a bound against hanging, not a measure
    _, err = proc.communicate()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "resume" in err
    assert [p.name for p in _parts(out)] == ["part-000000.parquet"]

    kwargs = dict(
        controllers=("ii",),
        theta=theta,
        x0=x0,
        theta_hat0="theta3_known",
        seed=1,
        chunk_size=chunk,
        progress=False,
        **options,
    )
    config = SweepResult.load(out, allow_partial=True).config
    on_disk = read_part(out, 0, config)
    fresh = run_chunk(ChunkTask(0, 0, chunk, config))
    for name, arr in fresh.items():
        assert np.array_equal(on_disk[name], arr, equal_nan=True), name
    resumed = sweep(3 * chunk, out=out, resume=True, **kwargs)
    assert resumed.complete
    assert SweepResult.load(out).equals(resumed)
    assert np.all(resumed.outputs["ii"]["status"] == 0)


@pytest.fixture()
def stored(tmp_path) -> tuple[Path, SweepResult]:
    out = tmp_path / "stored"
    return out, sweep(12, chunk_size=4, out=out, **SMALL)


@pytest.mark.parametrize(
    ("change", "names"),
    [
        ({"seed": 6}, "seed"),
        ({"t_final": 2.5}, "options.t_final"),
        ({"theta": Uniform((0, 0, 0), (0.5, 0.4, 0.4))}, "theta.high"),
        ({"controllers": ("ii",)}, "controllers"),
        ({"theta_hat0": "theta3_known"}, "theta_hat0"),
        ({"n": 13}, "n:"),
        ({"chunk_size": 5}, "chunk_size"),
        ({"gains": im.IIGains(delta=2.0)}, "options.gains.ii"),
    ],
)
def test_resume_with_another_configuration_is_refused(stored, change, names):
    out, _ = stored
    args = {"n": 12, "chunk_size": 4, **SMALL, **change}
    with pytest.raises(SweepConfigError, match="configuration differs") as info:
        sweep(out=out, resume=True, **args)
    assert names in str(info.value)
    assert "stored" in str(info.value) and "requested" in str(info.value)


def test_resume_of_a_finished_sweep_recomputes_nothing(stored, monkeypatch):
    out, first = stored
    from ii_manip.sweep import runner

    def forbidden(task):
        raise AssertionError("a finished chunk was recomputed")

    monkeypatch.setattr(runner, "run_chunk", forbidden)
    again = sweep(12, out=out, resume=True, **SMALL)  # chunk size taken from the manifest
    assert again.equals(first)


def test_resume_into_an_empty_directory_starts_fresh(tmp_path):
    result = sweep(6, chunk_size=3, out=tmp_path / "new", resume=True, **SMALL)
    assert result.equals(sweep(6, chunk_size=3, **SMALL))


def test_damaged_part_and_temporary_files_are_recomputed(stored):
    out, first = stored
    parts = _parts(out)
    parts[1].write_bytes(parts[1].read_bytes()[:100])  # a part cut short by a disk failure
    (out / "parts" / ".part-000002.parquet.deadbeef.tmp").write_bytes(b"half")
    with pytest.warns(UserWarning, match="invalid sweep part"):
        again = sweep(12, out=out, resume=True, **SMALL)
    assert again.equals(first)
    assert SweepResult.load(out).equals(first)
    assert not list((out / "parts").glob(".*"))


def test_part_of_another_sweep_is_refused(stored, tmp_path):
    out, _ = stored
    other = tmp_path / "other"
    sweep(12, chunk_size=4, out=other, **{**SMALL, "seed": 99})
    os.replace(_parts(other)[0], _parts(out)[0])
    with pytest.raises(SweepConfigError, match="another sweep"):
        sweep(12, out=out, resume=True, **SMALL)


def test_parts_without_manifest_are_refused(stored, tmp_path):
    out, _ = stored
    (out / "manifest.json").unlink()
    with pytest.raises(FileExistsError, match="no manifest"):
        sweep(12, chunk_size=4, out=out, **SMALL)
