"""
ANITSMC on the RexROV: tracking a helix
=======================================

The RexROV (``load_vehicle("rexrov")``) is uuv_simulator's work-class ROV: 1863 kg, a full 6x6
added-mass matrix with large couplings (sway-roll 409 kg m, heave-pitch -386 kg m), eight
thrusters of which four are inclined. Here the paper's adaptive non-singular integral terminal
sliding mode controller (ANITSMC) flies it along a helix of 2 m radius, designed, as in the
paper, on a model 20% too light (``rexrov.scaled(0.8)``), under a disturbance ten times the
paper's (up to 70 N and 50 N m), starting 0.8 m and 6 deg off the path.

How the gains are chosen. The kinematic gains ``K1``, ``K2`` set the error dynamics of the
virtual velocity, ``e_ddot + K1 e_dot + K2 e = 0`` on each axis (eq. 35), which the gain
check wants critically damped or slower, ``k1^2 >= 4 k2``. We take them critically damped with
one bandwidth ``a`` on every axis, ``K1 = 2a``, ``K2 = a^2``, and try three bandwidths above
the helix's 0.1 rad/s. The sliding-manifold gain ``K3 = 0.5``, the boundary layer
``sigma = 1`` and the adaptation rates ``chi = 1`` are kept from a first trial; the exponents
``q1/q2 = 5/3`` are the paper's. The bandwidth chosen is the lowest that keeps the position
error below 1 cm from 20 s on: a higher one holds the path tighter but asks for more thrust.
"""

# %%
# The vehicle, the helix and the loop
# -----------------------------------
import matplotlib.pyplot as plt
import numpy as np

import auvtrack
from auvtrack.blocks.guidance.reference import helix_trajectory, reference_block
from auvtrack.sim import simulate

rexrov = auvtrack.load_vehicle("rexrov")
print(rexrov)
print("added mass M_A (kg, kg m, kg m^2), body FRD:")
print(np.array2string(np.asarray(rexrov.M_A), precision=1, suppress_small=True))

Ts = 0.02                       # controller and reference sample time (s)
duration = 80.0                 # s
traj = helix_trajectory(radius=2.0, omega=0.1, climb=0.05, z0=5.0, theta=0.0)
t = np.arange(0.0, duration + Ts / 2, Ts)


def fly(bandwidth):
    """Fly the helix with critically damped kinematic gains of ``bandwidth`` (rad/s)."""
    a = float(bandwidth)
    gains = auvtrack.Gains(K1=(2 * a,) * 6, K2=(a * a,) * 6, K3=(0.5,) * 6, sigma=1.0, chi=(1.0, 1.0, 1.0))
    ctrl = auvtrack.anitsmc(rexrov.scaled(0.8), gains, dt=Ts)
    loop = auvtrack.closed_loop(rexrov, ctrl, reference_block(traj, dt=Ts), dt=Ts, substeps=2,
                                disturbance=lambda time: 10.0 * auvtrack.paper_disturbance(time))
    r0 = traj(0.0)
    eta0 = r0[0] + np.array([0.5, -0.5, 0.3, 0.0, 0.0, 0.1])       # 0.77 m and 5.7 deg off
    nu0 = np.zeros(6)
    x0 = auvtrack.initial_state(loop, plant=np.r_[eta0, nu0],
                                controller=auvtrack.controller_state0(ctrl.parameters["law"], eta0, nu0,
                                                                      r0[0], r0[1]))
    res = simulate(loop, t, 0, x0, method="stepper")
    eta, eta_d = res.outputs[:6], res.outputs[12:18]
    u = res.outputs[[i for i, s in enumerate(loop.output_labels) if s.startswith("u[")]]
    return gains, eta, eta_d, u


# %%
# Three bandwidths, one chosen
# ----------------------------
runs = {}
for a in (0.25, 0.4, 0.6):
    gains, eta, eta_d, u = fly(a)
    err = np.linalg.norm(eta[:3] - eta_d[:3], axis=0)
    above = np.flatnonzero(err >= 0.01)
    settled = t[above[-1] + 1] if above.size and above[-1] + 1 < t.size else (0.0 if not above.size else np.inf)
    runs[a] = (gains, eta, eta_d, u, err, settled)
    print(f"a = {a:.2f} rad/s: below 1 cm from {settled:5.1f} s on, final error {err[-1] * 1000:.2f} mm, "
          f"peak thrust {np.abs(u).max():6.0f} N")

chosen = min((a for a in runs if runs[a][5] <= 20.0), default=max(runs))
gains, eta, eta_d, u, err, settled = runs[chosen]
print(f"chosen a = {chosen} rad/s: K1 = {gains.K1[0]:g}, K2 = {gains.K2[0]:g}, K3 = {gains.K3[0]:g}, "
      f"sigma = {gains.sigma:g}, chi = {gains.chi[0]:g}")
print(f"over the last 20 s: mean position error {err[t > duration - 20].mean() * 1000:.2f} mm, "
      "largest attitude error "
      f"{np.degrees(np.abs(eta[3:, t > duration - 20] - eta_d[3:, t > duration - 20]).max()):.3f} deg")

# %%
# The figure
# ----------
fig = plt.figure(figsize=(12, 4.5))
ax = fig.add_subplot(1, 3, 1, projection="3d")
ax.plot(*eta_d[:3], "k--", label="desired")
ax.plot(*eta[:3], "C3", label="RexROV")
ax.invert_zaxis()
ax.set_xlabel("north (m)")
ax.set_ylabel("east (m)")
ax.set_zlabel("down (m)")
ax.legend()
ax.set_title(f"ANITSMC, a = {chosen} rad/s")
ax2 = fig.add_subplot(1, 3, 2)
for a, run in runs.items():
    ax2.semilogy(t, run[4], label=f"a = {a} rad/s")
ax2.axhline(0.01, color="0.5", lw=0.8)
ax2.set_xlabel("time (s)")
ax2.set_ylabel("position error (m)")
ax2.grid(True, which="both", alpha=0.3)
ax2.legend()
ax3 = fig.add_subplot(1, 3, 3)
ax3.plot(t, u.T, lw=0.8)
ax3.set_xlabel("time (s)")
ax3.set_ylabel("thrust (N), T1..T8")
ax3.grid(True, alpha=0.3)
fig.tight_layout()
plt.show()
