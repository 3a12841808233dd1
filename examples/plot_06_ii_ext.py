"""
"ii_ext" learns θ3 where "ii" escapes
=====================================

The paper's I&I laws never adapt θ3 (θ̂3' = 0). Started from θ̂(0) = 0 while the true θ3 is 0.3
(the paper's scenario B), ``"ii"`` divides by the wrong input gain, and the torque escapes in
finite time. ``"ii_ext"`` makes the motor voltage a state (x4 = u) so that θ3's regressor no
longer contains the input, and adapts θ3 with an I&I estimator. Its estimate of θ3 is
ϑ3 = θ̂3 + β3 with β3 = γ3 M0 x3³ x4 / 3.
"""

import ii_manip
import matplotlib.pyplot as plt
import numpy as np

theta = [0.1, 0.2, 0.3]
x0 = [0.5, 0.0, 0.0]
theta_hat0 = [0.0, 0.0, 0.0]

ii = ii_manip.simulate(theta, x0, theta_hat0, controller="ii")
ext = ii_manip.simulate(theta, x0, theta_hat0, controller="ii_ext")
print(f"ii:     {ii.status.name} at t = {ii.t_reached:.3f} s, |x3| = {abs(ii.state_final[2]):.3g}")
print(f"ii_ext: {ext.status.name}, settling time {ext.settling_time:.2f} s")
assert ii.status == ii_manip.Status.DIVERGED
assert ext.status == ii_manip.Status.OK

# %%
# ϑ3 from the states of ``"ii_ext"`` (its seventh state is x4 = u) and its default gains.

gains = ii_manip.IIExtGains()
M0 = ii_manip.PlantParams().M0
x3, x4 = ext.states[:, 2], ext.states[:, 6]
vartheta3 = ext.states[:, 5] + gains.gamma3 * M0 * x3**3 * x4 / 3.0
print(f"vartheta3(20 s) = {vartheta3[-1]:.4f} (true theta3 = {theta[2]})")

fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True, layout="constrained")
ok = np.isfinite(ii.x[:, 0])
axes[0].plot(ext.t, ext.x[:, 0], label='"ii_ext"')
axes[0].plot(ii.t[ok], ii.x[ok, 0], label='"ii"')
axes[0].set_ylabel("$x_1$ [rad]")
axes[1].semilogy(ext.t, np.abs(ext.x[:, 2]) + 1e-12, label='"ii_ext"')
axes[1].semilogy(ii.t[ok], np.abs(ii.x[ok, 2]) + 1e-12, label='"ii"')
axes[1].axvline(ii.t_reached, color="C1", ls=":", label=f'"ii" DIVERGED, t = {ii.t_reached:.2f} s')
axes[1].set_ylabel("$|x_3|$ [N m]")
axes[2].plot(ext.t, vartheta3, label=r'$\vartheta_3$ of "ii_ext"')
axes[2].plot(ii.t[ok], ii.theta_hat[ok, 2], label=r'$\hat\theta_3$ of "ii" (never adapted)')
axes[2].axhline(theta[2], color="k", ls="--", lw=1, label=r"true $\theta_3$")
axes[2].set_ylabel(r"estimate of $\theta_3$")
axes[2].set_xlabel("t [s]")
for ax in axes:
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
fig.suptitle("Scenario B: θ̂(0) = 0, true θ = (0.1, 0.2, 0.3)")
