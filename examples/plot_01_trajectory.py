"""
One trajectory and its states
=============================

:func:`ii_manip.simulate` integrates one closed loop and returns a :class:`ii_manip.Trajectory`
with the states and the control on a 0.01 s grid. Here is the paper's reference scenario A:
true parameters θ = (0.1, 0.2, 0.3), the arm released at x1(0) = 0.5 rad, and the controllers
told θ3 (θ̂(0) = (0, 0, 0.3)), under the corrected I&I law ``"ii"`` and adaptive backstepping
``"bs"``.
"""

import ii_manip
import matplotlib.pyplot as plt

theta = [0.1, 0.2, 0.3]
x0 = [0.5, 0.0, 0.0]
theta_hat0 = [0.0, 0.0, 0.3]

runs = {c: ii_manip.simulate(theta, x0, theta_hat0, controller=c) for c in ("ii", "bs")}
for name, tr in runs.items():
    assert tr.status == ii_manip.Status.OK
    print(
        f"{name}: {tr.status.name}, settling time {tr.settling_time:.2f} s, "
        f"overshoot {100 * tr.overshoot:.1f} %, peak |u| {tr.u_peak:.2f} V, "
        f"{tr.n_steps} steps"
    )

# %%
# The states ``x = (q, q', tau)`` are the first three columns of ``states`` (also ``tr.x``),
# the estimates θ̂ the next three (``tr.theta_hat``); ``u`` is the voltage the plant receives.
# I&I rings like its target pendulum; backstepping creeps in without overshoot.

labels = ["$x_1$ = q [rad]", "$x_2$ = q' [rad/s]", "$x_3$ = torque [N m]", "u [V]"]
fig, axes = plt.subplots(4, 1, figsize=(7, 8), sharex=True, layout="constrained")
for name, tr in runs.items():
    for k, ax in enumerate(axes[:3]):
        ax.plot(tr.t, tr.x[:, k], label=name)
    axes[3].plot(tr.t, tr.u, label=name)
for ax, label in zip(axes, labels):
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)
axes[0].legend()
axes[-1].set_xlabel("t [s]")
fig.suptitle("Scenario A: θ = (0.1, 0.2, 0.3), x(0) = (0.5, 0, 0), θ3 known")
