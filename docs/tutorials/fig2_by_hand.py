"""
Build Fig. 2 by hand
====================

The paper's Fig. 2 is a list of blocks: a reference, the controller, the thrust allocator, the
thrusters, the vehicle and the disturbance. Each is an ordinary ``control.NonlinearIOSystem``
with named signals (``eta[0..5]``, ``nu[0..5]``, ``tau_c[0..5]``, ``u[0..7]``, ...), so
``control.interconnect`` wires equal names and the list of blocks *is* the diagram. This
tutorial builds it without any of auvtrack's helpers and simulates it with python-control's
own ``input_output_response``.

Run it: ``python docs/tutorials/fig2_by_hand.py``.
"""

import control as ct
import matplotlib.pyplot as plt
import numpy as np

import auvtrack


def main(duration=20.0, Ts=0.01):
    """Simulate the hand-built loop for ``duration`` s; return the time and the position error (m)."""
    odin = auvtrack.load_vehicle("odin")
    nominal = odin.scaled(0.8)                            # the paper's "20% smaller" model
    blocks = [
        auvtrack.reference.line(dt=Ts),                   # eta_d, eta_d_dot, eta_d_ddot (81)
        auvtrack.anitsmc(nominal, dt=Ts),                 # -> tau_c (35)-(45), Table 1 gains
        auvtrack.allocator(odin, dt=Ts),                  # -> u = B^T (B B^T)^-1 tau_c, clipped (80)
        auvtrack.thrusters(odin, dt=Ts),                  # -> tau = B sat(u)
        auvtrack.auv_plant(odin, dt=Ts),                  # -> eta, nu (27)-(29), RK4
        auvtrack.disturbance(dt=Ts),                      # -> tau_d(t), Section 5
    ]
    loop = ct.interconnect(blocks, inplist=[], outlist=["eta", "eta_d"],
                           outputs=[f"eta[{i}]" for i in range(6)] + [f"eta_d[{i}]" for i in range(6)])

    # The states stack in block order: the controller's integrals and adaptive gains, then the
    # vehicle's pose and velocity (the reference, allocator, thrusters and disturbance have none).
    eta0, nu0 = np.array([0.5, 1.1, 1.0, 0.2, 0.0, 0.5]), np.zeros(6)
    xc0 = np.r_[np.zeros(12), blocks[1].parameters["law"].gains.lam0]  # z_eta(0) = z_nu(0) = 0, lam(0)
    x0 = np.r_[xc0, eta0, nu0]
    t = np.arange(0, duration + Ts / 2, Ts)
    res = ct.input_output_response(loop, t, 0, x0)
    err = np.linalg.norm(res.outputs[:3] - res.outputs[6:9], axis=0)
    print(f"position error: {err[0]:.3f} m at t = 0, {err[-1] * 100:.2f} cm at t = {t[-1]:.0f} s")
    return t, err


# %%
# Twenty seconds of the straight line (eq. 81), the controller 20% light, the paper's
# disturbance acting:

if __name__ == "__main__":
    t, err = main()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.semilogy(t, err)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (m)")
    ax.set_title("Fig. 2 by hand: ANITSMC on the straight line")
    ax.grid(True, which="both", alpha=0.3)
    plt.show()

# %%
# ``auvtrack.closed_loop(vehicle, controller, reference, dt)`` builds the same diagram and lets
# you replace any block by another with the same signals; ``auvtrack.simulate`` gives the same
# answer as ``input_output_response``, faster (the next tutorial).
