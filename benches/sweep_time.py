"""Where the wall time of ``ii-manip sweep`` goes: inside batch_sim and around it.

Runs the ``ii-manip sweep`` command line ``--repeats`` times, each in a fresh interpreter (so
start-up and imports are counted as a user sees them), with the driver's functions wrapped in
timers, and prints the median and range of every part:

- ``start-up and exit``: the interpreter before the first line of the timed child and after its
  last (at exit);
- ``import``: ``import ii_manip.cli`` (numpy, the core, the sweep package);
- ``batch_sim[c]``: the calls of ``batch_sim`` for controller ``c`` (on the worker thread);
- ``sampling``: ``sample_inputs`` (the Philox draws of each chunk, on the worker thread);
- ``chunk columns``: the rest of ``run_chunk`` (arguments, the long columns);
- ``fill``, ``write parts``: the driver thread's handling of finished chunks (overlapping the
  next chunk's batch_sim);
- ``setup``: the sweep before its first chunk (configuration, allocation, output directory);
- ``arguments, summary, print``: the command line around the sweep (parsing, statistics,
  tables, summary.csv);
- ``plots``: with ``--out``, the summary figure and its PNG, matplotlib's import included;
- ``outside batch_sim``: the whole run minus the batch_sim calls.

Parts on the worker thread and on the driver thread may overlap, so they need not add up.

Usage::

    python benches/sweep_time.py                          # ii-manip sweep --n 100000, 3 runs
    python benches/sweep_time.py --repeats 5 -- --n 10000 --out runs/t   # any sweep options

``--out DIR`` is removed before every run, so each run writes a fresh directory.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

# The child: wrap the driver's functions, run the command, write the timings as JSON.
CHILD = r"""
import json, sys, time
t_child = time.perf_counter()
import importlib
import ii_manip.cli
t_import = time.perf_counter() - t_child

timers = {}
depth = {}

def add(key, seconds, calls=1):
    total, n = timers.get(key, (0.0, 0))
    timers[key] = (total + seconds, n + calls)

def wrap(owner, name, key):
    inner = getattr(owner, name, None)
    if inner is None:
        return
    def timed(*args, **kwargs):
        # Only the outermost of nested timed calls of one key counts.
        depth[key] = depth.get(key, 0) + 1
        start = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            depth[key] -= 1
            if depth[key] == 0:
                add(key, time.perf_counter() - start)
    setattr(owner, name, timed)

im = sys.modules["ii_manip"]
runner = importlib.import_module("ii_manip.sweep.runner")
result = importlib.import_module("ii_manip.sweep.result")
bare_batch_sim = im.batch_sim

def batch_sim(*args, **kwargs):
    start = time.perf_counter()
    try:
        return bare_batch_sim(*args, **kwargs)
    finally:
        add("batch_sim[" + kwargs["controller"] + "]", time.perf_counter() - start)

im.batch_sim = batch_sim
wrap(runner, "sample_inputs", "sampling")
wrap(runner, "run_chunk", "run_chunk")
wrap(runner, "run_tasks", "run_tasks")
wrap(runner, "write_part", "write parts")
wrap(runner, "sweep", "sweep")
wrap(result.SweepResult, "fill", "fill")
for name in ("summary", "summary_records"):
    wrap(result.SweepResult, name, "statistics")
wrap(result.SweepResult, "plot", "plots")
argv = json.loads(sys.argv[1])
if "--out" in argv:
    start = time.perf_counter()
    import matplotlib.figure
    add("plots import", time.perf_counter() - start)
    wrap(matplotlib.figure.Figure, "savefig", "plots")
start = time.perf_counter()
code = ii_manip.cli.main(argv)
timers["main"] = (time.perf_counter() - start, 1)
timers["import"] = (t_import, 1)
timers["child"] = (time.perf_counter() - t_child, 1)
with open(sys.argv[2], "w") as fh:
    json.dump({k: list(v) for k, v in timers.items()}, fh)
sys.exit(code)
"""

PARTS = (
    "start-up and exit",
    "import",
    "setup",
    "sampling",
    "chunk columns",
    "fill",
    "write parts",
    "arguments, summary, print",
    "plots",
    "outside batch_sim",
    "total",
)


def one_run(argv: list[str]) -> dict[str, float]:
    """Run the command once in a fresh interpreter; seconds per part."""
    with tempfile.TemporaryDirectory() as tmp:
        timings = os.path.join(tmp, "timings.json")
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-c", CHILD, json.dumps(argv), timings],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        total = time.perf_counter() - start
        with open(timings) as fh:
            t = {k: v[0] for k, v in json.load(fh).items()}
    inside = {k: v for k, v in t.items() if k.startswith("batch_sim[")}
    run_chunk = t.get("run_chunk", 0.0)
    parts = {
        "start-up and exit": total - t["child"],
        "import": t["import"],
        "setup": t["sweep"] - t.get("run_tasks", 0.0),
        "sampling": t.get("sampling", 0.0),
        "chunk columns": run_chunk - t.get("sampling", 0.0) - sum(inside.values()),
        "fill": t.get("fill", 0.0),
        "write parts": t.get("write parts", 0.0),
        "arguments, summary, print": t["main"] - t["sweep"] - t.get("plots", 0.0),
        "plots": t.get("plots", 0.0) + t.get("plots import", 0.0),
        **inside,
        "outside batch_sim": total - sum(inside.values()),
        "total": total,
    }
    return parts


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "sweep_args", nargs="*", help="options of ii-manip sweep (after --); default --n 100000"
    )
    args = parser.parse_args()
    argv = ["sweep", *(args.sweep_args or ["--n", "100000"])]
    out = argv[argv.index("--out") + 1] if "--out" in argv else None

    import ii_manip as im

    runs = []
    for _ in range(args.repeats):
        if out is not None:
            shutil.rmtree(out, ignore_errors=True)
        runs.append(one_run(argv))
        print(f"run {len(runs)}: {runs[-1]['total']:.2f} s", file=sys.stderr, flush=True)
    keys = [k for k in PARTS if any(r.get(k) for r in runs)]
    keys[-2:-2] = sorted({k for r in runs for k in r if k.startswith("batch_sim[")})
    print(f"command: ii-manip {' '.join(argv)}  ({args.repeats} runs, fresh interpreter each)")
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} logical CPUs, {platform.system()} "
        f"{platform.release()}; Python {platform.python_version()}, ii_manip {im.__version__}"
    )
    print()
    print("| part | median [s] | min-max [s] |")
    print("|---|---|---|")
    for k in keys:
        values = [r.get(k, 0.0) for r in runs]
        print(f"| {k} | {statistics.median(values):.3f} | {min(values):.3f}-{max(values):.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
