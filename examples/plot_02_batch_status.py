"""
Ten thousand trajectories and their statuses
============================================

:func:`ii_manip.batch_sim` integrates many rows in parallel (in Rust, on every core) and returns
a :class:`ii_manip.BatchResult` of arrays, one entry per row. A row that fails is not an
exception: it gets a :class:`ii_manip.Status` code, and the other rows are unaffected.

The rows here draw θ uniformly from [0, 0.3]³ and the start angle from [-1, 1] rad, and the
controllers start from θ̂(0) = 0, so they do not know θ3.
"""

import time

import ii_manip
import matplotlib.pyplot as plt
import numpy as np

n = 10_000
rng = np.random.default_rng(2026)
theta = rng.uniform(0.0, 0.3, size=(n, 3))
x0 = np.zeros((n, 3))
x0[:, 0] = rng.uniform(-1.0, 1.0, size=n)

results = {}
for controller in ("ii", "bs", "ii_ext"):
    start = time.perf_counter()
    res = ii_manip.batch_sim(theta, x0, controller=controller)
    elapsed = time.perf_counter() - start
    results[controller] = res
    assert len(res) == n
    counts = np.bincount(res.status, minlength=len(ii_manip.Status))
    text = ", ".join(f"{s.name} {counts[s]}" for s in ii_manip.Status if counts[s])
    print(f"{controller:8s} {elapsed:5.2f} s   {text}")

# %%
# The counts per status. The I&I law ``"ii"`` cannot adapt θ3: with θ̂3 = 0 it cancels the
# wrong input gain, and many rows escape (``DIVERGED``). Backstepping adapts θ3 and regulates
# every row, as does ``"ii_ext"``, the I&I law that adapts it too.

fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
width = 0.8 / len(results)
codes = np.arange(len(ii_manip.Status))
for k, (controller, res) in enumerate(results.items()):
    counts = np.bincount(res.status, minlength=len(ii_manip.Status))
    ax.bar(codes + (k - (len(results) - 1) / 2) * width, counts, width, label=controller)
ax.set_xticks(codes, [s.name for s in ii_manip.Status], rotation=20)
ax.set_ylabel(f"rows of {n:,}")
ax.set_title("Status of each row, θ̂(0) = 0")
ax.legend()

# %%
# Metrics are per row too; ``res.ok`` masks the rows that reached ``t_final``.

for controller, res in results.items():
    ok = res.ok
    print(
        f"{controller:8s} OK {ok.mean():7.2%}   median settling time "
        f"{np.nanmedian(res.settling_time[ok]):.2f} s   median steps {np.median(res.n_steps):.0f}"
    )
