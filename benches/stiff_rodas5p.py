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

With ``--peers K`` (default 50) a peers table follows: the first K rows under SciPy's LSODA
and Radau (``peer_scipy_stiff.py``: ``solve_ivp`` per row, finite-difference Jacobians, the
right-hand side compiled by numba where numba is installed, plain Python otherwise; the table
says which) at the package's tolerances, beside the package's three methods on the same K rows
in one ``batch_sim`` call each, on one thread as the peers' loop: wall time per row (the
package's is its call's wall time over K), the peers' median and total, RHS-equivalents
(median, 99th percentile; for the peers their evaluations outside Jacobians plus 8 per
Jacobian), rows failing and the ratio of total wall times.

A last table puts "auto" beside "dopri5" where nothing is stiff: the same N rows with
θ̂(0) = (0, 0, θ3) under each controller's default gains, both methods timed alternately in
one run, ``--repeats`` times each; it reports the smallest wall time of each, their ratio and
the rows "auto" switched.

Run: ``python benches/stiff_rodas5p.py [--n 1000] [--ref 0] [--peers 50] [--repeats 5]``;
prints Markdown tables.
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


RTOL, ATOL = 1e-6, 1e-9  # batch_sim's defaults, which run() uses
T_FINAL = 20.0


def run(
    method: str, theta, x0, th0, controller="ii_ext", gains=STIFF, threads=None
) -> tuple[float, object]:
    t = time.perf_counter()
    r = im.batch_sim(
        theta, x0, th0, controller=controller, gains=gains, method=method, num_threads=threads
    )
    return time.perf_counter() - t, r


def reference_models():
    """The test suite's reference right-hand sides (tests/reference_models.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    import reference_models as rm

    return rm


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
    from scipy.integrate import solve_ivp

    rm = reference_models()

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


def peers(theta, x0, th0, k: int) -> None:
    """The peers table of the module docstring, on the first ``k`` rows."""
    import peer_scipy_stiff as ps

    rm = reference_models()
    theta, x0, th0 = theta[:k], x0[:k], th0[:k]
    y0 = np.array(
        [[*x0[i], *th0[i], rm.ii_ext_initial_input(x0[i], th0[i], None, STIFF)] for i in range(k)]
    )
    gains = ps.gains_vector(STIFF)
    options = dict(rtol=RTOL, atol=ATOL, jac_rhs=JAC_RHS)
    for method in ps.METHODS:  # compile the law (or load it from numba's cache), warm SciPy
        ps.solve(method, theta[:1], y0[:1], gains, t_final=1e-3, **options)
    rows = []  # (solver, RHS, failing, mean ms, median ms or None, total s, RHS-eq.)
    core = {}
    for method in ("dopri5", "rodas5p", "auto"):
        wall, r = run(method, theta, x0, th0, threads=1)
        core[method] = r
        failing = int(np.sum(r.status != im.Status.OK))
        eq = r.n_rhs + JAC_RHS * r.n_jac
        rows.append((f"ii_manip {method}", "compiled core", failing, wall / k, None, wall, eq))
    kind = "numba" if ps.COMPILED else "plain Python"
    found = {}
    for method in ps.METHODS:
        found[method] = p = ps.solve(method, theta, y0, gains, t_final=T_FINAL, **options)
        total = float(p.wall.sum())
        failing = int(np.sum(~p.ok))
        rows.append(
            (f"SciPy {method}", kind, failing, total / k, np.median(p.wall), total, p.rhs_eq)
        )
    base = {name: total for name, _, _, _, _, total, _ in rows}
    print(
        f"\nPeers: the first {k} rows, rtol {RTOL:g}, atol {ATOL:g}, one thread each; "
        f"the peers' right-hand side: {kind}\n"
    )
    print(
        "| solver | right-hand side | rows failing | wall per row, mean (ms) "
        "| wall per row, median (ms) | wall, total (s) | median RHS-eq. | p99 RHS-eq. "
        "| total / rodas5p's | total / auto's |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, kind_, failing, mean, median, total, eq in rows:
        med = "—" if median is None else f"{1e3 * median:.2f}"
        print(
            f"| {name} | {kind_} | {failing} | {1e3 * mean:.2f} | {med} | {total:.3f} "
            f"| {np.median(eq):,.0f} | {np.percentile(eq, 99):,.0f} "
            f"| {total / base['ii_manip rodas5p']:.2f} | {total / base['ii_manip auto']:.2f} |"
        )
    ro = core["rodas5p"]
    ro_ok = ro.status == im.Status.OK
    for method, p in found.items():
        differ = np.flatnonzero(p.ok != ro_ok)
        both = p.ok & ro_ok
        gap = np.max(np.abs(p.state_final[both] - ro.state_final[both]), initial=0.0)
        where = f" (rows {differ.tolist()})" if differ.size else ""
        print(
            f"\nSciPy {method} and ii_manip rodas5p: outcomes differ on {differ.size} of {k} "
            f"rows{where}; largest final-state difference on the {int(both.sum())} rows both "
            f"end OK: {gap:.2e}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--ref", type=int, default=0)
    ap.add_argument("--peers", type=int, default=50)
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
    if args.peers:
        peers(theta, x0, th0, min(args.peers, args.n))
    default_gains(args.n, args.repeats)


if __name__ == "__main__":
    main()
