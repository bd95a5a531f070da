"""
The BlueROV2 Heavy on a helix
=============================

Vehicles are data: ``auvtrack.load_vehicle("bluerov2_heavy")`` reads the published BlueROV2
Heavy model (von Benzon et al. 2022), a 13.5 kg vehicle with eight T200 thrusters of +-30.4 N.
It flies a helix of 0.5 m radius with ANITSMC, gains chosen for it, the controller's model 20%
light as in the paper, and a tenth of the paper's disturbance.

Run it: ``python docs/tutorials/bluerov2_helix.py``.
"""

import matplotlib.pyplot as plt
import numpy as np

import auvtrack
from auvtrack.blocks.guidance.reference import helix_trajectory, reference_block


def main(duration=60.0, Ts=0.01):
    """Fly the helix; return the time, the position error (m) and the thrusts (N)."""
    rov = auvtrack.load_vehicle("bluerov2_heavy")
    traj = helix_trajectory(radius=0.5, omega=0.2, climb=0.05, z0=1.0, theta=0.0)
    gains = auvtrack.Gains(K1=(1.0, 1.0, 1.0, 2.0, 2.0, 2.0), K2=(0.1, 0.1, 0.1, 0.5, 0.5, 0.5),
                           K3=(0.5,) * 6, sigma=0.5, chi=(1.0, 1.0, 1.0))
    ref = reference_block(traj, dt=Ts)
    ctrl = auvtrack.anitsmc(rov.scaled(0.8), gains, dt=Ts)
    loop = auvtrack.closed_loop(rov, ctrl, ref, dt=Ts, disturbance=lambda t: 0.1 * auvtrack.paper_disturbance(t),
                                substeps=2)
    eta0, nu0 = np.array([0.2, 0.3, 0.8, 0.0, 0.0, 0.0]), np.zeros(6)
    r0 = traj(0.0)
    x0 = auvtrack.initial_state(loop, plant=np.r_[eta0, nu0],
                                controller=auvtrack.controller_state0(ctrl.parameters["law"], eta0, nu0, r0[0], r0[1]))
    t = np.arange(0, duration + Ts / 2, Ts)
    res = auvtrack.simulate(loop, t, 0, x0, method="stepper")
    eta, eta_d = res.outputs[:6], res.outputs[12:18]
    u = res.outputs[[i for i, s in enumerate(loop.output_labels) if s.startswith("u[")]]
    err = np.linalg.norm(eta[:3] - eta_d[:3], axis=0)
    print(f"BlueROV2 Heavy: position error {err[-1] * 100:.2f} cm at t = {t[-1]:.0f} s, "
          f"largest thrust {np.abs(u).max():.1f} N of {rov.u_max[0]:.1f} N")
    return t, err, u, eta, eta_d


# %%
# The path in 3-D (depth down, as NED has it) and the position error:

if __name__ == "__main__":
    t, err, u, eta, eta_d = main()
    fig = plt.figure(figsize=(11, 4.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(*eta_d[:3], "k--", label="desired")
    ax.plot(*eta[:3], "C3", label="actual")
    ax.invert_zaxis()
    ax.legend()
    ax.set_title("BlueROV2 Heavy, ANITSMC")
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.semilogy(t, err)
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("position error (m)")
    ax2.grid(True, which="both", alpha=0.3)
    plt.show()
