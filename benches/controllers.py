"""Every controller of ii_manip on the benchmark workload, in one interleaved run.

The same N rows (``workload.make_workload``: theta ~ U[0, 0.5]^3, x0 = (U[-0.5, 0.5]^2, 0),
theta_hat(0) = (0, 0, theta3)) under each controller's default gains, Dormand-Prince at
rtol 1e-6, atol 1e-9 and RK4 at dt = 1e-3, t in [0, 20]. Rounds alternate between the
controllers so that a change in the machine's load hits all of them alike; the figure is the
median over rounds of trajectories per second, with accepted steps per trajectory and the
statuses (they do not depend on the round).

Run: ``python benches/controllers.py [--n 10000] [--repeats 5] [--threads 2]``; prints a
Markdown table.
"""

from __future__ import annotations

import argparse
import statistics
import time

import ii_manip as im
import numpy as np
from workload import ATOL, DIVERGE_ABOVE, RK4_DT, RTOL, T_FINAL, make_workload


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()
    w = make_workload(args.n)
    methods = {"dopri5": {"rtol": RTOL, "atol": ATOL}, "rk4": {"dt": RK4_DT}}
    cases = [(c, m) for m in methods for c in im.CONTROLLERS]
    rates: dict[tuple[str, str], list[float]] = {k: [] for k in cases}
    last: dict[tuple[str, str], im.BatchResult] = {}
    for _ in range(args.repeats):
        for c, m in cases:
            t = time.perf_counter()
            last[(c, m)] = im.batch_sim(
                w.theta,
                w.x0,
                w.theta_hat0,
                controller=c,
                method=m,
                t_final=T_FINAL,
                diverge_above=DIVERGE_ABOVE,
                num_threads=args.threads,
                **methods[m],
            )
            rates[(c, m)].append(args.n / (time.perf_counter() - t))
    print(f"N = {args.n}, {args.repeats} rounds, threads = {args.threads or 'all'}\n")
    print("| method | controller | trajectories/s (median) | steps/trajectory | statuses |")
    print("|---|---|---|---|---|")
    for c, m in cases:
        r = last[(c, m)]
        counts = np.bincount(r.status, minlength=len(im.Status))
        statuses = ", ".join(f"{im.Status(i).name} {k}" for i, k in enumerate(counts) if k)
        print(
            f"| {m} | {c} | {statistics.median(rates[(c, m)]):,.0f} "
            f"| {np.mean(r.n_steps):.1f} | {statuses} |"
        )


if __name__ == "__main__":
    main()
