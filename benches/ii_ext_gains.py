"""Preliminary gain study of the theta3-adaptive I&I controller ("ii_ext"), on the reference.

A tool, not a test: it runs the independent NumPy reference (tests/reference_models.py) under
SciPy's RK45 (Dormand-Prince 5(4)) at rtol 1e-6, atol 1e-9 - the tolerances of the core's
default integrator - and prints one table row per candidate (gamma3, kappa, c4) beside "ii" with
its default gains, on the same samples of the default sweep box:

    theta ~ U[0, 0.3]^3,  x0 = (U[-1, 1], 0, 0),  theta_hat(0) = 0,  t in [0, 20] s.

Columns: ``reg`` the fraction regulated (reached t_final without any |state| above 1e4 and
ended inside the settling band max(0.02 |x1(0)|, 1e-3) of the specification); ``div`` / ``cap``
runs that diverged / hit the right-hand-side cap; ``nfev`` median and maximum over all runs
(capped runs count the cap); ``dth3`` median and maximum of the final theta3 estimation
error over the regulated runs; scenario B (theta = (0.1, 0.2, 0.3), x0 = (0.5, 0, 0),
theta_hat(0) = 0): its settling time and nfev under RK45 and, with ``--rk4``, its settling
time under classic RK4 at dt = 1e-3 ("div" if it diverges numerically).

    python benches/ii_ext_gains.py                       # the default grid, 40 samples
    python benches/ii_ext_gains.py --n 60 --gamma3 0.01 0.03 --kappa 0.01 --c4 1 2 5 --rk4

Single process; a full default run takes several minutes.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import reference_models as rm  # noqa: E402

T_FINAL = 20.0
RTOL, ATOL = 1e-6, 1e-9
DIVERGE_ABOVE = 1e4
SCENARIO_B = ((0.1, 0.2, 0.3), (0.5, 0.0, 0.0))


class TooManyEvaluations(RuntimeError):
    """The right-hand-side cap of one run was reached."""


def band(x10: float) -> float:
    """Half-width of the settling band of the specification."""
    return max(0.02 * abs(x10), 1e-3)


def initial_state(controller: str, x0, gains) -> np.ndarray:
    s = np.concatenate([np.asarray(x0, float), np.zeros(3)])
    if controller == "ii_ext":
        s = np.append(s, rm.ii_ext_initial_input(x0, (0.0, 0.0, 0.0), None, gains))
    return s


def run_rk45(controller: str, theta, x0, gains, max_nfev: int, dense: bool = False) -> dict:
    """One RK45 run: status, final state, nfev (and the solution when ``dense``)."""
    s0 = initial_state(controller, x0, gains)
    count = [0]

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        count[0] += 1
        if count[0] > max_nfev:
            raise TooManyEvaluations
        return rm.rhs(y, theta, controller, None, gains)

    def diverged(t: float, y: np.ndarray) -> float:
        return float(np.max(np.abs(y))) - DIVERGE_ABOVE

    diverged.terminal = True
    diverged.direction = 1.0
    out = {"nfev": 0, "status": "ok", "y_end": None, "sol": None, "t_end": math.nan}
    try:
        sol = solve_ivp(
            fun,
            (0.0, T_FINAL),
            s0,
            method="RK45",
            rtol=RTOL,
            atol=ATOL,
            events=[diverged],
            dense_output=dense,
        )
    except TooManyEvaluations:
        out.update(nfev=max_nfev, status="cap")
        return out
    except (ValueError, FloatingPointError, OverflowError):
        out.update(nfev=count[0], status="fail")  # singular input gain or overflow
        return out
    out.update(nfev=sol.nfev, y_end=sol.y[:, -1], sol=sol, t_end=float(sol.t[-1]))
    if sol.status == 1:
        out["status"] = "div"
    elif sol.status < 0 or not np.all(np.isfinite(sol.y[:, -1])):
        out["status"] = "fail"
    return out


def settling_time(ts: np.ndarray, x1: np.ndarray) -> float:
    """Last time |x1| is outside its band (NaN if it ends outside)."""
    outside = np.abs(x1) > band(x1[0])
    if outside[-1]:
        return math.nan
    if not outside.any():
        return 0.0
    return float(ts[np.nonzero(outside)[0][-1] + 1])


def regulated(r: dict, x10: float) -> bool:
    return r["status"] == "ok" and abs(float(r["y_end"][0])) <= band(x10)


def theta3_error(controller: str, r: dict, theta, gains) -> float:
    y = r["y_end"]
    if controller == "ii_ext":
        return float(rm.ii_ext_estimates(y, None, gains)[2] - theta[2])
    return float(y[5] - theta[2])  # "ii": beta3 = 0


def scenario_b_rk45(controller: str, gains, max_nfev: int) -> tuple:
    theta, x0 = SCENARIO_B
    r = run_rk45(controller, theta, x0, gains, max_nfev, dense=True)
    if r["status"] != "ok":
        return math.nan, r["nfev"], r["status"]
    ts = np.linspace(0.0, T_FINAL, 200_001)
    return settling_time(ts, r["sol"].sol(ts)[0]), r["nfev"], "ok"


def scenario_b_rk4(controller: str, gains, dt: float = 1e-3) -> tuple:
    """Classic RK4 at a fixed step: (settling time, status)."""
    theta, x0 = SCENARIO_B
    y = initial_state(controller, x0, gains)
    n = int(round(T_FINAL / dt))
    x1 = np.empty(n + 1)
    x1[0] = y[0]

    def f(y: np.ndarray) -> np.ndarray:
        return rm.rhs(y, theta, controller, None, gains)

    try:
        for i in range(n):
            k1 = f(y)
            k2 = f(y + 0.5 * dt * k1)
            k3 = f(y + 0.5 * dt * k2)
            k4 = f(y + dt * k3)
            y = y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            if not (np.all(np.isfinite(y)) and np.max(np.abs(y)) <= DIVERGE_ABOVE):
                return math.nan, f"div@{(i + 1) * dt:.3f}"
            x1[i + 1] = y[0]
    except (ValueError, FloatingPointError, OverflowError):
        return math.nan, "fail"
    return settling_time(np.linspace(0.0, T_FINAL, n + 1), x1), "ok"


def samples(n: int, seed: int) -> list:
    rng = np.random.default_rng(seed)
    return [(rng.uniform(0.0, 0.3, 3), (rng.uniform(-1.0, 1.0), 0.0, 0.0)) for _ in range(n)]


def study(controller: str, gains, cases: list, max_nfev: int, rk4: bool) -> dict:
    t0 = time.perf_counter()
    nfev, err, reg, div, cap, fail = [], [], 0, 0, 0, 0
    for theta, x0 in cases:
        r = run_rk45(controller, theta, x0, gains, max_nfev)
        nfev.append(r["nfev"])
        div += r["status"] == "div"
        cap += r["status"] == "cap"
        fail += r["status"] == "fail"
        if regulated(r, x0[0]):
            reg += 1
            err.append(abs(theta3_error(controller, r, theta, gains)))
    b_settle, b_nfev, b_status = scenario_b_rk45(controller, gains, max_nfev)
    row = {
        "reg": reg / len(cases),
        "div": div,
        "cap": cap,
        "fail": fail,
        "nfev_med": float(np.median(nfev)),
        "nfev_max": int(np.max(nfev)),
        "err_med": float(np.median(err)) if err else math.nan,
        "err_max": float(np.max(err)) if err else math.nan,
        "b_settle": b_settle,
        "b_nfev": b_nfev,
        "b_status": b_status,
        "rk4": scenario_b_rk4(controller, gains) if rk4 else None,
    }
    row["seconds"] = time.perf_counter() - t0
    return row


def fmt(x: float, spec: str) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def print_row(name: str, row: dict) -> None:
    b = fmt(row["b_settle"], ".2f") if row["b_status"] == "ok" else row["b_status"]
    rk4 = (
        ""
        if row["rk4"] is None
        else (fmt(row["rk4"][0], ".2f") if row["rk4"][1] == "ok" else row["rk4"][1])
    )
    other = row["cap"] + row["fail"]
    print(
        f"| {name:<24} | {100 * row['reg']:5.1f}% | {row['div']:3d} | {other:3d} "
        f"| {row['nfev_med']:8.0f} | {row['nfev_max']:7d} | {fmt(row['err_med'], '.1e'):>7} "
        f"| {fmt(row['err_max'], '.1e'):>7} | {b:>6} | {row['b_nfev']:6d} | {rk4:>9} "
        f"| {row['seconds']:5.0f} |",
        flush=True,
    )


def main(argv: list | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=40, help="samples of the box (default 40)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gamma3", type=float, nargs="+", default=[0.01, 0.03, 0.1, 0.3])
    ap.add_argument("--kappa", type=float, nargs="+", default=[0.001, 0.01, 0.1])
    ap.add_argument("--c4", type=float, nargs="+", default=[2.0])
    ap.add_argument("--max-nfev", type=int, default=200_000, help="right-hand sides per run")
    ap.add_argument("--rk4", action="store_true", help="also scenario B under RK4, dt = 1e-3")
    ap.add_argument("--no-ii", action="store_true", help="leave out the ii row")
    args = ap.parse_args(argv)
    cases = samples(args.n, args.seed)
    print(
        f"{args.n} samples, seed {args.seed}; RK45 rtol {RTOL:g}, atol {ATOL:g}; "
        f"cap {args.max_nfev} right-hand sides"
    )
    print(
        "| controller (g3, kappa, c4) |  reg  | div | cap/fail | nfev med | nfev max | dth3 med "
        "| max | B settle | B nfev | B RK4 | s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    if not args.no_ii:
        print_row("ii (default)", study("ii", rm.IIGains(), cases, args.max_nfev, args.rk4))
    for g3, kap, c4 in itertools.product(args.gamma3, args.kappa, args.c4):
        gains = rm.IIExtGains(gamma3=g3, kappa=kap, c4=c4)
        print_row(
            f"ii_ext ({g3:g}, {kap:g}, {c4:g})",
            study("ii_ext", gains, cases, args.max_nfev, args.rk4),
        )


if __name__ == "__main__":
    main()
