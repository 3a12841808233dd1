"""Choosing the default gains of "ii_ext" by measurement, on the compiled core.

The θ3-adaptive I&I law trades the speed of θ3's estimation (γ3) and the damping of the
estimation errors' effect (κ) against stiffness: z3' = −γ3·(M0·x3²·x4)²·z3 and the damping
κ·Σψ² grow fast with the state. This script measures, for a grid of (γ3, κ, c4) with
δ = k1 = k2 = 1:

- over the default sweep box with θ̂(0) = 0 (θ ~ U[0, 0.3]³, x1(0) ~ U[−1, 1], x2(0) = x3(0) = 0,
  ``ii_manip.sweep``'s sampler and seed 0), Dormand–Prince at rtol 1e-6, atol 1e-9: the
  fraction of rows that regulate (status OK and settled), rows ending in MAX_STEPS, and the
  median and 99th percentile of accepted steps, against "ii" on the same rows;
- how well θ3 is learned: the median |ϑ3(20) − θ3| over the box;
- scenario B (θ = (0.1, 0.2, 0.3), x0 = (0.5, 0, 0), θ̂(0) = 0) under Dormand–Prince and RK4
  at dt = 1e-3: status, settling time, ϑ3(20).

Run: ``python benches/ii_ext_tuning.py [--n 10000]``; prints a Markdown table.
"""

from __future__ import annotations

import argparse
import itertools
import time

import ii_manip as im
import numpy as np
from ii_manip.sweep.runner import DEFAULT_THETA, DEFAULT_X0
from ii_manip.sweep.sampling import sample_inputs


def box_rows(n: int, seed: int = 0):
    """The default sweep box with theta_hat(0) = 0, as ``ii_manip.sweep`` samples it."""
    return sample_inputs(seed, np.arange(n), DEFAULT_THETA, DEFAULT_X0, "zero")


def estimate3(state_final: np.ndarray, g: im.IIExtGains) -> np.ndarray:
    m0 = im.PlantParams().M0
    s = state_final
    return s[:, 5] + g.gamma3 * m0 * s[:, 2] ** 3 * s[:, 6] / 3.0


def measure(theta, x0, th0, controller: str, gains=None) -> dict:
    t = time.perf_counter()
    r = im.batch_sim(theta, x0, th0, controller=controller, gains=gains)
    wall = time.perf_counter() - t
    ok = r.status == im.Status.OK
    settled = ok & np.isfinite(r.settling_time)
    out = {
        "regulated": float(np.mean(settled)),
        "max_steps": int(np.sum(r.status == im.Status.MAX_STEPS)),
        "median_steps": float(np.median(r.n_steps)),
        "p99_steps": float(np.percentile(r.n_steps, 99)),
        "wall": wall,
    }
    if controller == "ii_ext":
        err = np.abs(estimate3(r.state_final, gains) - theta[:, 2])
        out["theta3_err"] = float(np.median(err[ok])) if ok.any() else float("nan")
    return out


def scenario_b(g: im.IIExtGains) -> dict:
    theta, x0, th0 = [[0.1, 0.2, 0.3]], [[0.5, 0.0, 0.0]], [[0.0, 0.0, 0.0]]
    out = {}
    for method in ("dopri5", "rk4"):
        r = im.batch_sim(theta, x0, th0, controller="ii_ext", gains=g, method=method)
        status = im.Status(int(r.status[0])).name
        est3 = float(estimate3(r.state_final, g)[0])
        out[method] = (status, float(r.settling_time[0]), est3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--gamma3", type=float, nargs="+", default=[0.003, 0.01, 0.03, 0.1])
    ap.add_argument("--kappa", type=float, nargs="+", default=[0.003, 0.01, 0.03])
    ap.add_argument("--c4", type=float, nargs="+", default=[2.0])
    args = ap.parse_args()

    theta, x0, th0 = box_rows(args.n)
    ii = measure(theta, x0, th0, "ii")
    print(f"N = {args.n} rows of the default box, theta_hat(0) = 0; Dormand-Prince rtol 1e-6\n")
    print(
        f'"ii": regulated {100 * ii["regulated"]:.1f} %, median steps {ii["median_steps"]:.0f}, '
        f"p99 {ii['p99_steps']:.0f}, {ii['wall']:.2f} s\n"
    )
    print(
        "| gamma3 | kappa | c4 | regulated | MAX_STEPS rows | median steps (x ii) | p99 steps "
        "| median abs(vartheta3 - theta3) | B dopri5 | B rk4 | wall s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for g3, kappa, c4 in itertools.product(args.gamma3, args.kappa, args.c4):
        g = im.IIExtGains(gamma3=g3, kappa=kappa, c4=c4)
        m = measure(theta, x0, th0, "ii_ext", g)
        b = scenario_b(g)
        cell = {k: f"{v[0]} {v[1]:.2f} s, {v[2]:.4f}" for k, v in b.items()}
        print(
            f"| {g3:g} | {kappa:g} | {c4:g} | {100 * m['regulated']:.2f} % | {m['max_steps']} "
            f"| {m['median_steps']:.0f} ({m['median_steps'] / ii['median_steps']:.2f}) "
            f"| {m['p99_steps']:.0f} | {m['theta3_err']:.2e} | {cell['dopri5']} | {cell['rk4']} "
            f"| {m['wall']:.2f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
