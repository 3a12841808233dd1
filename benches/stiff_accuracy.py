"""Global error and cost of the costliest stiff "ii_ext" rows, per solver.

``stiff_rodas5p.py`` counts what the stiff rows cost (γ3 = 0.7, κ = 0.5, c4 = 2, θ̂(0) = 0,
rtol 1e-6, atol 1e-9, t_final 20); this script asks whether the answers are accurate to the
tolerance asked, and at what cost. It samples N rows as ``stiff_rodas5p.py`` does
(``ii_manip.sweep``'s sampler, seed 0), runs them under "rodas5p" in one ``batch_sim`` call on
one thread, and keeps the ``--rows`` costliest (RHS-equivalents n_rhs + 8·n_jac). On those:

* Reference: "rodas5p" of the compiled core at rtol 1e-11, atol 1e-14, on a grid of ``--grid``
  points over [0, 20] joined to ``--fine`` points over the transient [0.1, 1] s. Checked on the
  first ``--confirm`` rows by "rodas5p" at rtol 1e-12, atol 1e-15 and on the first ``--dopri``
  rows by "dopri5" at rtol 1e-12 (an explicit scheme, its steps held at its stability limit:
  some 5·10⁷ steps a row). SciPy on the test suite's reference right-hand side (plain Python,
  some 30 µs a call) cannot reach such tolerances here: LSODA at rtol 1e-11 on one row ran for
  over 19 minutes without ending. The SciPy runs below, on that independent right-hand side,
  agree with the reference to their own error, which checks the core's law as well.
* Scaled global error |y − y_ref| / (atol + rtol·|y_ref|) at the requested rtol 1e-6,
  atol 1e-9, max over the 7 states and (a) the grid, through each solver's dense output
  (``batch_sim``'s ``t_eval``: Rodas5P's and Dormand–Prince's continuous extensions; SciPy's
  ``dense_output``), and
  (b) the checkpoints ``CHECKPOINTS``, where ``ii_manip``'s solution is its own (one run ending
  at each checkpoint: no interpolation) and SciPy's is its dense output; (c) at t = 20 alone.
  1 is the tolerance; a local-error control typically lands its global error at 1..10.
* Solvers at rtol 1e-6, atol 1e-9: "rodas5p" and "auto" of ``ii_manip``; SciPy's LSODA on all
  rows and BDF and Radau on the first ``--scipy-rows`` (``solve_ivp``, finite-difference
  Jacobians, ``tests/reference_models.py``'s ``rhs_ii_ext``; Radau takes over 6 minutes a
  row here). Cost: accepted steps and RHS-equivalents, for ``ii_manip`` n_rhs + 8·n_jac, for
  SciPy its evaluations outside Jacobians plus 8 per Jacobian (``peer_scipy_stiff.py``'s
  count: LSODA's ``nfev`` includes 7 per Jacobian, BDF's and Radau's leave them out).
* LSODA at the tighter rtols of ``--lsoda-rtols`` (atol = rtol·1e-3) on the first
  ``--lsoda-rows`` rows, its error still scaled at rtol 1e-6, atol 1e-9: the rtol at which it
  is as accurate as "rodas5p" at 1e-6, and its cost there.
* Where the steps go: "rodas5p"'s accepted steps between checkpoints (from the runs ending
  there), and along the reference, per window and max over the rows: θ̂3, ϑ3 = θ̂3 + β3 and
  x4, the smallest estimated input gain 1 + ϑ3·x3², the states fastest relative to their size,
  θ̂3', the law's damping rate of e4 = x4 − α, c4 + κ·Σψj², and the stiffest eigenvalue of
  the closed loop's (central-difference) Jacobian on the costliest row.

Run: ``python benches/stiff_accuracy.py [--n 1000] [--rows 10] [--scipy-rows 0]
[--lsoda-rows 1] [--lsoda-rtols 1e-7,1e-8] [--confirm 3] [--dopri 1]``; prints Markdown tables.
"""

from __future__ import annotations

import argparse
import time

import ii_manip as im
import numpy as np
from ii_manip.formatting import markdown_table
from ii_manip.sweep.runner import DEFAULT_THETA, DEFAULT_X0
from ii_manip.sweep.sampling import sample_inputs
from peer_scipy_stiff import STATE_DIM, rhs_equivalents
from scipy.integrate import solve_ivp
from stiff_rodas5p import JAC_RHS, STIFF, T_FINAL, reference_models

RTOL, ATOL = 1e-6, 1e-9
REF_TOL = (1e-11, 1e-14)
CHECK_TOL = (1e-12, 1e-15)
STATE_NAMES = ("x1", "x2", "x3", "theta1_hat", "theta2_hat", "theta3_hat", "x4")
#: Times where every solver's own solution is compared (ii_manip's runs end there); they also
#: bound the windows of the step table.
CHECKPOINTS = (0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 2.0, 5.0, 10.0, 20.0)


def core(method, theta, x0, th0, grid=None, tol=(RTOL, ATOL), t_final=T_FINAL):
    """One ``batch_sim`` call on one thread; returns (wall, result)."""
    t = time.perf_counter()
    r = im.batch_sim(
        theta,
        x0,
        th0,
        controller="ii_ext",
        gains=STIFF,
        method=method,
        rtol=tol[0],
        atol=tol[1],
        t_final=t_final,
        t_eval=grid,
        max_steps=10**8,
        num_threads=1,
    )
    return time.perf_counter() - t, r


def scaled(y, ref):
    """|y - ref| / (ATOL + RTOL |ref|), elementwise (NaN where y is)."""
    return np.abs(y - ref) / (ATOL + RTOL * np.abs(ref))


def worst(err, times):
    """(max, state name, time) of a (T, 7) scaled error on ``times``."""
    if np.all(np.isnan(err)):
        return np.nan, "—", np.nan
    j, s = np.unravel_index(np.nanargmax(err), err.shape)
    return float(err[j, s]), STATE_NAMES[s], float(times[j])


def scipy_row(method, rm, theta, y0, grid, rtol, atol):
    """solve_ivp on the reference right-hand side: (states on grid, final, steps, RHS-eq, wall)."""

    def f(t, y):
        return rm.rhs_ii_ext(t, y, theta, None, STIFF)

    t = time.perf_counter()
    sol = solve_ivp(f, (0.0, T_FINAL), y0, method=method, rtol=rtol, atol=atol, dense_output=True)
    wall = time.perf_counter() - t
    if sol.status != 0:
        nan = np.full((grid.size, STATE_DIM), np.nan)
        return nan, nan[0], np.nan, np.nan, wall
    eq = rhs_equivalents(method, sol, JAC_RHS)
    return sol.sol(grid).T, sol.y[:, -1], len(sol.t) - 1, eq, wall


def fd_jacobian(rm, theta, y):
    """Central-difference Jacobian of the reference right-hand side at ``y``."""
    jac = np.empty((STATE_DIM, STATE_DIM))
    for j in range(STATE_DIM):
        h = 1e-7 * max(1.0, abs(y[j]))
        yp, ym = y.copy(), y.copy()
        yp[j] += h
        ym[j] -= h
        jac[:, j] = (
            rm.rhs_ii_ext(0.0, yp, theta, None, STIFF) - rm.rhs_ii_ext(0.0, ym, theta, None, STIFF)
        ) / (2.0 * h)
    return jac


def table(head, rows):
    print(markdown_table(head, rows))


class Outcome:
    """One solver on the k rows: scaled errors (on the grid, at the checkpoints, at t = 20,
    each (k,), with the worst's state and time), steps, RHS-equivalents and wall time."""

    def __init__(self, k):
        self.grid, self.ckpt, self.final = (np.full(k, np.nan) for _ in range(3))
        self.grid_at = [("—", np.nan)] * k
        self.ckpt_at = [("—", np.nan)] * k
        self.steps, self.eq = np.full(k, np.nan), np.full(k, np.nan)
        self.wall = 0.0

    def set_grid(self, i, states, ref, grid, ck):
        """Row ``i``'s errors from its states on ``grid`` (checkpoints at indices ``ck``)."""
        e = scaled(states, ref)
        self.grid[i], name, t = worst(e, grid)
        self.grid_at[i] = (name, t)
        self.set_ckpt(i, e[ck])

    def set_ckpt(self, i, e):
        self.ckpt[i], name, t = worst(e, np.array(CHECKPOINTS))
        self.ckpt_at[i] = (name, t)

    def ran(self):
        return ~np.isnan(self.grid)


def make_grid(n_coarse, n_fine):
    """[0, 20] in n_coarse points joined to [0.1, 1] in n_fine, rounded so that the checkpoints
    are grid points; returns (grid, indices of the checkpoints)."""
    g = np.round(
        np.concatenate(
            [np.linspace(0.0, T_FINAL, n_coarse), np.linspace(0.1, 1.0, n_fine), CHECKPOINTS]
        ),
        12,
    )
    grid = np.unique(g)
    return grid, np.searchsorted(grid, np.round(CHECKPOINTS, 12))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="rows sampled to pick from")
    ap.add_argument("--rows", type=int, default=10, help="the costliest rows studied")
    ap.add_argument("--scipy-rows", type=int, default=0, help="rows run by SciPy BDF, Radau")
    ap.add_argument("--lsoda-rows", type=int, default=1, help="rows for the tighter LSODA")
    ap.add_argument("--confirm", type=int, default=3, help="rows checked at rtol 1e-12")
    ap.add_argument("--dopri", type=int, default=1, help="rows checked by dopri5 at 1e-12")
    ap.add_argument("--lsoda-rtols", default="1e-7,1e-8")
    ap.add_argument("--grid", type=int, default=2001)
    ap.add_argument("--fine", type=int, default=9001)
    args = ap.parse_args()
    start = time.perf_counter()
    rm = reference_models()

    theta, x0, th0 = sample_inputs(0, np.arange(args.n), DEFAULT_THETA, DEFAULT_X0, "zero")
    wall, r = core("rodas5p", theta, x0, th0)
    eq = r.n_rhs + JAC_RHS * r.n_jac
    pick = np.argsort(eq, kind="stable")[::-1][: args.rows]
    theta, x0, th0 = theta[pick], x0[pick], th0[pick]
    k = pick.size
    print(
        f"{args.n} rows, ii_ext at gamma3 = 0.7, kappa = 0.5, c4 = 2, theta_hat(0) = 0; "
        f"rodas5p at rtol 1e-6 in {wall:.1f} s on one thread; median RHS-eq. "
        f"{np.median(eq):,.0f}, p99 {np.percentile(eq, 99):,.0f}. The {k} costliest rows:\n"
    )
    table(
        ["row", "theta", "x1(0)", "steps", "rejected", "RHS-eq."],
        [
            [
                str(i),
                "(" + ", ".join(f"{v:.3f}" for v in theta[j]) + ")",
                f"{x0[j, 0]:.3f}",
                f"{r.n_steps[i]:,}",
                f"{r.n_rejected[i]:,}",
                f"{eq[i]:,}",
            ]
            for j, i in enumerate(pick)
        ],
    )

    grid, ck = make_grid(args.grid, args.fine)
    w_ref, ref = core("rodas5p", theta, x0, th0, grid, REF_TOL)
    y_ref = ref.states  # (k, T, 7)
    print(
        f"\nReference: rodas5p at rtol {REF_TOL[0]:g}, atol {REF_TOL[1]:g} on a {grid.size}-point "
        f"grid ({w_ref:.1f} s; {int(ref.n_steps.min()):,} to {int(ref.n_steps.max()):,} steps a "
        f"row; all OK: {bool(np.all(ref.status == 0))}). Checks of it (scaled at rtol 1e-6, "
        "atol 1e-9, max over the grid and the states):\n"
    )
    checks = []
    m = min(args.confirm, k)
    if m:
        w, chk = core("rodas5p", theta[:m], x0[:m], th0[:m], grid, CHECK_TOL)
        for j in range(m):
            e, name, t = worst(scaled(chk.states[j], y_ref[j]), grid)
            checks.append(
                [
                    str(pick[j]),
                    f"rodas5p, rtol {CHECK_TOL[0]:g}",
                    f"{int(chk.n_steps[j]):,}",
                    f"{e:.2e} ({name}, t = {t:.4g})",
                    f"{np.max(np.abs(chk.states[j] - y_ref[j])):.2e}",
                    f"{w / m:.0f}",
                ]
            )
    for j in range(min(args.dopri, k)):
        w, dp = core("dopri5", theta[j : j + 1], x0[j : j + 1], th0[j : j + 1], grid, CHECK_TOL)
        e, name, t = worst(scaled(dp.states[0], y_ref[j]), grid)
        checks.append(
            [
                str(pick[j]),
                f"dopri5, rtol {CHECK_TOL[0]:g}",
                f"{int(dp.n_steps[0]):,}",
                f"{e:.2e} ({name}, t = {t:.4g})",
                f"{np.max(np.abs(dp.states[0] - y_ref[j])):.2e}",
                f"{w:.0f}",
            ]
        )
    if checks:
        table(["row", "check", "steps", "scaled difference", "abs. difference", "wall (s)"], checks)

    results = {}
    landed = {}
    for method in ("rodas5p", "auto"):
        o = results[f"ii_manip {method}"] = Outcome(k)
        w, res = core(method, theta, x0, th0, grid)
        o.wall = w
        o.steps, o.eq = res.n_steps.astype(float), (res.n_rhs + JAC_RHS * res.n_jac).astype(float)
        for i in range(k):
            o.set_grid(i, res.states[i], y_ref[i], grid, ck)
        # the solver's own points: one run ending at each checkpoint (no interpolation)
        ends = [core(method, theta, x0, th0, t_final=t)[1] for t in CHECKPOINTS]
        landed[method] = ends
        own = np.stack([e.state_final for e in ends], axis=1)  # (k, checkpoints, 7)
        for i in range(k):
            o.set_ckpt(i, scaled(own[i], y_ref[i, ck]))
        o.final = np.nanmax(scaled(res.state_final, ref.state_final), axis=1)
        if method == "rodas5p" and not np.array_equal(res.n_steps, r.n_steps[pick]):
            print("\n(note: t_eval changed rodas5p's step counts)")
    y0 = np.array(
        [[*x0[i], *th0[i], rm.ii_ext_initial_input(x0[i], th0[i], None, STIFF)] for i in range(k)]
    )

    def scipy_rows(method, n_rows, rtol, atol):
        o = Outcome(k)
        for i in range(n_rows):
            ys, yf, o.steps[i], o.eq[i], w = scipy_row(
                method, rm, theta[i], y0[i], grid, rtol, atol
            )
            o.set_grid(i, ys, y_ref[i], grid, ck)
            o.final[i] = np.max(scaled(yf, ref.state_final[i]))
            o.wall += w
        return o

    for method, n_rows in (("LSODA", k), ("BDF", args.scipy_rows), ("Radau", args.scipy_rows)):
        results[f"SciPy {method}"] = scipy_rows(method, min(n_rows, k), RTOL, ATOL)

    print(
        f"\nScaled global error at rtol {RTOL:g}, atol {ATOL:g} against the reference, max over "
        "the 7 states and the grid (each solver's own interpolant between steps) "
        "/ the checkpoints "
        f"{', '.join(f'{t:g}' for t in CHECKPOINTS)} s (ii_manip's runs end there, SciPy's "
        "dense output), per row:\n"
    )

    def per_row(what, first, cell):
        """A table of one cell per row and solver ("—" where the solver did not run it)."""
        rows = [
            [str(i)] + ["—" if np.isnan(first(o)[j]) else cell(o, j) for o in results.values()]
            for j, i in enumerate(pick)
        ]
        table(["row"] + [f"{n} {what}" for n in results], rows)

    per_row("error", lambda o: o.grid, lambda o, j: f"{o.grid[j]:.3g} / {o.ckpt[j]:.3g}")
    print()
    per_row(
        "steps / RHS-eq.",
        lambda o: o.steps,
        lambda o, j: f"{o.steps[j]:,.0f} / {o.eq[j]:,.0f}",
    )

    print("\nSummary over the rows each solver ran (worst error: its state and time):\n")
    rows = []
    for n, o in results.items():
        ran = o.ran()
        if not ran.any():
            continue
        jg = int(np.nanargmax(o.grid))
        jc = int(np.nanargmax(o.ckpt))
        rows.append(
            [
                n,
                str(int(ran.sum())),
                f"{o.grid[jg]:.3g} ({o.grid_at[jg][0]}, t = {o.grid_at[jg][1]:.4g})",
                f"{np.nanmedian(o.grid):.3g}",
                f"{o.ckpt[jc]:.3g} ({o.ckpt_at[jc][0]}, t = {o.ckpt_at[jc][1]:g})",
                f"{np.nanmedian(o.ckpt):.3g}",
                f"{np.nanmax(o.final):.3g}",
                f"{np.nanmedian(o.eq):,.0f}",
                f"{np.nanmax(o.eq):,.0f}",
                f"{o.wall:.1f}",
            ]
        )
    table(
        [
            "solver",
            "rows",
            "max error, grid",
            "median, grid",
            "max error, checkpoints",
            "median, checkpoints",
            "max error, t = 20",
            "median RHS-eq.",
            "max RHS-eq.",
            "wall (s)",
        ],
        rows,
    )

    rtols = [float(v) for v in args.lsoda_rtols.split(",") if v]
    n_rows = min(args.lsoda_rows, k)
    if rtols and n_rows:
        print(
            f"\nSciPy LSODA at tighter tolerances (atol = rtol * 1e-3) on the first {n_rows} "
            "row(s), the error still scaled at rtol 1e-6, atol 1e-9; rodas5p at rtol 1e-6 "
            "beside:\n"
        )
        sel = slice(0, n_rows)
        entries = [("ii_manip rodas5p, rtol 1e-6", results["ii_manip rodas5p"])]
        entries.append((f"SciPy LSODA, rtol {RTOL:g}", results["SciPy LSODA"]))
        for rt in rtols:
            entries.append(
                (f"SciPy LSODA, rtol {rt:g}", scipy_rows("LSODA", n_rows, rt, rt * 1e-3))
            )
        table(
            [
                "solver",
                "max error, grid",
                "max error, checkpoints",
                "max error, t = 20",
                "median RHS-eq.",
                "max RHS-eq.",
                "wall (s)",
            ],
            [
                [
                    n,
                    f"{np.nanmax(o.grid[sel]):.3g}",
                    f"{np.nanmax(o.ckpt[sel]):.3g}",
                    f"{np.nanmax(o.final[sel]):.3g}",
                    f"{np.nanmedian(o.eq[sel]):,.0f}",
                    f"{np.nanmax(o.eq[sel]):,.0f}",
                    "—" if n.startswith("ii_manip") or f"{RTOL:g}" in n else f"{o.wall:.1f}",
                ]
                for n, o in entries
            ],
        )

    where_steps(theta, pick, grid, y_ref, landed["rodas5p"], rm)
    print(f"\nTotal wall time {time.perf_counter() - start:.0f} s")


def where_steps(theta, pick, grid, y_ref, ends, rm) -> None:
    """The step table (module docstring); ``ends`` are rodas5p's runs ending at the
    checkpoints."""
    counts = np.array([e.n_steps.astype(float) for e in ends])  # (checkpoints, k)
    per = np.diff(np.vstack([np.zeros(len(pick)), counts]), axis=0)
    print(
        "\nWhere rodas5p's accepted steps (rtol 1e-6) go: steps to t = T, differenced, "
        "summed over the rows (share of all), and along the reference, max over the rows:\n"
    )
    k0 = 0  # the costliest row, for the eigenvalues
    m0 = rm.consts(None).M0
    x3, x4 = y_ref[..., 2], y_ref[..., 6]
    vt3 = y_ref[..., 5] + STIFF.gamma3 * m0 * x3**3 * x4 / 3.0
    gain = 1.0 + vt3 * x3**2
    rate = np.array(
        [[rm.rhs_ii_ext(0.0, y, theta[i], None, STIFF) for y in y_ref[i]] for i in range(len(pick))]
    )
    # the decay rate of e4 = x4 - alpha from the law's own damping, c4 + kappa*sum(psi^2)
    damp = np.array(
        [
            [
                STIFF.c4 + STIFF.kappa * sum(p * p for p in rm.ii_ext_terms(y, None, STIFF).psi)
                for y in y_ref[i]
            ]
            for i in range(len(pick))
        ]
    )
    rows = []
    for w, (a, b) in enumerate(zip((0.0, *CHECKPOINTS[:-1]), CHECKPOINTS)):
        inside = (grid >= a) & (grid <= b)
        mid = np.flatnonzero(inside)
        probe = mid[:: max(1, mid.size // 20)]
        eigs = [
            (np.min(np.linalg.eigvals(fd_jacobian(rm, theta[k0], y_ref[k0, j].copy())).real), j)
            for j in probe
        ]
        low, jlow = min(eigs)
        top = np.max(np.abs(rate[:, inside, :]), axis=(0, 1))
        size = np.max(np.abs(y_ref[:, inside, :]), axis=(0, 1))
        fast = np.argsort(top / (1e-3 + size))[::-1]
        rows.append(
            [
                f"{a:g}–{b:g}",
                f"{per[w].sum():,.0f} ({per[w].sum() / counts[-1].sum():.0%})",
                f"{np.max(np.abs(y_ref[:, inside, 5])):.3g}",
                f"{np.max(np.abs(vt3[:, inside])):.3g}",
                f"{np.max(np.abs(x4[:, inside])):.3g}",
                f"{np.min(gain[:, inside]):.4g}",
                ", ".join(STATE_NAMES[s] for s in fast[:2]),
                f"{np.max(np.abs(rate[:, inside, 5])):.3g}",
                f"{np.max(damp[:, inside]):.3g}",
                f"{low:.3g} (t = {grid[jlow]:.3f})",
            ]
        )
    table(
        [
            "window (s)",
            "steps (share)",
            "max abs theta3_hat",
            "max abs vt3",
            "max abs x4",
            "min 1 + vt3 x3^2",
            "fastest states (relative)",
            "max abs theta3_hat' (1/s)",
            "max c4 + kappa sum psi^2 (1/s)",
            f"stiffest eigenvalue, row {pick[k0]}",
        ],
        rows,
    )


if __name__ == "__main__":
    main()
