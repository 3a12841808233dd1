"""
A sweep, interrupted and resumed
================================

:func:`ii_manip.sweep` runs ``n`` Monte Carlo samples of (θ, x(0), θ̂(0)) under each controller,
in chunks. With ``out=`` every finished chunk is written atomically to a Parquet file in that
directory, so a sweep stopped by Ctrl-C (or a crash) loses only the chunks in progress, and
``resume=True`` runs only the missing ones. Sample ``i`` depends only on the seed and ``i``, so
the resumed sweep is exactly the one that would have run without the interruption.

This page interrupts a sweep for real: the executor below (any
``concurrent.futures.Executor`` will do for ``sweep``) raises ``SIGINT`` in the main
thread once three chunks have finished, exactly what Ctrl-C at the terminal does.
"""

import _thread
import concurrent.futures
import signal
import tempfile
import threading
from pathlib import Path

import ii_manip
import matplotlib.pyplot as plt
import numpy as np


class CtrlCAfter(concurrent.futures.ThreadPoolExecutor):
    """A one-thread executor that presses Ctrl-C once ``chunks`` tasks have finished."""

    def __init__(self, chunks):
        super().__init__(max_workers=1)
        self.chunks = chunks
        self.finished = 0
        self.lock = threading.Lock()

    def submit(self, fn, /, *args, **kwargs):
        future = super().submit(fn, *args, **kwargs)
        future.add_done_callback(self._count)
        return future

    def _count(self, future):
        with self.lock:
            self.finished += 1
            if self.finished == self.chunks:
                _thread.interrupt_main(signal.SIGINT)


config = dict(
    controllers=("ii", "ii_paper", "bs"),
    theta=ii_manip.Uniform((0.0, 0.0, 0.0), (0.3, 0.3, 0.3)),
    x0=ii_manip.Uniform((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
    theta_hat0="zero",
    u_max=12.0,
    seed=7,
    chunk_size=1000,
    progress=False,
)
n = 8000
out = Path(tempfile.mkdtemp()) / "sweep"

interrupted = False
with CtrlCAfter(chunks=3) as executor:
    try:
        ii_manip.sweep(n, out=out, executor=executor, **config)
    except KeyboardInterrupt:
        interrupted = True
assert interrupted

# %%
# What the interrupted sweep left: a manifest and one Parquet part per finished chunk.
# ``SweepResult.load(..., allow_partial=True)`` reads the samples they hold.

print(sorted(p.name for p in (out / "parts").iterdir()))
partial = ii_manip.SweepResult.load(out, allow_partial=True)
print(f"saved: {partial.n_samples} of {n} samples, complete: {partial.complete}")
assert 0 < partial.n_samples < n and not partial.complete

# %%
# Run it again with ``resume=True`` (on the command line, ``ii-manip sweep ... --resume``):
# the finished chunks are read back, the others are computed.

res = ii_manip.sweep(n, out=out, resume=True, **config)
assert res.complete
print(f"resumed: {len(list((out / 'parts').iterdir()))} parts on disk, {res.n_samples} samples")

# %%
# The resumed result is the uninterrupted one, value for value, and reading the directory
# back gives it too.

fresh = ii_manip.sweep(n, **config)
assert res.equals(fresh)
assert ii_manip.SweepResult.load(out).equals(fresh)
print("resumed == uninterrupted: True")

# %%
# Success rates with their 95 % Wilson intervals, from :meth:`ii_manip.SweepResult.summary`:
# a drive limited to 12 V, and controllers that start from θ̂(0) = 0.

summary = res.summary()
print(summary[["n", "ok", "success_rate", "ci_low", "ci_high", "DIVERGED", "MAX_STEPS"]])

fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
y = np.arange(len(summary))
rate = summary["success_rate"].to_numpy()
err = np.vstack([rate - summary["ci_low"].to_numpy(), summary["ci_high"].to_numpy() - rate])
ax.errorbar(100 * rate, y, xerr=100 * err, fmt="o", capsize=4)
ax.set_yticks(y, summary.index)
ax.set_xlabel("success rate [%] (95 % Wilson interval)")
ax.set_title(f"{n:,} samples, |u| ≤ 12 V, θ̂(0) = 0")
ax.grid(alpha=0.3)
