"""
Stress conditions on one controller
===================================

The paper's plant is ideal. :func:`ii_manip.sweep` (like :func:`ii_manip.batch_sim` and
:func:`ii_manip.roa`) also takes the three conditions a real drive meets: a voltage limit
(``u_max``: the plant receives ``clip(u, -u_max, u_max)``), model mismatch (``plant_factor``:
the true plant's parameters are the nominal ones times these factors, while the controller keeps
the nominal model) and a load torque (``disturbance``: ``d0 + d1 sin(omega t)`` on the joint).
See :doc:`/conditions` for what each models.

Here the corrected I&I law ``"ii"``, told θ3 (θ̂(0) = (0, 0, θ3)), meets each condition alone
and all three at once, on the same 2000 samples of θ and x1(0).
"""

import ii_manip
import matplotlib.pyplot as plt
import numpy as np

mismatch = ii_manip.Uniform((0.9,) * 6, (1.1,) * 6)  # every parameter within ±10 %
load = (1.0, 0.5, 2.0)  # 1 + 0.5 sin(2 t) N m
conditions = {
    "ideal plant": {},
    "|u| ≤ 5 V": {"u_max": 5.0},
    "±10 % mismatch": {"plant_factor": mismatch},
    "load 1 + 0.5 sin 2t": {"disturbance": load},
    "all three (5 V)": {"u_max": 5.0, "plant_factor": mismatch, "disturbance": load},
}
n = 2000
rows = {}
for label, extra in conditions.items():
    res = ii_manip.sweep(
        n, controllers=("ii",), theta_hat0="theta3_known", seed=3, progress=False, **extra
    )
    rows[label] = res.summary().loc["ii"]
    r = rows[label]
    print(
        f"{label:22s} OK {r['success_rate']:7.2%} [{r['ci_low']:.3f}, {r['ci_high']:.3f}]  "
        f"DIVERGED {int(r['DIVERGED']):4d}  median |u| peak {r['u_peak_q50']:.2f} V"
    )

# %%
# Success rates with 95 % Wilson intervals. The law cancels the motor's back-EMF and winding
# terms with the nominal constants: where the true back-EMF constant is below the nominal one
# it cancels more than there is and feeds velocity back into torque with the wrong sign, so the
# model mismatch makes many rows escape (:doc:`/conditions` derives it).

fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
labels = list(rows)
rate = np.array([rows[k]["success_rate"] for k in labels])
low = np.array([rows[k]["ci_low"] for k in labels])
high = np.array([rows[k]["ci_high"] for k in labels])
y = np.arange(len(labels))
ax.errorbar(100 * rate, y, xerr=100 * np.vstack([rate - low, high - rate]), fmt="o", capsize=4)
ax.set_yticks(y, labels)
ax.invert_yaxis()
ax.set_xlabel('success rate of "ii" [%] (95 % Wilson interval)')
ax.grid(alpha=0.3)

# %%
# One start under each condition: θ = (0.1, 0.2, 0.3), x(0) = (0.5, 0, 0). No controller here
# integrates a torque error, so under the load the arm does not return to zero; under the
# voltage limit the received input is clipped at 5 V.

theta, x0, theta_hat0 = [0.1, 0.2, 0.3], [0.5, 0.0, 0.0], [0.0, 0.0, 0.3]
heavier = ii_manip.PlantParams(D=1.1, M=0.055)
single = {
    "ideal plant": {},
    "|u| ≤ 5 V": {"u_max": 5.0},
    "D and M 10 % larger": {"plant_true": heavier},
    "load 1 + 0.5 sin 2t": {"disturbance": load},
}
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, layout="constrained")
for label, extra in single.items():
    tr = ii_manip.simulate(theta, x0, theta_hat0, controller="ii", **extra)
    print(f"{label:22s} {tr.status.name:8s} x1(20 s) = {tr.x[-1, 0]:+.3f} rad")
    ax1.plot(tr.t, tr.x[:, 0], label=label)
    ax2.plot(tr.t, tr.u, label=label)
ax1.set_ylabel("$x_1$ [rad]")
ax2.set_ylabel("u received [V]")
ax2.set_xlabel("t [s]")
ax1.legend(fontsize="small")
for ax in (ax1, ax2):
    ax.grid(alpha=0.3)
