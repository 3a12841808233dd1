"""What "ii_ext"'s anti-windup buys and costs under a voltage limit, on the compiled core.

Over rows of the default sweep box with theta_hat(0) = 0 (theta ~ U[0, 0.3]^3,
x1(0) ~ U[-1, 1], x2(0) = x3(0) = 0, ``ii_manip.sweep``'s sampler and seed 0), Dormand-Prince
at rtol 1e-6, atol 1e-9, t_final 20 s, for the ideal plant and |u| <= 12 V and 5 V, with
``anti_windup`` on and off: the share of rows that survive (status OK), the share regulated
(OK and |x1(20)| within 2 % of |x1(0)| or 1e-3 rad, whichever is larger), the median and 99th
percentile of right-hand-side evaluations per row, and the largest |x4| at 2001 samples of
the surviving rows (and, under a limit, how far beyond it, relative to u_max: the integration
error the anti-windup's x4 can carry past the limit).

Run: ``python benches/ii_ext_anti_windup.py [--n 200]``; prints a Markdown table.
"""

from __future__ import annotations

import argparse

import ii_manip as im
import numpy as np
from ii_manip.sweep.runner import DEFAULT_THETA, DEFAULT_X0
from ii_manip.sweep.sampling import sample_inputs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="rows of the box")
    args = ap.parse_args()
    theta, x0, th0 = sample_inputs(0, np.arange(args.n), DEFAULT_THETA, DEFAULT_X0, "zero")
    band = np.maximum(0.02 * np.abs(x0[:, 0]), 1e-3)
    print(
        "| limit | anti_windup | survive | regulated | RHS median | RHS p99 | max abs(x4) "
        "| beyond the limit / u_max |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for u_max in (None, 12.0, 5.0):
        for aw in (True, False):
            res = im.batch_sim(
                theta,
                x0,
                th0,
                controller="ii_ext",
                gains=im.IIExtGains(anti_windup=aw),
                t_final=20.0,
                rtol=1e-6,
                atol=1e-9,
                u_max=u_max,
                t_eval=np.linspace(0.0, 20.0, 2001),
            )
            ok = res.status == int(im.Status.OK)
            reg = ok & (np.abs(res.state_final[:, 0]) <= band)
            x4 = np.nanmax(np.abs(res.states[ok, :, 6])) if ok.any() else float("nan")
            limit = "none" if u_max is None else f"{u_max:g} V"
            beyond = "-" if u_max is None else f"{max(x4 - u_max, 0.0) / u_max:.2g}"
            print(
                f"| {limit} | {aw} | {ok.mean():.1%} | {reg.mean():.1%} | "
                f"{np.median(res.n_rhs):.0f} | {np.percentile(res.n_rhs, 99):.0f} | {x4:.6g} "
                f"| {beyond} |"
            )


if __name__ == "__main__":
    main()
