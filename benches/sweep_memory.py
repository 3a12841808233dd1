"""Peak memory of a large sweep: only per-sample summaries are kept.

Runs ``ii_manip.sweep`` over ``--n`` samples (default 10^6) under the given controllers and
reports the peak resident set size of the process (``resource.getrusage``), the RSS after the
imports (the baseline), and the bytes held by the returned SweepResult. The horizon is short by
default because memory does not depend on it (no trajectories are stored), only run time does.

Usage::

    python benches/sweep_memory.py                       # 10^6 samples, ii and bs, t_final 2 s
    python benches/sweep_memory.py --n 100000 --t-final 20 --out runs/sweep-bench
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import time


def rss_mb() -> float:
    """Current resident set size in MB (Linux /proc), or NaN elsewhere."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        return float("nan")


def peak_rss_mb() -> float:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # Linux reports KiB, macOS bytes.
    return peak / 2**20 if sys.platform == "darwin" else peak / 2**10


def result_mb(result) -> float:
    total = result.sample.nbytes + result.theta.nbytes + result.x0.nbytes
    total += result.theta_hat0.nbytes
    for out in result.outputs.values():
        total += sum(a.nbytes for a in out.values())
    return total / 2**20


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--controllers", nargs="+", default=["ii", "bs"])
    parser.add_argument("--t-final", type=float, default=2.0)
    parser.add_argument("--chunk-size", type=int, default=None)
    parser.add_argument("--out", default=None, help="also write Parquet parts here")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args()

    import ii_manip as im
    import numpy as np  # noqa: F401  (part of the baseline)
    import pyarrow.parquet  # noqa: F401
    from ii_manip.sweep import sweep

    baseline = rss_mb()
    out = args.out
    t0 = time.perf_counter()
    result = sweep(
        args.n,
        controllers=tuple(args.controllers),
        t_final=args.t_final,
        chunk_size=args.chunk_size,
        out=out,
        progress=not args.no_progress,
    )
    wall = time.perf_counter() - t0
    summary = result.summary()
    print(f"machine     : {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}")
    print(f"python      : {platform.python_version()}, ii_manip {getattr(im, '__version__', '?')}")
    print(
        f"sweep       : n = {args.n:,} samples x {len(args.controllers)} controllers, "
        f"t_final {args.t_final:g} s, chunk_size {result.config['chunk_size']}, "
        f"Parquet {'on' if out else 'off'}"
    )
    print(f"wall time   : {wall:.1f} s ({args.n / wall:,.0f} samples/s)")
    print(f"baseline RSS: {baseline:.0f} MB (after imports)")
    print(f"result      : {result_mb(result):.0f} MB of numpy arrays")
    print(f"peak RSS    : {peak_rss_mb():.0f} MB")
    print(
        "success     : "
        + ", ".join(f"{c} {summary.loc[c, 'success_rate']:.3f}" for c in result.controllers)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
