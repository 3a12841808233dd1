"""The stiff "ii_ext" rows under Dormand–Prince, Rodas5P and "auto", on the compiled core.

At γ3 = 0.7, κ = 0.5, c4 = 2 (δ = k1 = k2 = 1) the "ii_ext" loop is stiff in a short transient.
This script runs N rows of the default sweep box with θ̂(0) = 0 (θ ~ U[0, 0.3]³,
x1(0) ~ U[−1, 1], ``ii_manip.sweep``'s sampler and seed 0) at the default tolerances
(rtol 1e-6, atol 1e-9) and reports, per method: wall time, rows ending MAX_STEPS, and the
median and 99th percentile of right-hand-side equivalents per row. A Jacobian counts as the
N + 1 = 8 evaluations of the right-hand side a finite-difference one over the state and t
would make (7 states, plus t), so RHS-equivalents = n_rhs + 8·n_jac; Dormand–Prince has
n_jac = 0. With ``--ref K`` the first K rows are also integrated by SciPy's LSODA (rtol 1e-9,
atol 1e-12) on the test suite's reference right-hand side, and the outcomes of "rodas5p" and
"auto" compared with it.

A second table puts "auto" beside "dopri5" where nothing is stiff: the same N rows with
θ̂(0) = (0, 0, θ3) under each controller's default gains, both methods timed alternately in
one run, ``--repeats`` times each; it reports the smallest wall time of each, their ratio and
the rows "auto" switched.

Run: ``python benches/stiff_rodas5p.py [--n 1000] [--ref 0] [--repeats 5]``; prints Markdown
tables.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import ii_manip as im
import numpy as np
from ii_manip.sweep.runner import DEFAULT_THETA, DEFAULT_X0
from ii_manip.sweep.sampling import sample_inputs

STIFF = im.IIExtGains(gamma3=0.7, kappa=0.5, c4=2.0)
JAC_RHS = 8


def run(method: str, theta, x0, th0, controller="ii_ext", gains=STIFF) -> tuple[float, object]:
    t = time.perf_counter()
    r = im.batch_sim(theta, x0, th0, controller=controller, gains=gains, method=method)
    return time.perf_counter() - t, r


def default_gains(n: int, repeats: int) -> None:
    """ "auto" against "dopri5" on the default box with θ3 known and default gains."""
    theta, x0, th0 = sample_inputs(0, np.arange(n), DEFAULT_THETA, DEFAULT_X0, "theta3_known")
    print(f"\nN = {n} rows, theta_hat(0) = (0, 0, theta3), default gains; min of {repeats}\n")
    print("| controller | dopri5 wall (s) | auto wall (s) | auto / dopri5 | rows switched |")
    print("|---|---|---|---|---|")
    for controller in im.CONTROLLERS:
        walls = {"dopri5": [], "auto": []}
        switched = 0
        for _ in range(repeats):
            for method in walls:
                wall, r = run(method, theta, x0, th0, controller, None)
                walls[method].append(wall)
                if method == "auto":
                    switched = int(np.sum(r.n_switch > 0))
        dp, au = min(walls["dopri5"]), min(walls["auto"])
        print(f"| {controller} | {dp:.3f} | {au:.3f} | {au / dp:.2f} | {switched} |")


def lsoda(theta, x0, th0) -> str:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    import reference_models as rm
    from scipy.integrate import solve_ivp

    y0 = np.concatenate([x0, th0, [rm.ii_ext_initial_input(x0, th0, None, STIFF)]])

    def diverged(t, s):
        return float(np.max(np.abs(s))) - 1e4

    diverged.terminal = True
    sol = solve_ivp(
        lambda t, s: rm.rhs_ii_ext(t, s, theta, None, STIFF),
        (0.0, 20.0),
        y0,
        method="LSODA",
        rtol=1e-9,
        atol=1e-12,
        events=[diverged],
    )
    return {0: "OK", 1: "DIVERGED"}.get(sol.status, "FAILED")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--ref", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    theta, x0, th0 = sample_inputs(0, np.arange(args.n), DEFAULT_THETA, DEFAULT_X0, "zero")
    print(f"N = {args.n} rows, ii_ext at gamma3 = 0.7, kappa = 0.5, c4 = 2; rtol 1e-6\n")
    print(
        "| method | wall (s) | MAX_STEPS rows | OK rows | median RHS-eq. | p99 RHS-eq. "
        "| rows switched |"
    )
    print("|---|---|---|---|---|---|---|")
    results = {}
    for method in ("dopri5", "rodas5p", "auto"):
        wall, r = run(method, theta, x0, th0)
        results[method] = r
        eq = r.n_rhs + JAC_RHS * r.n_jac
        print(
            f"| {method} | {wall:.2f} | {int(np.sum(r.status == im.Status.MAX_STEPS))} "
            f"| {int(np.sum(r.status == im.Status.OK))} | {np.median(eq):.0f} "
            f"| {np.percentile(eq, 99):.0f} | {int(np.sum(r.n_switch > 0))} |"
        )
    if args.ref:
        wants = [lsoda(theta[i], x0[i], th0[i]) for i in range(args.ref)]
        for method in ("rodas5p", "auto"):
            r = results[method]
            agree = 0
            for i, want in enumerate(wants):
                got = im.Status(int(r.status[i])).name
                agree += got == want
                if got != want:
                    print(f"row {i}: {method} {got}, LSODA {want}")
            print(f"\n{method} and LSODA agree on {agree} of {args.ref} rows' outcomes")
    default_gains(args.n, args.repeats)


if __name__ == "__main__":
    main()
