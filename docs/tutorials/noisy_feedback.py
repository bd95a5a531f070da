"""
Noisy feedback through the inertial filter
==========================================

The paper's controller reads the true state. A real vehicle reads sensors: a position fix,
depth, an AHRS, a DVL, and an IMU. Here the loop is closed through them. ``auvtrack.sensors``
measures the plant (NaN where a channel has no new sample), an IMU block measures the plant's
acceleration, and the inertial filter (an error-state Kalman filter whose prediction is a
strapdown mechanisation driven by the IMU, corrected by the DVL, depth, attitude and the fix)
feeds the controller ``eta_hat`` and ``nu_hat``.

Run it: ``python docs/tutorials/noisy_feedback.py``.
"""

import matplotlib.pyplot as plt
import numpy as np

import auvtrack
from auvtrack.blocks import imu, ins_estimator


def main(duration=30.0, Ts=0.01, seed=1):
    """Fly the line through the sensors and the filter; return the time, truth and estimate."""
    odin = auvtrack.load_vehicle("odin")
    controller = auvtrack.anitsmc(odin.scaled(0.8), dt=Ts)
    reference = auvtrack.reference.line(dt=Ts)
    plant = auvtrack.auv_plant(odin, dt=Ts, acceleration=True)      # also outputs nu_dot, for the IMU
    loop = auvtrack.closed_loop(
        odin, controller, reference, dt=Ts, plant=plant,
        sensors=auvtrack.sensors(dt=Ts, seed=seed),                 # eta, nu -> eta_m, nu_m
        estimator=ins_estimator(Ts),                                # -> eta_hat, nu_hat
        extra=[imu(Ts, seed=seed)])                                 # nu_dot -> f_m, omega_m
    eta0, nu0 = np.array([0.5, 1.1, 1.0, 0.2, 0.0, 0.5]), np.zeros(6)
    x0 = auvtrack.initial_state(loop, np.r_[eta0, nu0])
    t = np.arange(0, duration + Ts / 2, Ts)
    res = auvtrack.simulate(loop, t, 0, x0, method="fused")         # "auto" compiles it (the first time, once)
    out = {name: res.outputs[[i for i, s in enumerate(loop.output_labels) if s.startswith(name + "[")]]
           for name in ("eta", "eta_hat", "eta_d")}
    nav = np.linalg.norm(out["eta_hat"][:3] - out["eta"][:3], axis=0)
    track = np.linalg.norm(out["eta"][:3] - out["eta_d"][:3], axis=0)
    late = t >= duration / 2
    print(f"position estimate error RMS {np.sqrt(np.mean(nav[late] ** 2)) * 100:.2f} cm, "
          f"tracking error RMS {np.sqrt(np.mean(track[late] ** 2)) * 100:.2f} cm over the second half")
    return t, out


# %%
# The estimate follows the truth within a few centimetres, and the controller tracks the line
# on it:

if __name__ == "__main__":
    t, out = main()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for i, axis in enumerate("xyz"):
        axes[0].plot(t, out["eta_hat"][i] - out["eta"][i], label=f"{axis} estimate - truth")
    axes[0].set_ylabel("navigation error (m)")
    axes[0].legend(ncol=3)
    axes[1].semilogy(t, np.linalg.norm(out["eta"][:3] - out["eta_d"][:3], axis=0))
    axes[1].set_ylabel("tracking error (m)")
    axes[1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    plt.show()
