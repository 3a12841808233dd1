"""
Speed against a scipy loop
==========================

What a user without a compiled simulator writes: one ``scipy.integrate.solve_ivp`` call per
trajectory, the closed-loop right-hand side in plain Python. Both sides integrate the same
``"ii"`` loop over 20 s with Dormand–Prince 5(4) (scipy's ``RK45``) at rtol 1e-6, atol 1e-9, on
the same rows; :func:`ii_manip.batch_sim` runs them on every core of the machine that builds
this page. The ratio in the figure is measured in this run (a small scipy batch, so it is a
rough figure; ``benches/run.py`` in the repository is the careful comparison).
"""

import math
import time

import ii_manip
import matplotlib.pyplot as plt
import numpy as np
from scipy.integrate import solve_ivp

plant, gains = ii_manip.PlantParams(), ii_manip.IIGains()
D0, B0, N0, M0, Km0, H0 = plant.D0, plant.B0, plant.N0, plant.M0, plant.Km0, plant.H0
delta, k1, k2 = gains.delta, gains.k1, gains.k2


def make_rhs(theta):
    """The "ii" closed loop (plant, I&I estimator and control) for one θ, in scalar math."""
    th1, th2, th3 = (float(v) for v in theta)

    def rhs(_t, y):
        x1, x2, x3, a1, a2, a3 = y
        s1, s0 = math.sin(0.1 * x1), math.sin(x1)
        e1 = a1 + k1 * x1**3  # θ̂1 + β1
        e2 = a2 + k2 * x2**3  # θ̂2 + β2
        f1 = x2 + x1 * x1 * e1 + 0.2 * s1
        f2 = D0 * x3 + x2 * x2 * e2 - B0 * x2 - N0 * s0
        zeta = x3 + x2 * x2 * e2 / D0
        num = -delta * zeta + Km0 * x2 + H0 * x3 - (2.0 / D0) * x2 * e2 * f2
        u = num / (M0 * (1.0 + a3 * x3 * x3))
        return [
            x2 + th1 * x1 * x1 + 0.2 * s1,
            D0 * x3 + th2 * x2 * x2 - B0 * x2 - N0 * s0,
            M0 * (1.0 + th3 * x3 * x3) * u - Km0 * x2 - H0 * x3,
            -3.0 * k1 * x1 * x1 * f1,
            -3.0 * k2 * x2 * x2 * f2,
            0.0,
        ]

    return rhs


# Scenario A's box: θ3 known to the controller, so every row regulates.
n_fast, n_scipy = 10_000, 20
rng = np.random.default_rng(1)
theta = rng.uniform(0.0, 0.3, size=(n_fast, 3))
x0 = np.zeros((n_fast, 3))
x0[:, 0] = rng.uniform(-1.0, 1.0, size=n_fast)
theta_hat0 = np.zeros((n_fast, 3))
theta_hat0[:, 2] = theta[:, 2]
options = dict(controller="ii", t_final=20.0, method="dopri5", rtol=1e-6, atol=1e-9)


def run_ii_manip():
    return ii_manip.batch_sim(theta, x0, theta_hat0, **options)


def run_scipy():
    finals = []
    for i in range(n_scipy):
        y0 = np.r_[x0[i], theta_hat0[i]]
        sol = solve_ivp(make_rhs(theta[i]), (0.0, 20.0), y0, method="RK45", rtol=1e-6, atol=1e-9)
        assert sol.success
        finals.append(sol.y[:, -1])
    return np.array(finals)


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return out, min(times)


res, t_fast = best_of(run_ii_manip, 3)
finals, t_scipy = best_of(run_scipy, 1)
assert np.all(res.ok)

# %%
# Both sides compute the same trajectories: their final states agree to the tolerance.

diff = np.max(np.abs(res.state_final[:n_scipy, :6] - finals))
print(f"largest difference of the final states over {n_scipy} rows: {diff:.2e}")
assert diff < 1e-3

rate_fast, rate_scipy = n_fast / t_fast, n_scipy / t_scipy
ratio = rate_fast / rate_scipy
print(f"ii_manip.batch_sim: {rate_fast:12,.0f} trajectories/s ({n_fast:,} rows, best of 3)")
print(f"scipy solve_ivp:    {rate_scipy:12,.1f} trajectories/s ({n_scipy} rows)")
print(f"ratio: {ratio:,.0f}x")

# %%
# Trajectories per second, on a logarithmic axis.

fig, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")
ax.barh(["scipy solve_ivp loop", "ii_manip.batch_sim"], [rate_scipy, rate_fast], color=["C7", "C0"])
ax.set_xscale("log")
ax.set_xlabel("trajectories per second")
ax.set_title(
    f"ii_manip is {ratio:,.0f}× the scipy loop on this machine, in this run\n"
    '("ii", Dormand–Prince 5(4), rtol 1e-6, 20 s per trajectory)'
)
for y, rate in enumerate([rate_scipy, rate_fast]):
    ax.text(rate, y, f" {rate:,.0f}/s", va="center")
ax.set_xlim(right=rate_fast * 30)
