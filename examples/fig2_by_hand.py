"""The paper's Fig. 2 built by hand with control.interconnect, simulated with python-control.

Every block is an ordinary control.NonlinearIOSystem with named signals; interconnect wires
equal names, so the list of blocks is the diagram. Run: python examples/fig2_by_hand.py
"""

import control as ct
import numpy as np

import auvtrack


def main(duration=20.0, Ts=0.01):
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

    eta0, nu0 = np.array([0.5, 1.1, 1.0, 0.2, 0.0, 0.5]), np.zeros(6)
    xc0 = np.r_[np.zeros(12), blocks[1].parameters["law"].gains.lam0]  # z_eta(0) = z_nu(0) = 0, lam(0)
    x0 = np.r_[xc0, eta0, nu0]                            # states stack in block order
    t = np.arange(0, duration + Ts / 2, Ts)
    res = ct.input_output_response(loop, t, 0, x0)
    err = np.linalg.norm(res.outputs[:3] - res.outputs[6:9], axis=0)
    print(f"position error: {err[0]:.3f} m at t = 0, {err[-1] * 100:.2f} cm at t = {t[-1]:.0f} s")
    return err


if __name__ == "__main__":
    main()
