"""The README's region map of the stiff "ii_ext" under several integration methods.

"ii_ext" at γ3 = 0.7, κ = 0.5, c4 = 2 (δ = k1 = k2 = 1), θ = (0.1, 0.2, 0.3), θ̂(0) = 0,
x3(0) = 0, on an N × N grid of (x1(0), x2(0)) over the map's default ranges, once per method
(default: "dopri5" and "auto"), drawn side by side by :func:`ii_manip.sweep.plot_roa`. Prints,
per method, the wall time and each status's count of cells, so that the README's numbers can
be checked against the figure.

Run: ``python scripts/roa_methods.py N OUT.png [--methods M ...]`` (``scripts/make_figures.sh``
runs it with N = 61 for ``docs/roa_ii_ext_stiff.png``).
"""

from __future__ import annotations

import argparse
import time

import ii_manip as im
import numpy as np
from ii_manip.sweep import plot_roa

THETA = (0.1, 0.2, 0.3)
STIFF = im.IIExtGains(gamma3=0.7, kappa=0.5, c4=2.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", type=int, help="cells per axis")
    ap.add_argument("out", help="the figure (PNG)")
    ap.add_argument("--methods", nargs="+", default=["dopri5", "auto"], choices=im.METHODS)
    args = ap.parse_args()
    results = []
    for method in args.methods:
        start = time.perf_counter()
        r = im.roa("ii_ext", THETA, "zero", resolution=args.n, gains=STIFF, method=method)
        wall = time.perf_counter() - start
        codes, counts = np.unique(r.status, return_counts=True)
        tally = ", ".join(f"{im.Status(int(c)).name} {k}" for c, k in zip(codes, counts))
        print(f"{method}: {wall:.0f} s wall; {r.status.size} cells: {tally}")
        results.append(r)
    plot_roa(results).savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
