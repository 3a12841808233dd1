"""
A region-of-attraction map
==========================

:func:`ii_manip.roa` integrates a grid of initial states ``x(0) = (x1, x2, x3)`` and records each
cell's status and settling time. Here θ = (0.1, 0.2, 0.3) and θ̂(0) = 0: the controllers do not
know θ3. The corrected I&I law ``"ii"`` regulates a small region around the origin, backstepping
the whole grid, and ``"ii_ext"`` (I&I that adapts θ3) a wide band of small starting velocities.
The last panel maps backstepping again on a drive limited to 2 V.
"""

import ii_manip
import matplotlib.pyplot as plt

theta = (0.1, 0.2, 0.3)
grid = dict(x1_range=(-1.5, 1.5), x2_range=(-3.0, 3.0), resolution=25)
maps = [
    ii_manip.roa("ii", theta, "zero", **grid),
    ii_manip.roa("bs", theta, "zero", **grid),
    ii_manip.roa("ii_ext", theta, "zero", **grid),
    ii_manip.roa("bs", theta, "zero", u_max=2.0, **grid),
]
for m in maps:
    limit = "" if m.u_max is None else f", |u| <= {m.u_max:g} V"
    print(
        f"{m.controller:7s}{limit:13s} regulated (OK) {m.success_fraction:6.1%} of the cells, "
        f"settled {m.settled_fraction:6.1%}"
    )

# %%
# Each map shows the settling time of the cells that settle and the status of the others.

fig, axes = plt.subplots(2, 2, figsize=(10, 8), layout="constrained")
for ax, m in zip(axes.flat, maps):
    m.plot(ax, vmax=20.0)
